"""How a lane scheduler's frames reach the jitted program: a `FrameFeed` holds the lanes' device side
(their `TrackerState`, their numbers, the compiled programs of every lane count) and packs each call's
frames. Two ways to pack:

- `CanvasFeed`: every lane's whole frame, padded (bottom/right, zeros) into the canvas;
- `CropFeed`: every lane's crop of its frame around what the step reads (docs/batch.md, "Crops").

    feed = frame_feed(config, geometry, canvas_hw, batch_size, shard, stats, crop_hw)
    feed.begin_call()
    feed.start(b, frame0, box, frame_hw, key, params)   # lane b starts a job on this call
    feed.put(b, frame)                                  # lane b's next frame
    boxes, share = feed.call(active)                    # one `advance` call; the state moves on

Both give the same boxes; a feed updates the `LaneStats` it is given (calls, bytes, packing, warm-up).
"""
from __future__ import annotations

import abc
import contextlib
import time
from collections.abc import Iterable, Iterator
from typing import Any, Generic, TypeVar

import jax
import numpy as np

from ..core import crops as _crops
from ..core import tracker as _tracker
from ..core.config import StapleConfig, TrackerParams
from ..core.geometry import Geometry
from ..io.validation import check_box
from .program import (
    Config,
    LaneInputs,
    advance_fn,
    color_table,
    default_params,
    empty_state,
    lane_params,
    lane_sharding,
    num_traces,
    static_config,
)
from .stats import LaneStats

__all__ = ["FrameFeed", "CanvasFeed", "CropFeed", "frame_feed"]

# The frame size a feed's calls carry: None (the whole canvas) for CanvasFeed, (h, w) for CropFeed
_FramesHW = TypeVar("_FramesHW", bound="tuple[int, int] | None")

# Crop sides "auto" rounds up to (powers of 2 and 1.5 x powers of 2): few sizes, so runs share programs
_CROP_SIDES = tuple(sorted({int(m * 2 ** k) for k in range(5, 16) for m in (1.0, 1.5)}))
# "auto" sizes the crop for the first boxes' reads times this, plus _CROP_PAD px: room for the target to
# grow (DSST scales up by at most scale_step^(S//2) per frame) before a call falls back to whole frames
_CROP_SLACK, _CROP_PAD = 1.25, 16


# the lanes' rows of a state, gathered on the device in one program (one compile per pair of widths)
_take_rows = jax.jit(lambda tree, rows: jax.tree.map(lambda leaf: leaf[rows], tree))


def _blank_inputs(width: int, frames_hw: tuple[int, int], origins: bool) -> LaneInputs:
    """Inputs of `width` lanes in which no lane is active: zero frames of frames_hw, frame_hw ones (a lane
    that starts nothing still gets a nonzero size), zero origins when `origins`."""
    none = np.zeros(width, bool)
    return LaneInputs(np.zeros((width,) + tuple(frames_hw) + (3,), np.uint8), np.ones((width, 2), np.float32),
                      np.zeros((width, 4), np.float32), np.zeros((width, 2), np.uint32), none, none.copy(),
                      np.zeros((width, 2), np.int32) if origins else None)


class FrameFeed(abc.ABC, Generic[_FramesHW]):
    """The device side of B lanes over one geometry and canvas (`CanvasFeed` and `CropFeed` pack frames).

    width: the lanes now (`set_width`); state: their TrackerState (leading axis width; sharded over the
    local devices with shard); lane_params: their numbers, host rows (a lane's row is set when it starts a
    job); default_params: the numbers a job without its own takes (the config's; None for a StaticConfig).
    A program (one per lane count and frame size) compiles in `warm_up` or, when new, before the call that
    needs it, with a call in which no lane is active, so that no frame's time includes a compilation."""

    crop_hw: tuple[int, int] | None = None

    def __init__(self, config: Config, geometry: Geometry, canvas_hw: tuple[int, int], batch_size: int,
                 shard: bool, stats: LaneStats):
        self.static, self.geometry, self.shard, self.stats = static_config(config), geometry, bool(shard), stats
        self.canvas_hw, self.batch_size = (int(canvas_hw[0]), int(canvas_hw[1])), int(batch_size)
        self.default_params = config.params() if isinstance(config, StapleConfig) else None
        self.color_table = color_table(config)
        if self.shard and self.color_table is not None:
            self.color_table = jax.device_put(self.color_table, jax.sharding.NamedSharding(
                lane_sharding(self.batch_size).mesh, jax.sharding.PartitionSpec()))
        # (width, frames_hw or None for the canvas) -> program
        self._programs: dict[tuple[int, tuple[int, int] | None], Any] = {}
        self._warm: set[tuple[int, tuple[int, int] | None]] = set()   # the keys of _programs called once (compiled)
        self._params_changed = False
        self._moves: set[tuple[int, int]] = set()    # (to, from) widths the lanes have moved between
        self.width = 0                               # set by set_width
        self._state: _tracker.TrackerState           # set by set_width
        self._inputs: LaneInputs                     # this call's, set by begin_call
        self.set_width(self.batch_size)

    # ------------------------------------------------------------------ lanes

    def set_width(self, width: int, rows: np.ndarray | None = None) -> None:
        """Run `width` lanes from now on: a state and numbers of that many lanes, either fresh (rows=None:
        every lane free) or gathered from the current lanes' rows (int[width], on the device)."""
        move = (int(width), self.width)              # (to, from)
        self.width = int(width)
        # placed as the program's outputs will be, so the second call sees the same input types as the
        # first (a host array there and sharded arrays later would trace the program twice)
        self._sharding = lane_sharding(self.width) if self.shard else None
        if rows is None:
            state = empty_state(self.static, self.geometry, self.canvas_hw, self.width)
            lane_row = default_params() if self.default_params is None else self.default_params
            self.lane_params = lane_params([lane_row] * self.width)
        else:
            # the first move between two widths compiles its gather: outside every frame's time (warm-up)
            t0 = time.perf_counter()
            state = jax.block_until_ready(_take_rows(self._state, np.asarray(rows, np.int32)))
            if move not in self._moves:
                self._moves.add(move)
                self.stats.warm_up_s += time.perf_counter() - t0
            self.lane_params = jax.tree.map(lambda leaf: leaf[rows], self.lane_params)
        self._state = jax.device_put(state, self._sharding)
        self._params_dev = jax.device_put(self.lane_params, self._sharding)

    @property
    def state(self) -> _tracker.TrackerState:
        return self._state

    def _set_lane_params(self, b: int, params: TrackerParams) -> None:
        """Lane b's numbers become `params` (host values); uploaded before the next call when they changed."""
        for rows, value in zip(self.lane_params, params):
            value = np.asarray(value, rows.dtype)
            if not np.array_equal(rows[b], value):
                rows[b] = value
                self._params_changed = True

    # ------------------------------------------------------------------ programs and warm-up

    def _program(self, width: int, frames_hw: tuple[int, int] | None):
        """The program for `width` lanes carrying frames of frames_hw (None: the whole canvas)."""
        key = (width, frames_hw)
        if key not in self._programs:
            self._programs[key] = advance_fn(self.static, self.geometry, self.canvas_hw, width, self.shard, frames_hw)
        return self._programs[key]

    def num_traces(self) -> int:
        """Traces (= compilations) of this feed's programs (shared with every feed of the same statics)."""
        return sum(num_traces(self.static, self.geometry, self.canvas_hw, w, self.shard, hw) for w, hw in self._programs)

    def _compile(self, width: int, frames_hw: tuple[int, int] | None) -> float:
        """Compile (when new) the program for `width` lanes and frames_hw with a call in which no lane is
        active. The current width's lanes keep their state and the seconds count in stats.warm_up_s;
        another width's program (a tail width compiled up front) is called on an empty state and the first
        lanes' numbers, its seconds only returned. Returns the seconds it took."""
        if (width, frames_hw) in self._warm:
            return 0.0
        t0 = time.perf_counter()
        current = width == self.width
        if current:
            state, params = self._state, self._params_dev
        else:
            sharding = lane_sharding(width) if self.shard else None
            state = jax.device_put(empty_state(self.static, self.geometry, self.canvas_hw, width), sharding)
            params = jax.device_put(jax.tree.map(lambda leaf: leaf[:width], self.lane_params), sharding)
        inputs = _blank_inputs(width, self.canvas_hw if frames_hw is None else frames_hw, frames_hw is not None)
        state, out, _ = self._program(width, frames_hw)(state, inputs, self.color_table, params)
        jax.block_until_ready(out.box_xywh)
        if current:
            self._state = state
        self._warm.add((width, frames_hw))
        elapsed = time.perf_counter() - t0
        if current:
            self.stats.warm_up_s += elapsed
        self.stats.crop_programs += frames_hw is not None
        return elapsed

    @abc.abstractmethod
    def warm_up(self, widths: Iterable[int] = ()) -> float:
        """Compile the current width's program and each of `widths`' (when not compiled yet). Returns the
        seconds it took."""

    @abc.abstractmethod
    def choose(self, boxes_and_sizes: Iterable, how: str = "median") -> None:
        """Size the lanes' frames from the first jobs' (init_box_xywh, frame_hw) pairs, when the feed does
        (how: "median" or "max", `CropFeed.choose`)."""

    # ------------------------------------------------------------------ one call

    @contextlib.contextmanager
    def _packing(self) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.stats.pack_s += time.perf_counter() - t0

    @abc.abstractmethod
    def begin_call(self) -> None:
        """Empty inputs for the next call (no lane active yet)."""

    @abc.abstractmethod
    def put(self, b: int, frame: np.ndarray) -> None:
        """Lane b's next frame (uint8[h, w, 3]) for this call."""

    def start(self, b: int, frame: np.ndarray, box: np.ndarray, frame_hw: tuple[int, int], key: np.ndarray,
              params: TrackerParams) -> None:
        """Lane b starts a job on this call: its frame 0, box f32[4], real size (h, w), raw PRNG key u32[2]
        and numbers (host values, already checked)."""
        with self._packing():
            self._inputs.frame_hw[b] = frame_hw
            self._inputs.init_box_xywh[b] = box
            self._inputs.keys[b] = key
            self._inputs.reset[b] = True
            self._set_lane_params(b, params)
            self._started(b, frame, box, frame_hw)

    @abc.abstractmethod
    def _started(self, b: int, frame: np.ndarray, box: np.ndarray, frame_hw: tuple[int, int]) -> None:
        """Lane b's frame 0 (its inputs and numbers already set) for this call."""

    @abc.abstractmethod
    def _frames_hw(self, active: np.ndarray) -> _FramesHW:
        """The frame size of this call's program (None: the whole canvas); compiled first when new."""

    @abc.abstractmethod
    def _pack(self, active: np.ndarray, frames_hw: _FramesHW) -> LaneInputs:
        """This call's inputs for the program of frames_hw, the lanes' frames packed."""

    @abc.abstractmethod
    def _took(self, regions: np.ndarray | None) -> None:
        """What the call returned besides the state and boxes (the crop program's next read regions)."""

    def call(self, active: np.ndarray) -> tuple[np.ndarray, float]:
        """One `advance` call on this call's inputs (active: bool[width], some lane active); the state
        moves on. The lanes' numbers are uploaded first when some lane's changed. Returns (boxes
        f32[width, 4] on the host, each active lane's share of the call's wall time)."""
        num_active = int(active.sum())
        if self._params_changed:
            self._params_dev = jax.device_put(self.lane_params, self._sharding)
            self._params_changed = False
        frames_hw = self._frames_hw(active)
        with self._packing():
            inputs = self._pack(active, frames_hw)
        t0 = time.perf_counter()
        self._state, out, regions = self._program(self.width, frames_hw)(self._state, inputs, self.color_table,
                                                                          self._params_dev)
        out_boxes = np.asarray(out.box_xywh)      # blocks until the call is done
        self._took(regions)
        elapsed = time.perf_counter() - t0
        self.stats.count_call(self.width, num_active, inputs.frames.nbytes, elapsed)
        return out_boxes, elapsed / num_active


class CanvasFeed(FrameFeed[None]):
    """Every lane's whole frame, padded (bottom/right, zeros) into the canvas: one program per width."""

    def set_width(self, width: int, rows: np.ndarray | None = None) -> None:
        super().set_width(width, rows)
        self._program(self.width, None)

    def warm_up(self, widths: Iterable[int] = ()) -> float:
        return sum(self._compile(w, None) for w in (self.width, *widths))

    def begin_call(self) -> None:
        self._inputs = _blank_inputs(self.width, self.canvas_hw, origins=False)

    def put(self, b: int, frame: np.ndarray) -> None:
        with self._packing():
            self._inputs.frames[b, :frame.shape[0], :frame.shape[1]] = frame

    def _started(self, b: int, frame: np.ndarray, box: np.ndarray, frame_hw: tuple[int, int]) -> None:
        self._inputs.frames[b, :frame.shape[0], :frame.shape[1]] = frame

    def _frames_hw(self, active: np.ndarray) -> None:
        self._compile(self.width, None)
        return None

    def _pack(self, active: np.ndarray, frames_hw: None) -> LaneInputs:
        return self._inputs._replace(active=active)

    def choose(self, boxes_and_sizes: Iterable, how: str = "median") -> None:
        """Nothing to size: every lane carries its whole frame."""

    def _took(self, regions: np.ndarray | None) -> None:
        """Nothing besides the state and boxes."""


class CropFeed(FrameFeed[tuple[int, int]]):
    """Every lane carries its crop of its frame around what the step reads (crop_hw="auto" or (h, w)):
    every lane's next read region (host copy, i32[width, 2, 2] inclusive frame-pixel bounds), the crop
    program and the larger fallback.

    At a call each active lane's crop is cut from its frame with the region centred (the origin clipped so
    the crop stays inside the frame; a frame smaller than the crop is padded with zeros, never read:
    reads clamp at the real size). A region larger than the crop on some axis (a big target, one that
    grew, re-detection around a large box) sends that whole call to a larger program: the whole canvas
    at zero origins with crop_hw=(h, w), the smallest size that holds every lane with "auto" (each
    compiled on first use). Exact either way; counted in stats.fallback_calls / fallback_lanes (lanes
    that did not fit) and stats.crop_programs (sizes compiled). A tail width's program compiles at its
    first tail (the crop size may have changed by then)."""

    def __init__(self, config: Config, geometry: Geometry, canvas_hw: tuple[int, int], batch_size: int,
                 shard: bool, stats: LaneStats, crop_hw: str | tuple[int, int] = "auto"):
        self.auto = crop_hw == "auto"
        if not self.auto:
            try:
                h, w = (int(v) for v in crop_hw)
            except (TypeError, ValueError):
                raise ValueError(f'crop_hw must be None, "full", "auto" or (h, w), got {crop_hw!r}') from None
            if h < 1 or w < 1:
                raise ValueError(f"crop_hw must be positive, got {crop_hw!r}")
        self.regions = np.zeros((int(batch_size), 2, 2), np.int32)
        self._raw: dict[int, np.ndarray] = {}     # this call's frame of each lane that has one
        self._region_warm = False
        static = static_config(config)
        self._init_region = jax.jit(lambda box, hw, p: _crops.init_read_region(static, geometry, box, hw, p))
        self._step_region = jax.jit(lambda state, p: _crops.read_region(static, geometry, state, p))
        super().__init__(config, geometry, canvas_hw, batch_size, shard, stats)
        self.crop_hw = None if self.auto else self._fit((h, w))

    def _fit(self, hw) -> tuple[int, int]:
        """A crop no larger than the canvas on either axis."""
        return min(int(hw[0]), self.canvas_hw[0]), min(int(hw[1]), self.canvas_hw[1])

    def set_width(self, width: int, rows: np.ndarray | None = None) -> None:
        super().set_width(width, rows)
        self.regions = np.zeros((self.width, 2, 2), np.int32) if rows is None else self.regions[rows]

    def _lane_row(self, b: int) -> TrackerParams:
        return jax.tree.map(lambda rows: rows[b], self.lane_params)

    def _step_size(self, box, frame_hw, params: TrackerParams) -> np.ndarray:
        """Size (i32[2]) of what the first step after init reads for this box, the target in the open (far
        from the border, no motion), clipped to the frame."""
        box = check_box(box, tuple(int(v) for v in frame_hw))
        center, target = _tracker.box_to_center(np.asarray(box, np.float32))
        far = np.full(2, 1e5, np.float32)
        mid = far / 2
        # the fields read_region does not read stay None (empty pytree leaves)
        fields: dict[str, Any] = dict.fromkeys(_tracker.TrackerState._fields)
        fields.update(center_yx=mid, prev_center_yx=mid, anchor_center_yx=mid, anchor_velocity_yx=np.zeros(2, np.float32),
                      base_target_hw=np.maximum(np.floor(np.asarray(target) + 0.5), 1.0).astype(np.float32),
                      scale_factor=np.float32(1.0), min_scale_factor=np.float32(0.0), frame_hw=far,
                      unreliable_run=np.int32(0))
        lo, hi = self._step_region(_tracker.TrackerState(**fields), params)
        return np.minimum(np.asarray(hi) - np.asarray(lo) + 1, np.asarray(frame_hw, np.int64))

    def _side(self, hw) -> tuple[int, int]:
        """Each side rounded up to _CROP_SIDES, at most the canvas."""
        side = lambda n: next((v for v in _CROP_SIDES if v >= n), int(np.ceil(n)))
        return self._fit(tuple(side(n) for n in hw))

    def own_crop(self, box, frame_hw) -> tuple[int, int] | None:
        """The crop one job would take alone: its first step's read with the slack, at most its frame (a
        region never leaves the frame, so a larger crop is never needed), each side rounded up to
        _CROP_SIDES (at most the canvas). None for a box `check_box` refuses (the job fails later)."""
        default = self._lane_row(0) if self.default_params is None else self.default_params
        try:
            need = self._step_size(box, frame_hw, default)
        except ValueError:
            return None
        return self._side(np.minimum(need * _CROP_SLACK + _CROP_PAD, np.asarray(frame_hw, np.float64)))

    def choose(self, boxes_and_sizes: Iterable, how: str = "median") -> None:
        """crop_hw="auto": the crop that holds the median first-step read over these jobs, with slack, each
        side rounded up to _CROP_SIDES and at most the canvas (calls that need more take a larger size,
        `_size_for`); how="max": the largest of the jobs' `own_crop`s (a group of jobs of one crop class,
        `GeometryScheduler`). Nothing when already chosen or no box is usable."""
        if self.crop_hw is not None:
            return
        if how == "max":
            own = [hw for hw in (self.own_crop(box, size) for box, size in boxes_and_sizes) if hw is not None]
            if own:
                self.crop_hw = self._fit(tuple(int(v) for v in np.max(np.asarray(own), axis=0)))
            return
        default = self._lane_row(0) if self.default_params is None else self.default_params
        needs = []
        for box, hw in boxes_and_sizes:
            try:
                needs.append(self._step_size(box, hw, default))
            except ValueError:
                continue
        if not needs:
            return
        need = np.median(np.asarray(needs, np.float64), axis=0)
        self.crop_hw = self._side(need * _CROP_SLACK + _CROP_PAD)

    def warm_up(self, widths: Iterable[int] = ()) -> float:
        """Compile the crop program of the current width once the crop size is known (the fallback and the
        tail widths compile on first use), and the host's init-region function."""
        if self.crop_hw is None:
            return 0.0
        elapsed = 0.0
        if not self._region_warm:
            t0 = time.perf_counter()
            jax.block_until_ready(self._init_region(np.asarray([0, 0, 2, 2], np.float32), np.full(2, 8, np.float32),
                                                    self._lane_row(0)))
            self._region_warm = True
            elapsed = time.perf_counter() - t0
            self.stats.warm_up_s += elapsed
        return elapsed + self._compile(self.width, self.crop_hw)

    def begin_call(self) -> None:
        self._inputs = _blank_inputs(self.width, (0, 0), origins=True)
        self._raw = {}

    def put(self, b: int, frame: np.ndarray) -> None:
        self._raw[b] = frame        # cut when the call is made, from the region the last call returned

    def _started(self, b: int, frame: np.ndarray, box: np.ndarray, frame_hw: tuple[int, int]) -> None:
        """Frame 0's crop must hold what init reads (the lane's numbers are already set)."""
        self._raw[b] = frame
        lo, hi = self._init_region(np.asarray(box, np.float32), np.asarray(frame_hw, np.float32), self._lane_row(b))
        self.regions[b] = (np.asarray(lo), np.asarray(hi))

    def _size_for(self, need: np.ndarray, crop_hw: tuple[int, int]) -> tuple[int, int]:
        """The size of a call whose lanes' regions need `need` (i32[2], the largest over the active lanes),
        crop_hw the chosen crop: crop_hw when it holds them; else the whole canvas (crop_hw=(h, w)), or with
        "auto" the smallest _CROP_SIDES size (per axis, at most the canvas) that holds them."""
        if np.all(need <= np.asarray(crop_hw)):
            return crop_hw
        if not self.auto:
            return self.canvas_hw
        side = lambda n, c: max(next((v for v in _CROP_SIDES if v >= n), c), c)
        return self._fit(tuple(side(int(n), int(c)) for n, c in zip(need, crop_hw)))

    def _frames_hw(self, active: np.ndarray) -> tuple[int, int]:
        """Choose the size ("auto", from the lanes starting now, when not chosen yet) and this call's
        program (`_size_for`); a new one compiles first, outside the call's time."""
        if self.crop_hw is None:
            inputs = self._inputs
            self.choose((inputs.init_box_xywh[b], inputs.frame_hw[b]) for b in np.flatnonzero(inputs.reset))
            if self.crop_hw is None:       # nothing to size it by (cannot happen: some lane is active)
                self.crop_hw = self.canvas_hw
        chosen = self.crop_hw
        self._compile(self.width, chosen)
        lanes = np.flatnonzero(active)
        sizes = self.regions[lanes, 1] - self.regions[lanes, 0] + 1
        crop_hw = self._size_for(sizes.max(axis=0), chosen)
        if crop_hw != chosen:
            self.stats.fallback_calls += 1
            self.stats.fallback_lanes += int(np.any(sizes > np.asarray(chosen), axis=1).sum())
            self._compile(self.width, crop_hw)
        return crop_hw

    def _pack(self, active: np.ndarray, frames_hw: tuple[int, int]) -> LaneInputs:
        """Each active lane's crop of its frame with its region centred, the origin clipped so the crop
        stays inside the frame (a region no larger than the crop then always fits; zeros beyond a frame
        smaller than the crop). frames_hw = canvas_hw gives the whole frames at origin 0."""
        (ch, cw), crop = frames_hw, np.asarray(frames_hw)
        crops = np.zeros((self.width, ch, cw, 3), np.uint8)
        origins = np.zeros((self.width, 2), np.int32)
        for b in np.flatnonzero(active).tolist():
            frame, (lo, hi) = self._raw[b], self.regions[b]
            o = np.clip(lo - (crop - (hi - lo + 1)) // 2, 0, np.maximum(np.asarray(frame.shape[:2]) - crop, 0))
            piece = frame[o[0]:o[0] + ch, o[1]:o[1] + cw]
            crops[b, :piece.shape[0], :piece.shape[1]] = piece
            origins[b] = o
        return self._inputs._replace(frames=crops, origins=origins, active=active)

    def _took(self, regions: np.ndarray | None) -> None:
        self.regions = np.array(regions)          # fetched with the boxes: where each lane reads next


def frame_feed(config: Config, geometry: Geometry, canvas_hw: tuple[int, int], batch_size: int, shard: bool,
               stats: LaneStats, crop_hw: str | tuple[int, int] | None = None) -> FrameFeed:
    """The feed that crop_hw asks for: None or "full" whole frames (`CanvasFeed`), "auto" or (h, w) crops
    (`CropFeed`)."""
    if crop_hw is None or (isinstance(crop_hw, str) and crop_hw == "full"):
        return CanvasFeed(config, geometry, canvas_hw, batch_size, shard, stats)
    return CropFeed(config, geometry, canvas_hw, batch_size, shard, stats, crop_hw)
