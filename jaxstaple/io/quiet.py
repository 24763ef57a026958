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

Threads: fd 2 belongs to the whole process, so a capture holds a process-wide lock (`_LOCK`) from
the redirection to its restoration: two decodes never share a capture, and no frame is blamed for
another's message. Only decodes that may print take it (cv2 and video reads; the simplejpeg fast
path of io/frames.py prints nothing and stays parallel). Whatever else reached fd 2 meanwhile (a
Python thread's progress line, a JAX log line) is not a decoder's line and is written back to the
real stderr when the capture ends, so nothing is lost. A capture inside a capture (same thread) sees
its own part only. When fd 2 cannot be duplicated (closed), the code runs without a capture.
"""
from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import threading

__all__ = ["Captured", "capture", "decoder_lines", "corrupt_lines", "summarise"]

_LOCK = threading.RLock()
_state = {"file": None, "saved": None, "depth": 0}     # the redirection, shared by nested captures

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


def corrupt_lines(lines) -> list[str]:
    """The lines that say the image data is corrupt (a frame that decodes from them is damaged)."""
    return [line for line in lines if _CORRUPT.search(line)]


def _tidy(line: str) -> str:
    line = _CV_WHERE.sub("", _CV_PREFIX.sub("", line))
    return _FFMPEG_ADDRESS.sub("]", line).strip()


def summarise(lines, limit: int = 300) -> str:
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

    def __init__(self):
        self.lines: list[str] = []
        self.other = ""

    def __bool__(self):
        return bool(self.lines)

    def summary(self, limit: int = 300) -> str:
        return summarise(self.lines, limit)

    def corrupt(self) -> list[str]:
        return corrupt_lines(self.lines)


def _flush_python_stderr():
    for stream in (sys.stderr, sys.__stderr__):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError, AttributeError):
            pass


@contextlib.contextmanager
def capture():
    """Point fd 2 at a temporary file for the block (under the process-wide lock) and yield a
    `Captured` holding, after the block, the decoder lines that were written; other lines go back to
    the real stderr."""
    said = Captured()
    with _LOCK:
        outer = _state["depth"] == 0
        if outer:
            try:
                saved = os.dup(2)
            except OSError:             # no fd 2 at all: nothing can be printed, nothing to capture
                yield said
                return
            try:
                if _state["file"] is None:
                    _state["file"] = tempfile.TemporaryFile(prefix="jaxstaple-fd2-")
                fd = _state["file"].fileno()
                os.ftruncate(fd, 0)
                os.lseek(fd, 0, os.SEEK_SET)
                _flush_python_stderr()      # Python's own pending text goes out before the switch
                os.dup2(fd, 2)
            except OSError:
                os.close(saved)
                yield said
                return
            _state["saved"] = saved
        fd = _state["file"].fileno()
        start = os.lseek(fd, 0, os.SEEK_CUR)    # fd 2 shares this offset (one open file description)
        _state["depth"] += 1
        try:
            yield said
        finally:
            _state["depth"] -= 1
            end = os.lseek(fd, 0, os.SEEK_CUR)
            raw = os.pread(fd, end - start, start) if end > start else b""
            if outer:
                _flush_python_stderr()
                os.dup2(_state["saved"], 2)
                os.close(_state["saved"])
                _state["saved"] = None
            said.lines, said.other = decoder_lines(raw.decode("utf-8", "replace"))
            if said.other and outer:
                try:
                    os.write(2, said.other.encode("utf-8", "replace"))
                except OSError:
                    pass
