"""NumPy twin of `jaxstaple.core.tracker` (float64, readable): the tracker's `init` and `step` for one sequence.

Same algorithm, names and signatures as the JAX module (whose docstring and field comments hold the
contract), built from the other twins only. `_translation` (shared by `locate` and
`redetect_phase`): crop the background patch at a position, CF response resampled to the search
window, colour centre likelihood, fixed or adaptive merge (reference.fusion; the adaptive weight
clipped to `fusion_weight_bounds`), first-index peak -> new position (clipped to the frame), APCE /
Fmax, and whether the patch has texture (`patch_has_texture`, with `skip_degenerate_frames`).
`locate`: that step at the last position and R (reference.confidence) & usable, with the frame's
sizes at the state's scale (`target_sizes`) handed on in `Located.sizes`. `finish`: DSST scale search
(`scale_search`; the scale kept while R = 0 when `freeze_scale_while_unreliable`), the sizes at the new
scale, then one update per model, each over its own part of the state, with learning rates scaled while
R = 0 as `unreliable_update` says: `update_cf`, `update_histograms`, `update_scale_filter`, the
confidence history, `update_template` and `update_motion_prior` (the reliable-frame anchor, smoothed
velocity and unreliable-run counter). Where the scale does not change, the scale samples of the search
are reused for the update (the same crops; the JAX side does the same under `lax.cond`). With
`skip_degenerate_frames`, a frame whose search patch has no texture keeps the whole old state but
frame_index and key, and reports the old box and centre (the JAX side computes everything and selects;
the twin takes the old values).

With `config.redetection`: `init` extracts the template (reference.redetect.extract_template);
`step` calls `redetect_phase` when `wants_redetection` (R = 0 on a usable frame); it runs MFO
(reference.redetect.search) around `search_prior` (the paper's constant-velocity prediction, or with
`redetect_motion_prior` the last reliable centre moved on by the reliable-frame velocity, with a
widening sigma) and accepts its box by the same rule (fitness margins, `redetect_min_unreliable`, and
with `redetect_verify` the translation step re-run at the candidate passing R and beating the
current merged peak, its own peak then the new position); `update_template` updates the running
true-match fitness on reliable frames and the template every `template_interval` frames (a_sta when
R = 1, a_ano after a re-detection).

With `config.bacf` (method.md §11): the translation step crops the square BACF window (`_bacf_window`), solves
the filter from the feature model held in `cf_num_f` (`_bacf_filter`, reference.bacf.solve) and detects with
it over the whole window, the colour centre likelihood over the same window; `finish` blends the window's
features into the model at bacf_learning_rate (`update_cf`); the colour model still learns Staple's patch.

Keys and random draws. The PRNG key (u32[2], raw `jax.random.PRNGKey` data; default the two zero
words of PRNGKey(0)) is carried exactly as on the JAX side: `locate` splits it,
`key, frame_key = split(state.key)`, `Located.key = [key, frame_key]`, and `finish` stores `key`
back. `split` is mirrored in plain integer arithmetic (`_threefry2x32`, `_split`): JAX's threefry2x32
hash and its split under `jax_threefry_partitionable=True`, the default since JAX 0.5 (the parity
tests check it against `jax.random.split`). The MFO draws themselves (jax.random.uniform / normal)
are not mirrored: `redetect_phase` and `step` take them from their `draw_fn` argument,
`draw_fn(frame_key, params) -> (uniform_init01 [N, 2], normal_init [N, 2], uniform_draws [K, N, 2])`
(params: the config's MFOStatic), where frame_key = `located.key[1]` (u32[2]) is the key the JAX side's
`mfo_draws` splits into k_init, k_normal, k_iter = split(frame_key, 3) before calling
mfo.draw_init_uniform / draw_init_normal / draw_uniform. To reproduce the JAX tracker, pass a draw_fn
that returns JAX's `jaxstaple.core.tracker.mfo_draws(frame_key, params)` (the parity tests do). The default,
this module's `mfo_draws`, splits the frame key the same way and draws from NumPy generators seeded with
the subkeys: a reproducible twin on its own, but not JAX's numbers.

Configs. Every function takes `config` and, last, `params` as on the JAX side: a StapleConfig alone, or
a StaticConfig (or StapleConfig) with a TrackerParams whose numbers replace the config's
(`StapleConfig.from_parts`: the twin then computes with the float32 values as Python floats). No jit
here, so nothing is static or traced; the split only keeps the two sides' signatures one.

States are NamedTuples with the JAX field names holding float64 / complex128 NumPy arrays and
Python scalars as NumPy scalars.
"""
from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from ..core.config import StapleConfig
from ..core.features.channels import num_template_channels
from ..core.schedules import MFOStatic
from . import bacf, confidence, dcf, fusion, mfo, redetect, scale
from .features import histogram
from .features.translation import translation_features
from .subwindow import get_subwindow

__all__ = ["TrackerState", "StepOutput", "Located", "TargetSizes", "ScaleSearch", "init", "step", "locate",
           "redetect_phase", "finish", "target_sizes", "scale_search", "scale_training_samples",
           "all_training_samples", "update_cf", "update_histograms",
           "update_scale_filter", "update_template", "update_motion_prior", "box_to_center", "center_to_box",
           "areas", "mfo_static", "mfo_draws", "template_ano_rate", "patch_has_texture", "wants_redetection",
           "search_prior", "search_center", "motion_consistent", "learns_normally"]

_MASK32 = 0xFFFFFFFF
_THREEFRY_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_THREEFRY_PARITY = 0x1BD11BDA


def _rotate_left(x: int, d: int) -> int:
    return ((x << d) | (x >> (32 - d))) & _MASK32


def _threefry2x32(key, x0: int, x1: int):
    """Threefry-2x32 (20 rounds, Salmon et al. 2011) of the counter (x0, x1) under key (k0, k1), as JAX
    computes it: key schedule (k0, k1, k0 ^ k1 ^ 0x1BD11BDA), 5 groups of 4 rounds with the rotation
    sets alternating, key injection plus the group number after each group. Returns two Python ints."""
    k0, k1 = int(key[0]), int(key[1])
    schedule = (k0, k1, k0 ^ k1 ^ _THREEFRY_PARITY)
    x0 = (x0 + schedule[0]) & _MASK32
    x1 = (x1 + schedule[1]) & _MASK32
    for group in range(5):
        for rotation in _THREEFRY_ROTATIONS[group % 2]:
            x0 = (x0 + x1) & _MASK32
            x1 = _rotate_left(x1, rotation) ^ x0
        x0 = (x0 + schedule[(group + 1) % 3]) & _MASK32
        x1 = (x1 + schedule[(group + 2) % 3] + group + 1) & _MASK32
    return x0, x1


def _split(key, num: int = 2):
    """`jax.random.split(key, num)` of a raw u32[2] key (partitionable threefry: subkey i is the hash of
    the 64-bit counter i, high word first). Returns uint32[num, 2]."""
    return np.array([_threefry2x32(key, i >> 32, i & _MASK32) for i in range(num)], np.uint32)


def mfo_draws(frame_key, static: MFOStatic):
    """The default `draw_fn`: split `frame_key` into (k_init, k_normal, k_iter) as the JAX `mfo_draws`
    does, and draw from NumPy generators seeded with those subkeys (reference.mfo.draw_*). Reproducible,
    but not the numbers jax.random gives. Returns (uniform_init01 f64[N, 2], normal_init f64[N, 2],
    uniform_draws f64[K, N, 2])."""
    k_init, k_normal, k_iter = (np.random.default_rng([int(w) for w in k]) for k in _split(frame_key, 3))
    return (mfo.draw_init_uniform(k_init, static, 2), mfo.draw_init_normal(k_normal, static, 2),
            mfo.draw_uniform(k_iter, static, 2))


class TrackerState(NamedTuple):
    """State of one sequence; shapes as the JAX TrackerState, f64 = float64, c128 = complex128."""

    center_yx: np.ndarray         # f64[2]
    prev_center_yx: np.ndarray    # f64[2]
    base_target_hw: np.ndarray    # f64[2]
    scale_factor: np.ndarray      # f64[]
    min_scale_factor: np.ndarray  # f64[]
    max_scale_factor: np.ndarray  # f64[]
    norm_target_hw: np.ndarray    # f64[2]
    cf_labels_f: np.ndarray       # c128[h, wf]
    cf_num_f: np.ndarray          # c128[C, h, wf]
    cf_den_f: np.ndarray          # f64[h, wf]
    fg_hist: np.ndarray           # f64[NB]
    bg_hist: np.ndarray           # f64[NB]
    grey: np.bool_                # bool[]
    scale_num_f: np.ndarray       # c128[D, sf]
    scale_den_f: np.ndarray       # f64[sf]
    w_pwp: np.ndarray             # f64[]
    apce_sum: np.ndarray          # f64[]
    fmax_sum: np.ndarray          # f64[]
    history_count: np.ndarray     # int64[]
    template: np.ndarray          # f64[T, T, CT] (re-detection off: f64[1, 1, CT] unused placeholder)
    match_fitness: np.ndarray     # f64[] running true-match fitness (re-detection off: stays 1)
    unreliable_run: np.ndarray    # int64[] consecutive unreliable frames up to the last one (0: reliable)
    anchor_center_yx: np.ndarray  # f64[2] centre on the last reliable frame (or accepted re-detection)
    anchor_velocity_yx: np.ndarray  # f64[2] smoothed per-frame motion over reliable frames
    frame_index: np.ndarray       # int64[]
    key: np.ndarray               # u32[2] raw PRNG key, split every frame as on the JAX side
    frame_hw: np.ndarray          # f64[2]
    frame_hw_marker: np.ndarray   # f64[0, H, W]


class StepOutput(NamedTuple):
    """Per-frame result of `step`."""

    box_xywh: np.ndarray          # f64[4]
    center_yx: np.ndarray         # f64[2]
    reliable: np.bool_            # bool[]
    apce: np.ndarray              # f64[]
    fmax: np.ndarray              # f64[]
    w_pwp: np.ndarray             # f64[]
    redetected: np.bool_          # bool[]
    redetect_accepted: np.bool_    # bool[]
    mfo_fitness: np.ndarray       # f64[] (NaN: MFO did not run)
    match_fitness: np.ndarray     # f64[]
    scale_index: np.ndarray       # int64[]
    response_peak: np.ndarray     # f64[]
    candidate_center_yx: np.ndarray  # f64[2] the translation step's own position (before re-detection)
    usable: np.bool_              # bool[] False: the search patch had no texture; nothing moved or learned


class TargetSizes(NamedTuple):
    """The frame's sizes at one scale factor (`target_sizes`)."""

    target_hw: np.ndarray         # f64[2] round(base_target_hw * scale_factor)
    bg_area: np.ndarray           # f64[2]
    fg_area: np.ndarray           # f64[2]
    factor_yx: np.ndarray         # f64[2] norm_bg_hw / bg_area


class ScaleSearch(NamedTuple):
    """What the DSST scale search found (`scale_search`)."""

    scale_factor: np.ndarray      # f64[] the new scale factor
    scale_index: np.ndarray       # int64[]
    samples: np.ndarray | None    # f64[D, S] the search's samples at the state's scale (None: no scale adaptation)
    features: np.ndarray | None = None  # f64[D, S] the same before the window over scales (None: no scale adaptation)


class Located(NamedTuple):
    """What `locate` hands to `redetect_phase` and `finish`."""

    center_yx: np.ndarray         # f64[2]
    reliable: np.bool_            # bool[]
    apce: np.ndarray              # f64[]
    fmax: np.ndarray              # f64[]
    w_pwp: np.ndarray             # f64[]
    w_pwp_next: np.ndarray        # f64[]
    response_peak: np.ndarray     # f64[]
    redetected: np.bool_          # bool[]
    redetect_accepted: np.bool_    # bool[]
    mfo_fitness: np.ndarray       # f64[]
    mfo_mean_fitness: np.ndarray  # f64[]
    key: np.ndarray               # u32[2, 2] split(state.key): [next state key, this frame's key]
    candidate_center_yx: np.ndarray  # f64[2] the translation step's own position (kept through re-detection)
    usable: np.bool_              # bool[] the search patch has texture (see `patch_has_texture`)
    sizes: TargetSizes            # the frame's sizes at the state's scale factor
    bacf_filter_f: np.ndarray | None = None  # c128[C, TB, TB // 2 + 1] with bacf: this frame's filter


_FROM_LOCATED = tuple(f for f in StepOutput._fields if f in Located._fields)   # copied into StepOutput


def box_to_center(box_xywh):
    """(x, y, w, h) -> (center_yx = (y + h/2 - 0.5, x + w/2 - 0.5), target_hw = (h, w)), float64[2] each."""
    x, y, w, h = (float(v) for v in box_xywh)
    return np.array([y + h / 2.0 - 0.5, x + w / 2.0 - 0.5]), np.array([h, w])


def center_to_box(center_yx, target_hw):
    """Inverse of `box_to_center`: float64[4] (x, y, w, h)."""
    cy, cx = float(center_yx[0]), float(center_yx[1])
    h, w = float(target_hw[0]), float(target_hw[1])
    return np.array([cx + 0.5 - w / 2.0, cy + 0.5 - h / 2.0, w, h])


def _config(config, params) -> StapleConfig:
    """The StapleConfig to compute with: `config` itself, or its static part with `params`' numbers."""
    if params is None:
        if not isinstance(config, StapleConfig):
            raise TypeError("a StaticConfig carries no numbers: pass params= (StapleConfig.params())")
        return config
    return StapleConfig.from_parts(config, params)


def _round(x):
    """MATLAB round for the non-negative sizes rounded here (docs/conventions.md)."""
    return math.floor(x + 0.5)


def areas(target_hw, frame_hw, inner_padding: float, search_padding: float = 1.0):
    """Staple's bg_area and fg_area (initializeAllAreas.m), axis by axis: bg = round(t + search_padding avg_dim), at
    most frame - 1, made t's parity (at least 2); fg = round(t - inner_padding avg_dim), made bg's
    parity (at least 1). Returns (float64[2], float64[2])."""
    avg_dim = (float(target_hw[0]) + float(target_hw[1])) / 2.0
    bg, fg = [], []
    for t, n in zip((float(v) for v in target_hw), (float(v) for v in frame_hw)):
        b = min(_round(t + search_padding * avg_dim), n - 1)
        b = max(b - (b - t) % 2, 2.0)
        f = _round(t - avg_dim * inner_padding)
        f = max(f + (b - f) % 2, 1.0)
        bg.append(b)
        fg.append(f)
    return np.array(bg, np.float64), np.array(fg, np.float64)


def _patch_features(config, geometry, frame, frame_hw, center_yx, bg_area):
    """The background patch at `center_yx` and its translation features under the CF's Hann window."""
    patch = get_subwindow(frame, center_yx, bg_area, geometry.norm_bg_hw, config.subwindow_taps, frame_hw)
    window = dcf.hann_window(*geometry.cf_response_hw)
    return patch, translation_features(patch, config.hog_cell_size) * window[:, :, None]


def _bacf_window(config, geometry, target_hw):
    """(side, scale): the square BACF window's side in frame pixels, bacf_search_factor * sqrt(h w), and its
    patch pixels per frame pixel, bacf_patch_hw / side. Python floats."""
    side = float(config.bacf_search_factor) * math.sqrt(float(target_hw[0]) * float(target_hw[1]))
    return side, geometry.bacf_patch_hw[0] / side


def _bacf_features(config, geometry, frame, frame_hw, center_yx, target_hw):
    """The BACF window's patch, its Hann-windowed translation features [TB, TB, C] and its scale."""
    side, scale_b = _bacf_window(config, geometry, target_hw)
    patch = get_subwindow(frame, center_yx, np.array([side, side]), geometry.bacf_patch_hw, config.subwindow_taps,
                          frame_hw)
    window = dcf.hann_window(geometry.bacf_cells, geometry.bacf_cells)
    return patch, translation_features(patch, config.hog_cell_size) * window[:, :, None], scale_b


def _bacf_filter(config, geometry, state, sizes: TargetSizes, params=None):
    """The filter of the state's feature model (cf_num_f) by bacf_admm_iters ADMM steps, its support the
    target box in window cells, scaled to a unit peak on the model (`bacf.unit_peak`); see the JAX
    `_bacf_filter`. complex128[C, TB, TB // 2 + 1]."""
    config = _config(config, params)
    if config.bacf_reliability:
        support = np.asarray(state.cf_den_f, np.float64)
    else:
        support = _bacf_box(config, geometry, sizes.target_hw)
    filter_f = bacf.solve(state.cf_num_f, state.cf_labels_f, support, config.bacf_lambda, config.bacf_mu0,
                          config.bacf_beta, config.bacf_mu_max, config.bacf_admm_iters)
    return bacf.unit_peak(filter_f, state.cf_num_f)


def _bacf_box(config, geometry, target_hw):
    """The target box in cells of the BACF window, as a 0 / 1 mask float64[TB, TB] (`bacf.support_mask`)."""
    _, scale_b = _bacf_window(config, geometry, target_hw)
    return bacf.support_mask(geometry.bacf_cells, np.asarray(target_hw, np.float64) * scale_b / config.hog_cell_size)


def _bacf_reliable_support(config, geometry, patch_b, grey, fg_hist, bg_hist, target_hw):
    """The box's cells whose mean colour likelihood over the BACF window reaches the threshold, or the whole
    box when fewer than min_fill of its cells do; see the JAX `_bacf_reliable_support`. float64[TB, TB]."""
    box = _bacf_box(config, geometry, target_hw)
    likelihood = histogram.likelihood_map(histogram.bin_indices(patch_b, config.n_bins, grey), fg_hist, bg_hist)
    tb, cell = geometry.bacf_cells, config.hog_cell_size
    cell_mean = np.asarray(likelihood, np.float64).reshape(tb, cell, tb, cell).mean(axis=(1, 3))
    reliable = box * (cell_mean >= config.bacf_reliability_threshold)
    return reliable if reliable.sum() >= config.bacf_reliability_min_fill * box.sum() else box


def _histograms(config, geometry, patch, grey, sizes: TargetSizes):
    """New (fg, bg) histograms: fg inside the fg box, bg outside the target box (patch pixels)."""
    indices = histogram.bin_indices(patch, config.n_bins, grey)
    num_bins_total = config.n_bins ** 3
    fg_mask = histogram.box_mask(geometry.norm_bg_hw, sizes.fg_area * sizes.factor_yx)
    bg_mask = 1.0 - histogram.box_mask(geometry.norm_bg_hw, sizes.target_hw * sizes.factor_yx)
    return (histogram.compute_histogram(indices, fg_mask, num_bins_total),
            histogram.compute_histogram(indices, bg_mask, num_bins_total))


def mfo_static(config) -> MFOStatic:
    """The static MFO sizes and tau flavour of a config (the shared `jaxstaple.core.schedules.MFOStatic`; the
    spiral constant b is a number of the config, as on the JAX side)."""
    return MFOStatic.from_config(config)


def template_ano_rate(mean_fitness, gammas):
    """a_ano = g1 / (1 + g2 exp(g3 (mean_fitness - g4))) (method.md §4.2), a Python float."""
    g1, g2, g3, g4 = (float(g) for g in gammas)
    return g1 / (1.0 + g2 * math.exp(g3 * (float(mean_fitness) - g4)))


def _template(config, frame, frame_hw, center_yx, target_hw, color_table):
    return redetect.extract_template(frame, center_yx, target_hw, config.template_cells, config.hog_cell_size,
                                     color_table, config.template_kind, frame_hw)


def _check_color_table(config, color_table):
    """The Color Names table is needed by the 42-dim template only, i.e. only with re-detection on."""
    if config.needs_color_table and color_table is None:
        raise ValueError("template_kind 'cn_grey_hog' with redetection needs a Color Names table: pass "
                         "color_table (jaxstaple.core.features.color_names_table.load_color_names(...).table)")


def target_sizes(config, geometry, base_target_hw, scale_factor, frame_hw, params=None) -> TargetSizes:
    """The rounded target size at `scale_factor`, its (bg_area, fg_area), and the patch-to-normalised factor;
    see the JAX `target_sizes`."""
    config = _config(config, params)
    target_hw = np.array([max(_round(float(v) * float(scale_factor)), 1.0) for v in base_target_hw], np.float64)
    bg_area, fg_area = areas(target_hw, frame_hw, config.inner_padding, config.search_padding)
    return TargetSizes(target_hw=target_hw, bg_area=bg_area, fg_area=fg_area,
                       factor_yx=np.asarray(geometry.norm_bg_hw, np.float64) / bg_area)


def init(config, geometry, frame, box_xywh, key=None, frame_hw=None, color_table=None, params=None) -> TrackerState:
    """Train every model on the first frame (uint8[H, W, 3]); see the JAX `init`. Returns TrackerState."""
    config = _config(config, params)
    _check_color_table(config, color_table)
    frame = np.asarray(frame)
    if key is None:
        key = np.zeros(2, np.uint32)  # the data of jax.random.PRNGKey(0)
    if frame_hw is None:
        frame_hw = frame.shape[:2]
    frame_hw = np.asarray(frame_hw, np.float64)
    center_yx, target_hw = box_to_center(box_xywh)
    center_yx = np.clip(center_yx, 0.0, np.asarray(frame_hw, np.float64) - 1)
    target_hw = np.array([max(_round(t), 1.0) for t in target_hw], np.float64)
    sizes = target_sizes(config, geometry, target_hw, 1.0, frame_hw)
    norm_target_hw = target_hw * sizes.factor_yx
    # Staple's scale bounds: at least 5 px of background, at most the frame
    step_log = math.log(config.scale_step)
    min_scale_factor = config.scale_step ** math.ceil(math.log(max(5.0 / sizes.bg_area)) / step_log)
    max_scale_factor = config.scale_step ** math.floor(math.log(min(frame_hw / target_hw)) / step_log)
    patch, feats = _patch_features(config, geometry, frame, frame_hw, center_yx, sizes.bg_area)
    if config.bacf:   # BACF: the label over the window's cells (sigma from the target's cells), model = frame 0
        patch_b, feats_b, scale_b = _bacf_features(config, geometry, frame, frame_hw, center_yx, target_hw)
        cells = target_hw * scale_b / config.hog_cell_size
        sigma = math.sqrt(cells[0] * cells[1]) * config.output_sigma_factor
        labels_f = dcf.gaussian_labels_f((geometry.bacf_cells, geometry.bacf_cells), sigma)
        cf_num_f, cf_den_f = bacf.features_f(feats_b), np.zeros((1, 1))
    else:
        sigma = math.sqrt(norm_target_hw[0] * norm_target_hw[1]) * config.output_sigma_factor / config.hog_cell_size
        labels_f = dcf.gaussian_labels_f(geometry.cf_response_hw, sigma)
        cf_num_f, cf_den_f = dcf.train(feats, labels_f)
    grey = bool(np.all(patch[:, :, 0] == patch[:, :, 1]) and np.all(patch[:, :, 1] == patch[:, :, 2]))
    fg_hist, bg_hist = _histograms(config, geometry, patch, grey, sizes)
    if config.bacf_reliability:
        cf_den_f = _bacf_reliable_support(config, geometry, patch_b, grey, fg_hist, bg_hist, target_hw)
    samples = scale.scale_samples(config, geometry, frame, center_yx, target_hw, 1.0, frame_hw)
    scale_num_f, scale_den_f = scale.train(samples, scale.scale_labels_f(config.num_scales, config.scale_sigma_factor))
    if config.redetection:
        template = _template(config, frame, frame_hw, center_yx, target_hw, color_table)
    else:   # unused placeholder, as on the JAX side
        template = np.zeros((1, 1, num_template_channels(config.template_kind)))
    return TrackerState(
        center_yx=center_yx, prev_center_yx=center_yx.copy(), base_target_hw=target_hw,
        scale_factor=np.float64(1.0), min_scale_factor=np.float64(min_scale_factor),
        max_scale_factor=np.float64(max_scale_factor), norm_target_hw=norm_target_hw, cf_labels_f=labels_f,
        cf_num_f=cf_num_f, cf_den_f=cf_den_f, fg_hist=fg_hist, bg_hist=bg_hist, grey=np.bool_(grey),
        scale_num_f=scale_num_f, scale_den_f=scale_den_f, w_pwp=np.float64(config.initial_pwp_weight),
        apce_sum=np.float64(0.0), fmax_sum=np.float64(0.0), history_count=np.int64(0),
        template=template, match_fitness=np.float64(1.0), unreliable_run=np.int64(0),
        anchor_center_yx=center_yx.copy(), anchor_velocity_yx=np.zeros(2), frame_index=np.int64(0),
        key=np.asarray(key, np.uint32), frame_hw=frame_hw, frame_hw_marker=np.zeros((0,) + tuple(frame.shape[:2])))


def patch_has_texture(patch, min_std: float):
    """False for a patch without texture (a black, white or constant frame): the population standard
    deviation of its grey level (the mean over the 3 channels, 0..255) is below `min_std`. np.bool_."""
    grey = np.mean(np.asarray(patch, np.float64), axis=-1)
    return np.bool_(float(np.std(grey)) >= min_std)


class _Translation(NamedTuple):
    center_yx: np.ndarray     # f64[2] the merged response's peak as a frame position
    apce: np.ndarray          # f64[]  of the CF response
    fmax: np.ndarray          # f64[]
    peak: np.ndarray          # f64[]  maximum of the merged response
    w_next: np.ndarray        # f64[]  adaptive fusion weight for the next frame
    usable: np.bool_          # bool[] the patch had texture


def _translation(config, geometry, state: TrackerState, frame, center_yx, sizes: TargetSizes,
                 filter_f=None) -> _Translation:
    """Staple's translation step around `center_yx` with the current models (`sizes` at the state's scale);
    with `bacf` the BACF filter `filter_f` and the colour likelihood over its window; see the JAX `_translation`."""
    frame = np.asarray(frame)
    frame_hw = state.frame_hw
    center_yx = np.asarray(center_yx, np.float64)
    if config.bacf:
        patch, feats, scale_b = _bacf_features(config, geometry, frame, frame_hw, center_yx, sizes.target_hw)
        delta_hw, factor_yx = geometry.bacf_delta_hw, np.array([scale_b, scale_b])
        response_cf = bacf.detect(filter_f, feats)
        pwp_target_hw = np.asarray(sizes.target_hw, np.float64) * scale_b
    else:
        patch, feats = _patch_features(config, geometry, frame, frame_hw, center_yx, sizes.bg_area)
        delta_hw, factor_yx = geometry.norm_delta_hw, sizes.factor_yx
        response_cf = dcf.detect(state.cf_num_f, state.cf_den_f, feats, config.lambda_)
        pwp_target_hw = state.norm_target_hw
    response_cf = dcf.search_window_response(response_cf, delta_hw, config.hog_cell_size)
    likelihood = histogram.likelihood_map(histogram.bin_indices(patch, config.n_bins, state.grey),
                                          state.fg_hist, state.bg_hist)
    response_pwp = histogram.center_likelihood(likelihood, pwp_target_hw, delta_hw)

    apce_cf, fmax_cf = confidence.apce(response_cf), confidence.fmax(response_cf)
    w_used = float(state.w_pwp)
    w_next = w_used
    if config.adaptive_fusion:
        w_raw = fusion.raw_pwp_weight(confidence.fmax(response_pwp), confidence.apce(response_pwp), fmax_cf, apce_cf)
        w_next = fusion.update_pwp_weight(w_used, w_raw, delta=config.fusion_delta)
        lo, hi = (float(b) for b in config.fusion_weight_bounds)
        w_next = min(max(w_next, lo), hi)   # as jnp.clip
    response = fusion.fuse(response_cf, response_pwp, w_used)
    peak_row, peak_col = np.unravel_index(int(np.argmax(response)), response.shape)  # first in C order
    dh, dw = delta_hw
    displacement = np.array([peak_row - (dh - 1) / 2.0, peak_col - (dw - 1) / 2.0])
    moved = center_yx + displacement / factor_yx
    moved = np.array([min(max(moved[a], 0.0), frame_hw[a] - 1.0) for a in range(2)])  # stay on the frame
    usable = patch_has_texture(patch, config.degenerate_std) if config.skip_degenerate_frames else np.bool_(True)
    return _Translation(center_yx=moved, apce=np.float64(apce_cf), fmax=np.float64(fmax_cf),
                        peak=np.float64(response.max()), w_next=np.float64(w_next), usable=np.bool_(usable))


def locate(config, geometry, state: TrackerState, frame, params=None) -> Located:
    """Phase 1: translation estimate and its confidence; see the JAX `locate`. R is the reliability test
    AND `usable` (a frame without texture is never reliable; `finish` then keeps the state)."""
    config = _config(config, params)
    sizes = target_sizes(config, geometry, state.base_target_hw, state.scale_factor, state.frame_hw)
    filter_f = _bacf_filter(config, geometry, state, sizes) if config.bacf else None
    tr = _translation(config, geometry, state, frame, search_center(config, state), sizes, filter_f)
    reliable = confidence.reliability(tr.apce, tr.fmax, state.apce_sum, state.fmax_sum, state.history_count,
                                      config.lambda_apce, config.lambda_f) and bool(tr.usable)
    key, frame_key = _split(state.key)   # as jax.random.split on the JAX side
    return Located(center_yx=tr.center_yx, reliable=np.bool_(reliable), apce=tr.apce, fmax=tr.fmax,
                   w_pwp=np.float64(state.w_pwp), w_pwp_next=tr.w_next, response_peak=tr.peak,
                   redetected=np.bool_(False), redetect_accepted=np.bool_(False), mfo_fitness=np.float64(np.nan),
                   mfo_mean_fitness=np.float64(np.nan), key=np.stack([key, frame_key]),
                   candidate_center_yx=tr.center_yx.copy(), usable=tr.usable, sizes=sizes, bacf_filter_f=filter_f)


def search_center(config, state: TrackerState, params=None):
    """Where `locate` crops its search patch (f64[2]); see the JAX `search_center`: the last centre, or with
    `motion_search` centre + search_velocity_gain * anchor_velocity_yx, clipped to the frame."""
    config = _config(config, params)
    center = np.asarray(state.center_yx, np.float64)
    if not config.motion_search:
        return center
    frame_hw = np.asarray(state.frame_hw, np.float64)
    moved = center + config.search_velocity_gain * np.asarray(state.anchor_velocity_yx, np.float64)
    return np.array([min(max(moved[a], 0.0), frame_hw[a] - 1.0) for a in range(2)])


def motion_consistent(config, state: TrackerState, center_yx, target_hw, params=None):
    """Whether a re-detected centre is within redetect_motion_radius * growth * sqrt(h w) of `search_prior`'s
    prediction (np.bool_); see the JAX `motion_consistent`. True without `redetect_motion_gate`."""
    config = _config(config, params)
    if not config.redetect_motion_gate:
        return np.bool_(True)
    predicted, growth = search_prior(config, state)
    target_hw = np.asarray(target_hw, np.float64)
    radius = config.redetect_motion_radius * float(growth) * math.sqrt(target_hw[0] * target_hw[1])
    d = np.asarray(center_yx, np.float64) - predicted
    return np.bool_(d[0] ** 2 + d[1] ** 2 <= radius ** 2)


def wants_redetection(located: Located):
    """R = 0 on a frame with texture: the frames `redetect_phase` runs on. np.bool_ (elementwise, like
    the JAX side, for flags with a leading batch axis)."""
    return np.logical_and(np.logical_not(located.reliable), located.usable)


def search_prior(config, state: TrackerState, params=None):
    """Where the lost target is expected this frame: (centre f64[2] clipped to the frame, sigma scale f64[]).

    Default (the paper): P_{t-1} + v (P_{t-1} - P_{t-2}), scale 1. With `redetect_motion_prior`:
    anchor + anchor_velocity * lost, lost = min(unreliable_run + 1, redetect_max_coast), scale
    min(1 + redetect_sigma_growth * lost, redetect_sigma_max_growth)."""
    config = _config(config, params)
    frame_hw = np.asarray(state.frame_hw, np.float64)
    if config.redetect_motion_prior:
        lost = float(min(int(state.unreliable_run) + 1, config.redetect_max_coast))
        moved = np.asarray(state.anchor_center_yx, np.float64) + np.asarray(state.anchor_velocity_yx, np.float64) * lost
        growth = min(1.0 + config.redetect_sigma_growth * lost, config.redetect_sigma_max_growth)
    else:
        center = np.asarray(state.center_yx, np.float64)
        moved = center + config.mfo_velocity_factor * (center - np.asarray(state.prev_center_yx, np.float64))
        growth = 1.0
    return np.array([min(max(moved[a], 0.0), frame_hw[a] - 1.0) for a in range(2)]), np.float64(growth)


def redetect_phase(config, geometry, state: TrackerState, frame, located: Located, color_table=None,
                   draw_fn=None, params=None) -> Located:
    """Phase 2: MFO re-detection around the predicted position (method.md §4); see the JAX `redetect_phase`.
    Always searches when called (`step` calls it only when `wants_redetection`). The draws are
    draw_fn(located.key[1], mfo_static(config)), default this module's `mfo_draws`."""
    config = _config(config, params)
    frame = np.asarray(frame)
    target_hw = np.asarray(located.sizes.target_hw, np.float64)
    draws = (draw_fn or mfo_draws)(np.asarray(located.key, np.uint32)[1], mfo_static(config))
    predicted, growth = search_prior(config, state)
    use_prior = config.mfo_gaussian_init or config.redetect_motion_prior
    plan = redetect.SearchPlan(
        region_center_yx=predicted if use_prior else np.asarray(state.center_yx, np.float64), target_hw=target_hw,
        candidate_yx=located.center_yx, init_mean_yx=predicted,
        init_std_yx=config.mfo_sigma_factor * float(growth) * target_hw)
    result = redetect.search(config, frame, state.template, plan, draws, color_table, state.frame_hw)
    # accept only a box that beats the CF position in the same map, reaches redetect_min_ratio of
    # what the tracked target scored on reliable frames, and comes after redetect_min_unreliable
    # unreliable frames in a row (this one included)
    best = float(result.best_fitness)
    accept = (best > float(result.candidate_fitness) + config.redetect_accept_margin
              and best > config.redetect_min_ratio * float(state.match_fitness)
              and int(state.unreliable_run) + 1 >= config.redetect_min_unreliable)
    new_center = np.asarray(result.center_yx, np.float64)
    if config.redetect_verify:
        # the translation step re-run at the candidate (computed whether or not the rules above hold,
        # as on the JAX side) must itself pass the R test and beat the current merged peak; its peak
        # is then the new position
        check = _translation(config, geometry, state, frame, result.center_yx, located.sizes, located.bacf_filter_f)
        confident = confidence.reliability(check.apce, check.fmax, state.apce_sum, state.fmax_sum,
                                           state.history_count, config.lambda_apce, config.lambda_f)
        accept = accept and confident and float(check.peak) > float(located.response_peak)
        new_center = check.center_yx
    accept = accept and bool(motion_consistent(config, state, new_center, target_hw))
    center_yx = np.array(new_center if accept else located.center_yx, np.float64)
    return located._replace(center_yx=center_yx, redetected=np.bool_(True), redetect_accepted=np.bool_(accept),
                            mfo_fitness=np.float64(best), mfo_mean_fitness=np.float64(result.mean_fitness))


def _learning_rate_multiplier(config, reliable) -> float:
    """Factor on every model's learning rate: 1 while R = 1; while R = 0, 0 with "freeze",
    unreliable_lr_factor with "slow", 1 with "normal" (`unreliable_update`, OPEN in method.md §1 step 5)."""
    if not bool(reliable) and config.unreliable_update == "freeze":
        return 0.0
    if not bool(reliable) and config.unreliable_update == "slow":
        return config.unreliable_lr_factor
    return 1.0


def learns_normally(config, state: TrackerState, located: Located, params=None):
    """Whether the models learn at the full rate this frame (np.bool_): R, or with `consistent_learning` R's
    test at learn_lambda_apce / learn_lambda_f on a usable frame without an accepted jump; see the JAX
    `learns_normally`."""
    config = _config(config, params)
    if not config.consistent_learning:
        return np.bool_(located.reliable)
    steady = confidence.reliability(located.apce, located.fmax, state.apce_sum, state.fmax_sum, state.history_count,
                                    config.learn_lambda_apce, config.learn_lambda_f)
    return np.bool_(bool(located.reliable) or (bool(steady) and bool(located.usable)
                                               and not bool(located.redetect_accepted)))


def scale_search(config, geometry, state: TrackerState, frame, located: Located, params=None) -> ScaleSearch:
    """DSST scale search at the located position; see the JAX `scale_search`. The first index wins a tie."""
    config = _config(config, params)
    scale_factor = float(state.scale_factor)
    if not config.scale_adaptation:
        return ScaleSearch(scale_factor=np.float64(scale_factor), scale_index=np.int64(config.num_scales // 2),
                           samples=None, features=None)
    center_yx = np.asarray(located.center_yx, np.float64)
    features = scale.scale_samples(config, geometry, np.asarray(frame), center_yx, state.base_target_hw, scale_factor,
                                   state.frame_hw, windowed=False)
    samples = features * scale.scale_window(config.num_scales)[None]
    scale_index = int(np.argmax(scale.detect(state.scale_num_f, state.scale_den_f, samples, config.lambda_)))
    if config.freeze_scale_while_unreliable and not bool(located.reliable):   # an unreliable estimate is not trusted
        scale_index = config.num_scales // 2
    factor = scale.scale_factors(config.num_scales, config.scale_step)[scale_index]
    new_factor = min(max(scale_factor * factor, float(state.min_scale_factor)), float(state.max_scale_factor))
    return ScaleSearch(scale_factor=np.float64(new_factor), scale_index=np.int64(scale_index), samples=samples,
                       features=features)


def all_training_samples(config, geometry, state: TrackerState, frame, located: Located, search: ScaleSearch, p):
    """The S scale samples at the new scale factor, at the located centre, every one extracted. f64[D, S]."""
    return scale.scale_samples(config, geometry, np.asarray(frame), np.asarray(located.center_yx, np.float64),
                               state.base_target_hw, float(search.scale_factor), state.frame_hw)


def scale_training_samples(config, geometry, state: TrackerState, frame, located: Located, search: ScaleSearch,
                           params=None):
    """The scale update's samples: (samples f64[D, S], complete). The twin extracts them all (the JAX function
    reuses the search's columns of the same pixel size, bit for bit the same crops), so it is always complete;
    (None, True) without scale adaptation."""
    config = _config(config, params)
    if not config.scale_adaptation or search.features is None:
        return None, np.bool_(True)
    return all_training_samples(config, geometry, state, frame, located, search, params), np.bool_(True)


def update_cf(config, state: TrackerState, feats, lr_mult, params=None):
    """The correlation filter learns the new features at learning_rate_cf * lr_mult: (cf_num_f, cf_den_f).
    With `bacf`: the feature model learns the window's features at bacf_learning_rate * lr_mult."""
    config = _config(config, params)
    if config.bacf:
        return bacf.update_model(state.cf_num_f, feats, config.bacf_learning_rate * float(lr_mult)), state.cf_den_f
    new_num_f, new_den_f = dcf.train(feats, state.cf_labels_f)
    return dcf.update(state.cf_num_f, state.cf_den_f, new_num_f, new_den_f, config.learning_rate_cf * float(lr_mult))


def update_histograms(config, geometry, state: TrackerState, patch, sizes: TargetSizes, lr_mult, params=None):
    """The colour model learns the patch's fg / bg histograms at learning_rate_pwp * lr_mult: (fg_hist, bg_hist)."""
    config = _config(config, params)
    new_fg, new_bg = _histograms(config, geometry, patch, state.grey, sizes)
    lr = config.learning_rate_pwp * float(lr_mult)
    return (1.0 - lr) * state.fg_hist + lr * new_fg, (1.0 - lr) * state.bg_hist + lr * new_bg


def update_scale_filter(config, geometry, state: TrackerState, frame, located: Located, search: ScaleSearch,
                        lr_mult, params=None, samples=None):
    """The scale filter learns the samples at the new scale factor (the search's own where the scale did not
    change; `samples` when the caller has them) at learning_rate_scale * lr_mult: (scale_num_f, scale_den_f)."""
    config = _config(config, params)
    if not config.scale_adaptation:
        return state.scale_num_f, state.scale_den_f
    if samples is None:     # unchanged scale: the search's crops; else all S at the new scale
        changed = float(search.scale_factor) != float(state.scale_factor)
        samples = all_training_samples(config, geometry, state, frame, located, search, params) if changed \
            else search.samples
    new_num_f, new_den_f = scale.train(samples, scale.scale_labels_f(config.num_scales, config.scale_sigma_factor))
    return scale.update(state.scale_num_f, state.scale_den_f, new_num_f, new_den_f,
                        config.learning_rate_scale * float(lr_mult))


def update_template(config, state: TrackerState, frame, located: Located, sizes: TargetSizes, color_table=None,
                    params=None):
    """The re-detection template and the running true-match fitness at the tracked box: (template,
    match_fitness); see the JAX `update_template`."""
    config = _config(config, params)
    if not config.redetection:
        return state.template, state.match_fitness
    reliable = bool(located.reliable)
    # sparse template update every template_interval frames: a_sta when reliable, a_ano(mean MFO
    # fitness) after a re-detection, otherwise none
    rate = 0.0
    if (int(state.frame_index) + 1) % config.template_interval == 0:
        if reliable:
            rate = config.template_lr_stable
        elif bool(located.redetected):
            rate = template_ano_rate(float(located.mfo_mean_fitness), config.template_ano_gammas)
    phi_new = _template(config, np.asarray(frame), state.frame_hw, np.asarray(located.center_yx, np.float64),
                        sizes.target_hw, color_table)
    template = np.asarray(state.template, np.float64)
    match_fitness = float(state.match_fitness)
    # cosine of the template with the tracked box; eps as in reference.redetect (zero features -> 0)
    match = float(np.sum(phi_new * template)) / (
        math.sqrt(float(np.sum(phi_new * phi_new)) * float(np.sum(template * template))) + 1e-12)
    if reliable:   # the running fitness of a true match learns on reliable frames only
        match_fitness = (1.0 - config.match_fitness_rate) * match_fitness + config.match_fitness_rate * match
    return (1.0 - rate) * template + rate * phi_new, np.float64(match_fitness)


def update_motion_prior(config, state: TrackerState, located: Located, params=None):
    """The re-detection's motion prior: (anchor_center_yx, anchor_velocity_yx, unreliable_run); see the JAX
    `update_motion_prior`."""
    config = _config(config, params)
    reliable, accepted = bool(located.reliable), bool(located.redetect_accepted)
    center_yx = np.asarray(located.center_yx, np.float64)
    anchor_velocity = np.asarray(state.anchor_velocity_yx, np.float64)
    if reliable:
        step_motion = center_yx - np.asarray(state.center_yx, np.float64)
        anchor_velocity = (1.0 - config.velocity_rate) * anchor_velocity + config.velocity_rate * step_motion
    anchor_center = center_yx.copy() if reliable or accepted else np.asarray(state.anchor_center_yx, np.float64)
    unreliable_run = 0 if reliable or accepted else int(state.unreliable_run) + 1
    return anchor_center, anchor_velocity, np.int64(unreliable_run)


def finish(config, geometry, state: TrackerState, frame, located: Located, color_table=None, params=None,
           search: ScaleSearch | None = None, scale_samples=None):
    """Phase 3: scale search at the located position, then every model update on the sizes at the new
    scale; see the JAX `finish`. Returns (new TrackerState, StepOutput)."""
    config = _config(config, params)
    frame = np.asarray(frame)
    center_yx = np.asarray(located.center_yx, np.float64)
    if config.skip_degenerate_frames and not bool(located.usable):
        return _keep_on_unusable(config, state, located)
    lr_mult = _learning_rate_multiplier(config, learns_normally(config, state, located))
    if search is None:
        search = scale_search(config, geometry, state, frame, located)
    sizes = target_sizes(config, geometry, state.base_target_hw, search.scale_factor, state.frame_hw)
    patch, feats = _patch_features(config, geometry, frame, state.frame_hw, center_yx, sizes.bg_area)
    if config.bacf:   # the colour model still learns Staple's patch; the feature model the BACF window
        patch_b, feats, _ = _bacf_features(config, geometry, frame, state.frame_hw, center_yx, sizes.target_hw)
    cf_num_f, cf_den_f = update_cf(config, state, feats, lr_mult)
    fg_hist, bg_hist = update_histograms(config, geometry, state, patch, sizes, lr_mult)
    if config.bacf_reliability:   # the next frame's support, from this frame's window and colour model
        cf_den_f = _bacf_reliable_support(config, geometry, patch_b, state.grey, fg_hist, bg_hist, sizes.target_hw)
    scale_num_f, scale_den_f = update_scale_filter(config, geometry, state, frame, located, search, lr_mult,
                                                   samples=scale_samples)
    template, match_fitness = update_template(config, state, frame, located, sizes, color_table)
    apce_sum, fmax_sum, count = confidence.update_history(
        state.apce_sum, state.fmax_sum, state.history_count, located.apce, located.fmax, bool(located.reliable),
        reliable_only=config.history_reliable_only)
    anchor_center, anchor_velocity, unreliable_run = update_motion_prior(config, state, located)
    apce_sum, fmax_sum, count = confidence.reset_history(apce_sum, fmax_sum, count, unreliable_run,
                                                         config.history_reset_after)
    new_state = state._replace(
        center_yx=center_yx, prev_center_yx=state.center_yx, scale_factor=search.scale_factor,
        cf_num_f=cf_num_f, cf_den_f=cf_den_f, fg_hist=fg_hist, bg_hist=bg_hist, scale_num_f=scale_num_f,
        scale_den_f=scale_den_f, w_pwp=np.float64(located.w_pwp_next), apce_sum=np.float64(apce_sum),
        fmax_sum=np.float64(fmax_sum), history_count=np.int64(count), template=template,
        match_fitness=match_fitness, unreliable_run=unreliable_run, anchor_center_yx=anchor_center,
        anchor_velocity_yx=anchor_velocity, frame_index=np.int64(int(state.frame_index) + 1),
        key=np.asarray(located.key, np.uint32)[0])
    out = StepOutput(box_xywh=center_to_box(center_yx, sizes.target_hw), match_fitness=match_fitness,
                     scale_index=search.scale_index, **{f: getattr(located, f) for f in _FROM_LOCATED})
    return new_state, out


def _keep_on_unusable(config, state: TrackerState, located: Located):
    """A frame without texture: no scale step, no learning, no move; only the frame counter and the key
    advance, and the output shows the old box (its other fields are this frame's, as in JAX)."""
    new_state = state._replace(frame_index=np.int64(int(state.frame_index) + 1),
                               key=np.asarray(located.key, np.uint32)[0])
    out = StepOutput(box_xywh=center_to_box(state.center_yx, located.sizes.target_hw),
                     match_fitness=np.float64(state.match_fitness), scale_index=np.int64(config.num_scales // 2),
                     **{**{f: getattr(located, f) for f in _FROM_LOCATED},
                        "center_yx": np.asarray(state.center_yx, np.float64)})
    return new_state, out


def step(config, geometry, state: TrackerState, frame, color_table=None, draw_fn=None, params=None):
    """Track one frame: (new TrackerState, StepOutput); see the JAX `step`. draw_fn: the MFO draws of
    `redetect_phase` (default `mfo_draws`)."""
    config = _config(config, params)
    _check_color_table(config, color_table)
    located = locate(config, geometry, state, frame)
    if config.redetection and bool(wants_redetection(located)):
        search_phase = redetect_phase if draw_fn is None else functools.partial(redetect_phase, draw_fn=draw_fn)
        located = search_phase(config, geometry, state, frame, located, color_table)
    return finish(config, geometry, state, frame, located, color_table)
