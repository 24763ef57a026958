"""The `jaxstaple` command: track, demo, eval, sweep, report, show, export. Every command is parsed here
(`add_sweep_parser`, `add_show_parser` and `add_export_parser` build those three subcommands for a
caller's own argparse too).

Bad input ends with a one-line message on stderr and exit code 2 (`errors.UserError`, an OSError
named by path, or an argument error); Ctrl-C keeps what was written and exits 130, SIGTERM does the
same with exit code 143 (128 + 15, what a shell reports for a process SIGTERM ended, so a script
sees one code whether or not the handler ran in time): a one-line message, temporaries removed,
finished results kept. Outputs are staged
(`staging.StagedFile`): an existing file is replaced only when the run that writes it succeeds or is
interrupted, never cut short by a failure.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import re
import sys
import time

import numpy as np

from ..io.errors import UserError, WorkerError, one_line, one_line_warnings
from ..io.interrupts import Terminated, sigterm_as_interrupt
from ..io.interrupts import check as check_interrupt

__all__ = ["main", "eval_main", "parse_box"]


_BOX_SEPARATORS = re.compile(r"[,\s]+")


def parse_box(text: str) -> np.ndarray:
    """float32[4] (x, y, w, h) from 'x,y,w,h' (commas and/or spaces; negative values allowed)."""
    tokens = [t for t in _BOX_SEPARATORS.split(str(text).strip()) if t]
    try:
        vals = [float(v) for v in tokens]
    except ValueError:
        raise UserError(f"--box must be x,y,w,h: four numbers separated by commas, got {text!r}") from None
    if len(vals) != 4:
        raise UserError(f"--box must be x,y,w,h: four numbers separated by commas, got {len(vals)} value"
                        f"{'' if len(vals) == 1 else 's'} in {text!r}")
    if not all(np.isfinite(vals)):
        raise UserError(f"--box values must be finite, got {text!r}")
    limit = float(np.finfo(np.float32).max)
    if any(abs(v) > limit for v in vals):     # the cast would overflow to inf (with a numpy warning)
        raise UserError(f"--box values must fit in float32 (|v| <= {limit:.3g}), got {text!r}")
    return np.asarray(vals, np.float32)




# ----------------------------------------------------------------------------- interrupts

EXIT_INTERRUPTED = 130      # Ctrl-C (128 + SIGINT)
EXIT_TERMINATED = 143       # SIGTERM (128 + SIGTERM)


def interrupt_code(exc: BaseException) -> int:
    """The exit code of an interrupted command: 143 for SIGTERM, 130 for Ctrl-C."""
    return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED


def _interrupted(exc: BaseException) -> str:
    """'terminated (SIGTERM)' or 'interrupted': the first words of the interrupt message."""
    return "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"


# ----------------------------------------------------------------------------- numeric flags

def _int_flag(minimum: int, kind: str, why: str = ""):
    """An argparse `type` for an integer >= `minimum`; argparse names the flag ('argument --workers: must
    be ...'), `kind` says what is wanted ('a positive integer'), `why` why the minimum is what it is."""
    def parse(text: str) -> int:
        try:
            value = int(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be {kind} (>= {minimum}{why}), got {value}")
        return value
    return parse


positive_int = _int_flag(1, "a positive integer")
# demo's --frames: the first frame only initialises the tracker
_demo_frames = _int_flag(2, "an integer", ": the first frame only initialises")


def _procs_flag(text: str) -> str:
    """--procs: 'auto' or an integer >= 1 (kept as text: the runner resolves 'auto')."""
    if str(text).strip().lower() == "auto":
        return "auto"
    try:
        return str(positive_int(text))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"must be a positive integer or 'auto', got {text!r}") from None


def _config(args):
    from .. import configs
    overrides = {}
    if getattr(args, "color_names", None):
        overrides["color_names_path"] = args.color_names
    try:
        return configs.by_name(args.tracker, **overrides)
    except TypeError as e:
        raise UserError(f"tracker {args.tracker!r} does not take that option: {e}") from None


def _scalar_fields(out) -> dict:
    """Per-frame diagnostics of a StepOutput: every scalar field."""
    fields = {}
    for name, value in out._asdict().items():
        arr = np.asarray(value)
        if arr.ndim == 0:
            fields[name] = arr.item()
    return fields


# ----------------------------------------------------------------------------- track

def cmd_track(args) -> int:
    """Every input and output is checked before the first box is written; all outputs are staged
    and renamed into place at the end (or on Ctrl-C), so a failure leaves existing files intact."""
    import jaxstaple as js

    from ..core.geometry import geometry_for
    from ..io.frames import open_source
    from ..io.render import Renderer
    from ..io.validation import check_box

    box = parse_box(args.box)
    source = open_source(args.source, accept_damaged=args.accept_damaged_frames)
    source.check()
    check_distinct_files(_track_outputs(args), _track_inputs(args, source), frame_folders=_frame_folders(source))
    cfg = _config(args)
    staged = []
    try:
        out_file, diag_file, render_file = _stage_track_outputs(args, staged)
        frames = iter(source)
        try:
            first = next(frames)
        except StopIteration:
            raise UserError(f"{args.source}: no frames") from None
        try:
            box = check_box(box, first.shape[:2])
        except ValueError as exc:
            raise UserError(f"--box {args.box}: {one_line(exc)}") from None
        tracker = js.make_tracker(cfg, geometry_for(cfg, box, first.shape[:2]))
        renderer = Renderer(render_file.temp, shown=args.render) if render_file else None
        if renderer:
            renderer.add(first, box, text="frame 0")    # opens the video writer before any tracking
        outputs = _TrackOutputs(out_file.open(), diag_file.open() if diag_file else None, renderer)
        code = _track_frames(tracker, first, box, frames, source.length, outputs, out_file.path,
                             finish=lambda: _finish_track(renderer, staged))
        if code:
            return code
        _finish_track(renderer, staged)
    finally:
        for f in staged:
            f.discard()            # no-op after commit
    damaged = f", {source.damaged} damaged frames tracked" if source.damaged else ""
    print(f"{outputs.written} boxes written to {out_file.path}" + (f", video {args.render}" if args.render else "")
          + damaged)
    return 0


def _track_outputs(args) -> list[tuple[str, str]]:
    """(flag, path) of every file `track` writes."""
    return [(flag, path) for flag, path in (("--out", args.out), ("--diagnostics", args.diagnostics),
                                            ("--render", args.render)) if path]


def _track_inputs(args, source) -> list[tuple[str, str]]:
    """(what, path) of every file `track` reads: the video or each frame file, and --color-names."""
    inputs = [("--color-names", args.color_names)] if args.color_names else []
    if source.paths:
        inputs += [("a frame of SOURCE", p) for p in source.paths]
    elif os.path.isfile(args.source):
        inputs.append(("SOURCE", args.source))
    return inputs


def _frame_folders(source) -> list[tuple[str, str]]:
    """(what, folder) of every folder `track` reads frames from (a picture written there would be a frame)."""
    return [("the folder of frames", d) for d in sorted({os.path.dirname(os.path.abspath(p)) for p in source.paths or ()})]


def check_distinct_files(outputs, inputs=(), roots=(), frame_folders=()) -> None:
    """UserError before anything is written when two outputs ((flag, path) pairs) name one file, an
    output names one of the inputs ((what, path)), lies inside a dataset root or is a picture in a folder
    of frames being read: the one check of every command, `io.outputs.check_outputs`."""
    from ..io.outputs import check_outputs
    check_outputs(outputs, inputs, roots, frame_folders)


def _stage_track_outputs(args, staged: list) -> tuple:
    """(out, diagnostics, render) StagedFiles of `track` (the last two None when not asked for). Each
    is appended to `staged` as it is made, --out first, so that the caller's cleanup discards those
    made before a later one fails its checks."""
    from ..io.outputs import StagedFile
    # each replaces only a file jaxstaple wrote (its folder's record, io.outputs): a single file is never adopted
    # by what it holds, since a user's box file reads exactly like track's
    out_file = StagedFile(args.out, "--out", kind=None, elsewhere="name another --out")
    staged.append(out_file)
    diag_file = render_file = None
    if args.diagnostics:
        diag_file = StagedFile(args.diagnostics, "--diagnostics", kind=None,
                               elsewhere="name another --diagnostics")
        staged.append(diag_file)
    if args.render:
        render_file = StagedFile(args.render, "--render", kind=None, elsewhere="name another --render")
        staged.append(render_file)
    return out_file, diag_file, render_file


class _TrackOutputs:
    """Where `track` writes each frame: one 'x,y,w,h' line ('%.3f') in the boxes file, one row of
    every scalar StepOutput field in the diagnostics CSV (its header from frame 1), the annotated
    frame to the renderer. `written` counts the box lines (the Ctrl-C and final messages print it)."""

    def __init__(self, boxes, diagnostics, renderer):
        self.boxes, self.diagnostics, self.renderer = boxes, diagnostics, renderer
        self.written = 0
        self._header_done = False

    def box(self, box) -> None:
        self.boxes.write("%.3f,%.3f,%.3f,%.3f\n" % tuple(box))
        self.written += 1

    def frame(self, t: int, frame: np.ndarray, out) -> None:
        """Frame t >= 1 and the StepOutput the tracker gave for it."""
        b = np.asarray(out.box_xywh)
        self.box(b)
        if self.diagnostics is not None:
            fields = _scalar_fields(out)
            if not self._header_done:
                self.diagnostics.write("frame," + ",".join(fields) + "\n")
                self._header_done = True
            self.diagnostics.write(f"{t}," + ",".join(f"{float(v):.6g}" for v in fields.values()) + "\n")
        if self.renderer:
            self.renderer.add(frame, b, text=f"frame {t}")


def _track_frames(tracker, first: np.ndarray, box: np.ndarray, frames, length, outputs: _TrackOutputs, out_path,
                  finish) -> bool:
    """Initialise on `first` (uint8[h, w, 3]) and `box` (f32[4]), then step through the rest of
    `frames`, each checked to have frame 0's size, writing every box to `outputs`. On Ctrl-C:
    `finish()` (keep what was written) and the 'interrupted' message naming `out_path`, both while
    the bar is still open, then the exit code (130 for Ctrl-C, 143 for SIGTERM); 0 when every frame was
    tracked. Other errors propagate."""
    from ..io.progress import Progress
    from ..io.validation import check_frame

    # the bar redraws one line with \r: only on a terminal (a log would get every redraw)
    with Progress(length, "frames", "track", enabled=sys.stderr.isatty()) as bar:
        try:
            state = tracker.init(first, box)
            outputs.box(box)
            for t, frame in enumerate(frames, start=1):
                check_interrupt()        # a SIGTERM whose exception a GC callback swallowed
                check_frame(frame, first.shape[:2], what=f"frame {t}")
                state, out = tracker.step(state, frame)
                outputs.frame(t, frame, out)
                bar.update(1)
            check_interrupt()
        except KeyboardInterrupt as exc:
            finish()
            print(f"{_fresh_line()}jaxstaple track: {_interrupted(exc)}: {outputs.written} boxes written to "
                  f"{out_path}", file=sys.stderr)
            return interrupt_code(exc)
    return 0


def _finish_track(renderer, staged: list) -> None:
    """Close the video and rename every staged output into place."""
    if renderer:
        renderer.close()
    for f in staged:
        f.commit()


# ----------------------------------------------------------------------------- demo

def cmd_demo(args) -> int:
    import jaxstaple as js

    from ..io import outputs
    from ..io.render import Renderer
    from ..io.staging import writable_folder
    from ..io.synthetic import make_sequence
    from ..scoring import metrics

    if args.frames < 2:
        raise UserError(f"--frames must be at least 2 (the first frame only initialises), got {args.frames}")
    if args.frames > DEMO_MAX_FRAMES:     # the synthetic frames are made in memory: 230 KB each
        raise UserError(f"--frames must be at most {DEMO_MAX_FRAMES:,} (the demo's frames are made in memory, "
                        f"230 KB each), got {args.frames:,}")
    out_dir = writable_folder(args.out, "--out")
    for name in ("demo.mp4", "demo.png", "boxes.txt"):     # before tracking; only files the record names
        outputs.check_replaceable(out_dir / name, "--out", kind=None, elsewhere="name another --out")
    seq = make_sequence(args.frames, (240, 320), (36, 30), seed=7, speed=3.0, zoom_per_frame=1.003)
    cfg = _config(args)
    t0 = time.perf_counter()
    boxes = js.track(cfg, seq.frames, seq.boxes_xywh[0])
    elapsed = time.perf_counter() - t0
    score = metrics.evaluate_sequence(boxes, seq.boxes_xywh, "synthetic")
    for path in (out_dir / "demo.mp4", out_dir / "demo.png"):     # through the write guard (io.outputs)
        staged = outputs.StagedFile(path, "--out", kind=None, elsewhere="name another --out")
        try:
            r = Renderer(staged.temp, shown=path)
            for f, b, g in zip(seq.frames, boxes, seq.boxes_xywh):
                r.add(f, b, g)
            r.close()
            staged.commit()
        finally:
            staged.discard()
    text = "".join("%.3f,%.3f,%.3f,%.3f\n" % tuple(b) for b in boxes)      # np.savetxt's bytes
    outputs.write_text(out_dir / "boxes.txt", text, "--out", kind=None, elsewhere="name another --out")
    print(f"tracker {args.tracker} on a synthetic {len(seq.frames)}-frame sequence (320x240):")
    print(f"  precision@20px {score.precision:.3f}   success AUC {score.auc:.3f}   "
          f"{len(seq.frames) / elapsed:.1f} frames/s including compilation")
    print(f"  wrote {out_dir / 'demo.mp4'}, {out_dir / 'demo.png'}, {out_dir / 'boxes.txt'}")
    return 0


# ----------------------------------------------------------------------------- eval

def _fresh_line() -> str:
    """A newline when a progress bar may be half drawn on a terminal stderr."""
    return "\n" if getattr(sys.stderr, "isatty", lambda: False)() else ""


def cmd_eval(args) -> int:
    """0 when every sequence ran, 1 when some failed (the others have their results) or a worker
    process died, 2 for unusable arguments (one line)."""
    from ..run.evaluation import evaluate
    from ..scoring.report import print_run_end

    try:
        summary = evaluate(args.root, trackers=args.trackers, out=args.out, format=args.format,
                           batch_size=args.batch_size, sequences=args.sequences, shard=args.shard,
                           progress=not args.no_progress, workers=args.workers, procs=args.procs,
                           accept_damaged_frames=args.accept_damaged_frames, engine=args.engine,
                           address=args.address, protocol=args.protocol, crop=args.crop)
    except KeyboardInterrupt as exc:
        print(f"{_fresh_line()}jaxstaple eval: {_interrupted(exc)}; finished sequences are kept in {args.out} "
              f"(rerun to resume)", file=sys.stderr)
        return interrupt_code(exc)
    except WorkerError as exc:
        print(f"{_fresh_line()}jaxstaple eval: error: {one_line(exc)}", file=sys.stderr)
        return 1
    for name, t in summary["trackers"].items():
        fps = (f", {t['frames'] / t['seconds']:.1f} frames/s wall clock" if t["seconds"] > 0 and t["frames"]
               else "")
        compiled = f" (+ {t['compile_s']:.1f} s compiling)" if t["compile_s"] > 1.0 else ""
        damaged = sum(t.get("damaged", {}).values())
        damaged = f", {damaged} damaged frames tracked" if damaged else ""
        print(f"{name}: {len(t['done'])} done, {len(t['skipped'])} already complete, "
              f"{len(t['failed'])} failed{fps}{compiled}{damaged}")
    return print_run_end(summary, args.out)


# ----------------------------------------------------------------------------- report

def _add_protocol_argument(parser) -> None:
    from ..scoring.protocols import PROTOCOLS
    parser.add_argument("--protocol", default="jaxstaple", choices=list(PROTOCOLS),
                        help="scoring rules of the report (docs/evaluation.md, 'Scoring protocols'): jaxstaple "
                             "(default), pysot (pysot-toolkit), got10k (got10k's GOT-10k experiment), otb (the "
                             "OTB / UAV123 MATLAB toolkit)")

def cmd_report(args) -> int:
    from ..scoring.report import report_main
    trackers = None if args.trackers is None else [t.strip() for t in args.trackers.split(",") if t.strip()]
    return report_main(args.out, args.root, args.format, compare=args.compare, trackers=trackers,
                       ranges=args.ranges, one_based=args.one_based,
                       include_incomplete=args.include_incomplete, highlight=args.highlight,
                       include=args.include, protocol=args.protocol)


# ----------------------------------------------------------------------------- parsing

def version() -> str:
    """The installed jaxstaple's version (from the package metadata; the source tree's when not installed)."""
    from importlib import metadata
    try:
        return metadata.version("jaxstaple")
    except metadata.PackageNotFoundError:
        import re as _re
        text = (pathlib.Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
        found = _re.search(r'^version\s*=\s*"([^"]+)"', text, _re.M)
        return found.group(1) if found else "unknown"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (its default prints the whole usage first)."""

    def error(self, message):
        raise UserError(f"{message} (see `{self.prog} -h`)")


def _add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("root", metavar="ROOT", help="dataset folder")
    p.add_argument("--trackers", default="staple",
                   help="comma-separated: jaxstaple presets (staple, ...) and/or opencv_csrt, opencv_kcf, ...")
    p.add_argument("--out", required=True, metavar="OUT", help="results folder (OUT/<tracker>/<seq>.txt)")
    _add_run_arguments(p, jobs="the sequences", procs_note="for jaxstaple trackers, ", damaged_note="; they are "
                       "counted in the summary")


def _add_run_arguments(p: argparse.ArgumentParser, *, jobs: str, batch_note: str = "", procs_note: str = "",
                       damaged_note: str = "") -> None:
    """The options `eval` and `sweep` share: dataset format and selection, lanes, decoding threads,
    worker processes or a Ray cluster, damaged frames, progress. `jobs` names what the workers run."""
    from ..datasets import format_names
    p.add_argument("--format", default="auto", choices=["auto", *format_names()],
                   help="dataset format (default auto: detected from the tree)")
    p.add_argument("--batch-size", type=positive_int, default=None, metavar="N",
                   help=f"lanes tracked together (default 1 on a CPU, 8 on an accelerator){batch_note}")
    p.add_argument("--sequences", default=None, metavar="a,b,...", help="only these sequences")
    p.add_argument("--shard", action="store_true", help="split the lanes over all local devices")
    p.add_argument("--crop", default="full", choices=["full", "auto"],
                   help="what each lane carries: full (whole frames, the default) or auto (crops around what "
                        "the step reads: the same boxes, fewer bytes per lane; for accelerators)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="frame-decoding threads (with --procs > 1: per worker process, default 1)")
    p.add_argument("--procs", type=_procs_flag, default="1", metavar="N|auto",
                   help=f"worker processes {procs_note}each pinned to its own CPU cores and compiling one program "
                        "per geometry (auto: one per usable core; default 1: this process)")
    p.add_argument("--engine", default="local", choices=["local", "ray"],
                   help=f"local (this machine; --procs for several processes) or ray: {jobs} run on the actors "
                        "of a Ray cluster (--procs N: N actors; pip install 'jaxstaple[ray]'; docs/batch.md)")
    p.add_argument("--address", metavar="ADDR",
                   help="with --engine ray: the cluster to join (HOST:6379, or auto); default: a local cluster")
    p.add_argument("--accept-damaged-frames", action="store_true",
                   help=f"track frames whose file ends early (a truncated JPEG) instead of failing the "
                        f"sequence{damaged_note}")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


# ----------------------------------------------------------------------------- sweep, show, export

def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add `sweep` to an argparse subparsers object (`parser.add_subparsers(...)`); sets func=cmd_sweep."""
    from ..configs import PRESETS
    from ..run.sweep import CONFIRM_JOBS
    p = subparsers.add_parser(
        "sweep", help="track a grid of a tracker's numbers (lambda_apce, learning rates, ...) in one compiled program",
        description="Track every combination of the --set values over a dataset with one preset, as lanes of one "
                    "compiled program per geometry, writing OUT/<tracker>@<field>=<value>+.../<seq>.txt for each "
                    "setting (as `jaxstaple eval` writes OUT/<tracker>/), then the report that compares them. "
                    "Only traced numbers can be set; resumable.")
    p.add_argument("root", metavar="ROOT", help="dataset folder")
    p.add_argument("--set", dest="settings", action="append", required=True, metavar="FIELD=V1,V2,...",
                   help="a config number and its values (repeat for a grid: the cartesian product), "
                        "e.g. --set lambda_apce=0.2,0.3 --set lambda_f=0.3,0.5")
    p.add_argument("--out", required=True, metavar="OUT", help="results folder (OUT/<setting>/<seq>.txt)")
    p.add_argument("--tracker", default="ours", choices=sorted(PRESETS), help="preset (default ours)")
    p.add_argument("--yes", action="store_true",
                   help=f"run a sweep of more than {CONFIRM_JOBS:,} setting x sequence jobs (the job count is "
                        f"printed first; above it the sweep stops and asks for this flag)")
    _add_run_arguments(p, jobs="the setting x sequence jobs", procs_note="for the setting x sequence jobs, ",
                       batch_note="; with N >= the number of settings a sequence's settings share its decoded frames")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args) -> int:
    """0 when every setting x sequence ran, 1 when some failed (the others have their results) or a
    worker process died (or every Ray worker was lost); unusable arguments raise UserError (the CLI
    prints one line and exits 2)."""
    from ..run.sweep import sweep
    from ..scoring.report import print_run_end
    try:
        summary = sweep(args.root, args.tracker, args.settings, args.out, format=args.format,
                        sequences=args.sequences, batch_size=args.batch_size, shard=args.shard,
                        progress=not args.no_progress, workers=args.workers,
                        accept_damaged_frames=args.accept_damaged_frames, procs=args.procs,
                        engine=args.engine, address=args.address, yes=args.yes, crop=args.crop,
                        on_plan=lambda line: print(line, file=sys.stderr, flush=True))
    except KeyboardInterrupt as exc:
        print(f"{_fresh_line()}jaxstaple sweep: {_interrupted(exc)}; finished results are kept in {args.out} "
              f"(rerun to resume)", file=sys.stderr)
        return interrupt_code(exc)
    except WorkerError as exc:
        print(f"{_fresh_line()}jaxstaple sweep: error: {one_line(exc)}", file=sys.stderr)
        return 1
    fps = f", {summary['frames'] / summary['seconds']:.1f} frames/s wall clock" if summary["seconds"] > 0 and \
        summary["frames"] else ""
    procs = summary["stats"].procs
    workers = "Ray workers" if summary["stats"].engine == "ray" else "worker processes"
    each = f" in each of {procs} {workers}" if procs > 1 else ""
    print(f"{summary['tracker']}: {len(summary['settings'])} settings, {summary['frames']} frames tracked{fps}; "
          f"{summary['programs']} compiled program(s), traced {summary['traces']} time(s){each}"
          + (f" (+ {summary['compile_s']:.1f} s compiling)" if summary["compile_s"] > 1.0 else ""))
    for s in summary["settings"]:
        print(f"  {s['name']}: {len(s['done'])} done, {len(s['skipped'])} already complete, {len(s['failed'])} failed")
    return print_run_end(summary, args.out)


def cmd_show(args) -> int:
    """The `show` subcommand: draw, print where the output went, return 0."""
    from ..scoring.viewer import show
    trackers = None if args.trackers is None else [t.strip() for t in args.trackers.split(",") if t.strip()]
    path = show(args.out, args.root, args.seq, trackers=trackers, render=args.render, format=args.format,
                diagnostics=args.diagnostics, diagnostics_of=args.diagnostics_of, tiles=args.tiles,
                fps=args.fps)
    print(f"wrote {path}")
    return 0


def add_show_parser(subparsers) -> argparse.ArgumentParser:
    """Add `show` to an argparse subparsers object (`parser.add_subparsers(...)`); sets func=cmd_show."""
    from ..datasets import format_names
    from ..scoring.viewer import DEFAULT_TILES
    p = subparsers.add_parser(
        "show", help="draw the ground truth and trackers' boxes on one sequence (video or montage)",
        description="Draw the ground truth and each tracker's boxes (OUT/<tracker>/<seq>.txt) on the "
                    "frames of one sequence, with a legend, the frame number and, with --diagnostics, "
                    "the per-frame state of our tracker. Writes a montage PNG (default "
                    "OUT/show_<seq>.png) or, with --render x.mp4, a video.")
    p.add_argument("out", metavar="OUT", help="results folder (OUT/<tracker>/<seq>.txt, as `jaxstaple eval` writes)")
    p.add_argument("--root", required=True, help="dataset root (frames and ground truth)")
    p.add_argument("--seq", required=True, metavar="NAME", help="the sequence to show")
    p.add_argument("--trackers", metavar="a,b,...",
                   help="trackers to draw (default: every tracker under OUT with results for NAME)")
    p.add_argument("--render", metavar="PATH",
                   help="output: a .mp4/.avi/.mov/.mkv video of every frame, or a .png/.jpg montage "
                        "(default OUT/show_<seq>.png)")
    p.add_argument("--format", default="auto", choices=["auto", *format_names()],
                   help="dataset format (default auto: detected from the tree)")
    p.add_argument("--diagnostics", metavar="CSV",
                   help="per-frame diagnostics written by `jaxstaple track --diagnostics` for this sequence")
    p.add_argument("--diagnostics-of", default="ours", metavar="NAME",
                   help="the tracker the diagnostics belong to (default ours; drawn on top)")
    p.add_argument("--tiles", type=int, default=DEFAULT_TILES, metavar="N",
                   help=f"frames in the montage (default {DEFAULT_TILES})")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of the video (default 25)")
    p.set_defaults(func=cmd_show)
    return p


def cmd_export(args) -> int:
    """The `export` subcommand's body (argparse namespace from `add_export_parser`); returns 0.
    Raises UserError with a one-line message on bad input."""
    from ..scoring.export import export_results
    summary = export_results(args.out, args.root, args.to, dest=args.dest, trackers=args.trackers,
                             format=args.format, dataset_name=args.dataset_name, zip=args.zip, param=args.param)
    for name, entry in summary["trackers"].items():
        note = f", {len(entry['missing'])} without a complete result" if entry["missing"] else ""
        print(f"{name}: {len(entry['exported'])} sequences{note}")
    if summary["no_times"]:
        print(f"note: {len(summary['no_times'])} results have no times file (no time file written for them)",
              file=sys.stderr)
    for note in summary.get("notes", ()):
        print(f"note: {note}", file=sys.stderr)
    for z in summary["zips"]:
        print(f"packed {z}")
    print(f"wrote {summary['files']} files for {summary['target']} under {summary['dest']}")
    return 0


def add_export_parser(subparsers) -> argparse.ArgumentParser:
    """Add `export` to an argparse subparsers object (`parser.add_subparsers()`); sets func=cmd_export."""
    from ..scoring.export import TARGETS
    p = subparsers.add_parser(
        "export", help="write results in the layout of pysot, pytracking, got10k, the UAV123 MATLAB toolkit, "
                       "VOT, LaSOT or TrackingNet",
        description="Write the complete results of OUT (OUT/<tracker>/<seq>.txt) in the layout and naming "
                    "another toolkit reads; boxes keep the dataset's own convention.")
    p.add_argument("out", help="results folder OUT of jaxstaple eval")
    p.add_argument("--to", required=True, choices=TARGETS, help="the target toolkit")
    p.add_argument("--root", required=True, help="the dataset the results belong to")
    p.add_argument("--format", default="auto", help="dataset format (default: auto)")
    p.add_argument("--dest", default=None, help="output folder (default OUT/export/<target>)")
    p.add_argument("--trackers", default=None, help="comma-separated tracker folders (default: all)")
    p.add_argument("--dataset-name", default=None,
                   help="the toolkit's dataset folder name (default from the dataset, e.g. OTB2015 for got10k)")
    p.add_argument("--zip", action="store_true",
                   help="also pack the server zip (GOT-10k with --to got10k, TrackingNet with --to trackingnet)")
    p.add_argument("--param", default="default", help="pytracking's parameter folder name (default: default)")
    p.set_defaults(func=cmd_export)
    return p


def _parser() -> argparse.ArgumentParser:
    from ..configs import PRESETS
    from ..datasets import format_names
    p = _Parser(prog="jaxstaple", description="Staple + APCE confidence + MFO re-detection, in JAX")
    p.add_argument("--version", action="version", version=f"jaxstaple {version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    t = sub.add_parser("track", help="track one target through a video, a folder of frames or a glob")
    t.add_argument("source", help="video file, folder of images, or a glob such as 'seq/*.jpg'")
    t.add_argument("--box", required=True, help="initial box x,y,w,h (0-based pixels; commas or spaces)")
    t.add_argument("--out", default="boxes.txt", help="output boxes, one x,y,w,h line per frame (default boxes.txt)")
    t.add_argument("--render", help="write an annotated .mp4 video (or a .png montage)")
    t.add_argument("--tracker", default="staple", choices=sorted(PRESETS), help="preset (default staple)")
    t.add_argument("--diagnostics", help="per-frame diagnostics CSV (confidence, fusion weight, re-detection)")
    t.add_argument("--color-names", help="Color Names table (w2c .npy or .mat) for the 42-dim template")
    t.add_argument("--accept-damaged-frames", action="store_true",
                   help="track frames whose file ends early (a truncated JPEG) instead of stopping")
    t.set_defaults(func=cmd_track)
    d = sub.add_parser("demo", help="track a built-in synthetic sequence and print precision and success")
    d.add_argument("--out", default="jaxstaple-demo", help="folder for demo.mp4, demo.png, boxes.txt")
    d.add_argument("--tracker", default="staple", choices=sorted(PRESETS))
    d.add_argument("--frames", type=_demo_frames, default=120)
    d.add_argument("--color-names", help=argparse.SUPPRESS)
    d.set_defaults(func=cmd_demo)
    e = sub.add_parser("eval", help="batched evaluation over a benchmark (OPE): result files and a report",
                       description="Run trackers over a dataset (OPE), write results and a report.")
    _add_eval_arguments(e)
    _add_protocol_argument(e)
    e.set_defaults(func=cmd_eval)
    r = sub.add_parser("report", help="recompute metrics and plots from result files")
    r.add_argument("out", help="results folder written by `jaxstaple eval`")
    r.add_argument("--root", required=True, help="dataset root (for the ground truth)")
    r.add_argument("--format", default="auto", choices=["auto", *format_names()],
                   help="dataset format (default auto: detected from the tree)")
    r.add_argument("--trackers", metavar="a,b,...", help="only these trackers (default: every tracker under OUT)")
    r.add_argument("--ranges", metavar="TABLE", help="start/end frame table (JSON, configSeqs*.m or CSV) "
                                                     "overriding what the format finds")
    based = r.add_mutually_exclusive_group()        # both at once could mean either: refused by argparse
    based.add_argument("--one-based", dest="one_based", action="store_true", default=None,
                       help="the dataset's boxes are 1-based MATLAB pixels (override the format's convention)")
    based.add_argument("--zero-based", dest="one_based", action="store_false",
                       help="the dataset's boxes are 0-based (override the format's convention)")
    r.add_argument("--include-incomplete", action="store_true",
                   help="rank and plot trackers that scored fewer sequences than the others (marked *)")
    r.add_argument("--highlight", metavar="NAME", help="draw this tracker on top, thicker, in every plot")
    r.add_argument("--include", action="append", metavar="NAME=PATH",
                   help="another tracker's published raw results: a folder of <seq>.txt (x,y,w,h per line, commas, "
                        "tabs or spaces, in the dataset's convention); repeat for several")
    r.add_argument("--compare", action="append", metavar="A,B",
                   help="paired comparison of tracker A minus tracker B over their common sequences: mean "
                        "difference of precision and AUC with a bootstrap 95%% interval, sequences won / "
                        "lost / tied, sequences that flipped; added to report.md, report.json and stdout. "
                        "Repeat the flag or separate pairs with ';' (--compare 'A,B;C,D')")
    _add_protocol_argument(r)
    r.set_defaults(func=cmd_report)
    add_sweep_parser(sub)
    add_show_parser(sub)
    add_export_parser(sub)
    return p


def _join_negative_values(argv: list[str]) -> list[str]:
    """['--box', '-100,-100,25,62'] -> ['--box=-100,-100,25,62']: argparse would read a value that
    starts with '-' as an option."""
    joined, i = [], 0
    while i < len(argv):
        if argv[i] == "--box" and i + 1 < len(argv) and argv[i + 1].startswith("-") and argv[i + 1][1:2] not in ("-", ""):
            joined.append(f"--box={argv[i + 1]}")
            i += 2
        else:
            joined.append(argv[i])
            i += 1
    return joined


def _enable_compilation_cache() -> None:
    """Persist compiled programs between CLI runs, so a second run skips most of the compile.
    JAXSTAPLE_CACHE_DIR overrides the folder; set it to an empty string to disable. The folder is tried
    first (created, a probe file written): one that cannot be written (an unwritable or full HOME) leaves
    the cache off, said in one line at the first compile (so a refused command still prints only its
    error); a cache entry JAX fails to read or write later (the disk fills) is one line, once, instead of
    JAX's two-line warning per entry."""
    _CACHE_NOTE.update(folder=None, problem=None, said=False)
    folder = os.environ.get("JAXSTAPLE_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "jaxstaple", "jax"))
    if not folder:
        return
    problem = _cache_folder_problem(folder)
    try:
        import jax
        if problem is None:
            jax.config.update("jax_compilation_cache_dir", folder)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        _CACHE_NOTE.update(folder=folder, problem=problem)
        _install_cache_notes(jax)
    except Exception:   # an unwritable home must never stop tracking
        pass


_CACHE_NOTE = {"folder": None, "problem": None, "said": False, "installed": False}


def _cache_folder_problem(folder: str) -> str | None:
    """'PATH: reason' when the cache folder cannot be created or written (a probe file), else None."""
    import tempfile

    from ..io.errors import describe_os_error
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=folder)
        try:
            os.write(fd, b"\0" * 4096)      # a full disk refuses the bytes, not always the file
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        return describe_os_error(exc)
    return None


def _say_cache_note(what: str) -> None:
    """The one line about the compilation cache (`what` happened), at most once per command."""
    if _CACHE_NOTE["said"]:
        return
    _CACHE_NOTE["said"] = True
    print(f"{_fresh_line()}jaxstaple: note: {what}; set JAXSTAPLE_CACHE_DIR to a writable folder, or to '' to turn "
          f"the cache off", file=sys.stderr, flush=True)


def _install_cache_notes(jax) -> None:
    """Once per process: a compile listener that says why the cache is off (at the first compile), and a
    showwarning hook that turns JAX's cache-entry warnings into that one line (others pass on unchanged)."""
    if _CACHE_NOTE["installed"]:
        return
    _CACHE_NOTE["installed"] = True
    import warnings

    def on_compile(event: str, *args, **kwargs) -> None:
        if "compile" in event and _CACHE_NOTE["problem"] is not None:
            _say_cache_note(f"compiled programs are not cached ({_CACHE_NOTE['problem']})")
    jax.monitoring.register_event_duration_secs_listener(on_compile)
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if "persistent compilation cache" not in text:
            return previous(message, category, filename, lineno, file, line)
        if _CACHE_NOTE["folder"] is not None:     # e.g. "OSError: [Errno 28] No space left on device: ..."
            reason = " ".join(text.split(": ", 1)[-1].split())
            _say_cache_note(f"the compilation cache in {_CACHE_NOTE['folder']} failed ({reason}): what it misses "
                            f"compiles again")
    warnings.showwarning = show


DEMO_MAX_FRAMES = 5000


class _PipeSafeStdout:
    """sys.stdout for the length of one command: a reader that goes away (`jaxstaple eval ... | head -1`)
    makes the rest of the command's output vanish instead of aborting it half way with "Broken pipe"
    (its files are written all the same, and the exit code is the command's own)."""

    def __init__(self, stream):
        self._stream, self.broken = stream, False

    def _gone(self) -> None:
        self.broken = True
        try:        # fd 1 onto /dev/null, so that the interpreter's last flush cannot fail either
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)
        except (OSError, ValueError, AttributeError):
            pass

    def write(self, text):
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self):
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._gone()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def eval_main(argv=None) -> int:
    """`jaxstaple eval ARGV...`: 0 when every sequence ran, 1 when some failed (the others have their
    results), 2 with a one-line message for unusable arguments."""
    return main(["eval", *(sys.argv[1:] if argv is None else argv)])


def main(argv=None) -> int:
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    prog = "jaxstaple eval" if argv[:1] == ["eval"] else "jaxstaple"
    try:
        args = _parser().parse_args(argv)
    except UserError as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except SystemExit as exc:       # -h / --help
        return int(exc.code or 0)
    _enable_compilation_cache()
    one_line_warnings(_fresh_line)
    stdout = sys.stdout
    sys.stdout = _PipeSafeStdout(stdout)
    try:
        with sigterm_as_interrupt():
            return args.func(args)
    except (UserError, ValueError, OSError) as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:      # before any output was started (a command's own handler says more)
        print(f"{_fresh_line()}{prog}: {_interrupted(exc)}", file=sys.stderr)
        return interrupt_code(exc)
    finally:
        sys.stdout = stdout

