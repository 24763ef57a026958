"""NumPy twin of `jaxstaple.core.features.color_names.color_names_map` (float64, readable).

Only the per-pixel map is twinned; the table and its column names come from the jax-free loader
`jaxstaple.core.features.color_names_table`, which both sides use.
"""
from __future__ import annotations

import numpy as np

from ...core.features.color_names_table import COLOR_NAMES

__all__ = ["color_names_map"]


def color_names_map(image, table, *, num_out=10, drop="grey"):
    """Per-pixel Color Names lookup, float64[H, W, num_out]; drops column `drop` when num_out == 10.

    Row of `table` for a pixel: floor(R/8) + 32 floor(G/8) + 1024 floor(B/8), values clipped to
    [0, 255] first.
    """
    if num_out == len(COLOR_NAMES):
        columns = list(range(len(COLOR_NAMES)))
    elif num_out == len(COLOR_NAMES) - 1 and drop in COLOR_NAMES:
        columns = [i for i, name in enumerate(COLOR_NAMES) if name != drop]
    else:
        raise ValueError(f"color_names_map: bad num_out={num_out} / drop={drop!r}")
    image = np.asarray(image)
    table = np.asarray(table, np.float64)
    # per pixel and channel: floor(clip(v, 0, 255) / 8), the table row of each pixel's three indices
    r, g, b = (np.floor(np.clip(image[..., c].astype(np.float64), 0.0, 255.0) / 8.0).astype(np.int64)
               for c in range(3))
    return table[r + 32 * g + 1024 * b][..., columns]
