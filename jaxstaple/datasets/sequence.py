"""The `Sequence` record, load `Failure`s and the box-convention conversions.

Boxes inside jaxstaple are `box_xywh` = (x, y, w, h) in 0-based continuous pixel coordinates
(pixel column i spans [i, i+1), docs/conventions.md). OTB, UAV123 (incl. UAV123@10fps, UAV20L),
UAVDT, DTB70, LaSOT and VisDrone publish 1-based MATLAB boxes (the top-left pixel is (1, 1);
`BOX_CONVENTIONS`, the one table of loaders and meta.json): their loaders subtract 1 from x and y on
the way in, and `to_dataset_convention` adds it back on the way out, so result
files are written in the dataset's own convention and can be scored by the official toolkits.
"""
from __future__ import annotations

import dataclasses
import re

import numpy as np
from numpy.typing import ArrayLike

from ..io.errors import DatasetError, UserError, is_utf8_text, shown_name  # noqa: F401 (DatasetError: the datasets' error, defined with the others)

__all__ = [
    "Sequence",
    "Failure",
    "DatasetError",
    "to_dataset_convention",
    "from_dataset_convention",
    "check_sequence_name",
    "BOX_CONVENTIONS",
    "benchmark_of",
    "label_key",
    "dataset_is_one_based",
    "known_convention",
]


def is_path_component(text: str) -> bool:
    """Whether `text` names one entry of a folder: not empty, '.' or '..', no '/', '\\' or NUL
    (so a file named after it stays in that folder). Shared by the dataset loaders and result paths."""
    return bool(text) and text not in (".", "..") and not any(c in text for c in "/\\\0")


def check_sequence_name(name: object, where: str) -> str:
    """`name` when it is a plain single path component (result files are named after it), else
    DatasetError naming `where` (e.g. 'list.txt: line 3'): no '/', '\\', NUL or control characters,
    not empty, '.', '..' or absolute, so that OUT/<tracker>/<name>.txt stays inside OUT."""
    text = str(name)
    # stricter than a path component: no control characters, no spaces at either end
    bad = not is_path_component(text.strip()) or any(ord(c) < 32 for c in text) or text != text.strip()
    if bad:
        raise DatasetError(f"{where}: {text!r} is not a usable sequence name (a plain folder name is "
                           f"needed: no path separators, '..', control characters, leading or trailing spaces)")
    if not is_utf8_text(text):      # results, report.json and the exports' JSON hold it as text
        raise DatasetError(f"{where}: '{shown_name(text)}' is not a usable sequence name: it is not UTF-8 text; "
                           f"rename the folder")
    return text


@dataclasses.dataclass(frozen=True, eq=False)
class Sequence:
    """One tracking sequence, ground truth already in the library's 0-based convention.

    Fields:
      name: sequence name; result files are named after it (`<name>.txt`).
      frame_paths: tuple of T image paths; frame t belongs to `gt_xywh[t]`.
      gt_xywh: float64[T, 4] (x, y, w, h), 0-based continuous pixels; a NaN row marks a frame
        whose target is fully occluded or out of view (left out by the metrics). Read-only.
      attributes: sequence-level attribute codes (e.g. 'SV', 'FM'), possibly empty.
      one_based: True when the dataset's own files use 1-based MATLAB pixels.
      dataset: label of the dataset the sequence comes from (e.g. 'UAV123', 'OTB100', 'VOT').
    """

    name: str
    frame_paths: tuple[str, ...]
    gt_xywh: np.ndarray
    attributes: tuple[str, ...] = ()
    one_based: bool = False
    dataset: str = ""

    def __post_init__(self) -> None:
        gt = np.array(self.gt_xywh, dtype=np.float64, copy=True)
        if gt.ndim != 2 or gt.shape[1] != 4:
            raise ValueError(f"sequence {self.name}: gt_xywh must be [T, 4], got shape {gt.shape}")
        if gt.shape[0] != len(self.frame_paths):
            raise ValueError(
                f"sequence {self.name}: {len(self.frame_paths)} frames but {gt.shape[0]} boxes")
        gt.setflags(write=False)
        object.__setattr__(self, "gt_xywh", gt)
        object.__setattr__(self, "frame_paths", tuple(str(p) for p in self.frame_paths))
        object.__setattr__(self, "attributes", tuple(self.attributes))

    @property
    def num_frames(self) -> int:
        """T, the number of frames (= number of ground-truth rows)."""
        return len(self.frame_paths)

    @property
    def init_box_xywh(self) -> np.ndarray:
        """float64[4], the 0-based box of frame 0 (the tracker's initial box)."""
        return self.gt_xywh[0].copy()

    def to_dataset_convention(self, box_xywh: ArrayLike) -> np.ndarray:
        """0-based boxes [..., 4] -> this dataset's own convention (adds 1 to x, y when 1-based)."""
        return to_dataset_convention(box_xywh, self.one_based)

    def from_dataset_convention(self, box_xywh: ArrayLike) -> np.ndarray:
        """Boxes [..., 4] in this dataset's own convention -> 0-based."""
        return from_dataset_convention(box_xywh, self.one_based)


@dataclasses.dataclass(frozen=True)
class Failure:
    """A sequence (or a whole dataset) that could not be loaded, with a one-line reason."""

    name: str
    message: str

    def __str__(self) -> str:
        return f"{self.name}: {self.message}"


# The one table from a dataset label to its benchmark and box convention (True: 1-based MATLAB pixels,
# x and y minus 1 on the way in), read by every loader (`DatasetFormat.one_based`), by a folder tree's
# meta.json, and by the scoring rules and exports that depend on the benchmark (`benchmark_of`) alike. A
# label matches an entry when, lower-cased and without anything but letters and digits (`label_key`), it
# starts with the entry's key ('UAV123_10fps' -> 'uav12310fps' -> uav; 'GOT-10k', 'GOT10k' and 'got-10k'
# -> got10k; 'LaSOT_ext' -> lasot; 'TB-100' -> tb100: OTB-2015's name in Wu et al. TPAMI 2015).
BOX_CONVENTIONS: tuple[tuple[str, bool, str, str], ...] = (
    ("otb", True, "OTB", "OTB100 / OTB2015 / OTB2013 / OTB50 (the OTB MATLAB toolkit)"),
    ("tb100", True, "OTB", "TB-100 (OTB-2015 as Wu et al. TPAMI 2015 name it)"),
    ("tb50", True, "OTB", "TB-50 (its 50-sequence half)"),
    ("uav", True, "UAV", "UAV123, UAV123_10fps, UAV20L, UAVDT, UAVTrack112, UAVDark135 (MATLAB toolkits)"),
    ("dtb", True, "DTB70", "DTB70 (the OTB-derived MATLAB toolkit)"),
    ("lasot", True, "LaSOT", "LaSOT, LaSOT_ext (the OTB-derived MATLAB toolkit)"),
    ("visdrone", True, "VisDrone", "VisDrone-SOT (the OTB-derived MATLAB toolkit)"),
    ("vot", False, "VOT", "VOT (the VOT toolkit and TraX: 0-based)"),
    ("got10k", False, "GOT-10k", "GOT-10k (got10k's Python toolkit, no offset)"),
    ("trackingnet", False, "TrackingNet", "TrackingNet (its Python toolkit, no offset)"),
)


def label_key(label: object) -> str:
    """A dataset label lower-cased, without anything but letters and digits ('GOT-10k' -> 'got10k')."""
    return re.sub(r"[^a-z0-9]", "", str(label).lower())


def _entry(label: object) -> tuple[str, bool, str, str] | None:
    key = label_key(label)
    return next((entry for entry in BOX_CONVENTIONS if key.startswith(entry[0])), None)


def known_convention(label: object) -> bool | None:
    """The box convention `BOX_CONVENTIONS` gives a dataset label (True: 1-based), None for a label it
    does not know."""
    entry = _entry(label)
    return None if entry is None else entry[1]


def benchmark_of(label: object) -> str | None:
    """The benchmark a dataset label names ('OTB', 'UAV', 'DTB70', 'LaSOT', 'VisDrone', 'VOT', 'GOT-10k',
    'TrackingNet'; `BOX_CONVENTIONS`), None for a label the table does not know. Every rule that depends
    on the benchmark (GOT-10k's first frame, LaSOT's absent frames under pysot, an export's layout) asks
    this, so a label is read the same way for its boxes and for its scores."""
    entry = _entry(label)
    return None if entry is None else entry[2]


def dataset_is_one_based(label: object) -> bool:
    """Whether a dataset label names a benchmark with 1-based MATLAB boxes (`BOX_CONVENTIONS`); a label
    the table does not know ('unknown', a user's own) is taken as it is: 0-based."""
    return bool(known_convention(label))


def to_dataset_convention(box_xywh: ArrayLike, one_based: bool) -> np.ndarray:
    """0-based (x, y, w, h) boxes [..., 4] -> the dataset's convention: x + 1, y + 1 when one_based.

    NaN rows stay NaN; w and h never change (a box's size does not depend on the origin).
    """
    box = np.array(box_xywh, dtype=np.float64, copy=True)
    if box.shape[-1] != 4:
        raise ValueError(f"boxes must end in 4 values (x, y, w, h), got shape {box.shape}")
    if one_based:
        box[..., :2] += 1.0
    return box


def from_dataset_convention(box_xywh: ArrayLike, one_based: bool) -> np.ndarray:
    """(x, y, w, h) boxes [..., 4] in the dataset's convention -> 0-based: x - 1, y - 1 when one_based."""
    box = np.array(box_xywh, dtype=np.float64, copy=True)
    if box.shape[-1] != 4:
        raise ValueError(f"boxes must end in 4 values (x, y, w, h), got shape {box.shape}")
    if one_based:
        box[..., :2] -= 1.0
    return box
