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

import concurrent.futures
import dataclasses
import functools
import os
import pathlib
import sys
import time
from collections.abc import Iterable

import numpy as np

from ..datasets import format_names, load_dataset
from ..io.errors import UserError
from ..io.frames import FrameReader, canvas_for, first_frame_sizes, read_ahead_depth
from ..io.interrupts import check as check_interrupt
from ..io.progress import SequenceProgress
from ..io.staging import writable_folder
from ..scoring import results
from ..scoring.protocols import check_protocol
from ..scoring.report import report_or_error
from .baselines import BASELINE_PREFIX, resolve_baseline, run_baselines

__all__ = ["evaluate", "parse_procs", "default_batch_size"]


# ----------------------------------------------------------------------------- trackers

@dataclasses.dataclass(frozen=True)
class _TrackerSpec:
    name: str
    config: object = None             # StapleConfig for jaxstaple trackers
    factory: object = None            # cv2 tracker constructor for baselines


def _resolve_trackers(names, config_overrides) -> list[_TrackerSpec]:
    from .. import configs
    specs = []
    for name in names:
        results.result_path(".", name, "x")     # a tracker name must be a plain folder name too
        if name.startswith(BASELINE_PREFIX):
            specs.append(_TrackerSpec(name, factory=resolve_baseline(name)))
            continue
        try:
            config = configs.by_name(name)
        except ValueError as exc:
            raise UserError(f"{exc}; or opencv_<name> for an OpenCV baseline") from None
        if config_overrides:
            config = dataclasses.replace(config, **dict(config_overrides))
        specs.append(_TrackerSpec(name, config=config))
    return specs


def parse_procs(value) -> int:
    """Worker processes from an int or 'auto' (the usable cores, os.sched_getaffinity). UserError
    for anything else or a number < 1."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "auto":
            from .procs import usable_cores
            return len(usable_cores())
        try:
            value = int(text)
        except ValueError:
            raise UserError(f"--procs must be a positive integer or 'auto', got {value!r}") from None
    elif isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise UserError(f"--procs must be a positive integer or 'auto', got {value!r}")
    if int(value) < 1:
        raise UserError(f"--procs must be >= 1, got {value}")
    return int(value)


# ----------------------------------------------------------------------------- running

def _run_batched(spec, todo, sizes, canvas_hw, out, pool, *, batch_size, shard, progress, record,
                 accept_damaged=False):
    from ..batch.scheduler import GeometryScheduler, Job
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
            reader = FrameReader(pool, seq.frame_paths, sizes[seq.name], rgb=True, depth=depth,
                                 accept_damaged=accept_damaged)
            yield Job(seq.name, reader, sizes[seq.name], seq.init_box_xywh, seq.num_frames, payload=seq)

    def on_step(n):
        check_interrupt()             # a SIGTERM whose exception a GC callback swallowed
        progress.update(frames=n)

    for res in scheduler.run(jobs(), on_step=on_step):
        seq = res.job.payload
        if res.error:
            record(seq, None, None, res.error)
        else:
            record(seq, res.boxes_xywh, res.times_s, None, damaged=res.job.frames.damaged)
    return dict(scheduler.stats)


def default_batch_size() -> int:
    """Lanes per batched call when none is given: 1 on a CPU (measured in docs/batch.md: B = 4 is slower
    per frame than B = 1 there), 8 on an accelerator, where one call for B lanes costs about one lane."""
    import jax
    return 1 if jax.default_backend() == "cpu" else 8


def evaluate(root, trackers: Iterable[str] = ("staple",), out="results", format: str = "auto",
             batch_size: int | None = None, sequences=None, shard: bool = False, progress: bool = True, *,
             config_overrides: dict | None = None, workers: int | None = None, report: bool = True,
             procs: int | str = 1, accept_damaged_frames: bool = False, engine: str = "local",
             address: str | None = None, protocol: str | None = None) -> dict:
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
      accept_damaged_frames: track frames whose file ends early (a truncated JPEG) instead of failing
        their sequence; each tracker's summary counts them per sequence ("damaged").
      engine: "local" (this machine: in this process, or procs worker processes) or "ray": the
        jaxstaple trackers run on the actors of a Ray cluster (`eval.ray_engine`; the `ray` extra),
        one per CPU (or GPU) of the cluster, or at most `procs` when procs > 1; results are written
        here, as a local run writes them. address: the cluster to connect to ("HOST:6379", "auto");
        None starts a local Ray cluster on this machine (or uses RAY_ADDRESS / a Ray already
        initialised in this process). Only with engine="ray".
      protocol: the report's scoring rules (`eval.protocols`; default jaxstaple).

    Returns a summary dict: per tracker the sequences done (this run), skipped (already complete),
    failed ({name: message}), damaged ({name: damaged frames tracked}, with accept_damaged_frames),
    frames (of the sequences done), seconds (wall time since the tracking started, after
    compile_s, the compilation: the progress bar's clock, so frames / seconds is the bar's frames/s)
    and the scheduler's stats; `load_failures`; `failed` (one line each);
    `report` (the report dict, or None) and `report_error`.
    Raises UserError (a ValueError, one line) for unusable arguments, before any work: among them an
    OUT that cannot be written, a dataset whose sequence names are not plain file names, and an OUT
    that another run is writing to (results.OutFolderBusy); with procs > 1,
    eval.procs.WorkerError when a worker process dies (every worker stopped, finished results kept);
    with engine="ray", WorkerError when an actor fails outside a sequence or every actor is lost (a
    lost actor's sequences are retried on the others first).
    """
    root, out = pathlib.Path(root), pathlib.Path(out)
    protocol = check_protocol(protocol)
    trackers, batch_size, procs = _check_options(root, format, trackers, batch_size, procs, engine, address, workers)
    specs = _resolve_trackers(trackers, config_overrides)
    check_shard(shard, batch_size)
    seqs, load_failures = load_selected(root, out, format, sequences)
    with results.exclusive_out(out):
        return _evaluate_loaded(root, out, format, specs, seqs, load_failures, batch_size=batch_size,
                                shard=shard, progress=progress, workers=workers, report=report, procs=procs,
                                accept_damaged=accept_damaged_frames, engine=engine, address=address,
                                protocol=protocol)


def _check_options(root: pathlib.Path, format, trackers, batch_size, procs, engine, address, workers=None):
    """`evaluate`'s checks of its plain arguments, in this order: the root is a folder, the format is
    known, some tracker is named, B >= 1, procs, engine and address (UserError, one line, for the first
    that fails). Returns (tracker names: list[str], batch_size (default `default_batch_size()`, else as
    given), procs: int)."""
    check_root_format(root, format)
    if isinstance(trackers, str):
        trackers = [t for t in trackers.split(",") if t.strip()]
    trackers = [t.strip() for t in trackers]
    if not trackers:
        raise UserError("no tracker given")
    repeated = sorted({t for t in trackers if trackers.count(t) > 1})
    if repeated:     # the second run of a tracker would only find the first one's results
        raise UserError(f"--trackers names {', '.join(repeated)} more than once")
    batch_size = resolve_batch_size(batch_size)
    procs = parse_procs(procs)
    check_workers(workers)
    check_engine(engine, address)
    return trackers, batch_size, procs


# the checks `evaluate` and `sweep.sweep` share (same order, same messages)

def check_root_format(root: pathlib.Path, format) -> None:
    """UserError unless `root` is a folder and `format` is 'auto' or a registered format."""
    if not root.is_dir():
        raise UserError(f"dataset root {root} is not a folder")
    if format != "auto" and format not in format_names():
        raise UserError(f"unknown format {format!r}; known: auto, {', '.join(format_names())}")


def _positive(value, what: str) -> int:
    """int(value) when it is an integer >= 1 (a bool or a float with a fraction is not); UserError
    naming `what` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, str)):
        if not (isinstance(value, float) and value.is_integer()):
            raise UserError(f"{what} must be a positive integer, got {value!r}")
    try:
        number = int(value)
    except ValueError:
        raise UserError(f"{what} must be a positive integer, got {value!r}") from None
    if number < 1:
        raise UserError(f"{what} must be a positive integer (>= 1), got {value!r}")
    return number


# lanes of one call at most: B frames of the canvas are allocated on the host for every call (B = 10**9
# was a MemoryError traceback); docs/batch.md measures up to B = 1,024 on a GPU
MAX_BATCH_SIZE = 65536


def resolve_batch_size(batch_size) -> int:
    """B as given, or `default_batch_size()` for None; UserError unless it is an integer in
    [1, MAX_BATCH_SIZE]."""
    if batch_size is None:
        batch_size = default_batch_size()
    batch_size = _positive(batch_size, "--batch-size")
    if batch_size > MAX_BATCH_SIZE:
        raise UserError(f"--batch-size must be at most {MAX_BATCH_SIZE} lanes, got {batch_size}")
    return batch_size


def check_workers(workers) -> None:
    """UserError unless `workers` (decoding threads) is None or an integer >= 1."""
    if workers is not None:
        _positive(workers, "--workers (frame-decoding threads)")


def check_engine(engine: str, address) -> None:
    """UserError unless engine is 'local' or 'ray', an address comes only with 'ray', and Ray imports."""
    if engine not in ("local", "ray"):
        raise UserError(f"engine must be 'local' or 'ray', got {engine!r}")
    if address is not None and engine != "ray":
        raise UserError("an address names a Ray cluster: it needs engine 'ray'")
    if engine == "ray":
        from .ray_engine import RAY_MISSING, ray_available
        if not ray_available():
            raise UserError(RAY_MISSING)


def check_shard(shard: bool, batch_size) -> None:
    """With shard, UserError unless B is a multiple of the local device count (imports jax only then)."""
    if shard:
        import jax
        n = len(jax.local_devices())
        if int(batch_size) % n:
            raise UserError(f"--shard needs the batch size to be a multiple of the {n} local devices, "
                             f"got {batch_size}")


def load_selected(root: pathlib.Path, out: pathlib.Path, format, sequences, check=None) -> tuple[list, list]:
    """(seqs, load_failures) of `load_dataset` for the selected names (sequences: None for all, names,
    or 'a,b,...'), after checking that OUT is not a file; UserError when the dataset as a whole
    cannot be read, or OUT cannot be written. check(seqs), when given, runs before OUT is created
    (a refusal then leaves no trace)."""
    if isinstance(sequences, str):
        sequences = [s for s in sequences.split(",") if s.strip()]
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file; name a folder")
    seqs, load_failures = load_dataset(root, format, names=sequences)
    if not seqs and len(load_failures) == 1 and load_failures[0].name == str(root):
        raise UserError(load_failures[0].message)        # the dataset as a whole cannot be read
    if sequences and not seqs and load_failures and all("not found" in f.message for f in load_failures):
        # a selection of nothing is a typo, not a run with every sequence failed
        raise UserError(f"--sequences selects nothing: {load_failures[0].message}"
                         + (f" (and {len(load_failures) - 1} more)" if len(load_failures) > 1 else ""))
    if check is not None:
        check(seqs)
    writable_folder(out, "--out")      # before the first frame is tracked, not after the first sequence
    return seqs, load_failures


def _evaluate_loaded(root, out, format, specs, seqs, load_failures, *, batch_size, shard, progress, workers,
                     report, procs, accept_damaged, engine="local", address=None, protocol=None) -> dict:
    """The body of `evaluate` once OUT is held: every tracker of `specs` in turn over the sequences
    whose result it lacks, on one decoding pool, then the report. Returns `evaluate`'s summary."""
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
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="decode") as pool:
        for spec in specs:
            todo = [s for s in seqs if not results.is_done(out, spec.name, s)]
            entry = summary["trackers"][spec.name] = _new_entry(seqs, todo)
            if todo and sizes is None:
                # every selected sequence, done or not, so that a rerun uses the same canvas (and program)
                sizes, size_errors = first_frame_sizes(pool, seqs)
            bar = SequenceProgress(spec.name, len(todo), enabled=progress,
                                   total_frames=sum(s.num_frames for s in todo))
            record = functools.partial(_record, out, summary, entry, spec, bar)
            runnable = []
            for seq in todo:
                if seq.name in size_errors:
                    record(seq, None, None, size_errors[seq.name])
                else:
                    runnable.append(seq)
            t0 = time.perf_counter()
            if runnable:
                entry["stats"] = _run_tracker(spec, runnable, sizes, out, pool, bar, record, batch_size=batch_size,
                                              shard=shard, procs=procs, decode_threads=proc_workers,
                                              accept_damaged=accept_damaged, engine=engine, address=address)
            entry["compile_s"] = float(entry["stats"].get("warm_up_s", 0.0))
            bar.close()
            # the bar's clock (started after compiling): the summary's frames/s is the bar's last figure
            entry["seconds"] = bar.elapsed() if runnable else time.perf_counter() - t0 - entry["compile_s"]
            entry["frames"] = int(sum(s.num_frames for s in runnable if s.name in entry["done"]))
    if report:
        # every tracker with results under OUT, not only this run's: a report never loses one
        summary["report"], summary["report_error"] = report_or_error(out, root, format, protocol)
    return summary


def _new_entry(seqs, todo) -> dict:
    """One tracker's summary entry before it runs: the sequences not in `todo` are skipped (complete)."""
    return {"done": [], "skipped": [s.name for s in seqs if s not in todo], "failed": {},
            "damaged": {}, "frames": 0, "seconds": 0.0, "compile_s": 0.0, "stats": {}}


def _record(out, summary: dict, entry: dict, spec: _TrackerSpec, bar, seq, boxes, times, error, written=False,
            damaged=0) -> None:
    """What every engine calls as a sequence of `spec` ends (bound to the first five by `partial`):
    record(seq, boxes f32[T, 4], times f64[T], None[, damaged=N]) writes the result (unless a worker
    process wrote it: written=True) and counts it done; record(seq, None, None, message) counts it failed."""
    if error is not None:
        entry["failed"][seq.name] = error
        summary["failed"].append(f"{spec.name}/{seq.name}: {error}")
        bar.note(f"error: {spec.name}/{seq.name}: {error}")
        bar.update(failed=1)
        return
    if not written:            # a worker process writes its own result files
        results.write_result(out, spec.name, seq, boxes, times)
    entry["done"].append(seq.name)
    if damaged:
        entry["damaged"][seq.name] = int(damaged)
        bar.note(f"warning: {spec.name}/{seq.name}: tracked {damaged} damaged frames")
    bar.update(done=1)
    check_interrupt()                 # after the result is written: it is kept


def _run_tracker(spec: _TrackerSpec, runnable: list, sizes: dict, out, pool, bar, record, *, batch_size, shard,
                 procs, decode_threads, accept_damaged, engine, address) -> dict:
    """Track `runnable` with one tracker on the engine it takes: a jaxstaple preset on Ray (engine
    'ray'), on worker processes (procs > 1 and more than one sequence) or here in lanes; an OpenCV
    baseline here, one sequence after another. Results go through `record`; returns the engine's stats."""
    if spec.config is None:
        return run_baselines(spec.factory, runnable, sizes, pool, progress=bar, record=record,
                             accept_damaged=accept_damaged, name=spec.name)
    # one canvas of the largest first frame of every selected sequence (sizes), done or not
    canvas = canvas_for(sizes)
    if engine == "ray":
        from .ray_engine import run_ray
        return run_ray(spec.name, spec.config, runnable, sizes, canvas, out, address=address,
                       num_workers=procs if procs > 1 else None, batch_size=int(batch_size),
                       shard=shard, decode_threads=decode_threads, progress=bar, record=record,
                       accept_damaged=accept_damaged)
    if min(procs, len(runnable)) > 1:
        from .procs import run_workers
        return run_workers(spec.name, spec.config, runnable, sizes, canvas, out, procs=procs,
                           batch_size=int(batch_size), shard=shard, decode_threads=decode_threads, progress=bar,
                           record=record, accept_damaged=accept_damaged)
    return _run_batched(spec, runnable, sizes, canvas, out, pool, batch_size=int(batch_size), shard=shard,
                        progress=bar, record=record, accept_damaged=accept_damaged)


def _note(enabled: bool, message: str):
    if enabled:
        sys.stderr.write(message + "\n")
        sys.stderr.flush()
