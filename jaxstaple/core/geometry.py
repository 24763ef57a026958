"""Static array shapes of the tracker (host-side, hashable), and the per-sequence quantities derived from the box.

Staple's shapes depend on the first box's aspect ratio (initializeAllAreas.m). Batched tracking needs
one set of shapes, so `geometry="fixed"` maps every background area onto the same square normalised
patch (anisotropic resampling; the aspect ratio lives in traced per-axis factors), while
`geometry="exact"` reproduces Staple's per-sequence shapes (one compile per distinct geometry).
docs/design.md ("Fixed shapes") records the choice and its measured cost.
"""
from __future__ import annotations

import dataclasses
import math

from .config import StapleConfig, StaticConfig
from .features.channels import FHOG_CHANNELS

__all__ = ["Geometry", "fixed_geometry", "exact_geometry", "bucketed_geometry", "aspect_bucket", "geometry_for",
           "round_half_up", "bacf_sizes"]


def round_half_up(x: float) -> int:
    """MATLAB's round for non-negative x (docs/conventions.md)."""
    return int(math.floor(x + 0.5))


@dataclasses.dataclass(frozen=True)
class Geometry:
    """Shapes fixed at trace time. All sizes are (height, width) in pixels of the normalised patch.

    norm_bg_hw:      size of the normalised background patch; a multiple of hog_cell_size.
    cf_response_hw:  correlation-filter grid in cells, norm_bg_hw // hog_cell_size.
    norm_delta_hw:   odd size of the merged response (the translation search window).
    scale_model_hw:  size each scale sample is resampled to before its FHOG; a multiple of hog_scale_cell_size.
    bacf_cells:      with `config.bacf`: T, the BACF window's side in cells; 0 without.
    bacf_patch_hw:   with `config.bacf`: the window's patch, (T * hog_cell_size,) * 2 px; (0, 0) without.
    bacf_delta_hw:   with `config.bacf`: odd size of the merged response over that window, in patch px
                     (every displacement whose target box stays inside the patch); (0, 0) without.
    """

    norm_bg_hw: tuple[int, int]
    cf_response_hw: tuple[int, int]
    norm_delta_hw: tuple[int, int]
    scale_model_hw: tuple[int, int]
    bacf_cells: int = 0
    bacf_patch_hw: tuple[int, int] = (0, 0)
    bacf_delta_hw: tuple[int, int] = (0, 0)

    def num_scale_features(self, config: StapleConfig | StaticConfig) -> int:
        """Length of one scale sample's feature vector: scale-model cells x 31 FHOG channels."""
        c = config.hog_scale_cell_size
        return (self.scale_model_hw[0] // c) * (self.scale_model_hw[1] // c) * FHOG_CHANNELS


def fixed_geometry(config: StapleConfig | StaticConfig) -> Geometry:
    """One geometry for every sequence: a square patch of about `fixed_area`, a square scale model of about
    `scale_model_max_area`, and Staple's search radius for a square target (half the patch side)."""
    cell = config.hog_cell_size
    side = cell * max(2, round_half_up(math.sqrt(config.fixed_area) / cell))
    norm_target = side / (1.0 + config.search_padding)   # bg = target + padding avg_dim: (1 + padding) x a square target
    radius = int(math.floor((side - norm_target) / 2))
    scell = config.hog_scale_cell_size
    sside = scell * max(2, round_half_up(math.sqrt(config.scale_model_max_area) / scell))
    return _with_bacf(config, Geometry(norm_bg_hw=(side, side), cf_response_hw=(side // cell, side // cell),
                                       norm_delta_hw=(2 * radius + 1, 2 * radius + 1), scale_model_hw=(sside, sside)))


def exact_geometry(config: StapleConfig | StaticConfig, box_xywh, frame_hw) -> Geometry:
    """Staple's own shapes for this first box on frames of size `frame_hw` (initializeAllAreas.m, with its
    padding of 1 as `search_padding`), the normalised patch floored to whole cells (Staple's fhog drops the
    remainder pixels anyway)."""
    _, _, w, h = (float(v) for v in box_xywh)
    target = (max(1.0, h), max(1.0, w))
    pad = config.search_padding
    avg_dim = (target[0] + target[1]) / 2
    bg = [round_half_up(t + pad * avg_dim) for t in target]
    bg = [min(b, int(n) - 1) for b, n in zip(bg, frame_hw)]
    bg = [max(2, b - (b - round_half_up(t)) % 2) for b, t in zip(bg, target)]
    factor = math.sqrt(config.fixed_area / (bg[0] * bg[1]))
    cell = config.hog_cell_size
    norm_bg = [cell * max(2, int(math.floor(round_half_up(b * factor) / cell))) for b in bg]
    # the target inside the normalised patch: bg = (1 + pad/2) t + (pad/2) t_other per axis, inverted (Staple, pad 1:
    # 0.75 bg - 0.25 bg_other)
    a, b = (1.0 + pad / 2) / (1.0 + pad), (pad / 2) / (1.0 + pad)
    norm_target = [round_half_up(a * norm_bg[0] - b * norm_bg[1]), round_half_up(a * norm_bg[1] - b * norm_bg[0])]
    norm_target = [max(1, t) for t in norm_target]
    radius = max(1, min(int(math.floor((b - t) / 2)) for b, t in zip(norm_bg, norm_target)))
    scale_factor = 1.0
    if target[0] * target[1] > config.scale_model_max_area:
        scale_factor = math.sqrt(config.scale_model_max_area / (target[0] * target[1]))
    scell = config.hog_scale_cell_size
    smodel = [scell * max(2, int(math.floor(t * scale_factor * config.scale_model_factor / scell))) for t in target]
    return _with_bacf(config, Geometry(
        norm_bg_hw=(norm_bg[0], norm_bg[1]), cf_response_hw=(norm_bg[0] // cell, norm_bg[1] // cell),
        norm_delta_hw=(2 * radius + 1, 2 * radius + 1), scale_model_hw=(smodel[0], smodel[1])))


# BACF's window (method.md §11): 200 x 200 px, 50 x 50 cells of 4 px, at Staple's 150^2 normalised area (BACF's
# minimum sample size); other areas scale it alike, so the small test configs get small windows
_BACF_SIDE_PER_STAPLE_SIDE = 4.0 / 3.0


def bacf_sizes(config: StapleConfig | StaticConfig) -> tuple[int, tuple[int, int]]:
    """(T, bacf_delta_hw) of a config with `bacf`: T = 2 round(4/3 sqrt(fixed_area) / (2 cell)) cells (even,
    at least 4), the patch P = T cell px; the target covers P / bacf_search_factor px of it, so the merged
    response keeps the 2 floor((P - P / factor) / 2) + 1 displacements (a side) whose target box stays inside."""
    cell = config.hog_cell_size
    cells = 2 * max(2, round_half_up(_BACF_SIDE_PER_STAPLE_SIDE * math.sqrt(config.fixed_area) / (2 * cell)))
    side = cells * cell
    radius = max(1, int(math.floor((side - side / config.bacf_search_factor) / 2)))
    return cells, (2 * radius + 1, 2 * radius + 1)


def _with_bacf(config: StapleConfig | StaticConfig, geometry: Geometry) -> Geometry:
    """The geometry with the BACF window's sizes when `config.bacf` (unchanged without)."""
    if not config.bacf:
        return geometry
    cells, delta = bacf_sizes(config)
    side = cells * config.hog_cell_size
    return dataclasses.replace(geometry, bacf_cells=cells, bacf_patch_hw=(side, side), bacf_delta_hw=delta)


# The representative box of an aspect bucket: large enough that Staple's scale model is area-capped
# (scale_model_max_area) and its rounding is negligible, as it is for most benchmark targets.
_BUCKET_AREA = 100.0 * 100.0


def aspect_bucket(config: StapleConfig | StaticConfig, box_xywh) -> int:
    """Index k of the aspect bucket of a box: round(log(h / w) / log(aspect_bucket_ratio))."""
    _, _, w, h = (float(v) for v in box_xywh)
    return int(round(math.log(max(h, 1.0) / max(w, 1.0)) / math.log(config.aspect_bucket_ratio)))


def bucketed_geometry(config: StapleConfig | StaticConfig, box_xywh) -> Geometry:
    """Staple's shapes for the representative box of the box's aspect bucket: h / w = ratio^k, area
    `_BUCKET_AREA`. Within a bucket the per-axis factors absorb the remaining aspect difference (at most
    a factor sqrt(ratio)), so every sequence of a bucket shares one compiled program; across buckets the
    patch keeps Staple's shape (docs/design.md, "Aspect buckets")."""
    k = aspect_bucket(config, box_xywh)
    r = config.aspect_bucket_ratio ** k
    side = math.sqrt(_BUCKET_AREA)
    w, h = side / math.sqrt(r), side * math.sqrt(r)
    return exact_geometry(config, (0.0, 0.0, w, h), (1e6, 1e6))


def geometry_for(config: StapleConfig | StaticConfig, box_xywh=None, frame_hw=None) -> Geometry:
    """The geometry `config.geometry` asks for; "exact" needs the first box and the frame size,
    "bucketed" the first box."""
    if config.geometry == "fixed":
        return fixed_geometry(config)
    if box_xywh is None or (frame_hw is None and config.geometry == "exact"):
        raise ValueError(f'geometry="{config.geometry}" needs the first box (and for "exact" the frame size): '
                         'use geometry_for(config, box, frame_hw)')
    if config.geometry == "bucketed":
        return bucketed_geometry(config, box_xywh)
    return exact_geometry(config, box_xywh, frame_hw)
