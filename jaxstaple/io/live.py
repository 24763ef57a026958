"""Live video: a camera, a stream or a GStreamer pipeline as `track`'s source, the reader thread of
real-time tracking, and the per-frame loop that `jaxstaple.track_stream` and `jaxstaple track` share.

- `is_live(text)`: SOURCE names a live source: a camera index ('0'), a stream URL (rtsp://, http(s)://,
  file://, ...) or a GStreamer pipeline (a string with '!'); never a path that exists.
- `open_live(text)`: that source as a `LiveSource`, opened once (no frame count assumed); LiveError (one
  line) when it cannot be opened: a camera index that does not exist, a URL that does not answer, a
  pipeline on an OpenCV build without GStreamer.
- `Feed(frames, realtime=, stall_timeout=)`: frames read on a thread and handed over as `LiveFrame`s
  (the frame, its capture time, the frames dropped before it). Real time: one slot holding the newest
  frame; a frame that arrives while the slot is full replaces the waiting one and is counted as dropped,
  so the tracker never falls behind. Otherwise a short queue the reader waits on (nothing dropped). No
  frame for `stall_timeout` seconds is a `StallError`.
- `follow(tracker, frames, box)`: init on the first frame, step through the rest, one `FrameResult`
  (frame index, capture time, box, reliable, redetected, found, latency) per frame as soon as its box is on the
  host: the only tracking loop of the live path. `FrameResult.json()` is the `--jsonl` line.

JAX-free: the tracker is anything with `init(frame, box)` / `step(state, frame)` (`jaxstaple.Tracker`).
"""
from __future__ import annotations

import collections
import dataclasses
import itertools
import json
import math
import os
import pathlib
import re
import threading
import time
import urllib.parse
from collections.abc import Callable, Iterable, Iterator
from typing import Any, NamedTuple, Protocol

import numpy as np

from .errors import UserError
from .interrupts import check as check_interrupt
from .validation import check_frame

__all__ = ["LiveError", "is_live", "open_live", "LiveSource", "LiveFrame", "Feed", "StallError", "FrameResult", "follow",
           "has_gstreamer", "latency_summary", "positioned", "DEFAULT_STALL_TIMEOUT", "URL_SCHEMES", "stall_timeout_of",
           "STALL_TIMEOUT_RULE", "why_not_a_stream"]

DEFAULT_STALL_TIMEOUT = 10.0     # seconds without a frame before a live source counts as stopped
STALL_TIMEOUT_RULE = "a number of seconds > 0 (0: wait for ever)"
# what ffmpeg (OpenCV's backend for URLs) opens; file:// is read as the path it names
URL_SCHEMES = ("rtsp", "rtsps", "rtmp", "http", "https", "udp", "tcp", "srt", "file")
_URL = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*)://")
_POLL_S = 0.05                   # the consumer's wait slice: Ctrl-C and SIGTERM are seen this often


class LiveError(UserError):
    """A live source that cannot be opened or read, named (one line)."""


class StallError(LiveError):
    """A live source sent no frame for the stall timeout (it stopped, stalled or was unplugged)."""


def stall_timeout_of(value: object) -> float:
    """The stall timeout `value` gives (a number, or its text: `track --stall-timeout` and
    `jaxstaple.track_stream(stall_timeout=)` both check it here): a finite number of seconds > 0, or 0 for
    no timeout (wait for ever); ValueError 'must be a number of seconds > 0 (0: wait for ever), got ...'
    for anything else (negative, NaN, inf, not a number, a bool)."""
    try:
        if isinstance(value, bool):
            raise TypeError
        seconds = float(value.strip() if isinstance(value, str) else value)   # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"must be {STALL_TIMEOUT_RULE}, got {value!r}") from None
    if not (seconds == 0 or 0 < seconds < math.inf):
        raise ValueError(f"must be {STALL_TIMEOUT_RULE}, got {value!r}")
    return seconds


# ----------------------------------------------------------------------------- what a source is

def _camera_index(text: str) -> int | None:
    """The camera index SOURCE names: 1-4 ASCII digits and nothing else (not ' 0', not another script's
    digits, which `\\d` and int() would take), else None."""
    return int(text) if re.fullmatch(r"[0-9]{1,4}", text) else None


def _stream_scheme(text: str) -> str | None:
    """The URL scheme of SOURCE, lower-cased, when it is one of `URL_SCHEMES` ('RTSP://h' is rtsp), else None."""
    match = _URL.match(text)
    scheme = match.group(1).lower() if match else None
    return scheme if scheme in URL_SCHEMES else None


def why_not_a_stream(text: str) -> str:
    """What to add to 'no such file' when SOURCE looks like a URL `track` does not open (`io.frames.open_source`
    asks): a scheme it does not know ('rtp://', a mistyped 'rstp://') or one of `URL_SCHEMES` with one slash
    ('rtsp:/host'); '' otherwise."""
    match = re.match(r"^([A-Za-z][A-Za-z0-9+.-]*):(/+)", text)
    if not match:
        return ""
    scheme, slashes = match.group(1).lower(), match.group(2)
    if scheme not in URL_SCHEMES:
        return f", and {scheme}:// is not a stream scheme track opens ({', '.join(f'{s}://' for s in URL_SCHEMES)})"
    if len(slashes) == 1:
        return f", and not a {scheme} stream: a stream URL is {scheme}://host/..."
    return ""


def is_live(text: str) -> bool:
    """Whether SOURCE names a live source rather than a file, folder or glob: a camera index, a URL of
    one of `URL_SCHEMES`, or a GStreamer pipeline ('... ! ...'; a name with '*', '?' or '[' and no ' ! ' is a
    glob, so 'seq/[!x]*.jpg' is one). A path that exists (a dangling link included) is never live; one whose name is
    also a camera index or a stream URL ('0' beside a folder 0, 'rtsp://h/x' beside a folder rtsp:) could mean
    either: LiveError naming both. An empty SOURCE: LiveError."""
    if not text.strip():
        raise LiveError("SOURCE is empty: name a video file, a folder of images, a glob, a camera index, a stream "
                        "URL or a GStreamer pipeline")
    index, scheme = _camera_index(text), _stream_scheme(text)
    if os.path.lexists(text):
        if index is None and scheme is None:
            return False
        path = pathlib.Path(text)
        kind = ("link" if path.is_symlink() else "folder" if path.is_dir() else "file" if path.is_file()
                else "path")
        shown = text if index is not None else _without_password(text)      # a stream's secret stays out
        live_kind = f"camera {index}" if index is not None else f"the {scheme} stream {shown}"
        first = shown.split("/", 1)[0]
        raise LiveError(f"{shown!r} names both {live_kind} and the {kind} {os.path.normpath(shown)} here: write "
                        f"./{shown} for the {kind}; for the {'camera' if index is not None else 'stream'}, run "
                        f"where nothing is named {first}")
    if index is not None or scheme is not None:
        return True
    # a pipeline's elements are joined by ' ! '; without that, a name with a glob character is a glob
    return "!" in text and (" ! " in text or not any(ch in text for ch in "*?["))


def has_gstreamer() -> bool:
    """Whether this OpenCV build reads GStreamer pipelines (`cv2.getBuildInformation()`: 'GStreamer: YES')."""
    import cv2
    line = next((ln for ln in cv2.getBuildInformation().splitlines() if ln.strip().startswith("GStreamer:")), "")
    return "YES" in line.upper()


class _Capture(Protocol):
    """What a LiveSource reads (cv2.VideoCapture's shape)."""

    def read(self) -> tuple[bool, Any]: ...

    def get(self, prop: int, /) -> float: ...

    def release(self) -> None: ...


@dataclasses.dataclass
class LiveSource:
    """An opened live source: `frames(stop)` yields (uint8[H, W, 3] RGB, the source's timestamp in ms or None)
    until the source ends (`ends`: a file read through the live path has an end; a camera or stream has
    none: a read that fails is retried until the caller gives up). `fps`: the rate the source announces
    (None when it announces none). Opened once: the first frame read is the first frame yielded."""

    description: str
    capture: _Capture
    ends: bool = False
    fps: float | None = None

    reading: bool = False       # frames() runs (on a Feed's thread): the capture is its to release

    def close(self) -> None:
        """Release the capture when no Feed reads it (a reader releases it itself: a release from another
        thread during a blocked read is not safe in every OpenCV backend)."""
        if not self.reading:
            self.capture.release()

    def _at_end(self) -> bool:
        """The capture reports the end of a finite stream (a whole file over http): it announces a frame count
        and its position has reached it. A camera or a live stream announces none (or a position short of it:
        a connection cut half way), so a failed read there is left to the stall timeout."""
        import cv2
        try:
            count = float(self.capture.get(cv2.CAP_PROP_FRAME_COUNT))
            position = float(self.capture.get(cv2.CAP_PROP_POS_FRAMES))
        except Exception:
            return False
        return math.isfinite(count) and count > 0 and math.isfinite(position) and position >= count

    def frames(self, stop: threading.Event) -> Iterator[tuple[np.ndarray, float | None]]:
        import cv2
        self.reading = True
        read = 0
        try:
            while not stop.is_set():
                ok, frame = self.capture.read()
                if not ok or frame is None:
                    if self.ends:
                        self._check_whole(read)
                        return
                    if self._at_end():
                        return
                    time.sleep(0.005)   # a stream's hiccup; the Feed's stall timeout decides when it stopped
                    continue
                ms = self.capture.get(cv2.CAP_PROP_POS_MSEC)
                frame = np.asarray(frame)
                if frame.ndim == 2:
                    frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB)
                elif frame.shape[-1] == 4:
                    frame = cv2.cvtColor(frame, cv2.COLOR_BGRA2RGB)
                else:
                    frame = np.ascontiguousarray(frame[..., ::-1])
                read += 1
                yield frame, (float(ms) if ms is not None and math.isfinite(ms) and ms >= 0 else None)
        finally:
            self.capture.release()

    def _check_whole(self, read: int) -> None:
        """A file (file:// URL) that ends before the frame count its container announces is cut short or
        damaged: LiveError, as the same video named by its path gives (not a silent end)."""
        import cv2
        try:
            count = float(self.capture.get(cv2.CAP_PROP_FRAME_COUNT))
        except Exception:
            return
        if math.isfinite(count) and count > 0 and read < int(count):
            raise LiveError(f"{self.description} ends after {read} of the {int(count)} frames its container "
                            f"announces (a truncated or damaged file)")


def open_live(text: str) -> LiveSource:
    """Open the live source SOURCE names (`is_live`): once, nothing read yet. LiveError (one line) naming
    it when it cannot be opened; what OpenCV / ffmpeg said goes into the message."""
    import cv2

    from . import quiet
    index = _camera_index(text)
    ends = False
    target: int | str
    if index is not None:
        description, target, api = f"camera {index}", index, cv2.CAP_ANY
    elif "!" in text and not _URL.match(text):
        if not has_gstreamer():
            if " " not in text.strip():     # 'nofile!x.avi': as likely a mistyped file name as a pipeline
                raise LiveError(f"{text}: no such file, and not a GStreamer pipeline here: this OpenCV build "
                                 f"({cv2.__version__}) has no GStreamer (a name with '!' that is not a file is read "
                                 f"as a pipeline); check the file name")
            raise LiveError(f"{text!r} is a GStreamer pipeline, but this OpenCV build ({cv2.__version__}) has no "
                             f"GStreamer (cv2.getBuildInformation() says 'GStreamer: NO'): open the stream by its "
                             f"URL, or install an OpenCV built with GStreamer")
        description, target, api = "the GStreamer pipeline", text, cv2.CAP_GSTREAMER
    else:
        scheme = _stream_scheme(text) or text.split("://", 1)[0].lower()
        if scheme == "file":
            parts = urllib.parse.urlparse(text)
            if parts.netloc not in ("", "localhost"):
                raise LiveError(f"{text}: a file URL is file:///absolute/path (three slashes): here "
                                 f"{parts.netloc!r} was read as the URL's host; write file://"
                                 f"{os.path.abspath(urllib.parse.unquote(parts.netloc + parts.path))}")
            path = urllib.parse.unquote(parts.path)
            if pathlib.Path(path).exists() and not pathlib.Path(path).is_file():
                raise LiveError(f"{text}: {path} is not a regular file (a folder, FIFO, device or socket)")
            if not pathlib.Path(path).is_file():
                raise LiveError(f"{text}: no such file ({path})")
            description, target, api, ends = f"video {path}", path, cv2.CAP_ANY, True
        else:   # ffmpeg takes the scheme in lower case only ('HTTP://...' is never requested)
            target = scheme + text[len(scheme):]
            description, api = f"stream {_without_password(text)}", cv2.CAP_FFMPEG
    with quiet.capture() as said:           # OpenCV's warnings say why: into the one line
        cap = cv2.VideoCapture(target, api)
        opened = cap.isOpened()
    if not opened:
        cap.release()
        why = {"camera": "no such camera, or it is in use or not permitted",
               "the": "the pipeline did not start"}.get(description.split()[0], "no answer, or not a video stream")
        said_text = f"; OpenCV said: {said.summary()}" if said else ""
        raise LiveError(f"{description}: cannot open it ({why}){said_text}")
    fps = cap.get(cv2.CAP_PROP_FPS)
    return LiveSource(description, cap, ends=ends, fps=float(fps) if 0 < fps < 1000 else None)


def _without_password(url: str) -> str:
    """The URL as messages show it: rtsp://user:secret@host/... without the secret."""
    parts = urllib.parse.urlsplit(url)
    if parts.password:
        netloc = f"{parts.username}:***@{parts.hostname}" + (f":{parts.port}" if parts.port else "")
        return urllib.parse.urlunsplit(parts._replace(netloc=netloc))
    return url


# ----------------------------------------------------------------------------- the reader thread

class LiveFrame(NamedTuple):
    """One frame as the Feed hands it over: `image` uint8[H, W, 3] RGB; `number` its place among the frames
    the source sent (0-based, the dropped ones counted); `captured` time.time() when it was read (seconds
    since the epoch: comparable across processes); `captured_mono` time.perf_counter() then (the latency's
    start); `source_ms` the source's own timestamp (CAP_PROP_POS_MSEC) or None; `dropped_before` frames
    the source sent since the previous LiveFrame that were dropped (real time only)."""

    image: np.ndarray
    number: int
    captured: float
    captured_mono: float
    source_ms: float | None = None
    dropped_before: int = 0


class Feed:
    """Iterator of LiveFrames read from `frames` on a reader thread (a `LiveSource`, or any iterable of
    uint8[H, W, 3] frames or (frame, source_ms) pairs: a user's generator, a test's paced source).

    realtime: the newest frame waits in one slot; one that arrives while it is full replaces it and is
    counted in `dropped` (and in the next LiveFrame's dropped_before). Otherwise up to `depth` frames wait
    and the reader waits for room (nothing dropped). `pace_fps`: a file played as a camera would send it:
    frame 0 at once, frame i >= 1 (i - 1) / pace_fps seconds after the tracker is ready (`settle`, or the
    consumer asking for frame 1), so its start (init, compile) costs no frames. No frame for
    `stall_timeout` seconds (None: wait for ever) raises StallError; an error of the source is raised
    after the frames read before it. `produced` counts the frames read, `delivered` those handed over: at
    the end, delivered + dropped == produced (frames let go by `settle` while the tracker started are in
    `skipped` instead). `close()` stops the thread (also at the end)."""

    def __init__(self, frames: LiveSource | Iterable[Any], *, realtime: bool, stall_timeout: float | None = None,
                 pace_fps: float | None = None, depth: int = 4, description: str | None = None) -> None:
        self._stop = threading.Event()
        self._go = threading.Event()        # the tracker is ready: a paced source's frame 1 may follow
        self.description = description or getattr(frames, "description", "the source")
        self._items: Iterable[Any] = frames.frames(self._stop) if isinstance(frames, LiveSource) else frames
        self.realtime, self.stall_timeout = bool(realtime), stall_timeout
        self._pace = 1.0 / pace_fps if pace_fps else None
        self._depth = 1 if realtime else max(1, int(depth))
        self._waiting: collections.deque[LiveFrame] = collections.deque()
        self._cond = threading.Condition()
        self._done = False
        self._error: BaseException | None = None
        self._dropped_since = self._last_dropped_before = 0
        self.produced = self.delivered = self.dropped = self.skipped = 0
        self._thread = threading.Thread(target=self._read, name="jaxstaple-live-reader", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        start: float | None = None
        items = iter(self._items)
        try:
            for i in itertools.count():
                if self._pace is not None and i > 0:
                    if start is None:       # a played file's clock starts when the tracker is ready
                        while not self._go.wait(_POLL_S):
                            if self._stop.is_set():
                                return
                        start = time.perf_counter()
                    # wait first, then decode: a camera's frame is decoded when it arrives (while the tracker
                    # waits for it), not during the step on the frame before
                    delay = start + (i - 1) * self._pace - time.perf_counter()
                    if delay > 0 and self._stop.wait(delay):
                        return
                if self._stop.is_set():
                    return
                try:
                    item = next(items)
                except StopIteration:
                    return
                image, source_ms = item if isinstance(item, tuple) else (item, None)
                frame = LiveFrame(image, i, time.time(), time.perf_counter(), source_ms)
                with self._cond:
                    while not self.realtime and len(self._waiting) >= self._depth and not self._stop.is_set():
                        self._cond.wait(_POLL_S)
                    self.produced += 1
                    if self.realtime and self._waiting:
                        self._waiting.popleft()         # the frame that waited is dropped for the newer one
                        self.dropped += 1
                        self._dropped_since += 1
                    self._waiting.append(frame)
                    self._cond.notify_all()
        except BaseException as exc:        # the consumer raises it, in its own thread
            with self._cond:
                self._error = exc
        finally:
            close = getattr(items, "close", None)
            if callable(close):             # a generator's own cleanup (a LiveSource releases its capture)
                try:
                    close()
                except Exception:
                    pass
            with self._cond:
                self._done = True
                self._cond.notify_all()

    def __iter__(self) -> Iterator[LiveFrame]:
        return self

    def __next__(self) -> LiveFrame:
        last = time.perf_counter()
        with self._cond:
            while not self._waiting:
                if self._done:
                    self._thread.join(1.0)
                    if self._error is not None:
                        error, self._error = self._error, None
                        raise error
                    raise StopIteration
                if self.stall_timeout is not None and time.perf_counter() - last > self.stall_timeout:
                    raise StallError(f"{self.description} sent no frame for {self.stall_timeout:g} s "
                                     f"(--stall-timeout): it stopped or stalled")
                self._cond.wait(_POLL_S)
                check_interrupt()           # an interrupt whose exception a GC callback swallowed
            frame = self._waiting.popleft()._replace(dropped_before=self._dropped_since)
            self._last_dropped_before, self._dropped_since = self._dropped_since, 0
            self.delivered += 1
            if self.delivered > 1:
                self._go.set()
            self._cond.notify_all()
            return frame

    @property
    def paced(self) -> bool:
        """The Feed plays its frames at `pace_fps` (a file as a camera would send it): nothing waits while the
        tracker starts, frame 0 included."""
        return self._pace is not None

    def settle(self, probe: bool = False) -> int:
        """Let go of the frames that waited while the tracker started (its init and compile: seconds, once),
        counted in `skipped`, not in `dropped`: from here on a drop means the tracker fell behind. probe: the
        frame handed over last was only used to start the tracker (`follow`'s fresh_start) and is skipped too.
        Returns how many were let go; the next frame handed over is the next one the source sends (a paced
        source's clock starts now)."""
        with self._cond:
            skipped = len(self._waiting) + self._dropped_since
            self.dropped -= self._dropped_since
            self.produced -= skipped
            if probe and self.delivered:    # the probe, and the frames it replaced before it was taken
                self.delivered -= 1
                self.dropped -= self._last_dropped_before
                self.produced -= 1 + self._last_dropped_before
                skipped += 1 + self._last_dropped_before
            self.skipped += skipped
            self._waiting.clear()
            self._dropped_since = 0
            self._cond.notify_all()
        self._go.set()
        return skipped

    def close(self) -> None:
        """Stop the reader (a read blocked inside the source is left to end on its own: a daemon thread)."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._thread.join(1.0)

    def __enter__(self) -> Feed:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ----------------------------------------------------------------------------- the loop

class _Tracker(Protocol):
    """What `follow` needs of a tracker (`jaxstaple.Tracker`, a `jaxstaple track` stub)."""

    def init(self, frame: np.ndarray, box_xywh: np.ndarray, /) -> Any: ...

    def step(self, state: Any, frame: np.ndarray, /) -> tuple[Any, Any]: ...


@dataclasses.dataclass(frozen=True)
class FrameResult:
    """One frame's result, as soon as it is computed (`follow`, `jaxstaple.track_stream`, `track --jsonl`).

    frame: the frame's index among those the source sent (0-based; with real-time drops, gaps);
    captured: when it was read (time.time(), seconds since the epoch), source_ms: the source's timestamp
    (ms, None when it gives none); box: (x, y, w, h) in pixels (frame 0: the given box); reliable: the
    confidence test (APCE / Fmax) trusts this box (False: the target is lost); redetected: a re-detection
    searched for the target this frame (`StepOutput.redetected`); found: that search's position was accepted
    (`StepOutput.redetect_accepted`: the target was found again); latency_ms: capture to box on the host;
    dropped_before: frames dropped since the previous result (real time). `output`: the StepOutput (None for
    frame 0); `image`: the frame tracked (not part of the JSON line)."""

    frame: int
    captured: float
    source_ms: float | None
    box: tuple[float, float, float, float]
    reliable: bool
    redetected: bool
    latency_ms: float
    dropped_before: int = 0
    found: bool = False
    output: Any = dataclasses.field(default=None, repr=False, compare=False)
    image: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def lost(self) -> bool:
        """The target is lost on this frame (not reliable): what a gimbal controller holds still on."""
        return not self.reliable

    def record(self) -> dict[str, Any]:
        """The JSON line's fields (see `json`)."""
        return {"frame": self.frame, "t_capture": round(self.captured, 6),
                "source_ms": None if self.source_ms is None else round(self.source_ms, 3),
                "box": list(_box3(self.box)), "reliable": self.reliable, "lost": self.lost, "redetected": self.redetected,
                "found": self.found, "latency_ms": round(self.latency_ms, 3), "dropped": self.dropped_before}

    def json(self) -> str:
        """One JSON line (no newline): frame, t_capture, source_ms, box (the '%.3f' values of --out),
        reliable, lost, redetected, found, latency_ms, dropped."""
        return json.dumps(self.record(), allow_nan=False, separators=(", ", ": "))


def _box3(box: Any) -> tuple[float, float, float, float]:
    """(x, y, w, h) as the '%.3f' values --out writes (so a JSON line's box equals its --out line)."""
    x, y, w, h = (float("%.3f" % v) for v in np.asarray(box, np.float64).reshape(4))
    return x, y, w, h


def _floats(box: Any) -> tuple[float, float, float, float]:
    x, y, w, h = (float(v) for v in np.asarray(box, np.float32).reshape(4))
    return x, y, w, h


def _flag(out: Any, name: str, default: bool) -> bool:
    value = getattr(out, name, None)
    return default if value is None else bool(np.asarray(value))


def follow(tracker: _Tracker, frames: Iterable[Any], box: np.ndarray,
           on_frame: Callable[[int], None] | None = None, ready: Callable[[], object] | None = None,
           warm_up: bool = False, fresh_start: bool = False) -> Iterator[FrameResult]:
    """Track `box` (f32[4] x, y, w, h, checked against the first frame by the caller) through `frames`
    (uint8[H, W, 3] RGB arrays, or LiveFrames from a Feed): init on the first, step through the rest,
    yielding each frame's FrameResult once its box is on the host. A plain array's capture time is when the
    iterable handed it over. Every later frame must have the first one's size (ValueError naming it; the
    first is checked by `tracker.init`).
    `on_frame(t)` runs before frame t is stepped (t >= 1: a hook for interrupts and tests). warm_up: after
    init, step once on the first frame and throw the result away, so the step's compile happens before the
    live frames (real time: else the source runs on through seconds of compiling); `ready()` then runs
    (a Feed's `settle`) before frame 0's result is yielded. fresh_start (a live source in real time, which
    runs on while the tracker compiles): the first frame only starts the tracker (init and step compiled on
    it, results thrown away), `ready()` runs (`settle(probe=True)`), and the next frame, the newest after the
    compile, is the first one tracked: init on `box`, its result the first yielded."""
    it = iter(frames)
    first_hw: tuple[int, ...] | None = None
    state: Any = None
    probing = fresh_start
    t = 0                               # frames tracked so far (the probe of fresh_start is none)
    for item in _timed(it):
        live, image = item, item.image
        if first_hw is not None:        # the first is the caller's to check (or the tracker's init)
            check_frame(image, first_hw, what=f"frame {live.number}")
        else:
            first_hw = tuple(image.shape[:2])
        if probing:
            probe = tracker.init(image, box)
            _floats(tracker.step(probe, image)[1].box_xywh)         # init and step compiled now; results unused
            probing = False
            if ready is not None:
                ready()
            continue
        if t == 0:
            state = tracker.init(image, box)
            result_box, out, reliable, redetected, found = _floats(box), None, True, False, False
            if warm_up and not fresh_start:
                _floats(tracker.step(state, image)[1].box_xywh)     # compiled now; state and result unused
            if ready is not None and not fresh_start:
                ready()
        else:
            if on_frame is not None:
                on_frame(t)
            state, out = tracker.step(state, image)
            result_box = _floats(out.box_xywh)             # the host copy: waits for the device
            reliable, redetected = _flag(out, "reliable", True), _flag(out, "redetected", False)
            found = _flag(out, "redetect_accepted", False)
        t += 1
        latency = (time.perf_counter() - live.captured_mono) * 1e3
        yield FrameResult(live.number, live.captured, live.source_ms, result_box, reliable, redetected, latency,
                          live.dropped_before, found, out, image)


def positioned(source: Any, *, live_frames: bool) -> Iterator[Any]:
    """The frames of a FrameSource (`io.frames.open_source`) with its video position (`position_ms`:
    CAP_PROP_POS_MSEC; None for images), as a file:// URL's frames carry theirs: (frame, ms) pairs for a
    Feed, or LiveFrames (stamped as they are read) for `follow`."""
    for i, frame in enumerate(source):
        ms = getattr(source, "position_ms", None)
        yield LiveFrame(frame, i, time.time(), time.perf_counter(), ms) if live_frames else (frame, ms)


def _timed(frames: Iterator[Any]) -> Iterator[LiveFrame]:
    """LiveFrames as they are (a Feed's), plain frames stamped as they are handed over."""
    for i, frame in enumerate(frames):
        if isinstance(frame, LiveFrame):
            yield frame
        else:
            yield LiveFrame(frame, i, time.time(), time.perf_counter())


def latency_summary(latencies_ms: Iterable[float], frames: int, dropped: int, skipped: int = 0) -> str:
    """'frames 300, dropped 0, latency p50 3.1 ms / p99 4.8 ms': the one-line summary of a live run; with
    skipped > 0 (the frames let go while the tracker started: `Feed.skipped`) 'frames 250, dropped 5,
    skipped 45 while starting, ...', so frames + dropped + skipped is every frame the source sent."""
    values = np.asarray(list(latencies_ms), np.float64)
    counts = f"frames {frames}, dropped {dropped}" + (f", skipped {skipped} while starting" if skipped else "")
    if values.size == 0:
        return f"{counts}, no latency measured"
    p50, p99 = np.percentile(values, [50, 99])
    return f"{counts}, latency p50 {p50:.1f} ms / p99 {p99:.1f} ms"
