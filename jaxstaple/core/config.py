"""Tracker configuration: one frozen dataclass for users, split in two for `jax.jit`.

`StapleConfig` holds every knob (field names taken from Staple's params.txt). Presets live in
`jaxstaple.configs`; change a field with `dataclasses.replace(cfg, field=value)` (a typo is an error).

Inside the tracker a config is two things (docs/design.md, "Static shapes, traced numbers"):

- `config.static()`: a `StaticConfig`, frozen and hashable, with the fields that fix array shapes or
  select code (cell sizes, number of scales, switches, template kind, geometry kind, MFO sizes, ...).
  It is the static argument of every jitted function: two configs that differ only in numbers have
  the same StaticConfig and share one compiled program.
- `config.params()`: a `TrackerParams`, a NamedTuple of float32 / int32 scalars (and two short
  vectors) with the numbers that only enter arithmetic (learning rates, lambdas, merge factor, fusion
  delta, acceptance ratios, MFO spiral b, ...). It is a traced argument (a pytree): changing a value
  does not recompile, and a batch of lanes can carry one TrackerParams per lane.

`StapleConfig.from_parts(static, params)` puts the two back together (host values).

Every field is checked when a config is made (`check_field`, from `__post_init__`: so also by
`dataclasses.replace`): its type, the dtype the tracker computes it in (int32 counts, numbers finite as
float32: the TrackerParams annotations, `PARAM_LEAVES`) and its own range, in one ValueError naming the
field, the value and the allowed range. `parse_field(name, text)` reads a field's value from `--set`
text with the same check (the sweep's and the TraX server's `--set`).
"""
from __future__ import annotations

import dataclasses
import numbers
import os
import re
from typing import Annotated, Any, NamedTuple, get_type_hints

import numpy as np

from .features.channels import HOG, TEMPLATE_KINDS, uses_color_names

__all__ = ["StapleConfig", "StaticConfig", "TrackerParams", "TRACED_FIELDS", "STATIC_FIELDS", "PARAM_LEAVES",
           "FIELD_KINDS", "check_field", "check_params", "parse_field", "Leaf", "F32", "I32", "F32x2", "F32x4"]

_GEOMETRIES = ("fixed", "exact", "bucketed")
_UNRELIABLE_UPDATES = ("normal", "slow", "freeze")


class Leaf(NamedTuple):
    """The dtype and shape of one `TrackerParams` leaf (one lane's: a batch adds a leading axis B)."""

    dtype: type
    shape: tuple = ()


# The annotations of TrackerParams: `PARAM_LEAVES` reads every leaf's dtype and shape from them, so the
# dtype a number is traced with (`params()`) and the range it is checked against (`check_field`) come
# from one place.
F32 = Annotated[np.ndarray, Leaf(np.float32)]
I32 = Annotated[np.ndarray, Leaf(np.int32)]
F32x2 = Annotated[np.ndarray, Leaf(np.float32, (2,))]
F32x4 = Annotated[np.ndarray, Leaf(np.float32, (4,))]


class TrackerParams(NamedTuple):
    """The traced numbers of a `StapleConfig` (same names; its comments say what each one is).

    Each leaf's annotation is its dtype and shape (F32: f32[], I32: i32[], F32x2 / F32x4: f32[2] / f32[4];
    add a leading axis B for per-lane values in a batch): `params()` casts to it and `check_field` checks
    every value against its range (`PARAM_LEAVES`). None of them changes a shape or a code path; every
    field of StapleConfig not listed here is a `StaticConfig` field. Build one with `StapleConfig.params()`.
    """

    inner_padding: F32              # enters the fg area's value, not a shape
    output_sigma_factor: F32        # the CF label's sigma (a value of the traced label)
    lambda_: F32
    learning_rate_cf: F32
    learning_rate_pwp: F32
    merge_factor: F32               # the fixed fusion weight / the adaptive weight's start value
    learning_rate_scale: F32
    scale_sigma_factor: F32
    scale_step: F32                 # the values of the num_scales factors (their count is static)
    fusion_delta: F32
    lambda_apce: F32
    lambda_f: F32
    mfo_spiral_b: F32
    mfo_velocity_factor: F32
    mfo_sigma_factor: F32
    template_interval: I32          # i32[]
    template_lr_stable: F32
    template_ano_gammas: F32x4      # f32[4]
    redetect_accept_margin: F32
    redetect_min_ratio: F32
    match_fitness_rate: F32
    redetect_min_unreliable: I32    # i32[]
    redetect_max_coast: I32         # i32[]
    redetect_sigma_growth: F32
    redetect_sigma_max_growth: F32
    velocity_rate: F32
    degenerate_std: F32
    fusion_weight_bounds: F32x2     # f32[2] (lo, hi)
    unreliable_lr_factor: F32
    search_velocity_gain: F32       # motion_search: the prediction's share of the smoothed velocity
    redetect_motion_radius: F32     # redetect_motion_gate: largest jump from the prediction, in target sizes
    history_reset_after: I32        # i32[] reliability reference restarts after this many unreliable frames (0: never)
    learn_lambda_apce: F32          # consistent_learning: R's test at these ratios keeps the full learning rate
    learn_lambda_f: F32
    bacf_lambda: F32                # bacf: the filter's ridge regulariser (BACF's lambda)
    bacf_mu0: F32                   # bacf: ADMM's first penalty mu
    bacf_beta: F32                  # bacf: mu grows by this factor per ADMM step ...
    bacf_mu_max: F32                # ... up to this
    bacf_learning_rate: F32         # bacf: learning rate of the running feature model


TRACED_FIELDS = TrackerParams._fields


def _leaves(params_type) -> dict:
    """{field: Leaf} read off the annotations of a TrackerParams class (TypeError for a leaf without one)."""
    hints = get_type_hints(params_type, include_extras=True)
    leaves = {}
    for name in params_type._fields:
        leaf = next((m for m in getattr(hints.get(name), "__metadata__", ()) if isinstance(m, Leaf)), None)
        if leaf is None:
            raise TypeError(f"TrackerParams.{name}: annotate it F32, I32, F32x2 or F32x4 (its dtype is read from there)")
        leaves[name] = leaf
    return leaves


PARAM_LEAVES = _leaves(TrackerParams)     # {field: Leaf(dtype, shape)}: the one dtype table of the traced numbers
_INT_FIELDS = tuple(name for name, leaf in PARAM_LEAVES.items() if leaf.dtype == np.int32)


@dataclasses.dataclass(frozen=True)
class StapleConfig:
    """Every knob of the tracker. Staple's own names and defaults (method.md §5) unless noted.

    The fields named in `TrackerParams` are traced numbers (`params()`); all others are static
    (`static()`). Both kinds are set here, the same way."""

    # --- Staple: areas and features -------------------------------------------------------------
    hog_cell_size: int = 4
    fixed_area: float = 150.0**2           # area of the normalised background patch, norm pixels^2
    n_bins: int = 32                       # histogram bins per RGB channel (joint n_bins^3 histogram)
    inner_padding: float = 0.2             # fg_area = target_sz - inner_padding * avg_dim
    search_padding: float = 1.0            # bg_area = target_sz + search_padding * avg_dim (Staple: 1, a window 2x
                                           # a square target; static: it fixes the geometry's search radius)
    # --- Staple: correlation filter -------------------------------------------------------------
    output_sigma_factor: float = 1.0 / 16
    lambda_: float = 1e-3                  # `lambda` in params.txt (a Python keyword)
    learning_rate_cf: float = 0.01
    # --- Staple: colour model and merge ---------------------------------------------------------
    learning_rate_pwp: float = 0.04
    merge_factor: float = 0.3              # weight of the histogram response (fixed fusion)
    # --- Staple: DSST scale filter --------------------------------------------------------------
    scale_adaptation: bool = True
    hog_scale_cell_size: int = 4
    learning_rate_scale: float = 0.025
    scale_sigma_factor: float = 1.0 / 4
    num_scales: int = 33
    scale_model_factor: float = 1.0
    scale_step: float = 1.02
    scale_model_max_area: float = 32.0 * 16
    # --- jaxstaple: static shapes (docs/design.md, "Fixed shapes") ------------------------------
    geometry: str = "bucketed"             # "bucketed": Staple's shapes for the box's aspect bucket (one
                                           #   program per bucket; reproduces Staple: docs/results.md)
                                           # "fixed": one square normalised patch for every sequence
                                           # "exact": Staple's per-sequence shapes (recompiles per aspect)
    aspect_bucket_ratio: float = 2.0 ** 0.25   # "bucketed": neighbouring buckets' h/w differ by this factor
    # --- the paper: confidence, fusion, re-detection (method.md §2-4); all off in Staple -----------------
    adaptive_fusion: bool = False          # method.md §3: APCE*Fmax-weighted merge instead of merge_factor
    fusion_delta: float = 0.045            # learning rate of the fusion weight
    redetection: bool = False              # method.md §4: MFO re-detection when the CF result is unreliable
    lambda_apce: float = 0.2               # R = 1 iff APCE > lambda_apce * mean APCE ...
    lambda_f: float = 0.3                  # ... and Fmax > lambda_f * mean Fmax (method.md §2; OPEN, tuned on the
                                           # dev sequences: docs/results.md)
    history_reliable_only: bool = False    # means over all past frames, the paper's literal rule (OPEN in method.md §2)
    mfo_num_moths: int = 25
    mfo_num_iters: int = 25
    mfo_spiral_b: float = 1.0
    mfo_pheromone: bool = False            # paper's change 1: tau ~ U[a1, 1], a1 from the moths' fitness
    mfo_gaussian_init: bool = False        # paper's change 2: moths ~ N(P_{t-1} + v (P_{t-1} - P_{t-2}), Sigma)
    mfo_velocity_factor: float = 1.0       # v (its value is lost in the paper's text; OPEN)
    mfo_sigma_factor: float = 0.5          # Sigma = diag((mfo_sigma_factor * target_hw)^2) (OPEN)
    redetect_search_factor: int = 5        # search region = this many target sizes per axis (OPEN in method.md §4;
                                           # 4/5/6 measured in docs/results.md: 5 is as precise as 6, cheaper,
                                           # and unlike 4 finds a target reappearing 1.4 sizes away)
    template_cells: int = 10               # template grid, cells per axis over the target box
    template_kind: str = HOG               # "cn_grey_hog" (42-dim, the paper) or "hog" (31-dim FHOG)
    template_interval: int = 4             # sparse template update every this many frames
    template_lr_stable: float = 0.03       # a_sta
    template_ano_gammas: tuple = (0.04, 0.1, -45.0, 0.75)   # g1..g4 of a_ano (method.md §4.2)
    redetect_accept_margin: float = 0.0    # take the MFO box only if it beats the CF box's fitness by this
    redetect_min_ratio: float = 0.9        # ... and reaches this fraction of a true match's fitness
    match_fitness_rate: float = 0.1        # learning rate of that running true-match fitness
    redetect_verify: bool = False          # take a jump only if the translation step re-run at the candidate is
                                           # itself reliable (the R test) and its merged peak beats the current
                                           # one; the position is then that step's refined peak
    redetect_min_unreliable: int = 1       # ... and only after this many consecutive unreliable frames
    redetect_motion_prior: bool = False    # centre the search on the last reliable position moved on by the
                                           # last reliable velocity for the frames lost (a target moving while
                                           # hidden), instead of the last two positions' motion
    redetect_max_coast: int = 30           # frames of extrapolation at most (a prior, not a trajectory)
    redetect_sigma_growth: float = 0.05    # Gaussian-init sigma grows by this fraction per frame lost ...
    redetect_sigma_max_growth: float = 2.0 # ... up to this factor
    velocity_rate: float = 0.3             # learning rate of the reliable-frame velocity
    skip_degenerate_frames: bool = True    # a search patch without texture (black, white or constant frame:
                                           # a dropped frame, an exposure glitch) moves nothing and trains nothing
    degenerate_std: float = 2.0            # ... "without texture": grey-level std below this (0-255 scale)
    fusion_weight_bounds: tuple = (0.0, 1.0)   # adaptive fusion: w_pwp clipped to [lo, hi]
    unreliable_update: str = "normal"      # CF/histogram/scale learning while R = 0: normal, slow, freeze
    unreliable_lr_factor: float = 0.1      # learning-rate multiplier for "slow"
    freeze_scale_while_unreliable: bool = False   # keep the scale when R = 0 (measured: hurts scale-varying clips)
    # --- beyond the paper (method.md §8); all off in staple and ours ------------------------
    motion_search: bool = False            # crop the translation search at the constant-velocity prediction
                                           # centre + search_velocity_gain * anchor_velocity_yx (the velocity
                                           # smoothed over reliable frames: an alpha-beta / steady-state Kalman
                                           # filter) instead of at the last centre
    search_velocity_gain: float = 1.0
    redetect_motion_gate: bool = False     # take a jump only if it lands within redetect_motion_radius target
                                           # sizes (sqrt(h w), times the prior's sigma growth) of search_prior's
                                           # predicted centre: a jump the target's motion cannot explain is refused
    redetect_motion_radius: float = 1.0
    history_reset_after: int = 0           # > 0: after this many unreliable frames in a row the reference starts
                                           # again from the next frame, so a gate set high by early frames cannot
                                           # stay shut for the rest of a sequence (0: never)
    consistent_learning: bool = False      # an unreliable frame whose result is still consistent (R's
                                           # test passes at learn_lambda_apce / learn_lambda_f, no jump taken)
                                           # learns at the full rate: the gate asks for a search, it does not
                                           # slow the update of a target that is still there
    learn_lambda_apce: float = 0.2
    learn_lambda_f: float = 0.3
    bacf: bool = False                     # method.md §11: translation detected and learned by a background-aware
                                           # filter (BACF) over a square window of bacf_search_factor target
                                           # sizes, its support cropped to the target; the colour response over
                                           # the same window; fusion, confidence, MFO and scale on top as today
    bacf_search_factor: float = 5.0        # the window's side in target sizes (sqrt(h w)); fixes the response size
    bacf_admm_iters: int = 2               # ADMM steps per frame (a static loop count)
    bacf_lambda: float = 0.01              # BACF's own numbers (Kiani Galoogahi et al. 2017)
    bacf_mu0: float = 1.0
    bacf_beta: float = 10.0
    bacf_mu_max: float = 1e4
    bacf_learning_rate: float = 0.013
    bacf_reliability: bool = False         # with bacf: the filter's support is the target box's reliable cells
                                           # (CSR-DCF's spatial reliability map, Lukezic et al. 2017): cells whose
                                           # mean colour likelihood fg / (fg + bg) reaches the threshold, learned
                                           # on each frame's training window; the whole box when too few are
    bacf_reliability_threshold: float = 0.5
    bacf_reliability_min_fill: float = 0.05  # ... fewer than this fraction of the box's cells
    color_names_path: str | None = None    # w2c .npy/.mat; None: $JAXSTAPLE_COLOR_NAMES, else the fallback
    subwindow_taps: int = 1                # samples per output pixel and axis when a crop is shrunk
                                           # (anti-aliasing in place of OpenCV's INTER_AREA)
    scale_subwindow_taps: int | None = 2   # the same for the DSST scale samples (None: subwindow_taps).
                                           # They shrink the target 2-6x onto the 32x16-area scale model,
                                           # where one tap aliases (Staple's mexResize averages the area)

    @property
    def initial_pwp_weight(self) -> float:
        """w_pwp of frame 1: merge_factor (method.md §3), inside fusion_weight_bounds when the fusion is adaptive."""
        if not self.adaptive_fusion:
            return float(self.merge_factor)
        lo, hi = self.fusion_weight_bounds
        return float(min(max(self.merge_factor, lo), hi))

    @property
    def scale_taps(self) -> int:
        """Samples per output pixel and axis of the scale samples."""
        return _scale_taps(self)

    @property
    def needs_color_table(self) -> bool:
        """Whether the tracker reads the Color Names table: re-detection with the 42-dim template."""
        return _needs_color_table(self)

    def static(self) -> StaticConfig:
        """The fields that fix shapes and code paths: the hashable static argument of the jitted tracker."""
        return StaticConfig(**{name: getattr(self, name) for name in STATIC_FIELDS})

    def params(self) -> TrackerParams:
        """The numbers that only enter arithmetic, as float32 / int32 NumPy values (a traced pytree)."""
        return TrackerParams(**{name: np.asarray(getattr(self, name), PARAM_LEAVES[name].dtype)
                                for name in TRACED_FIELDS})

    @classmethod
    def from_parts(cls, static: StaticConfig | StapleConfig, params: TrackerParams) -> StapleConfig:
        """The StapleConfig of a static part and concrete (host) params: float32 values become Python
        floats (float(np.float32(0.01)) is 0.009999999776482582, not 0.01), tuples stay tuples. Validated."""
        numbers: dict[str, Any] = {}     # keyword arguments of StapleConfig: ints, floats and tuples
        for name, value in zip(TRACED_FIELDS, params):
            value = np.asarray(value)
            cast = int if name in _INT_FIELDS else float
            numbers[name] = tuple(cast(v) for v in value) if value.ndim else cast(value)
        return cls(**{name: getattr(static, name) for name in STATIC_FIELDS}, **numbers)

    def __post_init__(self):
        for name in _FIELD_NAMES:
            value = getattr(self, name)
            checked = check_field(name, value)
            if checked is not value:                    # a list of numbers becomes the tuple it stands for
                object.__setattr__(self, name, checked)
        lo, hi = self.fusion_weight_bounds
        if not lo <= hi:
            raise ValueError(f"fusion_weight_bounds must satisfy 0 <= lo <= hi <= 1, got {self.fusion_weight_bounds!r}")
        if self.bacf_reliability and not self.bacf:
            raise ValueError("bacf_reliability=True needs bacf=True: the reliability map is the BACF filter's support")


# ----------------------------------------------------------------------------- the checks of one field
#
# Every field is checked by its kind (`FIELD_KINDS`) when a StapleConfig is made (its __post_init__, so
# dataclasses.replace, the presets, from_parts and every --set reach it): the type (a bool is no number, 2.5
# no count), the dtype the tracker computes in (the traced numbers: PARAM_LEAVES; int32 counts, values finite
# as float32: 1e39 is inf there) and the field's own domain (`_NUMBER_RANGES`), in one ValueError naming the
# field, its value and the allowed range. `parse_field` reads the same values from text (--set).

_INT32 = np.iinfo(np.int32)
_F32_MAX = float(np.finfo(np.float32).max)

# The ranges outside which the tracker computes nonsense without an error (a sweep of
# output_sigma_factor=0, scale_step=1 or lambda_=-1 ran silently): (low, low excluded, high); None: unbounded
# (then the dtype bounds it). The static sizes' upper bounds keep the arrays they fix within what a machine
# holds and what the method means.
_NUMBER_RANGES = {
    "output_sigma_factor": (0.0, True, None),     # the CF label's sigma: 0 is a delta, < 0 undefined
    "lambda_": (0.0, True, None),                 # the ridge regulariser: <= 0 divides by ~0
    "scale_sigma_factor": (0.0, True, None),
    "scale_step": (1.0, True, None),              # 1: every scale the same; < 1 reverses the search
    "mfo_sigma_factor": (0.0, True, None),
    "template_interval": (1, False, None),        # frame_index % 0 is undefined
    "redetect_min_unreliable": (1, False, None),  # a count of frames in a row
    "redetect_max_coast": (0, False, None),
    "lambda_apce": (0.0, False, None),            # ratio thresholds of the reliability test
    "lambda_f": (0.0, False, None),
    "degenerate_std": (0.0, False, None),
    "redetect_sigma_growth": (0.0, False, None),
    "redetect_sigma_max_growth": (1.0, False, None),
    "fusion_delta": (0.0, False, 1.0),            # learning rates
    "template_lr_stable": (0.0, False, 1.0),
    "match_fitness_rate": (0.0, False, 1.0),
    "velocity_rate": (0.0, False, 1.0),
    "unreliable_lr_factor": (0.0, False, 1.0),
    "learning_rate_cf": (0.0, False, 1.0),
    "learning_rate_pwp": (0.0, False, 1.0),
    "learning_rate_scale": (0.0, False, 1.0),
    "merge_factor": (0.0, False, 1.0),            # a weight
    "fusion_weight_bounds": (0.0, False, 1.0),    # each of (lo, hi); lo <= hi is checked with both
    "search_velocity_gain": (0.0, False, None),
    "redetect_motion_radius": (0.0, True, None),
    "history_reset_after": (0, False, None),      # 0: never
    "learn_lambda_apce": (0.0, False, None),      # ratio thresholds, as lambda_apce / lambda_f
    "learn_lambda_f": (0.0, False, None),
    "bacf_lambda": (0.0, True, None),             # the ridge regulariser: <= 0 divides by ~0 off the support
    "bacf_mu0": (0.0, True, None),                # ADMM's penalty: the g-step divides by it
    "bacf_beta": (1.0, False, None),              # < 1 would shrink the penalty towards 0
    "bacf_mu_max": (0.0, True, None),
    "bacf_learning_rate": (0.0, False, 1.0),
    # static sizes
    "hog_cell_size": (1, False, 64),              # pixels per HOG cell (Staple: 4)
    "hog_scale_cell_size": (1, False, 64),
    "n_bins": (1, False, 256),                    # bins per uint8 channel: more than 256 levels are empty
    "num_scales": (1, False, 255),                # odd (checked too)
    "template_cells": (2, False, 256),
    "redetect_search_factor": (2, False, 64),     # the fitness map is template_cells * factor cells a side
    "mfo_num_moths": (1, False, 10_000),
    "mfo_num_iters": (1, False, 10_000),
    "subwindow_taps": (1, False, 16),             # gathers per output pixel and axis
    "scale_subwindow_taps": (1, False, 16),
    "fixed_area": (0.0, True, 4096.0**2),         # the normalised patch, pixels^2 (Staple: 150^2)
    "scale_model_max_area": (0.0, True, 4096.0**2),
    "scale_model_factor": (0.0, True, 16.0),
    "aspect_bucket_ratio": (1.0, True, 16.0),     # neighbouring buckets' h/w ratio (2^(1/4))
    "search_padding": (0.0, True, 16.0),          # > 0: background around the target to search and to learn from
    "bacf_search_factor": (1.0, True, 16.0),      # window side in target sizes: > 1 leaves background around it
    "bacf_admm_iters": (1, False, 100),           # a fori_loop's count: each step is 2 x C FFTs of T x T
    "bacf_reliability_threshold": (0.0, False, 1.0),   # a likelihood fg / (fg + bg)
    "bacf_reliability_min_fill": (0.0, False, 1.0),    # a fraction of the box's cells
}
_UNIT_FIELDS = ("learning_rate_cf", "learning_rate_pwp", "learning_rate_scale", "merge_factor",   # "lie in [0, 1]"
                "bacf_learning_rate")
_CHOICES = {"geometry": _GEOMETRIES, "template_kind": TEMPLATE_KINDS, "unreliable_update": _UNRELIABLE_UPDATES}


def _kind_of(name: str, annotation: str) -> str:
    """The kind of a field: 'i32', 'f32', 'f32[N]' for the traced numbers (their TrackerParams leaf), else
    the static field's annotation ('int', 'float', 'bool', 'str', 'str | None', 'int | None')."""
    leaf = PARAM_LEAVES.get(name)
    if leaf is None:
        return annotation.replace("Optional[str]", "str | None")
    kind = {np.dtype(np.int32): "i32", np.dtype(np.float32): "f32"}[np.dtype(leaf.dtype)]
    wanted = "tuple" if leaf.shape else {"i32": "int", "f32": "float"}[kind]
    if annotation != wanted:     # the dataclass field and its TrackerParams leaf must agree
        raise TypeError(f"StapleConfig.{name} is annotated {annotation} but its TrackerParams leaf is {kind}{list(leaf.shape)}")
    return f"{kind}[{leaf.shape[0]}]" if leaf.shape else kind


def _text(value, typed: bool = False) -> str:
    """A value as an error message shows it: its repr (at most 60 characters), with its type for what is
    not a plain number (or always, with `typed`)."""
    text = repr(value)
    text = text if len(text) <= 60 else f"{text[:40]}...{text[-12:]} ({len(text)} characters)"
    if typed or isinstance(value, (bool, np.bool_, str, bytes)) or \
            not isinstance(value, (numbers.Number, tuple, list, type(None))):
        return f"{text} ({type(value).__name__})"
    return text


def _num(x) -> str:
    return f"{x:.8g}" if x == _F32_MAX else str(x)


def _bounds(low, low_open: bool, high) -> str:
    """'> 0', '>= 1 and <= 2147483647', ... of a range (low or high None: unbounded that side)."""
    parts = (([] if low is None else [f"{'>' if low_open else '>='} {_num(low)}"])
             + ([] if high is None else [f"<= {_num(high)}"]))
    return " and ".join(parts)


def _is_number(value) -> bool:
    if type(value) in (float, int):         # the common case, without the ABC checks
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_int(name: str, value, low, high, dtype: str | None):
    """An integer count: int or NumPy integer (not a bool, not 2.0), within [low, high] and the dtype."""
    if type(value) is not int and (not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_))):
        raise ValueError(f"{name} must be an integer, got {_text(value, typed=True)}")
    if dtype == "int32":
        low = _INT32.min if low is None else max(low, int(_INT32.min))
        high = int(_INT32.max) if high is None else min(high, int(_INT32.max))
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{name} must be {_bounds(low, False, high)}{' (int32)' if dtype else ''}, got {_text(value)}")
    return value


def _check_real(name: str, value, rng, float32: bool, what: str = ""):
    """A real number (not a bool, not a string), finite, finite as float32 when the tracker computes it in
    float32, and inside `rng` ((low, low excluded, high) or None); the float32 value is what is checked.
    `what`: where in the field the value is (' (item 1 of (...))'), appended to the message."""
    label = name
    if not _is_number(value):
        raise ValueError(f"{label} must be a number, got {_text(value)}{what}")
    try:
        v = float(value)
    except OverflowError:                 # an int past float64 (10**400)
        v = float("inf") if value > 0 else float("-inf")
        if not float32:
            raise ValueError(f"{label} must be finite, got {_text(value)}{what}") from None
    else:
        if v != v or (v in (float("inf"), float("-inf"))):
            raise ValueError(f"{label} must be finite, got {_text(value)}{what}")
    low, low_open, high = rng if rng is not None else (None, False, None)
    outside = (low is not None and v < low) or (high is not None and v > high)   # the domain says it first
    if float32 and abs(v) > _F32_MAX and not outside:
        limits = (_bounds(low, low_open, _F32_MAX) if low is not None else f"within [-{_F32_MAX:.8g}, {_F32_MAX:.8g}]")
        raise ValueError(f"{label} must be {limits} (the tracker computes it in float32, where it is inf), "
                         f"got {_text(value)}{what}")
    seen = float(np.float32(v)) if float32 and not outside else v
    if rng is None:
        return value
    if (low is not None and (seen < low or (low_open and seen == low))) or (high is not None and seen > high):
        as_f32 = f" ({seen!r} as float32)" if seen != v else ""
        words = (f"lie in [{low:g}, {high:g}]" if name in _UNIT_FIELDS else _bounds(low, low_open, high))
        raise ValueError(f"{label} must {'' if name in _UNIT_FIELDS else 'be '}{words}, got {_text(value)}{as_f32}{what}")
    return value


def check_field(name: str, value):
    """`value` checked as the StapleConfig field `name` alone (every check but the ones between fields:
    fusion_weight_bounds' lo <= hi): returned as the config stores it (a list of numbers as a tuple).
    ValueError naming the field, the value and what is allowed: the wrong type (a bool or a string for a
    number, 2.5 for a count), a count outside int32 or its domain, a number that is not finite or not
    finite as float32 (the traced numbers: `PARAM_LEAVES`), outside `_NUMBER_RANGES`, or not one of a
    string field's choices. JAX-free: a `--set` value, a TraX option or a library call all meet it."""
    kind = FIELD_KINDS.get(name)
    if kind is None:
        raise ValueError(f"{name!r} is no StapleConfig field")
    rng = _NUMBER_RANGES.get(name)
    if kind == "i32" or kind in ("int", "int | None"):
        if kind == "int | None" and value is None:
            return value
        low, _, high = rng if rng is not None else (None, False, None)
        value = _check_int(name, value, low, high, "int32" if kind == "i32" else None)
        if name == "num_scales" and value % 2 != 1:
            raise ValueError(f"num_scales must be odd (a middle scale of 1.0), got {value}")
        return value
    if kind in ("f32", "float"):
        return _check_real(name, value, rng, float32=kind == "f32")
    if kind.startswith("f32["):
        size = int(kind[4:-1])
        if not isinstance(value, (tuple, list)) or len(value) != size:
            raise ValueError(f"{name} must be a tuple of {size} numbers, got {_text(value)}")
        for i, v in enumerate(value):
            _check_real(name, v, rng, float32=True, what=f" (item {i} of {_text(tuple(value))})")
        return tuple(value) if isinstance(value, list) else value
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {_text(value)}")
        return value
    if name in _CHOICES:
        if value not in _CHOICES[name] or not isinstance(value, str):
            raise ValueError(f"{name} must be one of {_CHOICES[name]}, got {value!r}")
        return value
    if kind == "str | None":
        if value is not None and not isinstance(value, (str, os.PathLike)):
            raise ValueError(f"{name} must be a path (a string) or None, got {_text(value)}")
        return value
    raise TypeError(f"StapleConfig.{name}: no check for a field of kind {kind!r}")   # a new kind of field


def check_params(params) -> None:
    """ValueError naming the field when a TrackerParams of host values (one lane's: a hand-built one, or
    one that did not come from `StapleConfig.params()`) has a leaf of another shape than its annotation
    or a value `check_field` refuses (read as the leaf's dtype would hold it: a float for an int32 count,
    a bool anywhere, is refused)."""
    for name, value in zip(TRACED_FIELDS, params):
        leaf, arr = PARAM_LEAVES[name], np.asarray(value)
        if arr.shape != leaf.shape:
            raise ValueError(f"{name} must have shape {leaf.shape} ({np.dtype(leaf.dtype).name}), got shape {arr.shape}")
        check_field(name, tuple(v.item() for v in arr) if arr.ndim else arr.item())


_INT_TEXT = re.compile(r"[+-]?[0-9]+\Z")
_FLOAT_TEXT = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?\Z")
_NON_FINITE = re.compile(r"[+-]?(nan|inf|infinity)\Z", re.IGNORECASE)


def _format(value) -> str:
    """A parsed value as a setting names it: 4, 0.2, 1e+39, True, (0.0, 1.0)."""
    return repr(float(value)) if isinstance(value, float) else repr(value) if not isinstance(value, int) else str(value)


def _number_from_text(name: str, text: str, integer: bool):
    if integer:
        if _INT_TEXT.match(text):
            return int(text)
        raise ValueError(f"{name}: {text!r} is not an integer")
    if _FLOAT_TEXT.match(text):
        value = float(text)
        if value in (float("inf"), float("-inf")):      # '1' followed by 400 zeros: past float64 as well
            short = text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"
            raise ValueError(f"{name}: {short} overflows to {value} (numbers must be finite; the tracker "
                             f"computes in float32, whose largest is {_F32_MAX:.8g})")
        return value
    if _NON_FINITE.match(text):
        if "nan" in text.lower():
            raise ValueError(f"{name}: NaN is not a setting")
        raise ValueError(f"{name}: {text} is not a setting (values must be finite)")
    raise ValueError(f"{name}: {text!r} is not a number")


def parse_field(name: str, text: str):
    """The value of the StapleConfig field `name` written as `text` (a `--set FIELD=VALUE` value), checked
    by `check_field`: decimal integers for counts ('0x10', '1e3', '4.0' refused), decimal numbers for the
    rest ('1e-05', '.5'; 'nan', 'inf', '1e', '0x10' refused), 'true' / 'false' for switches, 'none' for an
    optional count, comma-separated numbers for a tuple ('0.0,1.0'), the text itself for a string field.
    ValueError, one line: 'FIELD: ...' when the text is no value of the field's type, 'FIELD=VALUE: ...'
    with `check_field`'s words when the value is outside what the field allows."""
    kind = FIELD_KINDS.get(name)
    if kind is None:
        raise ValueError(f"{name!r} is no StapleConfig field")
    text = str(text).strip()
    if kind in ("i32", "int", "int | None"):
        value = None if kind == "int | None" and text.lower() in ("none", "") else _number_from_text(name, text, True)
    elif kind in ("f32", "float"):
        value = _number_from_text(name, text, False)
    elif kind.startswith("f32["):
        size = int(kind[4:-1])
        items = [t for t in text.strip("()[] ").split(",")]
        if len(items) != size or not all(t.strip() for t in items):
            raise ValueError(f"{name}: takes {size} numbers separated by commas, got {text!r}")
        value = tuple(_number_from_text(name, t.strip(), False) for t in items)
    elif kind == "bool":
        if text.lower() not in ("true", "false"):
            raise ValueError(f"{name}: {text!r} is not true or false")
        value = text.lower() == "true"
    elif kind == "str | None":
        value = text or None
    else:
        value = text
    try:
        return check_field(name, value)
    except ValueError as exc:
        raise ValueError(f"{name}={_format(value)}: {exc}") from None


def _scale_taps(config) -> int:
    return config.subwindow_taps if config.scale_subwindow_taps is None else int(config.scale_subwindow_taps)


def _needs_color_table(config) -> bool:
    return bool(config.redetection) and uses_color_names(config.template_kind)


STATIC_FIELDS = tuple(f.name for f in dataclasses.fields(StapleConfig) if f.name not in TRACED_FIELDS)
_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(StapleConfig))
# {field: kind} of every StapleConfig field: the traced numbers' kinds come from their TrackerParams leaves
FIELD_KINDS = {f.name: _kind_of(f.name, str(f.type)) for f in dataclasses.fields(StapleConfig)}

assert set(TRACED_FIELDS) <= {f.name for f in dataclasses.fields(StapleConfig)}, "TrackerParams names a non-field"


@dataclasses.dataclass(frozen=True)
class StaticConfig:
    """The static part of a StapleConfig (`StapleConfig.static()`): the fields that fix array shapes or
    select code, and nothing else (no numbers: those are `TrackerParams`). Frozen and hashable: the static
    argument of the jitted tracker. Same field names and meanings as StapleConfig."""

    # StapleConfig's fields not in TrackerParams, in StapleConfig's order (checked below)
    hog_cell_size: int
    fixed_area: float
    n_bins: int
    search_padding: float
    scale_adaptation: bool
    hog_scale_cell_size: int
    num_scales: int
    scale_model_factor: float
    scale_model_max_area: float
    geometry: str
    aspect_bucket_ratio: float
    adaptive_fusion: bool
    redetection: bool
    history_reliable_only: bool
    mfo_num_moths: int
    mfo_num_iters: int
    mfo_pheromone: bool
    mfo_gaussian_init: bool
    redetect_search_factor: int
    template_cells: int
    template_kind: str
    redetect_verify: bool
    redetect_motion_prior: bool
    skip_degenerate_frames: bool
    unreliable_update: str
    freeze_scale_while_unreliable: bool
    motion_search: bool
    redetect_motion_gate: bool
    consistent_learning: bool
    bacf: bool
    bacf_search_factor: float
    bacf_admm_iters: int
    bacf_reliability: bool
    bacf_reliability_threshold: float
    bacf_reliability_min_fill: float
    color_names_path: str | None
    subwindow_taps: int
    scale_subwindow_taps: int | None

    scale_taps = property(_scale_taps, doc="Samples per output pixel and axis of the scale samples.")
    needs_color_table = property(_needs_color_table, doc="Whether the tracker reads the Color Names table: "
                                 "re-detection with the 42-dim template.")


assert [(f.name, f.type) for f in dataclasses.fields(StaticConfig)] == \
    [(f.name, f.type) for f in dataclasses.fields(StapleConfig) if f.name in STATIC_FIELDS], \
    "StaticConfig must list StapleConfig's static fields, in order, with the same annotations"
