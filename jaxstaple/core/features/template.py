"""The re-detection feature map of the paper (method.md §4.2): per cell 31 FHOG + 10 Color Names + 1 grey."""
from __future__ import annotations

import jax.numpy as jnp

from .channels import CN_GREY_HOG, HOG, NUM_COLOR_NAMES, num_template_channels
from .color_names import _kept_columns, _select_columns, color_names_map
from .fhog import fhog
from .translation import cell_mean, grey

__all__ = ["template_features"]


def template_features(patch, cell_size: int, color_table, kind: str = CN_GREY_HOG):
    """Cell features of a patch for the re-detection fitness.

    patch: float32[h, w, 3] in 0..255; color_table: float32[32768, 11] (w2c or the fallback; unused for
    kind 'hog'). Returns float32[h // c, w // c, 42] (FHOG 0..30, Color Names without 'grey' 31..40 as
    cell means, grey / 255 as cell mean 41) or [..., 31] for kind 'hog'."""
    hog = fhog(patch, cell_size)
    if kind == HOG:
        return hog
    num_template_channels(kind)                                   # an unknown kind is an error
    cn = color_names_map(patch, color_table, num_out=NUM_COLOR_NAMES)  # [h, w, 11]
    h, w = hog.shape[0], hog.shape[1]
    # one block-mean over all channels: per-channel means made XLA re-run the table gather per channel;
    # the dropped name goes after the mean, on 1/16 of the values (the same numbers: means are per channel)
    cn_cells = cn[: h * cell_size, : w * cell_size].reshape(h, cell_size, w, cell_size, -1).mean(axis=(1, 3))
    cn_cells = _select_columns(cn_cells, _kept_columns(NUM_COLOR_NAMES - 1, "grey"))
    g = cell_mean(grey(patch), cell_size) / 255.0
    return jnp.concatenate([hog, cn_cells, g[..., None]], axis=-1)
