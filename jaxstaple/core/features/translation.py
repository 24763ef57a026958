"""Staple's 28-channel translation features and 31-channel scale features, both from FHOG."""
from __future__ import annotations

from typing import cast

import jax
import jax.numpy as jnp
from jax import lax

from .channels import FHOG_ORIENTATION_CHANNELS
from .fhog import fhog

__all__ = ["grey", "cell_mean", "translation_features", "scale_sample_features"]


def grey(patch):
    """Luma as MATLAB's rgb2gray: 0.2989 R + 0.5870 G + 0.1140 B. float32[h, w, 3] -> float32[h, w].

    Elementwise (not a dot with the weight vector, which XLA:CPU runs as a YNNPACK/Eigen call): it fuses
    into its consumer; the two forms differ only in float32 rounding."""
    return patch[..., 0] * 0.2989 + patch[..., 1] * 0.5870 + patch[..., 2] * 0.1140


def cell_mean(image, cell_size: int):
    """Mean over each cell_size x cell_size block (what mexResize with INTER_AREA does for an exact
    integer factor). float32[h, w] -> float32[h // c, w // c] (remainder rows/columns dropped).

    Sum of the cell_size**2 strided slices, then one divide: XLA:CPU's reduce of the reshaped blocks (a
    YNNPACK fusion) was slower than these fused adds (experiments/profile_step.py --trace); the two forms
    differ only in float32 rounding."""
    h, w = image.shape[0] // cell_size, image.shape[1] // cell_size
    total: jax.Array | None = None
    for dy in range(cell_size):
        for dx in range(cell_size):
            s = lax.slice(image, (dy, dx), (dy + (h - 1) * cell_size + 1, dx + (w - 1) * cell_size + 1),
                          (cell_size, cell_size))
            total = s if total is None else total + s
    return cast(jax.Array, total) / float(cell_size * cell_size)   # cell_size >= 1: the loop ran


def translation_features(patch, cell_size: int):
    """Staple's 'fhog' feature map: channel 0 = cell-mean grey / 255 - 0.5, channels 1..27 = the 18
    contrast-sensitive and 9 insensitive FHOG orientation channels.
    patch: float32[h, w, 3] in 0..255. Returns float32[h // c, w // c, 28]."""
    hog = fhog(patch, cell_size)[..., :FHOG_ORIENTATION_CHANNELS]
    g = cell_mean(grey(patch), cell_size) / 255.0 - 0.5
    return jnp.concatenate([g[..., None], hog], axis=-1)


def scale_sample_features(patch, cell_size: int):
    """One DSST scale sample: all 31 FHOG channels, flattened. float32[h, w, 3] -> float32[(h//c)*(w//c)*31]."""
    return fhog(patch, cell_size).reshape(-1)
