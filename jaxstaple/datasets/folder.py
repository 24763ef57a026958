"""`folder`: one folder per sequence, as in ../shared/data/sequences.

    <root>/<seq>/img/*.jpg            frames; line i of groundtruth.txt belongs to the i-th sorted file
    <root>/<seq>/groundtruth.txt      one x,y,w,h row per frame (8-value polygons accepted -> min/max box)
    <root>/<seq>/meta.json            optional: {"dataset": ..., "official_attributes": ..., "derived": {...}}

Convention: meta.json's "dataset" decides, by the one table the loaders use too
(`sequence.BOX_CONVENTIONS`): OTB* (and TB-100 / TB-50), UAV* (UAV123, UAV123_10fps, UAV20L, UAVDT, ...), DTB*, LaSOT*
and VisDrone* mean 1-based MATLAB pixels (x, y minus 1 on the way in), so a folder tree and the
dataset's own loader read the same files alike; VOT, GOT-10k, TrackingNet and any label the table
does not know mean 0-based (the shared data's VOT boxes are min/max of the polygon, no offset).
Without meta.json (or without a "dataset" entry) the boxes are taken as they are (0-based) and the
dataset label is 'unknown'; pass one_based=True to load_dataset to say otherwise.

Attributes: meta.json's "official_attributes" (codes before any parenthesis, comma separated) when
given, otherwise "derived"."derived_tags" (explanations in parentheses dropped: 'FOC/OV').

meta.json's schema (`read_meta`): an object; "dataset" a string or null; "official_attributes" a
string, a list of strings or null; "derived" an object or null, its "derived_tags" a list of strings
or null. Anything else is an error naming the file and the field; other fields are not read.

Sequences: every folder under ROOT that holds img/, groundtruth.txt or frames of its own; one without
img/ fails to load by name (frames directly in <seq>/ beside groundtruth.txt are VOT's and GOT-10k's
layout, not read here: move them into img/). A folder with none of the three is not a sequence.

Frames: line i pairs with the i-th frame file; numbered frames must follow each other without a gap
(`_io.check_frame_numbers`). A frame-range table given to load_dataset (ranges=, `report --ranges`)
places a sequence at frames start..end of its folder instead. More frames than rows keeps the first T;
one row beside several frames is an error (this format has no test split that publishes the first box
alone: a ground truth cut short), unless a range entry places the sequence at that one frame.
"""
from __future__ import annotations

import pathlib
from collections.abc import Callable
from typing import Any

from ..io.listing import has_frames, list_frames
from ._io import attribute_list, pair_in_order, range_entry, read_boxes_xywh, read_json, split_attribute_codes
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, dataset_is_one_based, from_dataset_convention  # noqa: F401 (dataset_is_one_based: its old home)

GROUNDTRUTH = "groundtruth.txt"
META = "meta.json"


def _json_kind(value: object) -> str:
    """What a JSON value is, for an error message: 'a number (7)', "a string ('FM')", 'an object'."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    if isinstance(value, str):
        return f"a string ({value[:30]!r})"
    if isinstance(value, list):
        return "a list"
    return "an object" if isinstance(value, dict) else type(value).__name__


def _strings(value: object) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def read_meta(path: pathlib.Path) -> dict[str, Any]:
    """A sequence's meta.json, its fields checked (module docstring); DatasetError naming the file and field."""
    meta = read_json(path, "meta.json")     # a field given twice is refused there (never the last one silently)
    if not isinstance(meta, dict):
        raise DatasetError(f"{path}: expected a JSON object, got {_json_kind(meta)}")
    checks: dict[str, tuple[Callable[[object], bool], str]] = {
        "dataset": (lambda v: isinstance(v, str), "a string (the dataset's name, e.g. \"OTB100\")"),
        "official_attributes": (lambda v: isinstance(v, str) or _strings(v), "a string (\"SV, FM\") or a list of strings"),
        "derived": (lambda v: isinstance(v, dict), "an object")}
    for field, (ok, expected) in checks.items():
        value = meta.get(field)
        if value is not None and not ok(value):
            raise DatasetError(f"{path}: field {field!r} must be {expected} or null, got {_json_kind(value)}")
    tags = (meta.get("derived") or {}).get("derived_tags")
    if tags is not None and not _strings(tags):
        raise DatasetError(f"{path}: field 'derived.derived_tags' must be a list of strings (e.g. [\"FM\"]) or null, "
                           f"got {_json_kind(tags)}")
    return meta


def _meta_attributes(meta: dict[str, Any]) -> tuple[str, ...]:
    official = meta.get("official_attributes")
    if isinstance(official, str) and official.strip():       # as an attribute file's list: 'SV; FM' is two
        return tuple(dict.fromkeys(split_attribute_codes(official, "meta.json official_attributes")))
    if isinstance(official, (list, tuple)):
        return attribute_list(official, "meta.json official_attributes")
    derived = meta.get("derived") or {}
    return attribute_list(derived.get("derived_tags") or (), "meta.json derived_tags")


def _loose_frames(folder: pathlib.Path) -> int:
    """How many frame files lie directly in `folder` (0 when it cannot be read: its own error says more)."""
    try:
        return len(list_frames(folder))
    except DatasetError:
        return 0


def _sequence_like(folder: pathlib.Path) -> bool:
    """Whether a folder under ROOT is meant as a sequence: it holds img/, groundtruth.txt or frames (an
    unreadable one counts, so that its error is reported by name)."""
    try:
        return (folder / "img").is_dir() or (folder / GROUNDTRUTH).is_file() or has_frames(folder)
    except OSError:
        return True


class FolderFormat(DatasetFormat):
    name = "folder"
    dataset = "unknown"
    takes_ranges = True

    def detect(self, root: pathlib.Path) -> bool:
        subdirs = [d for d in root.iterdir() if d.is_dir()]
        return any((d / GROUNDTRUTH).is_file() and (d / "img").is_dir() for d in subdirs) and not any(
            (d / "img").is_dir() and list(d.glob("groundtruth_rect*.txt")) for d in subdirs)

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        # every folder with img/, groundtruth.txt or frames of its own is a sequence; one that lacks
        # groundtruth.txt or img/ then fails to load, by name. A folder with none of them is not one.
        return sorted((d.name for d in root.iterdir() if d.is_dir() and _sequence_like(d)), key=str.lower)

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        folder = root / name
        if not (folder / "img").is_dir():
            # frames beside groundtruth.txt are VOT's and GOT-10k's layout, not this one (module docstring)
            loose = _loose_frames(folder)
            raise DatasetError(
                f"{folder}: {loose} frames directly in the sequence folder, but the folder format reads "
                f"frames from {folder / 'img'}/ (<seq>/img/*, <seq>/{GROUNDTRUTH}): move them into img/"
                if loose else f"missing frame folder {folder / 'img'} (the folder format reads <seq>/img/* "
                              f"beside <seq>/{GROUNDTRUTH})")
        meta_path = folder / META
        meta = read_meta(meta_path) if meta_path.is_file() else {}
        # 'VOT (bag; GT likely VOT2016+ re-annotation)' -> 'VOT': the label is a short dataset name
        label = str(meta.get("dataset") or "unknown").split("(", 1)[0].strip() or "unknown"
        one_based = dataset_is_one_based(label) if "dataset" in meta else False
        if options.one_based is not None:
            one_based = bool(options.one_based)
        gt_path = folder / GROUNDTRUTH
        boxes = read_boxes_xywh(gt_path, allow_polygons=True)
        frames = list_frames(folder / "img")
        chosen = pair_in_order(frames, len(boxes), gt_path, folder / "img", range_entry(options.ranges, name, label),
                               fewer=f"{gt_path}: fewer frames than boxes ({len(frames)} images in "
                                     f"{folder / 'img'}, {len(boxes)} boxes)", layout="the folder format")
        return Sequence(
            name=name,
            frame_paths=tuple(str(p) for p in chosen),
            gt_xywh=from_dataset_convention(boxes, one_based),
            attributes=_meta_attributes(meta),
            one_based=one_based,
            dataset=label,
        )


register_format(FolderFormat())
