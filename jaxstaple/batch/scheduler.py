"""The host-side lane scheduler: it feeds B lanes of the jitted `advance` program (`batch.program`).

    scheduler = LaneScheduler(config, batch_size=8, canvas_hw=(720, 1280))
    for result in scheduler.run(jobs):          # jobs: an iterable of `Job`, pulled as lanes free up
        result.job, result.boxes_xywh, result.times_s, result.error

The state is one `TrackerState` whose every leaf has a leading axis B; each call of the jitted
`advance` moves every lane on by one frame (lanes flagged `reset` start a new sequence on it).

When a sequence ends, its lane takes the next job on the very next call, so lanes do not wait for
the longest sequence of a group (with crop_hw="auto" the lanes carry crops of their frames around
what the step can read instead of whole frames: `_Crops`, docs/batch.md). Frames of every size are
padded (bottom/right, zeros) into one
canvas of static size `canvas_hw` (the largest frame of the run) and each lane's real `frame_hw`
goes to `tracker.init`, which clamps and replicates borders at that traced size: the padding never
reaches a patch. So there is exactly one compiled program per geometry (one for the whole benchmark
with geometry="fixed"; one per aspect bucket with the default "bucketed", `GeometryScheduler`), whatever
the sequences' lengths, frame sizes and boxes; its static arguments are (config.static(), geometry,
canvas_hw, batch_size, sharding). A lane's boxes equal those of tracking its sequence alone with the
same config and geometry, up to float32 rounding (tests/test_batch.py).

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
from typing import Any, NamedTuple

import jax
import numpy as np

from ..core import crops as _crops
from ..core import tracker as _tracker
from ..core.config import StapleConfig, TrackerParams, check_params
from ..core.geometry import Geometry, fixed_geometry, geometry_for
from ..io.errors import message
from ..io.validation import check_box
from .program import (
    Config,
    _color_table,
    _default_params,
    _mesh_sharding,
    _static,
    advance_fn,
    default_key,
    empty_state,
    lane_params,
    num_traces,
)

__all__ = ["Job", "LaneResult", "LaneScheduler", "GeometryScheduler", "track_batch", "tail_widths"]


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
    params: Any = None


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
    "auto" or (h, w): lanes carry crops of their frames around what the step reads (`_Crops`, docs/batch.md;
    "auto" sizes them from the first jobs' boxes), same boxes;
    tail: "auto" (`tail_widths`), a tuple of smaller lane counts, or () / None: when no job is left to
    start and the busy lanes fit a smaller count, they move (state, numbers and crop regions, gathered
    on the device) to that many lanes' program, so the tail of a run does not pay for idle lanes. The
    current count is `width` (B again when a run starts). Each width compiles once (in its first tail,
    timed as warm-up; `warm_up(tail=True)` compiles them up front).
    `stats` accumulates: calls, lane_frames (frames tracked), lane_slots (the lanes of every call, busy
    or idle: 1 - lane_frames / lane_slots is the idle fraction), shrinks (moves to fewer lanes), device_s
    (time in `advance`, boxes back on the host), wait_s (time waiting for frames), pack_s (padding
    frames into the canvas, or cutting crops), warm_up_s (the empty calls that compile: the first, a
    tail width's, a crop program's fallback's), pixel_bytes (bytes of frame pixels handed to
    `advance`), fallback_calls / fallback_lanes (crop calls run on a larger program because some lane's
    reads did not fit crop_hw), crop_programs (crop sizes compiled).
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
        self._static = _static(config)
        self._job_params = config.params() if isinstance(config, StapleConfig) else None
        self._key0 = default_key(0)
        self._color_table = _color_table(config)
        if self.shard and self._color_table is not None:
            self._color_table = jax.device_put(self._color_table, jax.sharding.NamedSharding(
                _mesh_sharding(self.batch_size).mesh, jax.sharding.PartitionSpec()))
        self.stats = {"calls": 0, "lane_frames": 0, "device_s": 0.0, "wait_s": 0.0, "pack_s": 0.0, "warm_up_s": 0.0,
                      "pixel_bytes": 0, "lane_slots": 0, "shrinks": 0, "fallback_calls": 0, "fallback_lanes": 0,
                      "crop_programs": 0}
        self._warm: set[int] = set()        # widths whose whole-canvas program this scheduler has called
        self._crops = _Crops(self, crop_hw) if crop_hw not in (None, "full") else None
        self._set_width(self.batch_size)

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

    def _set_width(self, width: int, rows=None) -> None:
        """Run `width` lanes from now on: their program, and a state and numbers of that many lanes,
        either fresh (rows=None: every lane free) or gathered from the current lanes' rows (int[width])."""
        self.width = int(width)
        self._advance = advance_fn(self._static, self.geometry, self.canvas_hw, self.width, self.shard)
        # placed as the program's outputs will be, so the second call sees the same input types as the
        # first (a host array there and sharded arrays later would trace the program twice)
        self._lanes = _mesh_sharding(self.width) if self.shard else None
        if rows is None:
            state = empty_state(self._static, self.geometry, self.canvas_hw, self.width)
            # every lane's numbers, host rows (a lane's row is set when it starts a job) and their device copy
            self._lane_params = lane_params([_default_params() if self._job_params is None else self._job_params]
                                            * self.width)
        else:
            state = jax.tree.map(lambda leaf: leaf[rows], self._state)      # gathered where the lanes live
            self._lane_params = jax.tree.map(lambda leaf: leaf[rows], self._lane_params)
        self._state = jax.device_put(state, self._lanes)
        self._lane_params_dev = jax.device_put(self._lane_params, self._lanes)
        if self._crops is not None:
            self._crops.set_width(self.width, rows)

    @property
    def state(self) -> _tracker.TrackerState:
        """The lanes' TrackerState (leading axis B; sharded over the devices with shard=True)."""
        return self._state

    @property
    def num_traces(self) -> int:
        """Compilations of this scheduler's program(s) so far: the B-lane one and each tail width it has
        called (shared with every scheduler of the same statics; with crops: the crop programs' and the
        fallbacks')."""
        if self._crops is not None:
            return self._crops.num_traces()
        return sum(num_traces(self._static, self.geometry, self.canvas_hw, w, self.shard)
                   for w in {self.batch_size} | self._warm)

    @property
    def crop_hw(self) -> tuple[int, int] | None:
        """The lanes' crop size (None: whole canvas frames, or crop_hw="auto" not chosen yet)."""
        return None if self._crops is None else self._crops.crop_hw

    def choose_crop(self, boxes_and_sizes) -> tuple[int, int] | None:
        """With crop_hw="auto" and no size chosen yet: choose it from these (init_box_xywh, frame_hw) pairs
        (bad boxes skipped) and compile its program. Returns the crop size (None without crops)."""
        if self._crops is None:
            return None
        self._crops.choose(boxes_and_sizes)
        return self._crops.crop_hw

    def warm_up(self, tail: bool = False) -> float:
        """Compile the current width's program (when not compiled yet; with tail=True also every tail
        width's) with calls in which no lane is active, so that no frame's time includes a compilation.
        The lanes are unchanged. Returns the seconds it took; `run` calls it first. With crops the
        programs compile for the crop size once it is chosen (tail widths: at their first tail)."""
        if self._crops is not None:
            return self._crops.warm_up()
        t0 = time.perf_counter()
        self._warm_width()
        if tail and self.width == self.batch_size:
            for w in self.tail:
                if w not in self._warm:
                    advance = advance_fn(self._static, self.geometry, self.canvas_hw, w, self.shard)
                    lanes = _mesh_sharding(w) if self.shard else None
                    state = jax.device_put(empty_state(self._static, self.geometry, self.canvas_hw, w), lanes)
                    params = jax.device_put(jax.tree.map(lambda leaf: leaf[:w], self._lane_params), lanes)
                    self._empty_call(advance, state, params, w)
                    self._warm.add(w)
        return time.perf_counter() - t0

    def _warm_width(self) -> None:
        """Compile (when new) the current width's whole-canvas program; timed as warm-up."""
        if self._crops is not None:
            self._crops.warm_up()
            return
        if self.width in self._warm:
            return
        t0 = time.perf_counter()
        self._state = self._empty_call(self._advance, self._state, self._lane_params_dev, self.width)
        self._warm.add(self.width)
        self.stats["warm_up_s"] += time.perf_counter() - t0

    def _empty_call(self, advance, state, params, width: int):
        """One call of `advance` in which no lane is active (compiles it when new); returns the state, unchanged."""
        H, W = self.canvas_hw
        none = np.zeros(width, bool)
        state, out = advance(state, np.zeros((width, H, W, 3), np.uint8), np.ones((width, 2), np.float32),
                             np.zeros((width, 4), np.float32), np.zeros((width, 2), np.uint32), none, none,
                             self._color_table, params)
        jax.block_until_ready(out.box_xywh)
        return state

    def _set_lane_params(self, b: int, params: TrackerParams) -> bool:
        """Lane b's numbers become `params` (host values, checked by `_start`); True when its row changed."""
        changed = False
        for rows, value in zip(self._lane_params, params):
            value = np.asarray(value, rows.dtype)
            if not np.array_equal(rows[b], value):
                rows[b] = value
                changed = True
        return changed

    def _next_frame(self, lane: _Lane):
        t0 = time.perf_counter()
        try:
            frame = next(lane.job.frames)
        except StopIteration:
            raise ValueError(f"{lane.job.name}: the frame source ended after {lane.t} of "
                             f"{lane.job.num_frames} frames") from None
        finally:
            self.stats["wait_s"] += time.perf_counter() - t0
        frame = np.asarray(frame)
        h, w = lane.job.frame_hw
        if frame.dtype != np.uint8 or frame.shape != (h, w, 3):
            raise ValueError(f"{lane.job.name}: frame {lane.t} is {frame.dtype}{list(frame.shape)}, "
                             f"expected uint8[{h}, {w}, 3] like frame 0")
        return frame

    def _start(self, job: Job):
        """Validate a job and fetch its frame 0: (lane, frame0, box f32[4])."""
        h, w = (int(v) for v in job.frame_hw)
        if h > self.canvas_hw[0] or w > self.canvas_hw[1]:
            raise ValueError(f"{job.name}: frames of {w}x{h} do not fit the {self.canvas_hw[1]}x"
                             f"{self.canvas_hw[0]} canvas (WxH)")
        if int(job.num_frames) < 1:
            raise ValueError(f"{job.name}: no frames")
        if job.params is None and self._job_params is None:
            raise ValueError(f"{job.name}: no params: a scheduler made from a StaticConfig needs Job.params")
        if job.params is not None:
            _check_params(job.params, self._lane_params, job.name)
        try:
            box = check_box(job.init_box_xywh, (h, w))
        except ValueError as exc:
            raise ValueError(f"{job.name}: initial box: {exc}") from None
        job.frame_hw = (h, w)
        lane = _Lane(job, 0, np.empty((job.num_frames, 4), np.float32), np.zeros(job.num_frames))
        lane.boxes[0] = box
        return lane, self._next_frame(lane), box

    def run(self, jobs: Iterable[Job], *, lookahead: int = 1,
            on_step: Callable[[int], None] | None = None) -> Iterator[LaneResult]:
        """Track every job; yields one LaneResult per job, in the order they finish.

        Jobs are pulled from `jobs` lazily: up to `lookahead + 1` wait ahead of the lanes (so a frame
        source that decodes ahead can start before its lane frees up); `lookahead=0` pulls a job only
        when a lane is free and the queue is empty (workers sharing one job queue then take no more
        than they can start: run.procs). A job whose frames or box are bad ends with `error` set
        and the others go on. on_step(num_active) is called after every call (progress bars)."""
        if self.width != self.batch_size:     # an earlier run ended in its tail: every lane is free again
            self._set_width(self.batch_size)
        if self._crops is not None and isinstance(jobs, (list, tuple)):
            self._crops.choose((job.init_box_xywh, job.frame_hw) for job in jobs)
        self.warm_up()
        queue = _JobQueue(jobs, lookahead)
        lanes: list[_Lane | None] = [None] * self.width
        while True:
            queue.top_up()
            inputs = _Inputs.empty(self.width, self.canvas_hw, crops=self._crops is not None)
            # jobs that failed while the lanes filled come out first: their results need no call
            yield from self._fill_lanes(lanes, inputs, queue)
            active = np.array([lane is not None for lane in lanes])
            num_active = int(active.sum())
            if num_active == 0:       # every lane looked for a job and none is left
                return
            out_boxes, share = self._call(inputs, active, num_active)
            if on_step is not None:
                on_step(num_active)
            yield from self._record(lanes, inputs.reset, out_boxes, share)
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
        self._set_width(width, rows)
        self._warm_width()
        self.stats["shrinks"] += 1
        return [lanes[b] for b in busy] + [None] * (width - len(busy))

    def _fill_lanes(self, lanes: list[_Lane | None], inputs: _Inputs, queue: _JobQueue) -> list[LaneResult]:
        """Prepare one call: each busy lane's next frame goes into `inputs`; a lane that is free, or
        whose job just failed, takes queued jobs until one starts or the queue runs dry. `lanes` (B
        entries, None = free) is updated in place. Returns the LaneResults of the jobs that failed
        (bad frame, refused job, bad frame 0), yielded before the call; their sources are closed."""
        failed: list[LaneResult] = []
        for b in range(self.width):
            if lanes[b] is not None:
                lanes[b] = self._continue_lane(b, lanes[b], inputs, failed)
            while lanes[b] is None:
                job = queue.take()
                if job is None:
                    break
                lanes[b] = self._start_lane(b, job, inputs, failed)
        return failed

    def _continue_lane(self, b: int, lane: _Lane, inputs: _Inputs, failed: list) -> _Lane | None:
        """Lane b's next frame into inputs.frames[b] (top-left, the canvas zero around it): the lane,
        or None when the frame source failed (a bad frame ends this job only: its result goes to `failed`)."""
        try:
            frame = self._next_frame(lane)
        except Exception as exc:   # a bad frame ends this job only
            failed.append(_failed(lane.job, exc))
            return None
        t0 = time.perf_counter()
        inputs.put(b, frame)
        self.stats["pack_s"] += time.perf_counter() - t0
        return lane

    def _start_lane(self, b: int, job: Job, inputs: _Inputs, failed: list) -> _Lane | None:
        """Start `job` on lane b: its frame 0, real size, box and key go into `inputs`, reset[b] is set
        and the lane takes the job's numbers. The new lane, or None when the job is refused or its
        frame 0 fails (its result goes to `failed`; the caller then tries the next job)."""
        try:
            lane, frame, box = self._start(job)
        except Exception as exc:   # bad box or frame 0: this job fails, the lane tries the next
            failed.append(_failed(job, exc))
            return None
        t0 = time.perf_counter()
        h, w = job.frame_hw
        inputs.put(b, frame)
        inputs.frame_hw[b] = (h, w)
        inputs.boxes0[b] = box
        inputs.keys[b] = self._key0 if job.key is None else np.asarray(job.key, np.uint32).reshape(2)
        inputs.reset[b] = True
        inputs.params_changed |= self._set_lane_params(b, self._job_params if job.params is None else job.params)
        if self._crops is not None:        # frame 0's crop must hold what init reads
            self._crops.start_lane(b, box, (h, w))
        self.stats["pack_s"] += time.perf_counter() - t0
        return lane

    def _call(self, inputs: _Inputs, active: np.ndarray, num_active: int) -> tuple[np.ndarray, float]:
        """One call of `advance` on `inputs` (active: bool[B]); the state moves on. The lanes' numbers are
        uploaded first when some lane's changed. Returns (boxes f32[B, 4] on the host, each active lane's
        share of the call's wall time: the seconds / num_active)."""
        if inputs.params_changed:
            self._lane_params_dev = jax.device_put(self._lane_params, self._lanes)
        if self._crops is not None:
            return self._crops.call(inputs, active, num_active)
        t0 = time.perf_counter()
        self._state, out = self._advance(self._state, inputs.frames, inputs.frame_hw, inputs.boxes0, inputs.keys,
                                         inputs.reset, active, self._color_table, self._lane_params_dev)
        out_boxes = np.asarray(out.box_xywh)      # blocks until the call is done
        elapsed = time.perf_counter() - t0
        self.stats["pixel_bytes"] += inputs.frames.nbytes
        self.stats["lane_slots"] += self.width
        self.stats["device_s"] += elapsed
        self.stats["calls"] += 1
        self.stats["lane_frames"] += num_active
        return out_boxes, elapsed / num_active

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


@dataclasses.dataclass
class _Inputs:
    """The host inputs of one `advance` call (as `advance_fn` names them), for B lanes on an (H, W)
    canvas: frames uint8[B, H, W, 3], frame_hw f32[B, 2], boxes0 f32[B, 4], keys u32[B, 2], reset
    bool[B]; params_changed: some lane took new numbers (they must be uploaded before the call)."""

    frames: np.ndarray | None
    frame_hw: np.ndarray
    boxes0: np.ndarray
    keys: np.ndarray
    reset: np.ndarray
    params_changed: bool = False
    raw: list | None = None       # with crops: each lane's frame as it came (None: no frame), cut at the call

    @classmethod
    def empty(cls, batch_size: int, canvas_hw, crops: bool = False) -> _Inputs:
        """Zeros (frame_hw ones: a lane that starts nothing still gets a nonzero size). With crops the
        frames are kept as they came (`raw`) and cut or padded when the call is made."""
        B, (H, W) = batch_size, canvas_hw
        frames = None if crops else np.zeros((B, H, W, 3), np.uint8)
        return cls(frames, np.ones((B, 2), np.float32), np.zeros((B, 4), np.float32),
                   np.zeros((B, 2), np.uint32), np.zeros(B, bool), raw=[None] * B if crops else None)

    def put(self, b: int, frame: np.ndarray) -> None:
        """Lane b's frame (uint8[h, w, 3]): into the canvas (top-left, zeros around it), or kept for its crop."""
        if self.raw is not None:
            self.raw[b] = frame
        else:
            self.frames[b, :frame.shape[0], :frame.shape[1]] = frame


# Crop sides "auto" rounds up to (powers of 2 and 1.5 x powers of 2): few sizes, so runs share programs
_CROP_SIDES = tuple(sorted({int(m * 2 ** k) for k in range(5, 16) for m in (1.0, 1.5)}))
# "auto" sizes the crop for the first boxes' reads times this, plus _CROP_PAD px: room for the target to
# grow (DSST scales up by at most scale_step^(S//2) per frame) before a call falls back to whole frames
_CROP_SLACK, _CROP_PAD = 1.25, 16


class _Crops:
    """A LaneScheduler's crops (crop_hw="auto" or (h, w)): every lane's next read region (host copy,
    i32[B, 2, 2] inclusive frame-pixel bounds), the crop program and the whole-canvas fallback.

    At a call each active lane's crop is cut from its frame with the region centred (the origin clipped so
    the crop stays inside the frame; a frame smaller than the crop is padded with zeros, never read:
    reads clamp at the real size). A region larger than the crop on some axis (a big target, one that
    grew, re-detection around a large box) sends that whole call to a larger program: the whole canvas
    at zero origins with crop_hw=(h, w), the smallest size that holds every lane with "auto" (each
    compiled on first use). Exact either way; counted in stats["fallback_calls"] / ["fallback_lanes"]
    (lanes that did not fit) and stats["crop_programs"] (sizes compiled)."""

    def __init__(self, sched: LaneScheduler, crop_hw):
        self.sched = sched
        self.auto = crop_hw == "auto"
        if not self.auto:
            try:
                h, w = (int(v) for v in crop_hw)
            except (TypeError, ValueError):
                raise ValueError(f'crop_hw must be None, "full", "auto" or (h, w), got {crop_hw!r}') from None
            if h < 1 or w < 1:
                raise ValueError(f"crop_hw must be positive, got {crop_hw!r}")
        self.crop_hw = None if self.auto else self._fit((h, w))
        self.regions = np.zeros((sched.batch_size, 2, 2), np.int32)
        self.width = sched.batch_size
        self._programs: dict = {}          # (width, crop_hw) -> program
        self._warm: set = set()
        static, geometry = sched._static, sched.geometry
        self._init_region = jax.jit(lambda box, hw, p: _crops.init_read_region(static, geometry, box, hw, p))
        self._step_region = jax.jit(lambda state, p: _crops.read_region(static, geometry, state, p))

    def _fit(self, hw) -> tuple[int, int]:
        """A crop no larger than the canvas on either axis."""
        return min(int(hw[0]), self.sched.canvas_hw[0]), min(int(hw[1]), self.sched.canvas_hw[1])

    def set_width(self, width: int, rows=None) -> None:
        """The lanes' count changed (`LaneScheduler._set_width`): their regions are gathered (rows) or reset."""
        self.width = int(width)
        self.regions = np.zeros((self.width, 2, 2), np.int32) if rows is None else self.regions[rows]

    def _program(self, crop_hw):
        s = self.sched
        key = (self.width, crop_hw)
        if key not in self._programs:
            self._programs[key] = advance_fn(s._static, s.geometry, s.canvas_hw, self.width, s.shard, crop_hw)
        return self._programs[key]

    def num_traces(self) -> int:
        s = self.sched
        return sum(num_traces(s._static, s.geometry, s.canvas_hw, w, s.shard, hw) for w, hw in self._programs)

    def _lane_row(self, b: int):
        return jax.tree.map(lambda rows: rows[b], self.sched._lane_params)

    def start_lane(self, b: int, box, frame_hw) -> None:
        """Lane b starts a job on this call: its region is what init reads (its numbers already set)."""
        lo, hi = self._init_region(np.asarray(box, np.float32), np.asarray(frame_hw, np.float32), self._lane_row(b))
        self.regions[b] = (np.asarray(lo), np.asarray(hi))

    def _step_size(self, box, frame_hw, params) -> np.ndarray:
        """Size (i32[2]) of what the first step after init reads for this box, the target in the open (far
        from the border, no motion), clipped to the frame."""
        box = check_box(box, tuple(int(v) for v in frame_hw))
        center, target = _tracker.box_to_center(np.asarray(box, np.float32))
        far = np.full(2, 1e5, np.float32)
        mid = far / 2
        fields = dict.fromkeys(_tracker.TrackerState._fields)
        fields.update(center_yx=mid, prev_center_yx=mid, anchor_center_yx=mid, anchor_velocity_yx=np.zeros(2, np.float32),
                      base_target_hw=np.maximum(np.floor(np.asarray(target) + 0.5), 1.0).astype(np.float32),
                      scale_factor=np.float32(1.0), min_scale_factor=np.float32(0.0), frame_hw=far,
                      unreliable_run=np.int32(0))
        lo, hi = self._step_region(_tracker.TrackerState(**fields), params)
        return np.minimum(np.asarray(hi) - np.asarray(lo) + 1, np.asarray(frame_hw, np.int64))

    def choose(self, boxes_and_sizes) -> None:
        """crop_hw="auto": the crop that holds the median first-step read over these jobs, with slack, each
        side rounded up to _CROP_SIDES and at most the canvas (calls that need more take a larger size,
        `_size_for`). Nothing when already chosen or no box is usable."""
        if self.crop_hw is not None:
            return
        default = self._lane_row(0) if self.sched._job_params is None else self.sched._job_params
        needs = []
        for box, hw in boxes_and_sizes:
            try:
                needs.append(self._step_size(box, hw, default))
            except ValueError:
                continue
        if not needs:
            return
        need = np.median(np.asarray(needs, np.float64), axis=0)
        side = lambda n: next((v for v in _CROP_SIDES if v >= n), int(np.ceil(n)))
        self.crop_hw = self._fit(tuple(side(n * _CROP_SLACK + _CROP_PAD) for n in need))

    def _warm_program(self, crop_hw) -> float:
        """Compile (if new) the program for crop_hw with a call in which no lane is active; the state is kept."""
        if (self.width, crop_hw) in self._warm:
            return 0.0
        s = self.sched
        B, none = self.width, np.zeros(self.width, bool)
        t0 = time.perf_counter()
        s._state, out, _ = self._program(crop_hw)(
            s._state, np.zeros((B,) + crop_hw + (3,), np.uint8), np.zeros((B, 2), np.int32),
            np.ones((B, 2), np.float32), np.zeros((B, 4), np.float32), np.zeros((B, 2), np.uint32), none, none,
            s._color_table, s._lane_params_dev)
        jax.block_until_ready(out.box_xywh)
        self._warm.add((self.width, crop_hw))
        elapsed = time.perf_counter() - t0
        s.stats["warm_up_s"] += elapsed
        s.stats["crop_programs"] += 1
        return elapsed

    def warm_up(self) -> float:
        """Compile the crop program once its size is known (the fallback compiles on its first use), and the
        host's init-region function."""
        if self.crop_hw is None:
            return 0.0
        elapsed = 0.0
        if "init" not in self._warm:
            t0 = time.perf_counter()
            jax.block_until_ready(self._init_region(np.asarray([0, 0, 2, 2], np.float32), np.full(2, 8, np.float32),
                                                    self._lane_row(0)))
            self._warm.add("init")
            elapsed = time.perf_counter() - t0
            self.sched.stats["warm_up_s"] += elapsed
        return elapsed + self._warm_program(self.crop_hw)

    def _cut(self, inputs: _Inputs, active: np.ndarray, crop_hw):
        """(crops uint8[B, Hc, Wc, 3], origins i32[B, 2]): each active lane's crop of its frame with its
        region centred, the origin clipped so the crop stays inside the frame (a region no larger than the
        crop then always fits; zeros beyond a frame smaller than the crop). crop_hw = canvas_hw gives the
        whole frames at origin 0."""
        B, (ch, cw) = self.width, crop_hw
        crops = np.zeros((B, ch, cw, 3), np.uint8)
        origins = np.zeros((B, 2), np.int32)
        crop = np.asarray(crop_hw)
        for b in np.flatnonzero(active):
            frame, (lo, hi) = inputs.raw[b], self.regions[b]
            o = np.clip(lo - (crop - (hi - lo + 1)) // 2, 0, np.maximum(np.asarray(frame.shape[:2]) - crop, 0))
            piece = frame[o[0]:o[0] + ch, o[1]:o[1] + cw]
            crops[b, :piece.shape[0], :piece.shape[1]] = piece
            origins[b] = o
        return crops, origins

    def _size_for(self, need) -> tuple[int, int]:
        """The crop size of a call whose lanes' regions need `need` (i32[2], the largest over the active
        lanes): crop_hw when it holds them; else the whole canvas (crop_hw=(h, w)), or with "auto" the
        smallest _CROP_SIDES size (per axis, at most the canvas) that holds them."""
        if np.all(need <= np.asarray(self.crop_hw)):
            return self.crop_hw
        if not self.auto:
            return self.sched.canvas_hw
        side = lambda n, c: max(next((v for v in _CROP_SIDES if v >= n), c), c)
        return self._fit(tuple(side(int(n), int(c)) for n, c in zip(need, self.crop_hw)))

    def call(self, inputs: _Inputs, active: np.ndarray, num_active: int) -> tuple[np.ndarray, float]:
        """`LaneScheduler._call` on crops: choose the size ("auto", from the lanes starting now, when not
        chosen yet), pick this call's program (`_size_for`; a new one compiles first, outside the call's
        time), cut the crops, call, and keep the lanes' next regions."""
        s = self.sched
        if self.crop_hw is None:
            self.choose((inputs.boxes0[b], inputs.frame_hw[b]) for b in np.flatnonzero(inputs.reset))
            if self.crop_hw is None:       # nothing to size it by (cannot happen: some lane is active)
                self.crop_hw = s.canvas_hw
        self._warm_program(self.crop_hw)
        lanes = np.flatnonzero(active)
        sizes = self.regions[lanes, 1] - self.regions[lanes, 0] + 1
        crop_hw = self._size_for(sizes.max(axis=0))
        if crop_hw != self.crop_hw:
            s.stats["fallback_calls"] += 1
            s.stats["fallback_lanes"] += int(np.any(sizes > np.asarray(self.crop_hw), axis=1).sum())
            self._warm_program(crop_hw)           # outside every frame's time, as warm_up
        t0 = time.perf_counter()
        crops, origins = self._cut(inputs, active, crop_hw)
        s.stats["pack_s"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        s._state, out, regions = self._program(crop_hw)(
            s._state, crops, origins, inputs.frame_hw, inputs.boxes0, inputs.keys, inputs.reset, active,
            s._color_table, s._lane_params_dev)
        out_boxes = np.asarray(out.box_xywh)      # blocks until the call is done
        self.regions = np.array(regions)          # fetched with the boxes: where each lane reads next
        elapsed = time.perf_counter() - t0
        s.stats["device_s"] += elapsed
        s.stats["calls"] += 1
        s.stats["lane_frames"] += num_active
        s.stats["pixel_bytes"] += crops.nbytes
        s.stats["lane_slots"] += self.width
        return out_boxes, elapsed / num_active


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
    return out


class GeometryScheduler:
    """`LaneScheduler.run` for any `config.geometry`: one LaneScheduler (one compiled program) per
    distinct geometry, each made when its first job arrives (crop_hw: as LaneScheduler's, for each).

    "fixed": a single program for everything (this is then a LaneScheduler). "bucketed": one program per
    aspect bucket met (the 31 dev sequences meet 12: docs/design.md); "exact": one per sequence
    geometry. With B = 1 (the CPU default, `eval --procs` workers) each job runs as it is pulled, in its
    geometry's program; with B > 1 the jobs are grouped by geometry first (all jobs are pulled), so the
    lanes of one call share a program. `stats` sums the schedulers' stats; `num_programs` counts them."""

    def __init__(self, config: Config, *, batch_size: int = 8, canvas_hw, shard: bool = False, crop_hw=None,
                 tail="auto"):
        self.config, self.batch_size, self.canvas_hw, self.shard = config, int(batch_size), canvas_hw, shard
        self.crop_hw, self.tail = crop_hw, tail
        self._schedulers: dict[Geometry, LaneScheduler] = {}
        if config.geometry == "fixed":
            self._scheduler(fixed_geometry(config))

    def _scheduler(self, geometry: Geometry) -> LaneScheduler:
        if geometry not in self._schedulers:
            self._schedulers[geometry] = LaneScheduler(self.config, batch_size=self.batch_size,
                                                       canvas_hw=self.canvas_hw, geometry=geometry, shard=self.shard,
                                                       crop_hw=self.crop_hw, tail=self.tail)
        return self._schedulers[geometry]

    @property
    def num_programs(self) -> int:
        return len(self._schedulers)

    @property
    def num_traces(self) -> int:
        """Traces (= compilations) of this scheduler's programs so far, summed (one per program when none
        was traced twice; shared with every scheduler of the same static arguments)."""
        return sum(sch.num_traces for sch in self._schedulers.values())

    @property
    def stats(self) -> dict:
        total: dict = {}
        for sch in self._schedulers.values():
            for k, v in sch.stats.items():
                total[k] = total.get(k, 0) + v
        return total

    def warm_up(self, boxes_and_sizes=(), tail: bool = False) -> float:
        """Compile before the first job: the single program of "fixed", and the program of every geometry
        that the given (init_box_xywh, frame_hw) pairs need (a bad box is skipped: its job fails later with
        the message); tail=True: each one's tail widths too (`LaneScheduler.warm_up`). Programs not
        compiled here compile when their first job (or tail) arrives, outside every frame's time but
        inside the run's wall time. Returns the seconds it took."""
        by_geometry: dict = {}
        for box, hw in boxes_and_sizes:
            geometry, error = self._geometry_of(Job("warm-up", iter(()), hw, box, 1))
            if error is None:
                by_geometry.setdefault(geometry, []).append((box, hw))
        for geometry, pairs in by_geometry.items():     # crop_hw="auto": sized by that geometry's boxes
            self._scheduler(geometry).choose_crop(pairs)
        return sum(sch.warm_up(tail) for sch in self._schedulers.values())

    def _geometry_of(self, job: Job):
        try:
            box = check_box(job.init_box_xywh, tuple(int(v) for v in job.frame_hw))
            return geometry_for(self.config, box, tuple(int(v) for v in job.frame_hw)), None
        except ValueError as exc:
            return None, f"{job.name}: initial box: {exc}"

    def run(self, jobs: Iterable[Job], *, lookahead: int = 1,
            on_step: Callable[[int], None] | None = None) -> Iterator[LaneResult]:
        """As `LaneScheduler.run`; results of different geometries come out group by group."""
        if self.config.geometry == "fixed":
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
            groups.setdefault(geometry, []).append(job)
        for geometry, group in groups.items():
            yield from self._scheduler(geometry).run(group, lookahead=lookahead, on_step=on_step)
