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
and says what was read.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import threading

import numpy as np

__all__ = ["main", "region_to_box", "JaxstapleTraxTracker"]


def region_to_box(region) -> np.ndarray:
    """(x, y, w, h) of a TraX Rectangle (its bounds) or Polygon (min/max of its points), float64[4]."""
    from trax.region import Region
    if region.type == Region.RECTANGLE:
        return np.asarray(region.bounds(), dtype=np.float64)
    if region.type == Region.POLYGON:
        pts = np.asarray([region.get(i) for i in range(region.size())], dtype=np.float64)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])
    raise ValueError(f"unsupported TraX region type {region.type!r} (rectangle or polygon)")


def _frame(images, accept_damaged: bool = False) -> np.ndarray:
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

    def __init__(self, config):
        self.config = config
        self._tracker = None
        self._state = None

    def initialize(self, rgb: np.ndarray, box) -> np.ndarray:
        from ..api import make_tracker
        from ..core.geometry import geometry_for
        from ..io.validation import check_box
        b = check_box(np.asarray(box, dtype=np.float64), rgb.shape[:2])
        self._tracker = make_tracker(self.config, geometry_for(self.config, b, rgb.shape[:2]))
        self._state = self._tracker.init(rgb, b)
        return np.asarray(b, dtype=np.float64)

    def frame(self, rgb: np.ndarray) -> np.ndarray:
        if self._state is None:
            raise RuntimeError("a TraX frame request before initialize")
        self._state, out = self._tracker.step(self._state, rgb)
        return np.asarray(out.box_xywh, dtype=np.float64)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors, exit 2 (its default prints the whole usage first)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(str(message).split())} (see `{self.prog} -h`)\n")


class _BadArgument(Exception):
    """A command-line value that argparse accepted but jaxstaple cannot use: one line, exit 2."""


def _parse_sets(values) -> dict:
    """--set key=value (value as JSON when it parses: numbers, true/false; else the string)."""
    out = {}
    for item in values or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise _BadArgument(f"--set takes KEY=VALUE (e.g. fixed_area=4096), got {item!r}")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def _config(tracker: str, overrides: dict):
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


def _log_target(log):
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
    return path


class _StdinTap:
    """What the client sent on stdin, for the error when it is no TraX message: the real stdin is read on a
    thread that keeps the last bytes and passes everything on, unchanged, to the TraX library through a pipe
    put in place of fd 0. Not used with TRAX_SOCKET / TRAX_IN (the library then reads elsewhere)."""

    KEEP = 200

    def __init__(self):
        self._lock = threading.Lock()
        self.tail, self.total, self.mark, self.eof = b"", 0, 0, False
        self._real = os.dup(0)
        read_end, self._write_end = os.pipe()
        os.dup2(read_end, 0)
        os.close(read_end)
        self._thread = threading.Thread(target=self._pump, name="jaxstaple-trax-stdin", daemon=True)
        self._thread.start()

    def _pump(self):
        try:
            while True:
                chunk = os.read(self._real, 65536)
                if not chunk:
                    break
                with self._lock:
                    self.total += len(chunk)
                    self.tail = (self.tail + chunk)[-self.KEEP:]
                os.write(self._write_end, chunk)
        except OSError:
            pass
        finally:
            with self._lock:
                self.eof = True
            try:
                os.close(self._write_end)
            except OSError:
                pass

    def message_done(self):
        """A message was understood: what comes after it is the next message."""
        with self._lock:
            self.mark = self.total

    def what_was_read(self) -> str:
        """Words for what the client sent since the last message understood."""
        self._thread.join(timeout=0.5)          # an EOF the library saw first reaches the flag here
        with self._lock:
            pending, tail, eof = self.total - self.mark, self.tail, self.eof
        if pending <= 0:
            return ("the TraX protocol expected a message (@@TRAX:initialize, frame or quit) but stdin was closed "
                    "(the client went away)" if eof else
                    "the TraX protocol expected a message (@@TRAX:initialize, frame or quit) but nothing was read")
        text = tail[-min(pending, self.KEEP):].decode("utf-8", "replace")
        more = "..." if pending > self.KEEP else ""
        ended = ", then stdin was closed" if eof else ""
        return (f"the TraX protocol expected a message (@@TRAX:initialize, frame or quit) but read "
                f"{more}{text!r}{ended}")


def _fd_open(fd: int) -> bool:
    try:
        os.fstat(fd)
        return True
    except OSError:
        return False


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv=None) -> int:
    """Serve one TraX session until the client quits; 0 on a normal end, 2 for a bad command line, 1 after
    an error in the session (reported to the client as the quit reason and on stderr, in one line)."""
    parser = _Parser(prog="jaxstaple-trax", description=__doc__.split("\n\n")[0])
    parser.add_argument("--tracker", default="staple", help="a jaxstaple preset (staple, ours, ...)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a StapleConfig field (repeatable), e.g. --set fixed_area=4096")
    parser.add_argument("--log", default=None, help="a file for the TraX library's log")
    parser.add_argument("--accept-damaged-frames", action="store_true",
                        help="track frames that are damaged (cut short, corrupt data) instead of ending the session")
    args = parser.parse_args(argv)
    try:
        config = _config(args.tracker, _parse_sets(args.set))
        log = _log_target(args.log)
    except _BadArgument as exc:
        print(f"jaxstaple-trax: error: {_one_line(exc)}", file=sys.stderr)
        return 2

    try:
        from trax import TraxException, TraxStatus
        from trax.image import Image
        from trax.region import Rectangle, Region
        from trax.server import Server
    except ImportError:
        print("jaxstaple-trax: error: the TraX bindings are missing: pip install 'jaxstaple[trax]' (vot-trax)",
              file=sys.stderr)
        return 2

    tap = None
    if not (os.environ.get("TRAX_SOCKET") or os.environ.get("TRAX_IN")):
        try:
            tap = _StdinTap()
        except OSError:                 # no stdin at all: the library reports it
            tap = None
    tracker = JaxstapleTraxTracker(config)
    try:
        server = Server([Region.RECTANGLE, Region.POLYGON], [Image.PATH, Image.MEMORY],
                        tracker_name=f"jaxstaple-{args.tracker}", tracker_family="jaxstaple", log=log)
    except OSError as exc:
        print(f"jaxstaple-trax: error: cannot write the TraX log {log}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        print(f"jaxstaple-trax: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    try:
        while True:
            try:
                request = server.wait()
            except TraxException as exc:
                said = _one_line(exc)
                said = "" if said.endswith(": Unknown") else f" ({said})"     # the library's words add nothing
                if tap is not None:
                    raise ValueError(f"{tap.what_was_read()}{said}") from None
                if not _fd_open(0) and not os.environ.get("TRAX_SOCKET"):
                    raise ValueError(f"the TraX protocol expected a message (@@TRAX:initialize, frame or quit) "
                                     f"but stdin is closed (no TraX client on it){said}") from None
                raise ValueError(f"the TraX protocol expected a message (@@TRAX:initialize, frame or quit) "
                                 f"but none came{said}") from None
            if tap is not None:
                tap.message_done()
            if request.type == TraxStatus.QUIT:
                break
            rgb = _frame(request.image, args.accept_damaged_frames)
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
        print(f"jaxstaple-trax: error: {_one_line(exc)}", file=sys.stderr)
        try:
            server.quit(reason=_one_line(exc))
        except Exception:
            pass
        return 1
    try:
        server.quit()
    except Exception:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
