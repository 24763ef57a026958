"""Helpers shared by the large-benchmark loaders (GOT-10k, LaSOT, TrackingNet, VisDrone-SOT):
per-frame 0/1 flag files, test splits that publish only the first box, and frame/box pairing.

Test splits (GOT-10k test, TrackingNet TEST, VisDrone test-challenge) publish the first box only.
Such a sequence loads with `gt_xywh[0]` = that box and NaN rows for every later frame: the tracker
is initialised as usual, `jaxstaple eval` runs and writes result files, and the metrics leave the
NaN frames out, so a local score would count frame 0 alone. `withheld_ground_truth(seq)` tells such
a sequence apart; its scores come from the benchmark's server (`jaxstaple export`, docs/evaluation.md).
"""
from __future__ import annotations

import pathlib

import numpy as np

from ._io import check_frame_numbers, read_rows
from .sequence import DatasetError, Sequence

__all__ = ["read_flags", "pad_first_box", "pair_frames", "withheld_ground_truth", "mask_frames", "hide_flagged_frames"]


def read_flags(path: pathlib.Path, count: int) -> np.ndarray:
    """bool[count] from a per-frame 0/1 file: one value per line (GOT-10k's absence.label) or one
    comma-separated line (LaSOT's full_occlusion.txt); any value > 0 is True. DatasetError naming
    the file when it does not hold exactly `count` values."""
    path = pathlib.Path(path)
    rows = read_rows(path) if path.stat().st_size else []
    values = np.array([v for row in rows for v in row], dtype=np.float64)
    if values.size != count:
        raise DatasetError(f"{path}: {values.size} per-frame values, expected {count} (one per frame)")
    if np.isnan(values).any():
        raise DatasetError(f"{path}: NaN in a per-frame 0/1 file (value {1 + int(np.argmax(np.isnan(values)))})")
    return values > 0


def mask_frames(boxes: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    """`boxes` with NaN rows where `hidden` is True (frame 0, the initial box, is never hidden)."""
    out = np.array(boxes, dtype=np.float64, copy=True)
    hidden = np.asarray(hidden, dtype=bool).copy()
    hidden[0] = False
    out[hidden] = np.nan
    return out


def hide_flagged_frames(boxes: np.ndarray, folder: pathlib.Path, flag_files: dict[str, bool]) -> np.ndarray:
    """`boxes` [T, 4] with NaN rows for the frames that any present per-frame flag file hides.
    flag_files: file name in `folder` -> True when a value > 0 hides the frame (LaSOT's full_occlusion.txt,
    GOT-10k's absence.label), False when a value of 0 hides it (GOT-10k's cover.label). Absent files are
    skipped; a file with the wrong count is a DatasetError naming it."""
    hidden = np.zeros(len(boxes), dtype=bool)
    for name, positive_hides in flag_files.items():
        path = pathlib.Path(folder) / name
        if path.is_file():
            flags = read_flags(path, len(boxes))
            hidden |= flags if positive_hides else ~flags
    return mask_frames(boxes, hidden) if hidden.any() else boxes


def pad_first_box(boxes: np.ndarray, num_frames: int) -> np.ndarray:
    """A test split's one-box ground truth as [num_frames, 4]: the box, then NaN rows."""
    if boxes.shape[0] != 1 or num_frames <= 1:
        return boxes
    out = np.full((num_frames, 4), np.nan)
    out[0] = boxes[0]
    return out


def pair_frames(frames: list[pathlib.Path], boxes: np.ndarray, gt_path: pathlib.Path,
                frame_dir: pathlib.Path, *, first_box_only_ok: bool = True) -> tuple[list[pathlib.Path], np.ndarray]:
    """(frames, boxes) of equal length T. One box for many frames (a test split) becomes the box plus
    NaN rows; more frames than boxes keeps the first T frames; fewer frames, or a gap in the numbers of
    those T frames (`_io.check_frame_numbers`), is a DatasetError."""
    if not frames:
        raise DatasetError(f"missing frames: no images in {frame_dir}")
    if first_box_only_ok and boxes.shape[0] == 1:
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
