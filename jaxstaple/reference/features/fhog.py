"""NumPy twin of ``jaxstaple.core.features.fhog``: FHOG features (Dollar's ``fhog``), float64, readable.

Written directly from the algorithm, not from the JAX code: ``np.gradient`` for the derivatives,
``np.arctan2`` for the orientation, a loop over pixels adding each pixel's (up to) 2 orientation x
4 cell votes, a loop over cells for the block normalisation, border cells clamped to their nearest
complete 2x2 block.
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

    # 3. spatial bilinear binning of whole cells only, one pixel at a time
    hist = np.zeros((num_rows, num_cols, num_bins))
    for r in range(num_rows * cell_size):
        fr = (r + 0.5) / cell_size - 0.5  # row position in cell units (cell i centred at i)
        r0 = int(np.floor(fr))
        row_shares = [(r0, 1.0 - (fr - r0)), (r0 + 1, fr - r0)]
        for c in range(num_cols * cell_size):
            fc = (c + 0.5) / cell_size - 0.5
            c0 = int(np.floor(fc))
            col_shares = [(c0, 1.0 - (fc - c0)), (c0 + 1, fc - c0)]
            for ci, wr in row_shares:
                for cj, wc in col_shares:
                    if 0 <= ci < num_rows and 0 <= cj < num_cols:
                        hist[ci, cj, lo[r, c]] += wr * wc * mag[r, c] * (1.0 - frac[r, c])
                        hist[ci, cj, hi[r, c]] += wr * wc * mag[r, c] * frac[r, c]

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

    def block_inv_norm(by: int, bx: int) -> float:
        """1/norm of the 2x2 block whose top-left cell is (by, bx), clamped to a complete block."""
        by = min(max(by, 0), num_rows - 2)
        bx = min(max(bx, 0), num_cols - 2)
        return 1.0 / np.sqrt(energy[by:by + 2, bx:bx + 2].sum() + eps)

    out = np.zeros((num_rows, num_cols, 3 * num_orients + 4))
    for y in range(num_rows):
        for x in range(num_cols):
            # Dollar's block order: top-left cell at (y, x), (y-1, x), (y, x-1), (y-1, x-1)
            for k, (dy, dx) in enumerate([(0, 0), (-1, 0), (0, -1), (-1, -1)]):
                n = block_inv_norm(y + dy, x + dx)
                sens = np.minimum(hist[y, x] * n, clip)
                insens = np.minimum(hist_insens[y, x] * n, clip)
                out[y, x, :num_bins] += 0.5 * sens
                out[y, x, num_bins:num_bins + num_orients] += 0.5 * insens
                out[y, x, num_bins + num_orients + k] = _TEXTURE_WEIGHT * sens.sum()
    return out
