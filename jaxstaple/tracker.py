"""The Staple tracker as two pure functions, `init` and `step`, over an explicit state pytree.

Everything here is written for ONE sequence; `jax.vmap` adds the batch axis (jaxstaple.batch).
Per frame (SPEC section 1 / Staple's trackerMain.m): crop the background patch at the last
position, CF response and colour centre-likelihood, merge, peak -> new position, DSST scale search,
then train the CF, the colour histograms and the scale filter at the new position.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import dcf, scale
from .config import StapleConfig
from .features import histogram
from .features.translation import translation_features
from .geometry import Geometry
from .subwindow import get_subwindow

__all__ = ["TrackerState", "StepOutput", "init", "step", "box_to_center", "center_to_box", "areas"]


class TrackerState(NamedTuple):
    """State of one sequence (add a leading axis B for a batch). f32 = float32, c64 = complex64.

    (h, w) = geometry.cf_response_hw, wf = w // 2 + 1, C = 28 translation channels,
    D = geometry.num_scale_features(config), S = num_scales, sf = S // 2 + 1, NB = n_bins ** 3.
    """

    center_yx: jax.Array          # f32[2]      target centre, pixel-index coordinates
    base_target_hw: jax.Array     # f32[2]      first box size; target size = round(base * scale_factor)
    scale_factor: jax.Array       # f32[]       current scale relative to the first box
    min_scale_factor: jax.Array   # f32[]       Staple's bounds on scale_factor (from frame 0)
    max_scale_factor: jax.Array   # f32[]
    norm_target_hw: jax.Array     # f32[2]      target size in normalised-patch pixels (fixed at frame 0)
    cf_labels_f: jax.Array        # c64[h, wf]  rfft2 of the Gaussian label
    cf_num_f: jax.Array           # c64[C, h, wf] CF numerator
    cf_den_f: jax.Array           # f32[h, wf]  CF denominator, summed over channels
    fg_hist: jax.Array            # f32[NB]     object colour histogram (sums to 1)
    bg_hist: jax.Array            # f32[NB]     background colour histogram (sums to 1)
    grey: jax.Array               # bool[]      grey sequence: 1-D intensity histograms
    scale_num_f: jax.Array        # c64[D, sf]  scale-filter numerator
    scale_den_f: jax.Array        # f32[sf]     scale-filter denominator
    frame_index: jax.Array        # i32[]       index of the last frame seen (0 after init)
    key: jax.Array                # u32[2]      PRNG key carried for stochastic parts (re-detection)
    frame_hw: jax.Array           # f32[2]      real frame size (<= the array's H, W when padded in a batch)
    frame_hw_marker: jax.Array    # f32[0, H, W] empty: its static shape records the frame size


class StepOutput(NamedTuple):
    """Per-frame result and diagnostics of `step` (leading axis B when batched)."""

    box_xywh: jax.Array           # f32[4]   (x, y, w, h), 0-based pixels
    center_yx: jax.Array          # f32[2]
    scale_index: jax.Array        # i32[]    chosen scale sample (num_scales // 2 = no change)
    response_peak: jax.Array      # f32[]    maximum of the merged response
    cf_peak: jax.Array            # f32[]    maximum of the CF response in the search window
    pwp_peak: jax.Array           # f32[]    maximum of the colour response


def box_to_center(box_xywh):
    """(x, y, w, h) 0-based -> (center_yx f32[2], target_hw f32[2]) in pixel-index coordinates."""
    box = jnp.asarray(box_xywh, jnp.float32)
    return jnp.stack([box[1] + box[3] / 2 - 0.5, box[0] + box[2] / 2 - 0.5]), jnp.stack([box[3], box[2]])


def center_to_box(center_yx, target_hw):
    """Inverse of `box_to_center`. Returns f32[4] (x, y, w, h)."""
    return jnp.stack([center_yx[1] + 0.5 - target_hw[1] / 2, center_yx[0] + 0.5 - target_hw[0] / 2,
                      target_hw[1], target_hw[0]])


def _round(x):
    return jnp.floor(x + 0.5)  # MATLAB round for the non-negative sizes rounded here


def areas(target_hw, frame_hw, inner_padding: float):
    """Staple's bg_area and fg_area for a target size (initializeAllAreas.m / the scale update).

    target_hw: f32[2] (integral values); frame_hw: f32[2]. Returns (bg_area f32[2], fg_area f32[2])."""
    avg_dim = jnp.sum(target_hw) / 2
    bg = _round(target_hw + avg_dim)
    bg = jnp.minimum(bg, frame_hw - 1)
    bg = jnp.maximum(bg - jnp.mod(bg - target_hw, 2), 2.0)
    fg = _round(target_hw - avg_dim * inner_padding)
    fg = jnp.maximum(fg + jnp.mod(bg - fg, 2), 1.0)
    return bg, fg


def _train_features(frame, frame_hw, center_yx, bg_area, config: StapleConfig, geometry: Geometry, window):
    patch = get_subwindow(frame, center_yx, bg_area, geometry.norm_bg_hw, config.subwindow_taps, frame_hw)
    feats = translation_features(patch, config.hog_cell_size) * window[..., None]
    return patch, feats


def _histograms(patch, grey, norm_target_hw, norm_fg_hw, config: StapleConfig, geometry: Geometry):
    """New fg/bg histograms of a background patch (Staple's updateHistModel, masks in patch pixels)."""
    idx = histogram.bin_indices(patch, config.n_bins, grey)
    nb = config.n_bins ** 3
    fg = histogram.compute_histogram(idx, histogram.box_mask(geometry.norm_bg_hw, norm_fg_hw), nb)
    bg = histogram.compute_histogram(idx, 1 - histogram.box_mask(geometry.norm_bg_hw, norm_target_hw), nb)
    return fg, bg


def _constants(config: StapleConfig, geometry: Geometry):
    window = dcf.hann_window(*geometry.cf_response_hw)
    factors = scale.scale_factors(config.num_scales, config.scale_step)
    swindow = scale.scale_window(config.num_scales)
    slabels_f = scale.scale_labels_f(config.num_scales, config.scale_sigma_factor)
    return window, factors, swindow, slabels_f


def _scale_samples(frame, frame_hw, center_yx, base_target_hw, scale_factor, config, geometry, factors, swindow):
    return scale.scale_samples(frame, center_yx, base_target_hw, scale_factor, factors, swindow,
                               geometry.scale_model_hw, config.hog_scale_cell_size, config.subwindow_taps, frame_hw)


def init(config: StapleConfig, geometry: Geometry, frame, box_xywh, key=None, frame_hw=None) -> TrackerState:
    """Train every model on the first frame. frame: uint8[H, W, 3]; box_xywh: f32[4]; key: PRNG key
    (default PRNGKey(0)); frame_hw: f32[2] real size of a frame padded into a larger canvas (default:
    the frame's shape). Returns the TrackerState (frame_index 0)."""
    if key is None:
        key = jax.random.PRNGKey(0)
    if frame_hw is None:
        frame_hw = frame.shape[:2]
    frame_hw = jnp.asarray(frame_hw, jnp.float32)
    center_yx, target_hw = box_to_center(box_xywh)
    target_hw = jnp.maximum(_round(target_hw), 1.0)
    bg_area, fg_area = areas(target_hw, frame_hw, config.inner_padding)
    norm_bg = jnp.asarray(geometry.norm_bg_hw, jnp.float32)
    factor_yx = norm_bg / bg_area
    norm_target_hw = target_hw * factor_yx
    step_log = jnp.log(config.scale_step)
    min_sf = config.scale_step ** jnp.ceil(jnp.log(jnp.max(5.0 / bg_area)) / step_log)
    max_sf = config.scale_step ** jnp.floor(jnp.log(jnp.min(frame_hw / target_hw)) / step_log)
    sigma = jnp.sqrt(jnp.prod(norm_target_hw)) * config.output_sigma_factor / config.hog_cell_size
    labels_f = dcf.gaussian_labels_f(geometry.cf_response_hw, sigma)

    window, factors, swindow, slabels_f = _constants(config, geometry)
    patch, feats = _train_features(frame, frame_hw, center_yx, bg_area, config, geometry, window)
    num_f, den_f = dcf.train(feats, labels_f)
    grey = jnp.all(patch[..., 0] == patch[..., 1]) & jnp.all(patch[..., 1] == patch[..., 2])
    fg_hist, bg_hist = _histograms(patch, grey, norm_target_hw, fg_area * factor_yx, config, geometry)
    samples = _scale_samples(frame, frame_hw, center_yx, target_hw, jnp.float32(1.0), config, geometry, factors, swindow)
    snum_f, sden_f = scale.train(samples, slabels_f)
    return TrackerState(
        center_yx=center_yx, base_target_hw=target_hw, scale_factor=jnp.float32(1.0),
        min_scale_factor=min_sf.astype(jnp.float32), max_scale_factor=max_sf.astype(jnp.float32),
        norm_target_hw=norm_target_hw, cf_labels_f=labels_f, cf_num_f=num_f, cf_den_f=den_f,
        fg_hist=fg_hist, bg_hist=bg_hist, grey=grey, scale_num_f=snum_f, scale_den_f=sden_f,
        frame_index=jnp.int32(0), key=key, frame_hw=frame_hw,
        frame_hw_marker=jnp.zeros((0,) + tuple(frame.shape[:2]), jnp.float32))


def step(config: StapleConfig, geometry: Geometry, state: TrackerState, frame):
    """Track one frame: returns (new TrackerState, StepOutput). frame: uint8[H, W, 3], same size as at init."""
    frame_hw = state.frame_hw
    window, factors, swindow, slabels_f = _constants(config, geometry)
    norm_bg = jnp.asarray(geometry.norm_bg_hw, jnp.float32)
    target_hw = _round(state.base_target_hw * state.scale_factor)
    bg_area, _ = areas(target_hw, frame_hw, config.inner_padding)
    factor_yx = norm_bg / bg_area

    # --- translation: CF and colour responses on the same background patch
    patch, feats = _train_features(frame, frame_hw, state.center_yx, bg_area, config, geometry, window)
    response_cf = dcf.detect(state.cf_num_f, state.cf_den_f, feats, config.lambda_)
    response_cf = dcf.search_window_response(response_cf, geometry.norm_delta_hw, config.hog_cell_size)
    idx = histogram.bin_indices(patch, config.n_bins, state.grey)
    likelihood = histogram.likelihood_map(idx, state.fg_hist, state.bg_hist)
    response_pwp = histogram.center_likelihood(likelihood, state.norm_target_hw, geometry.norm_delta_hw)
    response = (1 - config.merge_factor) * response_cf + config.merge_factor * response_pwp
    peak = jnp.argmax(response.reshape(-1))
    dh, dw = geometry.norm_delta_hw
    disp = jnp.stack([peak // dw, peak % dw]).astype(jnp.float32) - jnp.asarray([(dh - 1) / 2, (dw - 1) / 2])
    center_yx = state.center_yx + disp / factor_yx
    center_yx = jnp.clip(center_yx, 0.0, frame_hw - 1)   # keep the centre on the frame (Staple does not)

    # --- scale search at the new position
    scale_factor = state.scale_factor
    scale_index = jnp.int32(config.num_scales // 2)
    if config.scale_adaptation:
        samples = _scale_samples(frame, frame_hw, center_yx, state.base_target_hw, scale_factor, config, geometry, factors, swindow)
        scale_response = scale.detect(state.scale_num_f, state.scale_den_f, samples, config.lambda_)
        scale_index = jnp.argmax(scale_response).astype(jnp.int32)
        scale_factor = jnp.clip(scale_factor * factors[scale_index], state.min_scale_factor, state.max_scale_factor)
    target_hw = _round(state.base_target_hw * scale_factor)
    bg_area, fg_area = areas(target_hw, frame_hw, config.inner_padding)
    factor_yx = norm_bg / bg_area

    # --- training at the new position and size
    patch, feats = _train_features(frame, frame_hw, center_yx, bg_area, config, geometry, window)
    new_num_f, new_den_f = dcf.train(feats, state.cf_labels_f)
    cf_num_f, cf_den_f = dcf.update(state.cf_num_f, state.cf_den_f, new_num_f, new_den_f, config.learning_rate_cf)
    new_fg, new_bg = _histograms(patch, state.grey, target_hw * factor_yx, fg_area * factor_yx, config, geometry)
    lr = config.learning_rate_pwp
    fg_hist = (1 - lr) * state.fg_hist + lr * new_fg
    bg_hist = (1 - lr) * state.bg_hist + lr * new_bg
    scale_num_f, scale_den_f = state.scale_num_f, state.scale_den_f
    if config.scale_adaptation:
        samples = _scale_samples(frame, frame_hw, center_yx, state.base_target_hw, scale_factor, config, geometry, factors, swindow)
        new_snum, new_sden = scale.train(samples, slabels_f)
        scale_num_f, scale_den_f = scale.update(scale_num_f, scale_den_f, new_snum, new_sden, config.learning_rate_scale)

    new_state = state._replace(
        center_yx=center_yx, scale_factor=scale_factor, cf_num_f=cf_num_f, cf_den_f=cf_den_f,
        fg_hist=fg_hist, bg_hist=bg_hist, scale_num_f=scale_num_f, scale_den_f=scale_den_f,
        frame_index=state.frame_index + 1)
    out = StepOutput(box_xywh=center_to_box(center_yx, target_hw), center_yx=center_yx, scale_index=scale_index,
                     response_peak=jnp.max(response), cf_peak=jnp.max(response_cf), pwp_peak=jnp.max(response_pwp))
    return new_state, out
