"""`got10k`: GOT-10k (Huang, Zhao and Huang, "GOT-10k: A Large High-Diversity Benchmark for Generic
Object Tracking in the Wild", TPAMI 2021).

    <split>/list.txt                    sequence names, one per line (their order is kept)
    <split>/<seq>/00000001.jpg ...      frames, in the sequence folder itself
    <split>/<seq>/groundtruth.txt       x,y,w,h per frame, comma separated; the test split: the first box only
    <split>/<seq>/absence.label         train/val: one 0/1 per frame, 1 = the target is absent
    <split>/<seq>/cover.label           train/val: one visible-ratio bin 0..8 per frame, 0 = fully covered
    <split>/<seq>/meta_info.ini, cut_by_image.label   not used

ROOT is a split folder (train/, val/, test/) or the dataset folder holding them (every split found
is listed; the names GOT-10k_Train_000001, GOT-10k_Val_000001, GOT-10k_Test_000001 never collide).

Frames marked absent (absence 1) or fully covered (cover 0) become NaN ground-truth rows, so the
metrics leave them out: got10k's own evaluation (ExperimentGOT10k.report) scores only the frames
with cover > 0. Two differences remain, documented in docs/evaluation.md: got10k also leaves out
frame 0 (the initial box), and it pools the IoUs of all frames of all sequences (see
metrics.pooled_scores). The test split publishes the first box only: its sequences (a split folder
named test/, or GOT-10k_Test_* names) load with that box and NaN rows after it; a one-row ground
truth in train or val is an error (a file cut short) (`_benchmarks.withheld_ground_truth`), eval runs on them, and `jaxstaple
export --to got10k` writes what the server takes.

Convention: 0-based (got10k's Python toolkit reads boxes and PIL images with no offset).
Auto-detection: a tree of sequence folders that hold frames and groundtruth.txt (which alone is
also VOT's layout) is GOT-10k when a sequence folder holds absence.label or cover.label, or the
folders are named GOT-10k_<Split>_<number>; `got10k` supersedes `vot` there.
"""
from __future__ import annotations

import pathlib
import re

from ..io.listing import has_frames, list_frames
from ._benchmarks import hide_flagged_frames, pair_frames
from ._io import read_boxes_xywh, read_text
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, check_sequence_name, from_dataset_convention

GROUNDTRUTH = "groundtruth.txt"
LIST = "list.txt"
SPLITS = ("train", "val", "test")
LABELS = ("absence.label", "cover.label")
_NAME = re.compile(r"^GOT-10k_(Train|Val|Test)_\d+$", re.IGNORECASE)


def _is_sequence(folder: pathlib.Path) -> bool:
    return folder.is_dir() and (folder / GROUNDTRUTH).is_file() and has_frames(folder)


def _is_split(folder: pathlib.Path) -> bool:
    """A folder of GOT-10k sequences: one holds a GOT-10k label file, or they carry GOT-10k names."""
    if not folder.is_dir():
        return False
    seqs = [d for d in folder.iterdir() if _is_sequence(d)]
    if not seqs:
        return False
    if any((d / label).is_file() for d in seqs for label in LABELS):
        return True
    return all(_NAME.match(d.name) for d in seqs)


def split_folders(root: pathlib.Path) -> list[pathlib.Path]:
    """The split folders of ROOT: ROOT itself when it is one, else its train/, val/, test/ that are."""
    root = pathlib.Path(root)
    if _is_split(root):
        return [root]
    return [root / s for s in SPLITS if _is_split(root / s)]


def is_test_split(folder: pathlib.Path) -> bool:
    """Whether a sequence folder is in GOT-10k's test split (which publishes the first box only): its
    split folder is named test, or the sequence is named GOT-10k_Test_<number>."""
    m = _NAME.match(folder.name)
    return folder.parent.name.lower() == "test" or bool(m and m.group(1).lower() == "test")


class GOT10kFormat(DatasetFormat):
    name = "got10k"
    dataset = "GOT-10k"
    supersedes = ("vot",)

    def detect(self, root: pathlib.Path) -> bool:
        return bool(split_folders(root))

    def _names(self, split: pathlib.Path) -> list[str]:
        listing = split / LIST
        found = sorted((d.name for d in split.iterdir() if _is_sequence(d)), key=str.lower)
        if not listing.is_file():
            return found
        lines = read_text(listing).splitlines()
        names = [check_sequence_name(line.strip(), f"{listing}: line {number}")
                 for number, line in enumerate(lines, start=1) if line.strip()]
        # a listed name without its folder is kept: it then fails to load, by name
        return list(dict.fromkeys(names)) + [n for n in found if n not in names]

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        splits = split_folders(root)
        if not splits:
            raise DatasetError(f"no GOT-10k layout under {root} (expected <seq>/{GROUNDTRUTH} with frames "
                               f"and absence.label/cover.label, in ROOT or ROOT/train|val|test)")
        names: list[str] = []
        owner: dict[str, pathlib.Path] = {}
        for split in splits:
            for n in self._names(split):
                if n in owner:
                    raise DatasetError(f"sequence {n!r} is in both {owner[n]} and {split}")
                owner[n] = split
                names.append(n)
        return names

    def _folder(self, root: pathlib.Path, name: str) -> pathlib.Path:
        for split in split_folders(root):
            if (split / name).is_dir():
                return split / name
        splits = split_folders(root)
        return (splits[0] if splits else pathlib.Path(root)) / name

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        folder = self._folder(root, name)
        if not folder.is_dir():
            raise DatasetError(f"missing sequence folder {folder} (listed in {folder.parent / LIST})")
        gt_path = folder / GROUNDTRUTH
        boxes = read_boxes_xywh(gt_path)
        frames, boxes = pair_frames(list_frames(folder), boxes, gt_path, folder, test_split=is_test_split(folder),
                                    rule="GOT-10k's test/ split, GOT-10k_Test_* sequences")
        boxes = hide_flagged_frames(boxes, folder, LABELS)
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in frames), from_dataset_convention(boxes, one_based),
                        (), one_based, self.dataset)


register_format(GOT10kFormat())
