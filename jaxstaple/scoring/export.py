"""`jaxstaple export OUT --to TARGET --root ROOT`: result files in the layout other toolkits read.

    jaxstaple export OUT --to pysot|pytracking|got10k|uav123-mat|vot|lasot|trackingnet --root ROOT
                     [--format auto] [--dest DEST] [--trackers a,b] [--dataset-name NAME] [--zip]

    export_results("out", "/data/GOT-10k/test", "got10k", ExportOptions(zip=True))

OUT/<tracker>/<seq>.txt (and times/<seq>_time.txt) are read through `scoring.results` (complete files
only; in the dataset's own box convention) and written under DEST (default OUT/export/<target>):

| target | layout under DEST | names | separator | a frame without a box (NaN row) |
|---|---|---|---|---|
| pysot | `<DATASET>/<tracker>/<seq>.txt`; OTB Tiger1 without its first 5 rows (its `initOmit`) | OTB `Jogging.1` -> `Jogging-1`, `Human4` -> `Human4-2` | `,` | `nan,nan,nan,nan` (pysot parses it with float(); IoU NaN > t is false: a miss) |
| pytracking | `<tracker>/<param>/<seq>.txt`, `<seq>_time.txt`; OTB Tiger1 without its first 5 rows (pytracking's `initOmit`, a note says so) | OTB `Jogging_1`, `Human4_2`; UAV123 family `uav_<seq>` | tab | `0 0 0 0` (pytracking raises on NaN; it replaces a zero-size box by the previous one) |
| got10k | `<DATASET>/<tracker>/<seq>.txt`, `times/<seq>_time.txt`; GOT-10k: `GOT-10k/<tracker>/<seq>/<seq>_001.txt`, `<seq>_time.txt`; VOT: `<DATASET>/<tracker>/unsupervised/<seq>/<seq>_001.txt` | got-10k's (jaxstaple's own) | `,` | `nan` rows (OTB/UAV123/DTB70 experiments), `0,0,0,0` for GOT-10k (a NaN would make the AO NaN) |
| uav123-mat | `results_OPE/<seq>_<tracker>.mat` (`results{1}`: res, type 'rect', fps, len, annoBegin, startFrame) | as loaded | - | NaN (the MATLAB toolkit puts the previous box there) |
| vot | `<tracker>/unsupervised/<seq>/<seq>_001.txt` (line 1: `1`, the initialisation), `<seq>_time.txt`, `<seq>_001_time.value`; boxes 0-based (VOT's convention, `vot_boxes`) | as loaded | `,` | `0` (the VOT toolkit's special code for an unknown region) |
| lasot | `<tracker>_tracking_result/<seq>.txt` (the LaSOT MATLAB toolkit's `tracking_results/`) | as loaded | `,` | `0,0,0,0` |
| trackingnet | `<tracker>/<seq>.txt` | as loaded | `,` | `0,0,0,0` |

Boxes keep the dataset's own convention, which is what each toolkit compares with the ground truth
it reads from the dataset's files (1-based for OTB / UAV123 / DTB70 / UAVDT / LaSOT / VisDrone, 0-based
for VOT / GOT-10k / TrackingNet), except `--to vot`: the VOT toolkit and jaxstaple-trax work 0-based
whatever the dataset, so a 1-based dataset's boxes are shifted by -1 px and the export says so (a note).
`--zip` (got10k on GOT-10k sequences, trackingnet) also packs the
server zip: `GOT-10k/<tracker>.zip` holding `<seq>/<seq>_001.txt` and `<seq>_time.txt`, and
`<tracker>.zip` holding `<seq>.txt`, both with the sequence entries at the top of the archive; a zip
holds exactly the files this export wrote (not what an earlier export left in DEST), and is packed only
whole: a tracker without a complete result for a sequence (or a sequence that did not load) gets no zip, a
`note:` saying which, and the CLI exits 1 (a server scores a submission whole; the folder export is written,
a local toolkit can score it). An export into a DEST that holds an earlier one is refused (one line, nothing
written) when a tracker folder of this layout holds result files this export does not write (an earlier
export's sequences that this one lacks: a toolkit reading the folder would score two runs as one tracker);
files it writes again are replaced as before (`_refuse_strays`).
Every file is written through the write guard (`io.outputs`, via `results.atomic_write_text` /
`atomic_write_bytes`): atomically, recorded in DEST's record, and never over a file jaxstaple did not
write (a file of the user's that carries an export's name is refused, naming it). DEST may not be inside
ROOT, nor be
OUT itself nor lie inside one of OUT's tracker folders, and no file is written where it would replace
or add to OUT's results (a report would rank it); --dataset-name and --param are plain folder names.
"""
from __future__ import annotations

import dataclasses
import io
import os
import pathlib
import re
import zipfile
from collections.abc import Callable, Iterable
from collections.abc import Sequence as Seq
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..datasets import load_dataset
from ..datasets.otb import split_copy_of
from ..datasets.sequence import (
    Sequence,
    benchmark_of,
    dataset_is_one_based,
    from_dataset_convention,
    is_path_component,
    label_key,
    to_dataset_convention,
)
from ..io import outputs
from ..io.errors import UserError, first_few
from ..io.outputs import StrPath
from ..io.staging import dangling_link
from .results import (
    IncompleteResult,
    atomic_write_bytes,
    atomic_write_text,
    first_frame_number,
    init_omitted,
    list_trackers,
    read_result,
    result_path,
)

__all__ = ["TARGETS", "ExportOptions", "ExportSummary", "TrackerExport", "export_results", "pack_zip", "pysot_name",
           "pytracking_name", "got10k_name", "toolkit_dataset_name", "top_folders"]

TARGETS = ("pysot", "pytracking", "got10k", "uav123-mat", "vot", "lasot", "trackingnet")
EXPORT_DIR = "export"

# what each toolkit calls the dataset folder of its results (got10k: ExperimentOTB(version=2015) -> OTB2015)
# the toolkits' dataset folders, by `label_key` of the label (so 'OTB-2015', 'otb100' and 'TB-100' alike);
# got10k names an OTB experiment 'OTB' + its version (2013, 2015, 'tb50', 'tb100'); pysot knows OTB100 only
_GOT10K_DATASET = {"otb100": "OTB2015", "otb2015": "OTB2015", "tb100": "OTB2015", "otb2013": "OTB2013",
                   "tb50": "OTBtb50", "otb50": "OTBtb50", "uav123": "UAV123", "uav20l": "UAV20L", "dtb70": "DTB70",
                   "got10k": "GOT-10k", "lasot": "LaSOT"}
_PYSOT_DATASET = {"otb100": "OTB100", "otb2015": "OTB100", "tb100": "OTB100", "uav123": "UAV123", "uav20l": "UAV20L",
                  "lasot": "LaSOT", "dtb70": "DTB70"}


@dataclasses.dataclass(frozen=True)
class ExportOptions:
    """What an export writes and where.

    dest: the folder written (default OUT/export/<target>); trackers: names or 'a,b' (default every
    tracker of OUT); format, ranges, one_based: the dataset, as for `load_dataset`; dataset_name: the
    toolkit's dataset folder (`toolkit_dataset_name`); zip: also pack the server zip (got10k on GOT-10k
    sequences, trackingnet); param: pytracking's parameter folder."""

    dest: Any = None
    trackers: Seq[str] | str | None = None
    format: str = "auto"
    dataset_name: str | None = None
    zip: bool = False
    param: str = "default"
    ranges: Any = None
    one_based: bool | None = None


Guard = Callable[[pathlib.Path], pathlib.Path]


class _Layout(NamedTuple):
    """Where and how one export writes: the target's layout under `dest`, the toolkit's dataset folder
    (None: by label), pytracking's parameter folder, and the guard every path passes before it is written."""

    target: str
    dest: pathlib.Path
    dataset_name: str | None
    param: str
    guard: Guard
    dry: bool = False       # check every path as the write would (`outputs.check_write`), write nothing

    def put(self, path: pathlib.Path, data: str | bytes) -> pathlib.Path:
        """Write `data` (text as UTF-8) at `path` after the guard, or with `dry` only check that it could be."""
        path = self.guard(path)
        if self.dry:
            return outputs.check_write(path)
        return atomic_write_text(path, data) if isinstance(data, str) else atomic_write_bytes(path, data)


def _is_otb(seq: Sequence) -> bool:
    return benchmark_of(seq.dataset) == "OTB"


def _otb_target_name(name: str, sep: str) -> str:
    """An OTB target's name with the toolkit's separator: `<video>.<k>` (jaxstaple's) and the copies of a
    multi-target video's targets (Jogging-1, Skating2_2: `otb.split_copy_of`) as `<video><sep><k>`; a user's own
    video named car_1 stays car_1."""
    split = split_copy_of(name)
    if split:
        return f"{split[0]}{sep}{split[1]}"
    return re.sub(r"\.(\d+)$", rf"{sep}\1", name)


def pysot_name(seq: Sequence) -> str:
    """pysot-toolkit's name of a sequence: OTB targets `Jogging-1`, `Skating2-2`, and `Human4-2`
    (the second target of Human4, the only annotated one); others unchanged."""
    if _is_otb(seq):
        if seq.name == "Human4":
            return "Human4-2"
        return _otb_target_name(seq.name, "-")           # Jogging.1, or a copy split as Jogging_1
    return seq.name


def got10k_name(seq: Sequence) -> str:
    """got10k's name of an OTB target split into a folder of its own (pysot's Jogging-1, pytracking's Jogging_1
    -> Jogging.1; Human4-2 -> Human4, the only annotated target); others unchanged."""
    if _is_otb(seq):
        if seq.name in ("Human4-2", "Human4_2"):
            return "Human4"
        return _otb_target_name(seq.name, ".")
    return seq.name


def pytracking_name(seq: Sequence) -> str:
    """pytracking's name of a sequence: OTB `Jogging_1`, `Human4_2`; the UAV123 family `uav_<name>`
    (its uavdataset.py); others unchanged."""
    if _is_otb(seq):
        if seq.name == "Human4":
            return "Human4_2"
        return _otb_target_name(seq.name, "_")           # Jogging.1, or a copy split as Jogging-1
    if label_key(seq.dataset).startswith(("uav123", "uav20l")):
        return f"uav_{seq.name}"
    return seq.name


def toolkit_dataset_name(seq: Sequence, target: str, override: str | None = None) -> str:
    """The dataset folder a toolkit expects (`results/<DATASET>/`): --dataset-name, else a known
    mapping of the sequence's dataset label, else the label itself."""
    if override:
        return override
    table = _GOT10K_DATASET if target == "got10k" else _PYSOT_DATASET
    name = table.get(label_key(seq.dataset), seq.dataset or "unknown")
    if target == "got10k" and benchmark_of(seq.dataset) == "GOT-10k":
        name = "GOT-10k"        # another spelling of the label ('GOT10k'): the toolkit's results/GOT-10k/
    if not (is_path_component(name) and name.strip() == name):   # a label of '../x' or '/abs' would leave DEST
        raise UserError(f"sequence {seq.name}'s dataset label {seq.dataset!r} is not a plain folder name (no '/', "
                        f"'\\' or '..'), and --to {target} names a folder after it: give --dataset-name NAME")
    return name


def _rows(boxes: np.ndarray, sep: str, nan_row: str | None, fmt: str = "%.3f") -> str:
    lines = []
    for row in boxes:
        if nan_row is not None and np.isnan(row).any():
            lines.append(nan_row)
        else:
            lines.append(sep.join(fmt % v for v in row))
    return "\n".join(lines) + "\n"


def _times_text(times: ArrayLike, fmt: str = "%.8f") -> str:
    return "".join(fmt % t + "\n" for t in np.asarray(times, dtype=np.float64))


def _mat_bytes(seq: Sequence, native: np.ndarray, times: np.ndarray | None) -> bytes:
    """A MATLAB v5 file holding `results`, a 1x1 cell with the OTB / UAV123 toolkit's result struct."""
    import scipy.io
    fps = 0.0
    if times is not None and np.all(np.isfinite(times)) and float(np.sum(times)) > 0:
        fps = float(len(times) / np.sum(times))
    # the UAV123 toolkit's own result files carry annoBegin = startFrame (its ground truth of a
    # sub-sequence starts at the sub-sequence's first frame); code slicing with startFrame - annoBegin + 1
    # must start at row 1
    start = float(first_frame_number(seq))
    struct = {"res": np.asarray(native, dtype=np.float64), "type": "rect", "fps": fps,
              "len": float(seq.num_frames), "annoBegin": start, "startFrame": start}
    cell = np.empty((1, 1), dtype=object)
    cell[0, 0] = struct
    buf = io.BytesIO()
    scipy.io.savemat(buf, {"results": cell}, format="5", do_compression=True, oned_as="column")
    return buf.getvalue()


class _OutGuard:
    """Refuses (UserError) a file the export would write among OUT's results: directly in OUT, a .txt
    directly in a folder of OUT (that folder would become a tracker the next report ranks), or
    anything inside one of OUT's tracker folders. Paths are compared resolved (symbolic links followed)."""

    def __init__(self, out: pathlib.Path, trackers: Iterable[str], dest: pathlib.Path | None = None) -> None:
        self.out = out.resolve()
        self.trackers = set(list_trackers(out)) | set(trackers)
        self.dest = dest
        self.seen: set[str] = set()      # every path this export wrote: a second write of one is a name collision

    def inside(self, path: pathlib.Path) -> tuple[str, ...] | None:
        """The parts of `path` below OUT (resolved), or None when it is not inside OUT."""
        try:
            return pathlib.Path(path).resolve().relative_to(self.out).parts
        except ValueError:
            return None

    def __call__(self, path: pathlib.Path) -> pathlib.Path:
        if self.dest is not None and (not outputs.lexically_inside(path, self.dest)     # no name of a layout may
                                      or outputs.lexically_inside(self.dest, path)):    # leave DEST (nor be DEST)
            raise UserError(f"export: {path} would be written outside --dest {self.dest}")
        key = os.path.normpath(os.path.abspath(path))
        if key in self.seen:    # pytracking's a_time.txt is also a's times; uav123-mat's a_b_mil.mat is (a_b, mil) and (a, b_mil)
            raise UserError(f"export: {path} would be written twice (two sequences or trackers whose names collide "
                            f"in this layout): rename one of them, or export the trackers apart (--trackers, another "
                            f"--dest)")
        self.seen.add(key)
        parts = self.inside(path)
        if parts is not None and (len(parts) <= 1 or parts[0] in self.trackers
                                  or (len(parts) == 2 and pathlib.Path(path).suffix == ".txt")):
            raise UserError(f"export: {path} would be written among the results of {self.out} (a result "
                            f"rewritten, or a tracker folder added); choose a --dest outside OUT's tracker folders")
        return path


def _write_one(layout: _Layout, tracker: str, seq: Sequence, native: np.ndarray, times: np.ndarray | None) -> list[pathlib.Path]:
    """Write one sequence's result in `layout.target`'s layout; returns the files written. Every path
    passes `layout.guard` before it is written (raising refuses it)."""
    target, dest, dataset_name, param = layout.target, layout.dest, layout.dataset_name, layout.param
    written = []

    def put(path: pathlib.Path, data: str | bytes) -> None:
        written.append(layout.put(path, data))

    if target == "pysot":
        omit = init_omitted(seq)
        put(dest / toolkit_dataset_name(seq, target, dataset_name) / tracker / f"{pysot_name(seq)}.txt",
            _rows(_rows_left(seq, native, omit, target), ",", None))
    elif target == "pytracking":
        folder = dest / tracker / param
        name, omit = pytracking_name(seq), init_omitted(seq)
        put(folder / f"{name}.txt", _rows(_rows_left(seq, native, omit, target), "\t", "0\t0\t0\t0"))
        if times is not None:
            put(folder / f"{name}_time.txt", _times_text(times[omit:], "%f"))
    elif target == "got10k":
        dataset = toolkit_dataset_name(seq, target, dataset_name)
        if benchmark_of(seq.dataset) == "GOT-10k":
            folder = dest / dataset / tracker / seq.name
            put(folder / f"{seq.name}_001.txt", _rows(native, ",", "0,0,0,0"))
            if times is not None:
                put(folder / f"{seq.name}_time.txt", _times_text(times))
        elif benchmark_of(seq.dataset) == "VOT":
            written += _write_vot(dest / dataset / tracker, seq, native, times, layout.put)
        else:
            name = got10k_name(seq)
            put(dest / dataset / tracker / f"{name}.txt", _rows(native, ",", None))
            if times is not None:
                put(dest / dataset / tracker / "times" / f"{name}_time.txt", _times_text(times))
    elif target == "uav123-mat":
        put(dest / "results_OPE" / f"{seq.name}_{tracker}.mat", _mat_bytes(seq, native, times))
    elif target == "vot":
        written += _write_vot(dest / tracker, seq, vot_boxes(seq, native), times, layout.put)
    elif target == "lasot":
        put(dest / f"{tracker}_tracking_result" / f"{seq.name}.txt", _rows(native, ",", "0,0,0,0"))
    elif target == "trackingnet":
        put(dest / tracker / f"{seq.name}.txt", _rows(native, ",", "0,0,0,0"))
    else:  # pragma: no cover - checked by export_results
        raise UserError(f"unknown export target {target!r}")
    return written


def top_folders(target: str, trackers: Iterable[str], sequences: Iterable[Sequence],
                dataset_name: str | None = None) -> list[str]:
    """The folders directly in DEST that `_write_one` writes into for these trackers and sequences (sorted):
    <tracker> (pytracking, vot, trackingnet), <dataset> (pysot, got10k), results_OPE (uav123-mat),
    <tracker>_tracking_result (lasot). A dataset root inside one of them is refused before anything is written."""
    if target in ("pysot", "got10k"):
        return sorted({toolkit_dataset_name(seq, target, dataset_name) for seq in sequences})
    if target == "uav123-mat":
        return ["results_OPE"]
    if target == "lasot":
        return sorted(f"{tracker}_tracking_result" for tracker in trackers)
    return sorted(trackers)


def _tracker_folders(layout: _Layout, trackers: Iterable[str], sequences: Iterable[Sequence]) -> list[tuple[str, pathlib.Path]]:
    """(tracker, folder) for every folder `_write_one` keeps a tracker's results in for these sequences, whether or
    not this export writes a file there: DEST/<dataset>/<tracker> (pysot, got10k), DEST/<tracker>/<param>
    (pytracking), DEST/results_OPE (uav123-mat: shared, a tracker's files told by their name),
    DEST/<tracker>_tracking_result (lasot), DEST/<tracker> (vot, trackingnet)."""
    target, dest = layout.target, layout.dest
    trackers, sequences = list(trackers), list(sequences)
    if target in ("pysot", "got10k"):
        return [(t, dest / ds / t) for ds in top_folders(target, trackers, sequences, layout.dataset_name)
                for t in trackers]
    if target == "pytracking":
        return [(t, dest / t / layout.param) for t in trackers]
    if target == "uav123-mat":
        return [(t, dest / "results_OPE") for t in trackers]
    if target == "lasot":
        return [(t, dest / f"{t}_tracking_result") for t in trackers]
    return [(t, dest / t) for t in trackers]


def _is_result_file(target: str, tracker: str, parts: tuple[str, ...]) -> bool:
    """Whether a file at `parts` (its path below a folder of `_tracker_folders`) has the place and suffix `target`'s
    layout gives a sequence's result or times file (what a toolkit reading the folder takes for one)."""
    name = parts[-1]
    # uav123-mat: <seq>_<tracker>.mat in a folder every tracker shares; a_b_mil.mat counts as mil's (seq a_b) as well
    # as b_mil's (seq a): the name cannot tell them apart, nor can the toolkit; an export of both writes it
    if target == "uav123-mat":
        return len(parts) == 1 and name.endswith(f"_{tracker}.mat")
    vot = len(parts) == 3 and parts[0] == "unsupervised" and name.endswith((".txt", ".value"))
    if target == "vot":
        return vot
    if target == "got10k":         # <seq>.txt, times/<seq>_time.txt; GOT-10k <seq>/<seq>_001.txt; VOT unsupervised/...
        return (len(parts) <= 2 and name.endswith(".txt")) or vot
    return len(parts) == 1 and name.endswith(".txt")


def _strays(target: str, tracker: str, folder: pathlib.Path, written: set[str]) -> list[str]:
    """The result files of `target`'s layout under `folder` (paths relative to it, sorted) that are not among
    `written` (`_OutGuard.seen` keys). What is no result file of the layout is left out (a note, a zip, a
    `.DS_Store`, a subfolder the layout keeps no results in): no toolkit scores it, and the user may keep notes
    there. Hidden names are not left out as such: a sequence named `.alpha` (which loads and exports) has
    `.alpha.txt`; only a killed write's staging file (`.js-...`, `outputs.STAGING_PREFIX`) is never a result."""
    top = os.path.abspath(folder)
    found = []
    for here, dirs, files in os.walk(top):           # links to folders are not followed
        rel = os.path.relpath(here, top)
        parts = () if rel == os.curdir else pathlib.Path(rel).parts
        if len(parts) >= 2:                          # results lie 3 levels down at most (VOT's unsupervised/<seq>/)
            dirs[:] = []
        for name in files:
            if not name.startswith(outputs.STAGING_PREFIX) and _is_result_file(target, tracker, (*parts, name)) \
                    and os.path.normpath(os.path.join(here, name)) not in written:
                found.append("/".join((*parts, name)))
    return sorted(found)


def _refuse_strays(layout: _Layout, trackers: Iterable[str], sequences: Iterable[Sequence], written: set[str]) -> None:
    """UserError (one line, before anything is written) when a folder of `_tracker_folders` holds result files of
    the layout that this export (`written`) does not write.

    An earlier export of more sequences (or of another run) left them, and a toolkit pointed at the folder would
    score them with this export's as one tracker, silently. Refused rather than the folder replaced: the files may
    be the user's (a result of another tool put there, a run that is gone), and no command deletes a user's files;
    the two readings (a stale export, or results meant to be scored together) are the user's to tell apart. Files
    this export writes again (same names) are replaced as before; other trackers' folders are left (toolkits compare
    trackers side by side), and so is an earlier server zip beside the folders (packed on request, not read by a
    toolkit; an export without --zip over one is no mix of two runs in a folder)."""
    by_folder: dict[pathlib.Path, set[str]] = {}        # uav123-mat's trackers share one folder
    for tracker, folder in _tracker_folders(layout, trackers, sequences):
        strays = _strays(layout.target, tracker, folder, written)
        if strays:
            by_folder.setdefault(folder, set()).update(strays)
    if not by_folder:
        return
    folder, found = next(iter(by_folder.items()))
    strays = sorted(found)
    more = f" (and {len(by_folder) - 1} more tracker folders hold some)" if len(by_folder) > 1 else ""
    raise UserError(f"export: {folder} holds {len(strays)} result file{'s' if len(strays) != 1 else ''} this export "
                    f"does not write ({first_few(strays)}){more}, an earlier export's or another run's: a "
                    f"toolkit reading the folder would score them with this export's as one tracker; remove them "
                    f"or use another --dest")


def vot_boxes(seq: Sequence, native: np.ndarray) -> np.ndarray:
    """`--to vot`'s boxes: in VOT's convention (0-based, `sequence.BOX_CONVENTIONS`), the one the VOT
    toolkit reads groundtruth.txt in and jaxstaple-trax works in, whatever the dataset's own: a 1-based
    dataset's boxes (OTB, UAV123, ...) are shifted by -1 in x and y (left 1-based, a workspace
    built from the export would start the tracker 1 px off). `vot_note` says so in the export's output."""
    return to_dataset_convention(from_dataset_convention(native, seq.one_based), dataset_is_one_based("VOT"))


def _rows_left(seq: Sequence, native: np.ndarray, omit: int, target: str) -> np.ndarray:
    """The rows an export of `target` writes: all but the `omit` leading ones (`init_omitted`)."""
    if omit and len(native) <= omit:
        raise UserError(f"--to {target}: {seq.name} has {len(native)} rows, and {target} leaves out its first "
                        f"{omit} (OTB's {seq.name} starts on frame 6 there): nothing would be left")
    return native[omit:]


def omit_note(sequences: Iterable[Sequence], target: str) -> str | None:
    """The export's note for `--to pysot|pytracking` when a sequence's leading rows were left out, else None."""
    cut = [s for s in sequences if init_omitted(s)]
    if not cut:
        return None
    which = ", ".join(f"{s.name}'s first {init_omitted(s)} annotated frame{'s' if init_omitted(s) > 1 else ''}"
                      for s in cut)
    return (f"{target} leaves out {which} (the OTB toolkit's initOmit): the export leaves their rows out too, so "
            f"every row meets its frame ({target}'s own run would have started the tracker after them)")


def vot_note(sequences: Iterable[Sequence]) -> str | None:
    """The export's note for `--to vot` when some sequences are 1-based (their boxes were shifted), else None."""
    shifted = [s for s in sequences if s.one_based and not dataset_is_one_based("VOT")]
    if not shifted:
        return None
    labels = ", ".join(sorted({s.dataset for s in shifted}))
    return (f"VOT trajectories are 0-based (the VOT toolkit's and jaxstaple-trax's convention): the boxes of "
            f"{len(shifted)} 1-based sequences ({labels}) were shifted by -1 px in x and y; a VOT workspace "
            f"made from their files needs their groundtruth.txt shifted the same way")


def _write_vot(tracker_dir: pathlib.Path, seq: Sequence, native: np.ndarray, times: np.ndarray | None,
               put: Callable[[pathlib.Path, str], pathlib.Path] = atomic_write_text) -> list[pathlib.Path]:
    """The VOT toolkit's unsupervised (one-pass) trajectory: '1' on the initial frame, then boxes;
    '0' (unknown) where there is no box. `put(path, text)` writes a file (an export's `_Layout.put`)."""
    folder = tracker_dir / "unsupervised" / seq.name
    lines = ["1"] + ["0" if np.isnan(r).any() else ",".join("%.4f" % v for v in r) for r in native[1:]]
    written = [put(folder / f"{seq.name}_001.txt", "\n".join(lines) + "\n")]
    if times is not None:
        text = _times_text(times, "%.6f")
        written.append(put(folder / f"{seq.name}_time.txt", text))
        written.append(put(folder / f"{seq.name}_001_time.value", text))
    return written


def pack_zip(folder: StrPath, zip_path: StrPath, files: Iterable[StrPath] | None = None) -> pathlib.Path:
    """Zip `files` (paths under `folder`; default: every file under it that is not hidden) with paths
    relative to `folder` (the sequence entries at the top of the archive, as the GOT-10k and
    TrackingNet servers take them); written atomically."""
    folder, zip_path = pathlib.Path(folder), pathlib.Path(zip_path)
    if not folder.is_dir():
        raise UserError(f"nothing to pack: {folder} is not a folder")
    if files is None:
        files = [p for p in folder.rglob("*") if p.is_file() and not p.name.startswith(".")]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(pathlib.Path(p) for p in files):
            zf.write(path, path.relative_to(folder).as_posix())
    return atomic_write_bytes(zip_path, buf.getvalue())


@dataclasses.dataclass
class TrackerExport:
    """One tracker of an export: the sequences written, and those without a complete result."""

    exported: list[str] = dataclasses.field(default_factory=list)
    missing: list[str] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class ExportSummary:
    """What `export_results` wrote: the target, DEST, the number of files, each tracker's
    `TrackerExport`, the server zips packed, the results without a times file ('tracker/sequence') and
    notes for the user (the VOT layout's, and why a server zip was not packed), and the server zips not packed
    (`unpacked`: a sequence lacked; the CLI exits 1, as for `failures`)."""

    target: str
    dest: str
    files: int = 0
    trackers: dict[str, TrackerExport] = dataclasses.field(default_factory=dict)
    zips: list[str] = dataclasses.field(default_factory=list)
    no_times: list[str] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)
    failures: list[str] = dataclasses.field(default_factory=list)   # 'name: why' of the sequences that did not load
    unpacked: list[str] = dataclasses.field(default_factory=list)


def export_results(out: StrPath, root: StrPath, target: str, options: ExportOptions | None = None) -> ExportSummary:
    """Write the complete results of OUT in `target`'s layout (module docstring) under DEST; returns the
    `ExportSummary`. Raises UserError (one line) for an unknown
    target, a missing OUT or ROOT, a dataset that does not load, an unknown tracker, nothing
    complete to export, --zip for a target without a server zip, and result files in DEST's tracker folders
    that this export does not write (`_refuse_strays`).
    """
    options = options if options is not None else ExportOptions()
    out, root = pathlib.Path(out), pathlib.Path(root)
    dest = _check_arguments(out, root, target, options)
    trackers = _export_trackers(out, options.trackers)
    guard = _OutGuard(out, trackers, dest)
    inside = guard.inside(dest)
    if inside is not None and (not inside or inside[0] in guard.trackers):
        where = "the results folder itself" if not inside else f"inside the tracker folder {out / inside[0]}"
        raise UserError(f"--dest {dest} is {where}: the export would rewrite or add to the results it reads; "
                        f"choose another folder (default {out / EXPORT_DIR / target})")
    sequences, failures = load_dataset(root, options.format, ranges=options.ranges, one_based=options.one_based)
    if not sequences:
        why = failures[0].message if failures else "no sequences found"
        raise UserError(f"no sequence could be loaded from {root}: {why}")
    got10k_seqs = [s for s in sequences if benchmark_of(s.dataset) == "GOT-10k"]
    if options.zip and not (target == "trackingnet" or (target == "got10k" and got10k_seqs)):
        raise UserError("--zip packs the GOT-10k server zip (--to got10k on GOT-10k sequences) or the "
                        "TrackingNet one (--to trackingnet)")
    outputs.check_outputs([("--dest", str(dest))], roots=[("the dataset root", str(root))])
    written_into = [(dest / top, "a folder this export writes into")
                    for top in top_folders(target, trackers, sequences, options.dataset_name)]
    outputs.check_root_outside(("the dataset root", root), written_into, "choose another --dest")
    outputs.check_sequences_clear(sequences, [("--dest", dest)], written_into, "choose another --dest")
    # twice: first every file checked as its write would check it (a user's file in the way, a name collision, a
    # linked record: refused before the first file is written), then written. One record of what this export wrote
    # (DEST's); a file the record does not name is never replaced, however much it reads like an export's (an
    # export is cheap to make again; a user's file is not)
    failed = [f.name for f in failures]
    for dry in (True, False):
        summary = ExportSummary(target, str(dest))
        check = guard if not dry else _OutGuard(out, trackers, dest)
        layout = _Layout(target, dest, options.dataset_name, options.param, check, dry)
        with outputs.writing_into(dest), outputs.record_only():
            for tracker in trackers:
                written: list[pathlib.Path] = []
                entry = _export_tracker(out, tracker, sequences, layout, summary, written)
                if options.zip:
                    summary.zips += _pack_server_zips(layout, tracker, sequences if target == "trackingnet" else
                                                      got10k_seqs, entry, failed, written, summary)
        if not any(e.exported for e in summary.trackers.values()):
            raise UserError(f"no complete results in {out} for the {len(sequences)} sequences of {root}")
        if dry:        # every path of the export is known now, and nothing is written yet
            _refuse_strays(layout, trackers, sequences, check.seen)
    note = vot_note(sequences) if target == "vot" else omit_note(sequences, target) if target in ("pysot", "pytracking") else None
    if note:
        summary.notes.insert(0, note)
    summary.failures = [str(f) for f in failures]    # not exported: a server submission would lack them
    return summary


def _check_arguments(out: pathlib.Path, root: pathlib.Path, target: str, options: ExportOptions) -> pathlib.Path:
    """DEST, once the target, OUT, ROOT, DEST and the folder-name options are usable; UserError (one
    line) naming the first that is not."""
    if target not in TARGETS:
        raise UserError(f"unknown export target {target!r}; choose one of {', '.join(TARGETS)}")
    if not out.is_dir():
        raise UserError(f"results folder {out} does not exist")
    if not root.is_dir():
        raise UserError(f"dataset root {root} is not a folder")
    dest = pathlib.Path(options.dest) if options.dest is not None else out / EXPORT_DIR / target
    if dest.exists() and not dest.is_dir():
        raise UserError(f"--dest {dest} is a file; name a folder")
    if dangling_link(dest):
        raise UserError(f"--dest {dangling_link(dest)}")
    for flag, value in (("--dataset-name", options.dataset_name or None), ("--param", options.param)):   # '' names the default
        if value is not None and not (is_path_component(str(value)) and str(value).strip() == str(value)):
            raise UserError(f"{flag} {value!r} must be a plain folder name (no '/', '\\' or '..'): it "
                            f"names a folder under --dest")
    return dest


def _export_trackers(out: pathlib.Path, trackers: Seq[str] | str | None) -> Seq[str]:
    """The tracker folders to export (None: every tracker under OUT; 'a,b' or names): each a plain
    folder name that exists inside OUT. UserError (one line) otherwise, or when there is none."""
    if isinstance(trackers, str):
        trackers = [t.strip() for t in trackers.split(",") if t.strip()]
    if trackers is None:
        trackers = list_trackers(out)
    for t in trackers:
        try:
            result_path(out, t, "x")                  # a plain folder name, inside OUT
        except ValueError as exc:
            raise UserError(str(exc)) from None
        if not (out / t).is_dir():
            raise UserError(f"tracker folder {out / t} does not exist")
    if not trackers:
        raise UserError(f"no results in {out} (expected {out}/<tracker>/<seq>.txt)")
    return trackers


def _export_tracker(out: pathlib.Path, tracker: str, sequences: list[Sequence], layout: _Layout,
                    summary: ExportSummary, written: list[pathlib.Path]) -> TrackerExport:
    """Write one tracker's complete results in `layout`; records them in `summary` (files, no_times,
    trackers[tracker]) and returns that entry. The paths written are appended
    to `written`. A malformed result file is a UserError naming it (`read_result`)."""
    entry = summary.trackers[tracker] = TrackerExport()
    for seq in sequences:
        try:
            result = read_result(out, tracker, seq)
        except (FileNotFoundError, IncompleteResult):
            entry.missing.append(seq.name)
            continue
        native = to_dataset_convention(result.boxes, seq.one_based)
        times = result.times
        if times is None:
            summary.no_times.append(f"{tracker}/{seq.name}")
        files = _write_one(layout, tracker, seq, native, times)
        written += files
        summary.files += len(files)
        entry.exported.append(seq.name)
    return entry


def _pack_server_zips(layout: _Layout, tracker: str, zip_seqs: list[Sequence], entry: TrackerExport,
                      failed: list[str], written: list[pathlib.Path], summary: ExportSummary) -> list[str]:
    """The server zips of one exported tracker: TrackingNet's DEST/<tracker>.zip, or GOT-10k's
    DEST/<dataset>/<tracker>.zip per toolkit dataset folder, each holding exactly the files of
    `written` (this export's) under its folder. Returns their paths. A zip that would lack one of `zip_seqs`
    (no complete result in `entry`) or of `failed` (did not load) is not packed: a server scores a submission
    whole, so a partial one is no submission; its path goes to `summary.unpacked`, the line saying which to
    `summary.notes`."""
    target, dest, dataset_name, guard = layout.target, layout.dest, layout.dataset_name, layout.guard

    def mine(folder: pathlib.Path) -> list[pathlib.Path]:
        return [p for p in map(pathlib.Path, written) if folder in p.parents]

    def pack(folder: pathlib.Path, zip_path: pathlib.Path, seqs: list[Sequence]) -> list[str]:
        missing = [s.name for s in seqs if s.name in entry.missing]
        if missing or failed:
            summary.unpacked.append(str(zip_path))
            summary.notes.append(_unpacked_note(tracker, zip_path, len(seqs) + len(failed), missing, failed))
            return []
        return [str(layout.put(zip_path, b"") if layout.dry else pack_zip(folder, guard(zip_path), mine(folder)))]

    if target == "trackingnet":
        return pack(dest / tracker, dest / f"{tracker}.zip", zip_seqs)
    zips = []
    for dataset in sorted({toolkit_dataset_name(s, target, dataset_name) for s in zip_seqs}):
        seqs = [s for s in zip_seqs if toolkit_dataset_name(s, target, dataset_name) == dataset]
        zips += pack(dest / dataset / tracker, dest / dataset / f"{tracker}.zip", seqs)
    return zips


def _unpacked_note(tracker: str, zip_path: pathlib.Path, total: int, missing: list[str], failed: list[str]) -> str:
    """The one line of a server zip not packed: how many and which sequences it would lack, and why."""
    why = ("have no complete result" if not failed else "did not load" if not missing
           else "have no complete result or did not load")
    earlier = f"; the {zip_path.name} there is an earlier export's" if os.path.lexists(zip_path) else ""
    return (f"no server zip for {tracker} ({zip_path} not packed): {len(missing) + len(failed)} of {total} sequences "
            f"{why} ({first_few(missing + failed)}), and a server scores a submission whole{earlier}; export again "
            f"once every sequence has a complete result")
