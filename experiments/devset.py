"""What the development sequences' meta.json files say about them: the dataset row a sequence is reported
under and the source video it was cut from.

    dataset_row(meta)   -> "UAV123_10fps" | "DTB70" | "UAVDT" | "OTB" | "other"
    source_video(meta)  -> the image folder the clip's frames come from (lower case, without its img/ part)
    describe(sequence)  -> (row, video) of a loaded jaxstaple Sequence, read from the meta.json beside its img/

Both sets (`../shared/data/sequences` and the extra set made by `../shared/data/extra/extract.py`) write a
meta.json per sequence, with the image folder under `img_dir_in_repo` (the first set) or `image_dir` (the
extra set). Clips cut from one video share that folder (Jogging-1 and Jogging-2 are two targets in the
frames of OTB's Jogging/img; group2_1, group2_2 and group2_3 are consecutive sub-clips of UAV123's group2,
sharing their boundary frames), so the folder name is the group a k-fold split must keep on one side
(experiments/select.py). Grouping by the folder's name rather than by repository and path also joins the
same video published in two repositories; an accidental join of two different videos that share a folder
name only makes a split coarser, never leaky.

A sequence without meta.json (another dataset tree) is its own video and in the row "other".
"""
from __future__ import annotations

import json
import pathlib

__all__ = ["ROWS", "dataset_row", "source_video", "describe"]

# the per-dataset rows of the accuracy tables, in table order
ROWS = ("UAV123_10fps", "DTB70", "UAVDT", "OTB", "other")
# trailing folder names that hold a video's frames rather than name it (OTB img/, UAV123 Dog1's imgs/,
# VOT-LT color/, RGBT234 visible/)
_FRAME_FOLDERS = {"img", "imgs", "image", "images", "color", "visible", "infrared", "frames"}


def dataset_row(meta: dict) -> str:
    """The row of the per-dataset tables a sequence belongs to, from meta.json's "dataset"."""
    name = str(meta.get("dataset", "")).strip()
    if name.startswith("UAV123"):          # both sets' UAV123 clips are the 10 frames/s version
        return "UAV123_10fps"
    for row in ("DTB70", "UAVDT", "OTB"):
        if name.startswith(row):
            return row
    return "other"                          # VOT, VOT2015, VOT-LT, UAVTrack112, RGBT234, unknown


def source_video(meta: dict, name: str = "") -> str:
    """The video a clip was cut from: the last component of its image folder that is not a frames
    folder (img/, color/, ...), lower case. Falls back to the sequence's own name."""
    folder = meta.get("image_dir") or meta.get("img_dir_in_repo") or ""
    parts = [p for p in str(folder).replace("\\", "/").split("/") if p]
    while parts and parts[-1].lower() in _FRAME_FOLDERS:
        parts.pop()
    if parts:
        return parts[-1].lower()
    return (name or str(meta.get("name", ""))).lower()


def describe(sequence) -> tuple[str, str]:
    """(dataset row, source video) of a loaded Sequence, from the meta.json of its folder (the parent of
    the folder that holds its frames); ("other", its name) when there is none."""
    meta = {}
    if sequence.frame_paths:
        path = pathlib.Path(sequence.frame_paths[0]).parent.parent / "meta.json"
        if path.is_file():
            meta = json.loads(path.read_text())
    if not meta:
        return "other", sequence.name.lower()
    return dataset_row(meta), source_video(meta, sequence.name)
