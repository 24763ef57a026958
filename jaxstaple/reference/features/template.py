"""NumPy twin of `jaxstaple.core.features.template` (float64, readable): the re-detection cell features of
method.md §4.2, per cell 31 FHOG + 10 Color Names (the 11 names without 'grey') + 1 grey intensity.

Built from the other twins: `reference.features.fhog` for the 31 FHOG channels,
`reference.features.color_names` for the per-pixel names and `reference.features.translation.grey` for
the intensity. The cell means are written here as a sum of the cell_size^2 strided sub-images (one per
position inside a cell), i.e. over cells all at once, divided by cell_size^2 (remainder rows and
columns dropped, as everywhere).
"""
from __future__ import annotations

import numpy as np

from ...core.features.channels import CN_GREY_HOG, FHOG_CHANNELS, HOG, num_template_channels
from .color_names import color_names_map
from .fhog import fhog
from .translation import grey

__all__ = ["template_features"]



def _cell_means(image, cell_size: int):
    """Mean of every whole cell_size x cell_size cell: float[h, w, C] -> float64[h // c, w // c, C]."""
    image = np.asarray(image, np.float64)
    rows, cols = image.shape[0] // cell_size, image.shape[1] // cell_size
    total = np.zeros((rows, cols) + image.shape[2:], np.float64)
    for dy in range(cell_size):
        for dx in range(cell_size):
            # pixel (dy, dx) of every cell
            total += image[dy:rows * cell_size:cell_size, dx:cols * cell_size:cell_size]
    return total / (cell_size * cell_size)


def template_features(patch, cell_size: int, color_table, kind: str = CN_GREY_HOG):
    """Cell features of a patch (float[h, w, 3], 0..255) for the re-detection fitness.

    Returns float64[h // c, w // c, 42]: FHOG channels 0..30, the cell mean of each of the ten Color
    Names probabilities (COLOR_NAMES without 'grey') 31..40, the cell mean of grey / 255 at 41; or
    float64[h // c, w // c, 31] (FHOG only) for kind 'hog' (`color_table` unused then)."""
    num_channels = num_template_channels(kind)
    patch = np.asarray(patch, np.float64)
    hog = fhog(patch, cell_size)
    if kind == HOG:
        return hog
    names = color_names_map(patch, color_table)                 # float64[h, w, 10] per pixel
    out = np.empty(hog.shape[:2] + (num_channels,), np.float64)
    names_end = FHOG_CHANNELS + names.shape[2]
    out[:, :, :FHOG_CHANNELS] = hog
    out[:, :, FHOG_CHANNELS:names_end] = _cell_means(names, cell_size)
    out[:, :, names_end] = _cell_means(grey(patch), cell_size) / 255.0
    return out
