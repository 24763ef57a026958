"""DSST scale filter as Staple uses it: 1-D correlation over `num_scales` resampled target patches.

Scale samples are (D, S) matrices: D features (FHOG of the resampled patch, flattened) by S scales.
"""
from __future__ import annotations

from typing import cast

import jax
import jax.numpy as jnp
import optax
from jax.typing import ArrayLike

from .config import StapleConfig, StaticConfig, TrackerParams
from .features.translation import scale_sample_features
from .geometry import Geometry
from .subwindow import get_subwindows

__all__ = ["scale_exponents", "scale_factors", "scale_window", "scale_labels_f", "scale_sample_sizes",
           "scale_samples", "sample_features", "train", "update", "detect"]


def scale_exponents(num_scales: int):
    """Signed offsets ceil(S/2) - (1..S) = S//2, ..., 0, ..., -S//2 (float32[S]); scale i is step^offset_i."""
    return (num_scales // 2 - jnp.arange(num_scales)).astype(jnp.float32)


def scale_factors(num_scales: int, scale_step: ArrayLike):
    """Relative sizes of the scale samples, scale_step ** scale_exponents (float32[S]); the middle one is 1."""
    return jnp.asarray(scale_step, jnp.float32) ** scale_exponents(num_scales)


def scale_window(num_scales: int):
    """Hann window over scales, hann(S) (float32[S])."""
    i = jnp.arange(num_scales, dtype=jnp.float32)
    return 0.5 * (1 - jnp.cos(2 * jnp.pi * i / max(num_scales - 1, 1)))


def scale_labels_f(num_scales: int, scale_sigma_factor: ArrayLike):
    """rfft of the Gaussian scale label exp(-ss^2 / (2 sigma^2)), sigma = sqrt(S) * scale_sigma_factor,
    ss = (1..S) - ceil(S/2) (peak at the middle scale, as in DSST). Returns complex64[S // 2 + 1]."""
    ss = -scale_exponents(num_scales)
    sigma = jnp.sqrt(float(num_scales)) * scale_sigma_factor
    return jnp.fft.rfft(jnp.exp(-0.5 * ss**2 / sigma**2))


def scale_sample_sizes(base_target_hw, scale_factor, factors):
    """Pixel sizes of the scale samples, max(floor(base_target_hw * scale_factor * factors[s] + 1e-3), 2).

    base_target_hw: float32[2]; scale_factor: float32[]; factors: float32[S]. Returns float32[S, 2]."""
    # +1e-3 before the floor: scale_factor is a power of scale_step, so one product is mathematically the
    # integer target size and float rounding must not put it 1 px below (the twin does the same)
    return jnp.maximum(jnp.floor(base_target_hw[None] * scale_factor * factors[:, None] + 1e-3), 2.0)


def sample_features(config: StapleConfig | StaticConfig, geometry: Geometry, frame, center_yx, sizes, frame_hw):
    """The unwindowed features of scale samples of the given pixel sizes around `center_yx`: each patch
    (config.scale_taps taps) resampled to geometry.scale_model_hw, FHOG (config.hog_scale_cell_size), flattened.

    sizes: float32[n, 2] (integral values, `scale_sample_sizes`). Returns float32[D, n]. A sample depends on
    (frame, center, its size) only: the same size gives the same column bit for bit whatever else is
    extracted with it (tests/batch/test_lane_cost.py), which the scale update's reuse relies on."""
    patches = get_subwindows(frame, center_yx, sizes, geometry.scale_model_hw, config.scale_taps, frame_hw)
    return jax.vmap(scale_sample_features, in_axes=(0, None), out_axes=1)(patches, config.hog_scale_cell_size)


def scale_samples(config: StapleConfig | StaticConfig, geometry: Geometry, frame, center_yx, base_target_hw,
                  scale_factor, frame_hw, params: TrackerParams | None = None, windowed: bool = True):
    """Features of the target at each of config.num_scales scales: the patch of `scale_sample_sizes` around
    `center_yx` (config.scale_taps taps), resampled to geometry.scale_model_hw, FHOG (config.hog_scale_cell_size),
    flattened, times the Hann window over scales (windowed=False: without it, `sample_features`).

    frame: uint8[H, W, 3] (frame_hw: float32[2], its real size inside a padded canvas); base_target_hw:
    float32[2]; scale_factor: float32[]; params: the traced numbers (scale_step; default config.params()).
    Returns float32[D, S] with D = geometry.num_scale_features(config)."""
    # params=None: config is a StapleConfig (a StaticConfig has no numbers)
    p = cast(StapleConfig, config).params() if params is None else params
    factors = scale_factors(config.num_scales, p.scale_step)
    sizes = scale_sample_sizes(base_target_hw, scale_factor, factors)
    feats = sample_features(config, geometry, frame, center_yx, sizes, frame_hw)
    return feats * scale_window(config.num_scales)[None] if windowed else feats


def train(samples, labels_f):
    """New scale filter: numerator Y conj(X) per feature row and denominator sum_d |X_d|^2.
    samples: float32[D, S]; labels_f: complex64[S//2+1]. Returns (complex64[D, S//2+1], float32[S//2+1])."""
    x_f = jnp.fft.rfft(samples, axis=1)
    return labels_f[None] * jnp.conj(x_f), jnp.sum(jnp.real(x_f * jnp.conj(x_f)), axis=0)


def update(num_f, den_f, new_num_f, new_den_f, learning_rate):
    """(1 - lr) old + lr new, for both parts of the scale filter (`optax.incremental_update`)."""
    return optax.incremental_update((new_num_f, new_den_f), (num_f, den_f), learning_rate)


def detect(num_f, den_f, samples, lambda_):
    """Scale response irfft(sum_d num_d X_d / (den + lambda)). samples: float32[D, S]. Returns float32[S]."""
    num_scales = samples.shape[1]
    x_f = jnp.fft.rfft(samples, axis=1)
    return jnp.fft.irfft(jnp.sum(num_f * x_f, axis=0) / (den_f + lambda_), n=num_scales)
