"""`jaxstaple eval`: run trackers over a dataset, write result files as sequences finish, then the report.

    jaxstaple eval ROOT --trackers staple[,staple_mf,ours] --out OUT [--format auto|folder|uav123|...]
                        [--batch-size N] [--sequences a,b,...] [--shard] [--workers N] [--procs N|auto]

    summary = evaluate("/data/UAV123", trackers=("staple",), out="/tmp/out")

- jaxstaple trackers (any name `jaxstaple.configs.by_name` knows) run through the lane scheduler of
  `jaxstaple.batch`: B lanes, one compiled program per tracker and geometry (one per aspect bucket with
  the default geometry, `batch.GeometryScheduler`; frames padded into a canvas of the largest frame size
  among the selected sequences).
- `procs=N` (`--procs N|auto`) > 1: jaxstaple trackers run on N worker processes, each pinned to
  its own CPU cores, each a lane scheduler pulling sequences (longest first) from a shared queue
  (`eval.procs`; on a CPU this beats one process's intra-op threads). OpenCV baselines stay here.
- `opencv_<name>` (opencv_csrt, opencv_kcf, opencv_mil, ...) runs OpenCV's `cv2.Tracker<NAME>_create`
  per sequence, one after another, when the installed cv2 has it (CSRT and KCF need opencv-contrib).
- Frames are decoded ahead by a thread pool (cv2.imread, BGR -> RGB for jaxstaple) while the tracker
  runs.
- Results go to OUT/<tracker>/<seq>.txt (the dataset's own box convention) and
  OUT/<tracker>/times/<seq>_time.txt through `eval.results.write_result` (atomic) the moment a
  sequence ends, so a run killed midway keeps every sequence it finished, and a rerun skips the
  sequences whose result file is complete (`results.is_done`).
- Per-frame times: for jaxstaple trackers, the wall time of the lane step that produced the frame
  divided by the number of lanes active in it (decoding excluded, it runs ahead); for OpenCV
  baselines, the wall time of `init` / `update` on that frame.
- Bad input (missing ground truth, fewer frames than boxes, an unreadable frame, ...) ends that
  sequence with a message naming the file; the others go on and the summary lists the failures.
- At the end `eval.report.build_report` writes OUT/report.json, report.md and plots/.
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures
import dataclasses
import os
import pathlib
import sys
import time
from typing import Callable, Iterable

import cv2
import numpy as np

from ..datasets import format_names, load_dataset
from ..datasets.sequence import DatasetError, Sequence
from ..progress import SequenceProgress as Progress   # `runner.Progress`: the name scripts use
from . import results
from .report import build_report, format_table

__all__ = ["evaluate", "eval_main", "UsageError", "FrameReader", "opencv_factory", "BASELINE_PREFIX",
           "parse_procs", "default_batch_size", "read_ahead_depth"]

BASELINE_PREFIX = "opencv_"


class UsageError(ValueError):
    """Arguments that cannot be used (missing ROOT, unknown tracker or format, bad batch size)."""


# ----------------------------------------------------------------------------- trackers

@dataclasses.dataclass(frozen=True)
class _TrackerSpec:
    name: str
    config: object = None             # StapleConfig for jaxstaple trackers
    factory: Callable | None = None   # cv2 tracker constructor for baselines


def opencv_factory(name: str):
    """The constructor of OpenCV's tracker `name` (e.g. 'csrt' -> cv2.TrackerCSRT_create), searching
    cv2 and cv2.legacy case-insensitively; None when this cv2 has no such tracker."""
    wanted = f"tracker{name.lower()}_create"
    for module in (cv2, getattr(cv2, "legacy", None)):
        if module is None:
            continue
        for attr in dir(module):
            if attr.lower() == wanted:
                return getattr(module, attr)
    return None


def _resolve_trackers(names, config_overrides) -> list[_TrackerSpec]:
    from .. import configs
    specs = []
    for name in names:
        if name.startswith(BASELINE_PREFIX):
            short = name[len(BASELINE_PREFIX):]
            factory = opencv_factory(short) if short else None
            if factory is None:
                raise UsageError(
                    f"tracker {name!r} needs cv2.Tracker{short.upper()}_create, which this OpenCV "
                    f"{cv2.__version__} lacks (CSRT/KCF: pip install opencv-contrib-python-headless)")
            try:
                factory()
            except Exception as exc:   # e.g. DaSiamRPN/Nano/Vit without their model files
                raise UsageError(f"tracker {name!r}: cv2 cannot create it with default parameters: "
                                 f"{' '.join(str(exc).split())[:200]}") from None
            specs.append(_TrackerSpec(name, factory=factory))
            continue
        try:
            config = configs.by_name(name)
        except ValueError as exc:
            raise UsageError(f"{exc}; or opencv_<name> for an OpenCV baseline") from None
        if config_overrides:
            config = dataclasses.replace(config, **dict(config_overrides))
        specs.append(_TrackerSpec(name, config=config))
    return specs


def parse_procs(value) -> int:
    """Worker processes from an int or 'auto' (the usable cores, os.sched_getaffinity). UsageError
    for anything else or a number < 1."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "auto":
            from .procs import usable_cores
            return len(usable_cores())
        try:
            value = int(text)
        except ValueError:
            raise UsageError(f"procs must be a positive integer or 'auto', got {value!r}") from None
    elif isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise UsageError(f"procs must be a positive integer or 'auto', got {value!r}")
    if int(value) < 1:
        raise UsageError(f"procs must be >= 1, got {value}")
    return int(value)


# ----------------------------------------------------------------------------- frame decoding

def read_ahead_depth(batch_size: int) -> int:
    """Frames decoded ahead per lane: 2..8, about 64 decoded frames in flight over all lanes (bounded memory)."""
    return max(2, min(8, 64 // max(int(batch_size), 1)))


def _decode(path: str, rgb: bool, expected_hw):
    frame = cv2.imread(path, cv2.IMREAD_COLOR)
    if frame is None:
        raise DatasetError(f"cannot read frame {path} (missing, empty or not an image)")
    if expected_hw is not None and frame.shape[:2] != tuple(expected_hw):
        raise DatasetError(f"frame {path} is {frame.shape[1]}x{frame.shape[0]} but the sequence's first "
                           f"frame is {expected_hw[1]}x{expected_hw[0]} (WxH)")
    if rgb:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    return frame


class FrameReader:
    """Iterator over a sequence's frames decoded ahead on a thread pool: at most `depth` frames are
    submitted ahead of the one being read. Yields uint8[h, w, 3] (RGB, or BGR with rgb=False); raises
    DatasetError naming the file for an unreadable frame or one whose size differs from `frame_hw`."""

    def __init__(self, pool: concurrent.futures.Executor, paths, frame_hw=None, *, rgb: bool = True,
                 depth: int = 4):
        self._pool, self._paths, self._hw, self._rgb = pool, list(paths), frame_hw, rgb
        self._depth = max(1, int(depth))
        self._next_submit = 0
        self._pending: collections.deque = collections.deque()
        self._fill()

    def _fill(self):
        while len(self._pending) < self._depth and self._next_submit < len(self._paths):
            path = self._paths[self._next_submit]
            self._pending.append(self._pool.submit(_decode, path, self._rgb, self._hw))
            self._next_submit += 1

    def __iter__(self):
        return self

    def __next__(self):
        if not self._pending:
            raise StopIteration
        future = self._pending.popleft()
        self._fill()
        return future.result()

    def close(self):
        """Cancel the frames not yet decoded (called when the sequence ends or fails)."""
        for future in self._pending:
            future.cancel()
        self._pending.clear()
        self._next_submit = len(self._paths)


def _scan_sizes(pool, sequences: list[Sequence]):
    """(h, w) of every sequence's first frame, decoded on the pool: ({name: hw}, {name: message})."""
    futures = {s.name: pool.submit(_decode, s.frame_paths[0], False, None) for s in sequences}
    sizes, errors = {}, {}
    for name, future in futures.items():
        try:
            sizes[name] = tuple(int(v) for v in future.result().shape[:2])
        except Exception as exc:
            errors[name] = " ".join(str(exc).split())
    return sizes, errors


# ----------------------------------------------------------------------------- running

def _run_batched(spec, todo, sizes, canvas_hw, out, pool, *, batch_size, shard, progress, record):
    from ..batch import GeometryScheduler, Job
    scheduler = GeometryScheduler(spec.config, batch_size=batch_size, canvas_hw=canvas_hw, shard=shard)
    # compile every program the run needs (one per geometry) before the clock of the progress bar starts
    seconds = scheduler.warm_up([(s.init_box_xywh, sizes[s.name]) for s in todo])
    progress.restart()
    if seconds > 1.0:
        progress.note(f"{spec.name}: compiled the batched program (B={batch_size}, canvas "
                      f"{canvas_hw[1]}x{canvas_hw[0]}) in {seconds:.1f} s")
    depth = read_ahead_depth(batch_size)

    def jobs():
        # longest first (LPT): the lanes then run out of work close together, so few calls at the end
        # step a part-empty batch
        for seq in sorted(todo, key=lambda s: -s.num_frames):
            yield Job(seq.name, FrameReader(pool, seq.frame_paths, sizes[seq.name], rgb=True, depth=depth),
                      sizes[seq.name], seq.init_box_xywh, seq.num_frames, payload=seq)

    for res in scheduler.run(jobs(), on_step=lambda n: progress.update(frames=n)):
        seq = res.job.payload
        if res.error:
            record(seq, None, None, res.error)
        else:
            record(seq, res.boxes_xywh, res.times_s, None)
    return dict(scheduler.stats)


def _run_opencv(spec, todo, sizes, out, pool, *, progress, record):
    stats = {"lane_frames": 0, "device_s": 0.0, "wait_s": 0.0}
    for seq in todo:
        reader = FrameReader(pool, seq.frame_paths, sizes[seq.name], rgb=False, depth=8)
        try:
            boxes, times = _track_opencv(spec.factory, reader, seq, sizes[seq.name], stats,
                                         lambda: progress.update(frames=1))
        except Exception as exc:
            reader.close()
            record(seq, None, None, " ".join(str(exc).split()))
            continue
        record(seq, boxes, times, None)
    return stats


def _track_opencv(factory, reader, seq: Sequence, frame_hw, stats, on_frame):
    """One sequence through an OpenCV tracker. A frame where `update` reports failure keeps the previous
    box (OpenCV's box is then undefined). Boxes are 0-based like ours: OpenCV's Rect is 0-based too."""
    from ..validation import check_box
    try:
        box = check_box(seq.init_box_xywh, frame_hw).astype(np.float64)
    except ValueError as exc:
        raise ValueError(f"{seq.name}: initial box: {exc}") from None
    boxes = np.empty((seq.num_frames, 4), np.float64)
    times = np.empty(seq.num_frames)
    tracker = factory()
    for t in range(seq.num_frames):
        t0 = time.perf_counter()
        frame = next(reader)
        t1 = time.perf_counter()
        if t == 0:
            # OpenCV's trackers take an integer Rect
            tracker.init(frame, tuple(int(np.floor(v + 0.5)) for v in box))
            boxes[0] = box
        else:
            ok, rect = tracker.update(frame)
            boxes[t] = rect if ok else boxes[t - 1]
        times[t] = time.perf_counter() - t1
        stats["wait_s"] += t1 - t0
        stats["device_s"] += times[t]
        stats["lane_frames"] += 1
        on_frame()
    return boxes, times


def default_batch_size() -> int:
    """Lanes per batched call when none is given: 1 on a CPU (measured in docs/batch.md: B = 4 is slower
    per frame than B = 1 there), 8 on an accelerator, where one call for B lanes costs about one lane."""
    import jax
    return 1 if jax.default_backend() == "cpu" else 8


def evaluate(root, trackers: Iterable[str] = ("staple",), out="results", format: str = "auto",
             batch_size: int | None = None, sequences=None, shard: bool = False, progress: bool = True, *,
             config_overrides: dict | None = None, workers: int | None = None, report: bool = True,
             procs: int | str = 1) -> dict:
    """Run `trackers` on the dataset at `root`, writing OUT/<tracker>/<seq>.txt as each sequence ends.

    Args:
      root: dataset folder; format: 'auto' or a registered format name (jaxstaple.datasets).
      trackers: jaxstaple preset names (`configs.by_name`) and/or `opencv_<name>` baselines.
      out: results folder OUT.
      batch_size: lanes B of the batched jaxstaple run (default `default_batch_size()`: 1 on a CPU, where
        lanes do not run faster than one sequence at a time, 8 on an accelerator);
        sequences: optional names to run (default all).
      shard: split the lanes over all local devices (B a multiple of the device count).
      progress: draw a progress bar on stderr.
      config_overrides: {field: value} applied to every jaxstaple preset (dataclasses.replace).
      workers: decoding threads (default min(4, cpu count); with procs > 1: per worker process,
        default 1). report: build report.json and plots.
      procs: worker processes for the jaxstaple trackers (an int or 'auto' = the usable cores), each
        pinned to its own cores and pulling sequences from a shared queue (`eval.procs`); 1 (the
        default) runs them in this process. OpenCV baselines always run in this process.

    Returns a summary dict: per tracker the sequences done (this run), skipped (already complete),
    failed ({name: message}), frames (of the sequences done), seconds (wall time of the run, without
    compile_s, the compilation) and the scheduler's stats; `load_failures`; `failed` (one line each);
    `report` (the report dict, or None) and `report_error`.
    Raises UsageError (a ValueError, one line) for unusable arguments, before any work; with procs > 1,
    eval.procs.WorkerError when a worker process dies (every worker stopped, finished results kept).
    """
    root, out = pathlib.Path(root), pathlib.Path(out)
    if not root.is_dir():
        raise UsageError(f"dataset root {root} is not a folder")
    if format != "auto" and format not in format_names():
        raise UsageError(f"unknown format {format!r}; known: auto, {', '.join(format_names())}")
    if isinstance(trackers, str):
        trackers = [t for t in trackers.split(",") if t.strip()]
    trackers = [t.strip() for t in trackers]
    if not trackers:
        raise UsageError("no tracker given")
    if batch_size is None:
        batch_size = default_batch_size()
    if int(batch_size) < 1:
        raise UsageError(f"batch size must be >= 1, got {batch_size}")
    procs = parse_procs(procs)
    if isinstance(sequences, str):
        sequences = [s for s in sequences.split(",") if s.strip()]
    specs = _resolve_trackers(trackers, config_overrides)
    if shard:
        import jax
        n = len(jax.local_devices())
        if int(batch_size) % n:
            raise UsageError(f"--shard needs the batch size to be a multiple of the {n} local devices, "
                             f"got {batch_size}")

    seqs, load_failures = load_dataset(root, format, names=sequences)
    summary = {"root": str(root), "out": str(out), "format": format, "trackers": {},
               "load_failures": [{"name": f.name, "message": f.message} for f in load_failures],
               "failed": [f"{f.name}: {f.message}" for f in load_failures],
               "report": None, "report_error": None}
    for f in load_failures:
        _note(progress, f"error: {f.name}: {f.message}")
    proc_workers = workers                 # decode threads per worker process (None: procs' default)
    workers = workers or min(4, os.cpu_count() or 1)
    sizes: dict | None = None
    size_errors: dict = {}
    out.mkdir(parents=True, exist_ok=True)
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="decode") as pool:
        for spec in specs:
            todo = [s for s in seqs if not results.is_done(out, spec.name, s)]
            entry = {"done": [], "skipped": [s.name for s in seqs if s not in todo], "failed": {},
                     "frames": 0, "seconds": 0.0, "compile_s": 0.0, "stats": {}}
            summary["trackers"][spec.name] = entry
            if todo and sizes is None:
                # every selected sequence, done or not, so that a rerun uses the same canvas (and program)
                sizes, size_errors = _scan_sizes(pool, seqs)
            bar = Progress(spec.name, len(todo), enabled=progress)

            def record(seq, boxes, times, error, written=False, entry=entry, spec=spec, bar=bar):
                if error is not None:
                    entry["failed"][seq.name] = error
                    summary["failed"].append(f"{spec.name}/{seq.name}: {error}")
                    bar.note(f"error: {spec.name}/{seq.name}: {error}")
                    bar.update(failed=1)
                    return
                if not written:            # a worker process writes its own result files
                    results.write_result(out, spec.name, seq, boxes, times)
                entry["done"].append(seq.name)
                bar.update(done=1)

            runnable = []
            for seq in todo:
                if seq.name in size_errors:
                    record(seq, None, None, size_errors[seq.name])
                else:
                    runnable.append(seq)
            t0 = time.perf_counter()
            if runnable and spec.config is not None and min(procs, len(runnable)) > 1:
                from .procs import run_workers
                canvas = (max(h for h, _ in sizes.values()), max(w for _, w in sizes.values()))
                entry["stats"] = run_workers(spec.name, spec.config, runnable, sizes, canvas, out, procs=procs,
                                             batch_size=int(batch_size), shard=shard,
                                             decode_threads=proc_workers, progress=bar, record=record)
            elif runnable and spec.config is not None:
                canvas = (max(h for h, _ in sizes.values()), max(w for _, w in sizes.values()))
                entry["stats"] = _run_batched(spec, runnable, sizes, canvas, out, pool, batch_size=int(batch_size),
                                              shard=shard, progress=bar, record=record)
            elif runnable:
                entry["stats"] = _run_opencv(spec, runnable, sizes, out, pool, progress=bar, record=record)
            entry["compile_s"] = float(entry["stats"].get("warm_up_s", 0.0))
            entry["seconds"] = time.perf_counter() - t0 - entry["compile_s"]
            entry["frames"] = int(sum(s.num_frames for s in runnable if s.name in entry["done"]))
            bar.close()
    if report:
        try:
            summary["report"] = build_report(out, root, format,
                                             trackers=[s.name for s in specs if (out / s.name).is_dir()])
        except ValueError as exc:
            summary["report_error"] = " ".join(str(exc).split())
    return summary


def _note(enabled: bool, message: str):
    if enabled:
        sys.stderr.write(message + "\n")
        sys.stderr.flush()


# ----------------------------------------------------------------------------- CLI

class _Parser(argparse.ArgumentParser):
    def error(self, message):   # one line, exit code 2 (argparse's default prints the usage too)
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxstaple eval", description="Run trackers over a dataset (OPE), write results and a report.")
    p.add_argument("root", metavar="ROOT", help="dataset folder")
    p.add_argument("--trackers", default="staple",
                   help="comma-separated: jaxstaple presets (staple, ...) and/or opencv_csrt, opencv_kcf, ...")
    p.add_argument("--out", required=True, metavar="OUT", help="results folder (OUT/<tracker>/<seq>.txt)")
    p.add_argument("--format", default="auto", help="auto or one of: " + ", ".join(format_names()))
    p.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help="lanes tracked together (default 1 on a CPU, 8 on an accelerator)")
    p.add_argument("--sequences", default=None, metavar="a,b,...", help="only these sequences")
    p.add_argument("--shard", action="store_true", help="split the lanes over all local devices")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="frame-decoding threads (with --procs > 1: per worker process, default 1)")
    p.add_argument("--procs", default="1", metavar="N|auto",
                   help="worker processes for jaxstaple trackers, each pinned to its own CPU cores "
                        "(auto: one per usable core; default 1: this process)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return p


def _fresh_line() -> str:
    """A newline when a progress bar may be half drawn on a terminal stderr."""
    return "\n" if getattr(sys.stderr, "isatty", lambda: False)() else ""


def eval_main(argv=None) -> int:
    """CLI body of `jaxstaple eval`. Returns 0 when every sequence ran, 1 when some failed (the others
    have their results), 2 with a one-line message on stderr for unusable arguments."""
    try:
        args = _parser().parse_args(argv)
        summary = evaluate(args.root, trackers=args.trackers, out=args.out, format=args.format,
                           batch_size=args.batch_size, sequences=args.sequences, shard=args.shard,
                           progress=not args.no_progress, workers=args.workers, procs=args.procs)
    except UsageError as exc:
        print(f"jaxstaple eval: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except SystemExit as exc:    # --help
        return int(exc.code or 0)
    except KeyboardInterrupt:
        print(f"{_fresh_line()}jaxstaple eval: interrupted; finished sequences are kept in {args.out} "
              f"(rerun to resume)", file=sys.stderr)
        return 130
    except Exception as exc:
        from .procs import WorkerError
        if not isinstance(exc, WorkerError):
            raise
        print(f"{_fresh_line()}jaxstaple eval: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    for name, t in summary["trackers"].items():
        fps = f", {t['frames'] / t['seconds']:.1f} frames/s" if t["seconds"] > 0 and t["frames"] else ""
        compiled = f" (+ {t['compile_s']:.1f} s compiling)" if t["compile_s"] > 1.0 else ""
        print(f"{name}: {len(t['done'])} done, {len(t['skipped'])} already complete, "
              f"{len(t['failed'])} failed{fps}{compiled}")
    if summary["failed"]:
        print(f"{len(summary['failed'])} failed:")
        for line in summary["failed"]:
            print(f"  {line}")
    if summary["report"] is not None:
        print()
        print(format_table(summary["report"]))
        print(f"\nwrote {pathlib.Path(args.out) / 'report.json'} and plots/")
    elif summary["report_error"]:
        print(f"no report: {summary['report_error']}")
    return 1 if summary["failed"] else 0
