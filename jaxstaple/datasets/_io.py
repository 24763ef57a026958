"""Shared file readers of the dataset loaders, one per kind of input: box/polygon text files, start/end
frame tables, per-frame label files (`read_frame_labels` by the `FRAME_LABELS` table: values in their
domain, one per frame) and attribute files (0/1 vectors). Frame numbers are io.listing's. Every error
is a `DatasetError` naming the file."""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import re
import unicodedata
from collections.abc import Hashable, Iterable
from typing import Any

import numpy as np

from ..io.errors import first_few, is_utf8_text, shown_name
from ..io.listing import check_frame_numbers, frame_number, select_frames  # noqa: F401 (the loaders' names)
from .sequence import DatasetError, check_sequence_name

_SEPARATORS = re.compile(r"[,;\s]+")
# a plain decimal number, NaN or inf: what float() takes minus its extras ('1_000', non-ASCII digits)
_NUMBER = re.compile(r"[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf(?:inity)?)", re.IGNORECASE | re.ASCII)


# --------------------------------------------------------------------------- text files

def read_text(path: pathlib.Path, what: str = "") -> str:
    """The UTF-8 text of a file (a BOM is dropped); DatasetError naming the file, and the line for
    bytes that are not UTF-8, instead of OSError / UnicodeDecodeError."""
    path = pathlib.Path(path)
    label = f"{what} {path}" if what else str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DatasetError(f"missing {label}") from None
    except OSError as exc:
        raise DatasetError(f"cannot read {label}: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise DatasetError(f"{label}: line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x})") from None


class _DuplicateKey(Exception):
    pass


_COLON = re.compile(r"\s*:")


def _refuse_duplicates(pairs: Iterable[tuple[str, Any]]) -> dict[str, Any]:
    """json.loads' object_pairs_hook: the object as a dict, or _DuplicateKey(key) for a key given twice."""
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def _duplicate_key_lines(text: str, key: str) -> tuple[int, int] | None:
    """The lines of the first two occurrences of `key` as a key of one JSON object in `text` (valid
    JSON), or None."""
    stack: list[dict | None] = []       # per open '{': {key: line}; per open '[': None
    i, line, n = 0, 1, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line += 1
        elif ch in "{[":
            stack.append({} if ch == "{" else None)
        elif ch in "}]":
            stack.pop()
        elif ch == '"':
            j = i + 1
            while text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            if stack and stack[-1] is not None and _COLON.match(text, j + 1):
                if json.loads(text[i:j + 1]) == key:
                    if key in stack[-1]:
                        return stack[-1][key], line
                    stack[-1][key] = line
            i = j
        i += 1
    return None


def read_json(path: pathlib.Path, what: str) -> Any:
    """A JSON file's value; DatasetError naming the file (`what` says which kind) and the line for
    text that is not JSON, and for a key given twice in one object (json.loads alone keeps the last
    one: a silent choice between two entries)."""
    text = read_text(path, what)
    try:
        return json.loads(text, object_pairs_hook=_refuse_duplicates)
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{what} {path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
    except _DuplicateKey as dup:
        key = dup.args[0]
        lines = _duplicate_key_lines(text, key)
        where = (f" (both on line {lines[0]})" if lines and lines[0] == lines[1]
                 else f" (line {lines[0]} and line {lines[1]})" if lines else "")
        raise DatasetError(f"{what} {path}: key {key!r} is given twice in one object{where}; which one is "
                           f"meant? keep one") from None


def _finite_or_nan(values: list[float], path: pathlib.Path, number: int) -> list[float]:
    """Values of one row; an infinite value ('inf', '1e999') is an error naming file and line."""
    if any(math.isinf(v) for v in values):
        raise DatasetError(f"{path}: line {number}: infinite value (a number too large, or 'inf')")
    return values


# --------------------------------------------------------------------------- numeric text files

def split_row(line: str, path: pathlib.Path | str, number: int) -> tuple[list[str], bool]:
    """(values, mixed) of one row. Values are separated by commas or semicolons (never both: a row
    such as '51,5;47,0' has comma decimals) and/or whitespace; one trailing ',' or ';' is dropped and
    an empty value ('1,,2,3') is an error naming file and line. `mixed`: whether whitespace separates
    values of a comma row as well (OTB's '34,36<tab>24, 65'; '51,5 47,0' would be comma decimals)."""
    text = line.strip()
    hard = [c for c in ",;" if c in text]
    if len(hard) > 1:
        raise DatasetError(f"{path}: line {number}: both ',' and ';' in {text[:60]!r} (comma decimals such "
                           f"as '51,5'? write 51.5 and use one separator per row)")
    if not hard:
        return text.split(), False
    fields = [f.strip() for f in text.split(hard[0])]
    if len(fields) > 1 and not fields[-1]:
        fields.pop()                       # 'x,y,w,h,': a trailing separator
    for k, field in enumerate(fields, start=1):
        if not field:
            raise DatasetError(f"{path}: line {number}: value {k} is empty in {text[:60]!r}")
    values = [v for field in fields for v in field.split()]
    return values, len(values) > len(fields)


def is_number(token: str) -> bool:
    """Whether one value of a row is a plain decimal number or NaN (float() alone would also take '1_0'
    and non-ASCII digits)."""
    return bool(_NUMBER.fullmatch(token))


def _read_rows(path: pathlib.Path) -> tuple[list[list[float]], list[bool]]:
    """`read_rows` and, per row, `split_row`'s `mixed`."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise DatasetError(f"{path} is a folder, not a file")
    if not path.is_file():
        raise DatasetError(f"missing file {path}")
    lines = read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    rows, mixed = [], []
    for number, line in enumerate(lines, start=1):
        tokens, mixes = split_row(line, path, number)
        if not tokens:
            raise DatasetError(f"{path}: line {number} is empty (one row per frame expected)")
        if not all(is_number(t) for t in tokens):
            raise DatasetError(f"{path}: line {number}: cannot parse {line.strip()[:60]!r} as numbers")
        rows.append(_finite_or_nan([float(t) for t in tokens], path, number))
        mixed.append(mixes)
    return rows, mixed


def read_rows(path: pathlib.Path) -> list[list[float]]:
    """Numeric rows of a text file; values separated by commas, tabs, spaces or semicolons (`split_row`).

    'NaN' (any case) parses as NaN; an infinite value is an error. Trailing blank lines are ignored; a blank line followed by
    more data, or a token that is not a number, is an error naming the file and line.
    """
    return _read_rows(path)[0]


def read_boxes_xywh(path: pathlib.Path, *, allow_polygons: bool = False) -> np.ndarray:
    """float64[T, 4] (x, y, w, h) rows of a ground-truth file, in the file's own convention.

    A row is 4 values (x, y, w, h); with allow_polygons (VOT's layouts) also 8 values, a polygon
    x1, y1, ..., x4, y4 that becomes its axis-aligned min/max box (x_min, y_min, x_max - x_min,
    y_max - y_min), no offset. Any other count (MOT-style 'frame,id,x,y,w,h' rows, comma decimals)
    is an error naming file and line, as is a negative width or height. A row with any NaN becomes
    a NaN row; the first row (the tracker's initial box) must be a box with w, h > 0.
    """
    rows, mixed = _read_rows(path)
    if not rows:
        raise DatasetError(f"{path} holds no boxes (empty file)")
    out = np.empty((len(rows), 4), dtype=np.float64)
    for i, row in enumerate(rows):
        if len(row) == 4:
            out[i] = row
        elif allow_polygons and len(row) == 8 and mixed[i]:
            raise DatasetError(f"{path}: line {i + 1}: 8 values separated by both commas and spaces (comma "
                               f"decimals such as '51,5 47,0'? a polygon is x1,y1,...,x4,y4 with one separator)")
        elif allow_polygons and len(row) == 8:
            pts = np.asarray(row, dtype=np.float64).reshape(-1, 2)
            if np.isnan(pts).any():
                out[i] = np.nan
            else:
                lo, hi = pts.min(axis=0), pts.max(axis=0)
                out[i] = (lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1])
        else:
            kind = "4 values (x,y,w,h) or 8 (a polygon x1,y1,...,x4,y4)" if allow_polygons else "4 values (x,y,w,h)"
            hint = " (MOT-style 'frame,id,x,y,w,h,...' rows are not single-target ground truth)" if len(row) in (
                6, 7, 9, 10) else ""
            raise DatasetError(f"{path}: line {i + 1} has {len(row)} values, expected {kind}{hint}")
    out[np.isnan(out).any(axis=1)] = np.nan
    with np.errstate(invalid="ignore"):
        negative = (out[:, 2] < 0) | (out[:, 3] < 0)
    if negative.any():
        i = int(np.argmax(negative))
        raise DatasetError(f"{path}: line {i + 1}: negative width or height (w={out[i, 2]:g}, h={out[i, 3]:g})")
    if np.isnan(out[0]).any():
        raise DatasetError(f"{path}: line 1: the first box (the tracker's initial box) is NaN")
    if out[0, 2] <= 0 or out[0, 3] <= 0:
        raise DatasetError(f"{path}: line 1: the first box (the tracker's initial box) has no area "
                           f"(w={out[0, 2]:g}, h={out[0, 3]:g})")
    return out


# --------------------------------------------------------------------------- frames

# frame numbers, gaps and frames twice are io.listing's (one check for the loaders, `track`, globs and
# TraX): frame_number, check_frame_numbers and select_frames are re-exported here for the loaders.


# --------------------------------------------------------------------------- start/end frame tables

@dataclasses.dataclass(frozen=True)
class FrameRange:
    """Where a sequence lives in its video: frame numbers start..end (1-based, inclusive)."""

    name: str
    folder: str | None
    start: int
    end: int | None
    group: str = ""
    source: str = ""          # the table (and line or entry) it was read from, for error messages


def _frame_index(value: object, where: str) -> int:
    """A start/end frame: an integer (JSON 12 or 12.0, text '12'), >= 0; DatasetError naming `where`
    for anything else (int() would make 2.7 frame 2 and true frame 1)."""
    if isinstance(value, bool) or value is None:
        ok = False
    elif isinstance(value, int):
        ok = True
    elif isinstance(value, float):
        ok = value.is_integer()
    else:
        ok = isinstance(value, str) and re.fullmatch(r"\s*[-+]?\d+\s*", value) is not None
    if not ok:
        raise DatasetError(f"{where}: start/end frames must be integers, got {value!r}")
    assert isinstance(value, (int, float, str))
    number = int(value)
    if number < 0:
        raise DatasetError(f"{where}: frame numbers cannot be negative, got {number}")
    return number


def _checked_range(name: str, folder: str | None, start: object, end: object, group: str, where: str) -> FrameRange:
    first = _frame_index(start, where)
    last = None if end is None else _frame_index(end, where)
    if last is not None and last < first:
        raise DatasetError(f"{where}: the end frame {last} comes before the start frame {first}")
    return FrameRange(name, folder, first, last, group, where)


def _group_key(text: str) -> str:
    return re.sub(r"[^a-z0-9]", "", text.lower())


def _folder_of(path_text: str | None) -> str | None:
    if not path_text:
        return None
    parts = [p for p in re.split(r"[\\/]+", path_text) if p and p.lower() != "img"]
    return parts[-1] if parts else None


def _range_from_mapping(name: str, entry: dict, source: pathlib.Path, group: str) -> FrameRange:
    def pick(*keys: str) -> Any:
        for k in keys:
            if k in entry:
                return entry[k]
        return None

    start = pick("start_frame", "startFrame", "start")
    end = pick("end_frame", "endFrame", "end")
    folder = pick("folder_name", "folder", "video", "path")
    check_sequence_name(name, f"{source}: entry {name!r}")
    if start is None:
        raise DatasetError(f"{source}: entry {name!r} has no start_frame")
    return _checked_range(name, _folder_of(str(folder)) if folder is not None else None, start, end, group,
                          f"{source}: entry {name!r}")


def _ranges_json(path: pathlib.Path) -> list[FrameRange]:
    data = read_json(path, "frame-range table")       # a sequence (or group) named twice is refused there
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object {{sequence: {{start_frame, end_frame}}}}")
    out: list[FrameRange] = []
    for key, value in data.items():
        if isinstance(value, dict) and value and all(isinstance(v, dict) for v in value.values()):
            out.extend(_range_from_mapping(k, v, path, key) for k, v in value.items())  # {group: {seq: ...}}
        elif isinstance(value, dict):
            out.append(_range_from_mapping(key, value, path, ""))
        else:
            raise DatasetError(f"{path}: entry {key!r} is not an object")
    return out


def _once(seen: dict[Hashable, tuple[int, str]], key: Hashable, number: int, path: pathlib.Path, name: str,
          text: str) -> None:
    """Record that `key` (a sequence, with its group) is on line `number` of a frame-range table;
    DatasetError naming the table, the sequence and both lines when it was there before (the last
    row would otherwise win without a word: frames one off)."""
    if key in seen:
        first, first_text = seen[key]
        raise DatasetError(f"frame-range table {path}: sequence {name!r} is given twice, line {first} "
                           f"({first_text[:60]!r}) and line {number} ({text[:60]!r}); which one is meant? keep one")
    seen[key] = (number, text.strip())


_STRUCT = re.compile(r"struct\s*\(", re.IGNORECASE)
_ASSIGN = re.compile(r"(\w+)\s*=\s*\{")
_MTOKEN = re.compile(r"'((?:[^']|'')*)'|\[[^\]]*\]|([-+]?\d+(?:\.\d+)?)")


def _until_close(text: str, begin: int) -> str:
    """Text from `begin` up to the first ')' outside a quoted MATLAB string."""
    quoted = False
    for i in range(begin, len(text)):
        ch = text[i]
        if ch == "'":
            quoted = not quoted
        elif ch == ")" and not quoted:
            return text[begin:i]
    return text[begin:]


def _ranges_matlab(path: pathlib.Path) -> list[FrameRange]:
    """The toolkits' configSeqs*.m: struct('name','car1_1','path','...\\car1\\','startFrame',1,'endFrame',751,...)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise DatasetError(f"cannot read frame-range table {path}: {exc.strerror or exc}") from None
    assigns = [(m.start(), m.group(1)) for m in _ASSIGN.finditer(text)]
    out = []
    seen: dict = {}
    for match in _STRUCT.finditer(text):
        body = _until_close(text, match.end())
        tokens = []
        for m in _MTOKEN.finditer(body):
            if m.group(1) is not None:
                tokens.append(m.group(1).replace("''", "'"))
            else:
                tokens.append(m.group(2))  # None for a [..] array: its key is kept, the value unused
        fields = {k: v for k, v in zip(tokens[0::2], tokens[1::2]) if k is not None}
        if "name" not in fields or "startFrame" not in fields:
            continue
        group = ""
        for pos, var in assigns:
            if pos < match.start():
                group = var[3:] if var.lower().startswith("seq") else var
        line = text.count("\n", 0, match.start()) + 1
        _once(seen, (group, fields["name"]), line, path, fields["name"] + (f" (in {group})" if group else ""),
              f"struct('name','{fields['name']}',...)")
        out.append(_range_from_mapping(fields["name"], fields, path, group))
    if not out:
        raise DatasetError(f"{path}: no struct('name',...,'startFrame',...,'endFrame',...) entries found")
    return out


def _ranges_text(path: pathlib.Path) -> list[FrameRange]:
    """Rows 'name,start,end' or 'name,folder,start,end' (commas or whitespace; '#' comments; optional header)."""
    lines = read_text(path, "frame-range table").splitlines()
    out = []
    seen_row = False
    seen: dict = {}
    for number, line in enumerate(lines, start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        first, seen_row = not seen_row, True
        tokens = [t for t in _SEPARATORS.split(line) if t]
        if len(tokens) not in (3, 4):
            raise DatasetError(f"{path}: line {number}: expected 'name,start,end' or 'name,folder,start,end'")
        if first and not any(c.isdigit() for c in tokens[-2] + tokens[-1]):
            continue  # a header row such as 'name,start_frame,end_frame' (not a data row with a bad number)
        name = check_sequence_name(tokens[0], f"{path}: line {number}")
        _once(seen, name, number, path, name, line)
        out.append(_checked_range(name, tokens[1] if len(tokens) == 4 else None, tokens[-2], tokens[-1], "",
                                  f"{path}: line {number}"))
    return out


def read_ranges(path: pathlib.Path) -> list[FrameRange]:
    """Read a start/end frame table: JSON (got-10k style), MATLAB configSeqs*.m, or CSV/text. A sequence
    given twice in one table (within one group) is a DatasetError naming the table, the sequence and both
    lines (a JSON key twice in one object: `read_json`)."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise DatasetError(f"frame-range table {path} is a folder, not a file")
    if not path.is_file():
        raise DatasetError(f"missing frame-range table {path}")
    suffix = path.suffix.lower()
    if suffix == ".json":
        return _ranges_json(path)
    if suffix == ".m":
        return _ranges_matlab(path)
    return _ranges_text(path)


RANGE_FILE_NAMES = ("sequence_ranges.json", "sequence_ranges.csv", "sequence_ranges.txt")


def discover_range_files(*folders: pathlib.Path) -> list[pathlib.Path]:
    """Frame-range tables found in the given folders: sequence_ranges.{json,csv,txt} and configSeqs*.m."""
    found = []
    for folder in folders:
        folder = pathlib.Path(folder)
        if not folder.is_dir():
            continue
        found.extend(sorted(folder.glob("configSeqs*.m")))
        found.extend(folder / n for n in RANGE_FILE_NAMES if (folder / n).is_file())
    seen, unique = set(), []
    for p in found:
        if p.resolve() not in seen:
            seen.add(p.resolve())
            unique.append(p)
    return unique


def resolve_ranges(files: list[pathlib.Path], explicit: pathlib.Path | None, group: str) -> dict[str, FrameRange]:
    """Merge range tables into {sequence: FrameRange}.

    Later files override earlier ones and the explicit file overrides everything; within a file, an
    entry whose group (JSON top-level key or MATLAB variable, e.g. 'UAV20L') matches `group` wins
    over one from another group, and a discovered file whose groups all name other benchmarks adds
    nothing. A sequence that two entries of one file still place after that (two groups, none of them
    `group`; or ungrouped and in `group`) is a DatasetError naming both: the table does not say which.
    """
    wanted = _group_key(group)
    merged: dict[str, FrameRange] = {}
    sources = [(pathlib.Path(p), False) for p in files]
    if explicit is not None:
        sources.append((pathlib.Path(explicit), True))
    for path, is_explicit in sources:
        entries = read_ranges(path)
        groups = {_group_key(e.group) for e in entries if e.group}
        if wanted and wanted in groups:
            entries = [e for e in entries if _group_key(e.group) in ("", wanted)]
        elif not is_explicit and groups and groups <= _KNOWN_GROUPS:
            # a table found next to the data that only describes other benchmarks (configSeqs_UAV20L.m
            # beside UAV123): its entries are not for this dataset
            entries = [e for e in entries if not e.group]
        within: dict[str, FrameRange] = {}
        for e in entries:
            if e.name in within:
                # two groups of one file (or ungrouped and a group) both place it, none chosen by `group`
                first = within[e.name]
                groups_text = " and ".join(f"group {x.group!r}" if x.group else "ungrouped" for x in (first, e))
                raise DatasetError(f"frame-range table {path}: sequence {e.name!r} has two entries ({groups_text}: "
                                   f"{first.start}..{first.end} and {e.start}..{e.end}) and neither is chosen by "
                                   f"the dataset ({group or 'unknown'}); which one is meant? keep one")
            within[e.name] = e
        merged.update(within)
    return merged


_KNOWN_GROUPS = {_group_key(g) for g in (
    "UAV123", "UAV123_10fps", "UAV20L", "UAVDT", "DTB70", "OTB100", "OTB50", "OTB2013", "OTB2015", "TB100", "TB50")}


def range_entry(ranges: pathlib.Path | None, name: str, dataset: str) -> FrameRange | None:
    """The entry for sequence `name` of dataset `dataset` in the frame-range table `ranges` (load_dataset's),
    None without a table or without an entry there."""
    return resolve_ranges([], ranges, dataset).get(name) if ranges is not None else None


def pair_in_order(frames: list[pathlib.Path], count: int, gt_path: pathlib.Path, frame_dir: pathlib.Path,
                  entry: FrameRange | None, *, fewer: str, layout: str = "this format") -> list[pathlib.Path]:
    """The frames of a sequence paired by order (line i, i-th frame): the first `count`, numbered
    without a gap, or, when the frame-range table has an `entry` for the sequence (`range_entry`), its
    frames start..end. `fewer` is the message when there are fewer frames than boxes. One box for
    several frames is a DatasetError (`layout`, e.g. 'the folder format', has no test split that
    publishes the first box alone: a ground truth cut short), unless a range entry with an end frame
    says the sequence is one frame long."""
    if count == 1 and (entry is None or entry.end is None):
        after = list(frames)
        if entry is not None:                   # frames from the start frame on, as select_frames counts them
            numbers = [frame_number(p) for p in after]
            after = ([p for p, k in zip(after, numbers) if k is not None and k >= entry.start]
                     if all(k is not None for k in numbers)
                     else after[entry.start - 1:])
        if len(after) > 1:
            raise DatasetError(f"{gt_path}: one box (1 row) for {len(after)} frames in {frame_dir}, but only a test "
                               f"split publishes the first box alone and {layout} has none: a ground truth cut "
                               f"short? (one row per frame)")
    if entry is not None:
        return select_frames(frames, entry.start, count, f"{gt_path} ({frame_dir}; frames {entry.start}.."
                             f"{entry.end if entry.end is not None else ''} from {entry.source})", entry.end)
    if len(frames) < count:
        check_frame_numbers(frames, f"{gt_path} ({frame_dir})")    # a frame missing says more than a count
        raise DatasetError(fewer)
    chosen = frames[:count]
    check_frame_numbers(chosen, f"{gt_path} ({frame_dir})")
    return chosen


# --------------------------------------------------------------------------- per-frame label files

@dataclasses.dataclass(frozen=True)
class FrameLabel:
    """One kind of per-frame label file: what it is called in messages, the values it may hold (integers)
    and the value that hides a frame's ground truth (None: the label does not hide frames)."""

    what: str
    domain: tuple[int, ...]
    hides: int | None = None
    meaning: str = ""


FLAG = FrameLabel("0/1 per-frame flag", (0, 1), hides=1)
# The one table of label files (the loaders look a file's kind up here, never parse one themselves).
FRAME_LABELS: dict[str, FrameLabel] = {
    "absence.label": FrameLabel("GOT-10k absence flag", (0, 1), hides=1, meaning="1 = target absent"),
    "cover.label": FrameLabel("GOT-10k cover bin", tuple(range(9)), hides=0,
                              meaning="the visible ratio in ninths, 0 = fully covered"),
    "full_occlusion.txt": FrameLabel("LaSOT full-occlusion flag", (0, 1), hides=1, meaning="1 = fully occluded"),
    "out_of_view.txt": FrameLabel("LaSOT out-of-view flag", (0, 1), hides=1, meaning="1 = out of view"),
    ".tag": FrameLabel("VOT per-frame tag", (0, 1), meaning="1 = the frame has the tag"),
}


def _domain_text(domain: tuple[int, ...]) -> str:
    return f"{domain[0]}..{domain[-1]}" if len(domain) > 2 else " or ".join(map(str, domain))


def read_frame_labels(path: pathlib.Path, count: int, kind: FrameLabel = FLAG, *,
                      empty_means: int | None = None) -> np.ndarray:
    """int64[count]: a per-frame label file, one value per line (GOT-10k's absence.label, VOT's .tag)
    or one comma-separated line (LaSOT's full_occlusion.txt), checked by its kind: every value an
    integer of `kind.domain` (1.0 is 1; -1, 2 for a flag, 0.5, NaN are errors) and exactly `count`
    values, one per frame (a short file may be a cut one: what its missing frames hold is unknown).
    `empty_means`: the value of every frame when the file is empty (VOT: the toolkit reads an empty
    tag file as no frame tagged), else an empty file is a short one. DatasetError naming the file."""
    path = pathlib.Path(path)
    if path.is_file() and path.stat().st_size == 0 and empty_means is not None:
        return np.full(count, empty_means, dtype=np.int64)
    rows = read_rows(path) if not path.is_file() or path.stat().st_size else []
    values = np.array([v for row in rows for v in row], dtype=np.float64)
    if np.isnan(values).any():
        raise DatasetError(f"{path}: NaN in a per-frame 0/1 file (value {1 + int(np.argmax(np.isnan(values)))})"
                           if kind.domain == (0, 1) else
                           f"{path}: value {1 + int(np.argmax(np.isnan(values)))} is NaN ({kind.what})")
    bad = [k for k, v in enumerate(values) if not (float(v).is_integer() and int(v) in kind.domain)]
    if bad:
        k = bad[0]
        meaning = f"; {kind.meaning}" if kind.meaning else ""
        raise DatasetError(f"{path}: value {k + 1} is {values[k]:g}; a {kind.what} is {_domain_text(kind.domain)}"
                           f"{meaning} ({len(bad)} value{'s' if len(bad) > 1 else ''} outside)")
    if values.size != count:
        raise DatasetError(f"{path}: {values.size} per-frame values, expected {count} (one per frame)")
    return values.astype(np.int64)


# --------------------------------------------------------------------------- attributes

def normalise_attribute(code: str) -> str:
    """Strip explanations in parentheses and whitespace, runs of inner spaces one space, Unicode NFC (macOS writes
    file names decomposed): 'FOC/OV(NaN rows)' -> 'FOC/OV', 'Scale  Variation' -> 'Scale Variation'."""
    return unicodedata.normalize("NFC", " ".join(re.sub(r"\(.*?\)", "", str(code)).split()))


# the longest file-name-safe form of a code: its plots are attr_<stem>_precision.png (a file name is at most 255
# bytes); the longest codes of the benchmarks are ~20 characters ('Aspect Ratio Change', 'camera_motion')
MAX_ATTRIBUTE_STEM_BYTES = 200


def attribute_file_stem(code: str) -> str:
    """File-name-safe form of an attribute code: its letters, marks (a vowel sign, niqqud) and digits in any
    script, NFKC-normalised, with each run of anything else one '_' ('FOC/OV' -> 'FOC_OV', 'Größe' and 'की'
    stay). '' for a code without a letter or digit."""
    kept = "".join(c if unicodedata.category(c)[0] in "LMN" else "_" for c in unicodedata.normalize("NFKC", code))
    stem = re.sub(r"_+", "_", kept).strip("_")
    return stem if any(unicodedata.category(c)[0] in "LN" for c in stem) else ""


def _attribute_key(code: str) -> str:
    """What tells two attribute codes apart: their file stem's letters and digits, case folded. 'SV', 'sv', 'S-V'
    and 'S.V.' are one key, as are 'FOC/OV', 'FOC_OV' and 'FOCOV'; 'CAFÉ' and 'CAF' are two. Codes with one key
    would be one plot file (or two that a case-insensitive file system takes for one)."""
    return attribute_file_stem(code).replace("_", "").casefold()


def attribute_spelling_problem(attributes: dict[str, tuple[str, ...]]) -> str | None:
    """One line when a dataset's codes ({sequence: codes}) cannot be told apart: two that differ only in case or
    punctuation ('SV' and 'sv', 'FOC/OV' and 'FOC_OV': one attribute or two? Scored as written they would be two
    rows whose plots share a file name), a code without a letter or digit ('?': no file name of its own), or one
    too long for a file name. None when every code has a key of its own."""
    seen: dict[str, dict[str, list[str]]] = {}
    for name, codes in attributes.items():
        for code in codes:
            seen.setdefault(_attribute_key(code), {}).setdefault(code, []).append(name)

    def where(names: list[str]) -> str:
        return f"{len(names)}: {first_few(names)}"
    if "" in seen:
        code, names = next(iter(seen[""].items()))
        return f"attribute code {code!r} ({where(names)}) has no letter or digit: name it, or leave it out"
    for spellings in seen.values():
        code, names = next(iter(spellings.items()))
        if not is_utf8_text(code):      # report.json holds the code; a tag file's name may not be UTF-8
            return f"attribute code '{shown_name(code)}' ({where(names)}) is not UTF-8 text: rename it"
        size = len(attribute_file_stem(code).encode("utf-8"))
        if size > MAX_ATTRIBUTE_STEM_BYTES:
            return (f"attribute code {code[:40]!r}... ({where(names)}) would name its plots' files with {size} "
                    f"bytes, over {MAX_ATTRIBUTE_STEM_BYTES}: shorten it")
        if len(spellings) > 1:
            (a, in_a), (b, in_b) = sorted(spellings.items(), key=lambda kv: (-len(kv[1]), kv[0]))[:2]
            return (f"attribute codes {a!r} ({where(in_a)}) and {b!r} ({where(in_b)}) differ only in case or "
                    f"punctuation: one attribute or two? Spell them alike, or apart")
    return None


# what separates codes in a text that lists them: commas (also full-width and ideographic), semicolons, lines
_CODE_SEPARATORS = re.compile(r"[,;\r\n，、；]+")
# a code holding one of these is another syntax (SV=1, ["OCC", "IV"], {SV}), not a code
_NOT_IN_CODES = re.compile(r"[=\[\]{}\"'`<>|]")


def check_attribute_code(code: str, where: str) -> str:
    """`code` (already `normalise_attribute`d) when it reads as one attribute code, else DatasetError naming
    `where`: a separator inside it (one code or several?), short capitalised words ('SV FM': two codes or one
    name?), another syntax's characters ('SV=1', '["OCC"'), or a number (a 0/1 flag belongs in a vector)."""
    if _CODE_SEPARATORS.search(code):
        raise DatasetError(f"{where}: {code!r} holds a separator: one code or several? Give each code on its own")
    if " " in code and all(re.fullmatch(r"[A-Z0-9]{1,5}", w) for w in code.split()):
        raise DatasetError(f"{where}: {code!r}: several codes, or one attribute named so? Separate codes with "
                           f"commas or lines")
    if _NOT_IN_CODES.search(code):
        raise DatasetError(f"{where}: {code!r} is not a plain code (SV=1, [\"SV\"] and the like are another "
                           f"syntax): list the codes an attribute file holds, comma separated")
    if _is_flag_like(code):
        raise DatasetError(f"{where}: {code!r} is a number, not a code (a 0/1 vector belongs in an attribute file "
                           f"whose order is known)")
    return code


def split_attribute_codes(text: str, where: str) -> tuple[str, ...]:
    """Codes of a text that lists them (an attribute file, attribute_names.txt, meta.json's string), each checked
    by `check_attribute_code`: comment lines ('#', '%') and inline comments dropped, explanations in parentheses
    dropped (a comma inside one separates nothing; an unclosed one ends the list), then split on commas,
    semicolons and lines, so 'Scale Variation, Fast Motion' is two codes. In order; a code listed twice is kept
    twice (an attribute order must not hold one)."""
    parts = [normalise_attribute(t) for t in _CODE_SEPARATORS.split(_without_notes(text))]
    return tuple(check_attribute_code(t, where) for t in parts if t)


def _without_notes(text: str) -> str:
    """What an attribute file lists, without its notes: explanations in parentheses (an unclosed one ends the
    text), then '#' / '%' comments (the shell's and MATLAB's), whole lines or line ends."""
    body = re.sub(r"\(.*?\)", "", text, flags=re.S).split("(", 1)[0]
    return "\n".join(re.split(r"[#%]", line, maxsplit=1)[0] for line in body.splitlines())


ATTRIBUTE_NAMES_FILE = "attribute_names.txt"


def attribute_order(att_dir: pathlib.Path, default: tuple[str, ...]) -> tuple[str, ...]:
    """The order of a dataset's 0/1 attribute vectors: att_dir/attribute_names.txt (one code per line, or comma
    separated) when present, else `default`. DatasetError for a code listed twice (two flag positions would mean
    one attribute)."""
    names_file = att_dir / ATTRIBUTE_NAMES_FILE
    if not names_file.is_file():
        return default
    order = split_attribute_codes(read_text(names_file), str(names_file))
    twice = sorted({t for t in order if order.count(t) > 1})
    if twice:
        raise DatasetError(f"{names_file}: attribute {twice[0]!r} is listed {order.count(twice[0])} times; each "
                           f"position of the 0/1 vectors names one attribute")
    return order


def _is_flag_like(token: str) -> bool:
    """A token that only a 0/1 vector holds: an ASCII number (0.5 and 1e0 too) or true / false. No code is one."""
    return bool(re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", token, re.ASCII)) or \
        token.lower() in ("true", "false")


def read_attribute_file(path: pathlib.Path, order: tuple[str, ...] | None) -> tuple[str, ...]:
    """Attributes of one sequence from a file holding either codes ('SV, FM'; `split_attribute_codes`) or a 0/1
    vector.

    A 0/1 vector is mapped to names by `order` (the dataset's documented attribute order); its length
    must equal len(order) and every flag must be 0 or 1 ('2', '-1', '0.5', 'nan' are errors naming the flag).
    A file mixing numbers and words (a header above a vector, a letter O among the flags) is an error.
    """
    text = read_text(path, "attribute file")
    tokens = [t for t in _SEPARATORS.split(_without_notes(text).strip()) if t]
    if not tokens:
        return ()
    flag_like = [_is_flag_like(t) for t in tokens]
    if not any(flag_like):
        return tuple(dict.fromkeys(split_attribute_codes(text, str(path))))
    if not all(flag_like):
        word = tokens[flag_like.index(False)]
        raise DatasetError(f"{path}: numbers and words mixed ({word!r} beside the flags): a 0/1 attribute vector "
                           f"holds only 0 and 1, a list of codes no numbers")
    if order is None:
        raise DatasetError(f"{path}: 0/1 attribute vector but no attribute order is known for this format")
    if len(tokens) != len(order):
        raise DatasetError(f"{path}: {len(tokens)} attribute flags, expected {len(order)} ({', '.join(order)})")
    def flag(t: str) -> float | None:           # 0.0 or 1.0, else None (2, -1, 0.5, true): every token is flag-like
        value = None if t.lower() in ("true", "false") else float(t)
        return value if value in (0.0, 1.0) else None
    bad = [k for k, t in enumerate(tokens) if flag(t) is None]
    if bad:
        k = bad[0]
        raise DatasetError(f"{path}: attribute flag {k + 1} ({order[k]}) is {tokens[k]}; a 0/1 attribute "
                           f"vector holds only 0 and 1 ({len(bad)} such flag{'s' if len(bad) > 1 else ''})")
    return tuple(name for name, t in zip(order, tokens) if flag(t) == 1.0)


def read_attribute_table(path: pathlib.Path) -> dict[str, tuple[str, ...]]:
    """attributes.json: {sequence: ["SV", "FM", ...]} (an override for any format)."""
    data = read_json(path, "attribute table")
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object {{sequence: [attribute, ...]}}")
    for name, codes in data.items():
        if not isinstance(codes, (list, tuple)):
            raise DatasetError(f"{path}: entry {name!r}: a list of codes such as [\"SV\", \"FM\"], got "
                               f"{type(codes).__name__} {codes!r:.40}")
    for name, codes in data.items():
        odd = [c for c in codes if not isinstance(c, str)]
        if odd:
            raise DatasetError(f"{path}: entry {name!r}: attributes are codes such as \"SV\" (strings), got "
                               f"{odd[0]!r} (a 0/1 vector belongs in an attribute file with a known order)")
    # blank codes ('', '(none)') are no attribute, as in attribute files; every other item one code
    return {str(k): attribute_list(v, f"{path}: entry {k!r}") for k, v in data.items()}


def attribute_list(items: Iterable[str], where: str) -> tuple[str, ...]:
    """The codes of a JSON list of them (attributes.json's entries, meta.json's lists), each item one code
    (`check_attribute_code`), blank ones ('', '(none)') dropped, each once."""
    codes = (normalise_attribute(a) for a in items)
    return tuple(dict.fromkeys(check_attribute_code(c, where) for c in codes if c))
