"""`otb` (OTB100 / OTB2015 / OTB2013) and `dtb70` (Li and Yeung, AAAI 2017): one folder per video.

    <root>/<seq>/img/0001.jpg ...              frames (DTB70: 00001.jpg)
    <root>/<seq>/groundtruth_rect.txt          x,y,w,h per frame; tab, space or comma separated; 1-based
    <root>/<seq>/groundtruth_rect.<k>.txt      OTB videos with several targets (Jogging, Skating2, Human4)
    <root>/anno/att/<seq>.txt                  optional attributes (codes or a 0/1 vector)

Names follow got-10k: a video with one non-empty ground-truth file is named after its folder
(Human4, whose groundtruth_rect.1.txt is empty, is 'Human4'); a video with several is split into
'<seq>.<k>' (Jogging.1, Jogging.2, Skating2.1, Skating2.2).

Frame offsets (OTB): the ground truth of some videos covers a later stretch of the frames. The start
frame comes from, in order: the `ranges=` table of load_dataset or a table in <root> (configSeqs*.m
from the OTB toolkit, sequence_ranges.{json,csv,txt}; names may also be written Jogging-1 or
Jogging_1); the known OTB100 start frames below; else the first frame. Frames are matched by the
number in their file names. Videos whose ground truth is shorter than the folder (Football1, Freeman3,
Freeman4, Diving) use the first T frames from the start. For a known start frame (not a table), a
folder holding exactly T frames is paired as it is (a copy that kept only the annotated frames).

Attribute vectors: OTB order IV, OPR, SV, OCC, DEF, MB, FM, IPR, OV, BC, LR (the OTB toolkit's perfPlot.m);
DTB70 order SV, ARV, OCC, DEF, FCM, IPR, OPR, OV, BC, SOA, MB (the DTB70 paper's; it matches the
official att file of Gull2 in ../shared/data). Auto-detection tells the two apart by the frame names
alone (most videos with 5-digit names: DTB70); it says so in a note whenever it picks DTB70, since
that decides the attribute order (`--format otb` / `--format dtb70` settles it). A 0/1 vector holds
only 0 and 1 (`_io.read_attribute_file`).
"""
from __future__ import annotations

import pathlib
import re
import warnings

from ..io.listing import list_frames
from ._io import (
    attribute_order,
    discover_range_files,
    frame_number,
    read_attribute_file,
    read_boxes_xywh,
    read_text,
    resolve_ranges,
    select_frames,
)
from .registry import DatasetFormat, LoadOptions, register_format
from .sequence import DatasetError, Sequence, from_dataset_convention

# First annotated frame of OTB100 videos whose ground truth does not start at frame 1 (OTB toolkit
# configSeqs100; David is also handled this way by got-10k).
OTB_START_FRAMES = {"David": 300, "BlurCar1": 247, "BlurCar3": 3, "BlurCar4": 18}
# the columns of the OTB toolkit's anno/att/<seq>.txt, in its perfPlot.m's attName order (with this order the
# toolkit's files give the official lists, e.g. DragonBaby's SV OCC MB FM IPR OPR OV in ../shared/data)
OTB_ATTRIBUTES = ("IV", "OPR", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OV", "BC", "LR")
DTB70_ATTRIBUTES = ("SV", "ARV", "OCC", "DEF", "FCM", "IPR", "OPR", "OV", "BC", "SOA", "MB")

_GT_FILE = re.compile(r"^groundtruth_rect(?:\.(\d+))?\.txt$")
_TARGET = re.compile(r"^(.+)\.(\d+)$")


def _gt_files(folder: pathlib.Path) -> list[tuple[int | None, pathlib.Path]]:
    """(target index or None, path) of the non-empty ground-truth files of a video folder."""
    out: dict[int | None, pathlib.Path] = {}
    for p in sorted(folder.iterdir()):
        m = _GT_FILE.match(p.name)
        if m and p.is_file() and p.stat().st_size > 0 and read_text(p).strip():
            k = None if m.group(1) is None else int(m.group(1))
            if k in out:        # groundtruth_rect.01.txt beside groundtruth_rect.1.txt: which is target 1?
                raise DatasetError(f"{out[k]} and {p} are both the ground truth of target {k} of {folder.name}; "
                                   f"keep one")
            out[k] = p
    if None in out and 1 in out:        # is the plain file target 1, or a copy of it (scored twice)?
        raise DatasetError(f"{folder} holds {out[None].name} beside {out[1].name}: remove the plain file if it is a "
                           f"copy of target 1, or rename it groundtruth_rect.<k>.txt after its target")
    return sorted(out.items(), key=lambda t: (-1 if t[0] is None else t[0]))


# OTB100's videos with several annotated targets; pysot-toolkit's README copies each per target (Jogging-1/,
# Jogging-2/, Skating2-1/, Skating2-2/; Human4-2/), every copy keeping all the numbered files
OTB_MULTI_TARGET = ("Jogging", "Skating2", "Human4")
_SPLIT = re.compile(rf"^({'|'.join(OTB_MULTI_TARGET)})[-_](\d+)$")


def split_copy_of(name: str) -> tuple[str, int] | None:
    """(video, target) of a folder named as a copy of one target of an OTB multi-target video ('Jogging-1',
    'Skating2_2'), else None (a user's own 'car_1' is a video of its own)."""
    m = _SPLIT.match(name)
    return (m.group(1), int(m.group(2))) if m else None


def _split_copy(split: tuple[str, int] | None, files: list[tuple[int | None, pathlib.Path]]) -> pathlib.Path | None:
    """The one ground-truth file of a copy (`split_copy_of` of its folder) holding both numbered files
    (groundtruth_rect.<k>.txt of Jogging-<k>/), None for any other folder (one with a plain ground truth too is
    not a copy)."""
    numbered = {k: p for k, p in files if k is not None}
    return numbered.get(split[1]) if split and len(files) > 1 and len(numbered) == len(files) else None


def _is_video(folder: pathlib.Path) -> bool:
    return (folder / "img").is_dir() and any(_GT_FILE.match(p.name) for p in folder.iterdir())


def _first_frame_digits(folder: pathlib.Path) -> int:
    try:
        frames = list_frames(folder / "img")
    except DatasetError:
        return 0
    return len(frames[0].stem) if frames and frames[0].stem.isdigit() else 0


def _looks_like_dtb70(root: pathlib.Path) -> bool | None:
    videos = [d for d in root.iterdir() if d.is_dir() and _is_video(d)]
    if not videos:
        return None
    five = sum(_first_frame_digits(d) == 5 for d in videos)
    return five * 2 > len(videos)


class _VideoFolders(DatasetFormat):
    takes_ranges = True
    attribute_order: tuple[str, ...] = ()
    split_targets = True

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        names: list[str] = []
        origin: dict[str, str] = {}     # name -> what gave it (a folder, or a folder's k-th ground truth)
        copies: dict[tuple[str, int], pathlib.Path] = {}    # (video, target) -> its copy (split_copy_of)
        # every folder with img/ is listed; one without ground truth then fails to load, by name
        for d in sorted((d for d in root.iterdir() if d.is_dir() and (d / "img").is_dir()), key=lambda d: d.name.lower()):
            try:
                files = _gt_files(d)
            except DatasetError:        # listed by its name: loading it fails with the reason, the others load
                files = []
            split = split_copy_of(d.name) if self.split_targets else None
            if len(files) <= 1 or not self.split_targets or _split_copy(split, files) is not None:
                given = {d.name: f"the folder {d}"}
            else:
                given = {d.name if k is None else f"{d.name}.{k}": f"{path}" for k, path in files}
            if split:
                video = root / split[0]
                if (video / "img").is_dir():
                    # pysot-toolkit's README copies the video and keeps it: the target is read from the video alone
                    warnings.warn(f"{d} is a copy of {split[0]}'s target {split[1]} (pysot-toolkit's layout), which "
                                  f"{video} holds too: the copy is not loaded, so the target is scored once",
                                  stacklevel=2)
                    continue
                if split in copies:         # Jogging-1/ and Jogging_1/: two copies of one target
                    raise DatasetError(f"{copies[split]} and {d} are both copies of {split[0]}'s target {split[1]}: "
                                       f"it would be scored twice; keep one")
                copies[split] = d
            for name, what in given.items():
                if name in origin:      # a folder 'Jogging.1' beside Jogging/'s second target: never load one twice
                    raise DatasetError(f"two sequences named {name!r}: {origin[name]} and {what}; rename the "
                                       f"folder (a sequence's results file is named after it)")
                origin[name] = what
                names.append(name)
        if not names:
            raise DatasetError(f"no <seq>/img/ folders under {root}")
        return names

    def _locate(self, root: pathlib.Path, name: str) -> tuple[pathlib.Path, pathlib.Path]:
        """(video folder, ground-truth file) of a sequence name."""
        folder = root / name
        if folder.is_dir() and (folder / "img").is_dir():     # a video folder (a stray Jogging.2/ is not one)
            files = _gt_files(folder)
            if not files:
                raise DatasetError(f"missing ground truth {folder / 'groundtruth_rect.txt'} "
                                   f"(no non-empty groundtruth_rect*.txt in {folder})")
            copy = _split_copy(split_copy_of(name) if self.split_targets else None, files)
            if copy is not None:
                return folder, copy
            plain = [p for k, p in files if k is None]
            return folder, plain[0] if plain else files[0][1]
        m = _TARGET.match(name)
        if m and (root / m.group(1)).is_dir():
            # the file of that target number as listed (groundtruth_rect.2.txt, or a .02 spelling of it)
            found = [p for k, p in _gt_files(root / m.group(1)) if k == int(m.group(2))]
            if not found:
                raise DatasetError(f"missing ground truth {root / m.group(1) / f'groundtruth_rect.{m.group(2)}.txt'}")
            return root / m.group(1), found[0]
        raise DatasetError(f"missing sequence folder {folder}")

    def _attributes(self, root: pathlib.Path, folder: pathlib.Path, name: str) -> tuple[str, ...]:
        # a target of a two-target video: the toolkit's anno/att/Skating2-1.txt (also .1 / _1) before the video's
        spellings = dict.fromkeys([name, name.replace(".", "-"), name.replace(".", "_"), folder.name])
        for att in [*(root / "anno" / "att" / f"{n}.txt" for n in spellings), root / "att" / f"{name}.txt",
                    folder / "attributes.txt"]:
            if att.is_file():       # an attribute_names.txt beside the files gives their vectors' order
                return read_attribute_file(att, attribute_order(att.parent, self.attribute_order))
        return ()

    def _start(self, root: pathlib.Path, name: str, folder: pathlib.Path, frames: list[pathlib.Path], count: int,
               options: LoadOptions) -> tuple[int, int | None]:
        """(start frame number, end frame or None) of this sequence."""
        tables = resolve_ranges(discover_range_files(root), options.ranges, self.dataset)
        for alias in (name, name.replace(".", "-"), name.replace(".", "_")):
            if alias in tables:
                return tables[alias].start, tables[alias].end
        known = OTB_START_FRAMES.get(folder.name) if self.name == "otb" else None
        if known is not None and len(frames) != count:
            return known, None
        first = frame_number(frames[0]) if frames else None
        return (first if first is not None else 1), None

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        folder, gt_path = self._locate(root, name)
        boxes = read_boxes_xywh(gt_path)
        frames = list_frames(folder / "img")
        start, end = self._start(root, name, folder, frames, len(boxes), options)
        chosen = select_frames(frames, start, len(boxes), f"{gt_path} ({folder / 'img'})", end)
        one_based = self.convention(options)
        return Sequence(name, tuple(str(p) for p in chosen), from_dataset_convention(boxes, one_based),
                        self._attributes(root, folder, name), one_based, self.dataset)


class OTBFormat(_VideoFolders):
    name = "otb"
    dataset = "OTB100"
    attribute_order = OTB_ATTRIBUTES

    def detect(self, root: pathlib.Path) -> bool:
        return _looks_like_dtb70(root) is False


class DTB70Format(_VideoFolders):
    name = "dtb70"
    dataset = "DTB70"
    attribute_order = DTB70_ATTRIBUTES

    def detect(self, root: pathlib.Path) -> bool:
        return _looks_like_dtb70(root) is True

    def detection_note(self, root: pathlib.Path) -> str | None:
        # the digits of the frame names are the only sign that tells DTB70 from OTB: say so, and what
        # it decides (the attribute vectors' order), whenever auto-detection picks DTB70
        return (f"{root}: read as DTB70 because most videos' frames have 5-digit names (DTB70's 00001.jpg; "
                f"OTB's are 0001.jpg), so 0/1 attribute vectors are read in DTB70's order "
                f"({', '.join(DTB70_ATTRIBUTES)}); pass --format otb if it is an OTB tree")


register_format(DTB70Format())
register_format(OTBFormat())
