"""OpenCV's own trackers as baselines (`opencv_csrt`, `opencv_kcf`, ...), run one sequence at a time.

The constructor of tracker NAME is `cv2.Tracker<NAME>_create` (or the same in `cv2.legacy`); CSRT
and KCF need opencv-contrib. A frame where `update` reports failure keeps the previous box (OpenCV's
box is then undefined). Boxes are 0-based like jaxstaple's: OpenCV's Rect is 0-based too. The
per-frame time is the wall time of `init` / `update` on that frame.

Guards: OpenCV's MIL loops forever, holding the GIL-free C++ thread at 100% CPU and deaf
to Ctrl-C, on a first box with a side of 4 px or less (measured with OpenCV 5.1: 4x4, 5x3, 2x10 and
1xN hang; 5x5, 4x5, 3x6 do not). A baseline's initial Rect must have both sides >= MIN_BOX_SIDE
(5 px: every hang seen had a side <= 4), else the sequence fails with that message. And each
sequence runs on a daemon thread the main thread watches: when no frame finishes for STALL_S
seconds the sequence fails ("stopped responding") and the run goes on (the stuck thread is left to
die with the process); Ctrl-C and SIGTERM reach the main thread while it waits.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import cv2
import numpy as np

from ..batch.stats import LaneStats
from ..datasets.sequence import Sequence
from ..io.errors import UserError
from ..io.frames import FrameReader
from ..io.interrupts import check as check_interrupt
from ..scoring import results
from .tasks import EngineOptions, EngineStats, Jobs, OnEnd

if TYPE_CHECKING:
    from ..io.progress import SequenceProgress

# the constructor of an OpenCV tracker (cv2.TrackerCSRT_create, ...): cv2's trackers have no common type
TrackerFactory = Callable[[], Any]
_T = TypeVar("_T")

__all__ = ["BASELINE_PREFIX", "opencv_factory", "resolve_baseline", "OpenCVEngine", "track_baseline"]

BASELINE_PREFIX = "opencv_"
MIN_BOX_SIDE = 5        # px of the integer Rect OpenCV gets (see the module docstring)
STALL_S = 120.0         # seconds without a finished frame before a baseline is declared stuck
_POLL_S = 0.25
_JOIN_S = 10.0          # on Ctrl-C / SIGTERM: how long to let the baseline's current frame finish


class BaselineStalled(TimeoutError):
    """A baseline finished no frame for STALL_S seconds."""


def opencv_factory(name: str) -> TrackerFactory | None:
    """The constructor of OpenCV's tracker `name` (e.g. 'csrt' -> cv2.TrackerCSRT_create), searching
    cv2 and cv2.legacy case-insensitively; None when this cv2 has no such tracker."""
    wanted = f"tracker{name.lower()}_create"
    for module in (cv2, getattr(cv2, "legacy", None)):
        if module is None:
            continue
        for attr in dir(module):
            if attr.lower() == wanted:
                return getattr(module, attr)
    return None


def resolve_baseline(name: str) -> TrackerFactory:
    """The constructor for `opencv_<short>`; UserError (one line) when this cv2 lacks it or cannot
    build it with default parameters."""
    short = name[len(BASELINE_PREFIX):]
    factory = opencv_factory(short) if short else None
    if factory is None:
        raise UserError(
            f"tracker {name!r} needs cv2.Tracker{short.upper()}_create, which this OpenCV "
            f"{cv2.__version__} lacks (CSRT/KCF need opencv-contrib-python-headless INSTEAD of "
            f"opencv-python-headless, both provide cv2: see the README, Baselines)")
    try:
        factory()
    except Exception as exc:   # e.g. DaSiamRPN/Nano/Vit without their model files
        raise UserError(f"tracker {name!r}: cv2 cannot create it with default parameters: "
                        f"{' '.join(str(exc).split())[:200]}") from None
    return factory


def track_baseline(factory: TrackerFactory, reader: FrameReader, seq: Sequence, frame_hw: tuple[int, int],
                   stats: LaneStats, on_frame: Callable[[], None]) -> tuple[np.ndarray, np.ndarray]:
    """One sequence through an OpenCV tracker: (boxes float64[T, 4] 0-based, times float64[T]); its
    frames, tracking time and waits are added to `stats`."""
    from ..io.validation import check_box
    try:
        box = check_box(seq.init_box_xywh, frame_hw).astype(np.float64)
    except ValueError as exc:
        raise ValueError(f"{seq.name}: initial box: {exc}") from None
    # OpenCV's trackers take an integer Rect
    rect = tuple(int(np.floor(v + 0.5)) for v in box)
    if min(rect[2:]) < MIN_BOX_SIDE:
        raise ValueError(f"{seq.name}: initial box {rect[2]}x{rect[3]} px is too small for an OpenCV baseline "
                         f"(both sides must be >= {MIN_BOX_SIDE} px: smaller ones hang OpenCV's MIL)")
    boxes = np.empty((seq.num_frames, 4), np.float64)
    times = np.empty(seq.num_frames)
    tracker = factory()
    for t in range(seq.num_frames):
        t0 = time.perf_counter()
        frame = next(reader)
        t1 = time.perf_counter()
        if t == 0:
            tracker.init(frame, rect)
            boxes[0] = box
        else:
            ok, rect = tracker.update(frame)
            boxes[t] = rect if ok else boxes[t - 1]
        times[t] = time.perf_counter() - t1
        stats.wait_s += t1 - t0
        stats.device_s += times[t]
        stats.lane_frames += 1
        on_frame()
    return boxes, times


class OpenCVEngine:
    """`engines.Engine` for an OpenCV baseline: every job's sequence through `factory`, one after
    another in this process, frames decoded ahead (BGR) on `pool`; each result written here, then
    on_end(job, None, damaged), or on_end(job, message, 0). Stats: lanes.lane_frames, device_s, wait_s. A
    sequence whose tracker finishes no frame for STALL_S seconds fails (`_watched`); the others go on."""

    def __init__(self, factory: TrackerFactory, pool: concurrent.futures.Executor) -> None:
        self.factory, self.pool = factory, pool

    def run(self, jobs: Jobs, options: EngineOptions, on_end: OnEnd, progress: SequenceProgress) -> EngineStats:
        stats = LaneStats()
        for job in jobs.items:
            seq, hw = job.seq, jobs.sizes[job.seq.name]
            reader = FrameReader(self.pool, seq.frame_paths, hw, rgb=False, depth=8,
                                 accept_damaged=options.accept_damaged)
            try:
                boxes, times = _watched(jobs.title, seq, lambda on_frame, seq=seq, reader=reader, hw=hw: track_baseline(
                    self.factory, reader, seq, hw, stats, on_frame), progress)
            except Exception as exc:
                reader.close()
                on_end(job, " ".join(str(exc).split()), 0)
                continue
            results.write_result(jobs.out, job.folder, seq, boxes, times, damaged=reader.damaged)
            on_end(job, None, reader.damaged)
        return EngineStats(stats)


@dataclasses.dataclass
class _Watch:
    """What a watched baseline thread shares with the main thread (under the lock): frames finished, its
    result or exception, and whether the main thread gave up on it."""

    frames: int = 0
    result: Any = None
    error: BaseException | None = None
    abandoned: bool = False


# run: Callable[..., _T], as the caller's lambda binds its loop variables as defaults
def _watched(name: str, seq: Sequence, run: Callable[..., _T], progress: SequenceProgress) -> _T:
    """run(on_frame) on a daemon thread while this (the main) thread waits, relays the frames to
    `progress` and stays responsive to Ctrl-C / SIGTERM. Its result, or its exception re-raised; a
    TimeoutError when no frame finished for STALL_S seconds (the thread is abandoned: it stops at its
    next frame, or with the process)."""
    lock = threading.Lock()
    state = _Watch()
    done = threading.Event()

    def on_frame() -> None:
        with lock:
            if state.abandoned:
                raise TimeoutError("abandoned")       # a stuck call came back late: stop here
            state.frames += 1

    def target() -> None:
        try:
            state.result = run(on_frame)
        except BaseException as exc:   # handed to the main thread
            state.error = exc
        finally:
            done.set()
    worker = threading.Thread(target=target, name=f"{name}-{seq.name}", daemon=True)
    seen, last_change = 0, time.monotonic()
    try:
        worker.start()
        while not done.wait(_POLL_S):
            check_interrupt()         # an interrupt whose exception a GC callback swallowed
            with lock:
                frames = state.frames
            if frames != seen:
                progress.update(frames=frames - seen)
                seen, last_change = frames, time.monotonic()
            elif time.monotonic() - last_change > STALL_S:
                raise BaselineStalled(f"{name} stopped responding on frame {frames} of {seq.name} (no frame "
                                      f"finished for {STALL_S:.0f} s); sequence abandoned")
    except BaseException as exc:
        with lock:
            state.abandoned = True
        if not isinstance(exc, BaselineStalled):
            # Ctrl-C / SIGTERM: let the call in OpenCV return (it stops at its next frame) before the
            # interpreter exits; a daemon thread still inside C++ then aborts the process
            # ("terminate called without an active exception", exit 134: measured)
            worker.join(_JOIN_S)
        raise
    with lock:
        frames = state.frames
    if frames != seen:
        progress.update(frames=frames - seen)
    if state.error is not None:
        raise state.error
    return state.result
