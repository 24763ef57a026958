"""`jaxstaple-trax`: jaxstaple as a TraX server, so the VOT toolkit (`vot evaluate`) runs it.

    pip install 'jaxstaple[trax]'          # vot-trax, the TraX reference implementation's Python wrapper
    jaxstaple-trax --tracker ours [--set fixed_area=4096]

trackers.ini of a VOT workspace:

    [jaxstaple]
    label = jaxstaple
    protocol = trax
    command = jaxstaple-trax --tracker ours

The VOT toolkit starts the command with the TraX streams on its stdin/stdout (or a socket named by
TRAX_SOCKET; the library picks it up). The server offers rectangle and polygon regions and path or
memory images (colour channel). On `initialize` it reads the frame (cv2, BGR -> RGB; a memory image
as it comes), takes the region's box (a polygon: its axis-aligned min/max box, as the `vot` dataset
loader does) in VOT's 0-based pixel coordinates, and starts a jaxstaple tracker; on `frame` it
steps and replies with the rectangle. A supervised experiment re-initialises with a new
`initialize` request, which starts a fresh tracker. Logs go to stderr (the protocol's stream is
stdout; the TraX parser skips anything that is not a message).

A path image is decoded by `io.frames.decode_frame`, the decoder of `track` and `eval`, with the same
checks: a damaged frame (cut short, or with corrupt data) ends the session with the reason unless
`--accept-damaged-frames`. Every error is one line on stderr (and the quit reason sent to the client):
a bad command line or `--set` exits 2; an error during the session (a frame that cannot be read, a
client that sends something that is no TraX message or closes stdin where a message was due) exits 1,
and says what was read. stdin closed in the middle of a request (a message cut short, an `initialize` without
its `frame`) ends the session the same way within a second of the EOF (the TraX library would wait for
the rest forever). An image of a type the server did not offer in its hello (a `buffer` or `url` image)
is named as such, with the types it offers.

`--log FILE` goes through the write guard (`io/outputs.py`): an existing FILE that jaxstaple did not write
is refused (exit 2, before the session); the log is written under a staging name next to FILE and put in
place, recorded in the folder's `.jaxstaple-written.jsonl`, when the session ends (so a rerun may replace it).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal, NoReturn

import numpy as np

if TYPE_CHECKING:
    from trax.server import Server

    from ..api import Tracker
    from ..core.config import StapleConfig
    from ..io.outputs import StagedFile

__all__ = ["main", "region_to_box", "JaxstapleTraxTracker"]


def region_to_box(region: Any) -> np.ndarray:
    """(x, y, w, h) of a TraX Rectangle (its bounds) or Polygon (min/max of its points), float64[4]."""
    from trax.region import Region
    if region.type == Region.RECTANGLE:
        return np.asarray(region.bounds(), dtype=np.float64)
    if region.type == Region.POLYGON:
        pts = np.asarray([region.get(i) for i in range(region.size())], dtype=np.float64)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])
    raise ValueError(f"unsupported TraX region type {region.type!r} (rectangle or polygon)")


def _frame(images: Any, accept_damaged: bool = False) -> np.ndarray:
    """uint8[H, W, 3] RGB of the colour image of a TraX request (a path, decoded by io.frames as `track`
    decodes a frame, or a memory image)."""
    from trax.image import Image, ImageChannel
    image = images.get(ImageChannel.COLOR)
    if image is None:
        raise ValueError("the TraX request has no colour image")
    if image.type() == Image.PATH:
        from ..io.frames import FrameError, decode_frame
        path = image.path()
        try:
            rgb, _damaged = decode_frame(path, accept_damaged=accept_damaged)
        except FrameError as exc:
            text = str(exc)
            prefix = f"cannot read frame {path}: "
            raise ValueError(f"cannot read the frame {path}: {text[len(prefix):]}" if text.startswith(prefix)
                             else text) from None
        return rgb
    if image.type() == Image.MEMORY:
        arr = image.array()
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[..., 0]
        if arr.ndim == 2:
            arr = np.repeat(arr[..., None], 3, axis=-1)
        return np.ascontiguousarray(arr.astype(np.uint8))
    raise ValueError(f"unsupported TraX image type {image.type()!r} (path or memory)")


class JaxstapleTraxTracker:
    """One jaxstaple tracker per initialisation: `initialize(frame, box)`, `frame(frame) -> box`."""

    def __init__(self, config: StapleConfig):
        self.config = config
        self._tracker: Tracker | None = None
        self._state: Any = None

    def initialize(self, rgb: np.ndarray, box: Sequence[float] | np.ndarray) -> np.ndarray:
        from ..api import make_tracker
        from ..core.geometry import geometry_for
        from ..io.validation import check_box
        b = check_box(np.asarray(box, dtype=np.float64), rgb.shape[:2])
        self._tracker = make_tracker(self.config, geometry_for(self.config, b, rgb.shape[:2]))
        self._state = self._tracker.init(rgb, b)
        return np.asarray(b, dtype=np.float64)

    def frame(self, rgb: np.ndarray) -> np.ndarray:
        if self._state is None or self._tracker is None:
            raise RuntimeError("a TraX frame request before initialize")
        self._state, out = self._tracker.step(self._state, rgb)
        return np.asarray(out.box_xywh, dtype=np.float64)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors, exit 2 (its default prints the whole usage first)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(str(message).split())} (see `{self.prog} -h`)\n")


class _BadArgument(Exception):
    """A command-line value that argparse accepted but jaxstaple cannot use: one line, exit 2."""


def _parse_sets(values: Sequence[str] | None) -> dict[str, Any]:
    """--set key=value (value as JSON when it parses: numbers, true/false; else the string)."""
    out: dict[str, Any] = {}
    for item in values or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise _BadArgument(f"--set takes KEY=VALUE (e.g. fixed_area=4096), got {item!r}")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def _config(tracker: str, overrides: dict[str, Any]) -> StapleConfig:
    """The preset with the --set overrides, each checked by StapleConfig (its field checks by dtype and
    range, naming the field) and by building its traced parameters; a problem is a _BadArgument."""
    from .. import configs
    try:
        config = configs.by_name(tracker)
    except (ValueError, KeyError) as exc:
        raise _BadArgument(f"--tracker {tracker}: {exc}") from None
    known = {f.name for f in dataclasses.fields(config)}
    for key in overrides:
        if key not in known:
            raise _BadArgument(f"--set {key}: not a StapleConfig field")
    try:
        config = dataclasses.replace(config, **overrides)
    except (ValueError, TypeError, OverflowError) as exc:
        raise _BadArgument(f"--set: {exc}") from None
    try:
        config.params()
    except (ValueError, TypeError, OverflowError) as exc:     # name the field: try them one at a time
        base = configs.by_name(tracker)
        for key, value in overrides.items():
            try:
                dataclasses.replace(base, **{key: value}).params()
            except (ValueError, TypeError, OverflowError) as one:
                raise _BadArgument(f"--set {key}={value!r}: {one}") from None
        raise _BadArgument(f"--set: {exc}") from None
    return config


def _log_target(log: str | None) -> str | Literal[False]:
    """The --log file as an absolute path (the TraX library makes its folder and truncates the file);
    a folder, or a file that cannot be written, is a _BadArgument."""
    if not log:
        return False
    path = os.path.abspath(log)
    if os.path.isdir(path):
        raise _BadArgument(f"--log {log}: a folder; give a file for the TraX library's log")
    parent = os.path.dirname(path)
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise _BadArgument(f"--log {log}: {parent} is a file, not a folder")
    if os.path.exists(path) and not os.access(path, os.W_OK) or os.path.isdir(parent) and not os.access(parent, os.W_OK):
        raise _BadArgument(f"--log {log}: permission denied")
    from ..io.errors import UserError
    from ..io.outputs import check_replaceable
    try:        # the write guard: a file jaxstaple did not write is never replaced
        check_replaceable(log, "--log", kind=None, elsewhere="give another --log")
    except (UserError, OSError) as exc:
        raise _BadArgument(_one_line(exc)) from None
    return path


def _staged_log(path: str | Literal[False]) -> StagedFile | None:
    """A StagedFile for the --log file (None without one): the TraX library writes the staging file, and
    `_commit_log` puts it in place, recorded, when the session ends."""
    if not path:
        return None
    from ..io.outputs import StagedFile
    return StagedFile(path, "--log", kind=None, elsewhere="give another --log")


def _commit_log(staged: StagedFile | None, data: bytes | None = None) -> None:
    """Put the --log file in place (recorded in its folder's record): the staging file as the TraX library
    left it, or `data` (what it held when the session was cut off) written under the guard."""
    if staged is None or staged.done:
        return
    try:
        if data is None:
            staged.commit()
        else:
            from ..io.outputs import write_bytes
            write_bytes(staged.path, data, "--log", kind=None, elsewhere="give another --log")
            staged.discard()
    except Exception as exc:          # the session's outcome stands; say why the log is missing
        staged.discard()
        print(f"jaxstaple-trax: warning: the TraX log was not written: {_one_line(exc)}", file=sys.stderr)


class _StdinTap:
    """What the client sent on stdin, for the error when it is no TraX message: the real stdin is read on a
    thread that keeps the last bytes and passes everything on, unchanged, to the TraX library through a pipe
    put in place of fd 0. Not used with TRAX_SOCKET / TRAX_IN (the library then reads elsewhere)."""

    KEEP = 200
    HEAD = 4096       # the first bytes since the last message understood (where a request's image starts)

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.tail, self.head, self.total, self.mark, self.eof = b"", b"", 0, 0, False
        self.eof_at: float | None = None            # time.monotonic() of the EOF
        self.waiting_since: float | None = None     # time.monotonic() since the TraX library is waiting for a request
        self._real = os.dup(0)
        read_end, self._write_end = os.pipe()
        os.dup2(read_end, 0)
        os.close(read_end)
        self._thread = threading.Thread(target=self._pump, name="jaxstaple-trax-stdin", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        try:
            while True:
                chunk = os.read(self._real, 65536)
                if not chunk:
                    break
                with self._lock:
                    self.total += len(chunk)
                    self.tail = (self.tail + chunk)[-self.KEEP:]
                    if len(self.head) < self.HEAD:
                        self.head += chunk[:self.HEAD - len(self.head)]
                os.write(self._write_end, chunk)
        except OSError:
            pass
        finally:
            with self._lock:
                self.eof, self.eof_at = True, time.monotonic()
            try:
                os.close(self._write_end)
            except OSError:
                pass

    def message_done(self) -> None:
        """A message was understood: what comes after it is the next message."""
        with self._lock:
            self.mark, self.head = self.total, b""

    def waiting(self, now: bool) -> None:
        """The TraX library is (now=True) or is no longer waiting for a request."""
        with self._lock:
            self.waiting_since = time.monotonic() if now else None

    def stuck(self, after: float) -> bool:
        """Whether the library has been waiting for more than `after` s since stdin was closed: everything the
        client sent was in the pipe by then, so it waits for bytes that will never come."""
        with self._lock:
            if not self.eof or self.eof_at is None or self.waiting_since is None:
                return False
            return time.monotonic() - max(self.eof_at, self.waiting_since) > after

    def pending_head(self) -> str:
        """The first bytes the client sent since the last message understood, as text."""
        with self._lock:
            return self.head.decode("utf-8", "replace")

    def what_was_read(self, cut_short: bool = False) -> str:
        """Words for what the client sent since the last message understood (`cut_short`: stdin was closed
        before the request was complete)."""
        self._thread.join(timeout=0.5)          # an EOF the library saw first reaches the flag here
        with self._lock:
            pending, tail, eof = self.total - self.mark, self.tail, self.eof
        if pending <= 0:
            return ("the TraX protocol expected a message (@@TRAX:initialize, frame or quit) but stdin was closed "
                    "(the client went away)" if eof else
                    "the TraX protocol expected a message (@@TRAX:initialize, frame or quit) but nothing was read")
        text = tail[-min(pending, self.KEEP):].decode("utf-8", "replace")
        more = "..." if pending > self.KEEP else ""
        ended = (", then stdin was closed" + (" before the request was complete" if cut_short else "")) if eof else ""
        return (f"the TraX protocol expected a message (@@TRAX:initialize, frame or quit) but read "
                f"{more}{text!r}{ended}")


# the image types the server offers in its hello (trax.image=path;memory;): vot-trax's names
_IMAGE_TYPES = ("path", "memory")
# a request's argument, quoted (perhaps cut off at the end of what was kept) or not
_ARGUMENT = re.compile(r' +(?:"((?:[^"\\]|\\.)*)"?|([^ \n"]+))')
_SCHEME = re.compile(r"([A-Za-z][A-Za-z0-9+.-]*):")


def _image_type(argument: str) -> str | None:
    """The TraX image type of a request argument by its URI scheme (libtrax's image_decode: file: a path,
    image: memory, data: a buffer, any other scheme a url); None for what is no image (a region, a property)."""
    m = _SCHEME.match(argument)
    if not m:
        return None
    scheme = m.group(1).lower()
    return {"file": "path", "image": "memory", "data": "buffer"}.get(scheme, "url")


def _unsupported_image(text: str, offered: tuple[str, ...] = _IMAGE_TYPES) -> str | None:
    """One line for an image whose type the server does not offer in the request that `text` begins with
    (its `initialize` messages and the `frame` that completes it, or a `frame`), or None. What the client
    sent is shown cut to 80 characters."""
    for line in text.split("\n"):
        m = re.match(r"@@TRAX:(initialize|frame|quit)(?= |$)", line)
        if not m:
            continue
        if m.group(1) == "quit":
            break
        for quoted in _ARGUMENT.finditer(line, m.end()):
            argument = quoted.group(1) if quoted.group(1) is not None else quoted.group(2)
            kind = _image_type(argument)
            if kind is None or kind in offered:
                continue
            shown = argument if len(argument) <= 80 else argument[:80] + "..."
            return (f"the TraX client sent a {kind} image ({shown!r}) in its {m.group(1)} message: jaxstaple-trax "
                    f"does not support {kind} images; its hello offers {' and '.join(offered)} images "
                    f"(trax.image={';'.join(offered)};)")
        if m.group(1) == "frame":           # the end of the request
            break
    return None


def _quit_line(reason: str) -> bytes:
    """The TraX quit message with `reason`, as the TraX library writes it."""
    escaped = reason.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'@@TRAX:quit "trax.reason={escaped}" \n'.encode()


def _watch(tap: _StdinTap, end: Callable[[], None], done: threading.Event, after: float = 0.5) -> threading.Thread:
    """A thread that calls `end()` once the TraX library is stuck waiting after stdin was closed (it waits
    forever for the rest of a message cut short, or for the frame of an initialize: a loop in C), until
    `done` is set."""
    def run() -> None:
        while not tap.stuck(after):
            if done.wait(0.05):
                return
        end()
    thread = threading.Thread(target=run, name="jaxstaple-trax-eof", daemon=True)
    thread.start()
    return thread


def _fd_open(fd: int) -> bool:
    try:
        os.fstat(fd)
        return True
    except OSError:
        return False


def _one_line(exc: object) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = _Parser(prog="jaxstaple-trax", description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--tracker", default="staple", help="a jaxstaple preset (staple, ours, ...)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a StapleConfig field (repeatable), e.g. --set fixed_area=4096")
    parser.add_argument("--log", default=None, help="a file for the TraX library's log")
    parser.add_argument("--accept-damaged-frames", action="store_true",
                        help="track frames that are damaged (cut short, corrupt data) instead of ending the session")
    return parser.parse_args(argv)


def _trax_installed() -> bool:
    try:
        import trax  # noqa: F401
        import trax.image  # noqa: F401
        import trax.region  # noqa: F401
        import trax.server  # noqa: F401
    except ImportError:
        return False
    return True


def _open_tap() -> _StdinTap | None:
    """The stdin tap, unless the TraX library reads elsewhere (TRAX_SOCKET / TRAX_IN) or there is no stdin."""
    if os.environ.get("TRAX_SOCKET") or os.environ.get("TRAX_IN"):
        return None
    try:
        return _StdinTap()
    except OSError:                 # no stdin at all: the library reports it
        return None


def _new_server(tracker_name: str, staged: StagedFile | None) -> Server:
    from trax.image import Image
    from trax.region import Region
    from trax.server import Server
    return Server([Region.RECTANGLE, Region.POLYGON], [getattr(Image, t.upper()) for t in _IMAGE_TYPES],
                  tracker_name=f"jaxstaple-{tracker_name}", tracker_family="jaxstaple",
                  log=str(staged.temp) if staged is not None else False)


def _cut_off(tap: _StdinTap, staged: StagedFile | None, ending: threading.Lock) -> None:
    """stdin was closed mid-request and the library waits for the rest forever (in C, where this thread
    cannot reach it): say what was read, tell the client, keep the log, and leave the process."""
    if not ending.acquire(blocking=False):
        return
    reason = tap.what_was_read(cut_short=True)
    reason = _unsupported_image(tap.pending_head()) or reason
    print(f"jaxstaple-trax: error: {_one_line(reason)}", file=sys.stderr, flush=True)
    try:
        os.write(1, _quit_line(_one_line(reason)))
    except OSError:
        pass
    if staged is not None:      # what the library wrote so far (its wait loop adds empty lines)
        try:
            data = staged.temp.read_bytes()
        except OSError:
            data = b""
        _commit_log(staged, data.rstrip(b"\n") + b"\n" if data.strip() else data)
    os._exit(1)


def _next_request(server: Server, tap: _StdinTap | None) -> Any:
    """The client's next TraX request; a ValueError in one line when what came is no TraX message."""
    from trax import TraxException
    try:
        if tap is not None:
            tap.waiting(True)
        request = server.wait()
    except TraxException as exc:
        said = _one_line(exc)
        said = "" if said.endswith(": Unknown") else f" ({said})"     # the library's words add nothing
        if tap is not None:
            raise ValueError(_unsupported_image(tap.pending_head()) or f"{tap.what_was_read()}{said}") from None
        if not _fd_open(0) and not os.environ.get("TRAX_SOCKET"):
            raise ValueError(f"the TraX protocol expected a message (@@TRAX:initialize, frame or quit) "
                             f"but stdin is closed (no TraX client on it){said}") from None
        raise ValueError(f"the TraX protocol expected a message (@@TRAX:initialize, frame or quit) "
                         f"but none came{said}") from None
    finally:
        if tap is not None:
            tap.waiting(False)
    if tap is not None:
        tap.message_done()
    return request


def _serve(server: Server, tap: _StdinTap | None, tracker: JaxstapleTraxTracker,
           accept_damaged: bool) -> tuple[int, str | None]:
    """Answer requests until the client quits: (exit code, the quit reason, None on a normal end)."""
    from trax import TraxStatus
    from trax.region import Rectangle
    try:
        while True:
            request = _next_request(server, tap)
            if request.type == TraxStatus.QUIT:
                break
            rgb = _frame(request.image, accept_damaged)
            if request.type == TraxStatus.INITIALIZE:
                if not request.objects:
                    raise ValueError("initialize request without a region")
                box = tracker.initialize(rgb, region_to_box(request.objects[0][0]))
            elif request.type == TraxStatus.FRAME:
                box = tracker.frame(rgb)
            else:
                continue
            x, y, w, h = (float(v) for v in box)
            server.status([(Rectangle.create(x, y, w, h), {})])
    except Exception as exc:          # tell the client why, then stop
        return 1, _one_line(exc)
    except KeyboardInterrupt:
        return 130, "interrupted"
    return 0, None


def main(argv: Sequence[str] | None = None) -> int:
    """Serve one TraX session until the client quits; 0 on a normal end, 2 for a bad command line, 1 after
    an error in the session (reported to the client as the quit reason and on stderr, in one line)."""
    args = _parse_args(argv)
    try:
        config = _config(args.tracker, _parse_sets(args.set))
        log = _log_target(args.log)
    except _BadArgument as exc:
        print(f"jaxstaple-trax: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    if not _trax_installed():
        print("jaxstaple-trax: error: the TraX bindings are missing: pip install 'jaxstaple[trax]' (vot-trax)",
              file=sys.stderr)
        return 2
    tap = _open_tap()
    tracker = JaxstapleTraxTracker(config)
    try:
        staged = _staged_log(log)
    except Exception as exc:            # the guard's UserError (a folder that takes no file), an OSError
        print(f"jaxstaple-trax: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    server: Server | None
    try:
        server = _new_server(args.tracker, staged)
    except OSError as exc:
        if staged is not None:
            staged.discard()
        print(f"jaxstaple-trax: error: cannot write the TraX log {log}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        if staged is not None:
            staged.discard()
        print(f"jaxstaple-trax: error: {_one_line(exc)}", file=sys.stderr)
        return 1

    ending = threading.Lock()            # the main thread or the EOF watch: one of them ends the session
    done = threading.Event()
    if tap is not None:
        _watch(tap, functools.partial(_cut_off, tap, staged, ending), done)
    code, reason = _serve(server, tap, tracker, args.accept_damaged_frames)
    if not ending.acquire(blocking=False):       # the EOF watch is ending the process
        time.sleep(60)
    done.set()
    if reason is not None:
        print(f"jaxstaple-trax: error: {reason}", file=sys.stderr)
    try:
        server.quit(reason=reason) if reason is not None else server.quit()
    except Exception:
        pass
    if staged is not None:
        # the TraX library's log is closed when its logger goes: after the handle (whose cleanup may log)
        if getattr(server, "_handle", None) is not None:
            server._handle = None
        server = None
        _commit_log(staged)
    return code


if __name__ == "__main__":
    sys.exit(main())
