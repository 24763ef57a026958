"""`vot`: VOT short-term sequences (VOT2013-VOT2019 layouts).

    <root>/list.txt                          optional: sequence names, one per line (their order is kept)
    <root>/<seq>/groundtruth.txt             per frame: x1,y1,x2,y2,x3,y3,x4,y4 (a polygon) or x,y,w,h
    <root>/<seq>/color/00000001.jpg ...      frames (VOT2017+); or <root>/<seq>/00000001.jpg (VOT2013-16)
    <root>/<seq>/*.tag, *.label              optional per-frame 0/1 tags (camera_motion, occlusion, ...)

A name in list.txt without its folder is a Failure naming it (as GOT-10k's list.txt).
A polygon becomes its axis-aligned min/max box (x_min, y_min, x_max - x_min, y_max - y_min), no
offset: VOT coordinates are taken as 0-based. A sequence-level attribute is every tag file with at
least one frame tagged 1 (its file stem: camera_motion, illum_change, motion_change, occlusion,
size_change). A tag file holds one 0 or 1 per frame (`_io.read_frame_labels`: another value, or
another count than the ground truth's, is an error; an empty file tags no frame). VOT2020+ mask
annotations (rows starting with 'm') are not supported (a Failure).
"""
from __future__ import annotations

import pathlib

from ..io.listing import has_frames, list_frames
from ._io import (
    FRAME_LABELS,
    check_attribute_code,
    normalise_attribute,
    pair_in_order,
    range_entry,
    read_boxes_xywh,
    read_frame_labels,
    read_text,
)
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, check_sequence_name, from_dataset_convention

GROUNDTRUTH = "groundtruth.txt"


def _frame_dir(folder: pathlib.Path) -> pathlib.Path:
    for d in (folder / "color", folder):
        if has_frames(d):
            return d
    raise DatasetError(f"missing frames: no images in {folder / 'color'} or {folder}")


def _has_vot_frames(folder: pathlib.Path) -> bool:
    return not (folder / "img").is_dir() and (has_frames(folder / "color") or has_frames(folder))


def _is_sequence(folder: pathlib.Path) -> bool:
    return (folder / GROUNDTRUTH).is_file() and _has_vot_frames(folder)


class VOTFormat(DatasetFormat):
    name = "vot"
    dataset = "VOT"
    takes_ranges = True

    def detect(self, root: pathlib.Path) -> bool:
        subdirs = [d for d in root.iterdir() if d.is_dir()]
        return any(_is_sequence(d) for d in subdirs)

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        listing = root / "list.txt"
        if listing.is_file():
            lines = read_text(listing).splitlines()
            names = [check_sequence_name(line.strip(), f"{listing}: line {number}")
                     for number, line in enumerate(lines, start=1) if line.strip()]
            # a listed name without its folder is kept: it then fails to load, by name (as GOT-10k's)
            return list(dict.fromkeys(names)) + sorted(
                d.name for d in root.iterdir() if d.is_dir() and d.name not in names and _has_vot_frames(d))
        # a folder of frames without groundtruth.txt is listed too, and then fails to load by name
        return sorted((d.name for d in root.iterdir() if d.is_dir() and _has_vot_frames(d)), key=str.lower)

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        folder = root / name
        if not folder.is_dir():
            raise DatasetError(f"missing sequence folder {folder} (listed in {root / 'list.txt'})")
        gt_path = folder / GROUNDTRUTH
        if gt_path.is_file():
            head = read_text(gt_path).lstrip()[:1]
            if head in ("m", "M"):
                raise DatasetError(f"{gt_path}: VOT mask annotations (rows starting with 'm') are not supported")
        boxes = read_boxes_xywh(gt_path, allow_polygons=True)
        frame_dir = _frame_dir(folder)
        frames = pair_in_order(list_frames(frame_dir), len(boxes), gt_path, frame_dir,
                               range_entry(options.ranges, name, self.dataset),
                               fewer=f"{gt_path}: fewer frames than boxes ({len(list_frames(frame_dir))} images, "
                                     f"{len(boxes)} boxes)", layout="the vot format")
        attributes = []
        tags = [t for t in list(folder.glob("*.tag")) + list(folder.glob("*.label")) if not t.name.startswith(".")]
        for tag in sorted(tags):        # hidden files (macOS's ._occlusion.tag) are no tags
            # one 0/1 per frame (the toolkit pads a short file with 0: a cut file is refused here instead)
            if read_frame_labels(tag, len(boxes), FRAME_LABELS[".tag"], empty_means=0).any():
                # the one check every code passes (a tag 'SV=1.tag' is no code); .tag beside .label: one attribute
                attributes.append(check_attribute_code(normalise_attribute(tag.stem), str(tag)))
        attributes = list(dict.fromkeys(attributes))
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in frames),
                        from_dataset_convention(boxes, one_based), tuple(attributes), one_based, self.dataset)


register_format(VOTFormat())
