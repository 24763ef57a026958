"""The host-side lane scheduler: it feeds B lanes of the jitted `advance` program (`batch.program`).

    scheduler = LaneScheduler(config, batch_size=8, canvas_hw=(720, 1280))
    for result in scheduler.run(jobs):          # jobs: an iterable of `Job`, pulled as lanes free up
        result.job, result.boxes_xywh, result.times_s, result.error

The state is one `TrackerState` whose every leaf has a leading axis B; each call of the jitted
`advance` moves every lane on by one frame (lanes flagged `reset` start a new sequence on it).

When a sequence ends, its lane takes the next job on the very next call, so lanes do not wait for
the longest sequence of a group (with crop_hw="auto" the lanes carry crops of their frames around
what the step can read instead of whole frames: `feeds.CropFeed`, docs/batch.md). Frames of every size are
padded (bottom/right, zeros) into one
canvas of static size `canvas_hw` (the largest frame of the run) and each lane's real `frame_hw`
goes to `tracker.init`, which clamps and replicates borders at that traced size: the padding never
reaches a patch. So there is exactly one compiled program per geometry (one for the whole benchmark
with geometry="fixed"; one per aspect bucket with the default "bucketed", `GeometryScheduler`), whatever
the sequences' lengths, frame sizes and boxes; its static arguments are (config.static(), geometry,
canvas_hw, batch_size, sharding). A lane's boxes equal those of tracking its sequence alone with the
same config and geometry, up to float32 rounding (tests/batch/test_scheduler.py).

Per-lane numbers. The config's numbers (`TrackerParams`: learning rates, lambdas, ...) are a traced
argument of the program with a leading axis B, one row per lane. A `Job` may bring its own
(`Job.params`); a lane takes them when it starts the job. So configs that differ only in numbers share
one program, and one run can track a grid of settings x sequences as lanes (`jaxstaple.run.sweep`).

Sharding (`shard=True`) splits the lanes over all local devices (`batch.program`).

Timing: `LaneResult.times_s[t]` is the wall time of the call that produced frame t (from handing
the padded batch to the device to the boxes being back on the host) divided by the number of lanes
active in that call; frame 0 gets its share of the call that ran its init. Time spent waiting for
frames (decoding) is not in it; it is in `LaneScheduler.stats`. docs/batch.md has the details.
"""
from __future__ import annotations

import collections
import dataclasses
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, NamedTuple, cast

import jax
import numpy as np

from ..core import tracker as _tracker
from ..core.config import StapleConfig, TrackerParams, check_params
from ..core.geometry import Geometry, fixed_geometry, geometry_for
from ..io.errors import message
from ..io.validation import check_box
from .feeds import frame_feed
from .program import Config, default_key
from .stats import LaneStats

__all__ = ["Job", "LaneResult", "LaneScheduler", "GeometryScheduler", "track_batch", "tail_widths", "crop_class"]


def tail_widths(batch_size: int, num_devices: int = 1) -> tuple[int, ...]:
    """The smaller lane counts a run of `batch_size` lanes shrinks to in its tail ("auto"): B / 2, B / 4,
    ... down to 1 (multiples of num_devices only, for a sharded run), for B >= 4. B = 16 -> (8, 4, 2, 1);
    B = 2 -> () (one idle lane is not worth a compile). Halving keeps every call at least half busy
    until the last lane; each width is one more compile (once per process)."""
    if batch_size < 4:
        return ()
    widths, w = [], int(batch_size) // 2
    while w >= 1:
        if w % num_devices == 0:
            widths.append(w)
        w //= 2
    return tuple(widths)


@dataclasses.dataclass
class Job:
    """One sequence to track.

    name: label used in messages; frames: an iterator over the T frames, uint8[h, w, 3] RGB, frame 0
    first (it may raise: the job then fails with that message and its lane moves on); frame_hw: (h, w)
    of every frame, at most the canvas; init_box_xywh: (x, y, w, h) 0-based box of frame 0;
    num_frames: T; key: raw PRNG key u32[2] (default: `default_key()`, as `api.Tracker.init` uses);
    payload: anything the caller wants back with the result (e.g. the dataset's Sequence);
    params: the TrackerParams this job is tracked with (host values, `StapleConfig.params()`; default
    the scheduler config's own numbers).
    """

    name: str
    frames: Iterator[np.ndarray]
    frame_hw: tuple[int, int]
    init_box_xywh: Any
    num_frames: int
    key: Any = None
    payload: Any = None
    params: TrackerParams | None = None


class LaneResult(NamedTuple):
    """A finished (or failed) job. boxes_xywh: f32[T, 4] (row 0 = the initial box) and times_s: f64[T],
    both None when `error` (a one-line message) is set."""

    job: Job
    boxes_xywh: np.ndarray | None
    times_s: np.ndarray | None
    error: str | None = None



# ----------------------------------------------------------------------------- host-side scheduler

@dataclasses.dataclass
class _Lane:
    job: Job
    t: int                    # index of the frame this lane handles in the current call
    boxes: np.ndarray         # f32[T, 4]
    times: np.ndarray         # f64[T]


class LaneScheduler:
    """B lanes over one jitted `advance` program; `run(jobs)` yields a `LaneResult` per job as it ends.

    config: a StapleConfig with geometry="fixed" (one set of shapes for every sequence), or any config with
    geometry= given; its numbers are the default `Job.params` (a StaticConfig has none: every job must
    bring its own); batch_size: B; canvas_hw: (H, W) static canvas, at least every job's frame_hw;
    geometry: default `fixed_geometry(config)`; shard: split B over all local devices;
    crop_hw: None or "full" (default): every lane carries its whole frame padded into the canvas;
    "auto" or (h, w): lanes carry crops of their frames around what the step reads (`feeds.CropFeed`,
    docs/batch.md; "auto" sizes them from the first jobs' boxes), same boxes; `feed` is the one that packs;
    tail: "auto" (`tail_widths`), a tuple of smaller lane counts, or () / None: when no job is left to
    start and the busy lanes fit a smaller count, they move (state, numbers and crop regions, gathered
    on the device) to that many lanes' program, so the tail of a run does not pay for idle lanes. The
    current count is `width` (B again when a run starts; a run given a list of fewer jobs than B starts on
    the smallest tail width that holds them). Each width compiles once (in its first tail,
    timed as warm-up; `warm_up(tail=True)` compiles them up front).
    `stats`: the `LaneStats` this scheduler accumulates over its runs.
    """

    def __init__(self, config: Config, *, batch_size: int = 8, canvas_hw, geometry: Geometry | None = None,
                 shard: bool = False, crop_hw=None, tail="auto"):
        if config.geometry != "fixed" and geometry is None:
            raise ValueError(f'a LaneScheduler runs one geometry: pass geometry= for geometry='
                             f'"{config.geometry}", or use GeometryScheduler (one program per geometry)')
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.config = config
        self.geometry = fixed_geometry(config) if geometry is None else geometry
        self.batch_size = int(batch_size)
        self.canvas_hw = (int(canvas_hw[0]), int(canvas_hw[1]))
        self.shard = bool(shard)
        self.tail = self._tail_widths(tail)
        self._job_params = config.params() if isinstance(config, StapleConfig) else None
        self._key0 = default_key(0)
        self.stats = LaneStats()
        self.feed = frame_feed(config, self.geometry, self.canvas_hw, self.batch_size, self.shard, self.stats, crop_hw)

    def _tail_widths(self, tail) -> tuple[int, ...]:
        devices = len(jax.local_devices()) if self.shard else 1
        if tail == "auto":
            return tail_widths(self.batch_size, devices)
        widths = tuple(sorted({int(w) for w in (tail or ())}, reverse=True))
        bad = [w for w in widths if not 1 <= w < self.batch_size or w % devices]
        if bad:
            raise ValueError(f"tail widths {bad}: each must be in [1, batch_size={self.batch_size}) and a "
                             f"multiple of the {devices} device(s)")
        return widths

    @property
    def width(self) -> int:
        """The lanes now: B, or a tail width once a run's tail has shrunk them."""
        return self.feed.width

    @property
    def state(self) -> _tracker.TrackerState:
        """The lanes' TrackerState (leading axis B; sharded over the devices with shard=True)."""
        return self.feed.state

    @property
    def num_traces(self) -> int:
        """Compilations of this scheduler's program(s) so far: the B-lane one and each tail width it has
        called (shared with every scheduler of the same statics; with crops: the crop programs' and the
        fallbacks')."""
        return self.feed.num_traces()

    @property
    def crop_hw(self) -> tuple[int, int] | None:
        """The lanes' crop size (None: whole canvas frames, or crop_hw="auto" not chosen yet)."""
        return self.feed.crop_hw

    def choose_crop(self, boxes_and_sizes, how: str = "median") -> tuple[int, int] | None:
        """With crop_hw="auto" and no size chosen yet: choose it from these (init_box_xywh, frame_hw) pairs
        (bad boxes skipped; how="max": the largest of their own crops, `feeds.CropFeed.choose`). Returns the
        crop size (None without crops)."""
        self.feed.choose(boxes_and_sizes, how)
        return self.feed.crop_hw

    def own_crop(self, box, frame_hw) -> tuple[int, int] | None:
        """With crops: the crop this one job would take alone (`feeds.CropFeed.own_crop`); None without
        crops or for a bad box."""
        own = getattr(self.feed, "own_crop", None)
        return None if own is None else own(box, frame_hw)

    def warm_up(self, tail: bool = False) -> float:
        """Compile the current width's program (when not compiled yet; with tail=True also every tail
        width's) with calls in which no lane is active, so that no frame's time includes a compilation.
        The lanes are unchanged. Returns the seconds it took; `run` calls it first. With crops the
        programs compile for the crop size once it is chosen (tail widths: at their first tail)."""
        return self.feed.warm_up(self.tail if tail and self.width == self.batch_size else ())

    def _next_frame(self, lane: _Lane) -> np.ndarray:
        t0 = time.perf_counter()
        try:
            frame = next(lane.job.frames)
        except StopIteration:
            raise ValueError(f"{lane.job.name}: the frame source ended after {lane.t} of "
                             f"{lane.job.num_frames} frames") from None
        finally:
            self.stats.wait_s += time.perf_counter() - t0
        frame = np.asarray(frame)
        h, w = lane.job.frame_hw
        if frame.dtype != np.uint8 or frame.shape != (h, w, 3):
            raise ValueError(f"{lane.job.name}: frame {lane.t} is {frame.dtype}{list(frame.shape)}, "
                             f"expected uint8[{h}, {w}, 3] like frame 0")
        return frame

    def _start(self, job: Job) -> tuple[_Lane, np.ndarray, np.ndarray, TrackerParams]:
        """Validate a job and fetch its frame 0: (lane, frame0, box f32[4], the numbers it is tracked with)."""
        h, w = (int(v) for v in job.frame_hw)
        if h > self.canvas_hw[0] or w > self.canvas_hw[1]:
            raise ValueError(f"{job.name}: frames of {w}x{h} do not fit the {self.canvas_hw[1]}x"
                             f"{self.canvas_hw[0]} canvas (WxH)")
        if int(job.num_frames) < 1:
            raise ValueError(f"{job.name}: no frames")
        params = self._job_params if job.params is None else job.params
        if params is None:
            raise ValueError(f"{job.name}: no params: a scheduler made from a StaticConfig needs Job.params")
        if job.params is not None:
            _check_params(job.params, self.feed.lane_params, job.name)
        try:
            box = check_box(job.init_box_xywh, (h, w))
        except ValueError as exc:
            raise ValueError(f"{job.name}: initial box: {exc}") from None
        job.frame_hw = (h, w)
        lane = _Lane(job, 0, np.empty((job.num_frames, 4), np.float32), np.zeros(job.num_frames))
        lane.boxes[0] = box
        return lane, self._next_frame(lane), box, params

    def run(self, jobs: Iterable[Job], *, lookahead: int = 1,
            on_step: Callable[[int], None] | None = None) -> Iterator[LaneResult]:
        """Track every job; yields one LaneResult per job, in the order they finish.

        Jobs are pulled from `jobs` lazily: up to `lookahead + 1` wait ahead of the lanes (so a frame
        source that decodes ahead can start before its lane frees up); `lookahead=0` pulls a job only
        when a lane is free and the queue is empty (workers sharing one job queue then take no more
        than they can start: run.procs). A job whose frames or box are bad ends with `error` set
        and the others go on. on_step(num_active) is called after every call (progress bars)."""
        width = self.batch_size
        if isinstance(jobs, (list, tuple)):
            self.feed.choose((job.init_box_xywh, job.frame_hw) for job in jobs)
            # fewer jobs than lanes: start on the smallest width that holds them all (a tail width)
            width = min((w for w in (self.batch_size, *self.tail) if w >= len(jobs)), default=self.batch_size)
        if self.width != width:               # an earlier run ended in its tail, or a narrower start
            self.feed.set_width(width)
        self.warm_up()
        queue = _JobQueue(jobs, lookahead)
        lanes: list[_Lane | None] = [None] * self.width
        while True:
            queue.top_up()
            self.feed.begin_call()
            # jobs that failed while the lanes filled come out first: their results need no call
            failed, reset = self._fill_lanes(lanes, queue)
            yield from failed
            active = np.array([lane is not None for lane in lanes])
            num_active = int(active.sum())
            if num_active == 0:       # every lane looked for a job and none is left
                return
            out_boxes, share = self.feed.call(active)
            if on_step is not None:
                on_step(num_active)
            yield from self._record(lanes, reset, out_boxes, share)
            if queue.exhausted:
                lanes = self._shrink(lanes)

    def _shrink(self, lanes: list[_Lane | None]) -> list[_Lane | None]:
        """With no job left to start: move the busy lanes to the smallest tail width that holds them
        (when it is smaller than now). Returns the new lane list (busy lanes first, in their order)."""
        busy = [b for b, lane in enumerate(lanes) if lane is not None]
        fits = [w for w in self.tail if len(busy) <= w < self.width]
        if not busy or not fits:
            return lanes
        width = min(fits)
        # the free slots of the new width copy a busy lane's rows: any valid state does for a lane that
        # never steps
        rows = np.asarray(busy + [busy[0]] * (width - len(busy)), np.int32)
        self.feed.set_width(width, rows)
        self.feed.warm_up()
        self.stats.shrinks += 1
        return [lanes[b] for b in busy] + [None] * (width - len(busy))

    def _fill_lanes(self, lanes: list[_Lane | None], queue: _JobQueue) -> tuple[list[LaneResult], np.ndarray]:
        """Prepare one call: each busy lane's next frame goes to the feed; a lane that is free, or whose
        job just failed, takes queued jobs until one starts or the queue runs dry. `lanes` (B entries,
        None = free) is updated in place. Returns (the LaneResults of the jobs that failed (bad frame,
        refused job, bad frame 0), yielded before the call, their sources closed; reset: bool[B], the
        lanes that start a job on this call)."""
        failed: list[LaneResult] = []
        reset = np.zeros(self.width, bool)
        for b in range(self.width):
            lane = lanes[b]
            if lane is not None:
                lanes[b] = self._continue_lane(b, lane, failed)
            while lanes[b] is None:
                job = queue.take()
                if job is None:
                    break
                lanes[b] = self._start_lane(b, job, failed)
                reset[b] = lanes[b] is not None
        return failed, reset

    def _continue_lane(self, b: int, lane: _Lane, failed: list) -> _Lane | None:
        """Lane b's next frame to the feed: the lane, or None when the frame source failed (a bad frame
        ends this job only: its result goes to `failed`)."""
        try:
            frame = self._next_frame(lane)
        except Exception as exc:   # a bad frame ends this job only
            failed.append(_failed(lane.job, exc))
            return None
        self.feed.put(b, frame)
        return lane

    def _start_lane(self, b: int, job: Job, failed: list) -> _Lane | None:
        """Start `job` on lane b: its frame 0, real size, box, key and numbers go to the feed. The new
        lane, or None when the job is refused or its frame 0 fails (its result goes to `failed`; the
        caller then tries the next job)."""
        try:
            lane, frame, box, params = self._start(job)
        except Exception as exc:   # bad box or frame 0: this job fails, the lane tries the next
            failed.append(_failed(job, exc))
            return None
        key = self._key0 if job.key is None else np.asarray(job.key, np.uint32).reshape(2)
        self.feed.start(b, frame, box, job.frame_hw, key, params)
        return lane

    @staticmethod
    def _record(lanes: list[_Lane | None], reset: np.ndarray, out_boxes: np.ndarray,
                share: float) -> Iterator[LaneResult]:
        """Store the call's box (out_boxes[b]; a lane that was reset keeps row 0, the given box) and time
        share for each busy lane's frame and move it on; yields the LaneResult of each job that has
        all its frames, freeing its lane (None in `lanes`) and closing its frame source first."""
        for b in range(len(lanes)):
            lane = lanes[b]
            if lane is None:
                continue
            if not reset[b]:
                lane.boxes[lane.t] = out_boxes[b]
            lane.times[lane.t] = share
            lane.t += 1
            if lane.t == lane.job.num_frames:
                lanes[b] = None
                _close(lane.job)
                yield LaneResult(lane.job, lane.boxes, lane.times, None)


class _JobQueue:
    """The jobs of one `LaneScheduler.run`, pulled lazily from the caller's iterable into a FIFO.
    `ahead` jobs are kept waiting for the lanes: lookahead + 1, or 0 with lookahead=0 (then a job is
    pulled only when a free lane finds the queue empty)."""

    def __init__(self, jobs: Iterable[Job], lookahead: int):
        self._source = iter(jobs)
        self._queue: collections.deque = collections.deque()
        self.ahead = lookahead + 1 if lookahead > 0 else 0
        self._source_done = False

    @property
    def exhausted(self) -> bool:
        """No job waits and the source has said it has no more."""
        return self._source_done and not self._queue

    def _pull(self, target: int) -> None:
        while len(self._queue) < target and not self._source_done:
            job = next(self._source, None)
            if job is None:
                self._source_done = True
                return
            self._queue.append(job)

    def top_up(self) -> None:
        """Pull until `ahead` jobs wait (or the source is used up); done before every call."""
        self._pull(self.ahead)

    def take(self) -> Job | None:
        """The next job for a free lane (pulling one when none waits), or None when none is left."""
        self._pull(max(self.ahead, 1))
        return self._queue.popleft() if self._queue else None


def _check_params(params, rows: TrackerParams, name: str) -> None:
    """A Job's params must be a TrackerParams whose fields have the lanes' shapes and values their dtypes hold
    (ValueError naming the field otherwise)."""
    if not isinstance(params, TrackerParams):
        raise ValueError(f"{name}: Job.params must be a TrackerParams (StapleConfig.params()), got "
                         f"{type(params).__name__}")
    for field, row, value in zip(TrackerParams._fields, rows, params):
        if np.shape(value) != row.shape[1:]:
            raise ValueError(f"{name}: Job.params.{field} has shape {np.shape(value)}, expected {row.shape[1:]}")
    try:
        check_params(params)        # the values by their dtype, as StapleConfig and --set check them
    except ValueError as exc:
        raise ValueError(f"{name}: Job.params.{exc}") from None


def _close(job: Job) -> None:
    """Release a job's frame source (e.g. cancel frames decoded ahead) when it has one to close."""
    close = getattr(job.frames, "close", None)
    if close is not None:
        close()


def _failed(job: Job, exc: BaseException) -> LaneResult:
    """The result of a job that failed with `exc` (its message on one line), its frame source closed first."""
    _close(job)
    return LaneResult(job, None, None, message(exc))


def _checked_sequences(sequences) -> list:
    """[(frames uint8[T, h, w, 3] as an array, box)] of track_batch's `sequences`; ValueError saying what is
    empty or malformed (an empty list; sequences[i] not a pair; its frames without a frame)."""
    try:
        items = list(sequences)
    except TypeError:
        raise ValueError(f"sequences must be a list of (frames, box_xywh) pairs, got {type(sequences).__name__}") from None
    if not items:
        raise ValueError("sequences is empty: give at least one (frames, box_xywh) pair")
    checked = []
    for i, item in enumerate(items):
        try:
            frames, box = item
        except (TypeError, ValueError):
            raise ValueError(f"sequences[{i}] must be a (frames, box_xywh) pair, got {type(item).__name__}") from None
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3:
            what = "is empty" if frames.size == 0 else f"has shape {frames.shape}"
            raise ValueError(f"sequences[{i}]: frames {what}; need uint8[T, h, w, 3] with T >= 1")
        if frames.shape[0] == 0:
            raise ValueError(f"sequences[{i}]: frames is empty (shape {frames.shape}): need at least one frame")
        checked.append((frames, box))
    return checked


def track_batch(config: StapleConfig, sequences, *, batch_size: int = 8, geometry: Geometry | None = None,
                shard: bool = False, canvas_hw=None, params=None) -> list[np.ndarray]:
    """Track in-memory sequences through the lane scheduler.

    sequences: list of (frames, box_xywh); frames uint8[T, h, w, 3] RGB (sizes may differ between
    sequences), box_xywh the 0-based box of frame 0; params: None (the config's numbers), or one
    TrackerParams per sequence (e.g. a grid of settings: each sequence tracked with its own numbers,
    one program). Returns a list of f32[T, 4] boxes in the input order (row 0 = the given box).
    Raises ValueError on the first sequence that fails, and before any tracking when `sequences` is
    empty or a sequence's frames are not uint8[T >= 1, h, w, 3] (naming it)."""
    sequences = _checked_sequences(sequences)
    if canvas_hw is None:
        canvas_hw = (max(f.shape[1] for f, _ in sequences), max(f.shape[2] for f, _ in sequences))
    sched: GeometryScheduler | LaneScheduler
    if geometry is None and config.geometry != "fixed":     # one program per geometry met
        sched = GeometryScheduler(config, batch_size=batch_size, canvas_hw=canvas_hw, shard=shard)
    else:
        sched = LaneScheduler(config, batch_size=batch_size, canvas_hw=canvas_hw, geometry=geometry, shard=shard)
    if params is None:
        params = [None] * len(sequences)
    if len(params) != len(sequences):
        raise ValueError(f"params: {len(params)} TrackerParams for {len(sequences)} sequences")
    jobs = [Job(str(i), iter(f), f.shape[1:3], b, f.shape[0], payload=i, params=p)
            for i, ((f, b), p) in enumerate(zip(sequences, params))]
    out: list[np.ndarray | None] = [None] * len(jobs)
    for res in sched.run(jobs):
        if res.error:
            raise ValueError(f"sequence {res.job.payload}: {res.error}")
        out[res.job.payload] = res.boxes_xywh
    return cast(list[np.ndarray], out)     # every job came back without an error (one raises): all set


def crop_class(crop_hw: tuple[int, int]) -> int:
    """The crop class of a job whose own crop is crop_hw (`LaneScheduler.own_crop`): its longer side rounded up
    to a power of 2 (128, 256, 512, ...). `GeometryScheduler` runs the jobs of one class together, so a call's
    crop, set by its largest lane, is not set by a target several times larger than the others'."""
    side = max(int(crop_hw[0]), int(crop_hw[1]), 1)
    return 1 << (side - 1).bit_length()


class GeometryScheduler:
    """`LaneScheduler.run` for any `config.geometry`: one LaneScheduler (one compiled program) per
    distinct geometry, each made when its first job arrives (crop_hw: as LaneScheduler's, for each).

    "fixed": a single program for everything (this is then a LaneScheduler). "bucketed": one program per
    aspect bucket met (the 31 dev sequences meet 12: docs/design.md); "exact": one per sequence
    geometry. With B = 1 (the CPU default, `eval --procs` workers) each job runs as it is pulled, in its
    geometry's program; with B > 1 the jobs are grouped by geometry first (all jobs are pulled), so the
    lanes of one call share a program. With crop_hw="auto" and B > 1 they are grouped by crop class too
    (`crop_class` of each job's own crop, for any geometry, "fixed" included; group_crops=False: not): each
    group's lanes carry crops of the largest own crop in the group (`LaneScheduler.choose_crop(how="max")`),
    so a call's crop is not set by a target several times larger than its other lanes' (a larger crop
    only when a target outgrows it); a group of fewer jobs than B runs on a tail width. `stats` sums the
    schedulers' stats; `num_programs` counts them (one per geometry and crop class)."""

    def __init__(self, config: Config, *, batch_size: int = 8, canvas_hw, shard: bool = False, crop_hw=None,
                 tail="auto", group_crops: bool = True):
        self.config, self.batch_size, self.canvas_hw, self.shard = config, int(batch_size), canvas_hw, shard
        self.crop_hw, self.tail = crop_hw, tail
        self.group_crops = bool(group_crops) and self.batch_size > 1 and isinstance(crop_hw, str) and crop_hw == "auto"
        self._schedulers: dict[tuple[Geometry, int | None], LaneScheduler] = {}
        self._probes: dict[Geometry, LaneScheduler] = {}     # one per geometry: sizes own crops, never runs
        if config.geometry == "fixed" and not self.group_crops:
            self._scheduler(fixed_geometry(config))

    def _scheduler(self, geometry: Geometry, group: int | None = None) -> LaneScheduler:
        if (geometry, group) not in self._schedulers:
            self._schedulers[geometry, group] = LaneScheduler(
                self.config, batch_size=self.batch_size, canvas_hw=self.canvas_hw, geometry=geometry,
                shard=self.shard, crop_hw=self.crop_hw, tail=self.tail)
        return self._schedulers[geometry, group]

    @property
    def num_programs(self) -> int:
        return len(self._schedulers)

    @property
    def crop_sizes(self) -> list[tuple[int, int]]:
        """The crop size each of its schedulers chose (none for whole frames or before any was chosen)."""
        return [sch.crop_hw for sch in self._schedulers.values() if sch.crop_hw is not None]

    @property
    def num_traces(self) -> int:
        """Traces (= compilations) of this scheduler's programs so far, summed (one per program when none
        was traced twice; shared with every scheduler of the same static arguments)."""
        return sum(sch.num_traces for sch in self._schedulers.values())

    @property
    def stats(self) -> LaneStats:
        return sum((sch.stats for sch in self._schedulers.values()), LaneStats())

    def _group_of(self, geometry: Geometry, box, frame_hw) -> int | None:
        """The crop class of a job (None when crops are not grouped, or for a bad box: it fails later)."""
        if not self.group_crops:
            return None
        if geometry not in self._probes:
            self._probes[geometry] = LaneScheduler(self.config, batch_size=1, canvas_hw=self.canvas_hw,
                                                   geometry=geometry, crop_hw="auto", tail=())
        own = self._probes[geometry].own_crop(box, tuple(int(v) for v in frame_hw))
        return None if own is None else crop_class(own)

    def _groups(self, pairs) -> dict:
        """{(geometry, crop group): [(box, frame_hw) or job, ...]} of (box, frame_hw, item) triples; bad boxes
        skipped."""
        groups: dict = {}
        for box, hw, item in pairs:
            geometry, error = self._geometry_of(Job("warm-up", iter(()), hw, box, 1))
            if error is None:
                groups.setdefault((geometry, self._group_of(geometry, box, hw)), []).append(item)
        return groups

    def warm_up(self, boxes_and_sizes=(), tail: bool = False) -> float:
        """Compile before the first job: the single program of "fixed", and the program of every geometry
        (and crop class) that the given (init_box_xywh, frame_hw) pairs need (a bad box is skipped: its job
        fails later with the message); tail=True: each one's tail widths too (`LaneScheduler.warm_up`).
        Programs not compiled here compile when their first job (or tail) arrives, outside every frame's
        time but inside the run's wall time. Returns the seconds it took."""
        pairs = [(box, hw) for box, hw in boxes_and_sizes]
        for (geometry, group), members in self._groups((box, hw, (box, hw)) for box, hw in pairs).items():
            # crop_hw="auto": sized by that geometry's (and crop class's) boxes
            self._scheduler(geometry, group).choose_crop(members, "median" if group is None else "max")
        return sum(sch.warm_up(tail) for sch in self._schedulers.values())

    def _geometry_of(self, job: Job):
        try:
            box = check_box(job.init_box_xywh, tuple(int(v) for v in job.frame_hw))
            return geometry_for(self.config, box, tuple(int(v) for v in job.frame_hw)), None
        except ValueError as exc:
            return None, f"{job.name}: initial box: {exc}"

    def run(self, jobs: Iterable[Job], *, lookahead: int = 1,
            on_step: Callable[[int], None] | None = None) -> Iterator[LaneResult]:
        """As `LaneScheduler.run`; results of different geometries (and crop classes) come out group by group."""
        if self.config.geometry == "fixed" and not self.group_crops:
            yield from self._scheduler(fixed_geometry(self.config)).run(jobs, lookahead=lookahead, on_step=on_step)
            return
        if self.batch_size == 1:
            for job in jobs:
                geometry, error = self._geometry_of(job)
                if error:
                    yield LaneResult(job, None, None, error)
                    continue
                yield from self._scheduler(geometry).run([job], lookahead=0, on_step=on_step)
            return
        groups: dict = {}
        for job in jobs:
            geometry, error = self._geometry_of(job)
            if error:
                yield LaneResult(job, None, None, error)
                continue
            group = self._group_of(geometry, job.init_box_xywh, job.frame_hw)
            groups.setdefault((geometry, group), []).append(job)
        for (geometry, group), members in groups.items():
            scheduler = self._scheduler(geometry, group)
            if group is not None:
                scheduler.choose_crop([(job.init_box_xywh, job.frame_hw) for job in members], "max")
            yield from scheduler.run(members, lookahead=lookahead, on_step=on_step)
