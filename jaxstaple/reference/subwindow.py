"""NumPy twin of `jaxstaple.core.subwindow` (float64, readable): border-replicating bilinear crops.

Same definition as the JAX module (whose docstring holds it): output pixel j along an axis covers
[center - size/2 + j f, center - size/2 + (j+1) f), f = size / num_out, split into `taps` equal parts;
each part is sampled bilinearly at its centre, the source position clamped to [0, n - 1] (border
replication at the valid extent n), and the taps x taps samples are averaged. Written as per-axis
index arithmetic (neighbour indices and weights per axis), then one gather per (tap row, tap column)
and neighbour pair.
"""
from __future__ import annotations

import numpy as np

__all__ = ["sample_positions", "get_subwindow", "get_subwindows"]


def sample_positions(center, size, num_out: int, taps: int, tap: int):
    """Source coordinates of sub-sample `tap` of each of `num_out` output pixels along one axis.
    Returns float64[num_out]."""
    center, size = float(center), float(size)
    first_edge = center - size / 2.0
    pixel = size / num_out
    return np.array([first_edge + (j + (tap + 0.5) / taps) * pixel for j in range(num_out)], np.float64)


def _neighbours(positions, extent):
    """For each position: (lower index, upper index, weight of the upper), clamped to [0, extent - 1]."""
    last = float(extent) - 1.0
    p = np.clip(np.asarray(positions, np.float64), 0.0, last)
    lower = np.floor(p)
    return lower.astype(np.int64), np.minimum(lower + 1, last).astype(np.int64), p - lower


def get_subwindow(frame, center_yx, source_hw, out_hw: tuple[int, int], taps: int = 1, valid_hw=None):
    """Crop `source_hw` pixels around `center_yx` and resample them to `out_hw` (border replication at
    `valid_hw`, default the frame's shape). Returns float64[out_h, out_w, C] in the frame's value range."""
    image = np.asarray(frame, np.float64)
    if valid_hw is None:
        extent_y, extent_x = image.shape[0], image.shape[1]
    else:
        extent_y, extent_x = float(valid_hw[0]), float(valid_hw[1])
    out_h, out_w = out_hw
    total = np.zeros((out_h, out_w, image.shape[2]), np.float64)
    for tap_y in range(taps):
        rows = _neighbours(sample_positions(center_yx[0], source_hw[0], out_h, taps, tap_y), extent_y)
        for tap_x in range(taps):
            cols = _neighbours(sample_positions(center_yx[1], source_hw[1], out_w, taps, tap_x), extent_x)
            for row_index, row_weight in ((rows[0], 1.0 - rows[2]), (rows[1], rows[2])):
                for col_index, col_weight in ((cols[0], 1.0 - cols[2]), (cols[1], cols[2])):
                    weight = row_weight[:, None, None] * col_weight[None, :, None]
                    total += weight * image[np.ix_(row_index, col_index)]
    return total / (taps * taps)


def get_subwindows(frame, center_yx, source_hw, out_hw: tuple[int, int], taps: int = 1, valid_hw=None):
    """`get_subwindow` for each of the S rows of `source_hw` (float[S, 2]) around one centre.
    Returns float64[S, out_h, out_w, C]."""
    return np.stack([get_subwindow(frame, center_yx, size, out_hw, taps, valid_hw)
                     for size in np.asarray(source_hw, np.float64)])
