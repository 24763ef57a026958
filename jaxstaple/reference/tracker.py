"""NumPy twin of `jaxstaple.tracker` (float64, readable): the tracker's `init` and `step` for one sequence.

Same algorithm, names and signatures as the JAX module (whose docstring and field comments hold the
contract), built from the other twins only. `locate`: crop the background patch at the last position,
CF response resampled to the search window, colour centre likelihood, fixed or adaptive merge
(reference.fusion), first-index peak -> new position (clipped to the frame), APCE / Fmax and R
(reference.confidence). `finish`: DSST scale search, then the CF, histogram and scale-filter updates
(learning rates scaled while R = 0 as `unreliable_update` says) and the confidence history.

Not twinned here: the MFO re-detection and its template (SPEC 4), which need NumPy twins of
`jaxstaple.redetect` and `jaxstaple.features.template` that do not exist yet; `redetect_phase`, and
`init` / `finish` with `config.redetection`, raise NotImplementedError. The PRNG `key` is carried
unchanged (this twin draws no random numbers; the JAX side splits it every frame), and defaults to
the two zero words of `jax.random.PRNGKey(0)`, built without importing jax.

States are NamedTuples with the JAX field names holding float64 / complex128 NumPy arrays and
Python scalars as NumPy scalars.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxstaple.schedules import MFOParams

from . import confidence, dcf, fusion, scale
from .features import histogram
from .features.translation import translation_features
from .subwindow import get_subwindow

__all__ = ["TrackerState", "StepOutput", "Located", "init", "step", "locate", "redetect_phase", "finish",
           "box_to_center", "center_to_box", "areas", "mfo_params", "template_ano_rate"]

# Channels of the re-detection template per kind (SPEC 4.2): 31 FHOG + 10 Color Names + 1 grey, or FHOG.
_TEMPLATE_CHANNELS = {"cn_grey_hog": 42, "hog": 31}
_NO_REDETECTION = ("MFO re-detection has no NumPy twin yet (it needs jaxstaple/reference/redetect.py and "
                   "jaxstaple/reference/features/template.py); the twin covers config.redetection=False")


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
    grey: np.ndarray              # bool[]
    scale_num_f: np.ndarray       # c128[D, sf]
    scale_den_f: np.ndarray       # f64[sf]
    w_pwp: np.ndarray             # f64[]
    apce_sum: np.ndarray          # f64[]
    fmax_sum: np.ndarray          # f64[]
    history_count: np.ndarray     # int64[]
    template: np.ndarray          # f64[1, 1, CT] (re-detection off: unused placeholder)
    match_fitness: np.ndarray     # f64[] (re-detection off: stays 1)
    frame_index: np.ndarray       # int64[]
    key: np.ndarray               # u32[2] carried unchanged
    frame_hw: np.ndarray          # f64[2]
    frame_hw_marker: np.ndarray   # f64[0, H, W]


class StepOutput(NamedTuple):
    """Per-frame result of `step`."""

    box_xywh: np.ndarray          # f64[4]
    center_yx: np.ndarray         # f64[2]
    reliable: np.ndarray          # bool[]
    apce: np.ndarray              # f64[]
    fmax: np.ndarray              # f64[]
    w_pwp: np.ndarray             # f64[]
    redetected: np.ndarray        # bool[]
    redetect_accepted: np.ndarray  # bool[]
    mfo_fitness: np.ndarray       # f64[] (NaN: MFO did not run)
    match_fitness: np.ndarray     # f64[]
    scale_index: np.ndarray       # int64[]
    response_peak: np.ndarray     # f64[]


class Located(NamedTuple):
    """What `locate` hands to `finish`."""

    center_yx: np.ndarray         # f64[2]
    reliable: np.ndarray          # bool[]
    apce: np.ndarray              # f64[]
    fmax: np.ndarray              # f64[]
    w_pwp: np.ndarray             # f64[]
    w_pwp_next: np.ndarray        # f64[]
    response_peak: np.ndarray     # f64[]
    redetected: np.ndarray        # bool[]
    redetect_accepted: np.ndarray  # bool[]
    mfo_fitness: np.ndarray       # f64[]
    mfo_mean_fitness: np.ndarray  # f64[]
    key: np.ndarray               # u32[2, 2] the state's key twice (no PRNG in the twin)


def box_to_center(box_xywh):
    """(x, y, w, h) -> (center_yx = (y + h/2 - 0.5, x + w/2 - 0.5), target_hw = (h, w)), float64[2] each."""
    x, y, w, h = (float(v) for v in box_xywh)
    return np.array([y + h / 2.0 - 0.5, x + w / 2.0 - 0.5]), np.array([h, w])


def center_to_box(center_yx, target_hw):
    """Inverse of `box_to_center`: float64[4] (x, y, w, h)."""
    cy, cx = float(center_yx[0]), float(center_yx[1])
    h, w = float(target_hw[0]), float(target_hw[1])
    return np.array([cx + 0.5 - w / 2.0, cy + 0.5 - h / 2.0, w, h])


def _round(x):
    """MATLAB round for the non-negative sizes rounded here (docs/conventions.md)."""
    return math.floor(x + 0.5)


def areas(target_hw, frame_hw, inner_padding: float):
    """Staple's bg_area and fg_area (initializeAllAreas.m), axis by axis: bg = round(t + avg_dim), at
    most frame - 1, made t's parity (at least 2); fg = round(t - inner_padding avg_dim), made bg's
    parity (at least 1). Returns (float64[2], float64[2])."""
    avg_dim = (float(target_hw[0]) + float(target_hw[1])) / 2.0
    bg, fg = [], []
    for t, n in zip((float(v) for v in target_hw), (float(v) for v in frame_hw)):
        b = min(_round(t + avg_dim), n - 1)
        b = max(b - (b - t) % 2, 2.0)
        f = _round(t - avg_dim * inner_padding)
        f = max(f + (b - f) % 2, 1.0)
        bg.append(b)
        fg.append(f)
    return np.array(bg, np.float64), np.array(fg, np.float64)


def _patch_features(frame, frame_hw, center_yx, bg_area, config, geometry, window):
    patch = get_subwindow(frame, center_yx, bg_area, geometry.norm_bg_hw, config.subwindow_taps, frame_hw)
    return patch, translation_features(patch, config.hog_cell_size) * window[:, :, None]


def _histograms(patch, grey, norm_target_hw, norm_fg_hw, config, geometry):
    """New (fg, bg) histograms: fg inside the fg box, bg outside the target box (patch pixels)."""
    indices = histogram.bin_indices(patch, config.n_bins, grey)
    num_bins_total = config.n_bins ** 3
    fg_mask = histogram.box_mask(geometry.norm_bg_hw, norm_fg_hw)
    bg_mask = 1.0 - histogram.box_mask(geometry.norm_bg_hw, norm_target_hw)
    return (histogram.compute_histogram(indices, fg_mask, num_bins_total),
            histogram.compute_histogram(indices, bg_mask, num_bins_total))


def _scale_samples(frame, frame_hw, center_yx, base_target_hw, scale_factor, config, geometry):
    return scale.scale_samples(frame, center_yx, base_target_hw, scale_factor,
                               scale.scale_factors(config.num_scales, config.scale_step),
                               scale.scale_window(config.num_scales), geometry.scale_model_hw,
                               config.hog_scale_cell_size, config.subwindow_taps, frame_hw)


def mfo_params(config) -> MFOParams:
    """The static MFO sizes and tau flavour of a config (the shared `jaxstaple.schedules.MFOParams`)."""
    return MFOParams(num_moths=config.mfo_num_moths, num_iters=config.mfo_num_iters,
                     spiral_b=config.mfo_spiral_b, pheromone=config.mfo_pheromone)


def template_ano_rate(mean_fitness, gammas):
    """a_ano = g1 / (1 + g2 exp(g3 (mean_fitness - g4))) (SPEC 4.2), a Python float."""
    g1, g2, g3, g4 = (float(g) for g in gammas)
    return g1 / (1.0 + g2 * math.exp(g3 * (float(mean_fitness) - g4)))


def _check_color_table(config, color_table):
    if config.template_kind == "cn_grey_hog" and color_table is None:
        raise ValueError("template_kind 'cn_grey_hog' needs a Color Names table: pass color_table "
                         "(jaxstaple.features.color_names.load_color_names(...).table)")


def _target_and_factor(base_target_hw, scale_factor, frame_hw, config, geometry):
    """Rounded target size at a scale, its (bg_area, fg_area), and the patch-to-normalised factor."""
    target_hw = np.array([_round(float(v) * float(scale_factor)) for v in base_target_hw], np.float64)
    bg_area, fg_area = areas(target_hw, frame_hw, config.inner_padding)
    return target_hw, bg_area, fg_area, np.asarray(geometry.norm_bg_hw, np.float64) / bg_area


def init(config, geometry, frame, box_xywh, key=None, frame_hw=None, color_table=None) -> TrackerState:
    """Train every model on the first frame (uint8[H, W, 3]); see the JAX `init`. Returns TrackerState."""
    _check_color_table(config, color_table)
    if config.redetection:
        raise NotImplementedError(_NO_REDETECTION)
    frame = np.asarray(frame)
    if key is None:
        key = np.zeros(2, np.uint32)  # the data of jax.random.PRNGKey(0)
    if frame_hw is None:
        frame_hw = frame.shape[:2]
    frame_hw = np.asarray(frame_hw, np.float64)
    center_yx, target_hw = box_to_center(box_xywh)
    target_hw = np.array([max(_round(t), 1.0) for t in target_hw], np.float64)
    bg_area, fg_area = areas(target_hw, frame_hw, config.inner_padding)
    factor_yx = np.asarray(geometry.norm_bg_hw, np.float64) / bg_area
    norm_target_hw = target_hw * factor_yx
    # Staple's scale bounds: at least 5 px of background, at most the frame
    step_log = math.log(config.scale_step)
    min_scale_factor = config.scale_step ** math.ceil(math.log(max(5.0 / bg_area)) / step_log)
    max_scale_factor = config.scale_step ** math.floor(math.log(min(frame_hw / target_hw)) / step_log)
    sigma = math.sqrt(norm_target_hw[0] * norm_target_hw[1]) * config.output_sigma_factor / config.hog_cell_size
    labels_f = dcf.gaussian_labels_f(geometry.cf_response_hw, sigma)

    window = dcf.hann_window(*geometry.cf_response_hw)
    patch, feats = _patch_features(frame, frame_hw, center_yx, bg_area, config, geometry, window)
    cf_num_f, cf_den_f = dcf.train(feats, labels_f)
    grey = bool(np.all(patch[:, :, 0] == patch[:, :, 1]) and np.all(patch[:, :, 1] == patch[:, :, 2]))
    fg_hist, bg_hist = _histograms(patch, grey, norm_target_hw, fg_area * factor_yx, config, geometry)
    samples = _scale_samples(frame, frame_hw, center_yx, target_hw, 1.0, config, geometry)
    scale_num_f, scale_den_f = scale.train(samples, scale.scale_labels_f(config.num_scales, config.scale_sigma_factor))
    return TrackerState(
        center_yx=center_yx, prev_center_yx=center_yx.copy(), base_target_hw=target_hw,
        scale_factor=np.float64(1.0), min_scale_factor=np.float64(min_scale_factor),
        max_scale_factor=np.float64(max_scale_factor), norm_target_hw=norm_target_hw, cf_labels_f=labels_f,
        cf_num_f=cf_num_f, cf_den_f=cf_den_f, fg_hist=fg_hist, bg_hist=bg_hist, grey=np.bool_(grey),
        scale_num_f=scale_num_f, scale_den_f=scale_den_f, w_pwp=np.float64(config.merge_factor),
        apce_sum=np.float64(0.0), fmax_sum=np.float64(0.0), history_count=np.int64(0),
        template=np.zeros((1, 1, _TEMPLATE_CHANNELS[config.template_kind])), match_fitness=np.float64(1.0),
        frame_index=np.int64(0),
        key=np.asarray(key), frame_hw=frame_hw, frame_hw_marker=np.zeros((0,) + tuple(frame.shape[:2])))


def locate(config, geometry, state: TrackerState, frame) -> Located:
    """Phase 1: translation estimate and its confidence; see the JAX `locate`."""
    frame = np.asarray(frame)
    frame_hw = state.frame_hw
    _, bg_area, _, factor_yx = _target_and_factor(state.base_target_hw, state.scale_factor, frame_hw, config, geometry)
    window = dcf.hann_window(*geometry.cf_response_hw)

    patch, feats = _patch_features(frame, frame_hw, state.center_yx, bg_area, config, geometry, window)
    response_cf = dcf.detect(state.cf_num_f, state.cf_den_f, feats, config.lambda_)
    response_cf = dcf.search_window_response(response_cf, geometry.norm_delta_hw, config.hog_cell_size)
    likelihood = histogram.likelihood_map(histogram.bin_indices(patch, config.n_bins, state.grey),
                                          state.fg_hist, state.bg_hist)
    response_pwp = histogram.center_likelihood(likelihood, state.norm_target_hw, geometry.norm_delta_hw)

    apce_cf, fmax_cf = confidence.apce(response_cf), confidence.fmax(response_cf)
    w_used = float(state.w_pwp)
    w_next = w_used
    if config.adaptive_fusion:
        w_raw = fusion.raw_pwp_weight(confidence.fmax(response_pwp), confidence.apce(response_pwp), fmax_cf, apce_cf)
        w_next = fusion.update_pwp_weight(w_used, w_raw, delta=config.fusion_delta)
    response = fusion.fuse(response_cf, response_pwp, w_used)
    peak_row, peak_col = np.unravel_index(int(np.argmax(response)), response.shape)  # first in C order
    dh, dw = geometry.norm_delta_hw
    displacement = np.array([peak_row - (dh - 1) / 2.0, peak_col - (dw - 1) / 2.0])
    moved = state.center_yx + displacement / factor_yx
    center_yx = np.array([min(max(moved[a], 0.0), frame_hw[a] - 1.0) for a in range(2)])  # stay on the frame
    reliable = confidence.reliability(apce_cf, fmax_cf, state.apce_sum, state.fmax_sum, state.history_count,
                                      config.lambda_apce, config.lambda_f)
    return Located(center_yx=center_yx, reliable=np.bool_(reliable), apce=np.float64(apce_cf),
                   fmax=np.float64(fmax_cf), w_pwp=np.float64(w_used), w_pwp_next=np.float64(w_next),
                   response_peak=np.float64(response.max()), redetected=np.bool_(False),
                   redetect_accepted=np.bool_(False), mfo_fitness=np.float64(np.nan),
                   mfo_mean_fitness=np.float64(np.nan), key=np.stack([state.key, state.key]))


def redetect_phase(config, geometry, state: TrackerState, frame, located: Located, color_table=None) -> Located:
    """Phase 2 (MFO re-detection): not twinned yet, see the module docstring."""
    raise NotImplementedError(_NO_REDETECTION)


def finish(config, geometry, state: TrackerState, frame, located: Located, color_table=None):
    """Phase 3: scale search at the located position, then every model update; see the JAX `finish`.
    Returns (new TrackerState, StepOutput)."""
    if config.redetection:
        raise NotImplementedError(_NO_REDETECTION)
    frame = np.asarray(frame)
    frame_hw = state.frame_hw
    center_yx = np.asarray(located.center_yx, np.float64)
    reliable = bool(located.reliable)
    # learning-rate multiplier while R = 0 (OPEN in SPEC 1 step 5)
    lr_mult = 1.0
    if not reliable and config.unreliable_update == "freeze":
        lr_mult = 0.0
    elif not reliable and config.unreliable_update == "slow":
        lr_mult = config.unreliable_lr_factor

    scale_factor = float(state.scale_factor)
    scale_index = config.num_scales // 2
    if config.scale_adaptation:
        samples = _scale_samples(frame, frame_hw, center_yx, state.base_target_hw, scale_factor, config, geometry)
        scale_response = scale.detect(state.scale_num_f, state.scale_den_f, samples, config.lambda_)
        scale_index = int(np.argmax(scale_response))  # first index on ties
        factors = scale.scale_factors(config.num_scales, config.scale_step)
        if config.unreliable_update == "freeze" and not reliable:   # nor is its scale estimate trusted
            scale_index = config.num_scales // 2
        scale_factor = min(max(scale_factor * factors[scale_index], float(state.min_scale_factor)),
                           float(state.max_scale_factor))
    target_hw, bg_area, fg_area, factor_yx = _target_and_factor(state.base_target_hw, scale_factor, frame_hw,
                                                                config, geometry)

    window = dcf.hann_window(*geometry.cf_response_hw)
    patch, feats = _patch_features(frame, frame_hw, center_yx, bg_area, config, geometry, window)
    new_num_f, new_den_f = dcf.train(feats, state.cf_labels_f)
    cf_num_f, cf_den_f = dcf.update(state.cf_num_f, state.cf_den_f, new_num_f, new_den_f,
                                    config.learning_rate_cf * lr_mult)
    new_fg, new_bg = _histograms(patch, state.grey, target_hw * factor_yx, fg_area * factor_yx, config, geometry)
    lr = config.learning_rate_pwp * lr_mult
    fg_hist = (1.0 - lr) * state.fg_hist + lr * new_fg
    bg_hist = (1.0 - lr) * state.bg_hist + lr * new_bg
    scale_num_f, scale_den_f = state.scale_num_f, state.scale_den_f
    if config.scale_adaptation:
        samples = _scale_samples(frame, frame_hw, center_yx, state.base_target_hw, scale_factor, config, geometry)
        new_num, new_den = scale.train(samples, scale.scale_labels_f(config.num_scales, config.scale_sigma_factor))
        scale_num_f, scale_den_f = scale.update(scale_num_f, scale_den_f, new_num, new_den,
                                                config.learning_rate_scale * lr_mult)
    apce_sum, fmax_sum, count = confidence.update_history(
        state.apce_sum, state.fmax_sum, state.history_count, located.apce, located.fmax, reliable,
        reliable_only=config.history_reliable_only)

    new_state = state._replace(
        center_yx=center_yx, prev_center_yx=state.center_yx, scale_factor=np.float64(scale_factor),
        cf_num_f=cf_num_f, cf_den_f=cf_den_f, fg_hist=fg_hist, bg_hist=bg_hist,
        scale_num_f=scale_num_f, scale_den_f=scale_den_f, w_pwp=np.float64(located.w_pwp_next),
        apce_sum=np.float64(apce_sum), fmax_sum=np.float64(fmax_sum), history_count=np.int64(count),
        frame_index=np.int64(state.frame_index + 1), key=np.asarray(located.key)[0])
    out = StepOutput(box_xywh=center_to_box(center_yx, target_hw), center_yx=center_yx,
                     reliable=np.bool_(reliable), apce=located.apce, fmax=located.fmax, w_pwp=located.w_pwp,
                     redetected=located.redetected, redetect_accepted=located.redetect_accepted,
                     mfo_fitness=located.mfo_fitness, match_fitness=new_state.match_fitness, scale_index=np.int64(scale_index),
                     response_peak=located.response_peak)
    return new_state, out


def step(config, geometry, state: TrackerState, frame, color_table=None):
    """Track one frame: (new TrackerState, StepOutput); see the JAX `step`."""
    _check_color_table(config, color_table)
    located = locate(config, geometry, state, frame)
    if config.redetection and not bool(located.reliable):
        located = redetect_phase(config, geometry, state, frame, located, color_table)
    return finish(config, geometry, state, frame, located, color_table)
