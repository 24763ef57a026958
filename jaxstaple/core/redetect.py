"""MFO re-detection over a dense fitness map (method.md §4).

Instead of re-extracting features from pixels for each of the (K + 1) N = 650 fitness evaluations,
the 42-channel cell features of the whole search region are computed once, and the cosine similarity
with the template is computed at every cell offset at once (an FFT correlation for the numerator, an
integral image of the squared feature norm for the denominator). A moth's fitness is then a bilinear
lookup in that map: exact at cell offsets, interpolated between them.

Geometry of the search region (all static in cells): the template covers `T = template_cells` cells
per axis over the target box, the region covers `M = T * redetect_search_factor` cells per axis over
`redetect_search_factor` target sizes around its centre, so a window of T cells in the map has exactly
the template's scale. Window a (top-left cell, float) is centred at frame coordinate
region_center - R/2 + (a + T/2) R / M, R = region size in frame pixels.
"""
from __future__ import annotations

from typing import NamedTuple, cast

import jax
import jax.numpy as jnp

from . import mfo
from .config import StapleConfig, StaticConfig, TrackerParams
from .features.template import template_features
from .schedules import MFOStatic
from .subwindow import get_subwindow

__all__ = ["cosine_fitness_map", "lookup", "region_to_window", "extract_template", "search", "SearchPlan",
           "SearchResult"]


def cosine_fitness_map(feature_map, template):
    """Cosine similarity between `template` and every window of `feature_map` of the template's size.

    feature_map: float32[M_h, M_w, C]; template: float32[T_h, T_w, C].
    Returns float32[M_h - T_h + 1, M_w - T_w + 1]; entry (a, b) is the window with top-left cell (a, b)."""
    mh, mw, _ = feature_map.shape
    th, tw, _ = template.shape
    fm = jnp.moveaxis(feature_map, -1, 0)
    tp = jnp.pad(jnp.moveaxis(template, -1, 0), ((0, 0), (0, mh - th), (0, mw - tw)))
    # circular cross-correlation; windows that do not wrap are the valid ones kept below
    corr = jnp.fft.irfft2(jnp.sum(jnp.fft.rfft2(fm) * jnp.conj(jnp.fft.rfft2(tp)), axis=0), s=(mh, mw))
    corr = corr[: mh - th + 1, : mw - tw + 1]
    energy = jnp.sum(feature_map**2, axis=-1)
    sat = jnp.pad(jnp.cumsum(jnp.cumsum(energy, axis=0), axis=1), ((1, 0), (1, 0)))
    window_energy = sat[th:, tw:] - sat[:-th, tw:] - sat[th:, :-tw] + sat[:-th, :-tw]
    # A window (or template) of all-zero features (a flat region) has no direction: fitness 0. Its
    # energy from the integral image and its FFT correlation are float32 rounding noise, so "zero" is
    # an energy below 1e-6 of the mean window energy (the twin applies the same rule to exact sums).
    window_energy = jnp.maximum(window_energy, 0.0)
    template_energy = jnp.sum(template**2)
    floor = 1e-6 * jnp.mean(window_energy)
    valid = (window_energy > floor) & (template_energy > 0)
    norm = jnp.sqrt(jnp.where(valid, window_energy * template_energy, 1.0))
    return jnp.where(valid, corr / norm, 0.0)


def lookup(fitness_map, a_yx):
    """Bilinear value of the map at fractional window index a_yx (float32[2]), clamped to the map."""
    h, w = fitness_map.shape
    a = jnp.clip(a_yx, 0.0, jnp.asarray([h - 1, w - 1], jnp.float32))
    a0 = jnp.floor(a)
    f = a - a0
    i0 = a0.astype(jnp.int32)
    i1 = jnp.minimum(i0 + 1, jnp.asarray([h - 1, w - 1]))
    top = fitness_map[i0[0], i0[1]] * (1 - f[1]) + fitness_map[i0[0], i1[1]] * f[1]
    bottom = fitness_map[i1[0], i0[1]] * (1 - f[1]) + fitness_map[i1[0], i1[1]] * f[1]
    return top * (1 - f[0]) + bottom * f[0]


def region_to_window(position_yx, region_center_yx, region_hw, map_cells: int, template_cells: int):
    """Fractional window index (float32[2]) whose window is centred at frame position `position_yx`."""
    return (position_yx - region_center_yx + region_hw / 2) * map_cells / region_hw - template_cells / 2


def extract_template(frame, center_yx, target_hw, template_cells: int, cell_size: int, color_table, kind: str,
                     frame_hw):
    """Template features of the target box: float32[T, T, C] (the box resampled to T cells per axis)."""
    patch = get_subwindow(frame, center_yx, target_hw, (template_cells * cell_size,) * 2, 1, frame_hw)
    return template_features(patch, cell_size, color_table, kind)


class SearchPlan(NamedTuple):
    """Where one re-detection looks (frame pixels, f32[2] each)."""

    region_center_yx: jax.Array  # centre of the region of search_factor target sizes per axis
    target_hw: jax.Array         # target size: the template's box, the region's unit
    candidate_yx: jax.Array      # the position the CF proposed, scored in the same map
    init_mean_yx: jax.Array      # Gaussian initial moths (mfo_gaussian_init): their mean ...
    init_std_yx: jax.Array       # ... and standard deviation per axis


class SearchResult(NamedTuple):
    center_yx: jax.Array      # f32[2]  best moth position
    best_fitness: jax.Array   # f32[]   its cosine similarity
    mean_fitness: jax.Array   # f32[]   mean fitness of the final moths (for a_ano)
    candidate_fitness: jax.Array  # f32[] fitness of the position the CF proposed (same map)


def search(config: StapleConfig | StaticConfig, frame, template, plan: SearchPlan,
           draws: tuple[jax.Array, jax.Array, jax.Array], color_table, frame_hw,
           params: TrackerParams | None = None) -> SearchResult:
    """One MFO re-detection. Moths are frame positions (y, x); the region is config.redetect_search_factor
    target sizes around plan.region_center_yx; moths stay inside it (and on the frame of real size frame_hw).

    config: the static part read here (MFOStatic.from_config, mfo_gaussian_init, redetect_search_factor,
    hog_cell_size, template_kind); template: float32[T, T, C]; draws: (uniform_init01 f32[N, 2], normal_init
    f32[N, 2], uniform_draws f32[K, N, 2]) as `tracker.mfo_draws` returns them (injected, see jaxstaple.core.mfo);
    Gaussian init: mean plan.init_mean_yx, std plan.init_std_yx; else uniform in bounds. params: the traced
    numbers, here the spiral constant mfo_spiral_b (default config.params())."""
    # params=None: config is a StapleConfig (a StaticConfig has no numbers)
    p = cast(StapleConfig, config).params() if params is None else params
    uniform_init01, normal_init, uniform_draws = draws
    cell_size, center_yx = config.hog_cell_size, plan.region_center_yx
    t_cells = template.shape[0]
    m_cells = t_cells * config.redetect_search_factor
    region_hw = plan.target_hw * config.redetect_search_factor
    patch = get_subwindow(frame, center_yx, region_hw, (m_cells * cell_size,) * 2, 1, frame_hw)
    fmap = cosine_fitness_map(template_features(patch, cell_size, color_table, config.template_kind), template)
    half = region_hw / 2 * (1 - t_cells / m_cells)
    lower = jnp.maximum(center_yx - half, 0.0)
    upper = jnp.maximum(jnp.minimum(center_yx + half, frame_hw - 1), lower)
    fitness_fn = lambda pos: lookup(fmap, region_to_window(pos, center_yx, region_hw, m_cells, t_cells))
    if config.mfo_gaussian_init:
        init_positions = mfo.gaussian_init(normal_init, plan.init_mean_yx, plan.init_std_yx, lower, upper)
    else:
        init_positions = mfo.uniform_init(uniform_init01, lower, upper)
    result = mfo.run(fitness_fn, init_positions, uniform_draws, lower, upper, MFOStatic.from_config(config),
                     p.mfo_spiral_b)
    return SearchResult(result.best_position, result.best_fitness, result.mean_fitness,
                        fitness_fn(plan.candidate_yx))
