"""`jaxstaple eval`: run trackers over a dataset, write result files as sequences finish, then the report.

    jaxstaple eval ROOT --trackers staple[,staple_mf,ours] --out OUT [--format auto|folder|uav123|...]
                        [--batch-size N] [--sequences a,b,...] [--shard] [--workers N] [--procs N|auto]

    summary = evaluate("/data/UAV123", trackers=("staple",), out="/tmp/out", options=RunOptions(batch_size=4))

- jaxstaple trackers (any name `jaxstaple.configs.by_name` knows) run through the lane scheduler of
  `jaxstaple.batch`: B lanes, one compiled program per tracker and geometry (one per aspect bucket with
  the default geometry, `batch.GeometryScheduler`; frames padded into a canvas of the largest frame size
  among the selected sequences).
- `RunOptions(procs=N)` (`--procs N|auto`) > 1: jaxstaple trackers run on N worker processes, each pinned to
  its own CPU cores, each a lane scheduler pulling sequences (longest first) from a shared queue
  (`run.procs`; on a CPU this beats one process's intra-op threads). OpenCV baselines stay here.
- `opencv_<name>` (opencv_csrt, opencv_kcf, opencv_mil, ...) runs OpenCV's `cv2.Tracker<NAME>_create`
  per sequence, one after another, when the installed cv2 has it (CSRT and KCF need opencv-contrib).
- Frames are decoded ahead by a thread pool (cv2.imread, BGR -> RGB for jaxstaple) while the tracker
  runs.
- Results go to OUT/<tracker>/<seq>.txt (the dataset's own box convention) and
  OUT/<tracker>/times/<seq>_time.txt through `scoring.results.write_result` (atomic) the moment a
  sequence ends, so a run killed midway keeps every sequence it finished, and a rerun skips the
  sequences whose result file is complete (`results.is_done`). Every file goes through the write guard
  (`io.outputs`): a file of the user's where a result or report.* would go fails that sequence (or, for the
  report, the run, before any tracking) instead of being replaced, and OUT may not lie inside ROOT.
- With `accept_damaged` (`--accept-damaged-frames`), a result tracked through damaged frames gets a record beside it
  (OUT/<tracker>/damaged/<seq>.json: which frames and why; the report lists them). A strict rerun (without
  the flag) does not take such a result as complete: it tracks the sequence again, which fails, naming the
  frame, while the frame is still damaged (the accepted result and its record are kept), and replaces it
  (and removes the record) once the frames decode whole.
- Per-frame times: for jaxstaple trackers, the wall time of the lane step that produced the frame
  divided by the number of lanes active in it (decoding excluded, it runs ahead); for OpenCV
  baselines, the wall time of `init` / `update` on that frame.
- Bad input (missing ground truth, fewer frames than boxes, an unreadable frame, ...) ends that
  sequence with a message naming the file; the others go on and the summary lists the failures.
- At the end `scoring.report.build_report` writes OUT/report.json, report.md and plots/.

Contract: `evaluate` takes one checked `RunOptions` (`run.options`), checks the root and the trackers and holds OUT;
per tracker it makes the `tasks.Jobs` (one `RunJob` per sequence to run) and hands them to one
engine (`engines.engine_for`, or `baselines.OpenCVEngine`), whose `on_end` calls fill the `RunSummary`.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import pathlib
import sys
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, cast

from ..io.errors import UserError
from ..io.frames import canvas_for, first_frame_sizes
from ..io.interrupts import check as check_interrupt
from ..io.progress import SequenceProgress
from ..scoring import results
from ..scoring.report import ReportOptions, report_or_error
from . import provenance
from .baselines import BASELINE_PREFIX, OpenCVEngine, resolve_baseline
from .engines import engine_for
from .options import RunOptions, check_root, check_root_outside_result_folders, default_batch_size, load_selected, parse_procs
from .summary import RunSummary, TrackerRun
from .tasks import EngineStats, Jobs, RunJob

if TYPE_CHECKING:
    from ..core.config import StapleConfig
    from ..datasets.sequence import Sequence
    from ..io.outputs import StrPath
    from .baselines import TrackerFactory
    from .tasks import OnEnd

__all__ = ["evaluate", "parse_procs", "default_batch_size"]


# ----------------------------------------------------------------------------- trackers

@dataclasses.dataclass(frozen=True)
class _TrackerSpec:
    name: str
    config: StapleConfig | None = None             # for jaxstaple trackers
    factory: Callable[[], object] | None = None    # cv2 tracker constructor for baselines


def _resolve_trackers(names: Iterable[str], config_overrides: dict | None) -> list[_TrackerSpec]:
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


# ----------------------------------------------------------------------------- running

def evaluate(root: StrPath, trackers: Iterable[str] | str = ("staple",), out: StrPath = "results",
             options: RunOptions | None = None) -> RunSummary:
    """Run `trackers` on the dataset at `root`, writing OUT/<tracker>/<seq>.txt as each sequence ends.

    Args:
      root: dataset folder.
      trackers: jaxstaple preset names (`configs.by_name`) and/or `opencv_<name>` baselines ('a,b' or names).
      out: results folder OUT.
      options: how to run (`RunOptions`, checked when made; default `RunOptions()`): the format, the
        sequences, config_overrides applied to every jaxstaple preset, B (default `default_batch_size()`:
        1 on a CPU, where lanes do not run faster than one sequence at a time, 8 on an accelerator),
        shard, decoding workers (with procs > 1: per worker process, default 1), the report and its protocol,
        crop, and the engine:
        - procs: worker processes for the jaxstaple trackers (an int or 'auto' = the usable cores), each
          pinned to its own cores and pulling sequences from a shared queue (`run.procs`); 1 (the default)
          runs them in this process. OpenCV baselines always run in this process.
        - accept_damaged: track frames whose file ends early (a truncated JPEG) instead of failing their
          sequence; each tracker's summary counts them per sequence (`TrackerRun.damaged`).
        - engine: "local" (this machine: in this process, or procs worker processes) or "ray": the
          jaxstaple trackers run on the actors of a Ray cluster (`run.ray_engine`; the `ray` extra), one
          per CPU (or GPU) of the cluster, or at most `procs` when procs > 1; results are written here, as
          a local run writes them. address: the cluster to connect to ("HOST:6379", "auto"); None starts
          a local Ray cluster on this machine (or uses RAY_ADDRESS / a Ray already initialised in this
          process). Only with engine="ray".

    Returns a `RunSummary`: per tracker (`trackers`) the sequences done, skipped, failed and damaged, the
    frames, seconds and compile_s, and the engine's stats; `load_failures`; `failed` (one line each);
    `report` (the report dict, or None), `report_error` and `withheld` (a test split: no report due).
    Raises UserError (a ValueError, one line) for unusable arguments, before any work: among them an
    OUT that cannot be written, a dataset whose sequence names are not plain file names, and an OUT
    that another run is writing to (results.OutFolderBusy); with procs > 1,
    `jaxstaple.io.errors.WorkerError` when a worker process dies (every worker stopped, finished results kept);
    with engine="ray", WorkerError when an actor fails outside a sequence or every actor is lost (a
    lost actor's sequences are retried on the others first).
    """
    options = RunOptions() if options is None else options
    root, out = pathlib.Path(root), pathlib.Path(out)
    # the checks, in this order (after the options' own): root, trackers named, the trackers themselves
    check_root(root)
    specs = _resolve_trackers(_tracker_names(trackers), options.config_overrides)
    check_root_outside_result_folders(root, out, [s.name for s in specs])
    seqs, load_failures = load_selected(root, out, options, report=options.report,
                                        result_names=[s.name for s in specs])
    with results.exclusive_out(out):
        return _evaluate_loaded((root, out), specs, seqs, load_failures, options)


def _tracker_names(trackers: Iterable[str] | str) -> list[str]:
    """The tracker names of `evaluate` ('a,b' or names); UserError when none is given or one repeats."""
    if isinstance(trackers, str):
        trackers = [t for t in trackers.split(",") if t.strip()]
    trackers = [t.strip() for t in trackers]
    if not trackers:
        raise UserError("no tracker given")
    repeated = sorted({t for t in trackers if trackers.count(t) > 1})
    if repeated:     # the second run of a tracker would only find the first one's results
        raise UserError(f"--trackers names {', '.join(repeated)} more than once")
    return trackers


def _evaluate_loaded(where: tuple, specs: list[_TrackerSpec], seqs: list, load_failures: list,
                     options: RunOptions) -> RunSummary:
    """The body of `evaluate` once OUT is held (where: (root, out)): every tracker of `specs` in turn over
    the sequences whose result it lacks, on one decoding pool, then the report. Returns `evaluate`'s
    summary."""
    root, out = where
    # one folder, one configuration, one dataset: refused before anything is tracked (run.provenance)
    records = {spec.name: provenance.record_of(spec.name, spec.config) for spec in specs}
    notes, to_write = provenance.check_resumable(pathlib.Path(out), records, seqs)
    provenance.write_configs(pathlib.Path(out), to_write)
    summary = RunSummary(str(root), str(out), options.format, list(load_failures),
                         [f"{f.name}: {f.message}" for f in load_failures])
    for note in notes:      # shown with --no-progress too: results of an unknown configuration were taken
        _note(True, note)
    for f in load_failures:
        _note(options.progress, f"error: {f.name}: {f.message}")
    sizes: dict | None = None
    size_errors: dict = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=options.decode_threads(),
                                               thread_name_prefix="decode") as pool:
        for spec in specs:
            # a result tracked through damaged frames is complete only for a run that accepts them too
            todo = [s for s in seqs if not results.is_done(out, spec.name, s, options.accept_damaged)]
            if todo and sizes is None:
                # every selected sequence, done or not, so that a rerun uses the same canvas (and program)
                sizes, size_errors = first_frame_sizes(pool, seqs)
            summary.trackers[spec.name] = TrackerRun(skipped=[s.name for s in seqs if s not in todo])
            _run_tracker(spec, todo, (sizes, size_errors), pool, options, summary)
    if options.report:
        # every tracker with results under OUT, not only this run's: a report never loses one
        summary.report, summary.report_error = report_or_error(
            out, root, ReportOptions(format=options.format, protocol=options.protocol, run_end=True))
        summary.withheld = summary.report is None and summary.report_error is None
    return summary


def _run_tracker(spec: _TrackerSpec, todo: list, first_frames: tuple, pool: concurrent.futures.Executor, options: RunOptions,
                 summary: RunSummary) -> None:
    """Track `todo` with one tracker (first_frames: ({name: (h, w)}, {name: why its first frame is unreadable})),
    filling its entry of `summary`: a sequence whose first frame cannot be read or whose result may not be
    written fails before it is tracked, the others run on the tracker's engine (`_track`)."""
    entry, out = summary.trackers[spec.name], pathlib.Path(summary.out)
    sizes, size_errors = first_frames
    bar = SequenceProgress(spec.name, len(todo), enabled=options.progress,
                           total_frames=sum(s.num_frames for s in todo))
    on_end = functools.partial(_ended, summary, entry, spec.name, bar)
    runnable = []
    for seq in todo:
        refused = _refused(out, spec.name, seq)
        if seq.name in size_errors or refused:
            on_end(RunJob(seq, spec.name), refused or size_errors[seq.name], 0)
        else:
            runnable.append(seq)
    t0 = time.perf_counter()
    if runnable:
        entry.stats = _track(spec, runnable, sizes, str(out), pool, options, on_end, bar)
    entry.compile_s = float(entry.stats.warm_up_s)
    bar.close()
    # the bar's clock (started after compiling): the summary's frames/s is the bar's last figure
    entry.seconds = bar.elapsed() if runnable else time.perf_counter() - t0 - entry.compile_s
    entry.frames = int(sum(s.num_frames for s in runnable if s.name in entry.done))


def _refused(out: pathlib.Path, tracker: str, seq: Sequence) -> str | None:
    """Why `seq`'s result may not be written (a file of the user's where it goes, `io.outputs`), or None:
    such a sequence fails before it is tracked, with that one line."""
    try:
        results.check_result_writable(out, tracker, seq)
    except UserError as exc:
        return str(exc)
    return None


def _ended(summary: RunSummary, entry: TrackerRun, name: str, bar: SequenceProgress, job: RunJob, error: str | None,
           damaged: int) -> None:
    """The `on_end` of tracker `name`'s engine (bound to the first four by `partial`): the job's
    result is written (error None: counted done, `damaged` frames tracked although damaged) or it
    failed with `error` (counted failed, noted)."""
    seq = job.seq
    if error is not None:
        entry.failed[seq.name] = error
        summary.failed.append(f"{name}/{seq.name}: {error}")
        bar.note(f"error: {name}/{seq.name}: {error}")
        bar.update(failed=1)
        return
    entry.done.append(seq.name)
    if damaged:
        entry.damaged[seq.name] = int(damaged)
        bar.note(f"warning: {name}/{seq.name}: tracked {damaged} damaged frames")
    bar.update(done=1)
    check_interrupt()                 # after the result is written: it is kept


def _track(spec: _TrackerSpec, runnable: list, sizes: dict, out: str, pool: concurrent.futures.Executor, options: RunOptions,
           on_end: OnEnd, bar: SequenceProgress) -> EngineStats:
    """Track `runnable` with one tracker on the engine it takes: an OpenCV baseline here, one sequence
    after another in dataset order; a jaxstaple preset on the engine `options` select
    (`engines.engine_for`: Ray, worker processes, or here in lanes), longest sequence first, on one
    canvas of the largest first frame of every selected sequence (sizes), done or not. Returns the
    engine's stats."""
    if spec.config is None:
        jobs = Jobs(spec.name, None, tuple(RunJob(s, spec.name) for s in runnable), sizes, None, out)
        factory = cast("TrackerFactory", spec.factory)      # a spec without a config is a baseline's
        return OpenCVEngine(factory, pool).run(jobs, options, on_end, bar)
    # longest first (LPT): the lanes (and processes) then run out of work close together
    order = sorted(runnable, key=lambda s: -s.num_frames)
    jobs = Jobs(spec.name, spec.config, tuple(RunJob(s, spec.name) for s in order), sizes, canvas_for(sizes), out)
    return engine_for(options, len(jobs.items), pool).run(jobs, options, on_end, bar)


def _note(enabled: bool, message: str) -> None:
    if enabled:
        sys.stderr.write(message + "\n")
        sys.stderr.flush()
