"""`lasot`, `lasot_test`, `lasot_ext`: LaSOT (Fan et al., CVPR 2019; IJCV 2021) and its extension.

    <root>/<class>/<class>-<n>/img/00000001.jpg ...   frames
    <root>/<class>/<class>-<n>/groundtruth.txt        x,y,w,h per frame, comma separated
    <root>/<class>/<class>-<n>/full_occlusion.txt     one comma-separated line of 0/1, one per frame
    <root>/<class>/<class>-<n>/out_of_view.txt        likewise
    <root>/<class>/<class>-<n>/nlp.txt                the language description (not used)

A flat copy (<root>/<class>-<n>/...) is accepted too, as is a root holding one class folder; a
sequence found both flat and nested (or in two class folders) is refused, naming both copies.

- `lasot`: every LaSOT sequence found (Protocol I on the full 1,400; the test folder alone is Protocol II).
- `lasot_test`: Protocol II, the 280 test sequences of the published split (LASOT_TEST below, the
  list got10k and pytracking ship; a `testing_set.txt` in ROOT, one name per line as in the LaSOT
  toolkit, replaces it). A test sequence missing from the tree is a Failure; never auto-detected.
- `lasot_ext`: the 150 sequences of the 15 extension classes (LASOT_EXT_CLASSES), Protocol III.
Auto-detection: a tree of <class>-<n> folders with img/, groundtruth.txt and full_occlusion.txt or
out_of_view.txt is `lasot_ext` when its classes are extension classes, `lasot` when they are not, and
ambiguous (refused) when it holds both. A flat copy also passes `folder`'s test: `lasot` supersedes it.

Frames flagged full_occlusion or out_of_view become NaN ground-truth rows (left out by the metrics),
as pysot-toolkit's LaSOT evaluation does; pytracking's default (exclude_invalid_frames=False) keeps
frames whose ground truth has no area in the denominator instead, so its scores can be a little lower.
Convention: 1-based, as the OTB-derived MATLAB toolkit LaSOT ships (x, y minus 1 on the way in).
Attributes: none (LaSOT's 14 attribute flags are not in the per-sequence folders).
"""
from __future__ import annotations

import pathlib
import re

from ..io.listing import list_frames
from ._benchmarks import hide_flagged_frames, pair_frames
from ._io import read_boxes_xywh, read_text
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, check_sequence_name, from_dataset_convention

GROUNDTRUTH = "groundtruth.txt"
FLAG_FILES = ("full_occlusion.txt", "out_of_view.txt")
SPLIT_FILE = "testing_set.txt"
_NAME = re.compile(r"^(.+)-(\d+)$")

# Protocol II: the 280 test sequences, 4 per class (class: sequence numbers), as published with
# LaSOT's train/test split (also shipped by got10k's lasot.json and pytracking's lasotdataset.py).
_TEST_TABLE = """
    airplane 1 9 13 15; basketball 1 6 7 11; bear 2 4 6 17; bicycle 2 7 9 18; bird 2 3 15 17;
    boat 3 4 12 17; book 3 10 11 19; bottle 1 12 14 18; bus 2 5 17 19; car 2 6 9 17; cat 1 3 18 20;
    cattle 2 7 12 13; spider 14 16 18 20; coin 3 6 7 18; crab 3 6 12 18; surfboard 12 4 5 8;
    cup 1 4 7 17; deer 4 8 10 14; dog 1 7 15 19; guitar 3 8 10 16; person 1 5 10 12; pig 2 10 13 18;
    rubicCube 1 6 14 19; swing 10 14 17 20; drone 13 15 2 7; pool 12 15 3 7; rabbit 10 13 17 19;
    racing 10 15 16 20; robot 1 19 5 8; sepia 13 16 6 8; sheep 3 5 7 9; skateboard 16 19 3 8;
    tank 14 16 6 9; tiger 12 18 4 6; train 1 11 20 7; truck 16 3 6 7; turtle 16 5 8 9;
    umbrella 17 19 2 9; yoyo 15 17 19 7; zebra 10 14 16 17; elephant 1 12 16 18; goldfish 3 7 8 10;
    hat 1 2 5 18; kite 4 6 10 15; motorcycle 1 3 9 18; mouse 1 8 9 17; flag 3 9 5 2; frog 3 4 20 9;
    gametarget 1 2 7 13; hand 2 3 9 16; helmet 5 11 19 13; licenseplate 6 12 13 15;
    electricfan 1 10 18 20; chameleon 3 6 11 20; crocodile 3 4 10 14; gecko 1 5 16 19; fox 2 3 5 20;
    giraffe 2 10 13 15; gorilla 4 6 9 13; hippo 1 7 9 20; horse 1 4 12 15; kangaroo 2 5 11 14;
    leopard 1 7 16 20; lion 1 5 12 20; lizard 1 3 6 13; microphone 2 6 14 16; monkey 3 4 9 17;
    shark 2 3 5 6; squirrel 8 11 13 19; volleyball 1 13 18 19;
"""


def _parse_table(text: str) -> tuple[str, ...]:
    names: list[str] = []
    for item in text.split(";"):
        tokens = item.split()
        if tokens:
            names.extend(f"{tokens[0]}-{n}" for n in tokens[1:])
    return tuple(names)


LASOT_TEST: tuple[str, ...] = _parse_table(_TEST_TABLE)
LASOT_CLASSES: tuple[str, ...] = tuple(dict.fromkeys(n.rsplit("-", 1)[0] for n in LASOT_TEST))
# The extension (Fan et al., IJCV 2021): 15 new classes of 10 sequences each, <class>-1 .. <class>-10.
LASOT_EXT_CLASSES: tuple[str, ...] = (
    "atv", "badminton", "cosplay", "dancingshoe", "footbag", "frisbee", "jianzi", "lantern", "misc",
    "opossum", "paddle", "raccoon", "rhino", "skatingshoe", "wingsuit")


def _is_sequence(folder: pathlib.Path) -> bool:
    return bool(_NAME.match(folder.name)) and (folder / "img").is_dir() and (folder / GROUNDTRUTH).is_file()


def find_sequences(root: pathlib.Path, *, strict: bool = True) -> dict[str, pathlib.Path]:
    """{name: folder} of the LaSOT-style sequence folders under ROOT (two levels or flat). A name found
    twice (flat and inside its class folder, or in two class folders) is a DatasetError naming both
    copies, as GOT-10k and TrackingNet refuse a name in two splits (which copy is meant cannot be
    told); strict=False (detection) keeps the first."""
    root = pathlib.Path(root)
    found: dict[str, pathlib.Path] = {}

    def add(folder: pathlib.Path) -> None:
        if folder.name in found and strict:
            raise DatasetError(f"sequence {folder.name!r} is in both {found[folder.name]} and {folder}; "
                               f"remove one copy")
        found.setdefault(folder.name, folder)

    for d in sorted(root.iterdir(), key=lambda p: p.name.lower()):
        if not d.is_dir():
            continue
        if _NAME.match(d.name) and (d / "img").is_dir():
            add(d)
            continue
        for s in sorted(d.iterdir(), key=lambda p: p.name.lower()):
            if s.is_dir() and _NAME.match(s.name) and (s / "img").is_dir():
                add(s)
    return found


def _class_of(name: str) -> str:
    return name.rsplit("-", 1)[0]


def _class_and_number(name: str) -> tuple[str, int]:
    """The listing order of a '<class>-<n>' name: by class, then by number (airplane-2 before airplane-10)."""
    m = _NAME.match(name)
    assert m is not None, name      # only such names are this format's (`_mine`)
    return _class_of(name).lower(), int(m.group(2))


class LaSOTFormat(DatasetFormat):
    supersedes = ("folder",)

    def __init__(self, name: str, dataset: str, *, extension: bool, test_split: bool = False):
        self.name = name
        self.dataset = dataset
        self.extension = extension
        self.test_split = test_split

    def _mine(self, name: str) -> bool:
        return (_class_of(name) in LASOT_EXT_CLASSES) == self.extension

    def detect(self, root: pathlib.Path) -> bool:
        if self.test_split:
            return False
        seqs = {n: d for n, d in find_sequences(root, strict=False).items() if _is_sequence(d)}
        if not any((d / f).is_file() for d in seqs.values() for f in FLAG_FILES):
            return False
        return any(self._mine(n) for n in seqs)

    def _wanted(self, root: pathlib.Path) -> list[str] | None:
        if not self.test_split:
            return None
        split = pathlib.Path(root) / SPLIT_FILE
        if split.is_file():
            lines = read_text(split).splitlines()
            return [check_sequence_name(line.strip(), f"{split}: line {number}")
                    for number, line in enumerate(lines, start=1) if line.strip()]
        return list(LASOT_TEST)

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        found = find_sequences(root)
        wanted = self._wanted(root)
        if wanted is not None:
            # every test sequence is listed; one missing from the tree then fails to load, by name
            return wanted
        names = [n for n in found if self._mine(n)]
        if not names:
            raise DatasetError(f"no {self.dataset} sequences under {root} (expected <class>/<class>-<n>/img/ "
                               f"and groundtruth.txt)")
        return sorted(names, key=_class_and_number)

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        root = pathlib.Path(root)
        copies = [d for d in (root / _class_of(name) / name, root / name) if _is_sequence(d)]
        if len(copies) > 1:
            raise DatasetError(f"sequence {name!r} is in both {copies[0]} and {copies[1]}; remove one copy")
        folder = copies[0] if copies else None
        if folder is None:
            folder = find_sequences(root).get(name)
        if folder is None:
            raise DatasetError(f"missing sequence folder {pathlib.Path(root) / _class_of(name) / name}")
        gt_path = folder / GROUNDTRUTH
        boxes = read_boxes_xywh(gt_path)
        frames, boxes = pair_frames(list_frames(folder / "img"), boxes, gt_path, folder / "img",
                                    rule="LaSOT publishes every box of its test split")
        boxes = hide_flagged_frames(boxes, folder, FLAG_FILES)
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in frames), from_dataset_convention(boxes, one_based),
                        (), one_based, self.dataset)


register_format(LaSOTFormat("lasot", "LaSOT", extension=False))
register_format(LaSOTFormat("lasot_test", "LaSOT", extension=False, test_split=True))
register_format(LaSOTFormat("lasot_ext", "LaSOT_ext", extension=True))
