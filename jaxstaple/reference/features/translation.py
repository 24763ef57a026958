"""NumPy twin of `jaxstaple.core.features.translation` (float64, readable): Staple's 28-channel translation
features (cell-mean grey / 255 - 0.5, then FHOG channels 0..26) and 31-channel scale features."""
from __future__ import annotations

import numpy as np

from ...core.features.channels import FHOG_ORIENTATION_CHANNELS
from .fhog import fhog

__all__ = ["grey", "cell_mean", "translation_features", "scale_sample_features"]

_LUMA = (0.2989, 0.5870, 0.1140)  # MATLAB's rgb2gray weights for R, G, B


def grey(patch):
    """Luma 0.2989 R + 0.5870 G + 0.1140 B. float[h, w, 3] -> float64[h, w]."""
    patch = np.asarray(patch, np.float64)
    return _LUMA[0] * patch[..., 0] + _LUMA[1] * patch[..., 1] + _LUMA[2] * patch[..., 2]


def cell_mean(image, cell_size: int):
    """Mean of each whole cell_size x cell_size block (remainder rows/columns dropped).
    float[h, w] -> float64[h // c, w // c]."""
    image = np.asarray(image, np.float64)
    rows, cols = image.shape[0] // cell_size, image.shape[1] // cell_size
    out = np.zeros((rows, cols))
    for r in range(rows):
        for c in range(cols):
            out[r, c] = image[r * cell_size:(r + 1) * cell_size, c * cell_size:(c + 1) * cell_size].mean()
    return out


def translation_features(patch, cell_size: int):
    """28 channels per cell: cell-mean grey / 255 - 0.5, then the 27 FHOG orientation channels.
    patch: float[h, w, 3] in 0..255. Returns float64[h // c, w // c, 28]."""
    orientation_channels = fhog(patch, cell_size)[:, :, :FHOG_ORIENTATION_CHANNELS]
    intensity = cell_mean(grey(patch), cell_size) / 255.0 - 0.5
    return np.concatenate([intensity[:, :, None], orientation_channels], axis=2)


def scale_sample_features(patch, cell_size: int):
    """All 31 FHOG channels of one scale sample, flattened in C order (row, column, channel).
    float[h, w, 3] -> float64[(h // c) * (w // c) * 31]."""
    return fhog(patch, cell_size).reshape(-1)
