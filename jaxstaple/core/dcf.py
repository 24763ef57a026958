"""Discriminative correlation filter of Staple in the Fourier domain: one denominator summed over the
channels (Staple's params.txt `den_per_channel = false`, the only variant here).

Features are channel-last (h, w, C); the FFTs run channel-first with `rfft2`, which is faster than
complex `fft2` on CPU (method.md §8). Responses are circular: index
[0, 0] is zero displacement.
"""
from __future__ import annotations

import jax.numpy as jnp
import optax

__all__ = ["hann_window", "gaussian_labels_f", "train", "update", "detect", "search_window_response"]


def hann_window(h: int, w: int):
    """Staple's cosine window, hann(h) * hann(w)^T with hann(n)_i = 0.5 (1 - cos(2 pi i / (n - 1))).
    Returns float32[h, w]."""
    def hann(n):
        i = jnp.arange(n, dtype=jnp.float32)
        return 0.5 * (1 - jnp.cos(2 * jnp.pi * i / max(n - 1, 1)))
    return hann(h)[:, None] * hann(w)[None, :]


def _circular_offsets(n: int):
    """Signed circular offsets 0, 1, ..., -1 of an n-grid (float32[n]): the label peak sits at index 0."""
    i = jnp.arange(n, dtype=jnp.float32)
    return jnp.where(i <= (n - 1) // 2, i, i - n)


def gaussian_labels_f(response_hw: tuple[int, int], sigma):
    """rfft2 of Staple's Gaussian label, exp(-(dy^2 + dx^2) / (2 sigma^2)) over circular offsets.

    sigma: float32[] in cells (Staple: sqrt(prod(norm_target_sz)) * output_sigma_factor / hog_cell_size).
    Returns complex64[h, w // 2 + 1]."""
    h, w = response_hw
    dy, dx = _circular_offsets(h)[:, None], _circular_offsets(w)[None, :]
    y = jnp.exp(-0.5 * (dy**2 + dx**2) / sigma**2)
    return jnp.fft.rfft2(y)


def _channel_sum(x):
    """x.sum(axis=0) as unrolled adds over the (28) channels, in channel order.

    XLA:CPU hands the reduce to a YNNPACK fusion, which costs more than the fused multiply it reads from on
    these small grids (experiments/profile_step.py --trace: cf_detect 0.78 -> 0.50 ms); the result differs from
    `jnp.sum`'s only in float32 rounding (another order of the adds)."""
    total = x[0]
    for k in range(1, x.shape[0]):
        total = total + x[k]
    return total


def train(features, labels_f):
    """New filter from one sample: numerator conj(y) X and channel-summed denominator sum_c |X_c|^2,
    both divided by h*w as in Staple.

    features: float32[h, w, C] (already windowed); labels_f: complex64[h, w//2+1].
    Returns (num_f complex64[C, h, w//2+1], den_f float32[h, w//2+1])."""
    h, w = features.shape[0], features.shape[1]
    x_f = jnp.fft.rfft2(jnp.moveaxis(features, -1, 0))
    num_f = jnp.conj(labels_f)[None] * x_f / (h * w)
    den_f = _channel_sum(jnp.real(x_f * jnp.conj(x_f))) / (h * w)
    return num_f, den_f


def update(num_f, den_f, new_num_f, new_den_f, learning_rate):
    """Linear interpolation of the filter, (1 - lr) old + lr new (`optax.incremental_update`, which computes
    lr * new + (1 - lr) * old). Shapes as `train`'s outputs."""
    return optax.incremental_update((new_num_f, new_den_f), (num_f, den_f), learning_rate)


def detect(num_f, den_f, features, lambda_):
    """Correlation response of the filter on a windowed sample: irfft2(sum_c conj(H_c) X_c),
    H = num / (den + lambda). features: float32[h, w, C]. Returns float32[h, w] (circular)."""
    h, w = features.shape[0], features.shape[1]
    x_f = jnp.fft.rfft2(jnp.moveaxis(features, -1, 0))
    h_f = num_f / (den_f + lambda_)[None]
    return jnp.fft.irfft2(_channel_sum(jnp.conj(h_f) * x_f), s=(h, w))


def _wrap_interp_matrix(num_out: int, n: int, cell_size: int):
    """float32[num_out, n]: bilinear weights, with wrap-around, of the circular grid at displacement
    (j - (num_out - 1) / 2) / cell_size cells for output pixel j."""
    d = (jnp.arange(num_out, dtype=jnp.float32) - (num_out - 1) / 2) / cell_size
    i0 = jnp.floor(d)
    w1 = d - i0
    i0 = i0.astype(jnp.int32)
    cols = jnp.arange(n)[None, :]
    m0 = (cols == jnp.mod(i0, n)[:, None]).astype(jnp.float32) * (1 - w1)[:, None]
    m1 = (cols == jnp.mod(i0 + 1, n)[:, None]).astype(jnp.float32) * w1[:, None]
    return m0 + m1


def search_window_response(response, delta_hw: tuple[int, int], cell_size: int):
    """Resample the circular cell response to the pixel search window (Staple: cropFilterResponse then
    mexResize), with the exact cell-to-pixel map displacement_px / cell_size.

    response: float32[h, w]. Returns float32[dh, dw]; its centre ((dh-1)/2, (dw-1)/2) is zero displacement."""
    my = _wrap_interp_matrix(delta_hw[0], response.shape[0], cell_size)
    mx = _wrap_interp_matrix(delta_hw[1], response.shape[1], cell_size)
    return my @ response @ mx.T
