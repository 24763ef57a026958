"""Reading frames, for `track` and `eval` alike: one decoder, one completeness check, one read-ahead.

- `decode_frame(path)`: uint8[H, W, 3] RGB (or BGR) from an image file, refusing a file that does
  not decode completely (a JPEG cut short decodes as a half-grey picture without any error from
  cv2; see `is_complete_image`) unless `accept_damaged=True`, which returns it with damaged=True.
- `FrameReader`: a sequence's frames decoded ahead on a thread pool (bounded memory).
- `open_source(text)`: a video file, a folder of images or a glob, as a `FrameSource` (the CLI's
  `track`), with `FrameSource.check()` to find unreadable frame files before anything is written.
  A folder is listed as the dataset loaders list one (`io.listing.list_frames`: the same image
  extensions, natural order, hidden files left out); a path that exists is never read as a glob;
  a video that ends before the frame count its container announces is an error (a truncated file).
- `first_frame_sizes`: every sequence's first frame size, refusing frames below the library's minimum
  (`validation.MIN_FRAME_SIDE`) before `eval` or `sweep` tracks anything.
Every error is a `FrameError` (a `UserError`) naming the file.
"""
from __future__ import annotations

import collections
import concurrent.futures
import math
import os
import pathlib
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Literal, Protocol, overload

import cv2
import numpy as np

from . import quiet
from .errors import UserError
from .listing import IMAGE_SUFFIXES, list_glob_frames, list_sequence_frames
from .live import why_not_a_stream
from .validation import frame_size_problem

__all__ = ["FrameError", "FrameSource", "open_source", "IMAGE_EXTENSIONS", "is_complete_image",
           "decode_frame", "decode_frame_checked", "FrameReader", "read_ahead_depth", "first_frame_sizes", "canvas_for"]

IMAGE_EXTENSIONS = IMAGE_SUFFIXES    # one list for track, eval and the dataset loaders


class FrameError(UserError):
    """A frame that cannot be used (missing, unreadable, damaged, or of the wrong size), named by path."""


# ----------------------------------------------------------------------------- one frame

_JPEG_SOI, _JPEG_EOI, _JPEG_SOS = b"\xff\xd8", b"\xff\xd9", b"\xff\xda"
_PNG_MAGIC, _PNG_IEND = b"\x89PNG\r\n\x1a\n", b"IEND"


def is_complete_image(data: bytes, layout: tuple[str, bool] | None = None) -> bool:
    """Whether an encoded JPEG or PNG is whole: a JPEG whose marker segments lead, scan after scan, to
    its end-of-image marker (`_jpeg_layout`; bytes after that marker, as cameras and editors append
    them, are not part of the image and decode as cv2 decodes them: ignored), or, as before, one with
    an end-of-image marker after its last start-of-scan marker (inside scan data 0xFF is always followed
    by 0x00 or a restart code, so both markers are unambiguous; an EXIF thumbnail's markers come before
    the main image's scans); a PNG has its IEND chunk. Other formats are trusted to cv2, which refuses
    them when they are cut short. `layout`: `_jpeg_layout(data)` when the caller has it already."""
    if data[:2] == _JPEG_SOI:
        if (layout or _jpeg_layout(data))[0] == "complete":
            return True
        last_scan = data.rfind(_JPEG_SOS)
        return last_scan >= 0 and data.find(_JPEG_EOI, last_scan + 2) >= 0
    if data[:8] == _PNG_MAGIC:
        return data.rfind(_PNG_IEND) >= 8
    return True


_JPEG_STANDALONE = frozenset(range(0xD0, 0xD8)) | {0x01}      # RSTn and TEM: markers without a length
_JPEG_NEXT_MARKER = re.compile(rb"\xff[^\x00\xd0-\xd7\xff]")   # the end of a scan's entropy-coded data


def _jpeg_layout(data: bytes) -> tuple[str, bool]:
    """(how the JPEG's marker segments end, whether an Exif block is among them).

    Walks the segments from SOI by their lengths (fill bytes allowed), each scan's entropy-coded data up
    to the next marker, until EOI: 'complete' (EOI after at least one scan), 'cut' (the data ends
    first) or 'unparsed' (bytes where a marker must be). The Exif flag is set by any APP1 segment
    holding Exif, wherever it is: cv2 applies its orientation, however far into the file it is."""
    n, pos, scans, exif = len(data), 2, 0, False
    while pos < n:
        if data[pos] != 0xFF:
            return "unparsed", exif
        while pos < n and data[pos] == 0xFF:
            pos += 1
        if pos >= n:
            return "cut", exif
        marker = data[pos]
        pos += 1
        if marker == 0xD9:
            return ("complete" if scans else "unparsed"), exif
        if marker in _JPEG_STANDALONE:
            continue
        if marker in (0x00, 0xD8):
            return "unparsed", exif
        if pos + 2 > n:
            return "cut", exif
        length = int.from_bytes(data[pos:pos + 2], "big")
        if length < 2:
            return "unparsed", exif
        if pos + length > n:
            return "cut", exif
        if marker == 0xE1 and data[pos + 2:pos + 6] == b"Exif":
            exif = True
        pos += length
        if marker == 0xDA:
            scans += 1
            end = _JPEG_NEXT_MARKER.search(data, pos)
            if end is None:
                return "cut", exif
            pos = end.start()
    return "cut", exif


def _simplejpeg() -> Any:
    """The simplejpeg module when it is installed and not switched off (JAXSTAPLE_JPEG_DECODER=cv2), else None.
    Same libjpeg-turbo settings as cv2 (accurate DCT, fancy upsampling): identical pixels, faster
    (experiments/bench_decode.py; figures in docs/batch.md)."""
    if os.environ.get("JAXSTAPLE_JPEG_DECODER", "auto").lower() == "cv2":
        return None
    try:
        import simplejpeg
    except ImportError:
        return None
    return simplejpeg


def _decode_jpeg_fast(data: bytes, rgb: bool, layout: tuple[str, bool] | None = None) -> np.ndarray | None:
    """simplejpeg's decoding of a whole JPEG, or None where it might not equal cv2's: not installed,
    an Exif block anywhere among the marker segments or "Exif" in the first 64 KiB (cv2 applies the
    orientation, simplejpeg does not), segments that do not parse (orientation cannot be ruled out), a
    CMYK or unusual colour space, or any error or libjpeg warning (strict: cv2 then decodes, and its
    corrupt-data warnings make the frame damaged)."""
    sj = _simplejpeg()
    if sj is None or b"Exif" in data[:65536]:
        return None
    ending, exif = layout or _jpeg_layout(data)
    if exif or ending != "complete":
        return None
    try:
        if sj.decode_jpeg_header(data)[2] not in ("YCbCr", "Gray"):
            return None
        return sj.decode_jpeg(data, colorspace="RGB" if rgb else "BGR", strict=True)
    except (ValueError, RuntimeError, OSError):
        return None


def _cv2_decode(path: str, data: bytes, damaged: bool) -> np.ndarray | None:
    # imdecode refuses a cut JPEG that imread decodes (grey below the cut): accepted damage goes to imread
    return (cv2.imread(path, cv2.IMREAD_COLOR) if damaged
            else cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))


@overload
def decode_frame(path: str | os.PathLike[str], *, rgb: bool = ..., expected_hw: Sequence[int] | None = ...,
                 accept_damaged: bool = ..., with_reason: Literal[False] = ...) -> tuple[np.ndarray, bool]: ...


@overload
def decode_frame(path: str | os.PathLike[str], *, rgb: bool = ..., expected_hw: Sequence[int] | None = ...,
                 accept_damaged: bool = ..., with_reason: Literal[True]) -> tuple[np.ndarray, str | None]: ...


def decode_frame(path: str | os.PathLike[str], *, rgb: bool = True, expected_hw: Sequence[int] | None = None,
                 accept_damaged: bool = False, with_reason: bool = False) -> tuple[np.ndarray, bool | str | None]:
    """Decode one image file: (uint8[H, W, 3] in RGB (BGR with rgb=False), damaged: bool), or with
    with_reason=True (frame, why it is damaged or None). See `decode_frame_checked`."""
    frame, reason = decode_frame_checked(path, rgb=rgb, expected_hw=expected_hw, accept_damaged=accept_damaged)
    return (frame, reason) if with_reason else (frame, reason is not None)


_ACCEPT_HINT = "pass --accept-damaged-frames to track such frames anyway"


def decode_frame_checked(path: str | os.PathLike[str], *, rgb: bool = True, expected_hw: Sequence[int] | None = None,
                         accept_damaged: bool = False) -> tuple[np.ndarray, str | None]:
    """Decode one image file: (uint8[H, W, 3] in RGB (BGR with rgb=False), why it is damaged or None).

    Pixels are cv2.imread's: `cv2.imdecode` of the file's bytes (the same decoder), or for a plain JPEG
    simplejpeg's when it is installed (identical pixels, faster; `_decode_jpeg_fast`). What the C
    libraries print while cv2 decodes is captured (`io.quiet`), never let through to stderr: it becomes
    part of the error, or the damage reason. A frame is damaged when the file ends before the image
    does (`is_complete_image`) or when libjpeg reports corrupt data while decoding it. Raises FrameError
    naming the file when it is missing, unreadable, not an image, damaged (unless accept_damaged, which
    returns the picture cv2 makes of it with the reason) or not `expected_hw` (h, w) in size."""
    path = os.fspath(path)
    try:
        data = pathlib.Path(path).read_bytes()
    except FileNotFoundError:
        raise FrameError(f"cannot read frame {path}: no such file") from None
    except OSError as exc:
        raise FrameError(f"cannot read frame {path}: {exc.strerror or exc}") from None
    if not data:
        raise FrameError(f"cannot read frame {path}: the file is empty")
    reason: str | None = None
    layout = _jpeg_layout(data) if data[:2] == _JPEG_SOI else None
    if not is_complete_image(data, layout):
        reason = f"the file ends before the image does ({len(data)} bytes)"
        if not accept_damaged:
            raise FrameError(f"frame {path} is damaged: the file ends before the image does ({len(data)} "
                             f"bytes; {_ACCEPT_HINT})")
    frame = None if reason or layout is None else _decode_jpeg_fast(data, rgb, layout)
    converted = frame is not None and rgb
    if frame is None:
        # what the C libraries print is captured (parallel decodes share the capture; quiet.call decodes
        # once more, alone, when a line shows up, so a line is never blamed on the wrong frame)
        frame, said = quiet.call(_cv2_decode, path, data, reason is not None)
        if frame is None:
            said_text = f" ({said.summary()})" if said else ""
            raise FrameError(f"cannot read frame {path}: not an image cv2 can decode{said_text}")
        corrupt = said.corrupt()
        if corrupt and reason is None:
            reason = f"the decoder reports corrupt data ({quiet.summarise(corrupt)})"
            if not accept_damaged:
                raise FrameError(f"frame {path} is damaged: {reason}; {_ACCEPT_HINT}")
        elif reason is not None and said:
            reason += f" ({said.summary()})"
    if expected_hw is not None and frame.shape[:2] != tuple(expected_hw):
        raise FrameError(f"frame {path} is {frame.shape[1]}x{frame.shape[0]} but the sequence's first "
                         f"frame is {expected_hw[1]}x{expected_hw[0]} (WxH)")
    if rgb and not converted:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    return frame, reason


class _HasFrames(Protocol):
    """What `first_frame_sizes` reads of a sequence (a dataset Sequence has both)."""

    @property
    def name(self) -> str: ...

    @property
    def frame_paths(self) -> Sequence[str]: ...


def first_frame_sizes(pool: concurrent.futures.Executor,
                      sequences: Iterable[_HasFrames]) -> tuple[dict[str, tuple[int, int]], dict[str, str]]:
    """(h, w) of every sequence's first frame, decoded on `pool`: ({name: hw}, {name: message}); a
    frame below the library's minimum size is an error too. `sequences` are objects with .name and
    .frame_paths (dataset Sequences)."""
    futures = {s.name: (s.frame_paths[0], pool.submit(decode_frame, s.frame_paths[0], rgb=False, accept_damaged=True))
               for s in sequences}
    sizes: dict[str, tuple[int, int]] = {}
    errors: dict[str, str] = {}
    for name, (path, future) in futures.items():
        try:
            h, w = (int(v) for v in future.result()[0].shape[:2])
            hw = (h, w)
        except Exception as exc:
            errors[name] = " ".join(str(exc).split())
            continue
        problem = frame_size_problem(*hw)
        if problem:     # the library refuses it at init: say so before anything is tracked
            errors[name] = f"frame {path} {problem}"
        else:
            sizes[name] = hw
    return sizes, errors


def canvas_for(sizes: dict[str, tuple[int, int]]) -> tuple[int, int]:
    """The (h, w) canvas every frame of `sizes` ({name: (h, w)}, from `first_frame_sizes`) fits in: one
    padded frame shape for a whole run, so every sequence shares the run's compiled programs."""
    return max(h for h, _ in sizes.values()), max(w for _, w in sizes.values())


# ----------------------------------------------------------------------------- a sequence of frames

def read_ahead_depth(batch_size: int) -> int:
    """Frames decoded ahead per lane: 2..8, about 64 decoded frames in flight over all lanes (bounded memory)."""
    return max(2, min(8, 64 // max(int(batch_size), 1)))


class FrameReader:
    """Iterator over a sequence's frames decoded ahead on a thread pool: at most `depth` frames are
    submitted ahead of the one being read. Yields uint8[h, w, 3] (RGB, or BGR with rgb=False); raises
    FrameError naming the file for an unreadable or damaged frame, or one whose size differs from
    `frame_hw`. With accept_damaged, damaged frames are yielded and counted in `.damaged`."""

    def __init__(self, pool: concurrent.futures.Executor, paths: Iterable[str | os.PathLike[str]],
                 frame_hw: Sequence[int] | None = None, *, rgb: bool = True, depth: int = 4,
                 accept_damaged: bool = False):
        self._pool, self._paths, self._hw, self._rgb = pool, list(paths), frame_hw, rgb
        self._accept_damaged = bool(accept_damaged)
        self._depth = max(1, int(depth))
        self._next_submit = 0
        self._pending: collections.deque[tuple[str | os.PathLike[str], concurrent.futures.Future]] = collections.deque()
        self.damaged = 0
        self.damage_reasons: list[tuple[str, str]] = []     # (path, why) of each damaged frame yielded
        self._fill()

    def _fill(self) -> None:
        while len(self._pending) < self._depth and self._next_submit < len(self._paths):
            path = self._paths[self._next_submit]
            # looked up at call time, so a test can slow decoding down by replacing frames.decode_frame
            self._pending.append((path, self._pool.submit(_decode_for_reader, path, self._rgb, self._hw,
                                                          self._accept_damaged)))
            self._next_submit += 1

    def __iter__(self) -> FrameReader:
        return self

    def __next__(self) -> np.ndarray:
        if not self._pending:
            raise StopIteration
        path, future = self._pending.popleft()
        self._fill()
        frame, reason = future.result()
        if reason is not None:
            self.damaged += 1
            self.damage_reasons.append((str(path), reason))
        return frame

    def close(self) -> None:
        """Cancel the frames not yet decoded (called when the sequence ends or fails)."""
        for _path, future in self._pending:
            future.cancel()
        self._pending.clear()
        self._next_submit = len(self._paths)


def _decode_for_reader(path: str | os.PathLike[str], rgb: bool, expected_hw: Sequence[int] | None,
                       accept_damaged: bool) -> tuple[np.ndarray, str | None]:
    return decode_frame(path, rgb=rgb, expected_hw=expected_hw, accept_damaged=accept_damaged, with_reason=True)


# ----------------------------------------------------------------------------- `track`'s sources

class FrameSource:
    """Iterable of RGB uint8[H, W, 3] frames with a known (or estimated) length.

    `damaged` counts the damaged frames read so far (only with accept_damaged). `check()` finds the
    frame files that cannot be read before any tracking starts (a video is checked when opened)."""

    def __init__(self, description: str, length: int | None, reader: Callable[[FrameSource], Iterator[np.ndarray]],
                 paths: list[str] | None = None, accept_damaged: bool = False,
                 on_close: Callable[[], None] | None = None, fps: float | None = None):
        self.description, self.length, self._reader = description, length, reader
        self.fps = fps              # the rate a video announces (None: images, or a video without one)
        self._on_close = on_close
        self.paths = paths
        self.accept_damaged = accept_damaged
        self.damaged = 0
        self.damage_reasons: list[tuple[str, str]] = []     # (frame file or 'video frame i', why)
        self.position_ms: float | None = None    # a video's position (CAP_PROP_POS_MSEC) at the frame read last

    def __iter__(self) -> Iterator[np.ndarray]:
        return self._reader(self)

    def __len__(self) -> int:
        return self.length or 0

    def close(self) -> None:
        """Release what the source holds open (a video's capture) when it is not read to its end."""
        if self._on_close is not None:
            self._on_close()

    def check(self) -> None:
        """Raise FrameError naming the first frame file that is missing, empty or unreadable (cheap:
        permissions and sizes only; damaged contents are found when the frame is decoded)."""
        for p in self.paths or ():
            try:
                size = os.stat(p).st_size
            except OSError as exc:
                raise FrameError(f"cannot read frame {p}: {exc.strerror or exc}") from None
            if not os.access(p, os.R_OK):
                raise FrameError(f"cannot read frame {p}: permission denied")
            if size == 0:
                raise FrameError(f"cannot read frame {p}: the file is empty")


def _image_source(paths: list[str], description: str, accept_damaged: bool) -> FrameSource:
    def reader(source: FrameSource) -> Iterator[np.ndarray]:
        for p in paths:
            frame, reason = decode_frame(p, accept_damaged=accept_damaged, with_reason=True)
            if reason is not None:
                source.damaged += 1
                source.damage_reasons.append((str(p), reason))
            yield frame
    return FrameSource(description, len(paths), reader, paths=paths, accept_damaged=accept_damaged)


def _folder_images(folder: pathlib.Path) -> list[str]:
    """The frames of a folder as one sequence (`io.listing.list_sequence_frames`: listed as the dataset
    loaders list one, and no frame missing or twice; a DatasetError names the folder and the frame)."""
    return [str(p) for p in list_sequence_frames(folder)]


def _glob_images(pattern: str) -> list[str]:
    """Image files matching a glob as one sequence (`io.listing.list_glob_frames`: natural order of the
    whole path, the folders' numbering check, one frame number in two folders refused)."""
    return [str(p) for p in list_glob_frames(pattern)]


def open_source(source: str, *, accept_damaged: bool = False) -> FrameSource:
    """Open SOURCE: a folder of images (in natural order), a glob pattern, or a video file. A path
    that exists is taken as it is, even with '[', '*' or '?' in its name. Raises FrameError (or a
    DatasetError for an unreadable folder) naming the problem (missing path, empty folder, unreadable
    video); iterating a video that ends before its container's frame count raises FrameError unless
    accept_damaged (the cut is then counted as one damaged frame)."""
    path = pathlib.Path(source)
    if not path.exists() and any(ch in source for ch in "*?["):
        paths = _glob_images(source)
        if not paths:
            raise FrameError(f"no images match {source!r}")
        return _image_source(paths, f"{len(paths)} images matching {source}", accept_damaged)
    if not path.exists():
        shown = source if source == source.strip() else repr(source)     # ' 0' must not read as 0
        raise FrameError(f"{shown}: no such file or folder{why_not_a_stream(source)}")
    if source.endswith(("/", os.sep)) and not path.is_dir():
        raise FrameError(f"{source}: names a folder (its trailing slash), but {path} is not a folder")
    if not path.is_dir() and not path.is_file():
        # a FIFO nobody writes would block open() for ever (deaf to Ctrl-C and to --stall-timeout)
        raise FrameError(f"{source} is not a regular file (a FIFO, device or socket): give a video file, a folder "
                         f"or a glob; a live source is named by a camera index, a stream URL or a GStreamer pipeline")
    if path.is_dir():
        paths = _folder_images(path)
        if not paths and (path / "img").is_dir():
            paths = _folder_images(path / "img")
        if not paths:
            raise FrameError(f"{source}: folder holds no images ({', '.join(IMAGE_EXTENSIONS)})")
        return _image_source(paths, f"{len(paths)} images in {source}", accept_damaged)
    return _video_source(source, accept_damaged)


def _open_video(source: str) -> tuple[Any, np.ndarray, list[str], int | None]:
    """(the opened capture, its first frame (BGR), what the decoder said while reading it, the frame count the
    container announces or None): the video opened once, so the frames `track` reads are those of one
    decoding (a live file, or a pipe, would lose what was read in between). FrameError when it cannot be
    read (what ffmpeg / OpenCV said goes into the message)."""
    with quiet.capture() as said_open:      # ffmpeg / OpenCV say why a file is not a video: into the error
        cap = cv2.VideoCapture(source)
        opened = cap.isOpened()
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if opened else 0
    with quiet.capture() as said_first:
        ok, first = cap.read() if opened else (False, None)
    if not ok or first is None:
        cap.release()
        said = said_open.lines + said_first.lines
        if opened and count == 0 and not said:
            raise FrameError(f"{source}: the video holds no frames (its container announces 0)")
        said_text = f" ({quiet.summarise(said)})" if said else ""
        raise FrameError(f"{source}: cannot read video (not a video file, or no codec for it){said_text}")
    return cap, first, said_first.lines, (count if count > 0 else None)


def _video_source(source: str, accept_damaged: bool) -> FrameSource:
    """A video file as a FrameSource (RGB frames): a frame the decoder reports broken, or an end before
    the announced count, is a FrameError, or with accept_damaged one damaged frame each. Opened once, here
    (the first frame read to check it is a video); iterating again opens it again."""
    path = str(pathlib.Path(source))
    opened: list[tuple[Any, np.ndarray, list[str]]] = []
    cap0, first0, said0, count = _open_video(path)
    opened.append((cap0, first0, said0))
    fps = float(cap0.get(cv2.CAP_PROP_FPS))

    def reader(frame_source: FrameSource) -> Iterator[np.ndarray]:
        cap, first, said_first = opened.pop() if opened else _open_video(path)[:3]
        read, said_before = 0, []
        pending: tuple[bool, Any, list[str]] | None = (True, first, said_first)
        try:
            while True:
                if pending is not None:
                    ok, frame, lines = pending
                    pending = None
                else:
                    with quiet.capture() as said:
                        ok, frame = cap.read()
                    lines = said.lines
                if not ok:
                    said_before += lines
                    break
                read += 1
                broken = _video_damage(lines)
                if broken:
                    where = f"frame {read - 1} (0-based) of video {source}"
                    if not accept_damaged:
                        raise FrameError(f"{where} is damaged: the decoder reports "
                                         f"{quiet.summarise(broken)}; {_ACCEPT_HINT}")
                    frame_source.damaged += 1
                    frame_source.damage_reasons.append((where, f"the decoder reports {quiet.summarise(broken)}"))
                ms = cap.get(cv2.CAP_PROP_POS_MSEC)     # what a file:// URL's frames carry (track's source_ms)
                frame_source.position_ms = float(ms) if ms is not None and math.isfinite(ms) and ms >= 0 else None
                yield np.ascontiguousarray(frame[..., ::-1])
        finally:
            cap.release()
        if count is not None and read < count:
            said_text = f"; the decoder said: {quiet.summarise(said_before)}" if said_before else ""
            if not accept_damaged:
                raise FrameError(f"video {source} ends after {read} of the {count} frames its container announces "
                                 f"(a truncated or damaged file{said_text}; pass --accept-damaged-frames to keep "
                                 f"the boxes of the frames read)")
            frame_source.damaged += 1
            frame_source.damage_reasons.append(
                (f"video {source}", f"ends after {read} of the {count} frames its container announces{said_text}"))

    def close() -> None:
        while opened:
            opened.pop()[0].release()
    return FrameSource(f"video {os.path.basename(source)}", count, reader, accept_damaged=accept_damaged,
                       on_close=close, fps=fps if 0 < fps < 1000 else None)


_FFMPEG_DAMAGE = re.compile(r"^\[[^\]@]+ @ [^\]]*\].*(?:error|corrupt|invalid|conceal|missing)", re.IGNORECASE)


def _video_damage(lines: Iterable[str]) -> list[str]:
    """The lines ffmpeg printed while a frame was read that say the frame's data is broken (error
    concealment: the frame comes back, partly wrong, as a corrupt JPEG does)."""
    return [line for line in lines if _FFMPEG_DAMAGE.search(line)]
