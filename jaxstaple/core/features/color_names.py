"""Color Names features (van de Weijer et al., TIP 2009): the per-pixel map, jitted, and the table on the device.

`color_names_map` (twinned in `jaxstaple.reference.features.color_names`) looks each pixel up in the
w2c table. The table itself is host-side NumPy in `color_names_table` (no JAX there, so the twin uses
it too): `load_color_names` finds it (explicit path, else the env var JAXSTAPLE_COLOR_NAMES, else our
`fallback_table`); `color_table_for(config)` loads it once per config onto the device, and the caller
passes it INTO jitted code as an ordinary float32[32768, 11] array.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from .color_names_table import COLOR_NAMES, load_color_names

# color_table_for is not in __all__: it is the device copy of the table, host glue with no NumPy twin
__all__ = ["color_names_map"]


def color_names_map(image, table, *, num_out=10, drop="grey"):
    """Per-pixel Color Names probabilities by table lookup (method.md §4.2).

    Each pixel's RGB value (uint8, or float in [0, 255]; floats are clipped to it) selects row
    floor(R/8) + 32 floor(G/8) + 1024 floor(B/8) of `table`.

    The 11 -> 10 reduction is OPEN in method.md §4.2; here it drops one column, `drop` (default 'grey').
    Because every row sums to 1, the dropped column is exactly 1 - (sum of the other ten): no
    information is lost whichever column goes, the choice only decides which name becomes the
    origin of the 10-d space (a pixel of that name maps to a near-zero vector, so in a cosine
    similarity it contributes only through the other features). 'grey' is the name of the
    commonest background in our footage (the argmax name of 42% of pixels of the first frames of
    the 10 development sequences: asphalt, concrete, roofs, sky haze), so dropping it makes the
    10-d colour block respond to what is *not* generic grey background, while the template's
    separate grey-intensity channel (method.md §4.2, the 42nd) keeps the brightness of grey pixels.
    The alternative of method.md §4.2, the 10-column normalised (projected) table, is not implemented.

    Args:
      image: uint8 or float [H, W, 3] RGB.
      table: float32[32768, 11] (from `load_color_names(...).table`).
      num_out: static, 10 (drop one column) or 11 (the full table, `drop` ignored).
      drop: static, the name in COLOR_NAMES of the column to drop when num_out == 10.
    Returns:
      float32[H, W, num_out], columns in COLOR_NAMES order without the dropped one.
    Static arguments when jitted on its own: `jax.jit(color_names_map, static_argnames=("num_out", "drop"))`.
    """
    columns = _kept_columns(num_out, drop)
    # Integers 0..255 divided by 8 are exact in float32, so uint8 and float inputs share this path.
    rgb = jnp.clip(jnp.asarray(image).astype(jnp.float32), 0.0, 255.0)
    bins = jnp.floor(rgb / 8.0).astype(jnp.int32)
    index = bins[..., 0] + 32 * bins[..., 1] + 1024 * bins[..., 2]
    rows = jnp.take(jnp.asarray(table, jnp.float32), index, axis=0)  # [H, W, 11]
    return _select_columns(rows, columns)


def _select_columns(x, columns):
    """x[..., columns] for static, increasing `columns`, as slices of contiguous runs: indexing with an
    index array compiles to a gather, which XLA:CPU ran far slower than these copies."""
    runs, start = [], None
    for i, c in enumerate(columns):
        if start is None:
            start = c
        if i + 1 == len(columns) or columns[i + 1] != c + 1:
            runs.append(x[..., start:c + 1])
            start = None
    return runs[0] if len(runs) == 1 else jnp.concatenate(runs, axis=-1)


def _kept_columns(num_out, drop):
    if num_out == len(COLOR_NAMES):
        return tuple(range(len(COLOR_NAMES)))
    if num_out != len(COLOR_NAMES) - 1:
        raise ValueError(f"color_names_map: num_out must be 10 or 11, got {num_out}")
    if drop not in COLOR_NAMES:
        raise ValueError(f"color_names_map: drop={drop!r} is not one of {COLOR_NAMES}")
    return tuple(i for i, name in enumerate(COLOR_NAMES) if name != drop)


@functools.lru_cache(maxsize=8)
def color_table_for(config):
    """(table f32[32768, 11] or None, source) for a StapleConfig or StaticConfig: the Color Names table
    the 42-dim template needs (config.color_names_path, else $JAXSTAPLE_COLOR_NAMES, else jaxstaple's
    fallback, which warns once). None when the config does not use Color Names (no re-detection, or
    the FHOG-only template). Used by `api` (one tracker) and `batch` (lanes) alike."""
    if not config.needs_color_table:
        return None, "unused"
    loaded = load_color_names(config.color_names_path)
    return jax.numpy.asarray(loaded.table), loaded.source
