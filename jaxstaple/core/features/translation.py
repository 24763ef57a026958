"""Staple's 28-channel translation features and 31-channel scale features, both from FHOG."""
from __future__ import annotations

import jax.numpy as jnp

from .channels import FHOG_ORIENTATION_CHANNELS
from .fhog import fhog

__all__ = ["grey", "cell_mean", "translation_features", "scale_sample_features"]


def grey(patch):
    """Luma as MATLAB's rgb2gray: 0.2989 R + 0.5870 G + 0.1140 B. float32[h, w, 3] -> float32[h, w]."""
    return patch @ jnp.asarray([0.2989, 0.5870, 0.1140], jnp.float32)


def cell_mean(image, cell_size: int):
    """Mean over each cell_size x cell_size block (what mexResize with INTER_AREA does for an exact
    integer factor). float32[h, w] -> float32[h // c, w // c] (remainder rows/columns dropped)."""
    h, w = image.shape[0] // cell_size, image.shape[1] // cell_size
    blocks = image[: h * cell_size, : w * cell_size].reshape(h, cell_size, w, cell_size)
    return blocks.mean(axis=(1, 3))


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
