"""`--engine ray [--address ADDR]` (eval and sweep): `RayEngine`, the lane loop of `tasks` on the
actors of a Ray cluster.

    stats = RayEngine().run(jobs, options, on_end, progress)     # the contract of `engines`

The contract is `engines.Engine`'s, as `procs.ProcsEngine` implements it (same `on_end` calls,
same result files, the same stats keys plus Ray's own); only the machinery differs. Ray is an
optional extra (`pip install 'jaxstaple[ray]'`); this module imports it only inside `RayEngine.run`.

- Cluster: `options.address` (e.g. "head:6379", or "auto" / the RAY_ADDRESS variable) connects this process
  (the driver) to a running cluster; None starts a local one on this machine's cores (its start-up
  is measured: `ray_init_s`). When Ray is already initialised in this process it is used as it is
  and left running; a cluster this call started is shut down at the end.
- Workers: one Ray actor per worker, each asking for 1 CPU (1 GPU where the cluster has GPUs; with
  shard=True, a node's GPUs). options.procs > 1 actors, default as many as the cluster can run at
  once, never more than the jobs. Each actor builds the lane scheduler once (`tasks.compile_lanes`: B lanes,
  the driver's canvas, so every actor compiles the program a single process would; the persistent
  compilation cache of the driver is handed over) and keeps its compiled programs warm for the whole
  run. CPU actors on one node are pinned to disjoint core groups (`tasks.pin`, as `procs` pins its
  processes: measured there, pinned processes beat XLA's intra-op threads on these small ops). Every
  actor compiles before the clock starts; all start together once all are ready (`warm_up_s`, which
  includes Ray's start-up; an actor that the cluster cannot place yet joins when it is placed).
- Work: the jobs, in order (eval: longest first), handed out one at a time by the driver when an
  actor's scheduler has a free lane (`tasks.track_lanes`: the actor asks, the driver answers), so the
  actors run dry together, as `--procs` workers do. Frames are read and decoded on the worker
  (`frames.FrameReader`, its own decode threads): the dataset must be at the same path on every node.
- Results: the actor returns the boxes and per-frame times of each sequence; the driver writes them
  with `results.write_result` (atomic), so OUT may exist only on the driver, a rerun skips what was
  written (resume) and the files are those a local run writes.
- Lost workers: an actor that dies (process killed, node lost) has the sequences it was tracking
  handed out again, first, and is replaced by a new actor (at most as many replacements as actors
  at the start). A sequence whose worker was lost `MAX_TRIES` times fails alone (its
  message says so); when no worker is left and none may be started, `WorkerError` (finished
  results kept). An exception in an actor outside one sequence stops the run (`WorkerError`, one line).
- Stops: Ctrl-C (KeyboardInterrupt) or any error in the driver kills every actor, keeps what was
  written and re-raises. A driver killed outright takes its actors with it (Ray ends the actors of a
  driver that is gone); a rerun resumes.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import queue
import threading
import time
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, cast

from ..io.errors import WorkerError, one_line
from ..scoring import results
from .tasks import (
    EngineOptions,
    EngineStats,
    FrameHook,
    Jobs,
    OnEnd,
    RunJob,
    Task,
    WorkerStats,
    cache_settings,
    compile_lanes,
    core_groups,
    cores_text,
    decode_pool,
    frames_on,
    pin,
    summed_lanes,
    track_lanes,
    usable_cores,
    worker_stats,
)

if TYPE_CHECKING:
    from ..io.progress import SequenceProgress

__all__ = ["RayEngine", "MAX_TRIES", "ray_available", "RAY_MISSING"]

MAX_TRIES = 3                  # a sequence is tried on at most this many workers that were lost under it
_POLL_S = 0.25                 # an actor's poll returns after this long without news (frames progress)
_LATE_WORKER_S = 5.0           # start without actors the cluster has not placed this long after the others
_ACTOR_CONCURRENCY = 4         # run + poll + give + where/prepare

RAY_MISSING = "engine 'ray' needs the ray extra: pip install 'jaxstaple[ray]'"

def ray_available() -> bool:
    """Whether `import ray` works here."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


# ----------------------------------------------------------------------------- worker side (a Ray actor)

class _Actor:
    """One Ray actor (threaded: `run` tracks while `poll` and `give` answer the driver).

    where() -> (node id, usable cores, pid, host); prepare(cores) pins, builds the lane scheduler and
    compiles (`tasks.compile_lanes`; returns the seconds); run() tracks the jobs that give() hands it,
    one per request, until give(None) (`tasks.track_lanes`), and returns the scheduler's stats (it may
    be called again for more work); poll(timeout) -> (frames tracked since the last poll, events),
    where events are ("want",), ("done", k, boxes, times, damaged) and ("failed", k, message), k the
    index of the job given as give((k, RunJob))."""

    def __init__(self, index: int, task: Task) -> None:
        self.index, self.task = index, task
        self._cond = threading.Condition()
        self._events: list[tuple[Any, ...]] = []
        self._frames = 0
        self._feed: queue.Queue[tuple[int, RunJob] | None] = queue.Queue()
        self._scheduler: Any = None     # the GeometryScheduler, built by prepare() before any run()

    def where(self) -> tuple[str, list[int], int, str]:
        import socket

        import ray
        return ray.get_runtime_context().get_node_id(), usable_cores(), os.getpid(), socket.gethostname()

    def prepare(self, cores: Iterable[int] | None) -> float:
        pin(cores, every_thread=True)          # before jax makes its thread pools (they follow the affinity)
        self._scheduler, seconds = compile_lanes(self.task)
        return float(seconds)

    def _emit(self, event: tuple[Any, ...]) -> None:
        with self._cond:
            self._events.append(event)
            self._cond.notify_all()

    def _on_step(self, n: int) -> None:
        with self._cond:
            self._frames += n

    def _given(self) -> Iterator[tuple[int, RunJob]]:
        while True:
            self._emit(("want",))
            item = self._feed.get()
            if item is None:
                return
            yield item

    def run(self) -> WorkerStats:
        task = self.task
        with decode_pool(task) as pool:
            for k, res in track_lanes(self._scheduler, task, self._given(), frames_on(pool, task),
                                      on_step=self._on_step):
                if res.error:
                    self._emit(("failed", k, res.error))
                else:
                    self._emit(("done", k, res.boxes_xywh, res.times_s, int(res.job.frames.damaged)))
        return worker_stats(self._scheduler)

    def give(self, item: tuple[int, RunJob] | None) -> None:
        self._feed.put(item)

    def poll(self, timeout: float) -> tuple[int, list[tuple[Any, ...]]]:
        with self._cond:
            if not self._events:
                self._cond.wait(timeout)
            events, self._events = self._events, []
            frames, self._frames = self._frames, 0
        return frames, events


# ----------------------------------------------------------------------------- driver side

@dataclasses.dataclass
class _Slot:
    index: int
    actor: Any                    # a Ray actor handle of _Actor (its methods are called as actor.<name>.remote)
    initial: bool
    phase: str = "where"          # where -> placed -> prepare -> ready -> run <-> idle; or lost
    node: str | None = None
    host: str | None = None
    node_cores: list | None = None
    cores: frozenset | None = None
    current: list = dataclasses.field(default_factory=list)
    stats: WorkerStats | None = None
    compile_s: float = 0.0
    placed_at: float | None = None
    ready_at: float | None = None

    @property
    def alive(self) -> bool:
        return self.phase != "lost"

    def label(self) -> str:
        where = f" on {self.host}" if self.host else ""
        return f"Ray worker {self.index}{where}{cores_text(self.cores)}"


def _actor_options(ray: Any, shard: bool) -> tuple[dict, int]:     # ray: the module (no annotations)
    """(resources asked by one actor, how many such actors the cluster can run at once)."""
    total = ray.cluster_resources()
    gpus, cpus = int(total.get("GPU", 0)), max(1, int(total.get("CPU", 1)))
    if gpus:
        per = 1
        if shard:
            per = max(int(n.get("Resources", {}).get("GPU", 0)) for n in ray.nodes() if n.get("Alive")) or 1
        return {"num_cpus": 1, "num_gpus": per}, max(1, gpus // per)
    return {"num_cpus": 1}, cpus


def _lost_error(exc: BaseException, ray: Any) -> bool:
    """Whether `exc` (from ray.get) means the actor is gone, as opposed to an exception it raised."""
    ex = ray.exceptions
    if isinstance(exc, ex.RayTaskError):
        return False
    kinds = tuple(k for k in (getattr(ex, n, None) for n in ("RayActorError", "WorkerCrashedError", "NodeDiedError",
                                                              "ObjectLostError", "LocalRayletDiedError"))
                  if k is not None)
    return isinstance(exc, kinds)


def _task_message(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)
    return one_line(cause if isinstance(cause, BaseException) else exc)


class RayEngine:
    """`engines.Engine` on the actors of a Ray cluster (see the module docstring): the jobs, in the
    given order (a lost actor's jobs go back to the front of the queue, in that order), handed to
    the actors one at a time; each result written here as it arrives.

    options.address: the cluster (None: a local one, started and shut down here, unless Ray is
    already initialised or RAY_ADDRESS names one); options.procs > 1: that many actors (default: as
    many as the cluster runs at once; at most len(jobs.items)). hook: a test's frame wrapper
    (`tasks.Task`), applied on the actors.

    Stats (`tasks.EngineStats`): the actors' lanes summed, warm_up_s (from the call until every actor
    has compiled: Ray's start-up included), ray_init_s (of that, the connection or the local cluster's
    start), run_s (from then until the last job ended), ray_shutdown_s (stopping the local cluster this
    call started; 0 otherwise), engine 'ray', procs (actors at the start), nodes, cores, decode_threads,
    lost (actors lost), restarts (actors started to replace them), retried ({job label: times handed out
    again}) and `workers` (each actor's `WorkerStats`: its scheduler's, programs and traces, end_s: when
    it ran dry, from the start of tracking, placed_s: when its actor was up, from the call, and
    compile_s: its compilation or cache load).
    Raises WorkerError when an actor raises outside one job or no actor is left; KeyboardInterrupt
    (or any driver error) kills every actor too; finished result files are kept."""

    def __init__(self, hook: FrameHook | None = None) -> None:
        self.hook = hook

    def run(self, jobs: Jobs, options: EngineOptions, on_end: OnEnd, progress: SequenceProgress) -> EngineStats:
        import ray

        t_call = time.perf_counter()
        own = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = dict(log_to_driver=False, logging_level=logging.WARNING)
            if options.address is None and not os.environ.get("RAY_ADDRESS"):
                kwargs.update(num_cpus=len(usable_cores()), include_dashboard=False)
            ray.init(address=options.address, **kwargs)
            own = True
        clock = (t_call, time.perf_counter() - t_call)
        try:
            task = Task.of(jobs, options, self.hook, cache_settings())
            driver = _Driver(ray, jobs, task, options, on_end, progress, clock)
            driver.run()
            stats = driver.stats(time.perf_counter())
        finally:
            t_stop = time.perf_counter()
            if own:
                ray.shutdown()
        stats.ray_shutdown_s = time.perf_counter() - t_stop if own else 0.0
        return stats


class _Driver:
    """The driver's side of one run: the actors' slots, the queue of sequences and the Ray calls in
    flight. `run()` drives it to the end; `stats(t_end)` sums it up.

    Each call on an actor is kept in `pending` ({ObjectRef: (slot, kind)}, kind one of where, prepare,
    run, poll); its answer goes to the `_on_<kind>` method of that name. A slot's phase follows
    where -> placed -> prepare -> ready -> run <-> idle, or ends in lost."""

    def __init__(self, ray: Any, jobs: Jobs, task: Task, options: EngineOptions, on_end: OnEnd,
                 progress: SequenceProgress, clock: tuple[float, float]) -> None:
        self.ray, self.name, self.task, self.out = ray, jobs.title, task, jobs.out
        self.progress, self.on_end = progress, on_end
        self.t_call, self.ray_init_s = clock             # when the run was called, the seconds Ray took to start
        self.batch_size, self.canvas_hw = options.batch_size, task.canvas_hw      # the ready note prints them
        self.options, capacity = _actor_options(ray, options.shard)
        procs = cast(int, options.procs)      # parsed to an int when RunOptions is made
        asked = procs if procs > 1 else None
        self.n = max(1, min(asked or capacity, len(jobs.items)))
        if asked and asked > capacity:
            progress.note(f"{self.name}: {asked} Ray workers asked for, the cluster runs {capacity} at once; "
                          f"the others start as resources free up")
        self.pin = "num_gpus" not in self.options
        self.Actor = ray.remote(max_concurrency=_ACTOR_CONCURRENCY, max_restarts=0, max_task_retries=0)(_Actor)
        self.jobs = list(jobs.items)              # slots' `current` and the queue hold indices into it
        self.todo: deque = deque(range(len(self.jobs)))
        self.tries: dict = {}
        self.retried: dict = {}
        self.slots: list[_Slot] = []
        self.pending: dict = {}                   # ObjectRef -> (slot, kind)
        self.go_at: float | None = None
        self.lost = self.restarts = 0
        self.first_where: float | None = None
        self.placed_initial = False

    # ------------------------------------------------------------------ the loop

    def run(self) -> None:
        """Start `n` actors and answer their calls until every sequence is written or failed. Raises
        WorkerError (no actor left, or an actor raised outside one sequence); kills every actor on the
        way out, also on KeyboardInterrupt."""
        try:
            for _ in range(self.n):
                self.start_actor()
            while True:
                if self.go_at is None:
                    self.place_initial()
                    self.maybe_go()
                if self.finished():
                    break
                if not self.pending:
                    raise WorkerError(f"{self.name}: no Ray worker is left; finished sequences are kept "
                                      f"(rerun to resume)")
                self.collect()
        finally:
            self.kill_all()

    def collect(self) -> None:
        """Wait up to 1 s for one answer in `pending` and handle it: a lost actor goes to `on_lost`,
        an exception the actor raised ends the run (WorkerError, one line)."""
        done, _ = self.ray.wait(list(self.pending), num_returns=1, timeout=1.0)
        for ref in done:
            if ref not in self.pending:
                continue
            slot, kind = self.pending.pop(ref)
            try:
                value = self.ray.get(ref)
            except Exception as exc:  # noqa: BLE001 (sorted below)
                if _lost_error(exc, self.ray):
                    self.on_lost(slot, exc)
                    continue
                doing = f" while tracking {self.labels(slot)}" if slot.current else ""
                raise WorkerError(f"{slot.label()} failed: {_task_message(exc)}{doing}; every worker was "
                                  f"stopped, finished sequences are kept (rerun to resume)") from None
            getattr(self, f"_on_{kind}")(slot, value)

    def finished(self) -> bool:
        """Whether tracking started, nothing is queued or being tracked, and no session still runs."""
        return (self.go_at is not None and not self.todo and not any(s.current for s in self.slots)
                and not any(s.phase == "run" for s in self.slots))

    def kill_all(self) -> None:
        """Kill every actor not already lost (one that is gone already is ignored)."""
        for s in self.slots:
            if s.alive:
                try:
                    self.ray.kill(s.actor, no_restart=True)
                except Exception:  # noqa: BLE001 (already gone)
                    pass

    # ------------------------------------------------------------------ calls on the actors

    def start_actor(self) -> _Slot:
        """A new actor and its slot, asked where it runs. Actors started before the go are waited for
        (the barrier: initial=True); later ones join when ready."""
        slot = _Slot(len(self.slots), self.Actor.options(**self.options).remote(len(self.slots), self.task),
                     initial=self.go_at is None)
        self.slots.append(slot)
        self.pending[slot.actor.where.remote()] = (slot, "where")
        return slot

    def prepare(self, slot: _Slot, cores: frozenset[int] | None) -> None:
        """Ask `slot`'s actor to pin itself to `cores` (None: no pinning) and compile."""
        slot.cores, slot.phase = cores, "prepare"
        self.pending[slot.actor.prepare.remote(None if cores is None else sorted(cores))] = (slot, "prepare")

    def poll(self, slot: _Slot) -> None:
        self.pending[slot.actor.poll.remote(_POLL_S)] = (slot, "poll")

    def start_session(self, slot: _Slot) -> None:
        slot.phase = "run"
        self.pending[slot.actor.run.remote()] = (slot, "run")

    def hand_out(self, slot: _Slot) -> None:
        """Answer a worker's request for a sequence: the next job, or None (this session ends)."""
        k = self.todo.popleft() if self.todo else None
        if k is not None:
            slot.current.append(k)
        slot.actor.give.remote(None if k is None else (k, self.jobs[k]))

    def labels(self, slot: _Slot) -> str:
        """The labels of the jobs `slot` is tracking, comma-separated (eval's: the sequence names)."""
        return ", ".join(self.jobs[k].label for k in slot.current)

    def wake_idle(self) -> None:
        """Start a session on every idle actor while sequences are queued."""
        for s in self.slots:
            if self.todo and s.phase == "idle":
                self.start_session(s)

    # ------------------------------------------------------------------ placement and the start

    def place(self, group: Sequence[_Slot]) -> None:
        """Pin the placed actors of `group` to disjoint groups of their node's free cores, and compile."""
        by_node: dict = {}
        for s in group:
            by_node.setdefault(s.node, []).append(s)
        for node, members in by_node.items():
            cores = None
            if self.pin and members[0].node_cores:
                taken: set[int] = set()
                for s in self.slots:
                    if s.alive and s.node == node and s.cores and s not in members:
                        taken |= s.cores
                cores = [c for c in members[0].node_cores if c not in taken]
            parts = core_groups(len(members), cores) if cores else [None] * len(members)
            for s, part in zip(members, parts):
                self.prepare(s, part)

    def place_initial(self) -> None:
        """The first actors are pinned together, once all are placed (or the late ones given up on)."""
        if self.placed_initial:
            return
        initial = [s for s in self.slots if s.initial and s.alive]
        unplaced = [s for s in initial if s.phase == "where"]
        late = self.first_where is not None and time.perf_counter() - self.first_where > _LATE_WORKER_S
        if unplaced and not late:
            return
        placed = [s for s in initial if s.phase == "placed"]
        if placed:
            self.placed_initial = True
            self.place(placed)

    def maybe_go(self) -> None:
        """Start tracking (go_at, the progress clock, a session on every ready actor) once every
        initial actor has compiled; one the cluster has not placed holds the others back at most
        _LATE_WORKER_S after the last became ready."""
        if self.go_at is not None:
            return
        barrier = [s for s in self.slots if s.initial and s.alive]
        ready = [s for s in barrier if s.phase == "ready"]
        if not ready or any(s.phase in ("placed", "prepare") for s in barrier):
            return
        # a ready slot has its ready_at
        if (any(s.phase == "where" for s in barrier)
                and time.perf_counter() - max(cast(float, s.ready_at) for s in ready) < _LATE_WORKER_S):
            return      # an actor the cluster has not placed yet (no free CPU / GPU) holds the others back briefly
        self.go_at = time.perf_counter()
        self._note_ready(ready)
        self.progress.restart()
        for s in ready:
            self.start_session(s)

    def _note_ready(self, ready: Sequence[_Slot]) -> None:
        """The one-line note of how long the actors took to be ready (only when it was over 1 s)."""
        compile_s = max(s.compile_s for s in ready)
        nodes = len({s.node for s in ready})
        wait = cast(float, self.go_at) - self.t_call       # called at the go
        if wait > 1.0:
            self.progress.note(f"{self.name}: {len(ready)} Ray workers on {nodes} node(s) ready in {wait:.1f} s "
                               f"(Ray {self.ray_init_s:.1f} s; compiled the batched program, B={self.batch_size} "
                               f"each, canvas {self.canvas_hw[1]}x{self.canvas_hw[0]}, in {compile_s:.1f} s)")

    # ------------------------------------------------------------------ a lost actor

    def on_lost(self, slot: _Slot, exc: BaseException) -> None:
        """`slot`'s actor is gone: drop its calls, kill it, queue its sequences again (longest first,
        before the rest; one lost MAX_TRIES times fails alone) and start a replacement while work is
        queued (at most n in a run). Raises WorkerError when work is left and no actor is."""
        if not slot.alive:
            return
        was = slot.phase
        slot.phase = "lost"
        self.lost += 1
        for ref in [r for r, (s, _) in self.pending.items() if s is slot]:
            del self.pending[ref]
        try:
            self.ray.kill(slot.actor, no_restart=True)
        except Exception:      # noqa: BLE001 (already gone)
            pass
        again = self._requeue(slot, exc)
        doing = f" while tracking {self.labels(slot)}" if slot.current else f" ({was})"
        slot.current = []
        for k in sorted(again, reverse=True):
            self.todo.appendleft(k)              # the first of them (eval: the longest) first, before the rest
        self.progress.note(f"warning: {self.name}: {slot.label()} was lost{doing}: {one_line(exc)}"
                           + (f"; {', '.join(self.jobs[k].label for k in again)} handed out again" if again else ""))
        work_left = bool(self.todo) or any(s.alive and s.current for s in self.slots)
        if self.todo and self.restarts < self.n:
            self.restarts += 1
            self.start_actor()
        if work_left and not any(s.alive for s in self.slots):
            raise WorkerError(f"{self.name}: every Ray worker was lost ({self.lost} lost, {self.restarts} replaced)"
                              f"{doing}; finished sequences are kept (rerun to resume)")
        self.wake_idle()

    def _requeue(self, slot: _Slot, exc: BaseException) -> list[int]:
        """The jobs (indices) `slot` was tracking that may be tried again (counted in `retried`); the
        others, lost MAX_TRIES times, are recorded as failed."""
        again = []
        for k in slot.current:
            self.tries[k] = self.tries.get(k, 1) + 1
            if self.tries[k] > MAX_TRIES:
                self.on_end(self.jobs[k], f"its Ray worker was lost {MAX_TRIES} times while tracking it "
                                          f"(last: {one_line(exc)})", 0)
            else:
                label = self.jobs[k].label
                self.retried[label] = self.retried.get(label, 0) + 1
                again.append(k)
        return again

    # ------------------------------------------------------------------ the actors' answers

    def _on_where(self, slot: _Slot, value: tuple[str, list[int], int, str]) -> None:
        """value: (node id, usable cores, pid, host). Initial actors are placed together by
        `place_initial`; any other is placed (pinned and compiled) at once."""
        slot.node, slot.node_cores, _, slot.host = value[0], list(value[1]), value[2], value[3]
        slot.phase, slot.placed_at = "placed", time.perf_counter()
        if self.first_where is None:
            self.first_where = time.perf_counter()
        if self.placed_initial or not slot.initial:
            self.place([slot])

    def _on_prepare(self, slot: _Slot, value: float) -> None:
        """value: the compile seconds. The actor is ready; after the go it starts a session at once
        (or idles when nothing is queued)."""
        slot.phase, slot.compile_s, slot.ready_at = "ready", float(value), time.perf_counter()
        self.poll(slot)
        if self.go_at is not None:
            if self.todo:
                self.start_session(slot)
            else:
                slot.phase = "idle"

    def _on_run(self, slot: _Slot, value: WorkerStats) -> None:
        """value: the session's `WorkerStats`; kept with end_s, placed_s and compile_s."""
        slot.stats = dataclasses.replace(value, end_s=time.perf_counter() - (self.go_at or self.t_call),
                                         placed_s=cast(float, slot.placed_at) - self.t_call,   # it ran: it was placed
                                         compile_s=slot.compile_s)
        slot.phase = "idle"
        self.wake_idle()

    def _on_poll(self, slot: _Slot, value: tuple[int, list[tuple[Any, ...]]]) -> None:
        """value: (frames, events). Frames go to the progress bar; "want" is answered with a sequence,
        "done" is written (results.write_result) and recorded, "failed" recorded; then poll again."""
        frames, events = value
        if frames:
            self.progress.update(frames=int(frames))
        for event in events:
            if event[0] == "want":
                self.hand_out(slot)
                continue
            k = event[1]
            job = self.jobs[k]
            if k in slot.current:
                slot.current.remove(k)
            if event[0] == "failed":
                self.on_end(job, event[2], 0)
            else:
                results.write_result(self.out, job.folder, job.seq, event[2], event[3], damaged=event[4])
                self.on_end(job, None, event[4])
        self.poll(slot)

    # ------------------------------------------------------------------ the summary

    def stats(self, t_end: float) -> EngineStats:
        """`RayEngine.run`'s stats (less ray_shutdown_s), the run having ended at `t_end` (perf_counter)."""
        started = [s for s in self.slots if s.initial]
        go_at = self.go_at or t_end
        return EngineStats(summed_lanes(s.stats for s in self.slots), float(go_at - self.t_call), procs=len(started),
                           run_s=float(t_end - go_at), cores=[None if s.cores is None else sorted(s.cores) for s in started],
                           decode_threads=self.task.decode_threads,
                           workers=[s.stats for s in self.slots if s.stats is not None], engine="ray",
                           ray_init_s=float(self.ray_init_s), nodes=len({s.node for s in self.slots if s.node is not None}),
                           lost=self.lost, restarts=self.restarts, retried=self.retried)
