"""NumPy twin of `jaxstaple.core.redetect` (float64, readable): MFO re-detection over the template fitness map.

Same definitions as the JAX module (whose docstring holds the region geometry): the search region of
`search_factor` target sizes around its centre is resampled to M = T * search_factor cells per axis
(T = template cells), so a window of T cells has the template's scale; window a (top-left cell,
fractional) is centred at region_center - R/2 + (a + T/2) R / M for the region size R in pixels.

Where the JAX side computes the cosine similarity at every window at once (FFT correlation and an
integral image of the squared norms), this twin sums each window directly. Moth fitness is the
bilinear value of that map at the moth's fractional window index, clamped to the map; the MFO loop
is `reference.mfo.run` with the injected draws.
"""
from __future__ import annotations

import math
from typing import NamedTuple, cast

import numpy as np

from ..core.config import StapleConfig, StaticConfig, TrackerParams
from ..core.schedules import MFOStatic
from . import mfo
from .features.template import template_features
from .subwindow import get_subwindow

__all__ = ["cosine_fitness_map", "lookup", "region_to_window", "extract_template", "search", "SearchPlan",
           "SearchResult"]

# Same epsilon as the JAX side: a window (or template) of all-zero features has no direction, and the
# epsilon gives it fitness 0 instead of 0 / 0.


def cosine_fitness_map(feature_map, template):
    """Cosine similarity of `template` (float[T_h, T_w, C]) with every T_h x T_w window of `feature_map`
    (float[M_h, M_w, C]), by direct sums. Returns float64[M_h - T_h + 1, M_w - T_w + 1]; entry (a, b)
    belongs to the window with top-left cell (a, b)."""
    feature_map = np.asarray(feature_map, np.float64)
    template = np.asarray(template, np.float64)
    th, tw = template.shape[0], template.shape[1]
    rows = feature_map.shape[0] - th + 1
    cols = feature_map.shape[1] - tw + 1
    template_energy = float(np.sum(template * template))
    dots = np.empty((rows, cols), np.float64)
    energies = np.empty((rows, cols), np.float64)
    for a in range(rows):
        for b in range(cols):
            window = feature_map[a:a + th, b:b + tw]
            dots[a, b] = float(np.sum(window * template))
            energies[a, b] = float(np.sum(window * window))
    # a flat window (energy below 1e-6 of the mean window energy) or an empty template: fitness 0
    floor = 1e-6 * float(np.mean(energies))
    out = np.zeros((rows, cols), np.float64)
    for a in range(rows):
        for b in range(cols):
            if energies[a, b] > floor and template_energy > 0:
                out[a, b] = dots[a, b] / math.sqrt(energies[a, b] * template_energy)
    return out


def lookup(fitness_map, a_yx):
    """Bilinear value of the map at fractional window index a_yx = (row, column), the index clamped to
    [0, h - 1] x [0, w - 1] (the last row / column stands for everything past it). A float."""
    fitness_map = np.asarray(fitness_map, np.float64)
    corners, weights = [], []
    for axis in range(2):
        last = fitness_map.shape[axis] - 1
        a = min(max(float(a_yx[axis]), 0.0), float(last))
        i0 = math.floor(a)
        corners.append((i0, min(i0 + 1, last)))
        weights.append(a - i0)
    (r0, r1), (c0, c1) = corners
    fy, fx = weights
    top = fitness_map[r0, c0] * (1.0 - fx) + fitness_map[r0, c1] * fx
    bottom = fitness_map[r1, c0] * (1.0 - fx) + fitness_map[r1, c1] * fx
    return float(top * (1.0 - fy) + bottom * fy)


def region_to_window(position_yx, region_center_yx, region_hw, map_cells: int, template_cells: int):
    """Fractional window index (float64[2]) of the window centred at frame position `position_yx`:
    the inverse of centre = region_center - R/2 + (a + T/2) R / M, per axis."""
    position_yx = np.asarray(position_yx, np.float64)
    region_center_yx = np.asarray(region_center_yx, np.float64)
    region_hw = np.asarray(region_hw, np.float64)
    return (position_yx - region_center_yx + region_hw / 2.0) * map_cells / region_hw - template_cells / 2.0


def extract_template(frame, center_yx, target_hw, template_cells: int, cell_size: int, color_table, kind: str,
                     frame_hw):
    """Template of the target box: the box resampled to template_cells cells per axis (one tap), then
    its template features. Returns float64[T, T, C]."""
    side = template_cells * cell_size
    patch = get_subwindow(frame, center_yx, target_hw, (side, side), 1, frame_hw)
    return template_features(patch, cell_size, color_table, kind)


class SearchPlan(NamedTuple):
    """Where one re-detection looks (frame pixels, float[2] each); see the JAX `SearchPlan`."""

    region_center_yx: np.ndarray  # centre of the region of search_factor target sizes per axis
    target_hw: np.ndarray         # target size: the template's box, the region's unit
    candidate_yx: np.ndarray      # the position the CF proposed, scored in the same map
    init_mean_yx: np.ndarray      # Gaussian initial moths (mfo_gaussian_init): their mean ...
    init_std_yx: np.ndarray       # ... and standard deviation per axis


class SearchResult(NamedTuple):
    center_yx: np.ndarray          # f64[2] best moth position
    best_fitness: np.ndarray       # float  its cosine similarity
    mean_fitness: np.ndarray       # float  mean fitness of the final moths (for a_ano)
    candidate_fitness: np.ndarray  # float  fitness of the position the CF proposed (same map)


def search(config: StapleConfig | StaticConfig, frame, template, plan: SearchPlan,
           draws: tuple[np.ndarray, np.ndarray, np.ndarray], color_table, frame_hw,
           params: TrackerParams | None = None) -> SearchResult:
    """One MFO re-detection over moth positions (y, x) in frame pixels; see the JAX `search`.

    The region (config.redetect_search_factor target sizes around plan.region_center_yx) is cropped with one
    tap to M * hog_cell_size pixels per axis and its template-feature map compared with `template` at every cell
    offset. Moths live in the box of window centres whose window stays inside the region, clipped to
    the frame: [max(c - h, 0), max(min(c + h, frame - 1), lower)], h = R/2 (1 - T/M). Initial moths:
    clip(init_mean + init_std z, box) (mfo_gaussian_init) or lower + (upper - lower) u; then reference.mfo.run
    with draws = (uniform_init01, normal_init, uniform_draws) and the spiral constant mfo_spiral_b (params' if
    given, else the config's)."""
    uniform_init01, normal_init, uniform_draws = draws
    # params=None: config is a StapleConfig (a StaticConfig has no numbers)
    spiral_b = cast(StapleConfig, config).mfo_spiral_b if params is None else float(params.mfo_spiral_b)
    cell_size = config.hog_cell_size
    template = np.asarray(template, np.float64)
    region_center_yx = np.asarray(plan.region_center_yx, np.float64)
    target_hw = np.asarray(plan.target_hw, np.float64)
    frame_hw = np.asarray(frame_hw, np.float64)
    t_cells = template.shape[0]
    m_cells = t_cells * config.redetect_search_factor
    region_hw = target_hw * config.redetect_search_factor
    side = m_cells * cell_size
    patch = get_subwindow(frame, region_center_yx, region_hw, (side, side), 1, frame_hw)
    fitness_map = cosine_fitness_map(template_features(patch, cell_size, color_table, config.template_kind), template)

    half = region_hw / 2.0 * (1.0 - t_cells / m_cells)
    lower = np.array([max(region_center_yx[a] - half[a], 0.0) for a in range(2)])
    upper = np.array([max(min(region_center_yx[a] + half[a], frame_hw[a] - 1.0), lower[a]) for a in range(2)])

    def fitness(position_yx):
        return lookup(fitness_map, region_to_window(position_yx, region_center_yx, region_hw, m_cells, t_cells))

    if config.mfo_gaussian_init:
        init_positions = mfo.gaussian_init(normal_init, plan.init_mean_yx, plan.init_std_yx, lower, upper)
    else:
        init_positions = mfo.uniform_init(uniform_init01, lower, upper)
    result = mfo.run(fitness, init_positions, uniform_draws, lower, upper, MFOStatic.from_config(config), spiral_b)
    return SearchResult(center_yx=np.asarray(result.best_position, np.float64),
                        best_fitness=np.float64(result.best_fitness),
                        mean_fitness=np.float64(result.mean_fitness),
                        candidate_fitness=np.float64(fitness(plan.candidate_yx)))
