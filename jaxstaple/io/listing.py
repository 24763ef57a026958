"""Frame folders: which files are frames and in what order (the one lister of datasets, `track`, globs
and the TraX server).

- `list_frames(folder)`: the image files of a folder in natural order (what the loaders pair with a
  ground truth; they check the frames they keep with `check_frame_numbers` / `select_frames`).
- `list_sequence_frames(folder)`: a folder that is one whole sequence (`track FOLDER`, TraX): listed
  and numbering-checked as a whole.
- `list_glob_frames(pattern)`: a glob as one sequence (`track 'x/*.jpg'`): natural order of the whole
  path, the same numbering check, frames of one number in two folders refused.
- `frame_number`, `check_frame_numbers`, `select_frames`: frame numbers in file names (gaps, frames
  twice, a stray unnumbered image), shared by all of the above and every dataset loader.
Every error is a DatasetError naming the folder (or glob) and the file.
"""
from __future__ import annotations

import glob
import os
import pathlib
import re
from collections.abc import Iterable

from .errors import DatasetError

__all__ = ["IMAGE_SUFFIXES", "natural_key", "list_frames", "has_frames", "frame_number", "check_frame_numbers",
           "select_frames", "list_sequence_frames", "list_glob_frames"]

# The one list of frame file extensions (datasets, `track`'s folders and globs)
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")

_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> list[int | str]:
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


def list_frames(folder: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Image files of a folder (`IMAGE_SUFFIXES`, any case; hidden files left out) in natural order
    (equal to plain sorted order for zero-padded names). A frame that is a broken symbolic link, a
    folder with a frame's name ('0005.jpg/': it would leave a hole where frame 5 is), a fifo / socket /
    device with a frame's name, or an unreadable folder is a DatasetError naming it."""
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"missing frame folder {folder}")
    frames = []
    for p in _entries(folder, "frame folder"):
        if not _is_image_name(p.name):
            continue
        if p.is_file():
            frames.append(p)
        elif p.is_dir():
            raise DatasetError(f"{p} is a folder, not a frame file (a frame's name on a folder in {folder}; "
                               f"move it out)")
        elif p.is_symlink() and not p.exists():
            raise DatasetError(f"frame {p} is a broken symbolic link (to {os.readlink(p)})")
        else:
            raise DatasetError(_not_a_file(p))
    return sorted(frames, key=lambda p: natural_key(p.name))


def _not_a_file(p: pathlib.Path) -> str:
    """The message for a frame name on a fifo, socket or device (left out, it would leave a hole)."""
    return f"{p} is not a regular file (a fifo, socket or device with a frame's name): move it out"


def has_frames(folder: pathlib.Path) -> bool:
    """Whether a folder holds a frame file (used by detect(): an unreadable folder raises its OSError,
    which auto-detection reports when no layout matches)."""
    folder = pathlib.Path(folder)
    return folder.is_dir() and any(_is_image_name(p.name) for p in folder.iterdir())


# --------------------------------------------------------------------------- frame numbers

def frame_number(path: str | os.PathLike[str]) -> int | None:
    """The last integer in a frame's file stem ('img000303' -> 303), or None."""
    found = _DIGITS.findall(pathlib.PurePath(path).stem)
    return int(found[-1]) if found else None


def _renumbered(path: pathlib.Path, number: int) -> str:
    """`path`'s file name with its frame number replaced by `number`, same zero padding ('0004.jpg', 5 -> '0005.jpg')."""
    stem = path.stem
    spans = list(_DIGITS.finditer(stem))
    if not spans:
        return str(number)
    m = spans[-1]
    return stem[:m.start()] + str(number).zfill(len(m.group())) + stem[m.end():] + path.suffix


def _shown(path: pathlib.Path, names: str) -> str:
    return str(path) if names == "path" else path.name


def check_frame_numbers(frames: Iterable[str | os.PathLike[str]], source: str, *,
                        pairs_with: str = "ground-truth row") -> None:
    """Refuse frames that would pair with the wrong ground-truth rows (or, for `track`, the wrong box
    lines): when they carry numbers (`frame_number`), the numbers must rise by one step (1, or a
    constant stride of a subsampled copy), with no frame missing, none twice ('0003.jpg' and
    '0003.png') and no unnumbered image among them. Frames without numbers pair by name order,
    unchecked. DatasetError naming `source` and the frame. The one numbering check of the loaders,
    `track`'s folders and globs (`list_sequence_frames`, `list_glob_frames`)."""
    frames = [pathlib.Path(p) for p in frames]
    numbers = [frame_number(p) for p in frames]
    known = [n is not None for n in numbers]
    if not any(known) or len(frames) < 2:
        return
    names = "path" if len({p.parent for p in frames}) > 1 else "name"
    if not all(known):
        stray = frames[known.index(False)]
        raise DatasetError(f"{source}: {stray.name} has no frame number among numbered frames (a stray image? "
                           f"it would pair with a {pairs_with}; "
                           f"move it out of {stray.parent})")
    numbered = [n for n in numbers if n is not None]      # all of them, by now
    steps = [b - a for a, b in zip(numbered, numbered[1:])]
    positive = [d for d in steps if d > 0]
    stride = min(positive) if positive else 1
    for i, d in enumerate(steps):
        a, b = frames[i], frames[i + 1]
        if d == 0:
            raise DatasetError(f"{source}: two files for frame {numbered[i]} ({_shown(a, names)}, {_shown(b, names)})")
        if d < 0:
            raise DatasetError(f"{source}: frame numbers go back from {_shown(a, names)} to {_shown(b, names)} "
                               f"(two numbering series in one {'folder' if names == 'name' else 'listing'}?)")
        if d != stride:
            missing = _renumbered(a, numbered[i] + stride)
            raise DatasetError(f"{source}: frame {missing} is missing (numbers jump from {_shown(a, names)} to "
                               f"{_shown(b, names)}); the later frames would pair with the wrong {pairs_with}s")


def select_frames(frames: Iterable[str | os.PathLike[str]], start: int, count: int, source: str,
                  end: int | None = None) -> list[pathlib.Path]:
    """`count` frames starting at frame number `start` (1-based, as in the toolkits' tables).

    Frames are matched by the number in their file name when every file has one, else by position.
    When `end` is given the range [start, end] must hold exactly `count` frames. The frames chosen
    must start at frame `start` and follow each other without a gap (`check_frame_numbers`).
    """
    frames = [pathlib.Path(p) for p in frames]
    numbers = [frame_number(p) for p in frames]
    by_number = bool(frames) and all(n is not None for n in numbers)
    if by_number:
        chosen = [p for p, n in zip(frames, numbers) if n is not None and n >= start and (end is None or n <= end)]
    else:
        chosen = frames[start - 1:] if end is None else frames[start - 1:end]
    if by_number and chosen and frame_number(chosen[0]) != start:
        raise DatasetError(f"{source}: frame {_renumbered(chosen[0], start)} (the sequence's first, frame {start}) "
                           f"is missing")
    if end is not None and len(chosen) != count:
        raise DatasetError(
            f"{source}: frames {start}..{end} give {len(chosen)} images but the ground truth has "
            f"{count} boxes")
    if len(chosen) < count:
        raise DatasetError(
            f"{source}: fewer frames than boxes ({len(chosen)} images from frame {start} on, "
            f"{count} boxes)")
    chosen = chosen[:count]
    check_frame_numbers(chosen, source)
    return chosen


# --------------------------------------------------------------------------- whole sequences (track, TraX)

def list_sequence_frames(folder: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Every frame of a folder that is ONE sequence, in order, checked as a whole: `list_frames`, then
    `check_frame_numbers` over all of them (no frame missing or twice, no stray unnumbered image), so
    that box line i is frame i. What `track FOLDER` and any caller with a frame folder but no ground
    truth use (the TraX server too: call this, never a glob or sorted() of its own). DatasetError naming
    the folder and the frame."""
    frames = list_frames(folder)
    check_frame_numbers(frames, f"frame folder {folder}", pairs_with="box line")
    return frames


def _glob_prefix(pattern: str) -> str:
    """The part of a glob before its first folder with a wildcard ('x/*/*.jpg' -> 'x')."""
    parts = re.split(r"[\\/]", pattern)
    fixed = []
    for part in parts[:-1]:
        if any(ch in part for ch in "*?["):
            break
        fixed.append(part)
    return os.sep.join(fixed)


def list_glob_frames(pattern: str) -> list[pathlib.Path]:
    """The frames a glob names, as ONE sequence, in one rule for any glob: the image files it matches
    (`IMAGE_SUFFIXES`, hidden files left out) in natural order of their WHOLE path, then the same
    numbering check as a folder (`check_frame_numbers`). A glob inside one folder orders as that
    folder does; one that spans folders ('x/*/*.jpg') concatenates them in folder order, which is
    taken only when the frame numbers still form one series (partA/0001-0100, partB/0101-0200).
    When the same frame number is in several folders (partA/0001 and partB/0001) the order meant
    (folder by folder, or interleaved) cannot be told: refused, naming two of the files. A match
    that is a folder with a frame's name is refused too. A folder part that exists as written is
    taken literally ('/data/seq[1]/*.jpg' looks in the folder 'seq[1]'). [] when nothing matches."""
    paths = glob.glob(pattern)
    folder, name = os.path.split(pattern)
    if not paths and folder and os.path.isdir(folder):
        paths = glob.glob(os.path.join(glob.escape(folder), name))
    frames = []
    for p in map(pathlib.Path, paths):
        if not _is_image_name(p.name):
            continue
        if p.is_file():
            frames.append(p)
        elif p.is_dir():
            raise DatasetError(f"{p} matches {pattern!r} but is a folder, not a frame file")
        elif p.is_symlink() and not p.exists():
            raise DatasetError(f"frame {p} is a broken symbolic link (to {os.readlink(p)})")
        else:
            raise DatasetError(_not_a_file(p))
    frames.sort(key=lambda p: natural_key(str(p)))
    if len({p.parent for p in frames}) > 1:
        seen: dict[int, pathlib.Path] = {}
        for p in frames:
            n = frame_number(p)
            if n is not None and n in seen and seen[n].parent != p.parent:
                raise DatasetError(f"{pattern!r} matches frame {n} in two folders ({seen[n]}, {p}): whether the "
                                   f"folders follow each other or interleave cannot be told; track one folder, or "
                                   f"renumber the frames into one series")
            if n is not None:
                seen.setdefault(n, p)
    where = _glob_prefix(pattern) or "."
    check_frame_numbers(frames, f"{pattern!r} (under {where})", pairs_with="box line")
    return frames
