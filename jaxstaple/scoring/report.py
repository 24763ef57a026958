"""Reports recomputed from result files alone (plus the dataset's ground truth).

`build_report(out_dir, root)` reads OUT/<tracker>/<seq>.txt (and times/), scores every tracker with
`metrics`, and writes:

    OUT/report.json                        everything below, machine readable (NaN written as null)
    OUT/report.md                          Markdown tables: overall, per attribute, per sequence
    OUT/plots/precision.png, success.png   all ranked trackers on one plot, legend 'name [score]' sorted by
                                           score (+ .pdf and .svg with matplotlib, the [plots] extra)
    OUT/plots/attr_<name>_precision.png / attr_<name>_success.png   the same per attribute

    OUT/report.csv                         one row per tracker and sequence, plus an OVERALL row per tracker
    OUT/report.tex                         the overall table as a LaTeX booktabs tabular

A tracker is scored on the sequences whose result file is complete (`results.is_done`); the others
are listed as missing or incomplete, and the table shows how many sequences each tracker covers.
Coverage: the evaluated sequences are those any tracker scored; a tracker that scored fewer of them
is *incomplete*: it is left out of the ranking and the plots (unless include_incomplete), and marked
with '*' wherever it is shown, because a mean over other sequences is not comparable.
FPS has one definition per protocol: frames / seconds summed over the per-frame times files, i.e. the
tracker's own time per frame without decoding or compilation (what the UAV123 toolkit reports); under
protocol="got10k" got10k's mean(1/t) over the frames. A non-default `protocol` (`scoring.protocols`)
scores with that toolkit's rules and every output shows what it defines (report["protocol"] names it).
Numbers in report.json are rounded to 6 decimals (thresholds to 4, FPS to 2).

`compare=[("A", "B"), ...]` adds paired comparisons (`scoring.compare.compare_scores`: mean of the
per-sequence difference A - B of precision and AUC, bootstrap 95% interval, won / lost / tied, the
sequences that flipped) over the sequences both trackers scored: a "comparisons" list in report.json
and a "Comparisons" section in report.md. They are empty when nothing is compared.
"""
from __future__ import annotations

import contextvars
import csv
import dataclasses
import inspect
import io
import json
import math
import os
import pathlib
import re
import shutil
import sys
import tempfile

import numpy as np

from ..datasets import detect_format, load_dataset, withheld_ground_truth
from ..io import outputs
from ..io.errors import UserError
from . import compare as _compare
from . import metrics
from . import protocols as _protocols
from .markdown import md_escape
from .plots import norm_precision_plot, precision_plot, success_plot
from .results import (
    AmbiguousResultFile,
    IncompleteResult,
    MalformedResult,
    atomic_write_text,
    list_trackers,
    read_damaged,
    read_external_boxes,
    read_result,
    result_path,
)

__all__ = ["build_report", "report_main", "format_table", "format_csv", "format_latex", "format_comparisons",
           "parse_compare_pairs", "attribute_file_stem", "ranked"]

REPORT_JSON = "report.json"
REPORT_MD = "report.md"
REPORT_CSV = "report.csv"
REPORT_TEX = "report.tex"
PLOTS_DIR = "plots"


SCORE_DIGITS = 6        # a fraction of frames: 6 decimals is finer than one frame in a million
THRESHOLD_DIGITS = 4    # thresholds are multiples of 0.05 or whole pixels: 4 decimals removes float noise
FPS_DIGITS = 2
FPS_HEADER = "FPS (tracker time)"
FPS_DEFINITION = ("FPS: frames / tracker seconds from the per-frame times files (the tracker's own time per "
                  "frame, without decoding or compilation, as the UAV123 toolkit reports it).")


def _num(x, digits: int = SCORE_DIGITS):
    """float for JSON, rounded to `digits` decimals: NaN/inf -> None."""
    if x is None:
        return None
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _curve(c, digits: int = SCORE_DIGITS):
    return [_num(v, digits) for v in np.asarray(c, dtype=np.float64)]


def attribute_file_stem(attribute: str) -> str:
    """File-name-safe form of an attribute code ('FOC/OV' -> 'FOC_OV')."""
    return re.sub(r"[^A-Za-z0-9]+", "_", attribute).strip("_") or "attr"


def _benchmark_metrics(score) -> dict:
    """Normalized precision (LaSOT / TrackingNet) and GOT-10k's AO / SR of a SequenceScore or Summary."""
    out = {"norm_precision": _num(score.norm_precision), "norm_precision_auc": _num(score.norm_precision_auc),
           "ao": _num(score.ao), "sr50": _num(score.sr50), "sr75": _num(score.sr75),
           "norm_precision_curve": None if score.norm_precision_curve is None else _curve(score.norm_precision_curve)}
    if isinstance(score, metrics.Summary):
        out.update(ao_pooled=_num(score.ao_pooled), sr50_pooled=_num(score.sr50_pooled),
                   sr75_pooled=_num(score.sr75_pooled), num_valid_frames=int(score.num_valid_frames))
    return out


def _summary_dict(summary: metrics.Summary) -> dict:
    return {
        "num_sequences": summary.num_sequences,
        "precision_20": _num(summary.precision),
        "auc": _num(summary.auc),
        "precision_curve": _curve(summary.precision_curve),
        "success_curve": _curve(summary.success_curve),
        **_benchmark_metrics(summary),
    }


def _fmt(x, digits=3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _parse_includes(include) -> dict[str, pathlib.Path]:
    """`--include` values ('NAME=PATH', or a {name: path} dict) -> {name: folder}; ValueError (one line)
    for a malformed value or a missing folder."""
    if not include:
        return {}
    items = include.items() if isinstance(include, dict) else []
    if not isinstance(include, dict):
        for value in ([include] if isinstance(include, str) else include):
            name, sep, path = str(value).partition("=")
            if not sep or not name.strip() or not path.strip():
                raise ValueError(f"--include takes NAME=PATH (a tracker name and a folder of <seq>.txt), got {value!r}")
            items.append((name.strip(), path.strip()))
    out = {}
    for name, path in items:
        result_path(".", name, "x")        # a plain name, as for any tracker
        folder = pathlib.Path(path)
        if not folder.is_dir():
            raise ValueError(f"--include {name}={path}: no such folder")
        out[name] = folder
    return out


def ranked(report: dict) -> list[tuple[str, dict]]:
    """(name, entry) of the ranked trackers, best AUC first (ties by name): the complete ones, and
    the incomplete ones too when the report was built with include_incomplete."""
    include = report.get("include_incomplete", False)
    rows = [(n, t) for n, t in report["trackers"].items() if t.get("complete", True) or include]
    key = _protocol_columns(report)[0][1] if report.get("protocol") else "auc"
    return sorted(rows, key=lambda kv: (-(kv[1][key] if kv[1][key] is not None else -1.0), kv[0]))


def _unranked(report: dict) -> list[tuple[str, dict]]:
    names = {n for n, _ in ranked(report)}
    return sorted(((n, t) for n, t in report["trackers"].items() if n not in names), key=lambda kv: kv[0])


def _label(name: str, entry: dict) -> str:
    name = md_escape(name)
    return name if entry.get("complete", True) else f"{name}*"


def _protocol_entry(name: str) -> dict:
    """report["protocol"]: the protocol's name and its rules in words."""
    return dataclasses.asdict(_protocols.PROTOCOLS[name])


# (header, report key, digits) of the overall numbers each non-default protocol defines, ranking key first
_PROTOCOL_COLUMNS = {
    "pysot": [("Success AUC", "auc", 3), ("Precision@20px", "precision_20", 3),
              ("Norm. precision@0.2", "norm_precision", 3)],
    "otb": [("Success AUC", "auc", 3), ("Precision@20px", "precision_20", 3)],
    "got10k": [("AO (pooled)", "ao", 3), ("SR@0.5 (pooled)", "sr50", 3), ("SR@0.75 (pooled)", "sr75", 3)],
}
_PROTOCOL_FPS = {"got10k": "FPS (got10k: mean 1/t)"}


def _protocol_columns(report: dict) -> list[tuple[str, str, int]]:
    name = report["protocol"]["name"]
    return _PROTOCOL_COLUMNS[name] + [(_PROTOCOL_FPS.get(name, FPS_HEADER), "fps", 1)]


def _pair_keys(report: dict) -> tuple[tuple[str, str], str]:
    """The two per-attribute / per-sequence numbers of the report's protocol and their caption."""
    if report.get("protocol", {}).get("name") == "got10k":
        return ("ao", "sr50"), "AO / SR@0.5"
    return ("precision_20", "auc"), "precision@20px / AUC"


def format_table(report: dict) -> str:
    """The overall Markdown table of a report dict: one row per ranked tracker, best AUC first; the
    incomplete trackers (marked '*') follow, unranked, below a note."""
    total = report["dataset"]["num_sequences"]
    lines = [f"| Tracker | Precision@20px | Success AUC | {FPS_HEADER} | Sequences |",
             "|---|---:|---:|---:|---:|"]
    if report.get("protocol"):
        cols = _protocol_columns(report)
        lines = ["| Tracker | " + " | ".join(h for h, _, _ in cols) + " | Sequences |",
                 "|---|" + "---:|" * (len(cols) + 1)]
    for name, t in ranked(report) + _unranked(report):
        if report.get("protocol"):
            lines.append(f"| {_label(name, t)} | " + " | ".join(_fmt(t.get(k), d) for _, k, d in cols)
                         + f" | {t['num_sequences']}/{total} |")
            continue
        lines.append(f"| {_label(name, t)} | {_fmt(t['precision_20'])} | {_fmt(t['auc'])} | "
                     f"{_fmt(t['fps'], 1)} | {t['num_sequences']}/{total} |")
    evaluated = report.get("coverage", {}).get("num_evaluated")
    if any(not t.get("complete", True) for t in report["trackers"].values()):
        how = "ranked and plotted as asked" if report.get("include_incomplete") else "not ranked, not plotted"
        lines.append(f"\n\\* incomplete: scored fewer than the {evaluated} sequences evaluated ({how}).")
    for name, why in (report.get("unscored") or {}).items():     # a tracker is never silently absent
        lines.append(f"\nnot scored: {md_escape(name)}: {md_escape(why)}")
    return "\n".join(lines)


def format_benchmark_table(report: dict) -> str:
    """The other benchmarks' headline numbers, same row order as `format_table`: normalized precision
    at 0.2 and its AUC (LaSOT / TrackingNet), AO, SR@0.5, SR@0.75 (GOT-10k; means over sequences)."""
    lines = ["| Tracker | Norm. precision@0.2 | Norm. precision AUC | AO | SR@0.5 | SR@0.75 |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, t in ranked(report) + _unranked(report):
        lines.append(f"| {_label(name, t)} | {_fmt(t.get('norm_precision'))} | {_fmt(t.get('norm_precision_auc'))} | "
                     f"{_fmt(t.get('ao'))} | {_fmt(t.get('sr50'))} | {_fmt(t.get('sr75'))} |")
    return "\n".join(lines)


def format_csv(report: dict) -> str:
    """report.csv: one row per tracker and sequence, then an OVERALL row per tracker."""
    head = ["tracker", "sequence", "complete", "num_frames", "num_valid", "precision_20", "auc", "fps",
            "norm_precision", "norm_precision_auc", "ao", "sr50", "sr75"]
    extra = ("norm_precision", "norm_precision_auc", "ao", "sr50", "sr75")
    buf = io.StringIO()
    # the csv module quotes a cell holding ',', '"' or a line break (a sequence named 'a,b'); plain cells as before
    rows = csv.writer(buf, lineterminator="\n")
    rows.writerow(head)

    def cell(v):
        return "" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))

    for name in sorted(report["trackers"]):
        t = report["trackers"][name]
        for seq, r in sorted(t["sequences"].items(), key=lambda kv: kv[0].lower()):
            rows.writerow([cell(v) for v in (name, seq, int(t.get("complete", True)), r["num_frames"],
                                              r["num_valid"], r["precision_20"], r["auc"], r["fps"],
                                              *(r.get(k) for k in extra))])
        frames = sum(r["num_frames"] for r in t["sequences"].values())
        valid = sum(r["num_valid"] for r in t["sequences"].values())
        rows.writerow([cell(v) for v in (name, "OVERALL", int(t.get("complete", True)), frames, valid,
                                          t["precision_20"], t["auc"], t["fps"], *(t.get(k) for k in extra))])
    return buf.getvalue()


_TEX_ESCAPES = {"\\": r"\textbackslash{}", "_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#", "$": r"\$",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                # the default OT1 font prints these three as other glyphs (an em dash, inverted ! and ?)
                "|": r"\textbar{}", "<": r"\textless{}", ">": r"\textgreater{}"}


def _tex(text: str) -> str:
    """`text` with LaTeX's special characters escaped (tracker names such as 'ours_v2'); control
    characters become spaces (a blank line would end the tabular)."""
    return "".join(_TEX_ESCAPES.get(ch, " " if ord(ch) < 32 or ord(ch) == 127 else ch) for ch in text)


def format_latex(report: dict) -> str:
    """report.tex: the overall table as a booktabs tabular (best value of each column in bold; the
    incomplete trackers below a midrule, marked with an asterisk, not bolded), then the other benchmarks'
    numbers and the per-attribute table, as report.md has them."""
    if report.get("protocol"):
        return _latex_protocol(report)
    rows, unranked = ranked(report), _unranked(report)
    best = {}
    for key in ("precision_20", "auc", "fps"):
        values = [t[key] for _, t in rows if t[key] is not None]
        best[key] = max(values) if values else None

    def cell(t, key, digits, complete):
        v = t[key]
        if v is None:
            return "--"
        text = f"{v:.{digits}f}"
        is_best = complete and best[key] is not None and round(v, digits) == round(best[key], digits)
        return rf"\textbf{{{text}}}" if is_best else text

    ds = report["dataset"]
    lines = [r"\begin{tabular}{lrrrr}", r"\toprule",
             r"Tracker & Precision@20px & Success AUC & FPS & Sequences \\", r"\midrule"]
    for group, complete in ((rows, True), (unranked, False)):
        if not group:
            continue
        if not complete:
            lines.append(r"\midrule")
        for name, t in group:
            label = _tex(name) + ("" if t.get("complete", True) else "$^*$")
            lines.append(f"{label} & {cell(t, 'precision_20', 3, complete)} & {cell(t, 'auc', 3, complete)} & "
                         f"{cell(t, 'fps', 1, complete)} & {t['num_sequences']}/{ds['num_sequences']} \\\\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines + _latex_benchmarks(report) + _latex_attributes(report)) + "\n"


def _latex_protocol(report: dict) -> str:
    """report.tex under a non-default protocol: the numbers it defines (bold: the best complete value
    of each column), then a per-attribute tabular of its two headline numbers when there are attributes."""
    rows, unranked = ranked(report), _unranked(report)
    cols = _protocol_columns(report)
    best = {k: max((t[k] for _, t in rows if t.get(k) is not None), default=None) for _, k, _ in cols}

    def cell(v, key, digits, complete):
        if v is None:
            return "--"
        text = f"{v:.{digits}f}"
        bold = complete and best.get(key) is not None and round(v, digits) == round(best[key], digits)
        return rf"\textbf{{{text}}}" if bold else text

    total = report["dataset"]["num_sequences"]
    lines = [rf"% scoring protocol: {report['protocol']['name']} ({_tex(report['protocol']['source'])})",
             r"\begin{tabular}{l" + "r" * (len(cols) + 1) + "}", r"\toprule",
             "Tracker & " + " & ".join(_tex(h) for h, _, _ in cols) + r" & Sequences \\", r"\midrule"]
    for group, complete in ((rows, True), (unranked, False)):
        if group and not complete:
            lines.append(r"\midrule")
        for name, t in group:
            label = _tex(name) + ("" if t.get("complete", True) else "$^*$")
            lines.append(f"{label} & " + " & ".join(cell(t.get(k), k, d, complete) for _, k, d in cols)
                         + f" & {t['num_sequences']}/{total} \\\\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines + _latex_attributes(report)) + "\n"


def _latex_benchmarks(report: dict) -> list[str]:
    """The default protocol's other headline numbers as a second tabular (report.md's benchmark table:
    normalized precision at 0.2 and its AUC, AO, SR@0.5, SR@0.75, means over sequences), same row order."""
    lines = ["", "% other benchmarks' numbers (means over sequences)", r"\begin{tabular}{lrrrrr}", r"\toprule",
             r"Tracker & Norm. precision@0.2 & Norm. precision AUC & AO & SR@0.5 & SR@0.75 \\", r"\midrule"]
    for name, t in ranked(report) + _unranked(report):
        label = _tex(name) + ("" if t.get("complete", True) else "$^*$")
        cells = ["--" if t.get(k) is None else f"{t[k]:.3f}" for k in ("norm_precision", "norm_precision_auc", "ao",
                                                                         "sr50", "sr75")]
        lines.append(f"{label} & " + " & ".join(cells) + r" \\")
    return lines + [r"\bottomrule", r"\end{tabular}"]


def _latex_attributes(report: dict) -> list[str]:
    """A per-attribute tabular of the protocol's two headline numbers (none when no sequence has attributes)."""
    trackers = sorted(report["trackers"])
    attrs = sorted({a for t in report["trackers"].values() for a in t["attributes"]})
    if not attrs:
        return []
    (k1, k2), caption = _pair_keys(report)
    lines = ["", f"% per attribute: {caption} (sequences)", r"\begin{tabular}{l" + "r" * len(trackers) + "}",
             r"\toprule", "Attribute & " + " & ".join(_tex(_label(n, report["trackers"][n])) for n in trackers)
             + r" \\", r"\midrule"]
    for a in attrs:
        cells = []
        for n in trackers:
            s = report["trackers"][n]["attributes"].get(a)
            cells.append("--" if s is None else f"{_fmt(s[k1])} / {_fmt(s[k2])} ({s['num_sequences']})")
        lines.append(f"{_tex(a)} & " + " & ".join(cells) + r" \\")
    return lines + [r"\bottomrule", r"\end{tabular}"]


def _protocol_sentence(report: dict) -> str:
    """report.md's definitions paragraph under a non-default protocol: its rules, as report["protocol"] holds them."""
    ds, p = report["dataset"], report["protocol"]
    speed = ("FPS: got10k's mean over every frame of 1 / its tracker time." if p["name"] == "got10k"
             else FPS_DEFINITION)
    return (f"Dataset: `{ds['root']}` (format `{ds['format']}`, {ds['num_sequences']} sequences, "
            f"{ds['num_frames']} frames). Scoring protocol `{p['name']}` ({p['source']}): NaN ground-truth rows: "
            f"{p['nan_rows']}; invalid boxes: {p['invalid_boxes']}; first frame: {p['first_frame']}; boxes past "
            f"the frame edge: {p['frame_edge']}; overall numbers: {p['averaging']}. {speed}")


def _markdown(report: dict) -> str:
    ds = report["dataset"]
    trackers = sorted(report["trackers"])
    parts = [
        "# Tracking report (OPE)",
        "",
        f"Dataset: `{ds['root']}` (format `{ds['format']}`, {ds['num_sequences']} sequences, "
        f"{ds['num_frames']} frames). Precision: fraction of frames with centre error <= 20 px. "
        "Success AUC: mean over 21 IoU thresholds 0..1 of the fraction of frames with IoU > threshold. "
        "Frames with NaN ground truth are left out; scores are means over sequences. " + FPS_DEFINITION,
        "",
        format_table(report),
        "",
    ]
    if report.get("protocol"):
        parts[2] = _protocol_sentence(report)
    else:
        parts += [format_benchmark_table(report), ""]
    if ds.get("withheld"):
        parts += [f"Not scored ({len(ds['withheld'])} sequences): the ground truth is withheld (a test split, "
                  f"first box only); score them on the benchmark's server.", ""]
    if ds["load_failures"]:
        parts += ["Sequences that could not be loaded:", ""]
        parts += [f"- {md_escape(f['name'])}: {md_escape(f['message'])}" for f in ds["load_failures"]] + [""]
    for name in trackers:
        t = report["trackers"][name]
        if t["missing"] or t["incomplete"]:
            parts.append(f"{md_escape(name)}: missing {len(t['missing'])} ({md_escape(', '.join(t['missing'])) or '-'}), "
                         f"incomplete {len(t['incomplete'])} ({md_escape(', '.join(t['incomplete'])) or '-'}).")
    parts += _damaged_lines(report, trackers)
    (k1, k2), caption = _pair_keys(report)
    attrs = sorted({a for t in report["trackers"].values() for a in t["attributes"]})
    if attrs:
        parts += ["", f"## Per attribute ({caption})", "",
                  "| Attribute | " + " | ".join(_label(n, report["trackers"][n]) for n in trackers) + " |",
                  "|---|" + "---:|" * len(trackers)]
        for a in attrs:
            cells = []
            for name in trackers:
                s = report["trackers"][name]["attributes"].get(a)
                cells.append("-" if s is None else f"{_fmt(s[k1])} / {_fmt(s[k2])} ({s['num_sequences']})")
            parts.append(f"| {md_escape(a)} | " + " | ".join(cells) + " |")
    seqs = sorted({s for t in report["trackers"].values() for s in t["sequences"]}, key=str.lower)
    if seqs:
        parts += ["", f"## Per sequence ({caption})", "",
                  "| Sequence | " + " | ".join(_label(n, report["trackers"][n]) for n in trackers) + " |",
                  "|---|" + "---:|" * len(trackers)]
        for s in seqs:
            cells = []
            for name in trackers:
                r = report["trackers"][name]["sequences"].get(s)
                cells.append("-" if r is None else f"{_fmt(r[k1])} / {_fmt(r[k2])}")
            parts.append(f"| {md_escape(s)} | " + " | ".join(cells) + " |")
    if report.get("comparisons"):
        parts += ["", format_comparisons(report)]
    return "\n".join(parts) + "\n"


def _damaged_lines(report: dict, trackers) -> list[str]:
    """report.md's note of the results tracked through damaged frames (--accept-damaged-frames; the
    records OUT/<tracker>/damaged/<seq>.json): nothing when there are none, so other reports are unchanged."""
    lines = []
    for name in trackers:
        for seq, d in sorted(report["trackers"][name].get("damaged", {}).items(), key=lambda kv: kv[0].lower()):
            frames = ", ".join(f"{f['index']} ({f['why']})" for f in d["frames"]) or "not found again"
            count = "?" if d["count"] is None else d["count"]
            lines.append(f"- {md_escape(name)} / {md_escape(seq)}: {count} damaged frame(s) tracked, frames "
                         f"{md_escape(frames)}")
    if not lines:
        return []
    return ["", "Results tracked through damaged frames (`--accept-damaged-frames`; records in "
            "OUT/<tracker>/damaged/, frames 0-based):", "", *lines]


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
                 one_based: bool | None = None, compare=None, include_incomplete: bool = False,
                 highlight: str | None = None, include=None, protocol: str | None = None) -> dict:
    """Score every tracker under `out_dir` on the dataset at `root`; write report.json/.md and plots.

    Args:
      out_dir: results folder OUT (OUT/<tracker>/<seq>.txt in the dataset's convention).
      root, format, ranges, one_based: the dataset, as for `load_dataset`.
      trackers: tracker folder names to include (default: every tracker folder of OUT).
      compare: pairs (A, B) of tracker names to compare, or `--compare` strings ('A,B', 'A,B;C,D');
        see `parse_compare_pairs`. Default none.
      include_incomplete: rank and plot the trackers that scored fewer sequences than the others
        (marked '*'); by default they are listed, marked, but not ranked or plotted.
      highlight: a tracker drawn on top, thicker, in every plot (the paper's own).
      include: other trackers' published raw results, {name: folder of <seq>.txt} or ['NAME=PATH', ...]
        (`results.read_external_boxes`: commas, tabs or spaces; the dataset's convention); scored like
        the rest (no FPS: they have no times files).
      protocol: the scoring rules (`protocols.PROTOCOLS`: jaxstaple (default), pysot, got10k, otb);
        a non-default one is named in report["protocol"] and in every output.
    Sequences whose ground truth is withheld (test splits: only the first box) are not scored; they are
    listed in report["dataset"]["withheld"].

    Returns the report dict (the content of report.json). Raises ValueError with a one-line message
    when OUT or ROOT is missing, no sequence loads, a named tracker has no folder or nothing that can
    be scored, a result file is malformed (`results.read_result`), there are no complete results at
    all, or a comparison names an unknown tracker or a pair without a common sequence (then nothing
    is written). A tracker found in OUT (not named) without any complete result is listed in
    report["unscored"] with the reason, and the tables say so.
    """
    pairs = parse_compare_pairs(compare)
    protocol = _protocols.check_protocol(protocol)
    out_dir, root = pathlib.Path(out_dir), pathlib.Path(root)
    if not out_dir.is_dir():
        from ..io.staging import dangling_link
        why = (dangling_link(out_dir) or f"{out_dir} is a file, not a folder" if out_dir.is_symlink() or out_dir.exists()
               else None)
        raise ValueError(f"results folder {why}" if why else f"results folder {out_dir} does not exist")
    if not root.is_dir():
        raise ValueError(f"dataset root {root} does not exist")
    # the write guard's checks before any scoring: no report inside the dataset, none over a user's file
    outputs.check_outputs([("the results folder", str(out_dir))], roots=[("the dataset root", str(root))])
    check_report_writable(out_dir)
    sequences, failures, withheld, scored = _load_scored(root, format, ranges, one_based)
    named = trackers is not None
    trackers = _tracker_names(out_dir, trackers)
    report = {
        "dataset": _dataset_entry(root, format, sequences, failures, withheld, scored),
        "thresholds": _thresholds(),
        "trackers": {},
    }
    if protocol != _protocols.DEFAULT_PROTOCOL:
        # only then: the default report stays byte for byte what it was
        report["protocol"] = _protocol_entry(protocol)
    external = _parse_includes(include)
    for name in external:
        if name in trackers:
            raise ValueError(f"--include {name}=...: OUT already has a tracker called {name!r}")
    attributes = {s.name: s.attributes for s in sequences}
    for tracker in [*trackers, *external]:
        report["trackers"][tracker] = _tracker_entry(out_dir, tracker, scored, attributes, external.get(tracker),
                                                    protocol)
    empty = [t for t, v in report["trackers"].items() if v is None]
    for t in empty:
        del report["trackers"][t]
    unscored = {t: _why_unscored(out_dir, t, scored, external.get(t)) for t in empty}
    for t, why in unscored.items():
        if named or t in external:      # a tracker the user asked for is never left out in silence
            raise UserError(f"tracker {t}: nothing can be scored: {why}")
    if not report["trackers"]:
        raise ValueError(f"no complete results in {out_dir} for the {len(sequences)} sequences of {root}")
    report["skipped_trackers"] = empty
    if unscored:                        # only then: a report of scorable trackers keeps its bytes
        report["unscored"] = unscored
    report["coverage"] = _coverage(report["trackers"])
    report["include_incomplete"] = bool(include_incomplete)
    if highlight is not None and highlight not in report["trackers"]:
        raise ValueError(f"--highlight: unknown tracker {highlight!r} (trackers: {', '.join(sorted(report['trackers']))})")
    report["highlight"] = highlight
    report["comparisons"] = _comparisons(report, pairs, empty)
    _write_report(out_dir, report)
    return report


def _load_scored(root: pathlib.Path, format, ranges, one_based) -> tuple[list, list, list[str], list]:
    """(sequences, load failures, names of the withheld sequences, the sequences to score) of the
    dataset at `root`. Raises ValueError (one line) when no sequence loads or every one is withheld."""
    sequences, failures = load_dataset(root, format, ranges=ranges, one_based=one_based)
    if not sequences:
        why = failures[0] if failures else "no sequences found"
        raise ValueError(f"no sequence could be loaded from {root}: {why}")
    # a test split publishes only the first box: its sequences are scored by the benchmark's server
    withheld = [s.name for s in sequences if withheld_ground_truth(s)]
    scored = [s for s in sequences if s.name not in set(withheld)]
    if not scored:
        raise WithheldGroundTruth(f"{root}: the ground truth of every sequence is withheld (a test split): score it "
                                  f"on the benchmark's server (jaxstaple export OUT --to got10k|trackingnet --zip)")
    return sequences, failures, withheld, scored


def _tracker_names(out_dir: pathlib.Path, trackers) -> list[str]:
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


def _dataset_entry(root: pathlib.Path, format, sequences, failures, withheld, scored) -> dict:
    """report["dataset"]: what was loaded (every sequence, its attributes, the load failures and the
    withheld ones) and what is scored (num_sequences, num_frames: the scored sequences only)."""
    labels = [s.dataset for s in sequences if s.dataset and s.dataset != "unknown"]
    return {
        # the plots' "on <name>": only when every sequence comes from one dataset (a mixed tree has none)
        "name": labels[0] if labels and len(set(labels)) == 1 and len(labels) == len(sequences) else "",
        "labels": {label: labels.count(label) for label in sorted(set(labels))},
        "root": str(root),
        "format": detect_format(root) if format == "auto" else format,
        "num_sequences": len(scored),
        "num_frames": int(sum(s.num_frames for s in scored)),
        "sequences": [s.name for s in sequences],
        "attributes": {s.name: list(s.attributes) for s in sequences},
        "load_failures": [{"name": f.name, "message": f.message} for f in failures],
        "withheld": withheld,
    }


def _thresholds() -> dict:
    """report["thresholds"]: the x axes of the precision (px), success (IoU) and normalized precision curves."""
    return {
        "precision_px": _curve(metrics.PRECISION_THRESHOLDS, THRESHOLD_DIGITS),
        "success_iou": _curve(metrics.SUCCESS_THRESHOLDS, THRESHOLD_DIGITS),
        "norm_precision": _curve(metrics.NORM_PRECISION_THRESHOLDS, THRESHOLD_DIGITS),
    }


def _read_result(out_dir: pathlib.Path, tracker: str, seq, folder: pathlib.Path | None) -> tuple:
    """One tracker's result for `seq`, from OUT or (folder given) an --include folder:
    ("ok", boxes (T, 4), times (T,) or None, None), ("missing", None, None, None) when there is no
    file, ("incomplete", None, None, error) when it does not hold one line per frame (and, for an
    --include file, when it is unreadable); error: the reader's message on one line. Only OUT's
    results have times. A malformed file of OUT raises `results.MalformedResult` (UserError), except in the
    report that ends a run (`_RUN_END`), where it, and a box file of the user's without times, is incomplete."""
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
    if _RUN_END.get():      # the report that ends an eval / sweep: a file of the user's fails its sequence only
        path = result_path(out_dir, tracker, seq.name)
        times = path.parent / "times" / f"{seq.name}_time.txt"
        if path.is_file() and not times.is_file() and not outputs.is_ours(path):
            return "incomplete", None, None, (f"{path} was not written by jaxstaple (a file of the user's, which "
                                              f"the run did not replace): not scored")
        try:
            result = read_result(out_dir, tracker, seq)
        except MalformedResult as exc:
            return "incomplete", None, None, " ".join(str(exc).split())
        except FileNotFoundError:
            return "missing", None, None, None
        except IncompleteResult as exc:
            return "incomplete", None, None, " ".join(str(exc).split())
        return "ok", result.boxes, result.times, None
    try:
        result = read_result(out_dir, tracker, seq)
    except FileNotFoundError:
        return "missing", None, None, None
    except IncompleteResult as exc:
        return "incomplete", None, None, " ".join(str(exc).split())
    return "ok", result.boxes, result.times, None


# set while the report that ends a run is built (`report_or_error`): a result file that is not jaxstaple's
# (the run already named it, and left it as it was) makes its sequence incomplete instead of stopping the report
_RUN_END: contextvars.ContextVar[bool] = contextvars.ContextVar("jaxstaple_report_run_end", default=False)


def _why_unscored(out_dir: pathlib.Path, tracker: str, scored, folder) -> str:
    """Why `tracker` has no complete result: the first incomplete file's problem, or that none exists."""
    where = folder if folder is not None else out_dir / tracker
    for seq in scored:
        status, _, _, error = _read_result(out_dir, tracker, seq, folder)
        if status == "incomplete":
            return error or f"the result for {seq.name} is incomplete"
    return f"{where} holds no result file for any of the {len(scored)} sequences"


def _tracker_entry(out_dir: pathlib.Path, tracker: str, scored, attributes, folder,
                   protocol: str = _protocols.DEFAULT_PROTOCOL) -> dict | None:
    """report["trackers"][tracker] (without "complete"): the summary over the sequences it has a
    complete result for, its FPS (frames / seconds summed over the timed ones), per sequence and per
    attribute scores, the missing and incomplete sequences; None when it has no complete result.
    `folder`: an --include folder (the entry then names it and lists the read errors), or None."""
    scores, per_seq, missing, incomplete, errors, damaged = [], {}, [], [], {}, {}
    frames_timed, seconds, all_times = 0, 0.0, []
    for seq in scored:
        status, boxes, times, error = _read_result(out_dir, tracker, seq, folder)
        if status != "ok":
            (missing if status == "missing" else incomplete).append(seq.name)
            if error is not None and folder is not None:
                errors[seq.name] = error
            continue
        score = _protocols.score_sequence(boxes, seq, protocol)
        scores.append(score)
        all_times.append(times)
        seq_fps = None
        if times is not None and times.sum() > 0:       # read_result: finite, >= 0
            frames_timed += times.size
            seconds += float(times.sum())
            seq_fps = times.size / float(times.sum())
        if protocol == "got10k":
            seq_fps = _protocols.got10k_speed([times])
        per_seq[seq.name] = _sequence_entry(score, seq_fps)
        record = read_damaged(out_dir, tracker, seq.name) if folder is None else None
        if record is not None:
            damaged[seq.name] = {"count": record.get("count"),
                                 "frames": [{"index": f.get("index"), "why": f.get("why")}
                                            for f in record["frames"] if isinstance(f, dict)]}
    if not scores:
        return None
    entry = _summary_dict(_protocols.summarize(scores, protocol))
    fps = frames_timed / seconds if seconds > 0 else None
    if protocol == "got10k":
        fps = _protocols.got10k_speed(all_times)        # got10k's own figure: mean(1/t) over the frames
    entry.update({
        "fps": _num(fps, FPS_DIGITS),
        "sequences": per_seq,
        "attributes": {a: _summary_dict(s) for a, s in _protocols.per_attribute(scores, attributes, protocol).items()},
        "missing": missing,
        "incomplete": incomplete,
    })
    if folder is not None:
        entry.update(external=str(folder), errors=errors)
    if damaged:               # only then: a report without damaged frames is as before
        entry["damaged"] = damaged
    return entry


def _sequence_entry(score: metrics.SequenceScore, fps: float | None) -> dict:
    """One sequence's row of a tracker entry; the scores are None when no frame has valid ground truth."""
    return {
        "num_frames": score.num_frames,
        "num_valid": score.num_valid,
        "precision_20": _num(score.precision) if score.num_valid else None,
        "auc": _num(score.auc) if score.num_valid else None,
        "fps": _num(fps, FPS_DIGITS),
        "precision_curve": _curve(score.precision_curve),
        "success_curve": _curve(score.success_curve),
        **(_benchmark_metrics(score) if score.num_valid else
           {k: None for k in ("norm_precision", "norm_precision_auc", "ao", "sr50", "sr75", "norm_precision_curve")}),
    }


def _coverage(trackers: dict) -> dict:
    """report["coverage"]: the evaluated sequences (those any tracker scored) and the incomplete
    trackers (fewer of them). Sets each entry's "complete" in `trackers` on the way."""
    evaluated = sorted({s for t in trackers.values() for s in t["sequences"]}, key=str.lower)
    for t in trackers.values():
        t["complete"] = len(t["sequences"]) == len(evaluated)
    return {"num_evaluated": len(evaluated), "evaluated": evaluated,
            "incomplete_trackers": sorted(n for n, t in trackers.items() if not t["complete"])}


# the plots a report writes (PNG, and PDF / SVG with matplotlib): an older report's that the new one does
# not rewrite (an attribute gone) are replaced by nothing, so plots/ always shows one report
_REPORT_PLOT = re.compile(r"^(precision|success|norm_precision|attr_.+_(precision|success))\.(png|pdf|svg)$")


def _report_targets(out_dir: pathlib.Path) -> list[pathlib.Path]:
    """The files of OUT a new report replaces: report.json / .md / .csv / .tex and the report plots there."""
    plots = out_dir / PLOTS_DIR
    stale = sorted(p for p in plots.iterdir() if p.is_file() and _REPORT_PLOT.match(p.name)) if plots.is_dir() else []
    return [out_dir / n for n in (REPORT_JSON, REPORT_MD, REPORT_CSV, REPORT_TEX)] + stale


def check_report_writable(out_dir) -> None:
    """UserError (one line, naming the file) when a report would replace a file of OUT that jaxstaple did
    not write (a report.md of the user's, say; the rule is `io.outputs.check_replaceable`'s). Eval and
    sweep call it before they track anything."""
    for path in _report_targets(pathlib.Path(out_dir)):
        outputs.check_replaceable(path, "report file", elsewhere="use another --out")


def _write_report(out_dir: pathlib.Path, report: dict) -> None:
    """report.json (NaN refused: `_num` has made them None), .md, .csv, .tex and the plots, under OUT,
    replaced all or nothing: everything is written into a hidden folder OUT/.report.*/ first, and
    only when all of it is there are the files renamed into place (the old ones put back if a rename
    fails). A full disk leaves the previous report whole; the error names the file meant. Nothing is
    written when a file the report replaces is not jaxstaple's (`check_report_writable`)."""
    check_report_writable(out_dir)
    try:
        stage = pathlib.Path(tempfile.mkdtemp(prefix=".report.", dir=out_dir))
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(out_dir / REPORT_JSON)) from None
    try:
        try:
            with outputs.writing_into(stage):     # the stage's own record, left behind with the stage
                atomic_write_text(stage / REPORT_JSON, json.dumps(report, indent=1, allow_nan=False) + "\n")
                atomic_write_text(stage / REPORT_MD, _markdown(report))
                atomic_write_text(stage / REPORT_CSV, format_csv(report))
                atomic_write_text(stage / REPORT_TEX, format_latex(report))
                _plots(stage / PLOTS_DIR, report)
        except OSError as exc:          # name OUT's file, not the staged one
            name = str(exc.filename or "")
            meant = out_dir / os.path.relpath(name, stage) if name.startswith(str(stage)) else name or None
            raise OSError(exc.errno, exc.strerror or str(exc), None if meant is None else str(meant)) from None
        _swap_in(stage, out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _swap_in(stage: pathlib.Path, out_dir: pathlib.Path) -> None:
    """Rename every file under `stage` to the same place under OUT; OUT's old files (and the old
    report plots not rewritten) go to stage/.old/ first and are restored if any rename fails."""
    new = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file() and p.name != outputs.MANIFEST)
    plots = out_dir / PLOTS_DIR
    stale = sorted(p.relative_to(out_dir) for p in plots.iterdir()
                   if p.is_file() and _REPORT_PLOT.match(p.name)) if plots.is_dir() else []
    old = stage / ".old"
    moved_out, moved_in, current = [], [], pathlib.Path(REPORT_JSON)
    try:
        for current in sorted(set(new) | set(stale)):
            if (out_dir / current).is_file():
                (old / current).parent.mkdir(parents=True, exist_ok=True)
                os.replace(out_dir / current, old / current)
                moved_out.append(current)
        for current in new:
            (out_dir / current).parent.mkdir(parents=True, exist_ok=True)
            outputs.record(out_dir / current, stage / current, root=out_dir, what="report file")
            os.replace(stage / current, out_dir / current)
            moved_in.append(current)
    except OSError as exc:
        for rel in moved_in:
            os.replace(out_dir / rel, stage / rel)
        for rel in moved_out:
            os.replace(old / rel, out_dir / rel)
        raise OSError(exc.errno, exc.strerror or str(exc), str(out_dir / current)) from None


def _arr(curve) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in curve], dtype=np.float64)


def _plots(folder: pathlib.Path, report: dict) -> None:
    trackers = dict(ranked(report))         # incomplete trackers only when asked for, then marked
    style = {"dataset": report["dataset"].get("name") or None, "highlight": report.get("highlight"),
             "marked": tuple(n for n, t in trackers.items() if not t.get("complete", True))}
    if style["highlight"] not in trackers:
        style["highlight"] = None
    precision_plot(folder / "precision.png", [(n, _arr(t["precision_curve"])) for n, t in trackers.items()], **style)
    # GOT-10k ranks by AO: its legend shows AO (the got10k protocol's pooled one), not the 21-threshold AUC
    use_ao = report.get("protocol", {}).get("name") == "got10k" or report["dataset"].get("name") == "GOT-10k"
    suffix = ", legend: AO" if use_ao else ""

    def ao(entries):
        return {n: np.nan if s.get("ao") is None else s["ao"] for n, s in entries.items()} if use_ao else None

    success_plot(folder / "success.png", [(n, _arr(t["success_curve"])) for n, t in trackers.items()],
                 **({"title": "Success plots of OPE - legend: AO"} if use_ao else {}), scores=ao(trackers), **style)
    norm = [(n, _arr(t["norm_precision_curve"])) for n, t in trackers.items() if t.get("norm_precision_curve")]
    if norm:
        norm_precision_plot(folder / "norm_precision.png", norm, **style)
    attrs = sorted({a for t in trackers.values() for a in t["attributes"]})
    for a in attrs:
        have = {n: t["attributes"][a] for n, t in trackers.items() if a in t["attributes"]}
        n_seq = max(s["num_sequences"] for s in have.values())
        stem = attribute_file_stem(a)
        precision_plot(folder / f"attr_{stem}_precision.png",
                       [(n, _arr(s["precision_curve"])) for n, s in have.items()],
                       title=f"Precision plots of OPE - {a} ({n_seq})", **style)
        success_plot(folder / f"attr_{stem}_success.png",
                     [(n, _arr(s["success_curve"])) for n, s in have.items()],
                     title=f"Success plots of OPE - {a} ({n_seq}){suffix}", scores=ao(have), **style)


class WithheldGroundTruth(ValueError):
    """Every sequence is of a test split (only the first box published): there is nothing to score here."""


def report_or_error(out_dir, root, format: str = "auto", protocol: str | None = None) -> tuple[dict | None, str | None]:
    """The report of every tracker under OUT, as a run's last step: (report, None), or (None, the reason
    on one line) when it cannot be built or written. `eval` and `sweep` end with it. A test split, whose
    ground truth is withheld, is (None, None): no report is due (its note is `withheld_note`)."""
    from ..io.errors import one_line
    token = _RUN_END.set(True)
    try:
        return build_report(out_dir, root, format, protocol=protocol), None
    except WithheldGroundTruth:
        return None, None
    except (ValueError, OSError) as exc:
        return None, one_line(exc)
    finally:
        _RUN_END.reset(token)


def print_run_end(summary: dict, out_dir) -> int:
    """The end of an `eval` / `sweep` printout: the failures, then the report's table (or, on stderr,
    why there is none). Returns the exit code: 1 when something failed or the report could not be
    built or written, else 0."""
    if summary["failed"]:
        print(f"{len(summary['failed'])} failed:")
        for line in summary["failed"]:
            print(f"  {line}")
    if summary["report"] is not None:
        print()
        print(format_table(summary["report"]))
        print(f"\nwrote {pathlib.Path(out_dir) / REPORT_JSON} and plots/")
    elif summary["report_error"]:
        print(f"no report: {summary['report_error']}", file=sys.stderr)
    elif summary.get("withheld"):       # a test split: the results are for the benchmark's server, as documented
        print(f"no report: the ground truth of every sequence is withheld (a test split); the results are in "
              f"{out_dir}: pack them with `jaxstaple export {out_dir} --root ROOT --to got10k|trackingnet --zip`")
    return 1 if summary["failed"] or summary["report_error"] else 0


def report_main(out_dir, root, format: str = "auto", compare=None, *, trackers=None, ranges=None,
                one_based: bool | None = None, include_incomplete: bool = False, highlight: str | None = None,
                include=None, protocol: str | None = None) -> int:
    """CLI body of `jaxstaple report OUT --root ROOT [...]`: build the report (arguments as for
    `build_report`), print the table (and the Comparisons section when `compare` names pairs), return 0, or
    1 when a sequence of the dataset could not be loaded (each one listed after the table).

    Raises ValueError with a one-line message on bad input (missing folder, no results, unknown
    tracker or no common sequence in a comparison).
    """
    report = build_report(out_dir, root, format, trackers=trackers, compare=compare, ranges=ranges,
                          one_based=one_based, include_incomplete=include_incomplete, highlight=highlight,
                          include=include, protocol=protocol)
    print(format_table(report))
    if report["comparisons"]:
        print("\n" + format_comparisons(report))
    out_dir = pathlib.Path(out_dir)
    print(f"\nwrote {out_dir / REPORT_JSON}, {REPORT_MD}, {REPORT_CSV}, {REPORT_TEX} and {out_dir / PLOTS_DIR}/")
    failures = report["dataset"]["load_failures"]
    if failures:        # the report scores the others; the table's counts alone would not say one is missing
        print(f"{len(failures)} not loaded (not in the report):")
        for f in failures:
            print(f"  {f['name']}: {f['message']}")
    return 1 if failures else 0
