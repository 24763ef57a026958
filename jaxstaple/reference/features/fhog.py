"""NumPy twin of ``jaxstaple.core.features.fhog``: FHOG features (Dollar's ``fhog``), float64, readable.

Written directly from the algorithm, not from the JAX code: ``np.gradient`` for the derivatives,
``np.arctan2`` for the orientation, each pixel's (up to) 2 orientation x 4 cell votes added one
by one (``np.add.at``, in pixel order), each cell normalised by its four 2x2 blocks, border cells clamped
to their nearest complete 2x2 block.
See the JAX module's docstring for the definition and the one documented difference from Dollar
(linear orientation interpolation instead of his hard orientation bins).
"""
from __future__ import annotations

import numpy as np

__all__ = ["fhog"]

_TEXTURE_WEIGHT = 0.2357  # Felzenszwalb's texture weight, as in Dollar's hogChannels


def fhog(image, cell_size: int = 4, num_orients: int = 9, clip: float = 0.2):
    """FHOG of ``float[H, W]`` or ``float[H, W, C]`` (0..255) -> float64[H // cell_size, W // cell_size, 3n + 4]."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 2:
        img = img[:, :, None]
    height, width, num_channels = img.shape
    num_rows, num_cols = height // cell_size, width // cell_size
    if num_rows < 2 or num_cols < 2:
        raise ValueError(f"fhog needs H, W >= 2 * cell_size, got {img.shape} with cell_size {cell_size}")
    num_bins = 2 * num_orients

    # 1. gradients: np.gradient is central in the interior and one-sided (first order) at the borders
    gy = np.stack([np.gradient(img[:, :, c], axis=0) for c in range(num_channels)], axis=-1)
    gx = np.stack([np.gradient(img[:, :, c], axis=1) for c in range(num_channels)], axis=-1)
    mag2 = gy ** 2 + gx ** 2
    best = np.argmax(mag2, axis=-1)[..., None]  # first channel on ties
    gy = np.take_along_axis(gy, best, axis=-1)[..., 0]
    gx = np.take_along_axis(gx, best, axis=-1)[..., 0]

    # 2. orientation votes, magnitude / cell_size**2 (Dollar's scaling)
    mag = np.sqrt(gy ** 2 + gx ** 2) / cell_size ** 2
    angle = np.mod(np.arctan2(gy, gx), 2.0 * np.pi)
    pos = angle / (2.0 * np.pi) * num_bins
    lo = np.floor(pos)
    frac = pos - lo
    lo = lo.astype(np.int64) % num_bins
    hi = (lo + 1) % num_bins

    # 3. spatial bilinear binning of whole cells only: each pixel gives (up to) 2 orientation x 4 cell
    # votes, added in pixel order (rows, then columns; for each pixel its 2 x 2 cells, then bins lo, hi)
    def shares(n_px: int):
        """[n_px, 2] cell index and weight of each pixel's two nearest cell centres along one axis."""
        f = (np.arange(n_px) + 0.5) / cell_size - 0.5   # position in cell units (cell i centred at i)
        i0 = np.floor(f).astype(np.int64)
        return np.stack([i0, i0 + 1], -1), np.stack([1.0 - (f - i0), f - i0], -1)

    row_cell, row_w = shares(num_rows * cell_size)
    col_cell, col_w = shares(num_cols * cell_size)
    used = (slice(0, num_rows * cell_size), slice(0, num_cols * cell_size))
    mag, frac, lo, hi = mag[used], frac[used], lo[used], hi[used]
    # [r, c, a, b, o]: pixel (r, c), row share a, column share b, orientation o (lo, hi)
    ci = np.broadcast_to(row_cell[:, None, :, None, None], (*mag.shape, 2, 2, 2))
    cj = np.broadcast_to(col_cell[None, :, None, :, None], ci.shape)
    bins = np.broadcast_to(np.stack([lo, hi], -1)[:, :, None, None, :], ci.shape)
    weight = row_w[:, None, :, None, None] * col_w[None, :, None, :, None] * mag[:, :, None, None, None]
    votes = weight * np.stack([1.0 - frac, frac], -1)[:, :, None, None, :]
    inside = (ci >= 0) & (ci < num_rows) & (cj >= 0) & (cj < num_cols)    # votes beyond the outer centres
    hist = np.zeros((num_rows, num_cols, num_bins))
    np.add.at(hist, (ci[inside], cj[inside], bins[inside]), votes[inside])   # unbuffered, in that order

    # 4. block normalisation
    return _normalised_blocks(hist, num_orients, cell_size, clip)


def _normalised_blocks(hist, num_orients: int, cell_size: int, clip: float):
    """FHOG's output from the cell histograms (float64[rows, cols, 2n], orientation-sensitive): each cell's
    sensitive and insensitive votes normalised by its four 2x2 blocks, clipped at `clip` and averaged, plus
    one texture channel per block. Returns float64[rows, cols, 3n + 4]."""
    num_rows, num_cols, num_bins = hist.shape
    hist_insens = hist[:, :, :num_orients] + hist[:, :, num_orients:]
    energy = np.sum(hist_insens ** 2, axis=-1)
    eps = 1e-4 / 4.0 / cell_size ** 4  # Dollar's value; keeps textureless blocks at 0 instead of 0/0

    # 1/norm of the 2x2 block whose top-left cell is (by, bx), for by in [0, rows - 2], bx in [0, cols - 2]
    inv_norm = 1.0 / np.sqrt(energy[:-1, :-1] + energy[:-1, 1:] + energy[1:, :-1] + energy[1:, 1:] + eps)
    rows, cols = np.arange(num_rows), np.arange(num_cols)
    out = np.zeros((num_rows, num_cols, 3 * num_orients + 4))
    # Dollar's block order: top-left cell at (y, x), (y-1, x), (y, x-1), (y-1, x-1), each clamped to a
    # complete block (border cells reuse their nearest one)
    for k, (dy, dx) in enumerate([(0, 0), (-1, 0), (0, -1), (-1, -1)]):
        by = np.clip(rows + dy, 0, num_rows - 2)
        bx = np.clip(cols + dx, 0, num_cols - 2)
        n = inv_norm[np.ix_(by, bx)][..., None]
        sens = np.minimum(hist * n, clip)
        insens = np.minimum(hist_insens * n, clip)
        out[..., :num_bins] += 0.5 * sens
        out[..., num_bins:num_bins + num_orients] += 0.5 * insens
        out[..., num_bins + num_orients + k] = _TEXTURE_WEIGHT * sens.sum(-1)
    return out
