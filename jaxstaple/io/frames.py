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
import os
import pathlib
from collections.abc import Iterator

import cv2
import numpy as np

from .errors import UserError
from .listing import IMAGE_SUFFIXES, list_glob_frames, list_sequence_frames
from .validation import frame_size_problem

__all__ = ["FrameError", "FrameSource", "open_source", "IMAGE_EXTENSIONS", "is_complete_image",
           "decode_frame", "FrameReader", "read_ahead_depth", "first_frame_sizes", "canvas_for"]

IMAGE_EXTENSIONS = IMAGE_SUFFIXES    # one list for track, eval and the dataset loaders


class FrameError(UserError):
    """A frame that cannot be used (missing, unreadable, damaged, or of the wrong size), named by path."""


# ----------------------------------------------------------------------------- one frame

_JPEG_SOI, _JPEG_EOI, _JPEG_SOS = b"\xff\xd8", b"\xff\xd9", b"\xff\xda"
_PNG_MAGIC, _PNG_IEND = b"\x89PNG\r\n\x1a\n", b"IEND"


def is_complete_image(data: bytes) -> bool:
    """Whether an encoded JPEG or PNG is whole: a JPEG has an end-of-image marker after its last
    start-of-scan marker (inside scan data 0xFF is always followed by 0x00 or a restart code, so both
    markers are unambiguous; an EXIF thumbnail's markers come before the main image's scans), a PNG has
    its IEND chunk. Other formats are trusted to cv2, which refuses them when they are cut short."""
    if data[:2] == _JPEG_SOI:
        last_scan = data.rfind(_JPEG_SOS)
        return last_scan >= 0 and data.find(_JPEG_EOI, last_scan + 2) >= 0
    if data[:8] == _PNG_MAGIC:
        return data.rfind(_PNG_IEND) >= 8
    return True


def _simplejpeg():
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


def _decode_jpeg_fast(data: bytes, rgb: bool):
    """simplejpeg's decoding of a whole JPEG, or None where it might not equal cv2's: not installed,
    an EXIF block (cv2 applies its orientation, simplejpeg does not), a CMYK or unusual colour space,
    or any error (cv2 then decides)."""
    sj = _simplejpeg()
    if sj is None or b"Exif" in data[:65536]:
        return None
    try:
        if sj.decode_jpeg_header(data)[2] not in ("YCbCr", "Gray"):
            return None
        return sj.decode_jpeg(data, colorspace="RGB" if rgb else "BGR")
    except (ValueError, RuntimeError, OSError):
        return None


def decode_frame(path, *, rgb: bool = True, expected_hw=None, accept_damaged: bool = False):
    """Decode one image file: (uint8[H, W, 3] in RGB (BGR with rgb=False), damaged: bool).

    Pixels are cv2.imread's: `cv2.imdecode` of the file's bytes (the same decoder), or for a plain JPEG
    simplejpeg's when it is installed (identical pixels, faster; `_decode_jpeg_fast`). Raises FrameError naming
    the file when it is missing, unreadable, not an image, incomplete (unless accept_damaged, which
    returns the partial picture with damaged=True) or not `expected_hw` (h, w) in size."""
    path = str(path)
    try:
        data = pathlib.Path(path).read_bytes()
    except FileNotFoundError:
        raise FrameError(f"cannot read frame {path}: no such file") from None
    except OSError as exc:
        raise FrameError(f"cannot read frame {path}: {exc.strerror or exc}") from None
    if not data:
        raise FrameError(f"cannot read frame {path}: the file is empty")
    damaged = not is_complete_image(data)
    if damaged and not accept_damaged:
        raise FrameError(f"frame {path} is damaged: the file ends before the image does ({len(data)} "
                         f"bytes; pass --accept-damaged-frames to track such frames anyway)")
    frame = None if damaged or data[:2] != _JPEG_SOI else _decode_jpeg_fast(data, rgb)
    converted = frame is not None and rgb
    if frame is None:
        # imdecode refuses a cut JPEG that imread decodes (grey below the cut): accepted damage goes to imread
        frame = (cv2.imread(path, cv2.IMREAD_COLOR) if damaged
                 else cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))
    if frame is None:
        raise FrameError(f"cannot read frame {path}: not an image cv2 can decode")
    if expected_hw is not None and frame.shape[:2] != tuple(expected_hw):
        raise FrameError(f"frame {path} is {frame.shape[1]}x{frame.shape[0]} but the sequence's first "
                         f"frame is {expected_hw[1]}x{expected_hw[0]} (WxH)")
    if rgb and not converted:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    return frame, damaged


def first_frame_sizes(pool: concurrent.futures.Executor, sequences) -> tuple[dict, dict]:
    """(h, w) of every sequence's first frame, decoded on `pool`: ({name: hw}, {name: message}); a
    frame below the library's minimum size is an error too. `sequences` are objects with .name and
    .frame_paths (dataset Sequences)."""
    futures = {s.name: (s.frame_paths[0], pool.submit(decode_frame, s.frame_paths[0], rgb=False, accept_damaged=True))
               for s in sequences}
    sizes, errors = {}, {}
    for name, (path, future) in futures.items():
        try:
            hw = tuple(int(v) for v in future.result()[0].shape[:2])
        except Exception as exc:
            errors[name] = " ".join(str(exc).split())
            continue
        problem = frame_size_problem(*hw)
        if problem:     # the library refuses it at init: say so before anything is tracked
            errors[name] = f"frame {path} {problem}"
        else:
            sizes[name] = hw
    return sizes, errors


def canvas_for(sizes: dict) -> tuple[int, int]:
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

    def __init__(self, pool: concurrent.futures.Executor, paths, frame_hw=None, *, rgb: bool = True,
                 depth: int = 4, accept_damaged: bool = False):
        self._pool, self._paths, self._hw, self._rgb = pool, list(paths), frame_hw, rgb
        self._accept_damaged = bool(accept_damaged)
        self._depth = max(1, int(depth))
        self._next_submit = 0
        self._pending: collections.deque = collections.deque()
        self.damaged = 0
        self._fill()

    def _fill(self):
        while len(self._pending) < self._depth and self._next_submit < len(self._paths):
            path = self._paths[self._next_submit]
            # looked up at call time, so a test can slow decoding down by replacing frames.decode_frame
            self._pending.append(self._pool.submit(_decode_for_reader, path, self._rgb, self._hw,
                                                   self._accept_damaged))
            self._next_submit += 1

    def __iter__(self):
        return self

    def __next__(self):
        if not self._pending:
            raise StopIteration
        future = self._pending.popleft()
        self._fill()
        frame, damaged = future.result()
        self.damaged += int(damaged)
        return frame

    def close(self):
        """Cancel the frames not yet decoded (called when the sequence ends or fails)."""
        for future in self._pending:
            future.cancel()
        self._pending.clear()
        self._next_submit = len(self._paths)


def _decode_for_reader(path, rgb, expected_hw, accept_damaged):
    return decode_frame(path, rgb=rgb, expected_hw=expected_hw, accept_damaged=accept_damaged)


# ----------------------------------------------------------------------------- `track`'s sources

class FrameSource:
    """Iterable of RGB uint8[H, W, 3] frames with a known (or estimated) length.

    `damaged` counts the damaged frames read so far (only with accept_damaged). `check()` finds the
    frame files that cannot be read before any tracking starts (a video is checked when opened)."""

    def __init__(self, description: str, length: int | None, reader, paths=None, accept_damaged=False):
        self.description, self.length, self._reader = description, length, reader
        self.paths = paths
        self.accept_damaged = accept_damaged
        self.damaged = 0

    def __iter__(self) -> Iterator[np.ndarray]:
        return self._reader(self)

    def __len__(self):
        return self.length or 0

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
    def reader(source):
        for p in paths:
            frame, damaged = decode_frame(p, accept_damaged=accept_damaged)
            source.damaged += int(damaged)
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
        raise FrameError(f"{source}: no such file or folder")
    if path.is_dir():
        paths = _folder_images(path)
        if not paths and (path / "img").is_dir():
            paths = _folder_images(path / "img")
        if not paths:
            raise FrameError(f"{source}: folder holds no images ({', '.join(IMAGE_EXTENSIONS)})")
        return _image_source(paths, f"{len(paths)} images in {source}", accept_damaged)
    cap = cv2.VideoCapture(str(path))
    ok, first = cap.read() if cap.isOpened() else (False, None)
    if not ok:
        cap.release()
        raise FrameError(f"{source}: cannot read video (not a video file, or no codec for it)")
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    if count is not None and count < 0:
        count = None
    cap.release()

    def reader(frame_source):
        cap = cv2.VideoCapture(str(path))
        read = 0
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                read += 1
                yield np.ascontiguousarray(frame[..., ::-1])
        finally:
            cap.release()
        if count is not None and read < count:
            if not accept_damaged:
                raise FrameError(f"video {source} ends after {read} of the {count} frames its container announces "
                                 f"(a truncated or damaged file; pass --accept-damaged-frames to keep the "
                                 f"boxes of the frames read)")
            frame_source.damaged += 1
    return FrameSource(f"video {os.path.basename(source)}", count, reader, accept_damaged=accept_damaged)
