"""Tracker configuration: one frozen dataclass, field names taken from Staple's params.txt.

A `StapleConfig` is hashable, so it can be a static argument of `jax.jit`. Presets live in
`jaxstaple.configs`; change a field with `dataclasses.replace(cfg, field=value)` (a typo is an error).
"""
from __future__ import annotations

import dataclasses

__all__ = ["StapleConfig"]

_GEOMETRIES = ("fixed", "exact")


@dataclasses.dataclass(frozen=True)
class StapleConfig:
    """Every knob of the tracker. Staple's own names and defaults (SPEC section 5) unless noted."""

    # --- Staple: areas and features -------------------------------------------------------------
    hog_cell_size: int = 4
    fixed_area: float = 150.0**2           # area of the normalised background patch, norm pixels^2
    n_bins: int = 32                       # histogram bins per RGB channel (joint n_bins^3 histogram)
    inner_padding: float = 0.2             # fg_area = target_sz - inner_padding * avg_dim
    # --- Staple: correlation filter -------------------------------------------------------------
    output_sigma_factor: float = 1.0 / 16
    lambda_: float = 1e-3                  # `lambda` in params.txt (a Python keyword)
    learning_rate_cf: float = 0.01
    den_per_channel: bool = False          # only False is implemented (Staple's default)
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
    geometry: str = "fixed"                # "fixed": one square normalised patch for every sequence
                                           # "exact": Staple's per-sequence shapes (recompiles per aspect)
    subwindow_taps: int = 1                # samples per output pixel and axis when a crop is shrunk
                                           # (anti-aliasing in place of OpenCV's INTER_AREA)

    def __post_init__(self):
        if self.geometry not in _GEOMETRIES:
            raise ValueError(f"geometry must be one of {_GEOMETRIES}, got {self.geometry!r}")
        if self.den_per_channel:
            raise ValueError("den_per_channel=True is not implemented (Staple's default is False)")
        for name in ("hog_cell_size", "n_bins", "num_scales", "hog_scale_cell_size", "subwindow_taps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        if self.num_scales % 2 != 1:
            raise ValueError(f"num_scales must be odd (a middle scale of 1.0), got {self.num_scales}")
        for name in ("learning_rate_cf", "learning_rate_pwp", "learning_rate_scale", "merge_factor"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
