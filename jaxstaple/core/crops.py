"""What a tracker step reads, and crops that hold it (docs/batch.md, "Crops"): lanes of the batched program
carry a window of their frame instead of the whole frame.

`Crop(pixels, origin_yx)` is accepted wherever `init` / `step` take a frame (`subwindow` shifts its gather
indices by the origin; positions stay in frame coordinates). `read_region` bounds every pixel the next
`step` can read from a state, `init_read_region` what `init` reads for a first box; a crop holding that
region gives outputs bit-identical to the whole frame's. No NumPy twin (reference/ takes whole frames).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import scale
from .config import TrackerParams
from .geometry import Geometry
from .tracker import Config, TrackerState, _bacf_window, _params, _round, box_to_center, search_center, search_prior, target_sizes

__all__ = ["Crop", "read_region", "init_read_region"]


class Crop(NamedTuple):
    """A window of a frame: pixels[i, j] is frame pixel (origin_yx[0] + i, origin_yx[1] + j).

    pixels: uint8[h, w, C] (or float32); origin_yx: int32[2]. Accepted wherever a frame is (with frame_hw /
    valid_hw given: the crop does not know the frame's size). A read outside the crop is not detected (the
    gather clamps): the caller makes the crop hold the step's reads (`read_region`)."""

    pixels: jax.Array | np.ndarray
    origin_yx: jax.Array | np.ndarray


# Every pixel read of `init` and `step` goes through subwindow.get_subwindow / get_subwindows: a patch of
# source extent s around a centre c samples positions strictly inside (c - s/2, c + s/2) (taps included),
# clamped to the frame, and reads floor(position) and the next index. So a patch reads frame indices in
# [floor(c - s/2), floor(c + s/2) + 1], clipped to the frame. The bounds below are unions of such
# intervals, over every centre and extent the code can reach from the state, whatever the frame holds.
# _READ_MARGIN more pixels per side absorb float32 rounding (the bound is computed with other ops than
# the step's own, so the last bit of a centre may differ); tests/core/test_crops.py poisons every pixel
# outside the bound and checks the step's outputs do not change.
_READ_MARGIN = 2.0


def _pixel_bounds(lo_yx, hi_yx, frame_hw):
    """Float extremes of the sampled positions -> inclusive pixel bounds (lo i32[2], hi i32[2]) in the frame."""
    last = frame_hw - 1
    lo = jnp.clip(jnp.floor(lo_yx) - _READ_MARGIN, 0.0, last)
    hi = jnp.clip(jnp.floor(hi_yx) + 1.0 + _READ_MARGIN, 0.0, last)
    return lo.astype(jnp.int32), hi.astype(jnp.int32)


def _largest_scale_step(config: Config, p: TrackerParams):
    """The largest factor one DSST search can multiply the scale by (f32[]; 1 without scale adaptation)."""
    if not config.scale_adaptation:
        return jnp.float32(1.0)
    return jnp.max(scale.scale_factors(config.num_scales, p.scale_step))


def _finish_half_extent(config: Config, state: TrackerState, p: TrackerParams):
    """Half the largest source extent `finish` samples around the centre it is given (f32[2]): the scale
    search's samples (at the state's scale, up to the largest factor), then at the new scale (at most
    the state's times that factor; clipping to the bounds only lowers it, never below min_scale_factor)
    the background patch (Staple's bg_area: round(target + avg_dim), then at most 1 less, at least 2), the
    update's scale samples and the template (the target box)."""
    fmax = _largest_scale_step(config, p)
    new_scale = jnp.maximum(state.scale_factor * fmax, state.min_scale_factor) if config.scale_adaptation \
        else state.scale_factor
    target = jnp.maximum(_round(state.base_target_hw * new_scale), 1.0)
    extent = jnp.maximum(target + jnp.sum(target) / 2 + 1.0, 2.0)          # >= the target itself
    if config.scale_adaptation:   # scale.scale_sample_sizes: max(floor(base * scale * factor + 1e-3), 2)
        extent = jnp.maximum(extent, jnp.maximum(state.base_target_hw * new_scale * fmax + 1e-3, 2.0))
    if config.bacf:               # the BACF window the feature model learns (tracker._bacf_window's side)
        extent = jnp.maximum(extent, config.bacf_search_factor * jnp.sqrt(target[0] * target[1]))
    return extent / 2


def read_region(config: Config, geometry: Geometry, state: TrackerState, params: TrackerParams | None = None):
    """Inclusive frame-pixel bounds (lo_yx i32[2], hi_yx i32[2]) of every pixel the next `step` from `state`
    can read, whatever the next frame holds: a `Crop` holding them gives `step` outputs bit-identical
    to the whole frame's.

    Terms (each one a `get_subwindow` of the step; R = `_finish_half_extent`):
      locate     the translation patch, bg_area at the state's scale, around `search_center` c0;
      finish     at the translation step's result, c0 +- reach (the peak lies in the odd search window
                 norm_delta_hw: (norm_delta - 1) / 2 normalised px = that / factor_yx frame px), +- R;
      redetect   only with config.redetection, assumed to fire (the gate depends on the frame): the MFO
                 region (redetect_search_factor target sizes around `search_prior`'s centre, or the state's),
                 whose moths stay within +- region/2 (1 - 1/search_factor) of its centre; with
                 redetect_verify the translation patch at the best moth (+- bg_area/2) and its result
                 (+- reach); `finish` at the accepted centre (+- R). The motion gate reads no pixel.
    With `bacf` the translation patch is the BACF window (`tracker._bacf_window`'s square) and the reach is
    that of its merged response (geometry.bacf_delta_hw, in window pixels); R covers its window too."""
    p = _params(config, params)
    sizes = target_sizes(config, geometry, state.base_target_hw, state.scale_factor, state.frame_hw, p)
    patch_half = sizes.bg_area / 2
    reach = (jnp.asarray(geometry.norm_delta_hw, jnp.float32) - 1) / 2 / sizes.factor_yx
    if config.bacf:
        side, scale_b = _bacf_window(config, geometry, sizes.target_hw)
        patch_half = jnp.maximum(patch_half, side / 2)
        reach = (jnp.asarray(geometry.bacf_delta_hw, jnp.float32) - 1) / 2 / scale_b
    finish_half = _finish_half_extent(config, state, p)
    c0 = search_center(config, state, p)
    lo = c0 - jnp.maximum(patch_half, reach + finish_half)
    hi = c0 + jnp.maximum(patch_half, reach + finish_half)
    if config.redetection:
        predicted, _ = search_prior(config, state, p)
        use_prior = config.mfo_gaussian_init or config.redetect_motion_prior
        rc = predicted if use_prior else state.center_yx      # as redetect_phase picks it
        region_half = sizes.target_hw * config.redetect_search_factor / 2
        moth_half = region_half * (1 - 1 / config.redetect_search_factor)
        if config.redetect_verify:
            half = jnp.maximum(region_half, jnp.maximum(moth_half + patch_half, moth_half + reach + finish_half))
        else:
            half = jnp.maximum(region_half, moth_half + finish_half)
        lo, hi = jnp.minimum(lo, rc - half), jnp.maximum(hi, rc + half)
    return _pixel_bounds(lo, hi, state.frame_hw)


def init_read_region(config: Config, geometry: Geometry, box_xywh, frame_hw, params: TrackerParams | None = None):
    """Inclusive frame-pixel bounds (lo_yx i32[2], hi_yx i32[2]) of every pixel `init` reads for this first
    box (f32[4]) in a frame of real size frame_hw (f32[2]): the background patch, the scale samples at
    scale 1 (up to the largest factor; trained even without scale adaptation) and, with re-detection, the
    template (the target box), all around the box centre as `init` clamps it."""
    p = _params(config, params)
    frame_hw = jnp.asarray(frame_hw, jnp.float32)
    center_yx, target_hw = box_to_center(jnp.asarray(box_xywh, jnp.float32))
    center_yx = jnp.clip(center_yx, 0.0, frame_hw - 1)
    target_hw = jnp.maximum(_round(target_hw), 1.0)
    sizes = target_sizes(config, geometry, target_hw, jnp.float32(1.0), frame_hw, p)
    # init trains the scale filter whether or not scale adaptation is on: its samples are always read
    fmax = jnp.max(scale.scale_factors(config.num_scales, p.scale_step))
    extent = jnp.maximum(jnp.maximum(sizes.bg_area, target_hw), jnp.maximum(target_hw * fmax + 1e-3, 2.0))
    if config.bacf:   # and the BACF window
        extent = jnp.maximum(extent, _bacf_window(config, geometry, target_hw)[0])
    return _pixel_bounds(center_yx - extent / 2, center_yx + extent / 2, frame_hw)
