"""Frame sources for the CLI: a video file, a folder of images, or a glob. Frames come out as RGB uint8."""
from __future__ import annotations

import glob
import os
import pathlib
from typing import Iterator

import cv2
import numpy as np

__all__ = ["FrameSource", "open_source", "IMAGE_EXTENSIONS"]

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


class FrameSource:
    """Iterable of RGB uint8[H, W, 3] frames with a known (or estimated) length."""

    def __init__(self, description: str, length: int | None, reader):
        self.description, self.length, self._reader = description, length, reader

    def __iter__(self) -> Iterator[np.ndarray]:
        return self._reader()

    def __len__(self):
        return self.length or 0


def _read_image(path: str) -> np.ndarray:
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"cannot read image {path}")
    return np.ascontiguousarray(img[..., ::-1])


def _image_source(paths: list[str], description: str) -> FrameSource:
    def reader():
        for p in paths:
            yield _read_image(p)
    return FrameSource(description, len(paths), reader)


def open_source(source: str) -> FrameSource:
    """Open SOURCE: a folder of images (sorted by name), a glob pattern, or a video file.
    Raises ValueError naming the problem (missing path, empty folder, unreadable video)."""
    if any(ch in source for ch in "*?["):
        paths = sorted(p for p in glob.glob(source) if p.lower().endswith(IMAGE_EXTENSIONS))
        if not paths:
            raise ValueError(f"no images match {source!r}")
        return _image_source(paths, f"{len(paths)} images matching {source}")
    path = pathlib.Path(source)
    if not path.exists():
        raise ValueError(f"{source}: no such file or folder")
    if path.is_dir():
        paths = sorted(str(p) for p in path.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS)
        if not paths and (path / "img").is_dir():
            paths = sorted(str(p) for p in (path / "img").iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS)
        if not paths:
            raise ValueError(f"{source}: folder holds no images ({', '.join(IMAGE_EXTENSIONS)})")
        return _image_source(paths, f"{len(paths)} images in {source}")
    cap = cv2.VideoCapture(str(path))
    ok, first = cap.read() if cap.isOpened() else (False, None)
    if not ok:
        cap.release()
        raise ValueError(f"{source}: cannot read video (not a video file, or no codec for it)")
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    cap.release()

    def reader():
        cap = cv2.VideoCapture(str(path))
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    return
                yield np.ascontiguousarray(frame[..., ::-1])
        finally:
            cap.release()
    return FrameSource(f"video {os.path.basename(source)}", count, reader)
