"""The body of every `jaxstaple` command: each takes its argparse namespace (`cli.parser`), calls the layer
that does the work and prints what it did; each returns the exit code (bad input raises UserError: the
CLI prints one line and exits 2)."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, cast

from ..io.errors import WorkerError, one_line
from ..io.interrupts import Terminated
from ..run.track import interrupt_code
from .flags import parse_box
from .report_commands import print_run_end, report_main
from .streams import fresh_line

if TYPE_CHECKING:
    from ..run.summary import RunSummary, SweepRun

__all__ = ["cmd_track", "cmd_demo", "cmd_eval", "cmd_sweep", "cmd_report", "cmd_show", "cmd_export",
           "interrupted_words"]


def interrupted_words(exc: BaseException) -> str:
    """'terminated (SIGTERM)', 'stdout closed after N lines' (track --jsonl -) or 'interrupted': the first words
    of the interrupt message."""
    from ..run.track import StdoutClosed
    if isinstance(exc, StdoutClosed):
        return str(exc)
    return "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"


def cmd_track(args: argparse.Namespace) -> int:
    """`track`: every input and output is checked before the first box is written (`run.track`); prints
    the boxes written, or on Ctrl-C how many were kept (exit 130, 143 for SIGTERM). A live or real-time run
    (or one with --jsonl) adds its summary (frames, dropped, latency p50 / p99) to that line; with --jsonl -
    stdout holds only the JSON lines, so the line goes to stderr."""
    import jaxstaple as js

    from ..run.track import TrackRequest, track_source
    request = TrackRequest(source=args.source, box=parse_box(args.box), box_text=args.box, tracker=args.tracker,
                           out=args.out, diagnostics=args.diagnostics, render=args.render,
                           color_names=args.color_names, accept_damaged=args.accept_damaged_frames,
                           realtime=args.realtime, jsonl=args.jsonl, stall_timeout=args.stall_timeout,
                           source_fps=args.source_fps)

    def interrupted(exc: BaseException, written: int, summary: str | None) -> None:
        # nothing tracked: no output was replaced (--out and --jsonl both hold what they held before)
        kept = f"{written} boxes written to {args.out}" if written else \
            f"before the first box: nothing written, {args.out} left as it was"
        print(f"{fresh_line()}jaxstaple track: {interrupted_words(exc)}: {kept}" + (f" ({summary})" if summary else ""),
              file=sys.stderr)
    result = track_source(request, js.make_tracker, interrupted)
    if result.code:
        return result.code
    damaged = f", {result.damaged} damaged frames tracked" if result.damaged else ""
    summary = f" ({result.summary})" if result.summary else ""
    print(f"{result.written} boxes written to {args.out}" + (f", video {args.render}" if args.render else "")
          + damaged + summary, file=sys.stderr if args.jsonl == "-" else sys.stdout)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """`demo`: track the built-in synthetic sequence (`run.demo`), print precision and success; returns 0."""
    import jaxstaple as js

    from ..run.demo import DEMO_FRAME_HW, run_demo
    result = run_demo(args.tracker, args.frames, args.out, js.track, color_names=args.color_names)
    height, width = DEMO_FRAME_HW
    print(f"tracker {args.tracker} on a synthetic {result.frames}-frame sequence ({width}x{height}):")
    print(f"  precision@20px {result.precision:.3f}   success AUC {result.auc:.3f}   "
          f"{result.frames / result.seconds:.1f} frames/s including compilation")
    print(f"  wrote {', '.join(str(f) for f in result.files)}")
    return 0


def _interruptible(command: str, kept: str, out: str, run: Callable[[], RunSummary]) -> tuple[RunSummary | None, int]:
    """(summary, 0) of `run()`, the body of `eval` or `sweep`; (None, code) when it was interrupted (130,
    143 for SIGTERM: `kept` results are kept in OUT, said on stderr) or a worker process died (1)."""
    try:
        return run(), 0
    except KeyboardInterrupt as exc:
        print(f"{fresh_line()}jaxstaple {command}: {interrupted_words(exc)}; finished {kept} are kept in {out} "
              f"(rerun to resume)", file=sys.stderr)
        return None, interrupt_code(exc)
    except WorkerError as exc:
        print(f"{fresh_line()}jaxstaple {command}: error: {one_line(exc)}", file=sys.stderr)
        return None, 1


def cmd_eval(args: argparse.Namespace) -> int:
    """`eval`: 0 when every sequence ran, 1 when some failed (the others have their results) or a worker
    process died, 2 for unusable arguments (one line)."""
    from ..run import evaluation
    from ..run.options import RunOptions
    options = RunOptions.from_args(args)
    summary, code = _interruptible("eval", "sequences", args.out,
                                   lambda: evaluation.evaluate(args.root, args.trackers, args.out, options))
    if summary is None:
        return code
    for name, t in summary.trackers.items():
        fps = f", {t.frames / t.seconds:.1f} frames/s wall clock" if t.seconds > 0 and t.frames else ""
        compiled = f" (+ {t.compile_s:.1f} s compiling)" if t.compile_s > 1.0 else ""
        damaged_frames = sum(t.damaged.values())
        damaged = f", {damaged_frames} damaged frames tracked" if damaged_frames else ""
        print(f"{name}: {len(t.done)} done, {len(t.skipped)} already complete, "
              f"{len(t.failed)} failed{fps}{compiled}{damaged}")
    return print_run_end(summary, args.out)


def cmd_sweep(args: argparse.Namespace) -> int:
    """`sweep`: 0 when every setting x sequence ran, 1 when some failed (the others have their results) or a
    worker process died (or every Ray worker was lost); unusable arguments raise UserError (the CLI
    prints one line and exits 2)."""
    from ..run import sweep
    from ..run.options import RunOptions
    options = RunOptions.from_args(args)
    summary, code = _interruptible("sweep", "results", args.out, lambda: sweep.sweep(
        args.root, args.tracker, args.settings, args.out, options, yes=args.yes,
        on_plan=lambda line: print(line, file=sys.stderr, flush=True)))
    if summary is None:
        return code
    grid = cast("SweepRun", summary.sweep)      # a sweep's summary always has its grid
    fps = f", {grid.frames / grid.seconds:.1f} frames/s wall clock" if grid.seconds > 0 and grid.frames else ""
    procs = grid.stats.procs
    workers = "Ray workers" if grid.stats.engine == "ray" else "worker processes"
    each = f" in each of {procs} {workers}" if procs > 1 else ""
    print(f"{grid.tracker}: {len(grid.settings)} setting{'' if len(grid.settings) == 1 else 's'}, {grid.frames} "
          f"frames tracked{fps}; "
          f"{grid.programs} compiled program(s), traced {grid.traces} time(s){each}"
          + (f" (+ {grid.compile_s:.1f} s compiling)" if grid.compile_s > 1.0 else ""))
    for s in grid.settings:
        print(f"  {s.name}: {len(s.done)} done, {len(s.skipped)} already complete, {len(s.failed)} failed")
    return print_run_end(summary, args.out)


def cmd_report(args: argparse.Namespace) -> int:
    """`report`: rebuild the report of OUT, print its table; the exit code of `report_commands.report_main`."""
    from ..scoring.report import ReportOptions
    trackers = None if args.trackers is None else [t.strip() for t in args.trackers.split(",") if t.strip()]
    return report_main(args.out, args.root, ReportOptions(
        format=args.format, compare=args.compare, trackers=trackers, ranges=args.ranges, one_based=args.one_based,
        include_incomplete=args.include_incomplete, highlight=args.highlight, include=args.include,
        protocol=args.protocol))


def cmd_show(args: argparse.Namespace) -> int:
    """The `show` subcommand: draw, print where the output went, return 0."""
    from ..scoring.viewer import ShowOptions, show
    trackers = None if args.trackers is None else [t.strip() for t in args.trackers.split(",") if t.strip()]
    path = show(args.out, args.root, args.seq, ShowOptions(
        trackers=trackers, render=args.render, format=args.format, diagnostics=args.diagnostics,
        diagnostics_of=args.diagnostics_of, tiles=args.tiles, fps=args.fps))
    print(f"wrote {path}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """The `export` subcommand's body (argparse namespace from `add_export_parser`); returns 0, or 1 when a
    sequence of the dataset could not be loaded (listed; not exported) or a server zip was not packed because
    it would lack sequences (`ExportSummary.unpacked`, said on stderr).
    Raises UserError with a one-line message on bad input."""
    from ..scoring.export import ExportOptions, export_results
    summary = export_results(args.out, args.root, args.to, ExportOptions(
        dest=args.dest, trackers=args.trackers, format=args.format, dataset_name=args.dataset_name, zip=args.zip,
        param=args.param))
    for name, entry in summary.trackers.items():
        note = f", {len(entry.missing)} without a complete result" if entry.missing else ""
        print(f"{name}: {len(entry.exported)} sequence{'' if len(entry.exported) == 1 else 's'}{note}")
    if summary.no_times:
        print(f"note: {len(summary.no_times)} results have no times file (no time file written for them)",
              file=sys.stderr)
    for note in summary.notes:
        print(f"note: {note}", file=sys.stderr)
    for z in summary.zips:
        print(f"packed {z}")
    print(f"wrote {summary.files} files for {summary.target} under {summary.dest}")
    if summary.failures:        # as `report`: a sequence that did not load is not in the export, and the exit says so
        print(f"{len(summary.failures)} not loaded (not exported):")
        for line in summary.failures:
            print(f"  {line}")
    return 1 if summary.failures or summary.unpacked else 0
