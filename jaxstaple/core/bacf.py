"""Background-aware correlation filter (BACF; Kiani Galoogahi et al., ICCV 2017): a translation filter
learned on a large window whose spatial support is cropped to the target (method.md §11).

The filter h (C channels, real, zero outside a D_h x D_w box of cells centred in the T x T window)
minimises

    E(h) = 1/2 || y - sum_c x_c (*) h_c ||^2 + lambda / 2 || h ||^2,   h = P^T P h (the support mask),

over the running feature model x (every circular shift of the large window is a sample, the background
included); (*) is circular correlation. ADMM splits h from an unconstrained copy g (Fourier: g_f):

    g-step  per frequency, the C x C system (x x^H / N + mu I) g_f = x conj(y_f) / N - zeta_f + mu h_f,
            solved by Sherman-Morrison: with q = the right-hand side, s_x = x^H x,
            g_f = (q - x (x^H q) / (N mu + s_x)) / mu;
    h-step  h = mask * irfft2(mu g_f + zeta_f) / (mu + lambda / N), h_f = rfft2(h);
    zeta_f += mu (g_f - h_f);  mu = min(beta mu, mu_max).

N = T * T; numpy/JAX's unnormalised FFT, so these are BACF's own update rules and numbers (its lambda 0.01,
mu 1, beta 10, mu_max 1e4 mean the same here). ADMM starts from zero every frame; the filter used to detect
is the last g_f (as BACF does). Responses are circular: index [0, 0] is zero displacement (core/dcf.py's
convention: response = irfft2(sum_c conj(G_c) Z_c)).

Shapes: T x T cells (h = w = T), wf = T // 2 + 1, C feature channels; features are channel-last
f32[T, T, C] (already windowed), Fourier arrays channel-first c64[C, T, wf]. float32 / complex64, static
shapes, no Python branch on a traced value: vmappable (the lanes of jaxstaple.batch).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from .dcf import _channel_sum

__all__ = ["support_mask", "features_f", "update_model", "solve", "unit_peak", "train", "detect"]


def support_mask(num_cells: int, support_hw):
    """The cropping operator P^T P as a mask: 1 on the D_h x D_w box of cells centred in the T x T window.

    num_cells: T (static); support_hw: f32[2], the target's size in cells (rounded half up, clipped to
    [1, T]). Along an axis the box is cells [start, start + D) with start = floor((T - D) / 2).
    Returns f32[T, T]."""
    d = jnp.clip(jnp.floor(jnp.asarray(support_hw, jnp.float32) + 0.5), 1.0, float(num_cells))
    start = jnp.floor((num_cells - d) / 2)
    i = jnp.arange(num_cells, dtype=jnp.float32)
    inside = lambda a: (i >= start[a]) & (i < start[a] + d[a])
    return (inside(0)[:, None] & inside(1)[None, :]).astype(jnp.float32)


def features_f(features):
    """rfft2 of channel-last features f32[T, T, C] -> c64[C, T, T // 2 + 1]."""
    return jnp.fft.rfft2(jnp.moveaxis(features, -1, 0))


def update_model(model_xf, features, learning_rate):
    """The running feature model learns a new (windowed) sample f32[T, T, C] at `learning_rate`:
    (1 - lr) model + lr rfft2(sample). model_xf: c64[C, T, wf]. Returns c64[C, T, wf]."""
    return optax.incremental_update(features_f(features), model_xf, learning_rate)


def solve(model_xf, labels_f, support, lambda_, mu0, beta, mu_max, num_iters: int):
    """The filter of the model by `num_iters` ADMM steps from zero (module docstring).

    model_xf: c64[C, T, wf]; labels_f: c64[T, wf] (rfft2 of the Gaussian label, peak at [0, 0]);
    support: f32[T, T] (`support_mask`); lambda_, mu0, beta, mu_max: f32[]; num_iters: static.
    Returns g_f c64[C, T, wf] (`detect`'s filter)."""
    x = model_xf
    rows, cols = support.shape
    n = float(rows * cols)
    s_xx = _channel_sum(jnp.real(x * jnp.conj(x)))                # f32[T, wf]
    yx = jnp.conj(labels_f)[None] * x / n                         # the data term of the right-hand side

    def admm_step(_, carry):
        g_f, h_f, zeta_f, mu = carry
        q = yx - zeta_f + mu * h_f
        xq = _channel_sum(jnp.conj(x) * q)                        # x^H q, c64[T, wf]
        g_f = (q - x * (xq / (n * mu + s_xx))[None]) / mu
        h = jnp.fft.irfft2(mu * g_f + zeta_f, s=(rows, cols)) * (support / (mu + lambda_ / n))[None]
        h_f = jnp.fft.rfft2(h)
        zeta_f = zeta_f + mu * (g_f - h_f)
        return g_f, h_f, zeta_f, jnp.minimum(beta * mu, mu_max)

    zeros = jnp.zeros_like(x)
    mu = jnp.asarray(mu0, jnp.float32)
    g_f, _, _, _ = jax.lax.fori_loop(0, num_iters, admm_step, (zeros, zeros, zeros, mu))
    return g_f


def unit_peak(filter_f, model_xf):
    """The filter rescaled so that its response to the model it was solved from peaks at 1.

    BACF's few ADMM steps from zero, penalised by N mu with the filter held to the target's support, leave a
    filter whose response to its own training window peaks far below the label's 1 (about 0.03 on Dog1, where
    Staple's DCF answers about 0.85); BACF alone only takes the argmax, but the colour map (0..1) it is merged
    with and the Fmax / APCE weights of the fusion need the two on one scale. Dividing by a positive number
    keeps every argmax and APCE; the floor (1e-12) only matters for an all-zero model, whose filter is zero.
    filter_f, model_xf: c64[C, T, wf]. Returns c64[C, T, wf]."""
    rows = model_xf.shape[1]
    self_response = jnp.fft.irfft2(_channel_sum(jnp.conj(filter_f) * model_xf), s=(rows, rows))
    return filter_f / jnp.maximum(jnp.max(self_response), 1e-12)


def train(model_xf, features, labels_f, support, learning_rate, lambda_, mu0, beta, mu_max, num_iters: int):
    """One frame of BACF's learning: `update_model` at `learning_rate` (the tracker passes
    bacf_learning_rate times its learning-rate factor), then `solve` on the new model.
    Shapes as those two. Returns (model_xf c64[C, T, wf], g_f c64[C, T, wf])."""
    model_xf = update_model(model_xf, features, learning_rate)
    return model_xf, solve(model_xf, labels_f, support, lambda_, mu0, beta, mu_max, num_iters)


def detect(filter_f, features):
    """Response of the filter over the whole window: irfft2(sum_c conj(G_c) Z_c).

    filter_f: c64[C, T, wf]; features: f32[T, T, C] (windowed). Returns f32[T, T], circular
    ([0, 0]: zero displacement)."""
    rows, cols = features.shape[0], features.shape[1]
    return jnp.fft.irfft2(_channel_sum(jnp.conj(filter_f) * features_f(features)), s=(rows, cols))
