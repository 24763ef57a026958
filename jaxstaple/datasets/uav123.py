"""`uav123`, `uav123_10fps`, `uav20l`: the native layouts of Mueller et al.'s UAV123 family.

    <root>/data_seq/<VER>/<video>/000001.jpg ...     frames of whole videos (VER = UAV123, UAV123_10fps)
    <root>/anno/<VER>/<seq>.txt                      x,y,w,h per frame, 1-based; NaN,NaN,NaN,NaN rows kept
    <root>/anno/<VER>/att/<seq>.txt                  optional attributes (codes or a 0/1 vector)

UAV20L's annotations are anno/UAV20L/<seq>.txt; its frames are the whole videos, looked up in
data_seq/UAV20L/ and then data_seq/UAV123/. A flat copy (data_seq/<video>/, anno/<seq>.txt) is
accepted too, as is a root one level above (<root>/UAV123/...).

Sub-sequences (car1_1, car1_2, ...) start and end inside a video. Their frame range comes, in this
order of precedence, from:
  1. the `ranges=` table given to load_dataset (JSON, configSeqs*.m or CSV; see _io.read_ranges);
  2. tables found next to the data: configSeqs*.m (the UAV123_10fps zip ships one) or
     sequence_ranges.{json,csv,txt} in <root> or <root>/anno/<VER>;
  3. inference: a sequence named after its video folder starts at frame 1; sub-sequence _1 starts at
     frame 1; the others only when the video's sub-sequences tile its frames exactly, either back to
     back (sum of lengths = frames) or sharing one frame at each cut (sum - (K-1) = frames), the way
     the official configSeqs tables are built. Videos with gaps (bird1, uav1 in the official tables)
     cannot be inferred and give a Failure asking for a table.
A range is matched by the number in the frame file names (000751.jpg is frame 751).

`uavtrack112` (UAVTrack112, Fu et al. 2021) and `uavdark135` (UAVDark135, Li et al. 2021), both from
the vision4robotics group, ship the flat layout (data_seq/<seq>/, anno/<seq>.txt; 1-based like
UAV123, whose toolkit they reuse). Auto-detection tells them from a flat UAV123 copy by the root's
folder name ('112', 'dark'); `anno/<VER>/` under data_seq/ + anno/ works as for UAV123. Their 0/1
attribute vectors are read only with an att/attribute_names.txt (no order is assumed).

Auto-detection: the official UAV123 zip holds anno/UAV123 and anno/UAV20L beside data_seq/UAV123;
`uav123` supersedes `uav20l` there (pass --format uav20l for the long sequences).
"""
from __future__ import annotations

import pathlib
import re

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

# Order of a 0/1 attribute vector: the UAV123 attribute table (Mueller et al. 2016). Not checked against
# the official att files here; anno/<VER>/att/attribute_names.txt (one code per line) overrides it.
UAV123_ATTRIBUTES = ("SV", "ARC", "LR", "FM", "FOC", "POC", "OV", "BC", "IV", "VC", "CM", "SOB")
_SUBSEQ = re.compile(r"^(.+)_(\d+)$")


def _count_rows(path: pathlib.Path) -> int:
    lines = read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return len(lines)


# flat copies (data_seq/<video>, anno/<seq>.txt) are told apart by these words in the root's name
_FLAT_KEYWORDS = {"UAV123_10fps": "10fps", "UAV20L": "20l", "UAVTrack112": "112", "UAVDark135": "dark"}


class UAVFormat(DatasetFormat):
    takes_ranges = True

    def __init__(self, name: str, version: str, frame_versions: tuple[str, ...],
                 attributes: tuple[str, ...] | None = UAV123_ATTRIBUTES, supersedes: tuple[str, ...] = ()):
        self.name = name
        self.dataset = version
        self.version = version
        self.frame_versions = frame_versions
        self.attribute_order = attributes
        self.supersedes = supersedes

    # ----------------------------------------------------------------- layout
    def _base(self, root: pathlib.Path) -> pathlib.Path | None:
        for base in dict.fromkeys((root, root / self.version, root / "UAV123", root / "UAV123_10fps")):
            if (base / "data_seq").is_dir() and (base / "anno").is_dir():
                return base
        return None

    def _anno_dir(self, base: pathlib.Path) -> pathlib.Path | None:
        specific = base / "anno" / self.version
        if specific.is_dir():
            return specific
        flat = base / "anno"
        known = ("UAV123", "UAV123_10fps", "UAV20L", "UAVTrack112", "UAVDark135")
        if any((flat / k).is_dir() for k in known):
            return None
        return flat if any(flat.glob("*.txt")) else None

    def _frame_dirs(self, base: pathlib.Path) -> list[pathlib.Path]:
        dirs = [base / "data_seq" / v for v in self.frame_versions if (base / "data_seq" / v).is_dir()]
        return dirs or [base / "data_seq"]

    def _video_dir(self, base: pathlib.Path, video: str) -> pathlib.Path | None:
        for d in self._frame_dirs(base):
            if (d / video).is_dir():
                return d / video
        return None

    def _layout(self, root: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
        base = self._base(root)
        anno = None if base is None else self._anno_dir(base)
        if base is None or anno is None:
            raise DatasetError(f"no {self.version} layout under {root} (expected data_seq/ and anno/{self.version}/)")
        return base, anno

    def detect(self, root: pathlib.Path) -> bool:
        base = self._base(root)
        if base is None or self._anno_dir(base) is None:
            return False
        if self._anno_dir(base) == base / "anno":  # flat copy: tell the versions apart by the folder names
            text = base.name.lower()
            return all((word in text) == (self.version == version) for version, word in _FLAT_KEYWORDS.items())
        return True

    def detection_note(self, root: pathlib.Path) -> str | None:
        base = self._base(pathlib.Path(root))
        if self.version != "UAV123" or base is None or self._anno_dir(base) != base / "anno":
            return None
        if "uav123" in base.name.lower():        # the name says which: nothing was guessed
            return None
        words = ", ".join(sorted(_FLAT_KEYWORDS.values()))
        return (f"{root}: a flat data_seq/ + anno/ copy whose folder name has none of {words}; read as UAV123 "
                f"(pass --format uav123_10fps, uav20l, uavtrack112 or uavdark135 if it is one of those)")

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        _, anno = self._layout(root)
        return sorted((p.stem for p in anno.glob("*.txt") if p.is_file()), key=str.lower)

    # ----------------------------------------------------------------- ranges
    def _video_of(self, base: pathlib.Path, name: str) -> tuple[str, int | None]:
        """(video folder, sub-sequence index or None) of a sequence name."""
        if self._video_dir(base, name) is not None:
            return name, None
        m = _SUBSEQ.match(name)
        if m and self._video_dir(base, m.group(1)) is not None:
            return m.group(1), int(m.group(2))
        return name, None

    def _inferred_start(self, base: pathlib.Path, anno: pathlib.Path, name: str, video: str, index: int | None,
                        num_frames: int) -> int:
        if index is None or index == 1:
            return 1
        siblings: list[tuple[int, int, str]] = []
        for p in anno.glob("*.txt"):
            v, k = self._video_of(base, p.stem)
            if v == video and k is not None:
                siblings.append((k, _count_rows(p), p.stem))
        siblings.sort()
        lengths = [length for _, length, _ in siblings]
        total, cuts = sum(lengths), len(lengths) - 1
        if total == num_frames:
            overlap = 0
        elif total - cuts == num_frames:
            overlap = 1
        else:
            listing = ", ".join(f"{s}={length}" for _, length, s in siblings)
            raise DatasetError(
                f"cannot infer where {name} starts in video {video}: its sub-sequences ({listing}) do "
                f"not tile the {num_frames} frames; give a start_frame/end_frame table (ranges=..., "
                f"configSeqs*.m or sequence_ranges.json/csv in the dataset root)")
        start = 1
        for _k, length, stem in siblings:
            if stem == name:
                return start
            start += length - overlap
        raise DatasetError(f"{name}: not among the sub-sequences of {video}")  # unreachable in practice

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        base, anno = self._layout(root)
        gt_path = anno / f"{name}.txt"
        boxes = read_boxes_xywh(gt_path)
        tables = resolve_ranges(discover_range_files(base, anno, root), options.ranges, self.version)
        entry = tables.get(name)
        video, index = self._video_of(base, name)
        if entry is not None and entry.folder:
            video = entry.folder
        video_dir = self._video_dir(base, video)
        if video_dir is None:
            searched = ", ".join(str(d) for d in self._frame_dirs(base))
            raise DatasetError(f"{gt_path}: no frame folder {video!r} in {searched}")
        frames = list_frames(video_dir)
        if entry is not None:
            chosen = select_frames(frames, entry.start, len(boxes), f"{gt_path} ({video_dir})", entry.end)
        else:
            # inferred positions count from the video's first frame, whatever its file number
            first = frame_number(frames[0]) if frames else None
            start = self._inferred_start(base, anno, name, video, index, len(frames)) + (first or 1) - 1
            chosen = select_frames(frames, start, len(boxes), f"{gt_path} ({video_dir})")
        one_based = self.convention(options)
        attributes: tuple[str, ...] = ()
        att_file = anno / "att" / f"{name}.txt"
        if att_file.is_file():
            order = attribute_order(anno / "att", self.attribute_order) if self.attribute_order is not None else (
                attribute_order(anno / "att", ()) or None)
            attributes = read_attribute_file(att_file, order) if order is not None or not _is_flag_vector(
                att_file) else ()
        return Sequence(name, tuple(str(p) for p in chosen), from_dataset_convention(boxes, one_based),
                        attributes, one_based, self.dataset)


def _is_flag_vector(path: pathlib.Path) -> bool:
    tokens = [t for t in re.split(r"[,;\s]+", read_text(path).strip()) if t]
    return bool(tokens) and all(re.fullmatch(r"[-+]?\d+(\.0*)?", t) for t in tokens)


register_format(UAVFormat("uav123", "UAV123", ("UAV123",), supersedes=("uav20l",)))
register_format(UAVFormat("uav123_10fps", "UAV123_10fps", ("UAV123_10fps",)))
register_format(UAVFormat("uav20l", "UAV20L", ("UAV20L", "UAV123")))
register_format(UAVFormat("uavtrack112", "UAVTrack112", ("UAVTrack112",), attributes=None))
register_format(UAVFormat("uavdark135", "UAVDark135", ("UAVDark135",), attributes=None))
