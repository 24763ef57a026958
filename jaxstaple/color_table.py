"""The Color Names table a tracker config needs, loaded once per config and kept on the device.

Used by `api` (one tracker) and `batch` (lanes) alike, so neither imports the other for it.
"""
from __future__ import annotations

import functools

import jax

__all__ = ["color_table_for"]


@functools.lru_cache(maxsize=8)
def color_table_for(config):
    """(table f32[32768, 11] or None, source) for a StapleConfig or StaticConfig: the Color Names table
    the 42-dim template needs (config.color_names_path, else $JAXSTAPLE_COLOR_NAMES, else jaxstaple's
    fallback, which warns once). None when the config does not use Color Names (no re-detection, or
    the FHOG-only template)."""
    if not config.needs_color_table:
        return None, "unused"
    from .features.color_names_table import load_color_names
    loaded = load_color_names(config.color_names_path)
    return jax.numpy.asarray(loaded.table), loaded.source
