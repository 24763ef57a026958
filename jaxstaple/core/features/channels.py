"""Channel counts of every feature map, and the template kinds, in one place (no jax: the twins use it).

FHOG (Felzenszwalb's HOG as in Piotr's toolbox): 18 contrast-sensitive + 9 insensitive orientation
channels, 4 texture (gradient-energy) channels = 31. Staple's translation map keeps the 27 orientation
channels behind one grey channel; the DSST scale samples keep all 31; the paper's re-detection template
is 31 FHOG + 10 Color Names (the 11 names less one) + 1 grey.
"""
from __future__ import annotations

__all__ = ["FHOG_CHANNELS", "FHOG_ORIENTATION_CHANNELS", "TRANSLATION_CHANNELS", "NUM_COLOR_NAMES",
           "CN_GREY_HOG", "HOG", "TEMPLATE_KINDS", "num_template_channels", "uses_color_names"]

FHOG_ORIENTATION_CHANNELS = 18 + 9
FHOG_CHANNELS = FHOG_ORIENTATION_CHANNELS + 4
TRANSLATION_CHANNELS = 1 + FHOG_ORIENTATION_CHANNELS      # grey, then the orientation channels
NUM_COLOR_NAMES = 11                                      # columns of van de Weijer's w2c table

CN_GREY_HOG = "cn_grey_hog"      # the paper's 42-dim template
HOG = "hog"                      # the 31-dim FHOG-only ablation
TEMPLATE_KINDS = (CN_GREY_HOG, HOG)
_TEMPLATE_CHANNELS = {CN_GREY_HOG: FHOG_CHANNELS + (NUM_COLOR_NAMES - 1) + 1, HOG: FHOG_CHANNELS}


def num_template_channels(kind: str) -> int:
    """Channels per cell of a template kind: 42 for 'cn_grey_hog', 31 for 'hog'."""
    if kind not in TEMPLATE_KINDS:
        raise ValueError(f"template kind must be one of {TEMPLATE_KINDS}, got {kind!r}")
    return _TEMPLATE_CHANNELS[kind]


def uses_color_names(kind: str) -> bool:
    """Whether a template kind reads the Color Names table."""
    return kind == CN_GREY_HOG
