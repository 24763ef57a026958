"""The public entry points: `make_tracker`, `track`, and an OpenCV-style wrapper.

    tracker = make_tracker(configs.staple())
    state = tracker.init(frame, box_xywh)       # frame uint8[H, W, 3] RGB; box (x, y, w, h) 0-based
    state, out = tracker.step(state, frame)     # out.box_xywh f32[4] + diagnostics

`tracker.init` and `tracker.step` are jitted pure functions of arrays, so `jax.jit(tracker.step)` and
`jax.vmap(tracker.step)` work as they would on any JAX function.

The compiled programs belong to the config's static part (`config.static()`); its numbers
(`config.params()`) are a traced argument, so Trackers whose configs differ only in numbers (another
lambda_apce, another learning rate) share one compiled init and step.
"""
from __future__ import annotations

import dataclasses
import functools
import itertools
import os
import weakref
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Literal, cast, overload

import jax
import numpy as np
from jax.typing import ArrayLike

from .core import tracker as _tracker
from .core.config import StapleConfig, StaticConfig, TrackerParams
from .core.features.color_names import color_table_for  # noqa: F401 (public here too: api.color_table_for)
from .core.geometry import Geometry, fixed_geometry, geometry_for
from .io.live import Feed, FrameResult, LiveFrame, LiveSource, follow
from .io.validation import as_rgb_uint8, check_box, check_frame, describe

__all__ = ["Tracker", "make_tracker", "track", "track_stream", "FrameResult", "CvTracker", "color_table_for",
           "resolve_config"]

Frame = np.ndarray | jax.Array                  # uint8[H, W, 3] RGB
Box = np.ndarray | jax.Array | Sequence[float]  # (x, y, w, h), 0-based pixels
KeyArray = np.ndarray | jax.Array               # jax.random.PRNGKey(seed): uint32[2], or a typed key array []
Key = KeyArray | int | None                     # a key, an int seed, or None (PRNGKey(0))
InitFn = Callable[[Frame, ArrayLike, KeyArray, TrackerParams], _tracker.TrackerState]
StepFn = Callable[[_tracker.TrackerState, Frame, TrackerParams], tuple[_tracker.TrackerState, _tracker.StepOutput]]
_Origin = tuple[StaticConfig, Geometry]   # the static config and geometry of the Tracker that made a state


@functools.lru_cache(maxsize=64)
def _jitted_functions(config: StaticConfig, geometry: Geometry) -> tuple[InitFn, StepFn]:
    """One pair of jitted init(frame, box_xywh, key, params) and step(state, frame, params) per (static
    config, geometry), shared by every Tracker built from them (whatever their numbers), so a new Tracker
    (or a new sequence in `track`) reuses the compiled programs."""
    table, _ = color_table_for(config)

    def checked_init(frame: Frame, box_xywh: ArrayLike, key: KeyArray, params: TrackerParams) -> _tracker.TrackerState:
        return _tracker.init(config, geometry, frame, box_xywh, key, color_table=table, params=params)

    def checked_step(state: _tracker.TrackerState, frame: Frame,
                     params: TrackerParams) -> tuple[_tracker.TrackerState, _tracker.StepOutput]:
        check_frame(frame, state.frame_hw_marker.shape[-2:])   # static shapes: runs at trace time only
        return _tracker.step(config, geometry, state, frame, table, params=params)
    return jax.jit(checked_init), jax.jit(checked_step)


# Which (static config, geometry) made a state: keyed by id() of the state's cf_num_f array (a fresh
# array in every state init and step return), dropped when that array dies. Lets `step` say which
# config fields differ when it is handed a state another Tracker made, instead of a shape error
# from deep inside the trace.
_ORIGINS: dict[int, tuple[weakref.ref, _Origin]] = {}


def _remember_origin(state: _tracker.TrackerState, origin: _Origin) -> None:
    leaf = getattr(state, "cf_num_f", None)
    if leaf is None or isinstance(leaf, jax.core.Tracer):
        return
    key = id(leaf)

    def forget(_: weakref.ref) -> None:
        _ORIGINS.pop(key, None)
    try:
        ref = weakref.ref(leaf, forget)
    except TypeError:          # an array type without weak references: no diagnosis for it
        return
    _ORIGINS[key] = (ref, origin)


def _origin_of(state: _tracker.TrackerState) -> _Origin | None:
    """(StaticConfig, Geometry) of the Tracker that made `state`, or None when unknown."""
    leaf = getattr(state, "cf_num_f", None)
    entry = _ORIGINS.get(id(leaf))
    return entry[1] if entry is not None and entry[0]() is leaf else None


def _differences(made: StaticConfig, here: StaticConfig, limit: int = 6) -> str:
    """'template_kind ('hog' there, 'cn_grey_hog' here), redetection (...), ...' between two StaticConfigs."""
    names = [f.name for f in dataclasses.fields(here) if getattr(made, f.name) != getattr(here, f.name)]
    text = ", ".join(f"{n} ({getattr(made, n)!r} there, {getattr(here, n)!r} here)" for n in names[:limit])
    return text + (f" and {len(names) - limit} more" if len(names) > limit else "")


@dataclasses.dataclass(frozen=True)
class Tracker:
    """A config and a geometry bound to the jitted `init(frame, box_xywh, key=None)` and `step(state, frame)`.

    With geometry None (a config whose shapes depend on the first box: geometry "bucketed" or "exact"),
    `init` computes the geometry of its box and binds it; `step` then runs in that geometry and refuses a
    state made in another one. Use one Tracker per sequence, or `track` / the batched scheduler."""

    config: StapleConfig
    geometry: Geometry | None
    # what init and the first reads bind: "geometry", "params", "static", "jitted", "jitted_for"
    _bound: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    @property
    def color_names_source(self) -> str:
        """Which Color Names table the template uses: 'w2c:<path>', 'fallback', or 'unused'."""
        return color_table_for(self.config)[1]

    @property
    def active_geometry(self) -> Geometry:
        """The geometry `step` runs in: the given one, or the one bound by the last `init`."""
        geometry = self.geometry if self.geometry is not None else self._bound.get("geometry")
        if geometry is None:
            raise RuntimeError(f'geometry="{self.config.geometry}" is set by the first box: call init first')
        return geometry

    @property
    def params(self) -> TrackerParams:
        """The config's numbers (`config.params()`), on the device: the traced argument of init and step."""
        if "params" not in self._bound:
            with jax.ensure_compile_time_eval():   # device arrays even when first asked inside a trace
                self._bound["params"] = jax.device_put(self.config.params())
        return self._bound["params"]

    def _jitted(self) -> tuple[InitFn, StepFn]:
        geometry = self.active_geometry
        if self._bound.get("jitted_for") != geometry:
            self._bound["jitted"] = _jitted_functions(self._static(), geometry)
            self._bound["jitted_for"] = geometry
        return self._bound["jitted"]

    @property
    def _init_jit(self) -> InitFn:
        return self._jitted()[0]

    @property
    def _step_jit(self) -> StepFn:
        return self._jitted()[1]

    def init(self, frame: Frame, box_xywh: Box, key: Key = None) -> _tracker.TrackerState:
        """Start tracking `box_xywh` in `frame` (validated on the host when concrete). `key`: a
        jax.random.PRNGKey for the re-detection's draws, or an int seed (default PRNGKey(0))."""
        check_frame(frame)
        if not isinstance(box_xywh, jax.core.Tracer):
            box_xywh = check_box(box_xywh, frame.shape[:2])
        key = _check_key(key)
        if self.geometry is None:
            if isinstance(box_xywh, jax.core.Tracer):
                raise ValueError(f'geometry="{self.config.geometry}" needs a concrete first box: pass geometry= '
                                 'to make_tracker to trace init')
            self._bound["geometry"] = geometry_for(self.config, box_xywh, frame.shape[:2])
        state = self._init_jit(frame, box_xywh, key, self.params)
        _remember_origin(state, (self._static(), self.active_geometry))
        return state

    def _static(self) -> StaticConfig:
        if "static" not in self._bound:
            self._bound["static"] = self.config.static()
        return self._bound["static"]

    def _check_origin(self, state: _tracker.TrackerState) -> None:
        """ValueError naming the config fields (or the geometry) that differ when `state` was made by a
        Tracker of another static config; nothing when the state's maker is unknown or the same."""
        origin = _origin_of(state)
        if origin is None:
            return
        static, geometry = origin
        if static != self._static():
            raise ValueError(f"this state was made by a Tracker of another config; its static fields differ: "
                             f"{_differences(static, self._static())}: step a state with the Tracker that made it")
        if geometry != self.active_geometry:
            raise ValueError("this state was made in another geometry than the Tracker's (a box of another "
                             "aspect bucket): use one Tracker per sequence, or js.track")

    def step(self, state: _tracker.TrackerState, frame: Frame) -> tuple[_tracker.TrackerState, _tracker.StepOutput]:
        """Track one frame: (state, frame) -> (state, StepOutput)."""
        if not isinstance(state, _tracker.TrackerState):
            hint = (" (did you pass step's whole output? unpack it: state, out = tracker.step(state, frame))"
                    if isinstance(state, tuple) else "")
            raise ValueError(f"step needs the TrackerState made by init or by the previous step, got "
                             f"{type(state).__name__}{hint}")
        if not isinstance(frame, jax.core.Tracer):       # on the host: before any tracing
            check_frame(frame, state.frame_hw_marker.shape[-2:])
        self._check_origin(state)
        geometry = self.active_geometry
        h, w = (geometry.bacf_cells,) * 2 if self.config.bacf else geometry.cf_response_hw   # the filter's grid
        if tuple(state.cf_num_f.shape[-2:]) != (h, w // 2 + 1) or \
                state.scale_num_f.shape[-2] != geometry.num_scale_features(self.config):
            raise ValueError("this state was made in another geometry than the Tracker's (a box of another "
                             "aspect bucket): use one Tracker per sequence, or js.track")
        try:
            new_state, out = self._step_jit(state, frame, self.params)
        except TypeError as exc:
            if "shape" not in str(exc):
                raise
            # a state of unknown origin whose arrays do not fit this config (built by hand, or by a
            # transformation): say so instead of the shape error from inside the trace
            raise ValueError(f"this state does not fit this Tracker's config (its arrays have other shapes: was "
                             f"it made by a Tracker of another config?): {' '.join(str(exc).split())}") from None
        _remember_origin(new_state, (self._static(), geometry))
        return new_state, out


def _check_key(key: object) -> KeyArray:
    """None -> PRNGKey(0); an int -> PRNGKey(int); a key array passes; anything else is a ValueError.
    An array passes by its shape and dtype (any array type that has them)."""
    if key is None:
        return jax.random.PRNGKey(0)
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        return jax.random.PRNGKey(int(key))
    if isinstance(key, jax.core.Tracer):
        return key
    shape, dtype = getattr(key, "shape", None), getattr(key, "dtype", None)
    if shape is not None and dtype is not None and jax.dtypes.issubdtype(dtype, jax.dtypes.prng_key) \
            and tuple(shape) == ():
        return cast(KeyArray, key)
    if shape is not None and tuple(shape) == (2,) and np.dtype(dtype) == np.uint32:
        return cast(KeyArray, key)
    raise ValueError(f"key must be jax.random.PRNGKey(seed) (uint32[2]) or an int seed, got {describe(key)}")


def resolve_config(config: StapleConfig | str | None) -> StapleConfig:
    """The StapleConfig a public entry point was given: a StapleConfig as it is, a preset name ('staple',
    'ours', ...: `jaxstaple.configs`, as `jaxstaple track --tracker` takes it) as that preset, None as Staple.
    ValueError naming the presets for an unknown name, and for anything else (a StaticConfig, a dict)."""
    from . import configs
    if config is None:
        return configs.staple()
    if isinstance(config, StapleConfig):
        return config
    if isinstance(config, str):
        return configs.by_name(config)          # ValueError: unknown tracker 'x'; known: ...
    hint = " (a StaticConfig has no numbers: pass the StapleConfig itself)" if isinstance(config, StaticConfig) else ""
    raise ValueError(f"config must be a StapleConfig, a preset name ({', '.join(sorted(configs.PRESETS))}) or None, "
                     f"got {describe(config)}{hint}")


def make_tracker(config: StapleConfig | str | None = None, geometry: Geometry | None = None) -> Tracker:
    """A Tracker for `config`: a StapleConfig, a preset name ('staple', 'ours', ...) or None (Staple). With
    `config.geometry` "exact" or "bucketed" and no geometry, the Tracker takes its geometry from the box
    given to `init` (`jaxstaple.core.geometry.geometry_for`)."""
    config = resolve_config(config)
    if geometry is not None and not isinstance(geometry, Geometry):
        raise ValueError(f"geometry must be a jaxstaple.core.geometry.Geometry (fixed_geometry(config), "
                         f"geometry_for(config, box)) or None, got {type(geometry).__name__}")
    if geometry is None and config.geometry == "fixed":
        geometry = fixed_geometry(config)
    return Tracker(config, geometry)


@overload
def track(config: StapleConfig | str | None, frames: Frame | Iterable[Frame], box_xywh: Box, *, key: Key = None,
          return_outputs: Literal[False] = False) -> np.ndarray: ...


@overload
def track(config: StapleConfig | str | None, frames: Frame | Iterable[Frame], box_xywh: Box, *, key: Key = None,
          return_outputs: Literal[True]) -> tuple[np.ndarray, list[_tracker.StepOutput]]: ...


@overload
def track(config: StapleConfig | str | None, frames: Frame | Iterable[Frame], box_xywh: Box, *, key: Key = None,
          return_outputs: bool = False) -> np.ndarray | tuple[np.ndarray, list[_tracker.StepOutput]]: ...


def track(config: StapleConfig | str | None, frames: Frame | Iterable[Frame], box_xywh: Box, *, key: Key = None,
          return_outputs: bool = False) -> np.ndarray | tuple[np.ndarray, list[_tracker.StepOutput]]:
    """Track `box_xywh` through `frames` (uint8[T, H, W, 3] or any iterable of uint8[H, W, 3] RGB) with
    `config` (a StapleConfig, a preset name such as 'staple' or 'ours', or None: Staple).
    Returns float32[T, 4] boxes (x, y, w, h), row 0 = the given box; with return_outputs, also the list
    of per-frame StepOutputs (frames 1..T-1)."""
    config = resolve_config(config)
    boxes: list[tuple[float, ...]] = []
    outs = []
    for result in _stream(config, _frames_of(frames), box_xywh, key):
        boxes.append(result.box)
        if return_outputs and result.output is not None:
            outs.append(result.output)
    result_boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    return (result_boxes, outs) if return_outputs else result_boxes


def track_stream(config: StapleConfig | str | None, frames: Frame | Iterable[Frame] | LiveSource | str,
                 box_xywh: Box, *, key: Key = None, realtime: bool = False,
                 stall_timeout: float | None = None) -> Iterator[FrameResult]:
    """Track `box_xywh` through `frames`, lazily: yields each frame's `FrameResult` (frame index, capture
    time, box, reliable / lost, redetected, latency_ms, dropped_before, the StepOutput) as soon as it is
    computed, so a capture loop of your own drives it one frame at a time:

        for r in js.track_stream("ours", Feed(camera_frames(), realtime=True), (x, y, w, h)):
            gimbal.point_at(r.box) if r.reliable else gimbal.hold()

    `frames`: any iterable of uint8[H, W, 3] RGB frames (a generator, a list, uint8[T, H, W, 3]), a
    `jaxstaple.io.live.Feed`, or a source `jaxstaple track` takes (a camera index '0', a stream URL, a
    GStreamer pipeline, a video, a folder, a glob; `io.live.open_live`, `io.frames.open_source`; a
    pathlib.Path names a file or folder, an int >= 0 a camera). realtime:
    frames are read on a thread that keeps only the newest (the tracker never falls behind; a frame replaced
    while the step was busy counts in `dropped_before`); only for frames that arrive at their own pace: a
    live source by name, a video / folder / glob by name (played at its rate, 30 fps for images), or a Feed
    (`Feed(camera_frames(), realtime=True)`; `pace_fps=` plays a list at a rate): a list, array or generator
    with realtime=True is a ValueError (it is read as fast as it can be: real time would keep its last frame
    only). stall_timeout: seconds without a frame before `io.live.StallError` (a number > 0, or 0: wait for
    ever; None: wait for ever, or 10 s for a live source given by name); checked as `track --stall-timeout`
    is (ValueError for a negative, NaN or infinite value). The first frame initialises on `box_xywh` (its result
    carries that box). `track` and `jaxstaple track` run the same loop (`io.live.follow`)."""
    config = resolve_config(config)
    items = _frames_of(frames, realtime=realtime, stall_timeout=stall_timeout, by_name=True)
    return _stream(config, items, box_xywh, key)


def _frames_of(frames: object, *, realtime: bool = False, stall_timeout: float | None = None,
               by_name: bool = False) -> Iterator[Frame]:
    """What `track` / `track_stream` iterate: the frames (a time-first array row by row; with by_name, a
    source by name, opened), in a Feed (reader thread) when real time or live; ValueError for what is not
    frames, for a stall_timeout that is not a number of seconds >= 0 (`io.live.stall_timeout_of`, the check
    of `track --stall-timeout`), and for realtime over frames nobody paces (a list, an array, a generator:
    read as fast as they can be, real time would keep only the last)."""
    from .io.live import DEFAULT_STALL_TIMEOUT, is_live, open_live, stall_timeout_of
    timeout: float | None = None
    if stall_timeout is not None:
        try:
            timeout = stall_timeout_of(stall_timeout)
        except ValueError as exc:
            raise ValueError(f"stall_timeout {exc}") from None
    pace: float | None = None
    if by_name and isinstance(frames, os.PathLike):     # a pathlib.Path is the file it names
        frames = os.fspath(frames)
    if by_name and isinstance(frames, int) and not isinstance(frames, bool) and frames >= 0:
        frames = str(frames)                           # an int is a camera index, as cv2.VideoCapture(0)
    if isinstance(frames, (str, bytes, os.PathLike)) and not (by_name and isinstance(frames, str)):
        if by_name:
            raise ValueError(f"a source by name is a str (a camera index '0', a stream URL, a video, folder or "
                             f"glob) or a pathlib.Path, got {describe(frames)}")
        raise ValueError(f"track takes frames, not a source name ({describe(frames)}): read a video, folder, glob, "
                         f"camera or stream by name with jaxstaple.track_stream(config, SOURCE, box)")
    if by_name and isinstance(frames, str):
        if is_live(frames):
            frames = open_live(frames)
            timeout = DEFAULT_STALL_TIMEOUT if timeout is None else timeout
        else:
            from .io.frames import open_source
            from .io.live import positioned
            source = open_source(frames)
            pace = (source.fps or 30.0) if realtime else None                   # a file: played at its rate
            # with the video's positions (source_ms), as a file:// URL's frames carry theirs
            frames = positioned(source, live_frames=not (realtime or timeout))
        if realtime and isinstance(frames, LiveSource) and frames.ends:        # a file:// URL: played at its rate
            pace = frames.fps or 30.0
    shape = getattr(frames, "shape", None)
    if shape is not None and len(shape) != 4:
        raise ValueError(f"frames must be uint8[T, H, W, 3] (time first) or an iterable of uint8[H, W, 3], got "
                         f"shape {tuple(shape)}" + ("; for one frame pass frames[None]" if len(shape) == 3 else ""))
    if isinstance(frames, Feed):
        return cast(Iterator[Frame], frames)            # a Feed of the caller's (its own realtime and timeout)
    if realtime and pace is None and not (isinstance(frames, LiveSource) and not frames.ends):
        raise ValueError(f"realtime=True needs frames that arrive at their own pace (a camera or stream by name, "
                         f"or a video, folder or glob by name, played at its rate), got {describe(frames)}: a list, "
                         f"array or generator is read as fast as it can be, so real time would keep only its last "
                         f"frame; pass jaxstaple.io.live.Feed(frames, realtime=True, pace_fps=FPS) to play it at "
                         f"FPS, or a paced generator as Feed(gen(), realtime=True)")
    if isinstance(frames, LiveSource) or realtime or timeout:
        return cast(Iterator[Frame], Feed(cast(Any, frames), realtime=realtime, stall_timeout=timeout or None,
                                          pace_fps=pace))
    try:
        return iter(cast(Iterable[Frame], frames))
    except TypeError:
        raise ValueError(f"frames must be uint8[T, H, W, 3] or an iterable of uint8[H, W, 3] frames, got "
                         f"{describe(frames)}") from None


class _Keyed:
    """A Tracker whose init takes one key (what `io.live.follow` calls: init(frame, box), step(state, frame))."""

    def __init__(self, tracker: Tracker, key: Key) -> None:
        self._tracker, self._key = tracker, key

    def init(self, frame: Frame, box_xywh: np.ndarray) -> _tracker.TrackerState:
        return self._tracker.init(frame, box_xywh, self._key)

    def step(self, state: _tracker.TrackerState, frame: Frame) -> tuple[_tracker.TrackerState, _tracker.StepOutput]:
        return self._tracker.step(state, frame)


def _stream(config: StapleConfig, frames: Iterator[Frame], box_xywh: Box, key: Key) -> Iterator[FrameResult]:
    """The generator of `track` and `track_stream`: the first frame sets the geometry and checks the box,
    then `io.live.follow` (the one loop); a Feed is closed however the loop ends."""
    try:
        try:
            first = next(frames)
        except StopIteration:
            raise ValueError("frames is empty: need at least one frame") from None
        image = first.image if isinstance(first, LiveFrame) else first
        check_frame(image, what="frame 0")
        box = check_box(box_xywh, image.shape[:2])
        trk = make_tracker(config, geometry_for(config, box, image.shape[:2]))
        live = frames if isinstance(frames, Feed) else None
        realtime = live is not None and live.realtime        # compile before the live frames, then settle
        # a source that runs on while the step compiles: start on its newest frame after the compile
        fresh = realtime and live is not None and not live.paced
        settle = (lambda: live.settle(probe=True)) if fresh and live is not None else live.settle if realtime and live else None
        yield from follow(_Keyed(trk, key), itertools.chain([first], frames), box, warm_up=realtime, ready=settle,
                          fresh_start=fresh)
    finally:
        if isinstance(frames, Feed):
            frames.close()


class CvTracker:
    """OpenCV tracker interface: `init(frame, box)` then `update(frame) -> (ok, box)`, BGR frames as cv2
    gives them (grey [H, W] or [H, W, 1] and BGRA accepted), boxes as (x, y, w, h) tuples in pixels.

    Replace `cv2.TrackerCSRT_create()` by `jaxstaple.CvTracker()`. `update` returns what OpenCV's
    trackers do: `(ok, (x, y, w, h))` with ints (rounded; w, h >= 1), so `cv2.rectangle(frame, box, ...)`
    works; the float box is `last_box_xywh` and the whole StepOutput `last_output`. `ok` is False when
    the tracker reports the target lost (the confidence test of the 'ours' tracker; always True for
    plain Staple).
    """

    def __init__(self, config: StapleConfig | str | None = None) -> None:
        self._config = resolve_config(config)     # a preset name or None (Staple) too
        self._tracker: Tracker | None = None
        self._state: _tracker.TrackerState | None = None
        self.last_output: _tracker.StepOutput | None = None
        self.last_box_xywh: tuple[float, ...] | None = None

    def init(self, frame: ArrayLike, box: Box) -> bool:
        """Start on `box` (x, y, w, h) in `frame` (BGR, grey or BGRA, as cv2 reads it); True."""
        rgb = as_rgb_uint8(frame)
        check_frame(rgb)
        box = check_box(box, rgb.shape[:2])
        cfg = self._config
        geometry = geometry_for(cfg, box, rgb.shape[:2])
        self._tracker = make_tracker(cfg, geometry)
        self._state = self._tracker.init(rgb, box)
        return True

    def update(self, frame: ArrayLike) -> tuple[bool, tuple[int, int, int, int]]:
        """Track one frame: (ok, (x, y, w, h)) in whole pixels (w, h >= 1)."""
        tracker, state = self._tracker, self._state
        if tracker is None or state is None:      # init sets both (the tracker first)
            raise RuntimeError("CvTracker.update called before init")
        rgb = as_rgb_uint8(frame)
        self._state, out = tracker.step(state, rgb)
        self.last_output = out
        ok = bool(np.asarray(getattr(out, "reliable", True)))
        box_xywh = tuple(float(v) for v in np.asarray(out.box_xywh))
        self.last_box_xywh = box_xywh
        # what OpenCV's trackers return: an integer Rect, so cv2.rectangle(frame, box, ...) takes it as is
        x, y, w, h = (int(np.floor(v + 0.5)) for v in box_xywh)
        return ok, (x, y, max(w, 1), max(h, 1))
