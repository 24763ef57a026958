"""The tracker as pure functions, `init` and `step`, over an explicit state pytree.

Everything here is written for ONE sequence; `jax.vmap` adds the batch axis (jaxstaple.batch).
A step has three phases (method.md §1), exposed separately so a batched caller can skip the
re-detection phase with one `lax.cond` when no lane needs it:
  locate   - crop at the last position, CF response and colour centre-likelihood, merge (fixed or
             adaptive weights), peak -> candidate position; APCE/Fmax and the reliability R;
  redetect - only when R = 0 and re-detection is on: MFO over the template fitness map;
  finish   - DSST scale search at the chosen position (`scale_search`), then one update per model, each
             over its own part of the state: `update_cf`, `update_histograms`, `update_scale_filter`,
             `update_template`, the confidence history and `update_motion_prior`.
The frame's sizes (target size, Staple's areas, the patch-to-normalised factor) are computed once per
scale by `target_sizes`: `locate` computes them at the state's scale and hands them on in
`Located.sizes`, `finish` once more at the scale it found.

Static shapes, traced numbers (docs/design.md). Every function takes `config` and, last, `params`:
`config` is a `StaticConfig` (the hashable static part: shapes and code paths) or a whole
`StapleConfig`; `params` is a `TrackerParams` pytree of the numbers (learning rates, lambdas, ...),
traced under jit. params=None takes the StapleConfig's own numbers (`config.params()`), so
`step(cfg, geometry, state, frame)` works as it always did; with a StaticConfig params is required.
Numbers are read from params only, static fields from config only.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax.typing import ArrayLike

from . import bacf, confidence, dcf, fusion, mfo, redetect, scale
from .config import StapleConfig, StaticConfig, TrackerParams
from .features import histogram
from .features.channels import num_template_channels
from .features.translation import translation_features
from .geometry import Geometry
from .schedules import MFOStatic
from .subwindow import _is_crop, get_subwindow

__all__ = ["TrackerState", "StepOutput", "Located", "TargetSizes", "ScaleSearch", "init", "step", "locate",
           "redetect_phase", "finish", "target_sizes", "scale_search", "scale_training_samples",
           "all_training_samples", "update_cf", "update_histograms", "update_scale_filter", "update_template",
           "update_motion_prior", "box_to_center", "center_to_box",
           "areas", "mfo_static", "mfo_draws", "template_ano_rate", "patch_has_texture", "wants_redetection",
           "search_prior", "search_center", "motion_consistent", "learns_normally"]


class TrackerState(NamedTuple):
    """State of one sequence (add a leading axis B for a batch). f32 = float32, c64 = complex64.

    (h, w) = geometry.cf_response_hw, wf = w // 2 + 1, C = 28 translation channels,
    D = geometry.num_scale_features(config), S = num_scales, sf = S // 2 + 1, NB = n_bins ** 3,
    T = template_cells, CT = 42 ('cn_grey_hog') or 31 ('hog').
    """

    center_yx: jax.Array          # f32[2]      target centre, pixel-index coordinates
    prev_center_yx: jax.Array     # f32[2]      centre one frame earlier (trajectory of the MFO init)
    base_target_hw: jax.Array     # f32[2]      first box size; target size = round(base * scale_factor)
    scale_factor: jax.Array       # f32[]       current scale relative to the first box
    min_scale_factor: jax.Array   # f32[]       Staple's bounds on scale_factor (from frame 0)
    max_scale_factor: jax.Array   # f32[]
    norm_target_hw: jax.Array     # f32[2]      target size in normalised-patch pixels (fixed at frame 0)
    cf_labels_f: jax.Array        # c64[h, wf]  rfft2 of the Gaussian label (bacf: c64[TB, TB // 2 + 1], over the
                                  #             BACF window's TB x TB cells, geometry.bacf_cells)
    cf_num_f: jax.Array           # c64[C, h, wf] CF numerator (bacf: c64[C, TB, TB // 2 + 1], the running
                                  #             feature model, rfft2; the filter is solved from it, `_bacf_filter`)
    cf_den_f: jax.Array           # f32[h, wf]  CF denominator, summed over channels (bacf: f32[1, 1], unused;
                                  #             bacf_reliability: f32[TB, TB], the filter's support, `_bacf_reliable_support`)
    fg_hist: jax.Array            # f32[NB]     object colour histogram (sums to 1)
    bg_hist: jax.Array            # f32[NB]     background colour histogram (sums to 1)
    grey: jax.Array               # bool[]      grey sequence: 1-D intensity histograms
    scale_num_f: jax.Array        # c64[D, sf]  scale-filter numerator
    scale_den_f: jax.Array        # f32[sf]     scale-filter denominator
    w_pwp: jax.Array              # f32[]       weight of the colour response (adaptive fusion, method.md §3)
    apce_sum: jax.Array           # f32[]       running sum of the CF APCE history (method.md §2)
    fmax_sum: jax.Array           # f32[]       running sum of the CF Fmax history
    history_count: jax.Array      # i32[]       frames in that history
    template: jax.Array           # f32[T, T, CT] re-detection template phi (method.md §4.2)
    match_fitness: jax.Array      # f32[]       running mean of cos(template, features at the tracked box)
                                  #             on reliable frames: what a true match scores
    unreliable_run: jax.Array     # i32[]       consecutive unreliable frames up to the last one (0: reliable)
    anchor_center_yx: jax.Array   # f32[2]      centre on the last reliable frame
    anchor_velocity_yx: jax.Array # f32[2]      smoothed motion per frame over reliable frames (the motion
                                  #             prior of the re-detection while the target is lost)
    frame_index: jax.Array        # i32[]       index of the last frame seen (0 after init)
    key: jax.Array                # u32[2]      PRNG key for the MFO draws, split every frame
    frame_hw: jax.Array           # f32[2]      real frame size (<= the array's H, W when padded in a batch)
    frame_hw_marker: jax.Array    # f32[0, H, W] empty: its static shape records the frame size


class StepOutput(NamedTuple):
    """Per-frame result and diagnostics of `step` (leading axis B when batched)."""

    box_xywh: jax.Array           # f32[4]   (x, y, w, h), 0-based pixels
    center_yx: jax.Array          # f32[2]
    reliable: jax.Array           # bool[]   R of method.md §2 (False: the CF result looked unreliable)
    apce: jax.Array               # f32[]    APCE of the CF response
    fmax: jax.Array               # f32[]    Fmax of the CF response
    w_pwp: jax.Array              # f32[]    fusion weight of the colour response used this frame
    redetected: jax.Array         # bool[]   MFO ran this frame
    redetect_accepted: jax.Array  # bool[]   ... and its position replaced the CF's
    mfo_fitness: jax.Array        # f32[]    best MFO fitness (NaN when MFO did not run)
    match_fitness: jax.Array      # f32[]    running fitness of a true match (acceptance reference)
    scale_index: jax.Array        # i32[]    chosen scale sample (num_scales // 2 = no change)
    response_peak: jax.Array      # f32[]    maximum of the merged response
    candidate_center_yx: jax.Array  # f32[2] where the translation step alone put the target (before re-detection)
    usable: jax.Array             # bool[]   False: the search patch had no texture (black / constant frame);
                                  #          nothing moved and nothing learned on it


class TargetSizes(NamedTuple):
    """The frame's sizes at one scale factor (`target_sizes`): computed once, passed to every model."""

    target_hw: jax.Array          # f32[2] target size, round(base_target_hw * scale_factor)
    bg_area: jax.Array            # f32[2] Staple's background area (the crop), frame pixels
    fg_area: jax.Array            # f32[2] Staple's foreground area, frame pixels
    factor_yx: jax.Array          # f32[2] normalised-patch pixels per frame pixel (norm_bg_hw / bg_area)


class ScaleSearch(NamedTuple):
    """What the DSST scale search found at the frame's position (`scale_search`)."""

    scale_factor: jax.Array       # f32[]  the new scale factor (clipped to the state's bounds)
    scale_index: jax.Array        # i32[]  the chosen sample (num_scales // 2: no change)
    samples: jax.Array | None     # f32[D, S] the search's samples, taken at the state's scale factor
                                  #        (None without scale adaptation)
    features: jax.Array | None = None  # f32[D, S] the same samples before the Hann window over scales
                                  #        (what `scale_training_samples` reuses; None without scale adaptation)


class Located(NamedTuple):
    """What `locate` hands to `redetect_phase` and `finish` (per sequence)."""

    center_yx: jax.Array          # f32[2] position after the translation step (and re-detection)
    reliable: jax.Array           # bool[]
    apce: jax.Array               # f32[]
    fmax: jax.Array               # f32[]
    w_pwp: jax.Array              # f32[] weight used this frame
    w_pwp_next: jax.Array         # f32[] updated weight for the next frame
    response_peak: jax.Array      # f32[]
    redetected: jax.Array         # bool[]
    redetect_accepted: jax.Array  # bool[]
    mfo_fitness: jax.Array        # f32[]
    mfo_mean_fitness: jax.Array   # f32[]
    key: jax.Array                # u32[2, 2] split(state.key): [next state key, this frame's key (draws)]
    candidate_center_yx: jax.Array  # f32[2] the translation step's own position (kept through re-detection)
    usable: jax.Array             # bool[] the search patch has texture (see `patch_has_texture`)
    sizes: TargetSizes            # the frame's sizes at the state's scale factor
    bacf_filter_f: jax.Array | None = None  # c64[C, TB, TB // 2 + 1] with bacf: this frame's filter (`_bacf_filter`)


# The StepOutput fields that are the Located ones (all but box_xywh, match_fitness, scale_index).
_FROM_LOCATED = tuple(f for f in StepOutput._fields if f in Located._fields)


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


Config = StapleConfig | StaticConfig


def _params(config: Config, params: TrackerParams | None) -> TrackerParams:
    """The traced numbers: `params`, else the StapleConfig's own (a StaticConfig carries none)."""
    if params is not None:
        return params
    if not isinstance(config, StapleConfig):
        raise TypeError("a StaticConfig carries no numbers: pass params= (StapleConfig.params())")
    return config.params()


def areas(target_hw, frame_hw, inner_padding: ArrayLike, search_padding: float = 1.0):
    """Staple's bg_area and fg_area for a target size (initializeAllAreas.m / the scale update), the
    background reaching `search_padding` (static; Staple: 1) times the mean side around the target.

    target_hw: f32[2] (integral values); frame_hw: f32[2]. Returns (bg_area f32[2], fg_area f32[2])."""
    avg_dim = jnp.sum(target_hw) / 2
    pad = avg_dim if search_padding == 1.0 else search_padding * avg_dim   # Staple's programs stay op for op
    bg = _round(target_hw + pad)
    bg = jnp.minimum(bg, frame_hw - 1)
    bg = jnp.maximum(bg - jnp.mod(bg - target_hw, 2), 2.0)
    fg = _round(target_hw - avg_dim * inner_padding)
    fg = jnp.maximum(fg + jnp.mod(bg - fg, 2), 1.0)
    return bg, fg


def target_sizes(config: Config, geometry: Geometry, base_target_hw, scale_factor, frame_hw,
                 params: TrackerParams | None = None) -> TargetSizes:
    """The target size at `scale_factor` (base_target_hw f32[2] scaled and rounded, at least 1 px), Staple's areas for it in
    a frame of frame_hw f32[2], and the factor from frame pixels to the normalised patch."""
    p = _params(config, params)
    target_hw = jnp.maximum(_round(base_target_hw * scale_factor), 1.0)   # a 1-px box stays >= 1 px when shrunk
    bg_area, fg_area = areas(target_hw, frame_hw, p.inner_padding, config.search_padding)
    return TargetSizes(target_hw=target_hw, bg_area=bg_area, fg_area=fg_area,
                       factor_yx=jnp.asarray(geometry.norm_bg_hw, jnp.float32) / bg_area)


def mfo_static(config: Config) -> MFOStatic:
    """The static MFO sizes and tau flavour of a config (`MFOStatic.from_config`; the spiral constant b is a
    traced number, `TrackerParams.mfo_spiral_b`, which `redetect.search` reads from its params)."""
    return MFOStatic.from_config(config)


def mfo_draws(frame_key, static: MFOStatic):
    """The random numbers of one MFO search, from the frame's key (`Located.key[1]`, u32[2]): split into
    k_init, k_normal, k_iter = jax.random.split(frame_key, 3) for mfo.draw_init_uniform, draw_init_normal
    and draw_uniform. The default `draw_fn` of `redetect_phase` and `step`.
    Returns (uniform_init01 f32[N, 2], normal_init f32[N, 2], uniform_draws f32[K, N, 2])."""
    k_init, k_normal, k_iter = jax.random.split(frame_key, 3)
    return (mfo.draw_init_uniform(k_init, static, 2), mfo.draw_init_normal(k_normal, static, 2),
            mfo.draw_uniform(k_iter, static, 2))


def template_ano_rate(mean_fitness, gammas):
    """a_ano = g1 / (1 + g2 exp(g3 (mean_fitness - g4))) (method.md §4.2). f32[] -> f32[]."""
    g1, g2, g3, g4 = gammas
    return g1 / (1 + g2 * jnp.exp(g3 * (mean_fitness - g4)))


def _patch_features(config: Config, geometry: Geometry, frame, frame_hw, center_yx, bg_area):
    """The background patch at `center_yx` and its translation features under the CF's Hann window."""
    patch = get_subwindow(frame, center_yx, bg_area, geometry.norm_bg_hw, config.subwindow_taps, frame_hw)
    window = dcf.hann_window(*geometry.cf_response_hw)
    feats = translation_features(patch, config.hog_cell_size) * window[..., None]
    return patch, feats


def _bacf_window(config: Config, geometry: Geometry, target_hw):
    """The BACF window of a target size (f32[2]): (side f32[], the square's side in frame pixels,
    bacf_search_factor * sqrt(h w); scale f32[], patch pixels per frame pixel, bacf_patch_hw / side)."""
    side = config.bacf_search_factor * jnp.sqrt(target_hw[0] * target_hw[1])
    return side, geometry.bacf_patch_hw[0] / side


def _bacf_features(config: Config, geometry: Geometry, frame, frame_hw, center_yx, target_hw):
    """The BACF window's patch at `center_yx` (f32[P, P, 3]), its translation features under a Hann window
    over its TB x TB cells (f32[TB, TB, C]) and its scale (patch px per frame px, `_bacf_window`)."""
    side, scale_b = _bacf_window(config, geometry, target_hw)
    patch = get_subwindow(frame, center_yx, jnp.stack([side, side]), geometry.bacf_patch_hw, config.subwindow_taps,
                          frame_hw)
    window = dcf.hann_window(geometry.bacf_cells, geometry.bacf_cells)
    return patch, translation_features(patch, config.hog_cell_size) * window[..., None], scale_b


def _bacf_support_cells(config: Config, geometry: Geometry, target_hw):
    """The target's size in cells of the BACF window (f32[2]): the filter's support and the label's sigma."""
    _, scale_b = _bacf_window(config, geometry, target_hw)
    return target_hw * scale_b / config.hog_cell_size


def _bacf_filter(config: Config, geometry: Geometry, state: TrackerState, sizes: TargetSizes,
                params: TrackerParams | None = None):
    """With `bacf`: the filter of the state's feature model (cf_num_f) by bacf_admm_iters ADMM steps from zero,
    its support the target box (`sizes.target_hw`) in cells of the window (`bacf.solve`). The filter of the
    model after frame t's update is what frame t + 1 detects with; it is solved there, from the stored model
    (the same numbers as solving it at t and storing it). Scaled to answer its model with a peak of 1
    (`bacf.unit_peak`), so the colour map merges with it as with Staple's DCF. Returns c64[C, TB, TB // 2 + 1]."""
    p = _params(config, params)
    if config.bacf_reliability:   # the reliable cells of the last training window (`_bacf_reliable_support`)
        support = state.cf_den_f
    else:
        support = bacf.support_mask(geometry.bacf_cells, _bacf_support_cells(config, geometry, sizes.target_hw))
    filter_f = bacf.solve(state.cf_num_f, state.cf_labels_f, support, p.bacf_lambda, p.bacf_mu0, p.bacf_beta,
                          p.bacf_mu_max, config.bacf_admm_iters)
    return bacf.unit_peak(filter_f, state.cf_num_f)


def _bacf_reliable_support(config: Config, geometry: Geometry, patch_b, grey, fg_hist, bg_hist, target_hw):
    """With `bacf_reliability`: the filter's support for the next frame, f32[TB, TB] of 0 / 1 (CSR-DCF's spatial
    reliability map, thresholded without its graph cut): the cells of the target box (`bacf.support_mask`)
    whose mean colour likelihood fg / (fg + bg) over the BACF window `patch_b` (f32[P, P, 3] in 0..255, the training
    window at the tracked centre) reaches bacf_reliability_threshold; the whole box when fewer than
    bacf_reliability_min_fill of its cells do (a target the colour model cannot tell from its surrounding)."""
    cells, cell = geometry.bacf_cells, config.hog_cell_size
    box = bacf.support_mask(cells, _bacf_support_cells(config, geometry, target_hw))
    likelihood = histogram.likelihood_map(histogram.bin_indices(patch_b, config.n_bins, grey), fg_hist, bg_hist)
    cell_mean = likelihood.reshape(cells, cell, cells, cell).mean(axis=(1, 3))
    reliable = box * (cell_mean >= config.bacf_reliability_threshold)
    enough = jnp.sum(reliable) >= config.bacf_reliability_min_fill * jnp.sum(box)
    return jnp.where(enough, reliable, box)


def _histograms(config: Config, geometry: Geometry, patch, grey, sizes: TargetSizes):
    """New fg/bg histograms of a background patch (Staple's updateHistModel, masks in patch pixels)."""
    idx = histogram.bin_indices(patch, config.n_bins, grey)
    nb = config.n_bins ** 3
    norm_fg_hw, norm_target_hw = sizes.fg_area * sizes.factor_yx, sizes.target_hw * sizes.factor_yx
    fg = histogram.compute_histogram(idx, histogram.box_mask(geometry.norm_bg_hw, norm_fg_hw), nb)
    bg = histogram.compute_histogram(idx, 1 - histogram.box_mask(geometry.norm_bg_hw, norm_target_hw), nb)
    return fg, bg


def _template(config, frame, frame_hw, center_yx, target_hw, color_table):
    return redetect.extract_template(frame, center_yx, target_hw, config.template_cells, config.hog_cell_size,
                                     color_table, config.template_kind, frame_hw)


def _check_color_table(config: Config, color_table):
    """The Color Names table is needed by the 42-dim template only, i.e. only with re-detection on."""
    if config.needs_color_table and color_table is None:
        raise ValueError("template_kind 'cn_grey_hog' with redetection needs a Color Names table: pass "
                         "color_table (jaxstaple.core.features.color_names_table.load_color_names(...).table)")


def init(config: Config, geometry: Geometry, frame, box_xywh, key=None, frame_hw=None,
         color_table=None, params: TrackerParams | None = None) -> TrackerState:
    """Train every model on the first frame. frame: uint8[H, W, 3] (or a crops.Crop of it holding
    `crops.init_read_region`, with frame_hw given); box_xywh: f32[4]; key: PRNG key
    (default PRNGKey(0)); frame_hw: f32[2] real size of a frame padded into a larger canvas (default:
    the frame's shape); color_table: f32[32768, 11], needed by the 42-dim template (re-detection on);
    params: the traced numbers (default config.params()).
    Returns the TrackerState (frame_index 0)."""
    _check_color_table(config, color_table)
    p = _params(config, params)
    if key is None:
        key = jax.random.PRNGKey(0)
    if frame_hw is None:
        if _is_crop(frame):
            raise ValueError("init on a Crop needs frame_hw: the real size of the frame it was cut from")
        frame_hw = frame.shape[:2]
    frame_hw = jnp.asarray(frame_hw, jnp.float32)
    center_yx, target_hw = box_to_center(box_xywh)
    # as `locate` keeps it: a box straddling the border by a sliver must not leave the frame on a blank frame
    center_yx = jnp.clip(center_yx, 0.0, frame_hw - 1)
    target_hw = jnp.maximum(_round(target_hw), 1.0)
    sizes = target_sizes(config, geometry, target_hw, jnp.float32(1.0), frame_hw, p)
    norm_target_hw = target_hw * sizes.factor_yx
    step_log = jnp.log(p.scale_step)
    min_sf = p.scale_step ** jnp.ceil(jnp.log(jnp.max(5.0 / sizes.bg_area)) / step_log)
    max_sf = p.scale_step ** jnp.floor(jnp.log(jnp.min(frame_hw / target_hw)) / step_log)
    if config.bacf:   # the label over the window's cells (BACF's sigma: the target's cells)
        sigma = jnp.sqrt(jnp.prod(_bacf_support_cells(config, geometry, target_hw))) * p.output_sigma_factor
        labels_f = dcf.gaussian_labels_f((geometry.bacf_cells, geometry.bacf_cells), sigma)
    else:
        sigma = jnp.sqrt(jnp.prod(norm_target_hw)) * p.output_sigma_factor / config.hog_cell_size
        labels_f = dcf.gaussian_labels_f(geometry.cf_response_hw, sigma)

    patch, feats = _patch_features(config, geometry, frame, frame_hw, center_yx, sizes.bg_area)
    if config.bacf:   # the feature model starts as frame 0's window (cf_den_f: unused, or the reliable support)
        patch_b, feats_b, _ = _bacf_features(config, geometry, frame, frame_hw, center_yx, target_hw)
        num_f, den_f = bacf.features_f(feats_b), jnp.zeros((1, 1), jnp.float32)
    else:
        num_f, den_f = dcf.train(feats, labels_f)
    grey = jnp.all(patch[..., 0] == patch[..., 1]) & jnp.all(patch[..., 1] == patch[..., 2])
    fg_hist, bg_hist = _histograms(config, geometry, patch, grey, sizes)
    if config.bacf_reliability:
        den_f = _bacf_reliable_support(config, geometry, patch_b, grey, fg_hist, bg_hist, target_hw)
    samples = scale.scale_samples(config, geometry, frame, center_yx, target_hw, jnp.float32(1.0), frame_hw, p)
    snum_f, sden_f = scale.train(samples, scale.scale_labels_f(config.num_scales, p.scale_sigma_factor))
    if config.redetection:
        template = _template(config, frame, frame_hw, center_yx, target_hw, color_table)
    else:   # unused: keep the state small
        template = jnp.zeros((1, 1, num_template_channels(config.template_kind)), jnp.float32)
    return TrackerState(
        center_yx=center_yx, prev_center_yx=center_yx, base_target_hw=target_hw, scale_factor=jnp.float32(1.0),
        min_scale_factor=min_sf.astype(jnp.float32), max_scale_factor=max_sf.astype(jnp.float32),
        norm_target_hw=norm_target_hw, cf_labels_f=labels_f, cf_num_f=num_f, cf_den_f=den_f,
        fg_hist=fg_hist, bg_hist=bg_hist, grey=grey, scale_num_f=snum_f, scale_den_f=sden_f,
        w_pwp=_initial_pwp_weight(config, p), apce_sum=jnp.float32(0.0), fmax_sum=jnp.float32(0.0),
        history_count=jnp.int32(0), template=template, match_fitness=jnp.float32(1.0),
        unreliable_run=jnp.int32(0), anchor_center_yx=center_yx, anchor_velocity_yx=jnp.zeros(2, jnp.float32),
        frame_index=jnp.int32(0), key=key, frame_hw=frame_hw,
        # a Crop records the crop's shape here: batch.program, which cuts crops, stores the canvas's
        frame_hw_marker=jnp.zeros((0,) + tuple((frame.pixels if _is_crop(frame) else frame).shape[:2]),
                                  jnp.float32))


def _initial_pwp_weight(config: Config, p: TrackerParams):
    """w_pwp of frame 1: merge_factor (method.md §3), inside fusion_weight_bounds when the fusion is adaptive."""
    w = jnp.asarray(p.merge_factor, jnp.float32)
    if not config.adaptive_fusion:
        return w
    lo, hi = p.fusion_weight_bounds
    return jnp.minimum(jnp.maximum(w, lo), hi)


def patch_has_texture(patch, min_std: ArrayLike):
    """False for a patch without texture (a black, white or constant frame). patch: f32[h, w, 3] in
    0..255. Its grey-level standard deviation must reach `min_std`."""
    return jnp.std(jnp.mean(patch, axis=-1)) >= min_std


class _Translation(NamedTuple):
    center_yx: jax.Array      # f32[2] the merged response's peak as a frame position
    apce: jax.Array           # f32[]  of the CF response
    fmax: jax.Array           # f32[]
    peak: jax.Array           # f32[]  maximum of the merged response
    w_next: jax.Array         # f32[]  adaptive fusion weight for the next frame
    usable: jax.Array         # bool[] the patch had texture


def _translation(config: Config, geometry: Geometry, state: TrackerState, frame, center_yx,
                 sizes: TargetSizes, p: TrackerParams, filter_f=None) -> _Translation:
    """Staple's translation step around `center_yx` with the current models (method.md §1 steps 1-2); `sizes` at
    the state's scale factor. With `bacf`: the BACF filter (`filter_f`, `_bacf_filter`) over its large window and
    the colour centre likelihood over the same window (the target box in its pixels), merged over
    `geometry.bacf_delta_hw` (method.md §11)."""
    frame_hw = state.frame_hw
    if config.bacf:
        patch, feats, scale_b = _bacf_features(config, geometry, frame, frame_hw, center_yx, sizes.target_hw)
        delta_hw, factor_yx = geometry.bacf_delta_hw, scale_b
        response_cf = bacf.detect(filter_f, feats)
        pwp_target_hw = sizes.target_hw * scale_b
    else:
        patch, feats = _patch_features(config, geometry, frame, frame_hw, center_yx, sizes.bg_area)
        delta_hw, factor_yx = geometry.norm_delta_hw, sizes.factor_yx
        response_cf = dcf.detect(state.cf_num_f, state.cf_den_f, feats, p.lambda_)
        pwp_target_hw = state.norm_target_hw
    response_cf = dcf.search_window_response(response_cf, delta_hw, config.hog_cell_size)
    idx = histogram.bin_indices(patch, config.n_bins, state.grey)
    likelihood = histogram.likelihood_map(idx, state.fg_hist, state.bg_hist)
    response_pwp = histogram.center_likelihood(likelihood, pwp_target_hw, delta_hw)

    apce_cf, fmax_cf = confidence.apce(response_cf), confidence.fmax(response_cf)
    if config.adaptive_fusion:
        w_raw = fusion.raw_pwp_weight(confidence.fmax(response_pwp), confidence.apce(response_pwp), fmax_cf, apce_cf)
        w_next = fusion.update_pwp_weight(state.w_pwp, w_raw, delta=p.fusion_delta)
        w_next = jnp.clip(w_next, *p.fusion_weight_bounds)
    else:
        w_next = state.w_pwp
    response = fusion.fuse(response_cf, response_pwp, state.w_pwp)
    peak = jnp.argmax(response.reshape(-1))
    dh, dw = delta_hw
    disp = jnp.stack([peak // dw, peak % dw]).astype(jnp.float32) - jnp.asarray([(dh - 1) / 2, (dw - 1) / 2])
    moved = jnp.clip(center_yx + disp / factor_yx, 0.0, frame_hw - 1)   # Staple lets it leave the frame
    usable = patch_has_texture(patch, p.degenerate_std) if config.skip_degenerate_frames else jnp.bool_(True)
    return _Translation(moved, apce_cf, fmax_cf, jnp.max(response), w_next, usable)


def locate(config: Config, geometry: Geometry, state: TrackerState, frame,
           params: TrackerParams | None = None) -> Located:
    """Phase 1: the translation estimate and its confidence (method.md §1 steps 1-3). On a frame without texture
    (`usable` False) the result is marked unreliable and `finish` keeps the state as it was."""
    p = _params(config, params)
    sizes = target_sizes(config, geometry, state.base_target_hw, state.scale_factor, state.frame_hw, p)
    filter_f = _bacf_filter(config, geometry, state, sizes, p) if config.bacf else None
    tr = _translation(config, geometry, state, frame, search_center(config, state, p), sizes, p, filter_f)
    reliable = confidence.reliability(tr.apce, tr.fmax, state.apce_sum, state.fmax_sum, state.history_count,
                                      p.lambda_apce, p.lambda_f) & tr.usable
    key, frame_key = jax.random.split(state.key)
    return Located(center_yx=tr.center_yx, reliable=reliable, apce=tr.apce, fmax=tr.fmax, w_pwp=state.w_pwp,
                   w_pwp_next=tr.w_next, response_peak=tr.peak, redetected=jnp.bool_(False),
                   redetect_accepted=jnp.bool_(False), mfo_fitness=jnp.float32(jnp.nan),
                   mfo_mean_fitness=jnp.float32(jnp.nan), key=jnp.stack([key, frame_key]),
                   candidate_center_yx=tr.center_yx, usable=tr.usable, sizes=sizes, bacf_filter_f=filter_f)


def search_center(config: Config, state: TrackerState, params: TrackerParams | None = None):
    """Where `locate` crops its search patch (f32[2]): the last centre, or with `motion_search` the
    constant-velocity prediction centre + search_velocity_gain * anchor_velocity_yx, clipped to the frame.
    The velocity is the reliable-frame one of `update_motion_prior` (an exponential average of the per-frame
    motion: the steady state of a constant-velocity Kalman filter), so a target that moves fast stays inside
    the search window, and one that was lost keeps drifting the way it went."""
    if not config.motion_search:
        return state.center_yx
    p = _params(config, params)
    return jnp.clip(state.center_yx + p.search_velocity_gain * state.anchor_velocity_yx, 0.0, state.frame_hw - 1)


def motion_consistent(config: Config, state: TrackerState, center_yx, target_hw, params: TrackerParams | None = None):
    """Whether a re-detected centre (f32[2]) lies within redetect_motion_radius target sizes (sqrt of the
    target_hw f32[2] area, times `search_prior`'s sigma growth) of `search_prior`'s prediction: bool[].
    Always True without `redetect_motion_gate`."""
    if not config.redetect_motion_gate:
        return jnp.bool_(True)
    p = _params(config, params)
    predicted, growth = search_prior(config, state, p)
    radius = p.redetect_motion_radius * growth * jnp.sqrt(target_hw[0] * target_hw[1])
    return jnp.sum((center_yx - predicted) ** 2) <= radius ** 2


def wants_redetection(located: Located):
    """R = 0 on a frame with texture: the frames `redetect_phase` runs on (bool[])."""
    return ~located.reliable & located.usable


def search_prior(config: Config, state: TrackerState, params: TrackerParams | None = None):
    """Where the lost target is expected this frame: (centre f32[2], sigma scale f32[]).

    Default (the paper): P_{t-1} + v (P_{t-1} - P_{t-2}). With `redetect_motion_prior`: the last reliable
    position moved on by the reliable-frame velocity for the frames lost so far (capped at
    `redetect_max_coast`), with a Gaussian sigma that widens by `redetect_sigma_growth` per frame lost."""
    p = _params(config, params)
    if config.redetect_motion_prior:
        lost = jnp.minimum(state.unreliable_run + 1, p.redetect_max_coast).astype(jnp.float32)
        moved = state.anchor_center_yx + state.anchor_velocity_yx * lost
        growth = jnp.minimum(1.0 + p.redetect_sigma_growth * lost, p.redetect_sigma_max_growth)
    else:
        moved = state.center_yx + p.mfo_velocity_factor * (state.center_yx - state.prev_center_yx)
        growth = jnp.float32(1.0)
    return jnp.clip(moved, 0.0, state.frame_hw - 1), growth


def redetect_phase(config: Config, geometry: Geometry, state: TrackerState, frame, located: Located,
                   color_table=None, draw_fn=None, params: TrackerParams | None = None) -> Located:
    """Phase 2: MFO re-detection around the predicted position (method.md §4). Call it only when it is needed
    (`step` gates it with lax.cond on `wants_redetection`); it always runs the search when called.
    draw_fn(frame_key, params) gives the search's random numbers (default `mfo_draws`), frame_key =
    located.key[1].

    Acceptance (OPEN in method.md §4, measured in docs/results.md): the best moth must beat the CF position's
    fitness and reach `redetect_min_ratio` of what a true match scores; with `redetect_verify` the
    translation step re-run at the candidate must also pass the R test and beat the current merged peak
    (then its own peak is the new position); and the tracker must have been unreliable for
    `redetect_min_unreliable` frames in a row; with `redetect_motion_gate` the new centre must also be one the
    target's motion explains (`motion_consistent`)."""
    p = _params(config, params)
    target_hw = located.sizes.target_hw
    draws = (draw_fn or mfo_draws)(located.key[1], mfo_static(config))
    predicted, growth = search_prior(config, state, p)
    use_prior = config.mfo_gaussian_init or config.redetect_motion_prior
    plan = redetect.SearchPlan(region_center_yx=predicted if use_prior else state.center_yx, target_hw=target_hw,
                               candidate_yx=located.center_yx, init_mean_yx=predicted,
                               init_std_yx=p.mfo_sigma_factor * growth * target_hw)
    result = redetect.search(config, frame, state.template, plan, draws, color_table, state.frame_hw, p)
    # the candidate must beat the CF's position and look like a true match: its fitness must reach
    # redetect_min_ratio of what the tracked target scored on reliable frames
    accept = ((result.best_fitness > result.candidate_fitness + p.redetect_accept_margin)
              & (result.best_fitness > p.redetect_min_ratio * state.match_fitness)
              & (state.unreliable_run + 1 >= p.redetect_min_unreliable))
    new_center = result.center_yx
    if config.redetect_verify:
        check = _translation(config, geometry, state, frame, result.center_yx, located.sizes, p, located.bacf_filter_f)
        confident = confidence.reliability(check.apce, check.fmax, state.apce_sum, state.fmax_sum,
                                           state.history_count, p.lambda_apce, p.lambda_f)
        accept = accept & confident & (check.peak > located.response_peak)
        new_center = check.center_yx
    accept = accept & motion_consistent(config, state, new_center, target_hw, p)
    return located._replace(center_yx=jnp.where(accept, new_center, located.center_yx),
                            redetected=jnp.bool_(True), redetect_accepted=accept,
                            mfo_fitness=result.best_fitness, mfo_mean_fitness=result.mean_fitness)


def _learning_rate_multiplier(config: Config, p: TrackerParams, reliable):
    """Factor on every model's learning rate: 1 while R = 1; while R = 0 as `unreliable_update` says (OPEN
    in method.md §1 step 5). f32[]."""
    if config.unreliable_update == "normal":
        return jnp.float32(1.0)
    off = 0.0 if config.unreliable_update == "freeze" else p.unreliable_lr_factor
    return jnp.where(reliable, 1.0, off).astype(jnp.float32)


def learns_normally(config: Config, state: TrackerState, located: Located, params: TrackerParams | None = None):
    """Whether this frame's CF, histograms and scale filter learn at the full rate (bool[]): on a reliable
    frame (R = 1), and with `consistent_learning` also on an unreliable one whose translation result is still
    consistent: R's test passes at the laxer ratios learn_lambda_apce / learn_lambda_f against the same
    reference (the CF peak is still sharp and high), on a frame with texture, and no re-detection jump was
    taken (the box is where the translation step put it). The gate (lambda_apce / lambda_f) then decides
    where MFO searches, not how fast a target that is still tracked is learned (method.md D21).
    Without the switch: R."""
    if not config.consistent_learning:
        return located.reliable
    p = _params(config, params)
    steady = confidence.reliability(located.apce, located.fmax, state.apce_sum, state.fmax_sum, state.history_count,
                                    p.learn_lambda_apce, p.learn_lambda_f)
    return located.reliable | (steady & located.usable & ~located.redetect_accepted)


def scale_search(config: Config, geometry: Geometry, state: TrackerState, frame, located: Located,
                 params: TrackerParams | None = None) -> ScaleSearch:
    """DSST scale search at the located position: the best of num_scales samples around the state's scale
    factor (kept while R = 0 with `freeze_scale_while_unreliable`), clipped to the state's bounds."""
    p = _params(config, params)
    scale_index = jnp.int32(config.num_scales // 2)
    if not config.scale_adaptation:
        return ScaleSearch(scale_factor=state.scale_factor, scale_index=scale_index, samples=None)
    features = scale.scale_samples(config, geometry, frame, located.center_yx, state.base_target_hw,
                                   state.scale_factor, state.frame_hw, p, windowed=False)
    samples = features * scale.scale_window(config.num_scales)[None]
    scale_response = scale.detect(state.scale_num_f, state.scale_den_f, samples, p.lambda_)
    scale_index = jnp.argmax(scale_response).astype(jnp.int32)
    if config.freeze_scale_while_unreliable:   # do not trust an unreliable frame's scale estimate
        scale_index = jnp.where(located.reliable, scale_index, config.num_scales // 2)
    factors = scale.scale_factors(config.num_scales, p.scale_step)
    scale_factor = jnp.clip(state.scale_factor * factors[scale_index], state.min_scale_factor, state.max_scale_factor)
    return ScaleSearch(scale_factor=scale_factor, scale_index=scale_index, samples=samples, features=features)


# How many scale samples the update extracts anew when the scale changed (`scale_training_samples`): a step of
# k scales leaves |k| of the new sizes outside the search's, one of them an end sample (weight 0 in the Hann
# window over scales: never needed), so 2 covers |k| <= 3 (most changes are one step, which needs none); more
# falls back to extracting all of them
_NEW_SCALE_SAMPLES = 2


def scale_training_samples(config: Config, geometry: Geometry, state: TrackerState, frame, located: Located,
                           search: ScaleSearch, params: TrackerParams | None = None):
    """The scale update's samples (at the new scale factor, at the located centre) from the search's: a sample
    depends on the frame, the centre and its integer pixel size only (`scale.sample_features`), and the new
    scale's sizes are mostly sizes the search already cropped (shifted by the chosen step), so those columns are
    the search's (bit for bit) and only the sizes it did not crop are extracted (at most _NEW_SCALE_SAMPLES; the
    two end samples never: the window over scales weighs them 0). Each column is matched by its size, so
    rounding never pairs two different crops.

    Returns (samples f32[D, S], windowed as `scale.scale_samples`; complete bool[]: False when more sizes were
    new: then some samples are wrong and the caller extracts all S, `update_scale_filter`). Without scale
    adaptation: (None, True)."""
    if not config.scale_adaptation or search.features is None:
        return None, jnp.bool_(True)
    p = _params(config, params)
    num = config.num_scales
    factors = scale.scale_factors(num, p.scale_step)
    window = scale.scale_window(num)
    old = scale.scale_sample_sizes(state.base_target_hw, state.scale_factor, factors)
    new = scale.scale_sample_sizes(state.base_target_hw, search.scale_factor, factors)
    same = jnp.all(new[:, None] == old[None], axis=-1)              # [new S, old S]
    # an unmatched end column keeps a search column: times its window weight 0 it is 0 as the true one would be
    missing = ~jnp.any(same, axis=1) & (window > 0)
    features = search.features[:, jnp.argmax(same, axis=1)]
    m = min(_NEW_SCALE_SAMPLES, num)
    if m > 0:
        todo = jnp.nonzero(missing, size=m, fill_value=num // 2)[0]     # the new sizes (a spare slot: the middle)
        extra = scale.sample_features(config, geometry, frame, located.center_yx, new[todo], state.frame_hw)
        columns = jnp.arange(num)
        for i in range(m):
            put = (columns == todo[i]) & missing[todo[i]]
            features = jnp.where(put[None], extra[:, i:i + 1], features)
    return features * window[None], jnp.sum(missing) <= m


def update_cf(config: Config, state: TrackerState, feats, lr_mult, params: TrackerParams | None = None):
    """The correlation filter learns the new patch's features (f32[h, w, C], windowed) at
    learning_rate_cf * lr_mult. With `bacf`: the feature model (cf_num_f) learns the BACF window's features
    (f32[TB, TB, C]) at bacf_learning_rate * lr_mult (`bacf.update_model`; cf_den_f is kept). Returns the new
    (cf_num_f, cf_den_f)."""
    p = _params(config, params)
    if config.bacf:
        return bacf.update_model(state.cf_num_f, feats, p.bacf_learning_rate * lr_mult), state.cf_den_f
    new_num_f, new_den_f = dcf.train(feats, state.cf_labels_f)
    return dcf.update(state.cf_num_f, state.cf_den_f, new_num_f, new_den_f, p.learning_rate_cf * lr_mult)


def update_histograms(config: Config, geometry: Geometry, state: TrackerState, patch, sizes: TargetSizes,
                      lr_mult, params: TrackerParams | None = None):
    """The colour model learns the new patch's fg / bg histograms (`sizes` at the new scale) at
    learning_rate_pwp * lr_mult. Returns the new (fg_hist, bg_hist)."""
    p = _params(config, params)
    new_fg, new_bg = _histograms(config, geometry, patch, state.grey, sizes)
    return optax.incremental_update((new_fg, new_bg), (state.fg_hist, state.bg_hist), p.learning_rate_pwp * lr_mult)


def all_training_samples(config: Config, geometry: Geometry, state: TrackerState, frame, located: Located,
                          search: ScaleSearch, p: TrackerParams):
    """The S scale samples at the new scale factor, every one extracted (`scale_training_samples`' fallback).
    f32[D, S], windowed."""
    return scale.scale_samples(config, geometry, frame, located.center_yx, state.base_target_hw, search.scale_factor,
                               state.frame_hw, p)


def update_scale_filter(config: Config, geometry: Geometry, state: TrackerState, frame, located: Located,
                        search: ScaleSearch, lr_mult, params: TrackerParams | None = None, samples=None):
    """The scale filter learns the scale samples at the new scale factor, at learning_rate_scale * lr_mult
    (unchanged without scale adaptation). Returns the new (scale_num_f, scale_den_f).
    samples: those samples when the caller has them (f32[D, S]; the batch computes them for all lanes).
    Else: the search's when the scale did not change (about 60% of the dev frames), else the search's
    reused with the few new sizes extracted (`scale_training_samples`), else all S extracted; each under
    `lax.cond` (under vmap a select: `jaxstaple.batch` passes `samples` instead)."""
    p = _params(config, params)
    if not config.scale_adaptation:
        return state.scale_num_f, state.scale_den_f
    if samples is None:
        def changed():
            reused, complete = scale_training_samples(config, geometry, state, frame, located, search, p)
            return jax.lax.cond(complete, lambda: reused,
                                lambda: all_training_samples(config, geometry, state, frame, located, search, p))
        samples = jax.lax.cond(search.scale_factor == state.scale_factor, lambda: search.samples, changed)
    new_num_f, new_den_f = scale.train(samples, scale.scale_labels_f(config.num_scales, p.scale_sigma_factor))
    return scale.update(state.scale_num_f, state.scale_den_f, new_num_f, new_den_f,
                        p.learning_rate_scale * lr_mult)


def update_template(config: Config, state: TrackerState, frame, located: Located, sizes: TargetSizes,
                    color_table=None, params: TrackerParams | None = None):
    """The re-detection template (method.md §4.2) and the running fitness of a true match, at the tracked box
    (`sizes` at the new scale): the fitness learns on reliable frames; the template every
    template_interval frames, at a_sta when R = 1, a_ano after a re-detection. Unchanged without
    re-detection. Returns the new (template, match_fitness)."""
    p = _params(config, params)
    if not config.redetection:
        return state.template, state.match_fitness
    reliable, template = located.reliable, state.template
    ano = template_ano_rate(jnp.nan_to_num(located.mfo_mean_fitness, nan=0.0), p.template_ano_gammas)
    rate = jnp.where(reliable, p.template_lr_stable, jnp.where(located.redetected, ano, 0.0))
    rate = jnp.where((state.frame_index + 1) % p.template_interval == 0, rate, 0.0)
    phi_new = _template(config, frame, state.frame_hw, located.center_yx, sizes.target_hw, color_table)
    match = jnp.sum(phi_new * template) / (jnp.sqrt(jnp.sum(phi_new**2) * jnp.sum(template**2)) + 1e-12)
    match_fitness = jnp.where(reliable, optax.incremental_update(match, state.match_fitness, p.match_fitness_rate),
                              state.match_fitness)
    return optax.incremental_update(phi_new, template, rate), match_fitness


def update_motion_prior(config: Config, state: TrackerState, located: Located, params: TrackerParams | None = None):
    """What a later re-detection predicts from (`search_prior`): the centre on the last reliable (or
    re-detected) frame, the smoothed motion per frame over reliable frames (a target that moves while
    hidden), and the count of unreliable frames in a row. Returns the new (anchor_center_yx,
    anchor_velocity_yx, unreliable_run)."""
    p = _params(config, params)
    reliable, center_yx = located.reliable, located.center_yx
    step_motion = center_yx - state.center_yx
    anchor_velocity = jnp.where(reliable, optax.incremental_update(step_motion, state.anchor_velocity_yx,
                                                                   p.velocity_rate), state.anchor_velocity_yx)
    found = reliable | located.redetect_accepted
    anchor_center = jnp.where(found, center_yx, state.anchor_center_yx)
    unreliable_run = jnp.where(found, 0, state.unreliable_run + 1).astype(jnp.int32)
    return anchor_center, anchor_velocity, unreliable_run


def finish(config: Config, geometry: Geometry, state: TrackerState, frame, located: Located,
           color_table=None, params: TrackerParams | None = None, search: ScaleSearch | None = None,
           scale_samples=None):
    """Phase 3: scale search at the chosen position, then every model update (method.md §1 step 5), each on
    the sizes at the new scale. Returns (new TrackerState, StepOutput).
    search / scale_samples: this frame's `scale_search` and the scale update's samples when the caller has
    computed them (the batch does, for every lane at once: `jaxstaple.batch.program`); default: computed here."""
    p = _params(config, params)
    lr_mult = _learning_rate_multiplier(config, p, learns_normally(config, state, located, p))
    if search is None:
        search = scale_search(config, geometry, state, frame, located, p)
    sizes = target_sizes(config, geometry, state.base_target_hw, search.scale_factor, state.frame_hw, p)
    patch, feats = _patch_features(config, geometry, frame, state.frame_hw, located.center_yx, sizes.bg_area)
    if config.bacf:   # Staple's patch still trains the colour model; the filter's model learns the large window
        patch_b, feats, _ = _bacf_features(config, geometry, frame, state.frame_hw, located.center_yx,
                                           sizes.target_hw)
    cf_num_f, cf_den_f = update_cf(config, state, feats, lr_mult, p)
    fg_hist, bg_hist = update_histograms(config, geometry, state, patch, sizes, lr_mult, p)
    if config.bacf_reliability:   # the next frame's support, from this frame's window and colour model
        cf_den_f = _bacf_reliable_support(config, geometry, patch_b, state.grey, fg_hist, bg_hist, sizes.target_hw)
    scale_num_f, scale_den_f = update_scale_filter(config, geometry, state, frame, located, search, lr_mult, p,
                                                   scale_samples)
    template, match_fitness = update_template(config, state, frame, located, sizes, color_table, p)
    apce_sum, fmax_sum, count = confidence.update_history(
        state.apce_sum, state.fmax_sum, state.history_count, located.apce, located.fmax, located.reliable,
        reliable_only=config.history_reliable_only)
    anchor_center, anchor_velocity, unreliable_run = update_motion_prior(config, state, located, p)
    apce_sum, fmax_sum, count = confidence.reset_history(apce_sum, fmax_sum, count, unreliable_run,
                                                         p.history_reset_after)
    new_state = state._replace(
        center_yx=located.center_yx, prev_center_yx=state.center_yx, scale_factor=search.scale_factor,
        cf_num_f=cf_num_f, cf_den_f=cf_den_f, fg_hist=fg_hist, bg_hist=bg_hist, scale_num_f=scale_num_f,
        scale_den_f=scale_den_f, w_pwp=located.w_pwp_next, apce_sum=apce_sum, fmax_sum=fmax_sum,
        history_count=count, template=template, match_fitness=match_fitness, unreliable_run=unreliable_run,
        anchor_center_yx=anchor_center, anchor_velocity_yx=anchor_velocity, frame_index=state.frame_index + 1,
        key=located.key[0])
    out = StepOutput(box_xywh=center_to_box(located.center_yx, sizes.target_hw), match_fitness=match_fitness,
                     scale_index=search.scale_index, **{f: getattr(located, f) for f in _FROM_LOCATED})
    if config.skip_degenerate_frames:
        new_state, out = _keep_on_unusable(config, state, located, new_state, out)
    return new_state, out


def _keep_on_unusable(config: Config, state: TrackerState, located: Located, new_state, out):
    """On a frame without texture (black, white, constant): no scale step, no learning, no move; only the
    frame counter and the key advance, and the output shows the old box."""
    keep = lambda new, old: jnp.where(located.usable, new, old)
    frozen = jax.tree.map(keep, new_state, state)._replace(frame_index=new_state.frame_index, key=new_state.key)
    old_box = center_to_box(state.center_yx, located.sizes.target_hw)
    out = out._replace(box_xywh=keep(out.box_xywh, old_box), center_yx=keep(out.center_yx, state.center_yx),
                       scale_index=keep(out.scale_index, jnp.int32(config.num_scales // 2)))
    return frozen, out


def step(config: Config, geometry: Geometry, state: TrackerState, frame, color_table=None, draw_fn=None,
         params: TrackerParams | None = None):
    """Track one frame: returns (new TrackerState, StepOutput). frame: uint8[H, W, 3], same size as at init.
    Re-detection runs under `lax.cond` on R, so a reliable frame does not pay for it (under `vmap` a
    cond on a batched predicate runs both branches: jaxstaple.batch gates on "any lane" instead).
    draw_fn: the MFO draws of `redetect_phase` (default `mfo_draws`); params: the traced numbers
    (default config.params())."""
    _check_color_table(config, color_table)
    p = _params(config, params)
    located = locate(config, geometry, state, frame, p)
    if config.redetection:
        # draw_fn is passed on only when given: redetect_phase's own default otherwise
        search_phase = redetect_phase if draw_fn is None else functools.partial(redetect_phase, draw_fn=draw_fn)
        located = jax.lax.cond(
            wants_redetection(located),
            lambda l: search_phase(config, geometry, state, frame, l, color_table, params=p), lambda l: l, located)
    return finish(config, geometry, state, frame, located, color_table, p)

