"""What the CLI prints of a report: `jaxstaple report`'s body, and the end of an `eval` / `sweep` printout."""
from __future__ import annotations

import os
import pathlib
import sys
from typing import TYPE_CHECKING

from ..scoring.render import format_comparisons, format_table
from ..scoring.report import ReportOptions, build_report
from ..scoring.report_files import PLOTS_DIR, REPORT_CSV, REPORT_JSON, REPORT_MD, REPORT_TEX

if TYPE_CHECKING:
    from ..run.summary import RunSummary

__all__ = ["report_main", "print_run_end"]


def print_run_end(summary: RunSummary, out_dir: str | os.PathLike) -> int:
    """The end of an `eval` / `sweep` printout: the failures, then the report's table (or, on stderr,
    why there is none). Returns the exit code: 1 when something failed or the report could not be
    built or written, else 0."""
    if summary.failed:
        print(f"{len(summary.failed)} failed:")
        for line in summary.failed:
            print(f"  {line}")
    if summary.report is not None:
        print()
        print(format_table(summary.report))
        print(f"\nwrote {pathlib.Path(out_dir) / REPORT_JSON} and plots/")
    elif summary.report_error:
        print(f"no report: {summary.report_error}", file=sys.stderr)
    elif summary.withheld:       # a test split: the results are for the benchmark's server, as documented
        print(f"no report: the ground truth of every sequence is withheld (a test split); the results are in "
              f"{out_dir}: pack them with `jaxstaple export {out_dir} --root ROOT --to got10k|trackingnet --zip`")
    return 1 if summary.failed or summary.report_error else 0


def report_main(out_dir: str | os.PathLike, root: str | os.PathLike, options: ReportOptions | None = None) -> int:
    """CLI body of `jaxstaple report OUT --root ROOT [...]`: build the report (`build_report`), print the
    table (and the Comparisons section when `options.compare` names pairs), return 0, or 1 when a
    sequence of the dataset could not be loaded (each one listed after the table).

    Raises ValueError with a one-line message on bad input (missing folder, no results, unknown
    tracker or no common sequence in a comparison).
    """
    report = build_report(out_dir, root, options if options is not None else ReportOptions())
    print(format_table(report))
    if report.comparisons:
        print("\n" + format_comparisons(report))
    out_dir = pathlib.Path(out_dir)
    print(f"\nwrote {out_dir / REPORT_JSON}, {REPORT_MD}, {REPORT_CSV}, {REPORT_TEX} and {out_dir / PLOTS_DIR}/")
    failures = report.dataset.load_failures
    if failures:        # the report scores the others; the table's counts alone would not say one is missing
        print(f"{len(failures)} not loaded (not in the report):")
        for f in failures:
            print(f"  {f.name}: {f.message}")
    return 1 if failures else 0
