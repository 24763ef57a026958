"""What every engine is given and what every engine's workers run: the one job type, the one task
type, the lane loop they share, and the one CPU-pinning helper.

Contract (the engines of `jaxstaple.run.engines`, `procs` and `ray_engine` all follow it):

- `RunJob`: one job: track `seq` with `params` (TrackerParams, host values; None: the run's config's
  own) and write OUT/<folder>/<seq>.txt (and times/). `label` names it in messages and progress.
- `Jobs`: the jobs of one run, in the order they are handed out, and what they share: the config
  whose static part compiles (every job's params are traced), the frame sizes, the canvas, OUT and
  the words of the run's notes. `engine.run(jobs, options, on_end, progress)` takes one.
- `Task`: what each process or actor of an engine is given (picklable): the config, the sizes of
  the jobs' sequences, the programs to compile up front, the canvas, OUT, B, shard, decode threads,
  damaged-frame policy, the driver's compilation cache and the test's frame hook (below). Built by
  `Task.of(jobs, options, hook)`.
- `compile_lanes(task)` builds a process's lane scheduler and compiles; `track_lanes` feeds it jobs
  as lanes free up and yields each result: procs' workers, Ray's actors and the local engine run
  exactly this loop, each relaying its results its own way, and `worker_stats` what it counted.
- Stats: `EngineStats`, what every engine's `run` returns: the lanes' `LaneStats` (summed over the
  workers) and the engine's own fields; `WorkerStats`, what one worker reports (picklable: they cross
  process pipes and Ray).
- Fault injection: `hook(job, frames) -> frames`, given by a test to an engine's constructor
  (`ProcsEngine(hook=...)`, `RayEngine(hook=...)`, `LocalEngine(..., hook=...)`), wraps every job's
  frame iterator where the frames are read (a slow frame, an exit on the third frame). The library
  itself never sets one and reads no environment variable for it.
- CPU cores: `usable_cores`, `core_groups` (disjoint groups, one per process) and `pin` / `pinned`
  (the one pinning helper: the calling thread, or every thread of this process).
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from ..batch.stats import LaneStats

if TYPE_CHECKING:
    from ..batch.scheduler import GeometryScheduler
    from ..core.config import StapleConfig, TrackerParams
    from ..datasets.sequence import Sequence
    from ..io.frames import FrameReader

# a test's frame wrapper: hook(job, frames) -> frames
FrameHook = Callable[["RunJob", Iterator[np.ndarray]], Iterator[np.ndarray]]

__all__ = ["RunJob", "Jobs", "Task", "EngineOptions", "OnEnd", "DEFAULT_DECODE_THREADS", "usable_cores", "core_groups",
           "pin", "pinned", "cache_settings", "compile_lanes", "track_lanes", "WorkerStats", "EngineStats", "worker_stats",
           "summed_lanes", "cores_text"]

# decode threads per worker process or actor (measured on the 2-core machine: docs/batch.md)
DEFAULT_DECODE_THREADS = 1


@dataclasses.dataclass(frozen=True)
class RunJob:
    """One job of a run: track `seq` with `params` (TrackerParams, host values; None: the run's
    config's own) and write OUT/<folder>/<seq>.txt (and times/). `name` labels it in messages and
    progress (default: the sequence's name)."""

    seq: Sequence
    folder: str
    params: TrackerParams | None = None
    name: str | None = None

    @property
    def label(self) -> str:
        return self.name if self.name is not None else self.seq.name


@dataclasses.dataclass(frozen=True)
class Jobs:
    """The jobs of one run (`items`, handed out in this order) and what they share.

    title: names the run in notes and messages (eval: the tracker; sweep: 'sweep ours (4 settings)');
    config: the StapleConfig whose static part compiles (None for an OpenCV baseline); sizes:
    {sequence name: (h, w)}; canvas_hw: the padded frame size every process compiles for; out: OUT;
    process_name: the worker processes' name prefix; local_note: the in-process engine's compile
    note, formatted with programs, batch_size, width, height and seconds."""

    title: str
    config: StapleConfig | None
    items: tuple[RunJob, ...]
    sizes: dict[str, tuple[int, int]]
    canvas_hw: tuple[int, int] | None
    out: str
    process_name: str = "jaxstaple-eval"
    local_note: str = "{title}: compiled the batched program (B={batch_size}, canvas {width}x{height}) in {seconds:.1f} s"


class EngineOptions(Protocol):
    """What the engines read of a run's options (`options.RunOptions` has them all, checked and resolved)."""

    @property
    def batch_size(self) -> int | None: ...
    @property
    def shard(self) -> bool: ...
    @property
    def workers(self) -> int | None: ...
    @property
    def procs(self) -> int | str: ...
    @property
    def address(self) -> str | None: ...
    @property
    def accept_damaged(self) -> bool: ...
    @property
    def crop(self) -> str: ...


# on_end(job, error or None, damaged frames): what an engine calls as each job ends
OnEnd = Callable[[RunJob, "str | None", int], None]


@dataclasses.dataclass(frozen=True)
class Task:
    """What each process or actor of an engine is given (see the module docstring)."""

    config: StapleConfig
    sizes: dict[str, tuple[int, int]]   # sequence name -> (h, w), the jobs' sequences
    # (init box, (h, w)) per distinct sequence, in job order: compiled up front
    warm: tuple[tuple[np.ndarray, tuple[int, int]], ...]
    canvas_hw: tuple[int, int]
    out: str                     # OUT (worker processes write their results there)
    batch_size: int
    shard: bool
    decode_threads: int
    accept_damaged: bool
    cache: tuple[str, float] | None = None   # the driver's persistent compilation cache (folder, min seconds)
    hook: FrameHook | None = None
    crop: str = "auto"           # the lanes' inputs: whole frames or crops (RunOptions.crop)

    @classmethod
    def of(cls, jobs: Jobs, options: EngineOptions, hook: FrameHook | None = None,
           cache: tuple[str, float] | None = None) -> Task:
        """The Task of `jobs` under `options` (a RunOptions): decode threads `options.workers` or
        DEFAULT_DECODE_THREADS."""
        # the lane engines run a preset's jobs: a config and a canvas (None only in an OpenCV baseline's);
        # options.batch_size is resolved when a RunOptions is made
        config, canvas_hw = cast("StapleConfig", jobs.config), cast("tuple[int, int]", jobs.canvas_hw)
        distinct = list({j.seq.name: j.seq for j in jobs.items}.values())
        sizes = {s.name: _int_hw(jobs.sizes[s.name]) for s in distinct}
        return cls(config, sizes, tuple((s.init_box_xywh, sizes[s.name]) for s in distinct),
                   _int_hw(canvas_hw), str(jobs.out), int(cast(int, options.batch_size)), bool(options.shard),
                   int(options.workers or DEFAULT_DECODE_THREADS), bool(options.accept_damaged), cache, hook,
                   options.crop)


def _int_hw(hw: tuple[int, int]) -> tuple[int, int]:
    """(h, w) as Python ints."""
    return int(hw[0]), int(hw[1])


# ----------------------------------------------------------------------------- the lane loop

def cache_settings() -> tuple[str, float] | None:
    """This process's persistent compilation cache (folder, min compile seconds), or None: what a
    driver hands its processes or actors."""
    jax = sys.modules.get("jax")
    if jax is None:
        return None
    try:
        folder = jax.config.jax_compilation_cache_dir
        min_s = jax.config.jax_persistent_cache_min_compile_time_secs
    except AttributeError:
        return None
    return (folder, min_s) if folder else None


def compile_lanes(task: Task) -> tuple[GeometryScheduler, float]:
    """(scheduler, seconds): a GeometryScheduler for `task` (B lanes on its canvas, the task's
    compilation cache set first) with the program of every geometry of `task.warm` compiled, and the
    smaller programs of each one's tail (`batch.tail_widths`), so no compile falls inside the run."""
    if task.cache is not None:
        import jax
        jax.config.update("jax_compilation_cache_dir", task.cache[0])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", task.cache[1])
    from ..batch.scheduler import GeometryScheduler
    scheduler = GeometryScheduler(task.config, batch_size=task.batch_size, canvas_hw=task.canvas_hw,
                                  shard=task.shard, crop_hw=task.crop)
    return scheduler, scheduler.warm_up(task.warm, tail=True)


def frames_on(pool: concurrent.futures.Executor, task: Task) -> Callable[[RunJob], Iterator[np.ndarray]]:
    """The default frame opener: job -> a FrameReader of its sequence (RGB, decoded ahead on `pool`)."""
    from ..io.frames import FrameReader, read_ahead_depth
    depth = read_ahead_depth(task.batch_size)

    def open_frames(job: RunJob) -> FrameReader:
        seq = job.seq
        return FrameReader(pool, seq.frame_paths, task.sizes[seq.name], rgb=True, depth=depth,
                           accept_damaged=task.accept_damaged)
    return open_frames


def track_lanes(scheduler: GeometryScheduler, task: Task, feed: Iterable[tuple[int, RunJob]],
                open_frames: Callable[[RunJob], Iterator[np.ndarray]], *, on_step: Callable[[int], None],
                lookahead: int = 0) -> Iterator[tuple[int, Any]]:
    """Run `feed` ((k, RunJob) pairs, pulled as lanes free up) through `scheduler`, frames from
    open_frames(job) (wrapped by the task's hook); yields (k, LaneResult) as each job ends (Any: its
    job's frames are the opened FrameReader, whose `damaged` the engines read)."""
    from ..batch.scheduler import Job

    def lane_jobs() -> Iterator[Job]:
        for k, job in feed:
            seq = job.seq
            frames = open_frames(job)
            if task.hook is not None:
                frames = task.hook(job, frames)
            yield Job(job.label, frames, task.sizes[seq.name], seq.init_box_xywh, seq.num_frames, payload=k,
                      params=job.params)

    for res in scheduler.run(lane_jobs(), lookahead=lookahead, on_step=on_step):
        yield res.job.payload, res


@dataclasses.dataclass
class WorkerStats:
    """What one lane scheduler (this process's, a worker process's, a Ray actor's) counted: lanes, its
    programs (one per geometry met) and traces (how many times they were traced). Set by the engine that
    relays it: end_s (when the worker ran dry, seconds after the start of tracking); on Ray, placed_s
    (when its actor was up, seconds after the engine's call) and compile_s (its compilation or cache load)."""

    lanes: LaneStats
    programs: int = 0
    traces: int = 0
    end_s: float | None = None
    placed_s: float | None = None
    compile_s: float | None = None


@dataclasses.dataclass
class EngineStats:
    """What `Engine.run` returns (`engines`). lanes: the lanes' stats, summed over the workers;
    warm_up_s: the compilation before tracking starts (with workers: from the call until every one has
    compiled); programs, traces: the in-process scheduler's (0 with workers: each one's is in `workers`).
    With worker processes or Ray actors: procs (how many), run_s (tracking, until the last one was done),
    cores (each one's, None: not pinned), decode_threads (each one's) and workers (each one's
    `WorkerStats`). Ray's own: engine "ray" (None elsewhere), ray_init_s (of warm_up_s, connecting or
    starting the local cluster), ray_shutdown_s (stopping the cluster the call started), nodes, lost
    (actors lost), restarts (actors started to replace them), retried ({job label: times handed out again})."""

    lanes: LaneStats = dataclasses.field(default_factory=LaneStats)
    warm_up_s: float = 0.0
    programs: int = 0
    traces: int = 0
    procs: int = 1
    run_s: float | None = None
    cores: list | None = None
    decode_threads: int | None = None
    workers: list[WorkerStats | None] = dataclasses.field(default_factory=list)   # None: sent none
    engine: str | None = None
    ray_init_s: float | None = None
    ray_shutdown_s: float | None = None
    nodes: int | None = None
    lost: int | None = None
    restarts: int | None = None
    retried: dict | None = None


def worker_stats(scheduler: GeometryScheduler) -> WorkerStats:
    """A scheduler's stats with its compiled programs and how many times they were traced."""
    return WorkerStats(dataclasses.replace(scheduler.stats), scheduler.num_programs, scheduler.num_traces)


def summed_lanes(workers: Iterable[WorkerStats | None]) -> LaneStats:
    """The lanes' stats of several workers, summed (None: a worker that sent none)."""
    return sum((w.lanes for w in workers if w is not None), LaneStats())


@contextlib.contextmanager
def decode_pool(task: Task) -> Iterator[concurrent.futures.ThreadPoolExecutor]:
    """The decode thread pool of one process or actor (task.decode_threads threads)."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=task.decode_threads, thread_name_prefix="decode") as pool:
        yield pool


# ----------------------------------------------------------------------------- CPU cores

def usable_cores() -> list[int]:
    """The cores this process may run on (os.sched_getaffinity), else range(os.cpu_count())."""
    get = getattr(os, "sched_getaffinity", None)
    if get is not None:
        try:
            return sorted(get(0))
        except OSError:
            pass
    return list(range(os.cpu_count() or 1))


def core_groups(n: int, cores: Iterable[int] | None = None) -> list[frozenset[int] | None]:
    """N core sets for N processes: `cores` (default `usable_cores()`) split into N disjoint contiguous
    groups when N <= len(cores), else one core each, round-robin. All None (no pinning) where this
    platform has no os.sched_setaffinity."""
    if not hasattr(os, "sched_setaffinity"):
        return [None] * n
    cores = usable_cores() if cores is None else sorted(int(c) for c in cores)
    if not cores:
        return [None] * n
    if n <= len(cores):
        return [frozenset(int(c) for c in part) for part in np.array_split(np.asarray(cores), n)]
    return [frozenset({cores[i % len(cores)]}) for i in range(n)]


def cores_text(cores: Iterable[int] | None) -> str:
    """' (cores 0,1)' for a core set, '' for None (nothing pinned)."""
    return "" if cores is None else f" (cores {','.join(str(c) for c in sorted(cores))})"


def pin(cores: Iterable[int] | None, *, every_thread: bool = False) -> set[int] | None:
    """Pin the calling thread (every_thread: every thread of this process, as a Ray actor's process
    already runs Ray's threads) to `cores`, as far as this thread may run on them; threads started
    later inherit it. Returns the calling thread's affinity before, or None when nothing was pinned
    (no cores, no os.sched_setaffinity, none of them allowed, or the call refused)."""
    if not cores or not hasattr(os, "sched_setaffinity"):
        return None
    try:
        before = os.sched_getaffinity(0)
    except OSError:
        return None
    cores = set(cores) & set(before)
    if not cores:
        return None
    tids = [0]
    if every_thread:
        with contextlib.suppress(OSError):
            tids = [int(t) for t in os.listdir("/proc/self/task")]
    pinned_any = False
    for tid in tids:
        try:
            os.sched_setaffinity(tid, cores)
            pinned_any = True
        except OSError:
            pass
    return before if pinned_any else None


@contextlib.contextmanager
def pinned(cores: Iterable[int] | None) -> Iterator[None]:
    """The calling thread pinned to `cores` for the duration (a process started inside inherits it)."""
    before = pin(cores)
    try:
        yield
    finally:
        if before is not None:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, before)
