"""`jaxstaple track`: one target through a video, a folder of frames, a glob or a live source (a camera, a
stream, a GStreamer pipeline: `io.live`), box by box into files.

    request = TrackRequest(source="seq/*.jpg", box=np.float32([10, 20, 30, 40]), box_text="10,20,30,40")
    result = track_source(request, jaxstaple.make_tracker, on_interrupt=lambda exc, written: ...)

Every input and output is checked before the first box is written; all outputs are staged
(`io.outputs.StagedFile`) and renamed into place at the end (or on Ctrl-C, or when a live source stalls),
so a failure leaves existing files intact. Writes: the boxes (one 'x,y,w,h' line per frame tracked,
'%.3f'), optionally a per-frame diagnostics CSV (every scalar StepOutput field), an annotated video or
montage, and the JSON lines of `--jsonl` (`io.live.FrameResult.json`, written in place and flushed per line:
`io.outputs.LiveFile`, or stdout). The frames go through `io.live.follow`, the loop `jaxstaple.track_stream`
runs; a live source, or `realtime`, reads them on the thread of an `io.live.Feed`.
"""
from __future__ import annotations

import dataclasses
import itertools
import os
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, cast

import numpy as np

from ..io.errors import UserError, one_line
from ..io.interrupts import Terminated
from ..io.interrupts import check as check_interrupt

if TYPE_CHECKING:
    from ..core.config import StapleConfig
    from ..core.geometry import Geometry
    from ..core.tracker import StepOutput, TrackerState
    from ..io.frames import FrameSource
    from ..io.live import Feed, FrameResult, LiveSource
    from ..io.outputs import LiveFile
    from ..io.render import Renderer

__all__ = ["TrackRequest", "TrackResult", "track_source", "preset_config", "EXIT_INTERRUPTED", "EXIT_TERMINATED",
           "EXIT_STDOUT_CLOSED", "StdoutClosed", "interrupt_code"]

EXIT_INTERRUPTED = 130      # Ctrl-C (128 + SIGINT)
EXIT_TERMINATED = 143       # SIGTERM (128 + SIGTERM)
EXIT_STDOUT_CLOSED = 141    # --jsonl -: the reader of stdout went away (128 + SIGPIPE, what a shell reports)


class StdoutClosed(Exception):
    """--jsonl -: stdout's reader went away after `lines` JSON lines (`... | head -1`); the run ends as an
    interrupted one does (what was tracked is kept), exit code EXIT_STDOUT_CLOSED."""

    def __init__(self, lines: int) -> None:
        super().__init__(f"stdout closed after {lines} line{'' if lines == 1 else 's'}")
        self.lines = lines


def interrupt_code(exc: BaseException) -> int:
    """The exit code of an interrupted command: 143 for SIGTERM, 130 for Ctrl-C, 141 when --jsonl -'s reader
    went away."""
    if isinstance(exc, StdoutClosed):
        return EXIT_STDOUT_CLOSED
    return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED


def preset_config(tracker: str, color_names: str | None = None) -> StapleConfig:
    """The StapleConfig of the preset `tracker` (with the Color Names table at `color_names`, when given);
    UserError when the preset does not take that option."""
    from .. import configs
    overrides = {"color_names_path": color_names} if color_names else {}
    try:
        return configs.by_name(tracker, **overrides)
    except TypeError as e:
        raise UserError(f"tracker {tracker!r} does not take that option: {e}") from None


@dataclasses.dataclass(frozen=True)
class TrackRequest:
    """One `track` run: the preset, the first box (f32[4] x, y, w, h; box_text as the user wrote it, for
    messages), the frames (`io.frames.open_source`) and the files to write (diagnostics, render: None
    when not asked for)."""

    source: str
    box: np.ndarray
    box_text: str
    tracker: str = "staple"
    out: str = "boxes.txt"
    diagnostics: str | None = None
    render: str | None = None
    color_names: str | None = None
    accept_damaged: bool = False
    realtime: bool = False              # never fall behind: keep only the newest frame (`io.live.Feed`)
    jsonl: str | None = None            # one JSON line per frame, flushed: a path, or '-' for stdout
    stall_timeout: float | None = None  # seconds without a frame before a live source stops (0: never; None: 10)
    source_fps: float | None = None     # real time over a file, folder or glob: the rate it is played at

    @property
    def live(self) -> bool:
        """The source is live (`io.live.is_live`): a camera index, a stream URL, a GStreamer pipeline."""
        from ..io.live import is_live
        return is_live(self.source)

    @property
    def streaming(self) -> bool:
        """Frames go through a reader thread (a live source, or real time) and the run ends with a summary."""
        return self.realtime or self.live


@dataclasses.dataclass(frozen=True)
class TrackResult:
    """What a `track` run wrote: `written` box lines, `damaged` frames tracked although damaged, the exit
    code (0, or the interrupt's: 130 for Ctrl-C, 143 for SIGTERM), and for a live or real-time run (or
    with --jsonl) `summary`: 'frames N, dropped D, latency p50 / p99' (`io.live.latency_summary`)."""

    written: int
    damaged: int
    code: int = 0
    dropped: int = 0
    summary: str | None = None


def track_source(request: TrackRequest, new_tracker: Callable[[StapleConfig, Geometry], _StepTracker],
                 on_interrupt: Callable[[BaseException, int, str | None], None]) -> TrackResult:
    """Track `request` with `new_tracker(config, geometry)` (`jaxstaple.make_tracker`: the run layer does not
    import the API layer), writing its files. On Ctrl-C (or SIGTERM) the boxes written so far are kept and
    `on_interrupt(exc, written, summary)` is called while the progress bar is still open (the CLI's message;
    summary: `TrackResult.summary`'s line for a live or real-time run, else None); the
    result then carries the interrupt's exit code. A stream (a live source, --realtime or --jsonl) that
    stalls (`io.live.StallError`), ends short (a truncated video) or fails after N frames keeps those N boxes
    in every output (--out as --jsonl), and is a UserError saying so; a file, folder or glob tracked without
    a stream that fails (a damaged frame) replaces nothing. A run interrupted or failing before its first
    box replaces nothing (--out and --jsonl keep what they held). UserError (one line) for unusable inputs,
    before anything is written."""
    from ..io.outputs import check_outputs
    _refuse_dash(request)
    source: FrameSource | LiveSource
    if request.live:
        from ..io.live import open_live
        check_outputs(_track_outputs(request), _track_inputs(request, None))
        source = open_live(request.source)          # opened once, after the outputs are known to be writable
    else:
        from ..io.frames import open_source
        source = open_source(request.source, accept_damaged=request.accept_damaged)
        source.check()
        check_outputs(_track_outputs(request), _track_inputs(request, source), frame_folders=_frame_folders(source))
    try:
        cfg = preset_config(request.tracker, request.color_names)
        staged: list = []
        try:
            return _track_staged(request, (cfg, new_tracker), source, staged, on_interrupt)
        finally:
            for f in staged:
                f.discard()            # no-op after commit
    finally:
        _close_source(source)


def _refuse_dash(request: TrackRequest) -> None:
    """--source-fps only with --realtime (it paces nothing else). '-' means stdout for --jsonl only: --out,
    --diagnostics and --render are files (staged, then renamed into place), so '-' there is refused rather
    than written as a file named '-' (./- names such a file)."""
    if request.source_fps and not request.realtime:
        raise UserError(f"--source-fps {request.source_fps:g} is the rate --realtime plays a file, folder or glob "
                        f"at: add --realtime, or leave --source-fps out (without --realtime every frame is tracked "
                        f"as fast as it is read)")
    for flag, path in (("--out", request.out), ("--diagnostics", request.diagnostics), ("--render", request.render)):
        if path == "-":
            raise UserError(f"{flag} -: {flag} is a file, not stdout (only --jsonl - writes to stdout: one JSON "
                            f"line per frame, with the box); name a file (./- for a file named '-')")


def _close_source(source: FrameSource | LiveSource) -> None:
    """Release a video's or a camera's capture that was not read to its end."""
    source.close()


def _frames_of(request: TrackRequest, source: FrameSource | LiveSource) -> Iterator[Any] | Feed:
    """The frames to track: `source` read in order, or through a Feed (a reader thread) for a live source or
    with --realtime (a file, folder, glob or file:// URL then played at --source-fps, or at its video's own
    rate, or 30, from when the tracker is ready)."""
    from ..io.live import DEFAULT_STALL_TIMEOUT, Feed, LiveSource, positioned
    if not request.streaming:      # a FrameSource (a live source always streams), with its video's positions
        return positioned(source, live_frames=True)
    frames = source if isinstance(source, LiveSource) else positioned(source, live_frames=False)
    timeout = DEFAULT_STALL_TIMEOUT if request.stall_timeout is None else request.stall_timeout
    pace = None
    if request.realtime and (not isinstance(source, LiveSource) or source.ends):     # a file: played at its rate
        pace = request.source_fps or source.fps or 30.0
    elif request.source_fps:
        pace = request.source_fps
    return Feed(frames, realtime=request.realtime, stall_timeout=timeout or None, pace_fps=pace,
                description=source.description)


def _track_staged(request: TrackRequest, tracker_of: tuple, source: FrameSource | LiveSource, staged: list,
                  on_interrupt: Callable[[BaseException, int, str | None], None]) -> TrackResult:
    """The body of `track_source` once its inputs are checked (tracker_of: (config, new_tracker)): stage
    the outputs (into `staged`), read the first frame, check the box against it, make the tracker, then
    track every frame and commit the outputs."""
    from ..core.geometry import geometry_for
    from ..io.live import Feed, LiveFrame
    from ..io.render import Renderer
    from ..io.validation import check_box
    out_file, diag_file, render_file = _stage_track_outputs(request, staged)
    jsonl = _open_jsonl(request)                         # checked now, opened by its first line
    frames = _frames_of(request, source)
    feed = frames if isinstance(frames, Feed) else None
    try:
        try:
            first = next(frames)
        except StopIteration:
            raise UserError(f"{request.source}: no frames") from None
        first_image: np.ndarray = first.image if isinstance(first, LiveFrame) else cast(np.ndarray, first)
        try:
            box = check_box(request.box, first_image.shape[:2])
        except ValueError as exc:
            raise UserError(f"--box {request.box_text}: {one_line(exc)}") from None
        cfg, new_tracker = tracker_of
        tracker = new_tracker(cfg, geometry_for(cfg, box, first_image.shape[:2]))
        renderer = Renderer(render_file.temp, shown=request.render) if render_file else None
        fresh = feed is not None and feed.realtime and not feed.paced      # starts on a frame after the compile
        if renderer and not fresh:
            renderer.add(first_image, box, text="frame 0")    # opens the video writer before any tracking
        outputs = _TrackOutputs(out_file.open(), diag_file.open() if diag_file else None, renderer, jsonl,
                                draw_first=fresh)

        summarised = request.streaming or bool(request.jsonl)

        def interrupted(exc: BaseException) -> None:
            if outputs.written:
                _finish_track(renderer, staged, jsonl)   # keep what was written
            # else nothing was tracked: every earlier file is left as it was (the staged ones are discarded,
            # the --jsonl file was never opened), so --out and --jsonl still agree
            on_interrupt(exc, outputs.written, outputs.summary(feed) if summarised else None)
        try:
            code = _track_frames(tracker, (first, box), frames, _length(source), outputs, interrupted, feed)
        except Exception as exc:
            # a stream (a live source, --realtime or --jsonl) that stalls, ends short or fails after N frames:
            # --out (and the others) keep those N frames, as --jsonl, written line by line, does. A file,
            # folder or glob tracked without a stream fails whole (a damaged frame: every earlier file is left
            # as it was; --accept-damaged tracks through it), as before the live path
            kept = outputs.written and summarised
            if kept:
                _finish_track(renderer, staged, jsonl)
            if not summarised or not isinstance(exc, UserError):
                raise
            raise UserError(f"{one_line(exc)}; {_kept(request, outputs.written)}"
                            f"{_summary_text(outputs, feed)}") from None
        if not code:
            _finish_track(renderer, staged, jsonl)
        summary = outputs.summary(feed) if summarised else None
        return TrackResult(outputs.written, int(getattr(source, "damaged", 0) or 0), code,
                           feed.dropped if feed else 0, summary)
    finally:
        if feed is not None:
            feed.close()
        if jsonl is not None:
            jsonl.close()                                # recorded whatever happened: its reader saw the lines


def _kept(request: TrackRequest, written: int) -> str:
    """'148 boxes kept in tr.txt and tr.jsonl', or 'nothing written (...)' when no frame was tracked."""
    jsonl = f" and {request.jsonl}" if request.jsonl and request.jsonl != "-" else ""
    if not written:
        return f"nothing written ({request.out}{jsonl} left as {'they were' if jsonl else 'it was'})"
    return f"{written} boxes kept in {request.out}{jsonl}"


def _length(source: FrameSource | LiveSource) -> int | None:
    return getattr(source, "length", None)


def _summary_text(outputs: _TrackOutputs, feed: Feed | None) -> str:
    return f" ({outputs.summary(feed)})"


class _Stdout:
    """--jsonl -: the lines on stdout, flushed each (the CLI then prints its own lines on stderr)."""

    lines = 0

    def write_line(self, line: str) -> None:
        """One line, flushed; StdoutClosed when the reader went away (the CLI's PipeSafeStdout notes it as
        `broken`; a plain stdout raises BrokenPipeError)."""
        try:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()
        except BrokenPipeError:
            _stdout_to_null()
            raise StdoutClosed(self.lines) from None
        if getattr(sys.stdout, "broken", False):
            raise StdoutClosed(self.lines)
        self.lines += 1

    def close(self) -> None:
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            _stdout_to_null()


def _stdout_to_null() -> None:
    """fd 1 onto /dev/null once its reader is gone, so that no later flush fails (at exit either)."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (OSError, ValueError, AttributeError):
        pass


def _open_jsonl(request: TrackRequest) -> LiveFile | _Stdout | None:
    """Where --jsonl goes: None, stdout ('-'), or a LiveFile (checked before its first line)."""
    if not request.jsonl:
        return None
    if request.jsonl == "-":
        return _Stdout()
    from ..io.outputs import LiveFile
    return LiveFile(request.jsonl, "--jsonl", elsewhere="name another --jsonl")


def _track_outputs(request: TrackRequest) -> list[tuple[str, str]]:
    """(flag, path) of every file `track` writes ('-', stdout, is no file)."""
    jsonl = request.jsonl if request.jsonl != "-" else None
    return [(flag, path) for flag, path in (("--out", request.out), ("--diagnostics", request.diagnostics),
                                            ("--render", request.render), ("--jsonl", jsonl)) if path]


def _track_inputs(request: TrackRequest, source: FrameSource | None) -> list[tuple[str, str]]:
    """(what, path) of every file `track` reads: the video or each frame file, and --color-names (a live
    source: None, no file)."""
    inputs = [("--color-names", request.color_names)] if request.color_names else []
    if source is None:
        return inputs
    if source.paths:
        inputs += [("a frame of SOURCE", p) for p in source.paths]
    elif os.path.isfile(request.source):
        inputs.append(("SOURCE", request.source))
    return inputs


def _frame_folders(source: FrameSource) -> list[tuple[str, str]]:
    """(what, folder) of every folder `track` reads frames from (a picture written there would be a frame)."""
    return [("the folder of frames", d) for d in sorted({os.path.dirname(os.path.abspath(p)) for p in source.paths or ()})]


def _stage_track_outputs(request: TrackRequest, staged: list) -> tuple:
    """(out, diagnostics, render) StagedFiles of `track` (the last two None when not asked for). Each
    is appended to `staged` as it is made, --out first, so that the caller's cleanup discards those
    made before a later one fails its checks."""
    from ..io.outputs import StagedFile
    # each replaces only a file jaxstaple wrote (its folder's record, io.outputs): a single file is never adopted
    # by what it holds, since a user's box file reads exactly like track's (and never a symbolic link)
    out_file = StagedFile(request.out, "--out", kind=None, elsewhere="name another --out")
    staged.append(out_file)
    diag_file = render_file = None
    if request.diagnostics:
        diag_file = StagedFile(request.diagnostics, "--diagnostics", kind=None,
                               elsewhere="name another --diagnostics")
        staged.append(diag_file)
    if request.render:
        render_file = StagedFile(request.render, "--render", kind=None, elsewhere="name another --render")
        staged.append(render_file)
    return out_file, diag_file, render_file


def _scalar_fields(out: NamedTuple) -> dict[str, float | int | bool]:
    """Per-frame diagnostics of a StepOutput: every scalar field."""
    fields = {}
    for name, value in out._asdict().items():
        arr = np.asarray(value)
        if arr.ndim == 0:
            fields[name] = arr.item()
    return fields


class _TextSink(Protocol):
    """An open text output (the staged files' handles)."""

    def write(self, text: str, /) -> int: ...


class _StepTracker(Protocol):
    """What `track` needs of the tracker `new_tracker` makes (`jaxstaple.Tracker`: the run layer does not
    import the API layer)."""

    def init(self, frame: np.ndarray, box_xywh: np.ndarray, /) -> TrackerState: ...

    def step(self, state: TrackerState, frame: np.ndarray, /) -> tuple[TrackerState, StepOutput]: ...


class _LineSink(Protocol):
    """Where --jsonl lines go (`io.outputs.LiveFile`, or stdout)."""

    def write_line(self, line: str, /) -> None: ...


class _TrackOutputs:
    """Where `track` writes each frame's FrameResult: one 'x,y,w,h' line ('%.3f') in the boxes file, one
    row of every scalar StepOutput field in the diagnostics CSV (its header from frame 1; the frame column
    is the frame's index in the source), the annotated frame to the renderer (frame 0 is drawn before
    tracking), one JSON line to `jsonl`. `written` counts the box lines (the Ctrl-C and final messages print
    it); `latencies` holds frame 1 on's latency_ms (frame 0's is the tracker's start) for the summary."""

    def __init__(self, boxes: _TextSink, diagnostics: _TextSink | None, renderer: Renderer | None,
                 jsonl: _LineSink | None = None, draw_first: bool = False) -> None:
        self.boxes, self.diagnostics, self.renderer, self.jsonl = boxes, diagnostics, renderer, jsonl
        self.draw_first = draw_first        # the first frame tracked is drawn with its result (fresh start)
        self.written = 0
        self.latencies: list[float] = []
        self._header_done = False

    def result(self, r: FrameResult) -> None:
        """One frame's result: the JSON line (first: when stdout's reader is gone, StdoutClosed leaves --out
        with the lines it got), then the box line, the diagnostics row and the drawing."""
        if self.jsonl is not None:
            self.jsonl.write_line(r.json())
        self.boxes.write("%.3f,%.3f,%.3f,%.3f\n" % r.box)
        self.written += 1
        if r.output is None and self.draw_first and self.renderer and r.image is not None:
            self.renderer.add(r.image, np.asarray(r.box, np.float32), text=f"frame {r.frame}")
        if r.output is not None:
            self.latencies.append(r.latency_ms)
            if self.diagnostics is not None:
                fields = _scalar_fields(r.output)
                if not self._header_done:
                    self.diagnostics.write("frame," + ",".join(fields) + "\n")
                    self._header_done = True
                self.diagnostics.write(f"{r.frame}," + ",".join(f"{float(v):.6g}" for v in fields.values()) + "\n")
            if self.renderer and r.image is not None:
                self.renderer.add(r.image, np.asarray(r.box, np.float32), text=f"frame {r.frame}")

    def summary(self, feed: Feed | None) -> str:
        """'frames N, dropped D, latency p50 X ms / p99 Y ms' of the frames written so far."""
        from ..io.live import latency_summary
        return latency_summary(self.latencies, self.written, feed.dropped if feed is not None else 0,
                               feed.skipped if feed is not None else 0)


def _track_frames(tracker: _StepTracker, start: tuple, frames: Iterator, length: int | None,
                  outputs: _TrackOutputs, interrupted: Callable[[BaseException], None], feed: Feed | None = None) -> int:
    """Initialise on start = (first frame: uint8[h, w, 3] or a LiveFrame, box f32[4]), then step through the
    rest of `frames` (`io.live.follow`: each checked to have frame 0's size), writing every result to
    `outputs`. Real time (`feed` realtime): the step compiles on frame 0 and the frames that waited meanwhile
    are let go (`Feed.settle`). On Ctrl-C: `interrupted(exc)` (keep what was written, say so) while the bar
    is still open, then the exit code (130 for Ctrl-C, 143 for SIGTERM); 0 when every frame was tracked.
    Other errors propagate."""
    from ..io.live import follow
    from ..io.progress import Progress
    first, box = start
    realtime = feed is not None and feed.realtime
    # the bar redraws one line with \r: only on a terminal (a log would get every redraw)
    with Progress(length, "frames", "track", enabled=sys.stderr.isatty()) as bar:
        try:
            # a live source runs on while the step compiles: start on its newest frame after the compile
            fresh = realtime and feed is not None and not feed.paced
            settle = (lambda: feed.settle(probe=True)) if fresh and feed is not None else \
                feed.settle if realtime and feed is not None else None
            for result in follow(tracker, itertools.chain([first], frames), box,
                                 on_frame=lambda t: check_interrupt(),   # an interrupt a GC callback swallowed
                                 ready=settle, warm_up=realtime, fresh_start=fresh):
                outputs.result(result)
                if result.output is not None:
                    bar.update(1)
            check_interrupt()
        except (KeyboardInterrupt, StdoutClosed) as exc:
            interrupted(exc)
            return interrupt_code(exc)
    return 0


def _finish_track(renderer: Renderer | None, staged: list, jsonl: LiveFile | _Stdout | None = None) -> None:
    """Close the video, rename every staged output into place and close (record) the JSON lines."""
    if renderer:
        renderer.close()
    for f in staged:
        f.commit()
    if jsonl is not None:
        jsonl.close()
