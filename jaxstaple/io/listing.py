"""Frame folders: which files are frames and in what order (the one lister of datasets, `track` and globs)."""
from __future__ import annotations

import os
import pathlib
import re

from .errors import DatasetError

__all__ = ["IMAGE_SUFFIXES", "natural_key", "list_frames", "has_frames"]

# The one list of frame file extensions (datasets, `track`'s folders and globs)
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")

_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str):
    """Sort key that orders embedded numbers numerically ('img2' < 'img10')."""
    return [int(t) if t.isdigit() else t.lower() for t in _DIGITS.split(name)]


def _is_image_name(name: str) -> bool:
    """A frame file's name: an image extension (any case), not hidden ('.x.jpg', macOS '._0001.jpg')."""
    return not name.startswith(".") and pathlib.PurePath(name).suffix.lower() in IMAGE_SUFFIXES


def _entries(folder: pathlib.Path, what: str) -> list[pathlib.Path]:
    try:
        return list(folder.iterdir())
    except OSError as exc:
        raise DatasetError(f"cannot read {what} {folder}: {exc.strerror or exc}") from None


def list_frames(folder: pathlib.Path) -> list[pathlib.Path]:
    """Image files of a folder (`IMAGE_SUFFIXES`, any case; hidden files left out) in natural order
    (equal to plain sorted order for zero-padded names). A frame that is a broken symbolic link or
    an unreadable folder is a DatasetError naming it."""
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"missing frame folder {folder}")
    frames = []
    for p in _entries(folder, "frame folder"):
        if not _is_image_name(p.name):
            continue
        if p.is_file():
            frames.append(p)
        elif p.is_symlink() and not p.exists():
            raise DatasetError(f"frame {p} is a broken symbolic link (to {os.readlink(p)})")
    return sorted(frames, key=lambda p: natural_key(p.name))


def has_frames(folder: pathlib.Path) -> bool:
    """Whether a folder holds a frame file (used by detect(): an unreadable folder raises its OSError,
    which auto-detection reports when no layout matches)."""
    folder = pathlib.Path(folder)
    return folder.is_dir() and any(_is_image_name(p.name) for p in folder.iterdir())
