"""NumPy twin of `jaxstaple.core.dcf` (float64, readable): Staple's correlation filter, one denominator summed
over the channels.

Written with full complex `np.fft.fft2` / `ifft2`. The JAX module stores rfft2 half-spectra
[..., h, w // 2 + 1]; this twin returns the same arrays (the first w // 2 + 1 columns of the full
spectrum) and, to invert one, rebuilds the missing columns from the Hermitian symmetry of the
spectrum of a real signal, Z[k, l] = conj(Z[-k mod h, -l mod w]).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["hann_window", "gaussian_labels_f", "train", "update", "detect", "search_window_response"]


def _hann(n: int):
    """MATLAB's hann(n): 0.5 (1 - cos(2 pi i / (n - 1))), i = 0..n-1 (n = 1 gives [0])."""
    return np.array([0.5 * (1.0 - math.cos(2.0 * math.pi * i / max(n - 1, 1))) for i in range(n)])


def hann_window(h: int, w: int):
    """Staple's cosine window hann(h) hann(w)^T. Returns float64[h, w]."""
    return np.outer(_hann(h), _hann(w))


def _half(spectrum):
    """The rfft2 representation of a full 2-D spectrum: its first w // 2 + 1 columns."""
    return spectrum[..., : spectrum.shape[-1] // 2 + 1]


def _full(half, w: int):
    """Full 2-D spectrum [h, w] of a real signal from its half [h, w // 2 + 1] (Hermitian symmetry)."""
    h = half.shape[0]
    full = np.zeros((h, w), np.complex128)
    full[:, : half.shape[1]] = half
    for k in range(h):
        for l in range(half.shape[1], w):
            full[k, l] = np.conj(half[(-k) % h, (-l) % w])
    return full


def gaussian_labels_f(response_hw: tuple[int, int], sigma):
    """Half spectrum of the Gaussian label exp(-(dy^2 + dx^2) / (2 sigma^2)), offsets circular so the
    peak is at [0, 0]. Returns complex128[h, w // 2 + 1]."""
    h, w = response_hw
    sigma = float(sigma)

    def offset(i, n):
        return i if i <= (n - 1) // 2 else i - n

    labels = np.zeros((h, w))
    for r in range(h):
        for c in range(w):
            labels[r, c] = math.exp(-(offset(r, h) ** 2 + offset(c, w) ** 2) / (2.0 * sigma**2))
    return _half(np.fft.fft2(labels))


def train(features, labels_f):
    """New filter from one windowed sample: num_c = conj(Y) X_c / (h w), den = sum_c |X_c|^2 / (h w).
    features: float[h, w, C]. Returns (complex128[C, h, w//2+1], float64[h, w//2+1])."""
    features = np.asarray(features, np.float64)
    h, w, num_channels = features.shape
    labels_f = np.asarray(labels_f, np.complex128)
    num_f, den_f = [], np.zeros(labels_f.shape)
    for c in range(num_channels):
        x_f = _half(np.fft.fft2(features[:, :, c]))
        num_f.append(np.conj(labels_f) * x_f / (h * w))
        den_f += np.abs(x_f) ** 2 / (h * w)
    return np.stack(num_f), den_f


def update(num_f, den_f, new_num_f, new_den_f, learning_rate):
    """Linear interpolation (1 - lr) old + lr new of numerator and denominator."""
    lr = float(learning_rate)
    return (1.0 - lr) * np.asarray(num_f) + lr * np.asarray(new_num_f), \
        (1.0 - lr) * np.asarray(den_f) + lr * np.asarray(new_den_f)


def detect(num_f, den_f, features, lambda_):
    """Circular response real(ifft2(sum_c conj(H_c) X_c)), H_c = num_c / (den + lambda).
    features: float[h, w, C]. Returns float64[h, w]."""
    features = np.asarray(features, np.float64)
    h, w, num_channels = features.shape
    num_f = np.asarray(num_f, np.complex128)
    den_f = np.asarray(den_f, np.float64)
    total = np.zeros((h, w), np.complex128)
    for c in range(num_channels):
        filter_f = _full(num_f[c] / (den_f + float(lambda_)), w)
        total += np.conj(filter_f) * np.fft.fft2(features[:, :, c])
    return np.real(np.fft.ifft2(total))


def search_window_response(response, delta_hw: tuple[int, int], cell_size: int):
    """Bilinear, wrap-around lookup of the circular cell response at displacement
    (j - (n_out - 1) / 2) / cell_size cells for each pixel of the search window.
    response: float[h, w]. Returns float64[dh, dw], centre = zero displacement."""
    response = np.asarray(response, np.float64)
    h, w = response.shape
    dh, dw = delta_hw

    def taps(j, num_out, n):
        d = (j - (num_out - 1) / 2.0) / cell_size
        i0 = math.floor(d)
        return i0 % n, (i0 + 1) % n, d - i0

    out = np.zeros((dh, dw))
    for i in range(dh):
        y0, y1, wy = taps(i, dh, h)
        for j in range(dw):
            x0, x1, wx = taps(j, dw, w)
            out[i, j] = ((1 - wy) * ((1 - wx) * response[y0, x0] + wx * response[y0, x1])
                         + wy * ((1 - wx) * response[y1, x0] + wx * response[y1, x1]))
    return out
