"""NumPy twin of `jaxstaple.core.bacf` (float64, readable): BACF's large-window filter with a cropped support.

Written from the objective, not from the JAX code: the g-step solves the C x C normal equations of every
frequency with `np.linalg.solve` (the JAX side uses Sherman-Morrison); the h-step and the detection use
`np.fft.rfft2` / `irfft2` half-spectra [..., T, T // 2 + 1], the arrays the JAX module stores.

    E(h) = 1/2 || y - sum_c x_c (*) h_c ||^2 + lambda / 2 || h ||^2, h zero outside the support;
    per frequency f the g-step minimises |y_f - sum_c conj(g_c) x_c|^2 / (2 N) + Re(zeta^H (g - h))
    + mu / 2 |g - h|^2, whose normal equations are (x x^H / N + mu I) g = x conj(y_f) / N - zeta + mu h.
"""
from __future__ import annotations

import numpy as np

__all__ = ["support_mask", "features_f", "update_model", "solve", "unit_peak", "train", "detect"]


def support_mask(num_cells: int, support_hw):
    """1 on the D_h x D_w box of cells, D = round-half-up(support_hw) within [1, T], starting at cell
    floor((T - D) / 2) on each axis. Returns float64[T, T]."""
    mask = np.zeros((num_cells, num_cells))
    d = [int(min(max(np.floor(float(s) + 0.5), 1), num_cells)) for s in support_hw]
    top, left = (num_cells - d[0]) // 2, (num_cells - d[1]) // 2
    mask[top:top + d[0], left:left + d[1]] = 1.0
    return mask


def features_f(features):
    """rfft2 of each channel of features float64[T, T, C]: complex128[C, T, T // 2 + 1]."""
    x = np.asarray(features, np.float64)
    return np.stack([np.fft.rfft2(x[..., c]) for c in range(x.shape[-1])])


def update_model(model_xf, features, learning_rate):
    """(1 - lr) model + lr rfft2(features). Returns complex128[C, T, wf]."""
    lr = float(learning_rate)
    return (1.0 - lr) * np.asarray(model_xf) + lr * features_f(features)


def _g_step(x, labels_f, zeta, h_f, mu, n):
    """Per-frequency solve of (x x^H / N + mu I) g = x conj(y) / N - zeta + mu h; arrays [C, T, wf]."""
    num_c = x.shape[0]
    xs = np.moveaxis(x, 0, -1)                                   # [T, wf, C]
    a = xs[..., :, None] * np.conj(xs)[..., None, :] / n + mu * np.eye(num_c)
    rhs = np.moveaxis(x * np.conj(labels_f)[None] / n - zeta + mu * h_f, 0, -1)
    return np.moveaxis(np.linalg.solve(a, rhs[..., None])[..., 0], -1, 0)


def solve(model_xf, labels_f, support, lambda_, mu0, beta, mu_max, num_iters: int):
    """`num_iters` ADMM steps from g = h = zeta = 0, mu = mu0 (module docstring); h-step
    h = support * irfft2(mu g + zeta) / (mu + lambda / N). Returns the last g (complex128[C, T, wf])."""
    x = np.asarray(model_xf, np.complex128)
    support = np.asarray(support, np.float64)
    rows, cols = support.shape
    n = rows * cols
    g = np.zeros_like(x)
    h_f = np.zeros_like(x)
    zeta = np.zeros_like(x)
    mu = float(mu0)
    for _ in range(num_iters):
        g = _g_step(x, np.asarray(labels_f), zeta, h_f, mu, n)
        spatial = np.stack([np.fft.irfft2(mu * g[c] + zeta[c], s=(rows, cols)) for c in range(x.shape[0])])
        h = spatial * support[None] / (mu + float(lambda_) / n)
        h_f = np.stack([np.fft.rfft2(h[c]) for c in range(x.shape[0])])
        zeta = zeta + mu * (g - h_f)
        mu = min(float(beta) * mu, float(mu_max))
    return g


def unit_peak(filter_f, model_xf):
    """filter / max(1e-12, peak of its response to the model), the response irfft2(sum_c conj(G_c) X_c) over
    the T x T window. Returns complex128[C, T, wf]."""
    g, x = np.asarray(filter_f, np.complex128), np.asarray(model_xf, np.complex128)
    rows = x.shape[1]
    response = np.fft.irfft2(np.sum(np.conj(g) * x, axis=0), s=(rows, rows))
    return g / max(float(np.max(response)), 1e-12)


def train(model_xf, features, labels_f, support, learning_rate, lambda_, mu0, beta, mu_max, num_iters: int):
    """`update_model`, then `solve` on the new model. Returns (model_xf, g_f)."""
    model_xf = update_model(model_xf, features, learning_rate)
    return model_xf, solve(model_xf, labels_f, support, lambda_, mu0, beta, mu_max, num_iters)


def detect(filter_f, features):
    """Circular response over the window: irfft2(sum_c conj(G_c) Z_c). Returns float64[T, T]."""
    z = features_f(features)
    rows, cols = z.shape[1], np.asarray(features).shape[1]
    return np.fft.irfft2(np.sum(np.conj(np.asarray(filter_f)) * z, axis=0), s=(rows, cols))
