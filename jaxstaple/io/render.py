"""Annotated output: boxes drawn on frames, written as an mp4 video or a still montage (PNG/JPG).

Drawing conventions (shared with `jaxstaple show`, scoring/viewer.py):

- the ground truth is a thick green band with a white rim, drawn UNDER the tracker boxes, so where
  a tracker's box sits exactly on it the green still shows on both sides of the tracker's line;
- tracker boxes are thinner lines on top; line widths and text grow with the frame size;
- every frame carries its label (the frame number) in the top-left corner, and a legend saying which
  colour is which.
"""
from __future__ import annotations

import os
import pathlib
from collections.abc import Iterable, Sequence
from typing import Any

import cv2
import numpy as np

from .errors import UserError, is_utf8_text, shown_name

__all__ = ["draw_box", "draw_gt_box", "draw_label", "draw_legend", "legend_size", "line_width",
           "text_scale", "montage", "Renderer", "TRACKER_RGB", "GT_RGB"]

TRACKER_RGB = (255, 220, 0)   # yellow: the tracker (single-tracker output: track, demo)
GT_RGB = (40, 200, 40)        # green: ground truth
_PRED = TRACKER_RGB[::-1]     # BGR
_GT = GT_RGB[::-1]
_FONT = cv2.FONT_HERSHEY_SIMPLEX
LegendEntry = tuple[str, Sequence[int], str]     # (label, (r, g, b), kind: 'box' or 'gt')
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def line_width(shape: Sequence[int]) -> int:
    """Tracker-box line width in pixels for a frame of `shape` (2 px up to 640 px, then growing)."""
    return max(2, int(round(max(shape[0], shape[1]) / 400)))


def text_scale(shape: Sequence[int]) -> float:
    """OpenCV font scale for labels on a frame of `shape` (0.45 on 320x240, 0.75 on 1280x720)."""
    return float(np.clip(min(shape[0], shape[1]) / 960.0 + 0.2, 0.4, 1.2))


# OpenCV takes int32 pixel coordinates; a corner clipped to +-2**30 is still far outside any frame, so the
# visible part of the box is the same, and a result's huge (but valid) coordinates draw instead of failing
_COORD_LIMIT = float(2 ** 30)


def _corners(box_xywh: Iterable[float]) -> tuple[tuple[int, int], tuple[int, int]]:
    x, y, w, h = (float(v) for v in box_xywh)

    def px(v: float) -> int:
        return int(round(min(max(v, -_COORD_LIMIT), _COORD_LIMIT)))

    return (px(x), px(y)), (px(x + w) - 1, px(y + h) - 1)


def _finite(box_xywh: Any) -> bool:
    return box_xywh is not None and bool(np.all(np.isfinite(np.asarray(box_xywh, dtype=np.float64))))


def draw_box(bgr: np.ndarray, box_xywh: Any, colour: Sequence[int], thickness: int = 2) -> None:
    """Draw an (x, y, w, h) box in place on a BGR image; NaN boxes are skipped."""
    if not _finite(box_xywh):
        return
    p, q = _corners(box_xywh)
    cv2.rectangle(bgr, p, q, colour, thickness)


def draw_gt_box(bgr: np.ndarray, box_xywh: Any, thickness: int = 2, colour: Sequence[int] = _GT) -> None:
    """The ground truth: a green band (2 * thickness + 1 wide) with a 1 px white rim, meant to be drawn
    before the tracker boxes so it stays visible where they agree with it. NaN boxes are skipped."""
    if not _finite(box_xywh):
        return
    p, q = _corners(box_xywh)
    cv2.rectangle(bgr, p, q, (255, 255, 255), 2 * thickness + 3)
    cv2.rectangle(bgr, p, q, colour, 2 * thickness + 1)


def draw_label(bgr: np.ndarray, text: str, org: Sequence[float], scale: float = 0.55,
               colour: Sequence[int] = (255, 255, 255), thickness: int = 1) -> None:
    """Text at `org` (left, baseline) with a 1 px dark outline, readable on any background. The outline
    is the same text drawn shifted (a thicker stroke changes the glyphs' widths in some OpenCV fonts,
    and would not line up)."""
    x, y = int(org[0]), int(org[1])
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                cv2.putText(bgr, text, (x + dx, y + dy), _FONT, scale, (0, 0, 0), thickness, cv2.LINE_AA)
    cv2.putText(bgr, text, (x, y), _FONT, scale, colour, thickness, cv2.LINE_AA)


def _row_height(scale: float) -> int:
    (_, h), base = cv2.getTextSize("Ag", _FONT, scale, 1)
    return h + base + 6


def legend_size(entries: Sequence[LegendEntry], scale: float) -> tuple[int, int]:
    """(width, height) of the legend panel `draw_legend` draws for `entries`."""
    swatch = int(round(28 * scale / 0.5))
    row = _row_height(scale)
    widths = [cv2.getTextSize(str(e[0]), _FONT, scale, 1)[0][0] for e in entries]
    return (swatch + 26 + (max(widths) if widths else 0), row * len(entries) + 8)


def draw_legend(bgr: np.ndarray, entries: Sequence[LegendEntry], *, corner: str = "top-right", scale: float = 0.5,
                thickness: int = 2, org: Sequence[float] | None = None) -> None:
    """A legend panel: entries are (label, (r, g, b), kind) with kind 'box' (a tracker's line) or
    'gt' (the ground-truth band), on a dark translucent panel in `corner` (or at `org`, top-left)."""
    if not entries:
        return
    h_img, w_img = bgr.shape[:2]
    w, h = legend_size(entries, scale)
    if org is None:
        x0 = w_img - w - 6 if corner.endswith("right") else 6
        y0 = 6 if corner.startswith("top") else h_img - h - 6
    else:
        x0, y0 = int(org[0]), int(org[1])
    x0, y0 = max(0, x0), max(0, y0)
    x1, y1 = min(w_img, x0 + w), min(h_img, y0 + h)
    if x1 <= x0 or y1 <= y0:
        return
    panel = bgr[y0:y1, x0:x1]
    panel[:] = (panel.astype(np.float32) * 0.35).astype(np.uint8)   # darken: readable on bright frames
    swatch = int(round(28 * scale / 0.5))
    row = _row_height(scale)
    for i, (label, rgb, kind) in enumerate(entries):
        cy = y0 + 4 + row * i + row // 2
        bgr_colour = tuple(int(c) for c in rgb[::-1])
        a, b = (x0 + 8, cy), (x0 + 6 + swatch, cy)
        if kind == "gt":
            cv2.line(bgr, a, b, (255, 255, 255), 2 * thickness + 3)
            cv2.line(bgr, a, b, bgr_colour, 2 * thickness + 1)
        else:
            cv2.line(bgr, a, b, bgr_colour, thickness + 1)
        (_, th), _ = cv2.getTextSize(str(label), _FONT, scale, 1)
        cv2.putText(bgr, str(label), (x0 + swatch + 18, cy + th // 2), _FONT, scale, (255, 255, 255), 1,
                    cv2.LINE_AA)


def montage(tiles: Iterable[np.ndarray], cols: int = 3, gap: int = 4, background: Sequence[int] = (255, 255, 255),
            max_tile_width: int = 640) -> np.ndarray:
    """Tiles (BGR, same size) in rows of `cols`, `gap` px apart on `background`; tiles wider than
    `max_tile_width` are shrunk first. uint8[H, W, 3] BGR."""
    tiles = list(tiles)
    if not tiles:
        raise ValueError("montage: no tiles")
    h, w = tiles[0].shape[:2]
    if w > max_tile_width:
        f = max_tile_width / w
        size = (max_tile_width, max(1, int(round(h * f))))
        tiles = [cv2.resize(t, size, interpolation=cv2.INTER_AREA) for t in tiles]
        h, w = tiles[0].shape[:2]
    cols = max(1, min(cols, len(tiles)))
    rows = -(-len(tiles) // cols)
    out = np.empty((rows * h + (rows + 1) * gap, cols * w + (cols + 1) * gap, 3), dtype=np.uint8)
    out[:] = background
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        y, x = gap + r * (h + gap), gap + c * (w + gap)
        out[y:y + h, x:x + w] = tile
    return out


class Renderer:
    """Collects annotated frames. `.mp4`/`.avi` paths stream a video (fps 25); `.png`/`.jpg` paths get a
    montage of up to 6 evenly spaced frames when closed.

    Each frame shows the ground truth (when given: green band, white rim, under the tracker's box),
    the tracker's box (yellow), its label (`text`, by default 'frame N' counting from 0) and, unless
    `legend=False`, a legend naming both colours with `labels` (tracker label, ground-truth label)."""

    def __init__(self, path: str | os.PathLike[str], fps: float = 25.0, *,
                 labels: tuple[str, str] = ("tracker", "ground truth"), legend: bool = True,
                 shown: str | os.PathLike[str] | None = None):
        self.path = pathlib.Path(path)
        # what messages call the file: the target asked for when `path` is its staging file
        self.shown = str(path if shown is None else shown)
        self.fps = fps
        self._video = self.path.suffix.lower() in VIDEO_SUFFIXES
        if not self._video and self.path.suffix.lower() not in IMAGE_SUFFIXES:
            raise UserError(f"--render {self.shown}: use a .mp4/.avi video or a .png/.jpg picture")
        if not is_utf8_text(str(self.path)):   # OpenCV's writers take the path as UTF-8 (one that is not crashed imwrite)
            raise UserError(f"--render {shown_name(self.shown)}: the path is not UTF-8 text; write it elsewhere")
        self.labels = (str(labels[0]), str(labels[1]))
        self.legend = bool(legend)
        self._writer: cv2.VideoWriter | None = None
        self._frames: list[np.ndarray] = []
        self._count = 0

    def add(self, frame_rgb: np.ndarray, box_xywh: Any, gt_xywh: Any = None, text: str = "") -> None:
        bgr = np.ascontiguousarray(frame_rgb[..., ::-1])
        t = line_width(bgr.shape)
        scale = text_scale(bgr.shape)
        draw_gt_box(bgr, gt_xywh, t)
        draw_box(bgr, box_xywh, _PRED, t)
        label = text or f"frame {self._count}"
        (_, th), _ = cv2.getTextSize(label, _FONT, scale, 1)
        draw_label(bgr, label, (8, 8 + th), scale)
        if self.legend:
            entries = [(self.labels[0], TRACKER_RGB, "box")]
            if gt_xywh is not None:
                entries.append((self.labels[1], GT_RGB, "gt"))
            draw_legend(bgr, entries, corner="top-right", scale=scale * 0.9, thickness=t)
        self._count += 1
        if self._video:
            if self._writer is None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                # the module-level VideoWriter_fourcc (cv2's stubs lack it): cv2.VideoWriter may be replaced
                # by a wrapper (a test's full disk) that has no fourcc of its own
                fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
                writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (bgr.shape[1], bgr.shape[0]))
                self._writer = writer
                if not writer.isOpened():
                    raise UserError(f"cannot open a video writer for {self.shown} (no mp4v codec, or the folder is "
                                    f"not writable or full)")
            self._writer.write(bgr)
        else:
            self._frames.append(bgr)

    def close(self) -> None:
        """Finish the file and check it reads back (`outputs.check_video`: every frame written is there;
        `outputs.check_image`): UserError naming `shown` otherwise (a full disk OpenCV did not report)."""
        from .outputs import check_image, check_video
        if self._writer is not None:
            self._writer.release()
            self._writer = None
            check_video(self.path, self._count, self.shown)
        if not self._video and self._frames:
            picks = np.linspace(0, len(self._frames) - 1, min(6, len(self._frames))).round().astype(int)
            image = montage([self._frames[i] for i in picks], cols=3)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            ok = cv2.imwrite(str(self.path), image)
            self._frames = []
            if not ok:
                raise UserError(f"cannot write the montage {self.shown}")
            check_image(self.path, image.shape, self.shown)
