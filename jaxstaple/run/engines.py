"""The engine interface, the in-process engine, and the choice between engines.

    engine = engine_for(options, len(jobs.items), pool)
    stats = engine.run(jobs, options, on_end, progress)

Contract of `Engine.run(jobs, options, on_end, progress) -> stats`, implemented by `LocalEngine`
(here: this process), `procs.ProcsEngine` (pinned worker processes) and `ray_engine.RayEngine` (the
actors of a Ray cluster), and by `baselines.OpenCVEngine` for OpenCV's trackers:

- jobs: a `tasks.Jobs` (the RunJobs in the order they are handed out, the config, sizes, canvas,
  OUT); options: the run's `RunOptions` (B, shard, decode threads, procs, address, damaged frames).
- Every job's result is written to OUT/<job.folder>/<seq>.txt (and times/) by
  `results.write_result`, atomically, before `on_end(job, None, damaged)` is called in this process
  (damaged: frames tracked although damaged); a job that fails calls `on_end(job, message, 0)`.
  Whoever writes (this process, a worker process, the Ray driver) the bytes are the same.
- progress (a `progress.SequenceProgress`): restarted once every program is compiled (the clock of
  the run is tracking time), fed the frames tracked, given the engine's notes.
- Returns a `tasks.EngineStats`: the lanes' `LaneStats` (summed over the workers) and warm_up_s (the
  compilation), plus each engine's own fields (see its docstring).
- Errors: a bad sequence fails alone (on_end); a process or actor that dies or raises outside one
  sequence raises `io.errors.WorkerError` (every process stopped, finished results kept); a write
  error or user error raises `UserError`, whatever the engine; KeyboardInterrupt stops everything.
- Fault injection for tests: an engine's `hook` (`tasks.Task`), given to its constructor.
"""
from __future__ import annotations

import concurrent.futures
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Protocol, cast

import numpy as np

from ..io.interrupts import check as check_interrupt
from ..scoring import results
from .tasks import (
    EngineOptions,
    EngineStats,
    FrameHook,
    Jobs,
    OnEnd,
    RunJob,
    Task,
    compile_lanes,
    frames_on,
    track_lanes,
    worker_stats,
)

if TYPE_CHECKING:
    from ..io.progress import SequenceProgress
    from .options import RunOptions

__all__ = ["Engine", "LocalEngine", "engine_for"]


class Engine(Protocol):
    def run(self, jobs: Jobs, options: EngineOptions, on_end: OnEnd, progress: SequenceProgress) -> EngineStats:
        """Track `jobs` under `options`, writing each result and calling on_end as it ends (above)."""


class LocalEngine:
    """The jobs in this process: one lane scheduler (one program per geometry) fed in job order,
    frames decoded ahead on the caller's `pool` (or opened by `frames(job)`, e.g. a sweep's shared
    decoders), results written here. Stats: the scheduler's lanes, warm-up, programs and traces."""

    def __init__(self, pool: concurrent.futures.Executor,
                 frames: Callable[[RunJob], Iterator[np.ndarray]] | None = None, hook: FrameHook | None = None) -> None:
        self.pool, self.frames, self.hook = pool, frames, hook

    def run(self, jobs: Jobs, options: EngineOptions, on_end: OnEnd, progress: SequenceProgress) -> EngineStats:
        task = Task.of(jobs, options, self.hook)
        scheduler, seconds = compile_lanes(task)
        # every program is compiled before the clock of the progress bar starts
        progress.restart()
        if seconds > 1.0:
            progress.note(jobs.local_note.format(title=jobs.title, programs=scheduler.num_programs,
                                                 batch_size=task.batch_size, width=task.canvas_hw[1],
                                                 height=task.canvas_hw[0], seconds=seconds))

        def on_step(n: int) -> None:
            check_interrupt()             # an interrupt whose exception a GC callback swallowed
            progress.update(frames=n)

        open_frames = self.frames or frames_on(self.pool, task)
        for k, res in track_lanes(scheduler, task, enumerate(jobs.items), open_frames, on_step=on_step,
                                  lookahead=1):
            job = jobs.items[k]
            if res.error:
                on_end(job, res.error, 0)
            else:
                results.write_result(jobs.out, job.folder, job.seq, res.boxes_xywh, res.times_s,
                                     damaged=res.job.frames.damaged)
                on_end(job, None, res.job.frames.damaged)
        mine = worker_stats(scheduler)
        return EngineStats(mine.lanes, mine.lanes.warm_up_s, mine.programs, mine.traces)


def engine_for(options: RunOptions, num_jobs: int, pool: concurrent.futures.Executor,
               frames: Callable[[RunJob], Iterator[np.ndarray]] | None = None) -> Engine:
    """The engine `options` select for `num_jobs` jobs: Ray with engine 'ray'; worker processes when
    min(procs, num_jobs) > 1; else this process (on `pool`, frames opened by `frames`: LocalEngine)."""
    if options.engine == "ray":
        from . import ray_engine
        return ray_engine.RayEngine()
    if min(cast(int, options.procs), num_jobs) > 1:     # procs: parsed to an int when RunOptions is made
        from . import procs
        return procs.ProcsEngine()
    return LocalEngine(pool, frames)
