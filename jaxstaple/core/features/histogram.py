"""Staple's colour model: joint RGB histograms of object and background, the per-pixel object
likelihood, and the integral-image "centre likelihood" response.

Grey sequences (R = G = B) use a 1-D histogram of the intensity in the first `n_bins` bins, as
Staple's grayscale_sequence branch does; the flag is traced, so one compiled step serves both.
"""
from __future__ import annotations

import jax.numpy as jnp
from jax import custom_batching, lax

__all__ = ["bin_indices", "box_mask", "compute_histogram", "likelihood_map", "center_likelihood"]

# Block length of XLA's ReduceWindowRewriter, which turns the reduce-window of `jnp.cumsum` into a
# two-level scan over blocks of this many entries (XLA:CPU; docs/results.md).
_SCAN_BLOCK = 16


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
    hist = _bin_counts(indices.reshape(-1), mask.reshape(-1), num_bins_total)
    return hist / jnp.maximum(jnp.sum(mask), 1.0)


def _lanes(x, batched: bool, axis_size: int):
    return x if batched else jnp.broadcast_to(x, (axis_size,) + x.shape)


@custom_batching.custom_vmap
def _scatter_add_flat(indices, weights, zeros):
    """zeros.at[indices].add(weights) for 1-D indices/weights and a 1-D zeros of the bins."""
    return zeros.at[indices].add(weights)


@_scatter_add_flat.def_vmap
def _scatter_add_flat_vmap(axis_size, in_batched, indices, weights, zeros):
    # Under vmap, XLA's batched scatter takes an index pair (lane, bin) per pixel: the concatenated index
    # array and its copies cost more than the scatter itself (profile_step.py --trace, docs/results.md).
    # One flat scatter into B * bins entries with index lane * bins + bin adds the same numbers to the
    # same bins (0/1 weights: exact counts whatever the order).
    indices, weights, zeros = (_lanes(x, b, axis_size) for x, b in zip((indices, weights, zeros), in_batched))
    bins = zeros.shape[1]
    flat = indices + (bins * jnp.arange(axis_size, dtype=indices.dtype))[:, None]
    out = zeros.reshape(-1).at[flat.reshape(-1)].add(weights.reshape(-1))
    return out.reshape(axis_size, bins), True


def _bin_counts(indices, weights, num_bins_total: int):
    return _scatter_add_flat(indices, weights, jnp.zeros((num_bins_total,), jnp.float32))


@custom_batching.custom_vmap
def _lookup(table, indices):
    """table[indices] for a 1-D table."""
    return table[indices]


@_lookup.def_vmap
def _lookup_vmap(axis_size, in_batched, table, indices):
    # as `_scatter_add_flat`: one flat gather with index lane * bins + bin instead of (lane, bin) pairs
    table, indices = (_lanes(x, b, axis_size) for x, b in zip((table, indices), in_batched))
    bins = table.shape[1]
    offsets = (bins * jnp.arange(axis_size, dtype=indices.dtype)).reshape((axis_size,) + (1,) * (indices.ndim - 1))
    return table.reshape(-1)[indices + offsets], True


def _sequential_prefix(x, axis: int):
    """Inclusive prefix sum along a short `axis`, added strictly left to right (unrolled slices + adds)."""
    parts = [lax.slice_in_dim(x, 0, 1, axis=axis)]
    for i in range(1, x.shape[axis]):
        parts.append(parts[-1] + lax.slice_in_dim(x, i, i + 1, axis=axis))
    return jnp.concatenate(parts, axis=axis)


def _prefix_sum(x, axis: int):
    """`jnp.cumsum(x, axis)` with the same float32 result, bit for bit, as XLA:CPU gives it, in O(n) work.

    `jnp.cumsum` lowers to a reduce-window whose window spans the whole axis; XLA's ReduceWindowRewriter
    turns it into a blocked scan: blocks of 16 entries (the axis zero-padded at its end), a left-to-right
    prefix inside each block, the block totals scanned the same way (recursively), and each block's
    entries plus the exclusive prefix of the totals before it. This is that computation written out in
    slices and adds, which XLA:CPU runs about 3x faster than its own reduce-window for the 148-px patches
    (experiments/profile_step.py, docs/results.md "Where a step's time goes"); the order of the float
    adds is the same, so the sums are identical (tests/core/test_fhog.py checks it against `jnp.cumsum`)."""
    n = x.shape[axis]
    if n <= _SCAN_BLOCK:
        return _sequential_prefix(x, axis)
    num_blocks = -(-n // _SCAN_BLOCK)
    pad = [(0, 0)] * x.ndim
    pad[axis] = (0, num_blocks * _SCAN_BLOCK - n)
    padded = jnp.pad(x, pad)
    blocks = padded.reshape(x.shape[:axis] + (num_blocks, _SCAN_BLOCK) + x.shape[axis + 1:])
    inner = _sequential_prefix(blocks, axis + 1)
    totals = _prefix_sum(lax.index_in_dim(inner, _SCAN_BLOCK - 1, axis + 1, keepdims=False), axis)
    before = jnp.concatenate([jnp.zeros_like(lax.slice_in_dim(totals, 0, 1, axis=axis)),
                              lax.slice_in_dim(totals, 0, num_blocks - 1, axis=axis)], axis=axis)
    out = (inner + jnp.expand_dims(before, axis + 1)).reshape(padded.shape)
    return lax.slice_in_dim(out, 0, n, axis=axis)


def likelihood_map(indices, fg_hist, bg_hist):
    """Per-pixel object likelihood P(O | bin) = fg / (fg + bg), 0 where both are 0 (Staple sets the
    NaN of 0/0 to 0). indices: int32[h, w]; hists: float32[n_bins^3]. Returns float32[h, w] in [0, 1]."""
    fg = _lookup(fg_hist, indices)
    bg = _lookup(bg_hist, indices)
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
    sat = jnp.pad(_prefix_sum(_prefix_sum(likelihood, 0), 1), ((1, 0), (1, 0)))
    m = jnp.maximum(jnp.floor(target_hw + 0.5), 1.0).astype(jnp.int32)

    def edges(n, size, num_delta):
        start = (n - size) // 2 + jnp.arange(num_delta, dtype=jnp.int32) - (num_delta - 1) // 2
        return jnp.clip(start, 0, n), jnp.clip(start + size, 0, n)

    y0, y1 = edges(h, m[0], delta_hw[0])
    x0, x1 = edges(w, m[1], delta_hw[1])
    total = (sat[y1[:, None], x1[None, :]] - sat[y0[:, None], x1[None, :]]
             - sat[y1[:, None], x0[None, :]] + sat[y0[:, None], x0[None, :]])
    return total / (m[0] * m[1]).astype(jnp.float32)
