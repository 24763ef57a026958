"""What C libraries print on fd 2 while a frame or a video is decoded, captured and turned into words.

OpenCV, libjpeg, libpng, libtiff and ffmpeg write their complaints straight to file descriptor 2
("Corrupt JPEG data: 545 extraneous bytes before marker 0xd9", "libpng error: Read Error",
"[ERROR:0@0.3] global loadsave.cpp:621 imread_ ...", "[mov,mp4,m4a @ 0x55d1] moov atom not found"),
below Python's sys.stderr, so they broke the CLI's one-line rule and a corrupt frame was tracked with
nothing but libjpeg's line to show for it. `capture()` points fd 2 at a temporary file around the
decode and hands back what was written:

    with quiet.capture() as said:
        frame = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    said.lines        # the decoder's lines (see `decoder_lines`), already taken off stderr
    said.summary()    # them in one line, for an error message or a damage reason
    said.corrupt()    # the lines that say the image data is corrupt (libjpeg's corrupt-data warnings)

Threads: fd 2 belongs to the whole process. Decodes on a thread pool (io/frames.FrameReader) share one
redirection (`capture(shared=True)`, through `call`): they run in parallel, each reading the part of
the file written during its own decode. A line in that part may be a neighbour's, so `call` then
decodes once more under an exclusive capture (no other capture runs meanwhile: the lines are its
own). Decoders print only for broken files, so the common case costs one decode and no waiting, and
no frame is ever blamed for another's message. Video opening and reads (not repeatable) take the
exclusive capture directly. Whatever else reached fd 2 meanwhile (a Python thread's progress line, a
JAX log line) is not a decoder's line and is written back to the real stderr, line by line as the
captures end, so nothing is lost. A capture inside a capture (same thread) sees its own part only.
When fd 2 cannot be duplicated (closed), the code runs without a capture.
"""
from __future__ import annotations

import atexit
import contextlib
import os
import re
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import IO, TypeVar

__all__ = ["Captured", "capture", "call", "decoder_lines", "corrupt_lines", "summarise"]

_COND = threading.Condition(threading.Lock())


class _Redirection:
    """The redirection, shared by the captures running now (read and written under _COND)."""

    def __init__(self) -> None:
        self.file: IO[bytes] | None = None   # the temporary file fd 2 points at (kept for the next capture)
        self.saved: int | None = None        # the real fd 2 while redirected, else None
        self.shared = 0                      # shared captures running
        self.exclusive = False               # whether an exclusive capture runs
        self.waiting = 0                     # exclusive captures waiting
        self.emitted = 0                     # bytes of the file that went back to the real stderr already

    def file_fd(self) -> int:
        assert self.file is not None, "no capture file yet"
        return self.file.fileno()

    def saved_fd(self) -> int:
        assert self.saved is not None, "fd 2 is not redirected"
        return self.saved


_state = _Redirection()
_T = TypeVar("_T")
_local = threading.local()       # depth of this thread's capture (a capture inside a capture)

# a line is a decoder's when it looks like one of these libraries' messages
_DECODER = re.compile(
    r"^\[\s*(?:WARN|ERROR|INFO|DEBUG|FATAL)\s*:"          # OpenCV's logger: [ WARN:0@0.1] / [ERROR:0@0.3]
    r"|^\[[^\]@]+ @ (?:0x)?[0-9a-fA-F]+\]"                 # ffmpeg: [mov,mp4,m4a,3gp,3g2,mj2 @ 0x55d1...]
    r"|^libpng |^libtiff|TIFF|^OpenCV\(|^terminate called|^Error:"
    r"|JPEG|jpeg|JFIF|Huffman|Premature end|Corrupt|Bogus|marker|progression sequence"
    r"|scanlines|thumbnail image|Adobe|arithmetic code|SOS parameters")
# libjpeg's warnings that mean the image data itself is corrupt (jerror.h's JWRN_* on data): the
# picture decodes, partly grey or shifted, as a cut file does; JFIF/Adobe/thumbnail notes are not damage
_CORRUPT = re.compile(r"Corrupt JPEG data|Premature end of JPEG file|Invalid SOS parameters|"
                      r"Inconsistent progression sequence|Application transferred too many scanlines")
# the noise of OpenCV's logger lines: "[ERROR:0@0.354] global loadsave.cpp:621 imread_ " and
# "OpenCV(5.1.0) /io/opencv/modules/imgcodecs/src/bitstrm.cpp:77: error: (-2:Unspecified error) "
_CV_PREFIX = re.compile(r"^\[\s*\w+\s*:[^\]]*\]\s*(?:global\s+)?(?:\S+\.(?:cpp|hpp|h):\d+\s+\S+\s+)?")
_CV_WHERE = re.compile(r"OpenCV\([^)]*\)\s+\S+:\d+:\s+error:\s+\(-?\d+:[^)]*\)\s*")
_FFMPEG_ADDRESS = re.compile(r" @ (?:0x)?[0-9a-fA-F]+\]")


def decoder_lines(text: str) -> tuple[list[str], str]:
    """(the lines of `text` that are a decoder's messages, the rest as written) of what reached fd 2."""
    lines, rest = [], []
    for line in text.splitlines(keepends=True):
        stripped = line.strip()
        if not stripped:
            continue
        if _DECODER.search(stripped):
            lines.append(stripped)
        else:
            rest.append(line)
    return lines, "".join(rest)


def corrupt_lines(lines: Iterable[str]) -> list[str]:
    """The lines that say the image data is corrupt (a frame that decodes from them is damaged)."""
    return [line for line in lines if _CORRUPT.search(line)]


def _tidy(line: str) -> str:
    line = _CV_WHERE.sub("", _CV_PREFIX.sub("", line))
    return _FFMPEG_ADDRESS.sub("]", line).strip()


def summarise(lines: Iterable[str], limit: int = 300) -> str:
    """The lines in one line: OpenCV's file:line prefixes and ffmpeg's addresses dropped, repeats
    dropped, joined with '; ', cut at `limit` characters."""
    seen, out = set(), []
    for line in lines:
        tidy = " ".join(_tidy(line).split())
        if tidy and tidy not in seen:
            seen.add(tidy)
            out.append(tidy)
    text = "; ".join(out)
    return text if len(text) <= limit else text[:limit - 3].rstrip() + "..."


class Captured:
    """What a capture took off fd 2: `.lines` (the decoder's), `.other` (written back to stderr)."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.other = ""

    def __bool__(self) -> bool:
        return bool(self.lines)

    def summary(self, limit: int = 300) -> str:
        return summarise(self.lines, limit)

    def corrupt(self) -> list[str]:
        return corrupt_lines(self.lines)


def _flush_python_stderr() -> None:
    for stream in (sys.stderr, sys.__stderr__):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError, AttributeError):
            pass


def _redirect() -> bool:
    """Point fd 2 at the temporary file (under _COND, no capture running); False when there is no fd 2."""
    try:
        saved = os.dup(2)
    except OSError:                     # no fd 2 at all: nothing can be printed, nothing to capture
        return False
    try:
        if _state.file is None:
            _state.file = tempfile.TemporaryFile(prefix="jaxstaple-fd2-")
            atexit.register(_state.file.close)      # kept for every later capture; closed with the process
        fd = _state.file_fd()
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        _flush_python_stderr()          # Python's own pending text goes out before the switch
        os.dup2(fd, 2)
    except OSError:
        os.close(saved)
        return False
    _state.saved, _state.emitted = saved, 0
    return True


def _emit_others(final: bool) -> None:
    """Write the lines that reached the file since the last call and are no decoder's back to the real
    stderr (whole lines only, unless final); decoder lines belong to the captures whose window they fell in."""
    fd = _state.file_fd()
    end = os.lseek(fd, 0, os.SEEK_CUR)
    data = os.pread(fd, end - _state.emitted, _state.emitted) if end > _state.emitted else b""
    if not final:
        data = data[:data.rfind(b"\n") + 1]
    _state.emitted += len(data)
    _lines, other = decoder_lines(data.decode("utf-8", "replace"))
    if other:
        try:
            os.write(_state.saved_fd(), other.encode("utf-8", "replace"))
        except OSError:
            pass


def _restore() -> None:
    """fd 2 back to the real stderr (under _COND, the last capture ended)."""
    _flush_python_stderr()
    _emit_others(final=True)
    os.dup2(_state.saved_fd(), 2)
    os.close(_state.saved_fd())
    _state.saved = None
    fd = _state.file_fd()
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)


@contextlib.contextmanager
def capture(shared: bool = False) -> Iterator[Captured]:
    """Point fd 2 at a temporary file for the block and yield a `Captured` holding, after the block, the
    decoder lines written meanwhile; other lines go back to the real stderr.

    Exclusive (the default): no other capture runs meanwhile, so the lines are the block's own. Shared:
    other shared captures may run at the same time (decodes on a thread pool stay parallel), so the
    lines may be a neighbour's: use `call`, which decodes once more, alone, when a line shows up."""
    said = Captured()
    if getattr(_local, "depth", 0):     # inside this thread's own capture: its range of the file only
        fd = _state.file_fd()
        start = os.lseek(fd, 0, os.SEEK_CUR)
        _local.depth += 1
        try:
            yield said
        finally:
            _local.depth -= 1
            end = os.lseek(fd, 0, os.SEEK_CUR)
            raw = os.pread(fd, end - start, start) if end > start else b""
            said.lines, said.other = decoder_lines(raw.decode("utf-8", "replace"))
        return
    with _COND:
        if shared:
            while _state.exclusive or _state.waiting:
                _COND.wait()
        else:
            _state.waiting += 1
            while _state.exclusive or _state.shared:
                _COND.wait()
            _state.waiting -= 1
        if _state.saved is None and not _redirect():
            _COND.notify_all()
            redirected = False
        else:
            redirected = True
            if shared:
                _state.shared += 1
            else:
                _state.exclusive = True
            fd = _state.file_fd()
            start = os.lseek(fd, 0, os.SEEK_CUR)    # fd 2 shares this offset (one open file description)
    if not redirected:
        yield said
        return
    _local.depth = 1
    try:
        yield said
    finally:
        _local.depth = 0
        with _COND:
            end = os.lseek(fd, 0, os.SEEK_CUR)
            raw = os.pread(fd, end - start, start) if end > start else b""
            if shared:
                _state.shared -= 1
            else:
                _state.exclusive = False
            if _state.shared == 0 and not _state.exclusive:
                _restore()
            else:
                _emit_others(final=False)
            _COND.notify_all()
        said.lines, _other = decoder_lines(raw.decode("utf-8", "replace"))


def call(fn: Callable[..., _T], *args: object, **kwargs: object) -> tuple[_T, Captured]:
    """(fn(*args, **kwargs), Captured): run under a shared capture, and when a decoder line showed up in
    its window (its own, or a neighbour's decoding at the same time) once more under an exclusive one,
    whose lines are its own. `fn` must be a pure decode (it may run twice). The common case, nothing
    printed, costs one run and keeps decodes in parallel."""
    with capture(shared=True) as said:
        result = fn(*args, **kwargs)
    if said:
        with capture() as said:
            result = fn(*args, **kwargs)
    return result, said
