"""`trackingnet`: TrackingNet (Müller, Bibi, Giancola, Al-Subaihi and Ghanem, ECCV 2018).

    <root>/TRAIN_<i>/frames/<seq>/0.jpg 1.jpg ...    frames (numbered from 0, sorted numerically)
    <root>/TRAIN_<i>/anno/<seq>.txt                  x,y,w,h per frame, comma separated
    <root>/TEST/frames/<seq>/..., TEST/anno/<seq>.txt   the test split: the first box only

ROOT is the dataset folder (every TRAIN_<i> and TEST chunk found is listed) or one chunk folder
(frames/ + anno/). A sequence name found in two chunks is an error naming both.

The test split's sequences (the chunk named TEST) load with their first box and NaN rows after it
(a one-row ground truth in a TRAIN_<i> chunk is an error: a file cut short)
(`_benchmarks.withheld_ground_truth`): eval runs, the server scores (`jaxstaple export --to
trackingnet` packs the zip of <seq>.txt files it takes). Convention: 0-based (TrackingNet's
Python toolkit reads the boxes as they are). Attributes: none.
"""
from __future__ import annotations

import pathlib
import re

from ..io.listing import list_frames
from ._benchmarks import pair_frames
from ._io import read_boxes_xywh
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, from_dataset_convention

_CHUNK = re.compile(r"^(TRAIN_\d+|TEST)$", re.IGNORECASE)


def _is_chunk(folder: pathlib.Path) -> bool:
    anno, frames = folder / "anno", folder / "frames"
    if not (anno.is_dir() and frames.is_dir()):
        return False
    return any((frames / p.stem).is_dir() for p in anno.glob("*.txt"))


def chunks(root: pathlib.Path) -> list[pathlib.Path]:
    """ROOT itself when it is a chunk (frames/ + anno/), else its TRAIN_<i>/TEST chunk folders."""
    root = pathlib.Path(root)
    if _is_chunk(root):
        return [root]
    found = [d for d in root.iterdir() if d.is_dir() and _CHUNK.match(d.name) and _is_chunk(d)]
    return sorted(found, key=lambda d: (d.name.upper() == "TEST", int(d.name.split("_")[1]) if "_" in d.name else 0))


class TrackingNetFormat(DatasetFormat):
    name = "trackingnet"
    dataset = "TrackingNet"

    def detect(self, root: pathlib.Path) -> bool:
        return bool(chunks(root))

    def __init__(self) -> None:
        self._cache: tuple[tuple, dict[str, pathlib.Path]] | None = None

    def _index(self, root: pathlib.Path) -> dict[str, pathlib.Path]:
        """{sequence: chunk folder}; kept while the anno/ and frames/ folders are unchanged (30k sequences)."""
        found = chunks(root)
        key = (str(pathlib.Path(root).resolve()),) + tuple(
            (str(c), (c / "anno").stat().st_mtime_ns, (c / "frames").stat().st_mtime_ns) for c in found)
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        owner: dict[str, pathlib.Path] = {}
        for chunk in found:
            for p in (chunk / "anno").glob("*.txt"):
                if p.stem in owner:
                    raise DatasetError(f"sequence {p.stem!r} is in both {owner[p.stem]} and {chunk}")
                owner[p.stem] = chunk
            # a frame folder without annotation is listed too, and then fails to load by name
            for d in (chunk / "frames").iterdir():
                if d.is_dir() and d.name not in owner:
                    owner[d.name] = chunk
        self._cache = (key, owner)
        return owner

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        if not chunks(root):
            raise DatasetError(f"no TrackingNet layout under {root} (expected TRAIN_<i>/ or TEST/ with "
                               f"frames/<seq>/ and anno/<seq>.txt, or a chunk folder itself)")
        return sorted(self._index(root), key=str.lower)

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        chunk = self._index(root).get(name)
        if chunk is None:
            raise DatasetError(f"sequence {name!r} not found in {root}")
        gt_path = chunk / "anno" / f"{name}.txt"
        boxes = read_boxes_xywh(gt_path)
        frame_dir = chunk / "frames" / name
        frames, boxes = pair_frames(list_frames(frame_dir), boxes, gt_path, frame_dir,
                                    test_split=chunk.name.upper() == "TEST", rule="TrackingNet's TEST chunk")
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in frames), from_dataset_convention(boxes, one_based),
                        (), one_based, self.dataset)


register_format(TrackingNetFormat())
