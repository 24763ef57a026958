"""Helpers shared by the large-benchmark loaders (GOT-10k, LaSOT, TrackingNet, VisDrone-SOT):
per-frame 0/1 flag files, test splits that publish only the first box, and frame/box pairing.

Test splits (GOT-10k test, TrackingNet TEST, VisDrone test-challenge) publish the first box only.
Each loader decides by the split's name whether a sequence is in one (`pair_frames(test_split=...)`);
a one-row ground truth anywhere else is an error (a file cut short), never a withheld split. Such a
sequence loads with `gt_xywh[0]` = that box and NaN rows for every later frame: the tracker
is initialised as usual, `jaxstaple eval` runs and writes result files, and the metrics leave the
NaN frames out, so a local score would count frame 0 alone. `withheld_ground_truth(seq)` tells such
a sequence apart; its scores come from the benchmark's server (`jaxstaple export`, docs/evaluation.md).
"""
from __future__ import annotations

import pathlib
import warnings
from collections.abc import Iterable

import numpy as np

from ._io import FLAG, FRAME_LABELS, check_frame_numbers, read_frame_labels
from .sequence import DatasetError, Sequence

__all__ = ["read_flags", "pad_first_box", "pair_frames", "withheld_ground_truth", "mask_frames", "hide_flagged_frames"]


def read_flags(path: pathlib.Path, count: int) -> np.ndarray:
    """bool[count] from a per-frame 0/1 file (`_io.read_frame_labels` with its kind from `_io.FRAME_LABELS`,
    0/1 when the name is not there): True where the value is 1."""
    path = pathlib.Path(path)
    return read_frame_labels(path, count, FRAME_LABELS.get(path.name, FLAG)) == 1


def mask_frames(boxes: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    """`boxes` with NaN rows where `hidden` is True (frame 0, the initial box, is never hidden)."""
    out = np.array(boxes, dtype=np.float64, copy=True)
    hidden = np.asarray(hidden, dtype=bool).copy()
    hidden[0] = False
    out[hidden] = np.nan
    return out


def hide_flagged_frames(boxes: np.ndarray, folder: pathlib.Path, label_files: Iterable[str]) -> np.ndarray:
    """`boxes` [T, 4] with NaN rows for the frames that any present per-frame label file hides.
    label_files: names in `folder` of `_io.FRAME_LABELS` (LaSOT's full_occlusion.txt and GOT-10k's
    absence.label hide a frame valued 1, GOT-10k's cover.label one valued 0); each file is read by its
    kind (values in their domain, one per frame). Absent files are skipped; a bad one is a DatasetError
    naming it."""
    hidden = np.zeros(len(boxes), dtype=bool)
    for name in label_files:
        path = pathlib.Path(folder) / name
        if path.is_file():
            kind = FRAME_LABELS[name]
            flags = read_frame_labels(path, len(boxes), kind) == kind.hides
            if len(flags) and flags[0]:     # never hidden (`mask_frames`), but not without a word
                warnings.warn(f"{path}: the first frame is flagged as hidden, but its box initialises the tracker: "
                              f"it is kept (and scored as every first frame is)", stacklevel=2)
            hidden |= flags
    return mask_frames(boxes, hidden) if hidden.any() else boxes


def pad_first_box(boxes: np.ndarray, num_frames: int) -> np.ndarray:
    """A test split's one-box ground truth as [num_frames, 4]: the box, then NaN rows."""
    if boxes.shape[0] != 1 or num_frames <= 1:
        return boxes
    out = np.full((num_frames, 4), np.nan)
    out[0] = boxes[0]
    return out


def pair_frames(frames: list[pathlib.Path], boxes: np.ndarray, gt_path: pathlib.Path,
                frame_dir: pathlib.Path, *, test_split: bool = False,
                rule: str = "") -> tuple[list[pathlib.Path], np.ndarray]:
    """(frames, boxes) of equal length T. One box for many frames becomes the box plus NaN rows only
    when the sequence is in a real test split (`test_split`, decided by its loader from the split's
    name or layout; `rule` says what one is, for the message): elsewhere a ground truth cut to one row
    is a DatasetError, not a withheld one. More frames than boxes keeps the first T frames; fewer
    frames, or a gap in the numbers of those T frames (`_io.check_frame_numbers`), is a DatasetError."""
    if not frames:
        raise DatasetError(f"missing frames: no images in {frame_dir}")
    if boxes.shape[0] == 1 and len(frames) > 1:
        if not test_split:
            raise DatasetError(f"{gt_path}: one box for {len(frames)} frames, but only a test split publishes "
                               f"the first box alone ({rule or 'this dataset has none'}) and this is not one: "
                               f"a ground truth cut short?")
        boxes = pad_first_box(boxes, len(frames))
    if len(frames) < boxes.shape[0]:
        check_frame_numbers(frames, f"{gt_path} ({frame_dir})")    # a frame missing says more than a count
        raise DatasetError(f"{gt_path}: fewer frames than boxes ({len(frames)} images in {frame_dir}, "
                           f"{boxes.shape[0]} boxes)")
    if np.isnan(boxes[0]).any():
        raise DatasetError(f"{gt_path}: line 1: the first box (the tracker's initial box) is NaN")
    chosen = list(frames[:boxes.shape[0]])
    check_frame_numbers(chosen, f"{gt_path} ({frame_dir})")
    return chosen, boxes


def withheld_ground_truth(seq: Sequence) -> bool:
    """Whether `seq` comes from a test split that publishes only the first box (every row after
    frame 0 NaN, T > 1): score it on the benchmark's server, not locally."""
    gt = np.asarray(seq.gt_xywh)
    return gt.shape[0] > 1 and not np.isnan(gt[0]).any() and bool(np.isnan(gt[1:]).all())
