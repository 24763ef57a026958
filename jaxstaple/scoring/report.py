"""Reports recomputed from result files alone (plus the dataset's ground truth).

`build_report(out_dir, root, ReportOptions(...))` reads OUT/<tracker>/<seq>.txt (and times/), scores
every tracker with `protocols` / `metrics` into a `report_data.Report`, and writes it under OUT
(`report_files`: report.json / .md / .csv / .tex as `render` writes them, and plots/).

A tracker is scored on the sequences whose result file is complete (`results.is_done`); the others
are listed as missing or incomplete, and the table shows how many sequences each tracker covers.
Coverage: the evaluated sequences are those any tracker scored; a tracker that scored fewer of them
is *incomplete*: it is left out of the ranking and the plots (unless include_incomplete), and marked
with '*' wherever it is shown, because a mean over other sequences is not comparable.
FPS has one definition per protocol: frames / seconds summed over the per-frame times files, i.e. the
tracker's own time per frame without decoding or compilation (what the UAV123 toolkit reports); under
protocol="got10k" got10k's mean(1/t) over the frames. A non-default `protocol` (`scoring.protocols`)
scores with that toolkit's rules and every output shows what it defines (`Report.protocol` names it).
Numbers are rounded as they enter the report: 6 decimals (thresholds 4, FPS 2), NaN as None.

`compare=[("A", "B"), ...]` adds paired comparisons (`scoring.compare.compare_scores`: mean of the
per-sequence difference A - B of precision and AUC, bootstrap 95% interval, won / lost / tied, the
sequences that flipped) over the sequences both trackers scored: `Report.comparisons`, and a
"Comparisons" section in report.md. They are empty when nothing is compared.
"""
from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from ..datasets import detect_format, load_dataset, withheld_ground_truth
from ..datasets.sequence import Sequence as DatasetSequence
from ..io import outputs
from ..io.errors import UserError, first_few, is_utf8_text, shown_name
from . import compare as _compare
from . import metrics
from . import protocols as _protocols
from .render import CSV_SUMMARY_ROW
from .report_data import (
    Coverage,
    DamagedFrame,
    DamagedRecord,
    DatasetInfo,
    LoadFailure,
    Report,
    ReportComparison,
    ScoreSummary,
    SequenceReport,
    Thresholds,
    TrackerReport,
)
from .report_files import PLOTS_DIR, check_report_writable, write_report
from .results import (
    AmbiguousResultFile,
    IncompleteResult,
    MalformedResult,
    check_external_names,
    external_folders,
    list_trackers,
    nested_result_folders,
    read_damaged,
    read_external_boxes,
    read_result,
    result_path,
    unmatched_result_files,
)

__all__ = ["ReportOptions", "build_report", "report_or_error", "WithheldGroundTruth"]

SCORE_DIGITS = 6        # a fraction of frames: 6 decimals is finer than one frame in a million
THRESHOLD_DIGITS = 4    # thresholds are multiples of 0.05 or whole pixels: 4 decimals removes float noise
FPS_DIGITS = 2


@dataclasses.dataclass(frozen=True)
class ReportOptions:
    """What a report covers and how it scores.

    format, ranges, one_based: the dataset, as for `load_dataset`.
    trackers: tracker folder names to include (default: every tracker folder of OUT).
    compare: pairs (A, B) of tracker names to compare, or `--compare` strings ('A,B', 'A,B;C,D');
      see `compare.parse_compare_pairs`. Default none.
    include_incomplete: rank and plot the trackers that scored fewer sequences than the others
      (marked '*'); by default they are listed, marked, but not ranked or plotted.
    highlight: a tracker drawn on top, thicker, in every plot (the paper's own).
    include: other trackers' published raw results, {name: folder of <seq>.txt} or ['NAME=PATH', ...]
      (`results.read_external_boxes`: commas, tabs or spaces; the dataset's convention); scored like
      the rest (no FPS: they have no times files).
    protocol: the scoring rules (`protocols.PROTOCOLS`: jaxstaple (default), pysot, got10k, otb).
    run_end: the report that ends an eval / sweep: a result file of OUT that is not jaxstaple's (the
      run named it and left it as it was) or is malformed makes its sequence incomplete instead of
      stopping the report.
    """

    format: str = "auto"
    trackers: Sequence[str] | None = None
    ranges: Any = None
    one_based: bool | None = None
    compare: Any = None
    include_incomplete: bool = False
    highlight: str | None = None
    include: Mapping[str, Any] | Iterable[str] | str | None = None
    protocol: str | None = None
    run_end: bool = False


class WithheldGroundTruth(ValueError):
    """Every sequence is of a test split (only the first box published): there is nothing to score here."""


class _Scoring(NamedTuple):
    """What every tracker is scored against: OUT, the sequences scored, their attributes, the rules."""

    out_dir: pathlib.Path
    scored: list[DatasetSequence]
    attributes: dict[str, tuple[str, ...]]
    protocol: str
    run_end: bool
    notes: list[str]        # warnings of the scoring, given once the report is sure to be built


def _num(x: Any, digits: int = SCORE_DIGITS) -> float | None:
    """float for JSON, rounded to `digits` decimals: NaN/inf -> None."""
    if x is None:
        return None
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _curve(c: Any, digits: int = SCORE_DIGITS) -> list[float | None]:
    return [_num(v, digits) for v in np.asarray(c, dtype=np.float64)]


_BENCHMARK_NONE = dict.fromkeys(("norm_precision", "norm_precision_auc", "ao", "sr50", "sr75", "norm_precision_curve"))


def _benchmark_fields(score: metrics.SequenceScore | metrics.Summary) -> dict:
    """Normalized precision (LaSOT / TrackingNet) and GOT-10k's AO / SR of a SequenceScore or Summary."""
    out = {"norm_precision": _num(score.norm_precision), "norm_precision_auc": _num(score.norm_precision_auc),
           "ao": _num(score.ao), "sr50": _num(score.sr50), "sr75": _num(score.sr75),
           "norm_precision_curve": None if score.norm_precision_curve is None else _curve(score.norm_precision_curve)}
    if isinstance(score, metrics.Summary):
        out.update(ao_pooled=_num(score.ao_pooled), sr50_pooled=_num(score.sr50_pooled),
                   sr75_pooled=_num(score.sr75_pooled), num_valid_frames=int(score.num_valid_frames))
    return out


def _summary_fields(summary: metrics.Summary) -> dict:
    """The `ScoreSummary` fields of a Summary, rounded."""
    return {"num_sequences": summary.num_sequences, "precision_20": _num(summary.precision), "auc": _num(summary.auc),
            "precision_curve": _curve(summary.precision_curve), "success_curve": _curve(summary.success_curve),
            **_benchmark_fields(summary)}


def _sequence_report(score: metrics.SequenceScore, fps: float | None) -> SequenceReport:
    """One sequence's row of a tracker; the scores are None when no frame has valid ground truth."""
    valid = bool(score.num_valid)
    return SequenceReport(num_frames=score.num_frames, num_valid=score.num_valid,
                          precision_20=_num(score.precision) if valid else None,
                          auc=_num(score.auc) if valid else None, fps=_num(fps, FPS_DIGITS),
                          precision_curve=_curve(score.precision_curve), success_curve=_curve(score.success_curve),
                          **(_benchmark_fields(score) if valid else _BENCHMARK_NONE))


def _read_result(ctx: _Scoring, tracker: str, seq: DatasetSequence, folder: pathlib.Path | None) -> tuple:
    """One tracker's result for `seq`, from OUT or (folder given) an --include folder:
    ("ok", boxes (T, 4), times (T,) or None, None), ("missing", None, None, None) when there is no
    file, ("incomplete", None, None, error) when it does not hold one line per frame (and, for an
    --include file, when it is unreadable); error: the reader's message on one line. Only OUT's
    results have times. A malformed file of OUT raises `results.MalformedResult` (UserError), except in
    the report that ends a run (`ReportOptions.run_end`, `_read_at_run_end`)."""
    if folder is not None:
        try:
            boxes = read_external_boxes(folder, seq)
        except FileNotFoundError:
            return "missing", None, None, None
        except AmbiguousResultFile:
            raise           # two spellings of one sequence: refused, not scored as an incomplete result
        except ValueError as exc:
            return "incomplete", None, None, " ".join(str(exc).split())
        return "ok", boxes, None, None
    if ctx.run_end:
        return _read_at_run_end(ctx.out_dir, tracker, seq)
    try:
        result = read_result(ctx.out_dir, tracker, seq)
    except FileNotFoundError:
        return "missing", None, None, None
    except IncompleteResult as exc:
        return "incomplete", None, None, " ".join(str(exc).split())
    return "ok", result.boxes, result.times, None


def _read_at_run_end(out_dir: pathlib.Path, tracker: str, seq: DatasetSequence) -> tuple:
    """`_read_result` of OUT in the report that ends a run: a malformed file, and a box file of the
    user's without times, fail their sequence only (incomplete)."""
    path = result_path(out_dir, tracker, seq.name)
    times = path.parent / "times" / f"{seq.name}_time.txt"
    if path.is_file() and not times.is_file() and not outputs.is_ours(path):
        return "incomplete", None, None, (f"{path} was not written by jaxstaple (a file of the user's, which "
                                          f"the run did not replace): not scored")
    try:
        result = read_result(out_dir, tracker, seq)
    except FileNotFoundError:
        return "missing", None, None, None
    except (MalformedResult, IncompleteResult) as exc:
        return "incomplete", None, None, " ".join(str(exc).split())
    return "ok", result.boxes, result.times, None


def _why_unscored(ctx: _Scoring, tracker: str, folder: pathlib.Path | None) -> str:
    """Why `tracker` has no complete result: the first incomplete file's problem, or that none exists."""
    folder_read = folder if folder is not None else ctx.out_dir / tracker
    where = shown_name(str(folder_read))
    for seq in ctx.scored:
        status, _, _, error = _read_result(ctx, tracker, seq, folder)
        if status == "incomplete":
            return error or f"the result for {seq.name} is incomplete"
    stray = unmatched_result_files(folder_read, [s.name for s in ctx.scored], external=folder is not None)
    listed = first_few(stray)
    if stray and all(not n.endswith(".txt") for n in stray):
        return (f"{where} holds no result file for any of the {len(ctx.scored)} sequences: only '.txt' files are "
                f"read ({listed})")
    named = f" ({listed} name{'' if len(stray) > 1 else 's'} none of them)" if stray else ""
    return f"{where} holds no result file for any of the {len(ctx.scored)} sequences{named}"


def _damaged(out_dir: pathlib.Path, tracker: str, seq_name: str) -> DamagedRecord | None:
    record = read_damaged(out_dir, tracker, seq_name)
    if record is None:
        return None
    return DamagedRecord(count=record.get("count"), frames=[DamagedFrame(index=f.get("index"), why=f.get("why"))
                                                             for f in record["frames"] if isinstance(f, dict)])


def _first_box_shift(boxes: np.ndarray, seq: DatasetSequence) -> tuple[float, float] | None:
    """(dx, dy) when a result's first box is the ground truth's first box moved by one pixel along both axes the
    same way, its size the same (to 1e-3 px): what a 1-based result read as 0-based gives (or the reverse),
    since trackers start from the given box. None otherwise."""
    if boxes.shape[0] == 0 or seq.gt_xywh.shape[0] == 0:
        return None
    d = np.asarray(boxes[0], np.float64) - np.asarray(seq.gt_xywh[0], np.float64)
    if not np.all(np.isfinite(d)) or np.any(np.abs(d[2:]) > 1e-3):
        return None
    if np.all(np.abs(np.abs(d[:2]) - 1.0) <= 1e-3) and d[0] * d[1] > 0:
        return float(np.round(d[0])), float(np.round(d[1]))
    return None


def _shifted_first_boxes_note(tracker: str, shifted: dict[str, tuple[float, float]], num_scored: int,
                              seqs: Mapping[str, DatasetSequence]) -> str | None:
    """The warning when results start one pixel off the ground truth's first box (`_first_box_shift`): the
    scores are computed as asked, but the file may be in the other box convention. Sequences are grouped by
    the move and the convention they were read in (a mixed tree holds both). None when none starts so."""
    if not shifted:
        return None
    groups: dict[tuple[float, float, str], list[str]] = {}
    for name in sorted(shifted, key=str.lower):
        dx, dy = shifted[name]
        groups.setdefault((dx, dy, "1-based" if seqs[name].one_based else "0-based"), []).append(name)
    parts = [f"({dx:+g}, {dy:+g}) px in {first_few(names)} (read as "
             f"{convention})" for (dx, dy, convention), names in groups.items()]
    return (f"{tracker}: in {len(shifted)} of {num_scored} sequences the first box is the ground truth's first box "
            f"moved by one pixel: {'; '.join(parts)}; results in the other box convention (1-based against "
            f"0-based)? Scored as read, in each sequence's own convention")


def _unmatched_files_note(out_dir: pathlib.Path, tracker: str, folder: pathlib.Path | None,
                          known: list[str], failed: list[str]) -> str | None:
    """The warning naming the result files of a tracker (OUT/<tracker>/, or its --include folder) that belong
    to no sequence of the dataset (`known`: the loaded, withheld and failed ones) and so are left out of the
    report: a sequence missing from ROOT, a name spelled another way, a '.TXT' (never read). None when none."""
    where = folder if folder is not None else out_dir / tracker
    unmatched = unmatched_result_files(where, known, external=folder is not None, failed=failed)
    if not unmatched:
        return None
    listed = first_few(unmatched, 4)
    upper = " (only '.txt' files are read)" if any(not n.endswith(".txt") for n in unmatched) else ""
    return (f"{tracker}: {len(unmatched)} result file{'s' if len(unmatched) > 1 else ''} in {shown_name(str(where))} "
            f"name{'' if len(unmatched) > 1 else 's'} no sequence of the dataset ({listed}): not scored{upper}")


def _unreadable_files_note(tracker: str, errors: Mapping[str, str]) -> str | None:
    """The warning when an --include folder's result files could not be read (those sequences are incomplete:
    the tracker is then not ranked, and report.json lists each reason). None when every file read."""
    if not errors:
        return None
    first = sorted(errors, key=str.lower)[0]
    return (f"{tracker}: {len(errors)} result file{'s' if len(errors) > 1 else ''} could not be scored (unreadable, "
            f"or not one row per frame), so "
            f"{'those sequences are' if len(errors) > 1 else 'that sequence is'} incomplete; {first}: {errors[first]}")


def _tracker_report(ctx: _Scoring, tracker: str, folder: pathlib.Path | None) -> TrackerReport | None:
    """The summary of `tracker` over the sequences it has a complete result for, its FPS (frames /
    seconds summed over the timed ones), per sequence and per attribute scores, the missing and
    incomplete sequences; None when it has no complete result. `folder`: an --include folder (the
    entry then names it and lists the read errors), or None. `complete` is set later (`_coverage`)."""
    scores: list[metrics.SequenceScore] = []
    per_seq: dict[str, SequenceReport] = {}
    missing: list[str] = []
    incomplete: list[str] = []
    errors: dict[str, str] = {}
    damaged: dict[str, DamagedRecord] = {}
    frames_timed, seconds = 0, 0.0
    all_times: list[np.ndarray | None] = []
    shifted: dict[str, tuple[float, float]] = {}
    for seq in ctx.scored:
        status, boxes, times, error = _read_result(ctx, tracker, seq, folder)
        if status != "ok":
            (missing if status == "missing" else incomplete).append(seq.name)
            if error is not None and folder is not None:
                errors[seq.name] = error
            continue
        shift = _first_box_shift(boxes, seq)
        if shift is not None:
            shifted[seq.name] = shift
        score = _protocols.score_sequence(boxes, seq, ctx.protocol)
        scores.append(score)
        all_times.append(times)
        seq_fps = None
        if times is not None and times.sum() > 0:       # read_result: finite, >= 0
            frames_timed += times.size
            seconds += float(times.sum())
            seq_fps = times.size / float(times.sum())
        if ctx.protocol == "got10k":
            seq_fps = _protocols.got10k_speed([times])
        per_seq[seq.name] = _sequence_report(score, seq_fps)
        record = _damaged(ctx.out_dir, tracker, seq.name) if folder is None else None
        if record is not None:
            damaged[seq.name] = record
    if not scores:
        return None
    for note in (_shifted_first_boxes_note(tracker, shifted, len(scores), {s.name: s for s in ctx.scored}),
                 _unreadable_files_note(tracker, errors)):
        if note:
            ctx.notes.append(note)
    fps = frames_timed / seconds if seconds > 0 else None
    if ctx.protocol == "got10k":
        fps = _protocols.got10k_speed(all_times)        # got10k's own figure: mean(1/t) over the frames
    attributes = _protocols.per_attribute(scores, ctx.attributes, ctx.protocol)
    return TrackerReport(**_summary_fields(_protocols.summarize(scores, ctx.protocol)), fps=_num(fps, FPS_DIGITS),
                         sequences=per_seq, attributes={a: ScoreSummary(**_summary_fields(s)) for a, s in attributes.items()},
                         missing=missing, incomplete=incomplete, external=None if folder is None else str(folder),
                         errors=None if folder is None else errors, damaged=damaged or None)


def _coverage(trackers: dict[str, TrackerReport]) -> tuple[dict[str, TrackerReport], Coverage]:
    """The trackers with `complete` set, and the coverage: the evaluated sequences (those any tracker
    scored) and the incomplete trackers (fewer of them)."""
    evaluated = sorted({s for t in trackers.values() for s in t.sequences}, key=str.lower)
    trackers = {n: dataclasses.replace(t, complete=len(t.sequences) == len(evaluated)) for n, t in trackers.items()}
    return trackers, Coverage(num_evaluated=len(evaluated), evaluated=evaluated,
                              incomplete_trackers=sorted(n for n, t in trackers.items() if not t.complete))


def _per_sequence_scores(tracker: TrackerReport) -> dict[str, tuple[float, float]]:
    """{sequence: (precision_20, auc)} of one tracker; sequences without a score (no valid
    ground-truth frame) are left out."""
    return {s: (r.precision_20, r.auc) for s, r in tracker.sequences.items()
            if r.precision_20 is not None and r.auc is not None}


def _comparisons(trackers: dict[str, TrackerReport], pairs: list[tuple[str, str]],
                 skipped: list[str]) -> list[ReportComparison]:
    """The report's comparisons. Raises ValueError (one line) for a name that is not a scored tracker
    and for a pair without a common sequence, before anything is written."""
    out = []
    for a, b in pairs:
        if a == b:
            raise ValueError(f"--compare {a},{b} compares a tracker with itself")
        for name in (a, b):
            if name in skipped:
                raise ValueError(f"--compare: tracker {name!r} has no complete result to compare")
            if name not in trackers:
                raise ValueError(f"--compare: unknown tracker {name!r} (trackers: {', '.join(sorted(trackers))})")
        c = _compare.compare_scores(a, _per_sequence_scores(trackers[a]), b, _per_sequence_scores(trackers[b]))
        out.append(ReportComparison(result=c, tie_tolerance=_compare.TIE_TOLERANCE,
                                    flip_threshold=_compare.FLIP_THRESHOLD, bootstrap=_compare.bootstrap_settings(),
                                    markdown=_compare.format_comparison(c)))
    return out


def _check_folders(out_dir: pathlib.Path, root: pathlib.Path) -> None:
    """ValueError (one line) when OUT or ROOT is not a folder; the write guard's checks before any
    scoring: no report inside the dataset, none over a user's file."""
    if not out_dir.is_dir():
        from ..io.staging import dangling_link
        why = (dangling_link(out_dir) or f"{out_dir} is a file, not a folder" if out_dir.is_symlink() or out_dir.exists()
               else None)
        raise ValueError(f"results folder {why}" if why else f"results folder {out_dir} does not exist")
    if not root.is_dir():
        raise ValueError(f"dataset root {root} does not exist")
    if not is_utf8_text(str(root)):     # report.json and report.md name it
        raise ValueError(f"dataset root {shown_name(str(root))}: its path is not UTF-8 text, which report.json holds; "
                         f"rename it or link to it from a UTF-8 path")
    outputs.check_outputs([("the results folder", str(out_dir))], roots=[("the dataset root", str(root))])
    check_report_writable(out_dir, root, elsewhere="use another results folder")


def build_report(out_dir: str | os.PathLike, root: str | os.PathLike,
                 options: ReportOptions | None = None) -> Report:
    """Score every tracker under `out_dir` (OUT/<tracker>/<seq>.txt in the dataset's convention) on the
    dataset at `root` as `options` say; write report.json/.md/.csv/.tex and plots; return the report.
    Sequences whose ground truth is withheld (test splits: only the first box) are not scored; they are
    listed in `Report.dataset.withheld`.

    Raises ValueError with a one-line message when OUT or ROOT is missing, no sequence loads, a named
    tracker has no folder or nothing that can be scored, a result file is malformed (`results.read_result`),
    there are no complete results at all, or a comparison names an unknown tracker or a pair without a
    common sequence (then nothing is written). A tracker found in OUT (not named) without any complete
    result is listed in `Report.unscored` with the reason, and the tables say so.
    """
    options = options if options is not None else ReportOptions()
    pairs = _compare.parse_compare_pairs(options.compare)
    protocol = _protocols.check_protocol(options.protocol)
    out_dir, root = pathlib.Path(out_dir), pathlib.Path(root)
    _check_folders(out_dir, root)
    with warnings.catch_warnings(record=True) as loading:     # given after the report is written (errors: one line)
        sequences, failures, withheld, scored = _load_scored(root, options)
    if any(s.name == CSV_SUMMARY_ROW for s in sequences):
        raise ValueError(f"{root}: a sequence is named {CSV_SUMMARY_ROW}, the name of report.csv's summary rows (a "
                         f"reader could take one for the other); rename it")
    outputs.check_sequences_clear(sequences, [("the results folder", out_dir)],
                                  [(out_dir / PLOTS_DIR, "the folder of the report's plots")], "use another results folder")
    names = _tracker_names(out_dir, options.trackers)
    dataset = _dataset_info(root, options.format, sequences, failures, withheld, scored)
    external = external_folders(options.include)
    for name in external:
        if name in names:
            raise ValueError(f"--include {name}=...: OUT already has a tracker called {name!r}")
    if external:
        check_external_names(s.name for s in scored)
    ctx = _Scoring(out_dir, scored, {s.name: s.attributes for s in sequences}, protocol, options.run_end, [])
    entries = {t: _tracker_report(ctx, t, external.get(t)) for t in [*names, *external]}
    empty = [t for t, v in entries.items() if v is None]
    unscored = {t: _why_unscored(ctx, t, external.get(t)) for t in empty}
    for t, why in unscored.items():
        if options.trackers is not None or t in external:     # a tracker the user asked for is never left out in silence
            raise UserError(f"tracker {t}: nothing can be scored: {why}")
    if len(empty) == len(entries):
        raise ValueError(f"no complete results in {out_dir} for the {len(sequences)} sequences of {root}")
    trackers, coverage = _coverage({t: v for t, v in entries.items() if v is not None})
    if options.highlight is not None and options.highlight not in trackers:
        raise ValueError(f"--highlight: unknown tracker {options.highlight!r} (trackers: {', '.join(sorted(trackers))})")
    # warnings only for a report that is built (an error stays one line), and only for trackers it scores
    # (an unscored one is listed with its reason)
    known = [s.name for s in sequences] + [f.name for f in failures]
    failed = [f.name for f in failures]
    ctx.notes.extend(n for t in trackers if (n := _unmatched_files_note(out_dir, t, external.get(t), known, failed)))
    nested = nested_result_folders(out_dir)
    if nested:
        ctx.notes.append(f"{len(nested)} folder{'s' if len(nested) > 1 else ''} of {shown_name(str(out_dir))} "
                         f"hold{'' if len(nested) > 1 else 's'} no result file of {'their' if len(nested) > 1 else 'its'} "
                         f"own, only in a sub-folder ({', '.join(list(nested.values())[:3])}): not scored; give such "
                         f"a folder with --include NAME=PATH")
    said = [shown_name(" ".join(str(m).split())) for m in [*(w.message for w in loading), *ctx.notes]]
    report = Report(dataset=dataset, thresholds=_thresholds(), trackers=trackers,
                    protocol=None if protocol == _protocols.DEFAULT_PROTOCOL else _protocols.PROTOCOLS[protocol],
                    skipped_trackers=empty, unscored=unscored or None, coverage=coverage,
                    include_incomplete=bool(options.include_incomplete), highlight=options.highlight,
                    comparisons=_comparisons(trackers, pairs, empty),
                    warnings=said or None)
    write_report(out_dir, report)
    _give_warnings(loading if not options.run_end else [], ctx.notes)   # a run's own load gave its load warnings
    return report


def _give_warnings(loading: list[warnings.WarningMessage], notes: list[str]) -> None:
    """The report's warnings, once it is written: the dataset's load warnings as they were raised, then the
    scoring's notes (each one line on the CLI)."""
    for w in loading:
        warnings.warn(w.message if isinstance(w.message, Warning) else str(w.message), w.category, stacklevel=3)
    for note in notes:
        warnings.warn(note, stacklevel=3)


def report_or_error(out_dir: str | os.PathLike, root: str | os.PathLike,
                    options: ReportOptions) -> tuple[Report | None, str | None]:
    """The report of every tracker under OUT, as a run's last step (`options.run_end` set by the run):
    (report, None), or (None, the reason on one line) when it cannot be built or written. `eval` and
    `sweep` end with it. A test split, whose ground truth is withheld, is (None, None): no report is due."""
    from ..io.errors import one_line
    try:
        return build_report(out_dir, root, options), None
    except WithheldGroundTruth:
        return None, None
    except (ValueError, OSError) as exc:
        return None, one_line(exc)


def _load_scored(root: pathlib.Path, options: ReportOptions) -> tuple[list, list, list[str], list]:
    """(sequences, load failures, names of the withheld sequences, the sequences to score) of the
    dataset at `root`. Raises ValueError (one line) when no sequence loads or every one is withheld."""
    sequences, failures = load_dataset(root, options.format, ranges=options.ranges, one_based=options.one_based)
    if not sequences:
        # a failure of the whole dataset is named after ROOT: say ROOT once
        why = ((failures[0].message if failures[0].name == str(root) else str(failures[0])) if failures
               else "no sequences found")
        raise ValueError(f"no sequence could be loaded from {root}: {why}")
    # a test split publishes only the first box: its sequences are scored by the benchmark's server
    withheld = [s.name for s in sequences if withheld_ground_truth(s)]
    scored = [s for s in sequences if s.name not in set(withheld)]
    if not scored:
        raise WithheldGroundTruth(f"{root}: the ground truth of every sequence is withheld (a test split): score it "
                                  f"on the benchmark's server (jaxstaple export OUT --to got10k|trackingnet --zip)")
    return sequences, failures, withheld, scored


def _tracker_names(out_dir: pathlib.Path, trackers: Sequence[str] | None) -> list[str]:
    """The tracker folders of OUT to score: `trackers` (each must be a folder of OUT), or every one.
    Raises ValueError (one line) for a missing folder or when there is none."""
    if trackers is None:
        trackers = list_trackers(out_dir)
    else:
        trackers = list(trackers)
        for t in trackers:
            if not (out_dir / t).is_dir():
                raise ValueError(f"tracker folder {out_dir / t} does not exist")
    if not trackers:
        raise ValueError(f"no results in {out_dir} (expected {out_dir}/<tracker>/<seq>.txt)")
    return trackers


def _dataset_info(root: pathlib.Path, format: str, sequences: list, failures: list, withheld: list[str],
                  scored: list) -> DatasetInfo:
    """What was loaded (every sequence, its attributes, the load failures and the withheld ones) and
    what is scored (num_sequences, num_frames: the scored sequences only)."""
    labels = [s.dataset for s in sequences if s.dataset and s.dataset != "unknown"]
    return DatasetInfo(
        # the plots' "on <name>": only when every sequence comes from one dataset (a mixed tree has none)
        name=labels[0] if labels and len(set(labels)) == 1 and len(labels) == len(sequences) else "",
        labels={label: labels.count(label) for label in sorted(set(labels))},
        root=str(root),
        format=detect_format(root) if format == "auto" else format,
        num_sequences=len(scored),
        num_frames=int(sum(s.num_frames for s in scored)),
        sequences=[s.name for s in sequences],
        attributes={s.name: list(s.attributes) for s in sequences},
        load_failures=[LoadFailure(name=f.name, message=f.message) for f in failures],
        withheld=withheld,
    )


def _thresholds() -> Thresholds:
    return Thresholds(precision_px=_curve(metrics.PRECISION_THRESHOLDS, THRESHOLD_DIGITS),
                      success_iou=_curve(metrics.SUCCESS_THRESHOLDS, THRESHOLD_DIGITS),
                      norm_precision=_curve(metrics.NORM_PRECISION_THRESHOLDS, THRESHOLD_DIGITS))
