"""Result files in the got-10k / pysot-toolkit layout.

    OUT/<tracker>/<seq>.txt               one 'x,y,w,h' line per frame, '%.3f', comma separated, in the
                                          DATASET'S own box convention (1-based for OTB/UAV123/DTB70/UAVDT)
    OUT/<tracker>/times/<seq>_time.txt    one per-frame time in seconds per line

    OUT/<tracker>/damaged/<seq>.json      only for a result tracked through damaged frames
                                          (--accept-damaged-frames): which frames, and why (`write_damaged`)

Every file is written through the write guard (`io.outputs`): a staging file in the same folder, flushed,
fsync-ed and read back, recorded in OUT's record, then `os.replace`d over the target, so a crash never
leaves a half-written result that looks complete, and a file jaxstaple did not write is never replaced.
A result is *done* (`is_done`, what a resumed run skips) only when both files are complete: eval
removes an old box file, writes the times, then the boxes last, so an interrupted write, or a box
file that eval did not write (no times file), is never taken for a finished sequence. `read_result` is the one
reader of a result (boxes, times, path) and decides what is well-formed: a wrong number of lines is
`IncompleteResult`, anything else that no writer here produces (not 4 numbers, an infinite or
absurdly large value, a bad times file) `MalformedResult`, both naming file and line.
Functions take a `Sequence` (only .name, .num_frames and .one_based are used); boxes passed in and
returned are 0-based (x, y, w, h) float64[T, 4].
"""
from __future__ import annotations

import contextlib
import dataclasses
import glob
import json
import os
import pathlib
import re
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..datasets._io import frame_number, is_number, read_text, split_row
from ..datasets.sequence import (
    Sequence,
    benchmark_of,
    from_dataset_convention,
    is_path_component,
    to_dataset_convention,
)
from ..io import outputs
from ..io.errors import UserError, is_utf8_text, shown_name
from ..io.outputs import StrPath, file_mode

__all__ = [
    "result_path",
    "external_folders",
    "check_external_names",
    "first_frame_number",
    "init_omitted",
    "INIT_OMIT",
    "times_path",
    "atomic_write_text",
    "atomic_write_bytes",
    "write_boxes",
    "write_times",
    "write_result",
    "check_result_writable",
    "damaged_path",
    "damaged_frames",
    "write_damaged",
    "read_damaged",
    "is_done",
    "read_boxes",
    "read_times",
    "list_trackers",
    "exclusive_out",
    "Result",
    "read_result",
    "IncompleteResult",
    "MalformedResult",
    "OutFolderBusy",
    "read_external_boxes",
    "external_result_file",
    "AmbiguousResultFile",
]

TIMES_DIR = "times"


def _component(text: str, what: str) -> str:
    """`text` when it is one plain path component, else ValueError (it would leave OUT)."""
    text = str(text)
    if not is_path_component(text) or os.sep in text:
        raise ValueError(f"{what} {text!r} cannot name a result file (a plain name is needed, without "
                         f"path separators or '..')")
    return text


def result_path(out: StrPath, tracker: str, seq_name: str) -> pathlib.Path:
    """OUT/<tracker>/<seq>.txt; ValueError when tracker or seq_name would lead outside OUT."""
    return (pathlib.Path(out) / _component(tracker, "tracker name")
            / f"{_component(seq_name, 'sequence name')}.txt")


def times_path(out: StrPath, tracker: str, seq_name: str) -> pathlib.Path:
    """OUT/<tracker>/times/<seq>_time.txt; ValueError when a name would lead outside OUT."""
    return (pathlib.Path(out) / _component(tracker, "tracker name") / TIMES_DIR
            / f"{_component(seq_name, 'sequence name')}_time.txt")


def atomic_write_bytes(path: StrPath, data: bytes, *, root: StrPath | None = None) -> pathlib.Path:
    """Write `data` to `path` atomically through the write guard (`io.outputs.write_bytes`: never over a
    file jaxstaple did not write, staged under a short name, fsync-ed, read back, recorded in `root`'s
    record, default the innermost `outputs.writing_into` folder or the file's own)."""
    return outputs.write_bytes(path, data, root=root)


def atomic_write_text(path: StrPath, text: str, *, root: StrPath | None = None) -> pathlib.Path:
    """Write UTF-8 `text` to `path` atomically (`atomic_write_bytes`)."""
    data = text.encode("utf-8")
    return atomic_write_bytes(path, data) if root is None else atomic_write_bytes(path, data, root=root)


def write_boxes(out: StrPath, tracker: str, seq: Sequence, boxes_xywh: ArrayLike) -> pathlib.Path:
    """Write T 0-based boxes [T, 4] as OUT/<tracker>/<seq>.txt in the dataset's convention."""
    boxes = np.asarray(boxes_xywh, dtype=np.float64)
    if boxes.shape != (seq.num_frames, 4):
        raise ValueError(f"{seq.name}: expected boxes of shape ({seq.num_frames}, 4), got {boxes.shape}")
    native = to_dataset_convention(boxes, seq.one_based)
    text = "".join(f"{x:.3f},{y:.3f},{w:.3f},{h:.3f}\n" for x, y, w, h in native)
    with outputs.writing_into(out):           # recorded in OUT's record
        return atomic_write_text(result_path(out, tracker, seq.name), text)


def write_times(out: StrPath, tracker: str, seq: Sequence, times_s: ArrayLike) -> pathlib.Path:
    """Write T per-frame times in seconds as OUT/<tracker>/times/<seq>_time.txt."""
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if times.shape != (seq.num_frames,):
        raise ValueError(f"{seq.name}: expected {seq.num_frames} frame times, got {times.shape[0]}")
    with outputs.writing_into(out):
        return atomic_write_text(times_path(out, tracker, seq.name), "".join(f"{t:.6f}\n" for t in times))


def check_result_writable(out: StrPath, tracker: str, seq: Sequence) -> None:
    """UserError (one line, naming the file) when writing `seq`'s result would replace a file jaxstaple did
    not write: the box file, the times file or the damaged-frame record (`io.outputs.check_replaceable`)."""
    boxes, times = result_path(out, tracker, seq.name), times_path(out, tracker, seq.name)
    # an older eval tree (no record) is adopted by content only where eval's pair is there: a box file with its
    # times file; one alone (a user's 8 rows of '%.3f' boxes, say) must be in the record to be replaced
    pair = boxes.is_file() and times.is_file()
    for path in (boxes, times):
        outputs.check_replaceable(path, "result file", kind="auto" if pair else None, elsewhere="use another --out")
    outputs.check_replaceable(damaged_path(out, tracker, seq.name), "result file", elsewhere="use another --out")


def write_result(out: StrPath, tracker: str, seq: Sequence, boxes_xywh: ArrayLike, times_s: ArrayLike | None = None,
                 damaged: int = 0) -> pathlib.Path:
    """Write the times (when given), the damaged-frame record (`damaged` > 0 frames tracked although
    damaged: `write_damaged`; otherwise an old record is removed) and then the boxes. An old box file is
    removed first: the box file appears last, so a visible one is complete, and a write cut short in
    between never pairs new times with old boxes (a box file eval did not write, say); `is_done` wants
    both files. Every file is checked first (`check_result_writable`): nothing of the user's is replaced."""
    boxes = np.asarray(boxes_xywh, dtype=np.float64)
    if boxes.shape != (seq.num_frames, 4):           # checked before anything is removed
        raise ValueError(f"{seq.name}: expected boxes of shape ({seq.num_frames}, 4), got {boxes.shape}")
    check_result_writable(out, tracker, seq)
    outputs.remove(result_path(out, tracker, seq.name), "result file")
    if times_s is not None:
        write_times(out, tracker, seq, times_s)
    if damaged:
        write_damaged(out, tracker, seq, int(damaged))
    else:
        outputs.remove(damaged_path(out, tracker, seq.name), "result file")
    return write_boxes(out, tracker, seq, boxes)


# ----------------------------------------------------------------------------- damaged frames accepted

DAMAGED_DIR = "damaged"


def damaged_path(out: StrPath, tracker: str, seq_name: str) -> pathlib.Path:
    """OUT/<tracker>/damaged/<seq>.json: the record of the damaged frames a result was tracked through."""
    return (pathlib.Path(out) / _component(tracker, "tracker name") / DAMAGED_DIR
            / f"{_component(seq_name, 'sequence name')}.json")


def damaged_frames(seq: Sequence) -> list[dict]:
    """[{"index", "file", "why"}] of the frames of `seq` that decode only as damaged (`io.frames.decode_frame`
    with accept_damaged: its one definition of damaged), 0-based indices."""
    from ..io.frames import decode_frame, is_complete_image
    found = []
    for i, path in enumerate(seq.frame_paths):
        try:
            _, damaged = decode_frame(path, rgb=False, accept_damaged=True)
        except Exception:           # the run read it; a file gone since is not this record's business
            continue
        if damaged:
            try:
                whole = is_complete_image(pathlib.Path(path).read_bytes())
            except OSError:
                whole = True
            why = ("the file ends before the image does" if not whole
                   else "the decoder reported damaged image data")
            found.append({"index": i, "file": str(path), "why": why})
    return found


def write_damaged(out: StrPath, tracker: str, seq: Sequence, count: int) -> pathlib.Path:
    """Write OUT/<tracker>/damaged/<seq>.json: {"sequence", "tracker", "count": frames tracked although
    damaged (the run's own count), "frames": `damaged_frames(seq)`, "accepted_by": the flag}."""
    record = {"sequence": seq.name, "tracker": tracker, "count": int(count), "frames": damaged_frames(seq),
              "accepted_by": "--accept-damaged-frames"}
    with outputs.writing_into(out):
        return atomic_write_text(damaged_path(out, tracker, seq.name), json.dumps(record, indent=1) + "\n")


def read_damaged(out: StrPath, tracker: str, seq_name: str) -> dict | None:
    """The damaged-frame record of a result (`write_damaged`), or None when there is none (or it does not
    read as one: then {"count": None, "frames": []}, so that a strict rerun still redoes the result)."""
    path = damaged_path(out, tracker, seq_name)
    if not path.is_file():
        return None
    try:
        record = json.loads(read_text(path))
        if isinstance(record, dict) and isinstance(record.get("frames"), list):
            return record
    except ValueError:
        pass
    return {"count": None, "frames": []}


# beyond 2**53 a float64 no longer holds every whole pixel, and products of such values (areas, squared
# centre distances) stay far from overflow: anything larger is not a coordinate any writer produced
MAX_ABS_VALUE = float(2 ** 53)


class IncompleteResult(ValueError):
    """A result file that holds well-formed rows, but not one per frame (or none)."""


class MalformedResult(UserError):
    """A result or times file that no writer produces: its message names the file and the line."""


class AmbiguousResultFile(UserError):
    """Several files in a folder of another tracker's results are spellings of one sequence (bag.txt and
    Bag.txt): which one is meant cannot be told, so the whole command refuses (never one taken silently)."""


def _foreign_row_hint(tokens: list[str]) -> str:
    """What a row of another format looks like, for the refusal of a row that is not 4 values: a VOT toolkit
    trajectory's frame code (1: initialised, 2: failure, 0: skipped), or VOT's 8-value polygon."""
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        return ""
    if len(values) == 1 and values[0] in (0.0, 1.0, 2.0):
        return " (a VOT-toolkit trajectory's frame code 0 / 1 / 2, not a box: give x,y,w,h rows, one per frame)"
    if len(values) == 8:
        return " (a polygon x1,y1,...,x4,y4, as VOT writes: give its x,y,w,h bounding box, one row per frame)"
    return ""


def _read_table(path: pathlib.Path, width: int) -> np.ndarray:
    lines = read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    out = np.empty((len(lines), width), dtype=np.float64)
    for i, line in enumerate(lines):
        # the ground truth's row rules (one separator kind, no empty value), so a result row is never read
        # differently from a gt row: '10,,20,30,40' is not 4 values, '51,5;47,0' not comma-free numbers
        tokens, _ = split_row(line, path, i + 1)
        if len(tokens) != width:
            hint = _foreign_row_hint(tokens) if width == 4 else ""
            raise ValueError(f"{path}: line {i + 1} has {len(tokens)} values, expected {width}{hint}")
        if not all(is_number(t) for t in tokens):
            raise ValueError(f"{path}: line {i + 1}: cannot parse {line.strip()[:60]!r}")
        out[i] = [float(t) for t in tokens]
        if np.isinf(out[i]).any():
            raise ValueError(f"{path}: line {i + 1}: infinite value (a number too large, or 'inf')")
        if (np.abs(out[i]) > MAX_ABS_VALUE).any():
            raise ValueError(f"{path}: line {i + 1}: value {np.nanmax(np.abs(out[i])):.3g} is beyond "
                             f"{MAX_ABS_VALUE:.3g}, not a pixel coordinate")
    return out


def _check_times(path: pathlib.Path, times: np.ndarray, num_frames: int) -> None:
    """ValueError unless `times` holds one finite, non-negative number per frame."""
    if times.shape[0] != num_frames:
        raise ValueError(f"{path}: {times.shape[0]} lines, expected {num_frames} (one time per frame)")
    bad = np.flatnonzero(~(times >= 0))             # NaN too
    if bad.size:
        raise ValueError(f"{path}: line {int(bad[0]) + 1}: time {times[bad[0]]:g} is not a duration in "
                         f"seconds (a finite number >= 0)")


@dataclasses.dataclass(frozen=True)
class Result:
    """One tracker's validated result for one sequence: 0-based boxes float64[T, 4] (NaN rows: no box),
    the per-frame times float64[T] in seconds (None without a times file), and the box file's path.
    `written_by_eval`: both files are there, as eval writes them (`is_done`)."""
    boxes: np.ndarray
    times: np.ndarray | None
    path: pathlib.Path

    @property
    def written_by_eval(self) -> bool:
        return self.times is not None


def _read_box_file(path: pathlib.Path, seq: Sequence) -> np.ndarray:
    """The rows of a box file in the file's convention; MalformedResult / IncompleteResult."""
    try:
        boxes = _read_table(path, 4)        # a DatasetError (unreadable, not UTF-8) is a ValueError too
    except ValueError as exc:
        raise MalformedResult(" ".join(str(exc).split())) from None
    if boxes.shape[0] != seq.num_frames:
        raise IncompleteResult(f"{path}: {boxes.shape[0]} lines, expected {seq.num_frames} (one per frame)")
    return boxes


def read_result(out: StrPath, tracker: str, seq: Sequence) -> Result:
    """The result of `tracker` for `seq` under OUT, validated: FileNotFoundError when there is no box
    file, IncompleteResult when it does not hold one line per frame, MalformedResult (naming the file
    and line) when a line is not 4 numbers, a value is infinite or beyond MAX_ABS_VALUE, or the times
    file (optional) is not one finite duration >= 0 per frame. Negative sizes are read as they are
    (the metrics count them as empty boxes)."""
    path = result_path(out, tracker, seq.name)
    if not path.is_file():
        raise FileNotFoundError(f"missing result file {path}")
    boxes = _read_box_file(path, seq)
    tpath = times_path(out, tracker, seq.name)
    times = None
    if tpath.exists():
        try:
            times = _read_table(tpath, 1)[:, 0]
            _check_times(tpath, times, seq.num_frames)
        except ValueError as exc:
            raise MalformedResult(f"times file {' '.join(str(exc).split())}") from None
    return Result(from_dataset_convention(boxes, seq.one_based), times, path)


def read_boxes(out: StrPath, tracker: str, seq: Sequence) -> np.ndarray:
    """0-based boxes float64[T, 4] from OUT/<tracker>/<seq>.txt (commas, tabs or spaces accepted).

    Raises FileNotFoundError when the file is missing and ValueError when it does not hold exactly
    T well-formed 4-value lines (`read_result`'s rules for the box file).
    """
    path = result_path(out, tracker, seq.name)
    if not path.is_file():
        raise FileNotFoundError(f"missing result file {path}")
    return from_dataset_convention(_read_box_file(path, seq), seq.one_based)


def read_times(out: StrPath, tracker: str, seq: Sequence) -> np.ndarray | None:
    """Per-frame times float64[T] from OUT/<tracker>/times/<seq>_time.txt, or None when absent or
    not exactly T finite durations >= 0."""
    path = times_path(out, tracker, seq.name)
    if not path.is_file():
        return None
    try:
        times = _read_table(path, 1)[:, 0]
        _check_times(path, times, seq.num_frames)
    except ValueError:
        return None
    return times


def is_done(out: StrPath, tracker: str, seq: Sequence, accept_damaged: bool = False) -> bool:
    """Whether eval finished `seq` for `tracker`: a well-formed box file of one line per frame AND
    its times file (`write_result`), so a box file from elsewhere, or a write cut short, is redone.
    A result tracked through damaged frames (a damaged-frame record beside it) is done only for a run
    that accepts them too: a strict run tracks the sequence again (and fails it while a frame is still
    damaged, the accepted result kept as it was)."""
    try:
        done = read_result(out, tracker, seq).written_by_eval
    except (OSError, ValueError):
        return False
    return done and (accept_damaged or not damaged_path(out, tracker, seq.name).exists())


def _reads_as_boxes(path: pathlib.Path) -> bool:
    """Whether a .txt file's first non-empty line is 4 numbers (a result's first box), read leniently."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                if line.strip():
                    values, _ = split_row(line, path, number)
                    return len(values) == 4 and all(is_number(v) for v in values)
    except (OSError, ValueError):
        return False
    return False


def list_trackers(out: StrPath) -> list[str]:
    """Tracker folders of OUT: sub-folders holding at least one .txt result (plots/ and hidden ones excluded).
    A plots/ that holds result files (.txt whose first row is 4 numbers) is a UserError: it is the report's own
    folder, and a tracker of that name would be neither scored nor said to be left out (its plots written among
    its results)."""
    out = pathlib.Path(out)
    if not out.is_dir():
        return []
    if (out / "plots").is_dir() and any(_reads_as_boxes(p) for p in (out / "plots").glob("*.txt")):
        raise UserError(f"{out / 'plots'} holds result files (*.txt), but plots/ is the report's own folder: a "
                        f"tracker cannot be named 'plots'; rename that folder")
    folders = sorted(d for d in out.iterdir() if d.is_dir() and not d.name.startswith(".") and d.name != "plots"
                     and any(p.suffix.lower() == ".txt" for p in d.iterdir()))   # a.TXT too: said, never dropped
    for d in folders:                      # report.json and report.md name trackers: a name they can hold
        if not is_utf8_text(d.name):
            raise UserError(f"tracker folder {shown_name(str(d))} has a name that is not UTF-8 text; rename it")
    return [d.name for d in folders]


def nested_result_folders(out: StrPath) -> dict[str, str]:
    """{folder: where its .txt files lie} for the folders of OUT that are no tracker (no .txt of their own) but
    hold .txt files one level down, other than times/ (a pytracking layout OUT/<name>/default/*.txt): the report
    leaves them out, and says so. OUT's own folders (plots/, export/, hidden ones) are not counted."""
    out = pathlib.Path(out)
    found: dict[str, str] = {}
    for d in sorted(out.iterdir()) if out.is_dir() else []:
        if not d.is_dir() or d.name.startswith(".") or d.name in ("plots", "export") or \
                any(p.suffix.lower() == ".txt" for p in d.iterdir()):
            continue
        subs = [sub for sub in sorted(d.iterdir()) if sub.is_dir() and sub.name != TIMES_DIR
                and any(p.suffix.lower() == ".txt" for p in sub.iterdir())]
        if subs:
            found[shown_name(d.name)] = shown_name(f"{d.name}/{subs[0].name}/")
    return found


LOCK_FILE = ".jaxstaple-eval.lock"


class OutFolderBusy(UserError):
    """Another `jaxstaple eval` holds the results folder."""


@contextlib.contextmanager
def exclusive_out(out: StrPath) -> Iterator[pathlib.Path]:
    """Hold OUT for one run: a second run on the same folder raises OutFolderBusy (one line) instead
    of redoing the sequences the first is tracking. The lock is an flock on OUT/.jaxstaple-eval.lock,
    released by the kernel when the process ends, however it ends (kill -9 included)."""
    out = pathlib.Path(out)
    try:
        import fcntl
    except ImportError:       # no flock on this platform: no protection, as before
        yield out
        return
    path = out / LOCK_FILE
    if path.is_symlink():     # its process id would be written through it, into a file of the user's elsewhere
        raise UserError(f"{path} is a symbolic link (to {os.readlink(path)}), not jaxstaple's lock file: "
                        f"remove the link")
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), file_mode())
    except OSError as exc:    # a full disk, a read-only OUT: say which file and why
        raise UserError(f"cannot create the lock file {path}: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "?"
            raise OutFolderBusy(f"another jaxstaple eval (pid {holder}) is writing to {out}; wait for it "
                                f"to finish (a rerun then resumes) or use another --out") from None
        except OSError as exc:
            raise UserError(f"cannot lock {path}: {exc.strerror or exc}") from None
        shared = outputs.shared_file(path)     # its pid would be written into the other names' file too
        if shared:
            raise UserError(f"the lock file {path} {shared}")
        held = os.pread(fd, 4096, 0)
        if held.strip() and not held.strip().isdigit():   # the name is reserved, but this file is not our lock
            raise UserError(f"{path} exists and is not jaxstaple's lock file (it holds more than a process id): "
                            f"move or delete it, or use another --out")
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode("ascii"), 0)
        except OSError as exc:        # ENOSPC here has no file name of its own
            raise UserError(f"cannot write the lock file {path}: {exc.strerror or exc}") from None
        yield out
    finally:
        os.close(fd)          # releases the flock


# ----------------------------------------------------------------------------- other trackers' published results

# sequences that other toolkits name after a target index got-10k's naming drops (OTB's Human4 is
# the second target of its video: groundtruth_rect.2.txt)
_EXTERNAL_ALIASES = {"human4": ("human4_2",)}


def _external_key(name: str) -> str:
    """Spelling-insensitive key of a sequence name: case, '-', '_', '.', spaces and a 'uav_' prefix
    (pytracking's UAV123 names) do not matter: Jogging-1, Jogging_1, jogging.1 and uav_bike1 / bike1 match."""
    key = re.sub(r"[-_.\s]+", "_", str(name).strip().lower())
    return key[4:] if key.startswith("uav_") and len(key) > 4 else key


def check_external_names(seq_names: Iterable[str]) -> None:
    """Refuse (AmbiguousResultFile, one line) sequences that `_external_key` and its aliases cannot tell apart
    (Jogging.1 and a folder named Jogging_1; Human4 and Human4_2): another tracker's file for one of them would
    be scored for both."""
    first: dict[str, str] = {}
    for name in seq_names:
        key = _external_key(name)
        # a sequence answers to its key and its aliases (Human4 to pysot's Human4-2): any shared one is doubt
        for k in (key, *_EXTERNAL_ALIASES.get(key, ())):
            if k in first and first[k] != name:
                raise AmbiguousResultFile(f"--include: sequences {first[k]!r} and {name!r} are one name to its "
                                          f"spelling-insensitive match (case, '-', '_', '.' do not count; Human4 "
                                          f"is also Human4-2), so one published file would be scored for both: "
                                          f"rename one")
            first.setdefault(k, name)


def unmatched_result_files(folder: StrPath, seq_names: Iterable[str], *, external: bool = False,
                           failed: Iterable[str] = ()) -> list[str]:
    """The result-like files of a tracker's folder that are the result of none of `seq_names`, sorted (names as
    `shown_name` writes them): jaxstaple's results are <seq>.txt exactly; another tracker's (`external`, an
    --include folder) match in the spelling-insensitive form of `external_result_file` (Jogging_1.txt is
    Jogging.1's, Human4-2.txt Human4's), and its <seq>_time.txt (pytracking's times) belong to <seq>. A video
    that failed to load (`failed`) owns its OTB targets' results (Jogging.1.txt). A '.TXT' or '.Txt' file is
    never read: always listed. Hidden files (a staging file, macOS's ._a.txt) are not results: never listed."""
    names = set(seq_names) | set(failed)
    videos = set(failed)

    def key_set(values: Iterable[str]) -> set[str]:
        keys = {_external_key(n) for n in values}
        return keys | {a for k in list(keys) for a in _EXTERNAL_ALIASES.get(k, ())}
    keys, video_keys = key_set(names), key_set(videos)

    def belongs(stem: str) -> bool:
        target_of = re.sub(r"\.\d+$", "", stem)             # Jogging.1 -> Jogging: only a failed video's
        if not external:
            return stem in names or (target_of != stem and target_of in videos)
        if stem.lower().endswith("_time"):
            stem = stem[:-len("_time")]
        target_of = re.sub(r"[-_.]\d+$", "", stem)
        return _external_key(stem) in keys or (target_of != stem and _external_key(target_of) in video_keys)
    found = [p for p in pathlib.Path(folder).iterdir()
             if p.suffix.lower() == ".txt" and not p.name.startswith(".") and p.is_file()]
    return sorted((shown_name(p.name) for p in found if p.suffix != ".txt" or not belongs(p.stem)), key=str.lower)


def first_frame_number(seq: Sequence) -> int:
    """The number in the file name of a sequence's first frame (0001.jpg -> 1, David's 0300.jpg -> 300); 1
    when it has none."""
    n = frame_number(pathlib.Path(seq.frame_paths[0])) if seq.frame_paths else None
    return int(n) if n is not None else 1


# OTB sequences that pysot-toolkit and pytracking start after the annotation's first frame (the OTB toolkit's
# `initOmit`: pysot's OTB100.json holds Tiger1's 349 frames from frame 6, pytracking's otbdataset.py builds it
# from frame 6 and ground-truth row 5 on; both compare row k with frame k + 6): an export of all 354 rows would
# be scored 5 frames out of step. Those exports leave the rows of frames 1-5 out.
INIT_OMIT = {"Tiger1": 5}


def init_omitted(seq: Sequence) -> int:
    """How many leading rows pysot and pytracking leave out of this sequence: OTB's Tiger1 the rows of its frames
    numbered 1-5 (all 5 for the download's 0001.jpg on; none for a copy that already starts on frame 6); else 0.
    A copy starting after frame 6 cannot be lined up with their frames: UserError."""
    omit = INIT_OMIT.get(seq.name, 0) if benchmark_of(seq.dataset) == "OTB" else 0
    if not omit:
        return 0
    first = first_frame_number(seq)
    if first > omit + 1:
        raise UserError(f"{seq.name} starts on frame {first}, and pysot / pytracking score it from frame {omit + 1} "
                        f"on: its rows cannot be lined up with theirs")
    return omit + 1 - first


def external_result_file(folder: StrPath, seq_name: str) -> pathlib.Path:
    """The result file of `seq_name` in a folder of another tracker's raw results.

    Tried: <seq>.txt and any *.txt whose name matches it in spelling-insensitive form
    (`_external_key`: Jogging-1 / Jogging_1 / jogging_1 for Jogging.1, uav_car1_1 for car1_1,
    Human4-2 / Human4_2 for Human4); then <seq>/<seq>_001.txt (the GOT-10k / VOT layout).
    Raises FileNotFoundError naming the folder and the sequence when none exists, ValueError when
    several spellings of the same sequence are there (which one is meant cannot be told).
    """
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"results folder {folder} does not exist")
    exact = folder / f"{_component(seq_name, 'sequence name')}.txt"
    wanted = {_external_key(seq_name)} | set(_EXTERNAL_ALIASES.get(_external_key(seq_name), ()))
    # the exact name is not taken before the other spellings are looked at: bag.txt beside Bag.txt is two
    # trackers' worth of doubt, not a preference (the docs call it an error)
    matches = sorted(p for p in folder.glob("*.txt") if p.is_file() and _external_key(p.stem) in wanted)
    if exact.is_file() and not any(p.name == exact.name for p in matches):
        matches = sorted(matches + [exact])   # an exact name the glob does not list (a case-folding file system)
    if len(matches) > 1 and exact.is_file() and all(p.samefile(exact) for p in matches):
        return exact                           # one file seen under several names (case-insensitive file system)
    if len(matches) > 1:
        raise AmbiguousResultFile(f"{folder}: several result files for sequence {seq_name!r}: "
                         f"{', '.join(p.name for p in matches)}")
    if matches:
        return exact if exact.is_file() else matches[0]
    for sub in [folder / seq_name] + sorted(d for d in folder.iterdir() if d.is_dir()
                                            and _external_key(d.name) in wanted and d.name != seq_name):
        nested = sorted(sub.glob(f"{glob.escape(sub.name)}_001.txt")) if sub.is_dir() else []
        if nested:
            return nested[0]
    raise FileNotFoundError(f"{folder}: no result file for sequence {seq_name!r} (tried {exact.name} and "
                            f"its spellings with '-', '_', '.', any case, a 'uav_' prefix)")


def read_external_boxes(path_folder: StrPath, seq: Sequence, *, one_based: bool | None = None) -> np.ndarray:
    """0-based boxes float64[T, 4] of `seq` from another tracker's published raw results.

    path_folder: a folder of <seq>.txt files (one 'x,y,w,h' row per frame; values separated by
    commas, tabs, spaces or a mix; 'NaN' rows allowed; the file found by `external_result_file`).
    Convention: the dataset's own (seq.one_based): published OTB / UAV123 / DTB70 / UAVDT results
    are 1-based MATLAB boxes like the datasets' ground truth (the OTB and UAV123 toolkits score them
    against it as they are), VOT / GOT-10k / TrackingNet results 0-based. `one_based` overrides it.
    Raises FileNotFoundError when there is no file for the sequence, ValueError naming the file (and
    the line) when a row does not hold 4 numbers, a value is infinite or beyond MAX_ABS_VALUE, or the file does not hold
    exactly T rows.
    """
    path = external_result_file(path_folder, seq.name)
    boxes = _read_table(path, 4)        # a DatasetError (unreadable, not UTF-8) is a ValueError too
    if boxes.shape[0] != seq.num_frames:
        try:
            omit = init_omitted(seq)
        except UserError:               # a copy starting after the toolkits' first frame: no hint to give
            omit = 0
        hint = (f"; pysot's and pytracking's {seq.name} start {omit} frames later (the OTB toolkit's initOmit): put "
                f"{omit} NaN rows in front, scored as misses" if omit and boxes.shape[0] == seq.num_frames - omit
                else "")
        lines = f"{boxes.shape[0]} line{'' if boxes.shape[0] == 1 else 's'}"
        raise ValueError(f"{path}: {lines}, expected {seq.num_frames} (one per frame of "
                         f"{seq.name}{hint})")
    return from_dataset_convention(boxes, seq.one_based if one_based is None else bool(one_based))


def external_folders(include: Mapping[str, Any] | Iterable[str] | str | None) -> dict[str, pathlib.Path]:
    """`--include` values ('NAME=PATH', or a {name: path} dict) -> {name: folder}; ValueError (one line)
    for a malformed value, a missing folder or a NAME given twice."""
    if not include:
        return {}
    items = list(include.items()) if isinstance(include, dict) else []
    if not isinstance(include, dict):
        for value in ([include] if isinstance(include, str) else include):
            name, sep, path = str(value).partition("=")
            if not sep or not name.strip() or not path.strip():
                raise ValueError(f"--include takes NAME=PATH (a tracker name and a folder of <seq>.txt), got {value!r}")
            items.append((name.strip(), path.strip()))
    out: dict[str, pathlib.Path] = {}
    for name, path in items:
        result_path(".", name, "x")        # a plain name, as for any tracker
        if not is_utf8_text(name):         # report.json names it
            raise ValueError(f"--include {shown_name(name)}=...: the name is not UTF-8 text")
        if name in out:                    # never the last one silently: which folder is NAME?
            raise ValueError(f"--include {name}= is given twice ({out[name]} and {path}); give each folder "
                             f"its own name")
        folder = pathlib.Path(path)
        if not folder.is_dir():
            what = "is a file, not a folder of <seq>.txt" if folder.exists() else "no such folder"
            raise ValueError(f"--include {name}={path}: {what}")
        out[name] = folder
    return out
