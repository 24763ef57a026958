"""`uavdt`: the single-object part of UAVDT (Du et al., ECCV 2018).

    <root>/UAV-benchmark-S/<seq>/img000001.jpg ...     frames
    <root>/anno/<seq>_gt.txt                           x,y,w,h per frame (comma separated)
    <root>/anno/att/<seq>_att.txt                      optional attributes (codes or a 0/1 vector)

The annotations may also sit in <root>/UAV-benchmark-SOT_v1.0/anno/ or <root>/UAV-benchmark-S/anno/.
Frames pair with rows in sorted order; the first T frames are used when the folder holds more.

Convention: 1-based like the OTB-derived MATLAB toolkit UAVDT ships (x, y minus 1 on the way in);
pass one_based=False to load_dataset to take the boxes as they are.

A 0/1 attribute vector is read in the order the UAVDT paper lists its SOT attributes
(BC, CR, OR, SO, IV, OB, SV, LO); anno/att/attribute_names.txt (one code per line) overrides it.
"""
from __future__ import annotations

import pathlib

from ..io.listing import has_frames, list_frames
from ._io import attribute_order, check_frame_numbers, read_attribute_file, read_boxes_xywh
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, from_dataset_convention

UAVDT_ATTRIBUTES = ("BC", "CR", "OR", "SO", "IV", "OB", "SV", "LO")
FRAMES_DIR = "UAV-benchmark-S"
GT_SUFFIX = "_gt.txt"


class UAVDTFormat(DatasetFormat):
    name = "uavdt"
    dataset = "UAVDT"

    def _anno_dir(self, root: pathlib.Path) -> pathlib.Path | None:
        for d in (root / "anno", root / "UAV-benchmark-SOT_v1.0" / "anno", root / FRAMES_DIR / "anno",
                  root / "UAV-benchmark-SOT_v1.0"):
            if d.is_dir() and any(d.glob(f"*{GT_SUFFIX}")):
                return d
        return None

    def detect(self, root: pathlib.Path) -> bool:
        return (root / FRAMES_DIR).is_dir() and self._anno_dir(root) is not None

    def _layout(self, root: pathlib.Path) -> pathlib.Path:
        """The annotation folder; DatasetError when `root` is no UAVDT tree."""
        anno = self._anno_dir(root)
        if not (root / FRAMES_DIR).is_dir() or anno is None:
            raise DatasetError(f"no UAVDT layout under {root} (expected {FRAMES_DIR}/ and anno/*{GT_SUFFIX})")
        return anno

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        anno = self._layout(root)
        names = {p.name[:-len(GT_SUFFIX)] for p in anno.glob(f"*{GT_SUFFIX}")}
        # a frame folder without ground truth is listed too, and then fails to load by name
        names |= {d.name for d in (root / FRAMES_DIR).iterdir() if d.is_dir() and d.name != "anno"}
        return sorted(names)

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        anno = self._layout(root)
        gt_path = anno / f"{name}{GT_SUFFIX}"
        boxes = read_boxes_xywh(gt_path)
        frame_dir = root / FRAMES_DIR / name
        if not has_frames(frame_dir) and (frame_dir / "img").is_dir():
            frame_dir = frame_dir / "img"
        frames = list_frames(frame_dir)
        if len(frames) < len(boxes):
            raise DatasetError(f"{gt_path}: fewer frames than boxes ({len(frames)} images in {frame_dir}, "
                               f"{len(boxes)} boxes)")
        check_frame_numbers(frames[:len(boxes)], f"{gt_path} ({frame_dir})")
        attributes: tuple[str, ...] = ()
        for att in (anno / "att" / f"{name}_att.txt", anno / "att" / f"{name}.txt"):
            if att.is_file():
                attributes = read_attribute_file(att, attribute_order(anno / "att", UAVDT_ATTRIBUTES))
                break
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in frames[:len(boxes)]),
                        from_dataset_convention(boxes, one_based), attributes, one_based, self.dataset)


register_format(UAVDTFormat())
