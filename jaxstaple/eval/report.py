"""Reports recomputed from result files alone (plus the dataset's ground truth).

`build_report(out_dir, root)` reads OUT/<tracker>/<seq>.txt (and times/), scores every tracker with
`metrics`, and writes:

    OUT/report.json                        everything below, machine readable (NaN written as null)
    OUT/report.md                          Markdown tables: overall, per attribute, per sequence
    OUT/plots/precision.png, success.png   all trackers on one plot, legend 'name [score]' sorted by score
    OUT/plots/attr_<name>_precision.png / attr_<name>_success.png   the same per attribute

A tracker is scored on the sequences whose result file is complete (`results.is_done`); the others
are listed as missing or incomplete, and the table shows how many sequences each tracker covers.
fps = frames / seconds summed over the sequences that have a complete times file.

`compare=[("A", "B"), ...]` adds paired comparisons (`eval.compare.compare_scores`: mean of the
per-sequence difference A - B of precision and AUC, bootstrap 95% interval, won / lost / tied, the
sequences that flipped) over the sequences both trackers scored: a "comparisons" list in report.json
and a "Comparisons" section in report.md. They are empty when nothing is compared.
"""
from __future__ import annotations

import inspect
import json
import math
import pathlib
import re

import numpy as np

from ..datasets import detect_format, load_dataset
from . import compare as _compare
from . import metrics
from .plots import precision_plot, success_plot
from .results import atomic_write_text, is_done, read_boxes, read_times, result_path, list_trackers

__all__ = ["build_report", "report_main", "format_table", "format_comparisons", "parse_compare_pairs",
           "attribute_file_stem"]

REPORT_JSON = "report.json"
REPORT_MD = "report.md"
PLOTS_DIR = "plots"


def _num(x):
    """float for JSON: NaN/inf -> None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _curve(c):
    return [_num(v) for v in np.asarray(c, dtype=np.float64)]


def attribute_file_stem(attribute: str) -> str:
    """File-name-safe form of an attribute code ('FOC/OV' -> 'FOC_OV')."""
    return re.sub(r"[^A-Za-z0-9]+", "_", attribute).strip("_") or "attr"


def _summary_dict(summary: metrics.Summary) -> dict:
    return {
        "num_sequences": summary.num_sequences,
        "precision_20": _num(summary.precision),
        "auc": _num(summary.auc),
        "precision_curve": _curve(summary.precision_curve),
        "success_curve": _curve(summary.success_curve),
    }


def _fmt(x, digits=3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def format_table(report: dict) -> str:
    """The overall Markdown table of a report dict: one row per tracker, best AUC first."""
    total = report["dataset"]["num_sequences"]
    rows = sorted(report["trackers"].items(),
                  key=lambda kv: (-(kv[1]["auc"] if kv[1]["auc"] is not None else -1.0), kv[0]))
    lines = ["| Tracker | Precision@20px | Success AUC | FPS | Sequences |",
             "|---|---:|---:|---:|---:|"]
    for name, t in rows:
        lines.append(f"| {name} | {_fmt(t['precision_20'])} | {_fmt(t['auc'])} | {_fmt(t['fps'], 1)} | "
                     f"{t['num_sequences']}/{total} |")
    return "\n".join(lines)


def _markdown(report: dict) -> str:
    ds = report["dataset"]
    trackers = sorted(report["trackers"])
    parts = [
        "# Tracking report (OPE)",
        "",
        f"Dataset: `{ds['root']}` (format `{ds['format']}`, {ds['num_sequences']} sequences, "
        f"{ds['num_frames']} frames). Precision: fraction of frames with centre error <= 20 px. "
        "Success AUC: mean over 21 IoU thresholds 0..1 of the fraction of frames with IoU > threshold. "
        "Frames with NaN ground truth are left out; scores are means over sequences.",
        "",
        format_table(report),
        "",
    ]
    if ds["load_failures"]:
        parts += ["Sequences that could not be loaded:", ""]
        parts += [f"- {f['name']}: {f['message']}" for f in ds["load_failures"]] + [""]
    for name in trackers:
        t = report["trackers"][name]
        if t["missing"] or t["incomplete"]:
            parts.append(f"{name}: missing {len(t['missing'])} ({', '.join(t['missing']) or '-'}), "
                         f"incomplete {len(t['incomplete'])} ({', '.join(t['incomplete']) or '-'}).")
    attrs = sorted({a for t in report["trackers"].values() for a in t["attributes"]})
    if attrs:
        parts += ["", "## Per attribute (precision@20px / AUC)", "",
                  "| Attribute | " + " | ".join(trackers) + " |",
                  "|---|" + "---:|" * len(trackers)]
        for a in attrs:
            cells = []
            for name in trackers:
                s = report["trackers"][name]["attributes"].get(a)
                cells.append("-" if s is None else f"{_fmt(s['precision_20'])} / {_fmt(s['auc'])} ({s['num_sequences']})")
            parts.append(f"| {a} | " + " | ".join(cells) + " |")
    seqs = sorted({s for t in report["trackers"].values() for s in t["sequences"]}, key=str.lower)
    if seqs:
        parts += ["", "## Per sequence (precision@20px / AUC)", "",
                  "| Sequence | " + " | ".join(trackers) + " |",
                  "|---|" + "---:|" * len(trackers)]
        for s in seqs:
            cells = []
            for name in trackers:
                r = report["trackers"][name]["sequences"].get(s)
                cells.append("-" if r is None else f"{_fmt(r['precision_20'])} / {_fmt(r['auc'])}")
            parts.append(f"| {s} | " + " | ".join(cells) + " |")
    if report.get("comparisons"):
        parts += ["", format_comparisons(report)]
    return "\n".join(parts) + "\n"


def parse_compare_pairs(values) -> list[tuple[str, str]]:
    """`--compare` values -> [(A, B), ...]. Each value is one pair 'A,B' or several 'A,B;C,D'; a list
    of values (the flag repeated) is concatenated. Raises ValueError (one line) on a malformed pair."""
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    pairs = []
    for value in values:
        if not isinstance(value, str):          # already a pair
            a, b = value
            pairs.append((str(a), str(b)))
            continue
        for item in value.split(";"):
            if not item.strip():
                continue
            names = [n.strip() for n in item.split(",")]
            if len(names) != 2 or not all(names):
                raise ValueError(f"--compare takes A,B (two tracker names), got {item.strip()!r}")
            pairs.append((names[0], names[1]))
    return pairs


def _per_sequence_scores(entry: dict) -> dict[str, tuple[float, float]]:
    """{sequence: (precision_20, auc)} of one tracker's report entry; sequences without a score (no
    valid ground-truth frame) are left out."""
    return {s: (r["precision_20"], r["auc"]) for s, r in entry["sequences"].items()
            if r["precision_20"] is not None and r["auc"] is not None}


def _bootstrap_settings() -> dict:
    """The resampling `compare_scores` uses (paired_bootstrap's defaults, its own seed)."""
    boot = inspect.signature(_compare.paired_bootstrap).parameters
    return {"num_resamples": boot["num_resamples"].default, "level": boot["level"].default,
            "seed": inspect.signature(_compare.compare_scores).parameters["seed"].default}


def _comparisons(report: dict, pairs, skipped) -> list[dict]:
    """The "comparisons" list of report.json. Raises ValueError (one line) for a name that is not a
    scored tracker and for a pair without a common sequence, before anything is written."""
    trackers = report["trackers"]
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
        entry = c.as_dict()
        entry.update({"sequences": list(c.sequences), "tie_tolerance": _compare.TIE_TOLERANCE,
                      "flip_threshold": _compare.FLIP_THRESHOLD, "bootstrap": _bootstrap_settings(),
                      "markdown": _compare.format_comparison(c)})
        out.append(entry)
    return out


def format_comparisons(report: dict) -> str:
    """The "Comparisons" Markdown section of a report dict ('' when it has no comparison)."""
    comps = report.get("comparisons") or []
    if not comps:
        return ""
    boot = _bootstrap_settings()
    parts = ["## Comparisons", "",
             "Paired over the sequences both trackers scored: difference = A - B per sequence, its mean, "
             "a percentile bootstrap 95% interval of the mean (sequences resampled with replacement, "
             f"{boot['num_resamples']} resamples, seed {boot['seed']}). Won / lost / tied counts sequences "
             f"(a tie is |difference| <= {_compare.TIE_TOLERANCE}). Per-sequence outcomes are bimodal "
             "(a track is kept or lost), so an interval that contains 0 means the difference is not resolved by these sequences."]
    for c in comps:
        parts += ["", c["markdown"]]
    return "\n".join(parts)


def build_report(out_dir, root, format: str = "auto", trackers=None, *, ranges=None,
                 one_based: bool | None = None, compare=None) -> dict:
    """Score every tracker under `out_dir` on the dataset at `root`; write report.json/.md and plots.

    Args:
      out_dir: results folder OUT (OUT/<tracker>/<seq>.txt in the dataset's convention).
      root, format, ranges, one_based: the dataset, as for `load_dataset`.
      trackers: tracker folder names to include (default: every tracker folder of OUT).
      compare: pairs (A, B) of tracker names to compare, or `--compare` strings ('A,B', 'A,B;C,D');
        see `parse_compare_pairs`. Default none.

    Returns the report dict (the content of report.json). Raises ValueError with a one-line message
    when OUT or ROOT is missing, no sequence loads, a named tracker has no folder, there are no
    complete results at all, or a comparison names an unknown tracker or a pair without a common
    sequence (then nothing is written).
    """
    pairs = parse_compare_pairs(compare)
    out_dir, root = pathlib.Path(out_dir), pathlib.Path(root)
    if not out_dir.is_dir():
        raise ValueError(f"results folder {out_dir} does not exist")
    if not root.is_dir():
        raise ValueError(f"dataset root {root} does not exist")
    sequences, failures = load_dataset(root, format, ranges=ranges, one_based=one_based)
    if not sequences:
        why = failures[0] if failures else "no sequences found"
        raise ValueError(f"no sequence could be loaded from {root}: {why}")
    if trackers is None:
        trackers = list_trackers(out_dir)
    else:
        trackers = list(trackers)
        for t in trackers:
            if not (out_dir / t).is_dir():
                raise ValueError(f"tracker folder {out_dir / t} does not exist")
    if not trackers:
        raise ValueError(f"no results in {out_dir} (expected {out_dir}/<tracker>/<seq>.txt)")

    attributes = {s.name: s.attributes for s in sequences}
    report = {
        "dataset": {
            "root": str(root),
            "format": detect_format(root) if format == "auto" else format,
            "num_sequences": len(sequences),
            "num_frames": int(sum(s.num_frames for s in sequences)),
            "sequences": [s.name for s in sequences],
            "attributes": {s.name: list(s.attributes) for s in sequences},
            "load_failures": [{"name": f.name, "message": f.message} for f in failures],
        },
        "thresholds": {
            "precision_px": _curve(metrics.PRECISION_THRESHOLDS),
            "success_iou": _curve(metrics.SUCCESS_THRESHOLDS),
        },
        "trackers": {},
    }
    for tracker in trackers:
        scores, per_seq, missing, incomplete = [], {}, [], []
        frames_timed, seconds = 0, 0.0
        for seq in sequences:
            if not is_done(out_dir, tracker, seq):
                (incomplete if result_path(out_dir, tracker, seq.name).exists() else missing).append(seq.name)
                continue
            score = metrics.evaluate_sequence(read_boxes(out_dir, tracker, seq), seq.gt_xywh, seq.name)
            scores.append(score)
            times = read_times(out_dir, tracker, seq)
            seq_fps = None
            if times is not None and np.all(np.isfinite(times)) and times.sum() > 0:
                frames_timed += times.size
                seconds += float(times.sum())
                seq_fps = times.size / float(times.sum())
            per_seq[seq.name] = {
                "num_frames": score.num_frames,
                "num_valid": score.num_valid,
                "precision_20": _num(score.precision) if score.num_valid else None,
                "auc": _num(score.auc) if score.num_valid else None,
                "fps": _num(seq_fps),
                "precision_curve": _curve(score.precision_curve),
                "success_curve": _curve(score.success_curve),
            }
        if not scores:
            report["trackers"][tracker] = None
            continue
        overall = metrics.summarize(scores)
        entry = _summary_dict(overall)
        entry.update({
            "fps": _num(frames_timed / seconds) if seconds > 0 else None,
            "sequences": per_seq,
            "attributes": {a: _summary_dict(s) for a, s in metrics.per_attribute(scores, attributes).items()},
            "missing": missing,
            "incomplete": incomplete,
        })
        report["trackers"][tracker] = entry
    empty = [t for t, v in report["trackers"].items() if v is None]
    for t in empty:
        del report["trackers"][t]
    if not report["trackers"]:
        raise ValueError(f"no complete results in {out_dir} for the {len(sequences)} sequences of {root}")
    report["skipped_trackers"] = empty
    report["comparisons"] = _comparisons(report, pairs, empty)

    atomic_write_text(out_dir / REPORT_JSON, json.dumps(report, indent=1, allow_nan=False) + "\n")
    atomic_write_text(out_dir / REPORT_MD, _markdown(report))
    _plots(out_dir / PLOTS_DIR, report)
    return report


def _arr(curve) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in curve], dtype=np.float64)


def _plots(folder: pathlib.Path, report: dict) -> None:
    trackers = report["trackers"]
    precision_plot(folder / "precision.png", [(n, _arr(t["precision_curve"])) for n, t in trackers.items()])
    success_plot(folder / "success.png", [(n, _arr(t["success_curve"])) for n, t in trackers.items()])
    attrs = sorted({a for t in trackers.values() for a in t["attributes"]})
    for a in attrs:
        have = {n: t["attributes"][a] for n, t in trackers.items() if a in t["attributes"]}
        n_seq = max(s["num_sequences"] for s in have.values())
        stem = attribute_file_stem(a)
        precision_plot(folder / f"attr_{stem}_precision.png",
                       [(n, _arr(s["precision_curve"])) for n, s in have.items()],
                       title=f"Precision plots of OPE - {a} ({n_seq})")
        success_plot(folder / f"attr_{stem}_success.png",
                     [(n, _arr(s["success_curve"])) for n, s in have.items()],
                     title=f"Success plots of OPE - {a} ({n_seq})")


def report_main(out_dir, root, format: str = "auto", compare=None) -> int:
    """CLI body of `jaxstaple report OUT --root ROOT [--compare A,B ...]`: build the report, print the
    table (and the Comparisons section when `compare` names pairs), return 0.

    Raises ValueError with a one-line message on bad input (missing folder, no results, unknown
    tracker or no common sequence in a comparison).
    """
    report = build_report(out_dir, root, format, compare=compare)
    print(format_table(report))
    if report["comparisons"]:
        print("\n" + format_comparisons(report))
    print(f"\nwrote {pathlib.Path(out_dir) / REPORT_JSON}, {pathlib.Path(out_dir) / REPORT_MD} and "
          f"{pathlib.Path(out_dir) / PLOTS_DIR}/")
    return 0
