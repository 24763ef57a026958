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
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from .features.channels import HOG, TEMPLATE_KINDS, uses_color_names

__all__ = ["StapleConfig", "StaticConfig", "TrackerParams", "TRACED_FIELDS", "STATIC_FIELDS"]

_GEOMETRIES = ("fixed", "exact", "bucketed")


class TrackerParams(NamedTuple):
    """The traced numbers of a `StapleConfig` (same names; its comments say what each one is).

    Leaves are f32[] unless noted (add a leading axis B for per-lane values in a batch). None of them
    changes a shape or a code path; every field of StapleConfig not listed here is a `StaticConfig` field.
    Build one with `StapleConfig.params()`.
    """

    inner_padding: np.ndarray              # enters the fg area's value, not a shape
    output_sigma_factor: np.ndarray        # the CF label's sigma (a value of the traced label)
    lambda_: np.ndarray
    learning_rate_cf: np.ndarray
    learning_rate_pwp: np.ndarray
    merge_factor: np.ndarray               # the fixed fusion weight / the adaptive weight's start value
    learning_rate_scale: np.ndarray
    scale_sigma_factor: np.ndarray
    scale_step: np.ndarray                 # the values of the num_scales factors (their count is static)
    fusion_delta: np.ndarray
    lambda_apce: np.ndarray
    lambda_f: np.ndarray
    mfo_spiral_b: np.ndarray
    mfo_velocity_factor: np.ndarray
    mfo_sigma_factor: np.ndarray
    template_interval: np.ndarray          # i32[]
    template_lr_stable: np.ndarray
    template_ano_gammas: np.ndarray        # f32[4]
    redetect_accept_margin: np.ndarray
    redetect_min_ratio: np.ndarray
    match_fitness_rate: np.ndarray
    redetect_min_unreliable: np.ndarray    # i32[]
    redetect_max_coast: np.ndarray         # i32[]
    redetect_sigma_growth: np.ndarray
    redetect_sigma_max_growth: np.ndarray
    velocity_rate: np.ndarray
    degenerate_std: np.ndarray
    fusion_weight_bounds: np.ndarray       # f32[2] (lo, hi)
    unreliable_lr_factor: np.ndarray
    search_velocity_gain: np.ndarray       # motion_search: the prediction's share of the smoothed velocity
    redetect_motion_radius: np.ndarray     # redetect_motion_gate: largest jump from the prediction, in target sizes
    history_reset_after: np.ndarray        # i32[] reliability reference restarts after this many unreliable frames (0: never)


TRACED_FIELDS = TrackerParams._fields
_INT_FIELDS = ("template_interval", "redetect_min_unreliable", "redetect_max_coast", "history_reset_after")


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
                                           # one; the position is then that step's refined peak (issue 8)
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
    # --- beyond the paper (issue 20, method.md §8); all off in staple and ours ------------------------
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
        return TrackerParams(**{name: np.asarray(getattr(self, name), np.int32 if name in _INT_FIELDS else np.float32)
                                for name in TRACED_FIELDS})

    @classmethod
    def from_parts(cls, static: StaticConfig | StapleConfig, params: TrackerParams) -> StapleConfig:
        """The StapleConfig of a static part and concrete (host) params: float32 values become Python
        floats (float(np.float32(0.01)) is 0.009999999776482582, not 0.01), tuples stay tuples. Validated."""
        numbers = {}
        for name, value in zip(TRACED_FIELDS, params):
            value = np.asarray(value)
            cast = int if name in _INT_FIELDS else float
            numbers[name] = tuple(cast(v) for v in value) if value.ndim else cast(value)
        return cls(**{name: getattr(static, name) for name in STATIC_FIELDS}, **numbers)

    def __post_init__(self):
        if self.geometry not in _GEOMETRIES:
            raise ValueError(f"geometry must be one of {_GEOMETRIES}, got {self.geometry!r}")
        if self.scale_subwindow_taps is not None and int(self.scale_subwindow_taps) < 1:
            raise ValueError(f"scale_subwindow_taps must be a positive integer or None, got {self.scale_subwindow_taps!r}")
        lo, hi = self.fusion_weight_bounds
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError(f"fusion_weight_bounds must satisfy 0 <= lo <= hi <= 1, got {self.fusion_weight_bounds!r}")
        if not self.search_velocity_gain >= 0.0 or not self.redetect_motion_radius > 0.0:
            raise ValueError("search_velocity_gain must be >= 0 and redetect_motion_radius > 0")
        if self.redetect_min_unreliable < 1 or self.redetect_max_coast < 0:
            raise ValueError("redetect_min_unreliable must be >= 1 and redetect_max_coast >= 0")
        for name in ("hog_cell_size", "n_bins", "num_scales", "hog_scale_cell_size", "subwindow_taps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        if self.unreliable_update not in ("normal", "slow", "freeze"):
            raise ValueError(f"unreliable_update must be normal, slow or freeze, got {self.unreliable_update!r}")
        if self.template_kind not in TEMPLATE_KINDS:
            raise ValueError(f"template_kind must be one of {TEMPLATE_KINDS}, got {self.template_kind!r}")
        if self.redetect_search_factor < 2 or self.template_cells < 2:
            raise ValueError("redetect_search_factor and template_cells must be >= 2")
        if not self.aspect_bucket_ratio > 1.0:
            raise ValueError(f"aspect_bucket_ratio must be > 1, got {self.aspect_bucket_ratio!r}")
        if self.num_scales % 2 != 1:
            raise ValueError(f"num_scales must be odd (a middle scale of 1.0), got {self.num_scales}")
        for name in ("learning_rate_cf", "learning_rate_pwp", "learning_rate_scale", "merge_factor"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
        _check_traced_numbers(self)


# The ranges of traced numbers outside which the tracker computes nonsense without an error (issue 18:
# a sweep of output_sigma_factor=0, scale_step=1 or lambda_=-1 ran silently): (low, low excluded, high).
_NUMBER_RANGES = {
    "output_sigma_factor": (0.0, True, None),     # the CF label's sigma: 0 is a delta, < 0 undefined
    "lambda_": (0.0, True, None),                 # the ridge regulariser: <= 0 divides by ~0
    "scale_sigma_factor": (0.0, True, None),
    "scale_step": (1.0, True, None),              # 1: every scale the same; < 1 reverses the search
    "mfo_sigma_factor": (0.0, True, None),
    "template_interval": (1, False, None),        # frame_index % 0 is undefined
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
    "history_reset_after": (0, False, None),      # 0: never
}


def _check_traced_numbers(config) -> None:
    """ValueError naming the field when a traced number is not finite (NaN, inf) or lies outside
    `_NUMBER_RANGES`."""
    for name in TRACED_FIELDS:
        value = getattr(config, name)
        values = value if isinstance(value, tuple) else (value,)
        try:
            finite = all(bool(np.isfinite(float(v))) for v in values)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number, got {value!r}") from None
        if not finite:
            raise ValueError(f"{name} must be finite, got {value!r}")
        if name not in _NUMBER_RANGES:
            continue
        low, low_open, high = _NUMBER_RANGES[name]
        v = float(value)
        if v < low or (low_open and v == low) or (high is not None and v > high):
            bounds = f"{'>' if low_open else '>='} {low}" + ("" if high is None else f" and <= {high}")
            raise ValueError(f"{name} must be {bounds}, got {value!r}")


def _scale_taps(config) -> int:
    return config.subwindow_taps if config.scale_subwindow_taps is None else int(config.scale_subwindow_taps)


def _needs_color_table(config) -> bool:
    return bool(config.redetection) and uses_color_names(config.template_kind)


STATIC_FIELDS = tuple(f.name for f in dataclasses.fields(StapleConfig) if f.name not in TRACED_FIELDS)

assert set(TRACED_FIELDS) <= {f.name for f in dataclasses.fields(StapleConfig)}, "TrackerParams names a non-field"

StaticConfig = dataclasses.make_dataclass(
    "StaticConfig", [(f.name, f.type) for f in dataclasses.fields(StapleConfig) if f.name in STATIC_FIELDS],
    frozen=True,
    namespace={"scale_taps": property(_scale_taps, doc="Samples per output pixel and axis of the scale samples."),
               "needs_color_table": property(_needs_color_table, doc="Whether the tracker reads the Color Names "
                                             "table: re-detection with the 42-dim template."),
               "__doc__": "The static part of a StapleConfig (`StapleConfig.static()`): the fields that fix array "
                          "shapes or select code, and nothing else (no numbers: those are `TrackerParams`). Frozen "
                          "and hashable: the static argument of the jitted tracker. Same field names and meanings "
                          "as StapleConfig."})
StaticConfig.__module__ = __name__   # pickled by reference (run.procs sends configs to workers)
