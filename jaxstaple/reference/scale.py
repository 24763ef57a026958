"""NumPy twin of `jaxstaple.core.scale` (float64, readable): the DSST scale filter as Staple uses it.

Scale samples are (D, S) matrices: D features by S scales. The filter is stored, as on the JAX side,
as rfft half-spectra over the scale axis (S // 2 + 1 bins); this twin computes full `np.fft.fft`
spectra, keeps their first S // 2 + 1 bins, and rebuilds the rest by Hermitian symmetry
Z[k] = conj(Z[S - k]) before inverting.
"""
from __future__ import annotations

import math
from typing import cast

import numpy as np

from ..core.config import StapleConfig, StaticConfig, TrackerParams
from ..core.geometry import Geometry
from .features.translation import scale_sample_features
from .subwindow import get_subwindow

__all__ = ["scale_exponents", "scale_factors", "scale_window", "scale_labels_f", "scale_sample_sizes",
           "scale_samples", "sample_features", "train", "update", "detect"]


def scale_exponents(num_scales: int):
    """ceil(S/2) - (1..S), i.e. S//2 down to -S//2 for odd S (float64[S])."""
    return np.array([math.ceil(num_scales / 2) - s for s in range(1, num_scales + 1)], np.float64)


def scale_factors(num_scales: int, scale_step: float):
    """scale_step ** scale_exponents (float64[S]); the middle one is 1."""
    return np.array([float(scale_step) ** e for e in scale_exponents(num_scales)])


def scale_window(num_scales: int):
    """hann(S) (float64[S])."""
    return np.array([0.5 * (1.0 - math.cos(2.0 * math.pi * i / max(num_scales - 1, 1)))
                     for i in range(num_scales)])


def _half(spectrum):
    return spectrum[..., : spectrum.shape[-1] // 2 + 1]


def _full(half, n: int):
    """Full length-n spectra (last axis) of real signals from their first n // 2 + 1 bins."""
    half = np.asarray(half, np.complex128)
    full = np.zeros(half.shape[:-1] + (n,), np.complex128)
    full[..., : half.shape[-1]] = half
    for k in range(half.shape[-1], n):
        full[..., k] = np.conj(half[..., n - k])
    return full


def scale_labels_f(num_scales: int, scale_sigma_factor: float):
    """Half spectrum of exp(-ss^2 / (2 sigma^2)), ss = (1..S) - ceil(S/2), sigma = sqrt(S) * factor.
    Returns complex128[S // 2 + 1]."""
    sigma = math.sqrt(num_scales) * scale_sigma_factor
    ss = [s - math.ceil(num_scales / 2) for s in range(1, num_scales + 1)]
    return _half(np.fft.fft(np.array([math.exp(-0.5 * v * v / sigma**2) for v in ss])))


def scale_sample_sizes(base_target_hw, scale_factor, factors):
    """Row s: max(floor(base_target_hw * scale_factor * factors[s] + 1e-3), 2) per axis (the 1e-3 as on the
    JAX side: the product that is mathematically the target size must not floor 1 px below). float64[S, 2]."""
    return np.array([[max(math.floor(float(base_target_hw[a]) * float(scale_factor) * float(f) + 1e-3), 2.0)
                      for a in range(2)] for f in factors], np.float64)


def sample_features(config: StapleConfig | StaticConfig, geometry: Geometry, frame, center_yx, sizes, frame_hw):
    """Column i: FHOG features (config.hog_scale_cell_size) of the sizes[i] pixel patch around `center_yx`,
    resampled to geometry.scale_model_hw with config.scale_taps taps, unwindowed. sizes: [n, 2].
    Returns float64[D, n]."""
    columns = [scale_sample_features(get_subwindow(frame, center_yx, size, geometry.scale_model_hw, config.scale_taps,
                                                   frame_hw), config.hog_scale_cell_size) for size in sizes]
    return np.stack(columns, axis=1)


def scale_samples(config: StapleConfig | StaticConfig, geometry: Geometry, frame, center_yx, base_target_hw,
                  scale_factor, frame_hw, params: TrackerParams | None = None, windowed: bool = True):
    """Column s: window[s] * FHOG features (config.hog_scale_cell_size) of the `scale_sample_sizes`[s] pixel
    patch around `center_yx`, resampled to geometry.scale_model_hw with config.scale_taps taps; window and
    factors over config.num_scales scales, the factors of scale_step (params' if given, else the config's);
    windowed=False: without the window (`sample_features`). Returns float64[D, S]."""
    # params=None: config is a StapleConfig (a StaticConfig has no numbers)
    scale_step = cast(StapleConfig, config).scale_step if params is None else float(params.scale_step)
    factors = scale_factors(config.num_scales, scale_step)
    feats = sample_features(config, geometry, frame, center_yx, scale_sample_sizes(base_target_hw, scale_factor, factors),
                            frame_hw)
    return feats * scale_window(config.num_scales)[None] if windowed else feats


def train(samples, labels_f):
    """New scale filter: num_d = Y conj(X_d) per feature row, den = sum_d |X_d|^2.
    samples: float[D, S]. Returns (complex128[D, S//2+1], float64[S//2+1])."""
    samples = np.asarray(samples, np.float64)
    labels_f = np.asarray(labels_f, np.complex128)
    x_f = _half(np.fft.fft(samples, axis=1))
    return labels_f[None, :] * np.conj(x_f), np.sum(np.abs(x_f) ** 2, axis=0)


def update(num_f, den_f, new_num_f, new_den_f, learning_rate):
    """(1 - lr) old + lr new, for both parts of the scale filter."""
    lr = float(learning_rate)
    return (1.0 - lr) * np.asarray(num_f) + lr * np.asarray(new_num_f), \
        (1.0 - lr) * np.asarray(den_f) + lr * np.asarray(new_den_f)


def detect(num_f, den_f, samples, lambda_):
    """Scale response real(ifft(sum_d num_d X_d / (den + lambda))). samples: float[D, S]. Returns float64[S]."""
    samples = np.asarray(samples, np.float64)
    num_scales = samples.shape[1]
    x_f = np.fft.fft(samples, axis=1)
    num_full = _full(num_f, num_scales)
    den_full = np.real(_full(den_f, num_scales))
    return np.real(np.fft.ifft(np.sum(num_full * x_f, axis=0) / (den_full + float(lambda_))))
