"""NumPy twin of `jaxstaple.core.features.histogram` (float64, readable): Staple's colour model.

Same rules as the JAX module: channel bin floor(v n / 256) clipped to [0, n - 1], joint bin
r + n g + n^2 b (or the first channel's bin alone for grey sequences); histograms normalised by the
number of masked pixels; likelihood fg / (fg + bg), 0 where both are 0. The centre likelihood is a
direct sum over each (clipped) box, where the JAX side uses an integral image.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["bin_indices", "box_mask", "compute_histogram", "likelihood_map", "center_likelihood"]


def bin_indices(patch, n_bins: int, grey):
    """Histogram bin of every pixel. patch: float[h, w, 3] in 0..255. Returns int64[h, w]."""
    patch = np.asarray(patch, np.float64)
    channel_bins = np.clip(np.floor(patch[:, :, :3] * n_bins / 256.0), 0, n_bins - 1).astype(np.int64)
    red, green, blue = channel_bins[:, :, 0], channel_bins[:, :, 1], channel_bins[:, :, 2]
    if bool(grey):
        return red
    return red + n_bins * green + n_bins * n_bins * blue


def box_mask(patch_hw: tuple[int, int], box_hw):
    """1 on pixels whose centres lie strictly inside a `box_hw` box centred in the patch, else 0.
    Returns float64[h, w]."""
    h, w = patch_hw
    half_h, half_w = float(box_hw[0]) / 2.0, float(box_hw[1]) / 2.0
    mask = np.zeros((h, w))
    for r in range(h):
        for c in range(w):
            if abs(r - (h - 1) / 2.0) < half_h and abs(c - (w - 1) / 2.0) < half_w:
                mask[r, c] = 1.0
    return mask


def compute_histogram(indices, mask, num_bins_total: int):
    """Histogram of the masked pixels divided by their number (all zeros for an empty mask).
    Returns float64[num_bins_total]."""
    indices = np.asarray(indices)
    mask = np.asarray(mask, np.float64)
    hist = np.zeros(num_bins_total)
    for b, m in zip(indices.reshape(-1), mask.reshape(-1)):
        hist[int(b)] += m
    return hist / max(mask.sum(), 1.0)  # an empty mask gives zeros instead of 0/0


def likelihood_map(indices, fg_hist, bg_hist):
    """Per-pixel P(O | bin) = fg / (fg + bg), 0 where fg + bg = 0. Returns float64[h, w]."""
    indices = np.asarray(indices)
    fg_hist = np.asarray(fg_hist, np.float64)
    bg_hist = np.asarray(bg_hist, np.float64)
    out = np.zeros(indices.shape)
    for pos, b in np.ndenumerate(indices):
        fg, bg = fg_hist[b], bg_hist[b]
        out[pos] = fg / (fg + bg) if fg + bg > 0 else 0.0
    return out


def center_likelihood(likelihood, target_hw, delta_hw: tuple[int, int]):
    """Mean likelihood of a box of round(target_hw) pixels (at least 1) at every displacement of the
    search window, as a direct sum: entry (i, j) sums the box starting at
    ((h - m_h) // 2 + i - (dh - 1) // 2, (w - m_w) // 2 + j - (dw - 1) // 2), clipped to the patch,
    divided by the full box area m_h m_w. Returns float64[dh, dw]."""
    likelihood = np.asarray(likelihood, np.float64)
    h, w = likelihood.shape
    m_h = max(math.floor(float(target_hw[0]) + 0.5), 1)
    m_w = max(math.floor(float(target_hw[1]) + 0.5), 1)
    dh, dw = delta_hw
    out = np.zeros((dh, dw))
    for i in range(dh):
        top = (h - m_h) // 2 + i - (dh - 1) // 2
        y0, y1 = min(max(top, 0), h), min(max(top + m_h, 0), h)
        for j in range(dw):
            left = (w - m_w) // 2 + j - (dw - 1) // 2
            x0, x1 = min(max(left, 0), w), min(max(left + m_w, 0), w)
            out[i, j] = likelihood[y0:y1, x0:x1].sum() / (m_h * m_w)
    return out
