"""`jaxstaple track`: one target through a video, a folder of frames or a glob, box by box into files.

    request = TrackRequest(source="seq/*.jpg", box=np.float32([10, 20, 30, 40]), box_text="10,20,30,40")
    result = track_source(request, jaxstaple.make_tracker, on_interrupt=lambda exc, written: ...)

Every input and output is checked before the first box is written; all outputs are staged
(`io.outputs.StagedFile`) and renamed into place at the end (or on Ctrl-C), so a failure leaves
existing files intact. Writes: the boxes (one 'x,y,w,h' line per frame, '%.3f'), optionally a per-frame
diagnostics CSV (every scalar StepOutput field) and an annotated video or montage.
"""
from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from ..io.errors import UserError, one_line
from ..io.interrupts import Terminated
from ..io.interrupts import check as check_interrupt

if TYPE_CHECKING:
    from ..core.config import StapleConfig
    from ..core.geometry import Geometry
    from ..core.tracker import StepOutput, TrackerState
    from ..io.frames import FrameSource
    from ..io.render import Renderer

__all__ = ["TrackRequest", "TrackResult", "track_source", "preset_config", "EXIT_INTERRUPTED", "EXIT_TERMINATED",
           "interrupt_code"]

EXIT_INTERRUPTED = 130      # Ctrl-C (128 + SIGINT)
EXIT_TERMINATED = 143       # SIGTERM (128 + SIGTERM)


def interrupt_code(exc: BaseException) -> int:
    """The exit code of an interrupted command: 143 for SIGTERM, 130 for Ctrl-C."""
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


@dataclasses.dataclass(frozen=True)
class TrackResult:
    """What a `track` run wrote: `written` box lines, `damaged` frames tracked although damaged, and the
    exit code (0, or the interrupt's: 130 for Ctrl-C, 143 for SIGTERM)."""

    written: int
    damaged: int
    code: int = 0


def track_source(request: TrackRequest, new_tracker: Callable[[StapleConfig, Geometry], _StepTracker],
                 on_interrupt: Callable[[BaseException, int], None]) -> TrackResult:
    """Track `request` with `new_tracker(config, geometry)` (`jaxstaple.make_tracker`: the run layer does not
    import the API layer), writing its files. On Ctrl-C (or SIGTERM) the boxes written so far are kept and
    `on_interrupt(exc, written)` is called while the progress bar is still open (the CLI's message); the
    result then carries the interrupt's exit code. UserError (one line) for unusable inputs, before
    anything is written."""
    from ..io.frames import open_source
    source = open_source(request.source, accept_damaged=request.accept_damaged)
    source.check()
    from ..io.outputs import check_outputs
    check_outputs(_track_outputs(request), _track_inputs(request, source), frame_folders=_frame_folders(source))
    cfg = preset_config(request.tracker, request.color_names)
    staged: list = []
    try:
        return _track_staged(request, (cfg, new_tracker), source, staged, on_interrupt)
    finally:
        for f in staged:
            f.discard()            # no-op after commit


def _track_staged(request: TrackRequest, tracker_of: tuple, source: FrameSource, staged: list,
                  on_interrupt: Callable[[BaseException, int], None]) -> TrackResult:
    """The body of `track_source` once its inputs are checked (tracker_of: (config, new_tracker)): stage
    the outputs (into `staged`), read the first frame, check the box against it, make the tracker, then
    track every frame and commit the outputs."""
    from ..core.geometry import geometry_for
    from ..io.render import Renderer
    from ..io.validation import check_box
    out_file, diag_file, render_file = _stage_track_outputs(request, staged)
    frames = iter(source)
    try:
        first = next(frames)
    except StopIteration:
        raise UserError(f"{request.source}: no frames") from None
    try:
        box = check_box(request.box, first.shape[:2])
    except ValueError as exc:
        raise UserError(f"--box {request.box_text}: {one_line(exc)}") from None
    cfg, new_tracker = tracker_of
    tracker = new_tracker(cfg, geometry_for(cfg, box, first.shape[:2]))
    renderer = Renderer(render_file.temp, shown=request.render) if render_file else None
    if renderer:
        renderer.add(first, box, text="frame 0")    # opens the video writer before any tracking
    outputs = _TrackOutputs(out_file.open(), diag_file.open() if diag_file else None, renderer)

    def interrupted(exc: BaseException) -> None:
        _finish_track(renderer, staged)       # keep what was written
        on_interrupt(exc, outputs.written)
    code = _track_frames(tracker, (first, box), frames, source.length, outputs, interrupted)
    if not code:
        _finish_track(renderer, staged)
    return TrackResult(outputs.written, int(source.damaged or 0), code)


def _track_outputs(request: TrackRequest) -> list[tuple[str, str]]:
    """(flag, path) of every file `track` writes."""
    return [(flag, path) for flag, path in (("--out", request.out), ("--diagnostics", request.diagnostics),
                                            ("--render", request.render)) if path]


def _track_inputs(request: TrackRequest, source: FrameSource) -> list[tuple[str, str]]:
    """(what, path) of every file `track` reads: the video or each frame file, and --color-names."""
    inputs = [("--color-names", request.color_names)] if request.color_names else []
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
    # by what it holds, since a user's box file reads exactly like track's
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


class _TrackOutputs:
    """Where `track` writes each frame: one 'x,y,w,h' line ('%.3f') in the boxes file, one row of
    every scalar StepOutput field in the diagnostics CSV (its header from frame 1), the annotated
    frame to the renderer. `written` counts the box lines (the Ctrl-C and final messages print it)."""

    def __init__(self, boxes: _TextSink, diagnostics: _TextSink | None, renderer: Renderer | None) -> None:
        self.boxes, self.diagnostics, self.renderer = boxes, diagnostics, renderer
        self.written = 0
        self._header_done = False

    def box(self, box: np.ndarray) -> None:
        self.boxes.write("%.3f,%.3f,%.3f,%.3f\n" % tuple(box))
        self.written += 1

    def frame(self, t: int, frame: np.ndarray, out: StepOutput) -> None:
        """Frame t >= 1 and the StepOutput the tracker gave for it."""
        b = np.asarray(out.box_xywh)
        self.box(b)
        if self.diagnostics is not None:
            fields = _scalar_fields(out)
            if not self._header_done:
                self.diagnostics.write("frame," + ",".join(fields) + "\n")
                self._header_done = True
            self.diagnostics.write(f"{t}," + ",".join(f"{float(v):.6g}" for v in fields.values()) + "\n")
        if self.renderer:
            self.renderer.add(frame, b, text=f"frame {t}")


def _track_frames(tracker: _StepTracker, start: tuple, frames: Iterator[np.ndarray], length: int | None, outputs: _TrackOutputs,
                  interrupted: Callable[[BaseException], None]) -> int:
    """Initialise on start = (first frame uint8[h, w, 3], box f32[4]), then step through the rest of
    `frames`, each checked to have frame 0's size, writing every box to `outputs`. On Ctrl-C:
    `interrupted(exc)` (keep what was written, say so) while the bar is still open, then the exit code
    (130 for Ctrl-C, 143 for SIGTERM); 0 when every frame was tracked. Other errors propagate."""
    from ..io.progress import Progress
    from ..io.validation import check_frame
    first, box = start
    # the bar redraws one line with \r: only on a terminal (a log would get every redraw)
    with Progress(length, "frames", "track", enabled=sys.stderr.isatty()) as bar:
        try:
            state = tracker.init(first, box)
            outputs.box(box)
            for t, frame in enumerate(frames, start=1):
                check_interrupt()        # a SIGTERM whose exception a GC callback swallowed
                check_frame(frame, first.shape[:2], what=f"frame {t}")
                state, out = tracker.step(state, frame)
                outputs.frame(t, frame, out)
                bar.update(1)
            check_interrupt()
        except KeyboardInterrupt as exc:
            interrupted(exc)
            return interrupt_code(exc)
    return 0


def _finish_track(renderer: Renderer | None, staged: list) -> None:
    """Close the video and rename every staged output into place."""
    if renderer:
        renderer.close()
    for f in staged:
        f.commit()
