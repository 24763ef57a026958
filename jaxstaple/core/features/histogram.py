"""Staple's colour model: joint RGB histograms of object and background, the per-pixel object
likelihood, and the integral-image "centre likelihood" response.

Grey sequences (R = G = B) use a 1-D histogram of the intensity in the first `n_bins` bins, as
Staple's grayscale_sequence branch does; the flag is traced, so one compiled step serves both.
"""
from __future__ import annotations

import jax.numpy as jnp

__all__ = ["bin_indices", "box_mask", "compute_histogram", "likelihood_map", "center_likelihood"]


def bin_indices(patch, n_bins: int, grey):
    """Histogram bin of every pixel: r + n g + n^2 b with channel bin floor(v * n / 256) (Staple's
    sub2ind order), or the intensity bin alone when `grey`.

    patch: float32[h, w, 3] in 0..255; grey: bool[]. Returns int32[h, w] in [0, n_bins^3)."""
    q = jnp.clip(jnp.floor(patch * (n_bins / 256.0)), 0, n_bins - 1).astype(jnp.int32)
    joint = q[..., 0] + n_bins * q[..., 1] + n_bins * n_bins * q[..., 2]
    return jnp.where(grey, q[..., 0], joint)


def box_mask(patch_hw: tuple[int, int], box_hw):
    """float32[h, w] with 1 on pixels whose centres lie inside a box of size `box_hw` (float32[2],
    patch pixels) centred in the patch, else 0."""
    ry = jnp.abs(jnp.arange(patch_hw[0], dtype=jnp.float32) - (patch_hw[0] - 1) / 2)
    rx = jnp.abs(jnp.arange(patch_hw[1], dtype=jnp.float32) - (patch_hw[1] - 1) / 2)
    inside = (ry[:, None] < box_hw[0] / 2) & (rx[None, :] < box_hw[1] / 2)
    return inside.astype(jnp.float32)


def compute_histogram(indices, mask, num_bins_total: int):
    """Normalised histogram of the masked pixels (Staple's computeHistogram: counts / number of pixels).

    indices: int32[h, w]; mask: float32[h, w] (0/1). Returns float32[num_bins_total] summing to 1
    (all zeros when the mask is empty; max(count, 1) keeps that case finite)."""
    hist = jnp.zeros((num_bins_total,), jnp.float32).at[indices.reshape(-1)].add(mask.reshape(-1))
    return hist / jnp.maximum(jnp.sum(mask), 1.0)


def likelihood_map(indices, fg_hist, bg_hist):
    """Per-pixel object likelihood P(O | bin) = fg / (fg + bg), 0 where both are 0 (Staple sets the
    NaN of 0/0 to 0). indices: int32[h, w]; hists: float32[n_bins^3]. Returns float32[h, w] in [0, 1]."""
    fg = fg_hist[indices]
    bg = bg_hist[indices]
    den = fg + bg
    return jnp.where(den > 0, fg / jnp.where(den > 0, den, 1.0), 0.0)


def center_likelihood(likelihood, target_hw, delta_hw: tuple[int, int]):
    """Mean likelihood inside a target-sized box at every displacement of the search window
    (Staple's getCenterLikelihood), from an integral image.

    likelihood: float32[h, w]; target_hw: float32[2], the box in patch pixels (rounded, at least 1);
    delta_hw: static odd window size. Entry (i, j) is the box centred at patch centre + (i - (dh-1)/2,
    j - (dw-1)/2); the box is clipped to the patch and still divided by its full area, so boxes
    leaving the patch score lower. Returns float32[dh, dw]."""
    h, w = likelihood.shape
    sat = jnp.pad(jnp.cumsum(jnp.cumsum(likelihood, axis=0), axis=1), ((1, 0), (1, 0)))
    m = jnp.maximum(jnp.floor(target_hw + 0.5), 1.0).astype(jnp.int32)

    def edges(n, size, num_delta):
        start = (n - size) // 2 + jnp.arange(num_delta, dtype=jnp.int32) - (num_delta - 1) // 2
        return jnp.clip(start, 0, n), jnp.clip(start + size, 0, n)

    y0, y1 = edges(h, m[0], delta_hw[0])
    x0, x1 = edges(w, m[1], delta_hw[1])
    total = (sat[y1[:, None], x1[None, :]] - sat[y0[:, None], x1[None, :]]
             - sat[y1[:, None], x0[None, :]] + sat[y0[:, None], x0[None, :]])
    return total / (m[0] * m[1]).astype(jnp.float32)
