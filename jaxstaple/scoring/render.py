"""A `Report` as text: report.json, report.md (tables, per attribute, per sequence, comparisons), report.csv
and report.tex. Pure functions of the report (`scoring.report_data`): nothing here scores, reads or writes.

Row order everywhere: the ranked trackers (`ranked`: best ranking score first, ties by name), then the
unranked ones (incomplete, marked '*'). A non-default protocol shows the numbers it defines
(`protocol_columns`) and says its rules in words.
"""
from __future__ import annotations

import csv
import io
import json

from .compare import TIE_TOLERANCE, bootstrap_settings
from .markdown import md_escape
from .protocols import Protocol
from .report_data import Report, ScoreSummary, SequenceReport, TrackerReport

__all__ = ["format_json", "format_markdown", "format_table", "format_benchmark_table", "format_csv", "format_latex",
           "format_comparisons", "ranked", "protocol_columns", "FPS_HEADER", "FPS_DEFINITION"]

FPS_HEADER = "FPS (tracker time)"
FPS_DEFINITION = ("FPS: frames / tracker seconds from the per-frame times files (the tracker's own time per "
                  "frame, without decoding or compilation, as the UAV123 toolkit reports it).")

# (header, TrackerReport field, digits) of the overall numbers each non-default protocol defines, ranking key first
_PROTOCOL_COLUMNS = {
    "pysot": [("Success AUC", "auc", 3), ("Precision@20px", "precision_20", 3),
              ("Norm. precision@0.2", "norm_precision", 3)],
    "otb": [("Success AUC", "auc", 3), ("Precision@20px", "precision_20", 3)],
    "got10k": [("AO (pooled)", "ao", 3), ("SR@0.5 (pooled)", "sr50", 3), ("SR@0.75 (pooled)", "sr75", 3)],
}
_PROTOCOL_FPS = {"got10k": "FPS (got10k: mean 1/t)"}
_BENCHMARK_FIELDS = ("norm_precision", "norm_precision_auc", "ao", "sr50", "sr75")

Rows = list[tuple[str, TrackerReport]]


def format_json(report: Report) -> str:
    """report.json: the report's dict, indented by 1 (NaN refused: the report holds None instead)."""
    return json.dumps(report.to_dict(), indent=1, allow_nan=False) + "\n"


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def ranked(report: Report) -> Rows:
    """(name, tracker) of the ranked trackers, best ranking score first (AUC; the protocol's first
    column), ties by name: the complete ones, and the incomplete ones too with include_incomplete."""
    rows = [(n, t) for n, t in report.trackers.items() if t.complete or report.include_incomplete]
    key = protocol_columns(report.protocol)[0][1] if report.protocol else "auc"

    def order(kv: tuple[str, TrackerReport]) -> tuple[float, str]:
        value = getattr(kv[1], key)
        return -(value if value is not None else -1.0), kv[0]

    return sorted(rows, key=order)


def _unranked(report: Report) -> Rows:
    names = {n for n, _ in ranked(report)}
    return sorted(((n, t) for n, t in report.trackers.items() if n not in names), key=lambda kv: kv[0])


def _label(name: str, tracker: TrackerReport) -> str:
    name = md_escape(name)
    return name if tracker.complete else f"{name}*"


def protocol_columns(protocol: Protocol) -> list[tuple[str, str, int]]:
    """(header, field, digits) of the overall table under a report's (non-default) protocol."""
    name = protocol.name
    return _PROTOCOL_COLUMNS[name] + [(_PROTOCOL_FPS.get(name, FPS_HEADER), "fps", 1)]


def _pair_fields(report: Report) -> tuple[tuple[str, str], str]:
    """The two per-attribute / per-sequence numbers of the report's protocol and their caption."""
    if report.protocol is not None and report.protocol.name == "got10k":
        return ("ao", "sr50"), "AO / SR@0.5"
    return ("precision_20", "auc"), "precision@20px / AUC"


def _pair_cell(scores: ScoreSummary | SequenceReport, fields: tuple[str, str]) -> str:
    return f"{_fmt(getattr(scores, fields[0]))} / {_fmt(getattr(scores, fields[1]))}"


def format_table(report: Report) -> str:
    """The overall Markdown table: one row per ranked tracker, best first; the incomplete trackers
    (marked '*') follow, unranked, below a note; trackers that could not be scored say why."""
    total = report.dataset.num_sequences
    lines = [f"| Tracker | Precision@20px | Success AUC | {FPS_HEADER} | Sequences |",
             "|---|---:|---:|---:|---:|"]
    if report.protocol:
        cols = protocol_columns(report.protocol)
        lines = ["| Tracker | " + " | ".join(h for h, _, _ in cols) + " | Sequences |",
                 "|---|" + "---:|" * (len(cols) + 1)]
    for name, t in ranked(report) + _unranked(report):
        if report.protocol:
            lines.append(f"| {_label(name, t)} | " + " | ".join(_fmt(getattr(t, k), d) for _, k, d in cols)
                         + f" | {t.num_sequences}/{total} |")
            continue
        lines.append(f"| {_label(name, t)} | {_fmt(t.precision_20)} | {_fmt(t.auc)} | "
                     f"{_fmt(t.fps, 1)} | {t.num_sequences}/{total} |")
    if any(not t.complete for t in report.trackers.values()):
        how = "ranked and plotted as asked" if report.include_incomplete else "not ranked, not plotted"
        lines.append(f"\n\\* incomplete: scored fewer than the {report.coverage.num_evaluated} sequences "
                     f"evaluated ({how}).")
    for name, why in (report.unscored or {}).items():     # a tracker is never silently absent
        lines.append(f"\nnot scored: {md_escape(name)}: {md_escape(why)}")
    return "\n".join(lines)


def format_benchmark_table(report: Report) -> str:
    """The other benchmarks' headline numbers, same row order as `format_table`: normalized precision
    at 0.2 and its AUC (LaSOT / TrackingNet), AO, SR@0.5, SR@0.75 (GOT-10k; means over sequences, as every
    number of the default protocol: the headers say so, since GOT-10k's own AO pools the frames, which
    `--protocol got10k` reports and can rank trackers the other way)."""
    lines = ["| Tracker | Norm. precision@0.2 | Norm. precision AUC | AO (seq. mean) | SR@0.5 (seq. mean) "
             "| SR@0.75 (seq. mean) |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, t in ranked(report) + _unranked(report):
        lines.append(f"| {_label(name, t)} | " + " | ".join(_fmt(getattr(t, k)) for k in _BENCHMARK_FIELDS) + " |")
    return "\n".join(lines)


# report.csv's summary row per tracker, in its `sequence` column: no sequence may carry that name
CSV_SUMMARY_ROW = "OVERALL"


def format_csv(report: Report) -> str:
    """report.csv: one row per tracker and sequence, then an OVERALL row per tracker."""
    head = ["tracker", "sequence", "complete", "num_frames", "num_valid", "precision_20", "auc", "fps",
            *_BENCHMARK_FIELDS]
    buf = io.StringIO()
    # the csv module quotes a cell holding ',', '"' or a line break (a sequence named 'a,b'); plain cells as they are
    rows = csv.writer(buf, lineterminator="\n")
    rows.writerow(head)

    def cell(v: object) -> str:
        return "" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))

    for name in sorted(report.trackers):
        t = report.trackers[name]
        for seq, r in sorted(t.sequences.items(), key=lambda kv: kv[0].lower()):
            rows.writerow([cell(v) for v in (name, seq, int(t.complete), r.num_frames, r.num_valid, r.precision_20,
                                              r.auc, r.fps, *(getattr(r, k) for k in _BENCHMARK_FIELDS))])
        frames = sum(r.num_frames for r in t.sequences.values())
        valid = sum(r.num_valid for r in t.sequences.values())
        rows.writerow([cell(v) for v in (name, CSV_SUMMARY_ROW, int(t.complete), frames, valid, t.precision_20, t.auc,
                                          t.fps, *(getattr(t, k) for k in _BENCHMARK_FIELDS))])
    return buf.getvalue()


_TEX_ESCAPES = {"\\": r"\textbackslash{}", "_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#", "$": r"\$",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                # the default OT1 font prints these three as other glyphs (an em dash, inverted ! and ?)
                "|": r"\textbar{}", "<": r"\textless{}", ">": r"\textgreater{}"}


def _tex(text: str) -> str:
    """`text` with LaTeX's special characters escaped (tracker names such as 'ours_v2'); control
    characters become spaces (a blank line would end the tabular)."""
    return "".join(_TEX_ESCAPES.get(ch, " " if ord(ch) < 32 or ord(ch) == 127 else ch) for ch in text)


def _tex_label(name: str, tracker: TrackerReport) -> str:
    return _tex(name) + ("" if tracker.complete else "$^*$")


def _tex_overall(report: Report, cols: list[tuple[str, str, int]]) -> list[str]:
    """The rows of the overall tabular: `cols` (header, field, digits) per tracker, the best complete
    value of each column in bold; the unranked trackers below a midrule, never bold."""
    rows, unranked = ranked(report), _unranked(report)
    best = {k: max((getattr(t, k) for _, t in rows if getattr(t, k) is not None), default=None) for _, k, _ in cols}

    def cell(v: float | None, key: str, digits: int, complete: bool) -> str:
        if v is None:
            return "--"
        text = f"{v:.{digits}f}"
        top = best[key]
        bold = complete and top is not None and round(v, digits) == round(top, digits)
        return rf"\textbf{{{text}}}" if bold else text

    lines = []
    for group, complete in ((rows, True), (unranked, False)):
        if group and not complete:
            lines.append(r"\midrule")
        for name, t in group:
            lines.append(f"{_tex_label(name, t)} & " + " & ".join(cell(getattr(t, k), k, d, complete) for _, k, d in cols)
                         + f" & {t.num_sequences}/{report.dataset.num_sequences} \\\\")
    return lines


def format_latex(report: Report) -> str:
    """report.tex: the overall table as a booktabs tabular (best value of each column in bold; the
    incomplete trackers below a midrule, marked with an asterisk, not bolded), then the other benchmarks'
    numbers (default protocol) and the per-attribute table, as report.md has them."""
    if report.protocol:
        cols = protocol_columns(report.protocol)
        head = [rf"% scoring protocol: {report.protocol.name} ({_tex(report.protocol.source)})",
                r"\begin{tabular}{l" + "r" * (len(cols) + 1) + "}", r"\toprule",
                "Tracker & " + " & ".join(_tex(h) for h, _, _ in cols) + r" & Sequences \\", r"\midrule"]
        benchmarks: list[str] = []
    else:
        cols = [("Precision@20px", "precision_20", 3), ("Success AUC", "auc", 3), ("FPS", "fps", 1)]
        head = [r"\begin{tabular}{lrrrr}", r"\toprule",
                r"Tracker & Precision@20px & Success AUC & FPS & Sequences \\", r"\midrule"]
        benchmarks = _latex_benchmarks(report)
    lines = head + _tex_overall(report, cols) + [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines + benchmarks + _latex_attributes(report)) + "\n"


def _latex_benchmarks(report: Report) -> list[str]:
    """The default protocol's other headline numbers as a second tabular (report.md's benchmark table:
    normalized precision at 0.2 and its AUC, AO, SR@0.5, SR@0.75, means over sequences), same row order."""
    lines = ["", "% other benchmarks' numbers (means over sequences)", r"\begin{tabular}{lrrrrr}", r"\toprule",
             r"Tracker & Norm. precision@0.2 & Norm. precision AUC & AO (seq. mean) & SR@0.5 (seq. mean) & "
             r"SR@0.75 (seq. mean) \\", r"\midrule"]
    for name, t in ranked(report) + _unranked(report):
        cells = ["--" if getattr(t, k) is None else f"{getattr(t, k):.3f}" for k in _BENCHMARK_FIELDS]
        lines.append(f"{_tex_label(name, t)} & " + " & ".join(cells) + r" \\")
    return lines + [r"\bottomrule", r"\end{tabular}"]


def _attributes(report: Report) -> list[str]:
    return sorted({a for t in report.trackers.values() for a in t.attributes})


def _latex_attributes(report: Report) -> list[str]:
    """A per-attribute tabular of the protocol's two headline numbers (none when no sequence has attributes)."""
    trackers = sorted(report.trackers)
    attrs = _attributes(report)
    if not attrs:
        return []
    fields, caption = _pair_fields(report)
    lines = ["", f"% per attribute: {caption} (sequences)", r"\begin{tabular}{l" + "r" * len(trackers) + "}",
             r"\toprule", "Attribute & " + " & ".join(_tex_label(n, report.trackers[n]) for n in trackers)
             + r" \\", r"\midrule"]
    for a in attrs:
        cells = []
        for n in trackers:
            s = report.trackers[n].attributes.get(a)
            cells.append("--" if s is None else f"{_pair_cell(s, fields)} ({s.num_sequences})")
        lines.append(f"{_tex(a)} & " + " & ".join(cells) + r" \\")
    return lines + [r"\bottomrule", r"\end{tabular}"]


def _definitions(report: Report) -> str:
    """report.md's definitions paragraph: the dataset, then how each number is defined (the rules of a
    non-default protocol in words)."""
    ds, p = report.dataset, report.protocol
    dataset = f"Dataset: `{ds.root}` (format `{ds.format}`, {ds.num_sequences} sequences, {ds.num_frames} frames)."
    if p is None:
        return (f"{dataset} Precision: fraction of frames with centre error <= 20 px. "
                "Success AUC: mean over 21 IoU thresholds 0..1 of the fraction of frames with IoU > threshold. "
                "Frames with NaN ground truth are left out; scores are means over sequences. " + FPS_DEFINITION)
    speed = "FPS: got10k's mean over every frame of 1 / its tracker time." if p.name == "got10k" else FPS_DEFINITION
    return (f"{dataset} Scoring protocol `{p.name}` ({p.source}): NaN ground-truth rows: "
            f"{p.nan_rows}; invalid boxes: {p.invalid_boxes}; first frame: {p.first_frame}; boxes past "
            f"the frame edge: {p.frame_edge}; overall numbers: {p.averaging}. {speed}")


def format_markdown(report: Report) -> str:
    """report.md: definitions, the overall table (and the other benchmarks' numbers), what was not
    scored or loaded, per attribute and per sequence tables, the comparisons."""
    ds = report.dataset
    parts = ["# Tracking report (OPE)", "", _definitions(report), "", format_table(report), ""]
    if not report.protocol:
        parts += [format_benchmark_table(report), ""]
    if ds.withheld:
        parts += [f"Not scored ({len(ds.withheld)} sequences): the ground truth is withheld (a test split, "
                  f"first box only); score them on the benchmark's server.", ""]
    if ds.load_failures:
        parts += ["Sequences that could not be loaded:", ""]
        parts += [f"- {md_escape(f.name)}: {md_escape(f.message)}" for f in ds.load_failures] + [""]
    if report.warnings:
        parts += ["Warnings:", ""] + [f"- {md_escape(w)}" for w in report.warnings] + [""]
    for name in sorted(report.trackers):
        t = report.trackers[name]
        if t.missing or t.incomplete:
            parts.append(f"{md_escape(name)}: missing {len(t.missing)} ({md_escape(', '.join(t.missing)) or '-'}), "
                         f"incomplete {len(t.incomplete)} ({md_escape(', '.join(t.incomplete)) or '-'}).")
    parts += _damaged_lines(report) + _per_attribute(report) + _per_sequence(report)
    if report.comparisons:
        parts += ["", format_comparisons(report)]
    return "\n".join(parts) + "\n"


def _score_grid(report: Report, title: str, column: str, rows: list[tuple[str, dict[str, str]]]) -> list[str]:
    """A '## title' Markdown table: one row per (row name, {tracker: cell}), a column per tracker
    ('-' where a tracker has no cell)."""
    trackers = sorted(report.trackers)
    lines = ["", f"## {title}", "",
             f"| {column} | " + " | ".join(_label(n, report.trackers[n]) for n in trackers) + " |",
             "|---|" + "---:|" * len(trackers)]
    for row, cells in rows:
        lines.append(f"| {md_escape(row)} | " + " | ".join(cells.get(n, "-") for n in trackers) + " |")
    return lines


def _per_attribute(report: Report) -> list[str]:
    """Per attribute: the protocol's two headline numbers and the sequences they are means over."""
    fields, caption = _pair_fields(report)
    rows = [(a, {n: f"{_pair_cell(s, fields)} ({s.num_sequences})" for n, t in report.trackers.items()
                 if (s := t.attributes.get(a)) is not None}) for a in _attributes(report)]
    return _score_grid(report, f"Per attribute ({caption})", "Attribute", rows) if rows else []


def _per_sequence(report: Report) -> list[str]:
    fields, caption = _pair_fields(report)
    seqs = sorted({s for t in report.trackers.values() for s in t.sequences}, key=str.lower)
    rows = [(s, {n: _pair_cell(r, fields) for n, t in report.trackers.items() if (r := t.sequences.get(s)) is not None})
            for s in seqs]
    return _score_grid(report, f"Per sequence ({caption})", "Sequence", rows) if rows else []


def _damaged_lines(report: Report) -> list[str]:
    """report.md's note of the results tracked through damaged frames (--accept-damaged-frames; the
    records OUT/<tracker>/damaged/<seq>.json): nothing when there are none, so other reports are unchanged."""
    lines = []
    for name in sorted(report.trackers):
        for seq, d in sorted((report.trackers[name].damaged or {}).items(), key=lambda kv: kv[0].lower()):
            frames = ", ".join(f"{f.index} ({f.why})" for f in d.frames) or "not found again"
            count = "?" if d.count is None else d.count
            lines.append(f"- {md_escape(name)} / {md_escape(seq)}: {count} damaged frame(s) tracked, frames "
                         f"{md_escape(frames)}")
    if not lines:
        return []
    return ["", "Results tracked through damaged frames (`--accept-damaged-frames`; records in "
            "OUT/<tracker>/damaged/, frames 0-based):", "", *lines]


def format_comparisons(report: Report) -> str:
    """The "Comparisons" Markdown section ('' when the report has no comparison)."""
    if not report.comparisons:
        return ""
    boot = bootstrap_settings()
    parts = ["## Comparisons", "",
             "Paired over the sequences both trackers scored: difference = A - B per sequence, its mean, "
             "a percentile bootstrap 95% interval of the mean (sequences resampled with replacement, "
             f"{boot.num_resamples} resamples, seed {boot.seed}). Won / lost / tied counts sequences "
             f"(a tie is |difference| <= {TIE_TOLERANCE}). Per-sequence outcomes are bimodal "
             "(a track is kept or lost), so an interval that contains 0 means the difference is not resolved by these sequences."]
    for c in report.comparisons:
        parts += ["", c.markdown]
    return "\n".join(parts)
