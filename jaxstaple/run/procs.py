"""Worker processes for `jaxstaple eval --procs N`: one pinned process per group of CPU cores.

On a CPU, XLA's intra-op parallelism is inefficient on the tracker's small ops (two cores give one
sequence little over one core's speed: docs/batch.md), so N processes, each pinned to its own cores
and each tracking its own sequences, beat one process using all of them.

    stats = run_workers("staple", config, seqs, sizes, canvas_hw, out, procs=2, batch_size=1,
                        shard=False, decode_threads=1, progress=bar, record=record)

- Processes: the "spawn" start method (no fork of a process that runs XLA's threads). The usable
  cores (`os.sched_getaffinity(0)`) are split into N disjoint groups (`core_groups`; round-robin
  single cores when N exceeds them). The parent pins its own thread to a worker's group while it
  starts that worker, so the new interpreter carries the affinity from its first instruction,
  before it imports jax, and the worker sets it again first thing. Where `os.sched_setaffinity`
  is missing nothing is pinned.
- Work: every worker holds the full list of jobs (`WorkerJob`: a sequence, the result folder it is
  written to and the TrackerParams it is tracked with; eval's are its sequences, longest first, and
  `jaxstaple sweep --procs` gives setting x sequence jobs, `run_jobs`) and takes the next index
  from a shared counter whenever one of its lanes is free (`LaneScheduler.run(lookahead=0)`), so
  the workers run dry together. A job's params are the traced argument of the worker's programs, so
  a worker compiles one program per geometry whatever the jobs' numbers. Each runs the lane
  scheduler with its own B lanes, its own canvas (the same for all: the parent's, so every worker
  compiles the program a single process would) and its own decode thread pool.
- Results: each worker writes its result files itself with `results.write_result` (atomic), so a
  rerun skips them and a kill -9 keeps them. It reports over a pipe: ready (compiled), the
  jobs it took, frames tracked (every 0.25 s), done / failed per job, its stats at the end (with
  the programs it compiled and how many times they were traced).
- Compile: a worker compiles (or loads from the persistent compilation cache the parent has set up,
  e.g. the `jaxstaple` CLI's) before the clock starts; all start tracking together once all are
  ready, and that time is reported apart (`warm_up_s`).
- Stops: Ctrl-C in the parent, or a worker that dies or raises outside one sequence, terminates
  every worker (SIGTERM, then SIGKILL after 5 s), keeps what was written and raises
  (KeyboardInterrupt / `WorkerError`, one line). A worker's write error (an OSError: disk full, a
  file in the way) or user error is raised as `UserError` with the message one process gives, so the
  CLI exits 2 whatever the number of processes. Workers ignore SIGINT (the parent decides) and
  exit on their own when the parent dies.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time

import numpy as np

from ..io.errors import UserError, one_line
from ..io.interrupts import check as check_interrupt

__all__ = ["WorkerError", "WorkerJob", "usable_cores", "core_groups", "run_workers", "run_jobs", "tracker_jobs",
           "DEFAULT_DECODE_THREADS"]

# decode threads per worker process (measured on the 2-core machine: docs/batch.md)
DEFAULT_DECODE_THREADS = 1
_FRAMES_EVERY_S = 0.25
_STOP_GRACE_S = 5.0


class WorkerError(RuntimeError):
    """A worker process died or raised outside any one sequence; every worker was stopped and the
    finished sequences' result files are kept (a rerun resumes)."""


def usable_cores() -> list[int]:
    """The cores this process may run on (os.sched_getaffinity), else range(os.cpu_count())."""
    get = getattr(os, "sched_getaffinity", None)
    if get is not None:
        try:
            return sorted(get(0))
        except OSError:
            pass
    return list(range(os.cpu_count() or 1))


def core_groups(n: int, cores=None) -> list[frozenset | None]:
    """N core sets for N workers: `cores` (default `usable_cores()`) split into N disjoint contiguous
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


@contextlib.contextmanager
def _pinned(cores):
    """Pin the calling thread to `cores` for the duration (a process started inside inherits it)."""
    if not cores or not hasattr(os, "sched_setaffinity"):
        yield
        return
    try:
        before = os.sched_getaffinity(0)
        os.sched_setaffinity(0, cores)
    except OSError:
        yield
        return
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def _cache_settings():
    """The parent's persistent compilation cache (folder, min compile seconds), or None."""
    jax = sys.modules.get("jax")
    if jax is None:
        return None
    try:
        folder = jax.config.jax_compilation_cache_dir
        min_s = jax.config.jax_persistent_cache_min_compile_time_secs
    except AttributeError:
        return None
    return (folder, min_s) if folder else None


# ----------------------------------------------------------------------------- worker side

def _exit_with_parent():
    """A daemon thread that ends this worker when the parent process goes away (a kill -9 of the
    parent must not leave workers tracking on)."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch():
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)
    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


@dataclasses.dataclass(frozen=True)
class WorkerJob:
    """One job for the workers: track `seq` with `params` (TrackerParams, host values; None: the run's
    config's own) and write OUT/<folder>/<seq>.txt (and times/). `name` labels it in messages and
    progress (default: the sequence's name)."""

    seq: object
    folder: str
    params: object = None
    name: str | None = None

    @property
    def label(self) -> str:
        return self.name if self.name is not None else self.seq.name


@dataclasses.dataclass
class _Task:
    config: object
    order: list            # WorkerJobs, in the order they are handed out
    sizes: dict            # sequence name -> (h, w)
    canvas_hw: tuple
    out: str
    batch_size: int
    shard: bool
    decode_threads: int
    cache: tuple | None
    accept_damaged: bool = False


def _worker_main(index: int, cores, conn, counter, go, task: _Task):
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # Ctrl-C is the parent's to handle
    if cores and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, cores)
        except OSError:
            pass
    _exit_with_parent()
    try:
        _work(index, conn, counter, go, task)
    except BaseException as exc:     # anything outside one sequence: the parent stops the run
        # a write error (OSError) or a user error is the user's to fix: the parent raises it as
        # UserError, so it exits 2 as with --procs 1, where the same error comes from this process
        users = isinstance(exc, (OSError, UserError))
        with contextlib.suppress(Exception):
            conn.send(("crash", index, one_line(exc), users))
        sys.exit(1)


def _work(index, conn, counter, go, task: _Task):
    if task.cache is not None:
        import jax
        jax.config.update("jax_compilation_cache_dir", task.cache[0])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", task.cache[1])
    from ..batch.scheduler import GeometryScheduler, Job
    from ..io.frames import FrameReader, read_ahead_depth
    from ..scoring import results

    scheduler = GeometryScheduler(task.config, batch_size=task.batch_size, canvas_hw=task.canvas_hw,
                              shard=task.shard)
    # every program this run can need compiles before "ready", so the run's wall time is tracking time
    distinct = {item.seq.name: item.seq for item in task.order}.values()
    conn.send(("ready", index, scheduler.warm_up([(s.init_box_xywh, task.sizes[s.name]) for s in distinct])))
    go.wait()
    depth = read_ahead_depth(task.batch_size)
    frames = [0, time.perf_counter()]

    def flush_frames():
        if frames[0]:
            conn.send(("frames", index, frames[0]))
            frames[0], frames[1] = 0, time.perf_counter()

    def on_step(n):
        frames[0] += n
        if time.perf_counter() - frames[1] >= _FRAMES_EVERY_S:
            flush_frames()

    with concurrent.futures.ThreadPoolExecutor(max_workers=task.decode_threads,
                                               thread_name_prefix="decode") as pool:
        def jobs():
            while True:
                with counter.get_lock():
                    k = counter.value
                    if k >= len(task.order):
                        return
                    counter.value = k + 1
                item = task.order[k]
                seq = item.seq
                conn.send(("took", index, k))
                hw = task.sizes[seq.name]
                reader = FrameReader(pool, seq.frame_paths, hw, rgb=True, depth=depth,
                                     accept_damaged=task.accept_damaged)
                yield Job(item.label, reader, hw,
                          seq.init_box_xywh, seq.num_frames, payload=k, params=item.params)

        for res in scheduler.run(jobs(), lookahead=0, on_step=on_step):
            k = res.job.payload
            item = task.order[k]
            flush_frames()
            if res.error:
                conn.send(("failed", index, k, res.error))
            else:
                results.write_result(task.out, item.folder, item.seq, res.boxes_xywh, res.times_s)
                conn.send(("done", index, k, res.job.frames.damaged))
    conn.send(("bye", index, dict(scheduler.stats, programs=scheduler.num_programs,
                                  traces=scheduler.num_traces)))
    conn.close()


# ----------------------------------------------------------------------------- parent side

@dataclasses.dataclass
class _Worker:
    index: int
    cores: frozenset | None
    process: object
    conn: object
    current: list = dataclasses.field(default_factory=list)
    stats: dict | None = None
    crash: str | None = None
    crash_is_users: bool = False      # the crash was a write error or a user error (raised as UserError)
    eof: bool = False

    def label(self) -> str:
        cores = "" if self.cores is None else f" (cores {','.join(str(c) for c in sorted(self.cores))})"
        return f"worker {self.index}{cores}"


def _stop(workers):
    """Terminate the workers still running (SIGTERM, then SIGKILL after a grace period) and reap them."""
    for w in workers:
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + _STOP_GRACE_S
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join(1.0)
        with contextlib.suppress(Exception):
            w.conn.close()


def run_workers(name: str, config, seqs, sizes, canvas_hw, out, *, procs: int, batch_size: int,
                shard: bool = False, decode_threads: int | None = None, progress, record,
                accept_damaged: bool = False) -> dict:
    """Track `seqs` (dataset Sequences) with the jaxstaple tracker `config`, results under
    OUT/<name>/, on min(procs, len(seqs)) pinned worker processes; each writes its result files.
    sizes: {seq name: (h, w)}; canvas_hw: the padded frame size (the same for every worker).
    record(seq, boxes, times, error, written=True) is called in this process as each sequence ends
    (boxes and times None: the files are written; damaged=N frames tracked although damaged, with
    accept_damaged); progress: a progress.SequenceProgress.

    Returns the summed scheduler stats (calls, lane_frames, device_s, wait_s, pack_s) plus warm_up_s
    (from the start until every worker has compiled), run_s (from then until every worker is done),
    procs, cores, decode_threads and `workers` (each worker's own stats, with end_s: when it ran
    dry, seconds after the start of tracking, programs and traces: its compiled programs). Raises
    WorkerError (every worker stopped) when a worker dies or fails outside one sequence;
    KeyboardInterrupt stops every worker too."""
    jobs, on_end = tracker_jobs(name, seqs, record)
    return run_jobs(name, config, jobs, sizes, canvas_hw, out, procs=procs,
                    batch_size=batch_size, shard=shard, decode_threads=decode_threads, progress=progress,
                    on_end=on_end, accept_damaged=accept_damaged)


def tracker_jobs(name: str, seqs, record) -> tuple[list[WorkerJob], object]:
    """(jobs, on_end) of one eval tracker for `run_jobs` / `ray_engine.run_ray_jobs`: a job per sequence,
    longest first (the workers run dry together), writing OUT/<name>/; on_end reports each end to the
    runner's `record(seq, boxes, times, error, written=True, damaged=...)`."""
    order = sorted(seqs, key=lambda s: -s.num_frames)

    def on_end(job: WorkerJob, error, damaged):
        if error is not None:
            record(job.seq, None, None, error, written=True)
        else:
            record(job.seq, None, None, None, written=True, damaged=damaged)
    return [WorkerJob(s, name) for s in order], on_end


def run_jobs(title: str, config, jobs, sizes, canvas_hw, out, *, procs: int, batch_size: int,
             shard: bool = False, decode_threads: int | None = None, progress, on_end,
             accept_damaged: bool = False, process_name: str = "jaxstaple-eval") -> dict:
    """`run_workers` for any WorkerJobs: track each job's sequence with `config`'s static part and the
    job's params (None: config's own), writing OUT/<job.folder>/<seq>.txt, on min(procs, len(jobs))
    pinned worker processes that take the jobs in the given order. Every worker compiles one program
    per geometry (the geometries of all the jobs' sequences) before the clock starts. `title` names the
    run in the compile note; on_end(job, error, damaged) is called here as each job ends (error None:
    its files are written, `damaged` frames tracked although damaged). Returns `run_workers`' stats."""
    jobs = list(jobs)
    n = max(1, min(int(procs), len(jobs)))
    task = _Task(config, jobs, {j.seq.name: tuple(sizes[j.seq.name]) for j in jobs},
                 tuple(canvas_hw), str(out), int(batch_size), bool(shard),
                 int(decode_threads or DEFAULT_DECODE_THREADS), _cache_settings(), bool(accept_damaged))
    ctx = multiprocessing.get_context("spawn")
    counter, go = ctx.Value("i", 0), ctx.Event()      # made before any pinning (their helper process)
    groups = core_groups(n)
    workers: list[_Worker] = []
    t_start = time.perf_counter()
    try:
        for i in range(n):
            reader, writer = ctx.Pipe(duplex=False)
            process = ctx.Process(target=_worker_main, args=(i, groups[i], writer, counter, go, task),
                                  name=f"{process_name}-{i}", daemon=True)
            with _pinned(groups[i]):
                process.start()
            writer.close()
            workers.append(_Worker(i, groups[i], process, reader))
        def on_ready(seconds):
            if seconds > 1.0:
                cores = " | ".join("all" if g is None else ",".join(str(c) for c in sorted(g)) for g in groups)
                progress.note(f"{title}: {n} worker processes (cores {cores}) compiled the batched program "
                              f"(B={batch_size} each, canvas {canvas_hw[1]}x{canvas_hw[0]}) in {seconds:.1f} s")
        compile_s, run_s = _supervise(workers, go, progress, on_end, jobs, t_start, on_ready)
    finally:
        _stop(workers)
    stats: dict = {"calls": 0, "lane_frames": 0, "device_s": 0.0, "wait_s": 0.0, "pack_s": 0.0}
    for w in workers:
        for key in stats:
            stats[key] += (w.stats or {}).get(key, 0)
    stats.update(warm_up_s=float(compile_s), run_s=float(run_s), procs=n,
                 cores=[None if w.cores is None else sorted(w.cores) for w in workers],
                 decode_threads=task.decode_threads, workers=[w.stats for w in workers])
    return stats


def _supervise(workers, go, progress, on_end, jobs, t_start, on_ready) -> tuple[float, float]:
    """Relay the workers' messages until all have exited. Returns (seconds until all were ready,
    seconds from then until the last one was done)."""
    running = list(workers)
    ready, ready_after = 0, 0.0

    def handle(w, msg):
        nonlocal ready, ready_after
        kind = msg[0]
        if kind == "ready":
            ready += 1
            if ready == len(workers):
                ready_after = time.perf_counter() - t_start
                go.set()
                on_ready(ready_after)
                progress.restart()
        elif kind == "took":
            w.current.append(jobs[msg[2]].label)
        elif kind == "frames":
            progress.update(frames=msg[2])
        elif kind in ("done", "failed"):
            job = jobs[msg[2]]
            if job.label in w.current:
                w.current.remove(job.label)
            if kind == "failed":
                on_end(job, msg[3], 0)
            else:
                on_end(job, None, msg[3])
        elif kind == "bye":
            w.stats = dict(msg[2], end_s=time.perf_counter() - t_start - ready_after)
        elif kind == "crash":
            w.crash = msg[2]
            w.crash_is_users = bool(msg[3]) if len(msg) > 3 else False

    def drain(w):
        while not w.eof:
            try:
                if not w.conn.poll():
                    return
                msg = w.conn.recv()
            except (EOFError, OSError):
                w.eof = True
                return
            handle(w, msg)

    while running:
        check_interrupt()             # a SIGTERM whose exception a GC callback swallowed
        waitables = [w.conn for w in running if not w.eof] + [w.process.sentinel for w in running]
        multiprocessing.connection.wait(waitables, timeout=1.0)
        for w in list(running):
            drain(w)
            if w.process.exitcode is None:
                continue
            drain(w)          # everything it sent before exiting is in the pipe (sends are synchronous)
            running.remove(w)
            if w.stats is None or w.process.exitcode != 0:
                if w.crash and w.crash_is_users:
                    raise UserError(w.crash)          # the message --procs 1 gives (exit 2), not a dead worker
                doing = f" while tracking {', '.join(w.current)}" if w.current else ""
                why = f"failed: {w.crash}" if w.crash else f"died with exit code {w.process.exitcode}"
                raise WorkerError(f"{w.label()} {why}{doing}; every worker was stopped, finished sequences "
                                  f"are kept (rerun to resume)")
    return ready_after, time.perf_counter() - t_start - ready_after
