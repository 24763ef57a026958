"""Worker processes (`jaxstaple eval --procs N`, `jaxstaple sweep --procs N`): `ProcsEngine`, one
pinned process per group of CPU cores, each running the lane loop of `tasks` on its own jobs.

On a CPU, XLA's intra-op parallelism is inefficient on the tracker's small ops (two cores give one
sequence little over one core's speed: docs/batch.md), so N processes, each pinned to its own cores
and each tracking its own sequences, beat one process using all of them.

    stats = ProcsEngine().run(jobs, options, on_end, progress)      # the contract of `engines`

- Processes: min(options.procs, jobs) of them, "spawn" start method (no fork of a process that runs
  XLA's threads). The usable cores are split into disjoint groups (`tasks.core_groups`; round-robin
  single cores when the processes outnumber them). The parent pins its own thread to a process's
  group while it starts it (`tasks.pinned`), so the new interpreter carries the affinity from its
  first instruction, before it imports jax, and the process pins itself again first thing
  (`tasks.pin`). Where `os.sched_setaffinity` is missing nothing is pinned.
- Work: every process holds the full list of jobs and takes the next index from a shared counter
  whenever one of its lanes is free (`tasks.track_lanes`, lookahead 0), so the processes run dry
  together. A job's params are the traced argument of the programs, so a process compiles one
  program per geometry whatever the jobs' numbers. Each has its own B lanes, the parent's canvas
  (every process compiles the program a single process would) and its own decode threads
  (options.workers, default `tasks.DEFAULT_DECODE_THREADS`).
- Results: each process writes its result files itself with `results.write_result` (atomic), so a
  rerun skips them and a kill -9 keeps them. It reports over a pipe: ready (compiled), the jobs it
  took, frames tracked (every 0.25 s), done / failed per job, its stats at the end (with the
  programs it compiled and how many times they were traced).
- Compile: a process compiles (or loads from the persistent compilation cache the parent has set
  up, e.g. the `jaxstaple` CLI's) before the clock starts; all start tracking together once all are
  ready, and that time is reported apart (`warm_up_s`).
- Stops: Ctrl-C in the parent, or a process that dies or raises outside one sequence, terminates
  every process (SIGTERM, then SIGKILL after 5 s), keeps what was written and raises
  (KeyboardInterrupt / `WorkerError`, one line). A process's write error (an OSError: disk full, a
  file in the way) or user error is raised as `UserError` with the message one process gives, so the
  CLI exits 2 whatever the number of processes. Processes ignore SIGINT (the parent decides) and
  exit on their own when the parent dies.
"""
from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import multiprocessing.connection
import multiprocessing.process
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

from ..io.errors import UserError, WorkerError, one_line, one_line_warnings
from ..io.interrupts import check as check_interrupt
from . import tasks  # tasks.cache_settings read at call time (a test replaces it)
from .tasks import (
    EngineOptions,
    EngineStats,
    FrameHook,
    Jobs,
    OnEnd,
    RunJob,
    Task,
    WorkerStats,
    compile_lanes,
    core_groups,
    cores_text,
    decode_pool,
    frames_on,
    pin,
    pinned,
    summed_lanes,
    track_lanes,
    worker_stats,
)

if TYPE_CHECKING:
    from multiprocessing.sharedctypes import Synchronized
    from multiprocessing.synchronize import Event

    from ..io.progress import SequenceProgress

__all__ = ["ProcsEngine"]

_FRAMES_EVERY_S = 0.25
_STOP_GRACE_S = 5.0


# ----------------------------------------------------------------------------- process side

def _exit_with_parent() -> None:
    """A daemon thread that ends this process when the parent process goes away (a kill -9 of the
    parent must not leave processes tracking on)."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)
    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _process_main(index: int, cores: frozenset[int] | None, conn: multiprocessing.connection.Connection,
                  counter: Synchronized[int], go: Event, task: Task, items: tuple[RunJob, ...]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # Ctrl-C is the parent's to handle
    one_line_warnings()                                # as the CLI that started it prints them
    pin(cores, every_thread=True)
    _exit_with_parent()
    try:
        _work(index, conn, counter, go, task, items)
    except BaseException as exc:     # anything outside one sequence: the parent stops the run
        # a write error (OSError) or a user error is the user's to fix: the parent raises it as
        # UserError, so it exits 2 as with --procs 1, where the same error comes from this process
        users = isinstance(exc, (OSError, UserError))
        with contextlib.suppress(Exception):
            conn.send(("crash", index, one_line(exc), users))
        sys.exit(1)


def _work(index: int, conn: multiprocessing.connection.Connection, counter: Synchronized[int], go: Event, task: Task,
          items: tuple[RunJob, ...]) -> None:
    from ..scoring import results
    scheduler, seconds = compile_lanes(task)
    # every program this run can need compiles before "ready", so the run's wall time is tracking time
    conn.send(("ready", index, seconds))
    go.wait()
    frames = [0, time.perf_counter()]

    def flush_frames() -> None:
        if frames[0]:
            conn.send(("frames", index, frames[0]))
            frames[0], frames[1] = 0, time.perf_counter()

    def on_step(n: int) -> None:
        frames[0] += n
        if time.perf_counter() - frames[1] >= _FRAMES_EVERY_S:
            flush_frames()

    def feed() -> Iterator[tuple[int, RunJob]]:
        while True:
            with counter.get_lock():
                k = counter.value
                if k >= len(items):
                    return
                counter.value = k + 1
            conn.send(("took", index, k))
            yield k, items[k]

    with decode_pool(task) as pool:
        for k, res in track_lanes(scheduler, task, feed(), frames_on(pool, task), on_step=on_step):
            item = items[k]
            flush_frames()
            if res.error:
                conn.send(("failed", index, k, res.error))
            else:
                results.write_result(task.out, item.folder, item.seq, res.boxes_xywh, res.times_s,
                                     damaged=res.job.frames.damaged)
                conn.send(("done", index, k, res.job.frames.damaged))
    conn.send(("bye", index, worker_stats(scheduler)))
    conn.close()


# ----------------------------------------------------------------------------- parent side

@dataclasses.dataclass
class _Proc:
    """The parent's view of one worker process."""

    index: int
    cores: frozenset[int] | None
    process: multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection      # the process's messages (read end)
    current: list = dataclasses.field(default_factory=list)
    stats: WorkerStats | None = None
    crash: str | None = None
    crash_is_users: bool = False      # the crash was a write error or a user error (raised as UserError)
    eof: bool = False

    def label(self) -> str:
        return f"worker {self.index}{cores_text(self.cores)}"


def _stop(procs: Sequence[_Proc]) -> None:
    """Terminate the processes still running (SIGTERM, then SIGKILL after a grace period) and reap them."""
    for w in procs:
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + _STOP_GRACE_S
    for w in procs:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join(1.0)
        with contextlib.suppress(Exception):
            w.conn.close()


class ProcsEngine:
    """`engines.Engine` on min(options.procs, len(jobs.items)) pinned worker processes that take the
    jobs in the given order and write their result files themselves (see the module docstring).

    Stats (`tasks.EngineStats`): the processes' lanes summed, warm_up_s (from the start until every
    process has compiled), run_s (from then until every process is done), procs, cores, decode_threads
    and `workers` (each process's own `WorkerStats`, with end_s: when it ran dry, seconds after the start
    of tracking). hook: a test's frame wrapper
    (`tasks.Task`), picklable."""

    def __init__(self, hook: FrameHook | None = None) -> None:
        self.hook = hook

    def run(self, jobs: Jobs, options: EngineOptions, on_end: OnEnd, progress: SequenceProgress) -> EngineStats:
        items = tuple(jobs.items)
        n = max(1, min(int(options.procs), len(items)))
        task = Task.of(jobs, options, self.hook, tasks.cache_settings())
        ctx = multiprocessing.get_context("spawn")
        counter, go = ctx.Value("i", 0), ctx.Event()      # made before any pinning (their helper process)
        groups = core_groups(n)
        procs: list[_Proc] = []
        t_start = time.perf_counter()
        try:
            for i in range(n):
                reader, writer = ctx.Pipe(duplex=False)
                process = ctx.Process(target=_process_main, args=(i, groups[i], writer, counter, go, task, items),
                                      name=f"{jobs.process_name}-{i}", daemon=True)
                with pinned(groups[i]):
                    process.start()
                writer.close()
                procs.append(_Proc(i, groups[i], process, reader))

            def on_ready(seconds: float) -> None:
                if seconds > 1.0:
                    cores = " | ".join("all" if g is None else ",".join(str(c) for c in sorted(g)) for g in groups)
                    progress.note(f"{jobs.title}: {n} worker processes (cores {cores}) compiled the batched program "
                                  f"(B={options.batch_size} each, canvas {task.canvas_hw[1]}x{task.canvas_hw[0]}) "
                                  f"in {seconds:.1f} s")
            compile_s, run_s = _supervise(procs, go, progress, on_end, items, t_start, on_ready)
        finally:
            _stop(procs)
        return EngineStats(summed_lanes(w.stats for w in procs), float(compile_s), procs=n, run_s=float(run_s),
                           cores=[None if w.cores is None else sorted(w.cores) for w in procs],
                           decode_threads=task.decode_threads, workers=[w.stats for w in procs])


def _supervise(workers: list[_Proc], go: Event, progress: SequenceProgress, on_end: OnEnd, jobs: tuple[RunJob, ...],
               t_start: float, on_ready: Callable[[float], None]) -> tuple[float, float]:
    """Relay the processes' messages until all have exited. Returns (seconds until all were ready,
    seconds from then until the last one was done)."""
    running = list(workers)
    ready, ready_after = 0, 0.0

    def handle(w: _Proc, msg: tuple[Any, ...]) -> None:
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
            w.stats = dataclasses.replace(msg[2], end_s=time.perf_counter() - t_start - ready_after)
        elif kind == "crash":
            w.crash = msg[2]
            w.crash_is_users = bool(msg[3]) if len(msg) > 3 else False

    def drain(w: _Proc) -> None:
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
        check_interrupt()             # an interrupt whose exception a GC callback swallowed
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
