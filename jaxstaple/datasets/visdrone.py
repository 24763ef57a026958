"""`visdrone`: the single-object part of VisDrone (VisDrone-SOT 2018-2021; Zhu et al., TPAMI 2021).

    <root>/sequences/<seq>/img0000001.jpg ...     frames
    <root>/annotations/<seq>.txt                  x,y,w,h per frame, comma separated
    <root>/attributes/<seq>_attr.txt              optional attributes (codes, or a 0/1 vector)

ROOT is one split folder (VisDrone2019-SOT-train, -val, -test-dev, ...). The test-challenge split
publishes the first box only: in a ROOT named so (*test-challenge*) a sequence loads with that box
and NaN rows after it; a one-row ground truth in another split is an error (a file cut short).
Convention: 1-based, as the OTB-derived MATLAB toolkit VisDrone ships (x, y minus 1 on the way in).
A 0/1 attribute vector is read only with an attributes/attribute_names.txt (one code per line):
no order is assumed.
"""
from __future__ import annotations

import pathlib
import re

from ..io.listing import list_frames
from ._benchmarks import pair_frames
from ._io import attribute_order, read_attribute_file, read_boxes_xywh
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, from_dataset_convention
from .uav123 import _is_flag_vector

FRAMES, ANNO, ATTR = "sequences", "annotations", "attributes"


def is_test_challenge(root: pathlib.Path) -> bool:
    """Whether ROOT is VisDrone's test-challenge split (VisDrone2019-SOT-test-challenge: the first box
    only), told by its folder name as the split ships; train, val and test-dev publish every box."""
    return "testchallenge" in re.sub(r"[^a-z]", "", pathlib.Path(root).resolve().name.lower())


class VisDroneFormat(DatasetFormat):
    name = "visdrone"
    dataset = "VisDrone-SOT"

    def detect(self, root: pathlib.Path) -> bool:
        anno, frames = root / ANNO, root / FRAMES
        return anno.is_dir() and frames.is_dir() and any((frames / p.stem).is_dir() for p in anno.glob("*.txt"))

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        if not self.detect(root):
            raise DatasetError(f"no VisDrone-SOT layout under {root} (expected {FRAMES}/<seq>/ and {ANNO}/<seq>.txt)")
        names = {p.stem for p in (root / ANNO).glob("*.txt")}
        # a frame folder without annotation is listed too, and then fails to load by name
        names |= {d.name for d in (root / FRAMES).iterdir() if d.is_dir()}
        return sorted(names, key=str.lower)

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        gt_path = root / ANNO / f"{name}.txt"
        boxes = read_boxes_xywh(gt_path)
        frame_dir = root / FRAMES / name
        frames, boxes = pair_frames(list_frames(frame_dir), boxes, gt_path, frame_dir,
                                    test_split=is_test_challenge(root),
                                    rule="VisDrone's test-challenge split, a ROOT named *test-challenge*")
        attributes: tuple[str, ...] = ()
        for att in (root / ATTR / f"{name}_attr.txt", root / ATTR / f"{name}.txt"):
            if att.is_file():
                order = attribute_order(root / ATTR, ()) or None
                if order is not None or not _is_flag_vector(att):
                    attributes = read_attribute_file(att, order)
                break
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in frames), from_dataset_convention(boxes, one_based),
                        attributes, one_based, self.dataset)


register_format(VisDroneFormat())
