"""Named presets. Each returns a fresh `StapleConfig`; override fields with `dataclasses.replace`."""
from __future__ import annotations

from .config import StapleConfig

__all__ = ["staple", "PRESETS", "by_name"]


def staple(**overrides) -> StapleConfig:
    """Staple (Bertinetto et al. 2016) with its params.txt defaults; fixed merge, no re-detection."""
    return StapleConfig(**overrides)


PRESETS = {"staple": staple}


def by_name(name: str, **overrides) -> StapleConfig:
    """The preset called `name` (e.g. 'staple'); ValueError naming the known presets otherwise."""
    try:
        return PRESETS[name](**overrides)
    except KeyError:
        raise ValueError(f"unknown tracker {name!r}; known: {', '.join(sorted(PRESETS))}") from None
