"""Deterministic synthetic sequences (in-process, no files): a textured target moving over a textured
background, with optional zoom and a full occlusion after which the target reappears elsewhere.
Used by the demo and the tests."""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import cv2
import numpy as np

__all__ = ["SyntheticSequence", "Occlusion", "make_sequence", "make_crossing", "blank_frames"]


@dataclasses.dataclass(frozen=True)
class SyntheticSequence:
    frames: np.ndarray        # uint8[T, H, W, 3] RGB
    boxes_xywh: np.ndarray    # float32[T, 4] ground truth, 0-based; NaN rows while fully occluded
    name: str = "synthetic"


@dataclasses.dataclass(frozen=True)
class Occlusion:
    """The target is hidden for frames start..end-1 and, from frame `end` on, its path is shifted by
    `reappear_offset` = (dy, dx) pixels (it reappears elsewhere)."""
    start: int
    end: int
    reappear_offset: tuple[float, float] = (0.0, 0.0)


def _texture(rng: np.random.Generator, h: int, w: int, scale: int,
             colours: Sequence[tuple[int, int, int]]) -> np.ndarray:
    """Smooth random colour texture float32[h, w, 3]: low-res noise upsampled, mapped onto a small palette mix."""
    small = rng.random((max(2, h // scale), max(2, w // scale), 3)).astype(np.float32)
    big = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    big = np.clip(big, 0, 1)
    base = np.asarray(colours, np.float32)
    img = base[0] * (1 - big) + base[1] * big
    return np.clip(img, 0, 255)


def _warp_target(target_tex: np.ndarray, x0: float, y0: float, th: float, tw: float, frame_hw: tuple[int, int]) -> np.ndarray:
    """The 256x256 target texture placed (sub-pixel, by an affine warp) at box (x0, y0, tw, th) on a frame
    float32[H, W, 3]; -1 outside the box."""
    H, W = frame_hw
    m = np.array([[256 / tw, 0, -x0 * 256 / tw], [0, 256 / th, -y0 * 256 / th]], np.float32)
    return cv2.warpAffine(target_tex, m, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(-1, -1, -1))


def make_sequence(num_frames: int = 60, frame_hw: tuple[int, int] = (240, 320),
                  target_hw: tuple[float, float] = (40, 32), *, seed: int = 0, speed: float = 2.0,
                  zoom_per_frame: float = 1.0, occlusion: Occlusion | None = None,
                  noise: float = 4.0) -> SyntheticSequence:
    """A sequence of `num_frames` frames.

    The target (a red/yellow texture) moves on a smooth Lissajous path of about `speed` px/frame over a
    blue/green background texture, its size multiplied by `zoom_per_frame` each frame. An `occlusion`
    hides the target behind a background-coloured patch for its frames (ground truth NaN), after which
    the path is shifted by its `reappear_offset`.
    """
    rng = np.random.default_rng(seed)
    H, W = frame_hw
    background = _texture(rng, H, W, 16, [(30, 60, 160), (60, 170, 80)])
    target_tex = _texture(rng, 256, 256, 6, [(220, 40, 30), (250, 220, 60)])
    frames = np.empty((num_frames, H, W, 3), np.uint8)
    boxes = np.empty((num_frames, 4), np.float32)
    cy0, cx0 = H / 2, W / 2
    amp_y, amp_x = (H - 2.5 * target_hw[0]) / 2, (W - 2.5 * target_hw[1]) / 2
    period = max(1.0, 2 * np.pi * max(amp_x, 1.0) / max(speed, 1e-3))
    for t in range(num_frames):
        s = zoom_per_frame ** t
        th, tw = target_hw[0] * s, target_hw[1] * s
        phase = 2 * np.pi * t / period
        cy = cy0 + 0.6 * amp_y * np.sin(2 * phase)
        cx = cx0 + amp_x * np.sin(phase)
        if occlusion is not None and t >= occlusion.end:
            cy, cx = cy + occlusion.reappear_offset[0], cx + occlusion.reappear_offset[1]
        img = background.copy()
        x0, y0 = cx - tw / 2, cy - th / 2
        tgt = _warp_target(target_tex, x0, y0, th, tw, (H, W))
        inside = tgt[..., 0] >= 0
        hidden = occlusion is not None and occlusion.start <= t < occlusion.end
        if not hidden:
            img[inside] = tgt[inside]
        img = img + rng.normal(0, noise, img.shape).astype(np.float32)
        frames[t] = np.clip(img, 0, 255).astype(np.uint8)
        boxes[t] = (np.nan,) * 4 if hidden else (x0, y0, tw, th)
    return SyntheticSequence(frames=frames, boxes_xywh=boxes)


def make_crossing(num_frames: int = 90, frame_hw: tuple[int, int] = (120, 200),
                  target_hw: tuple[float, float] = (20, 16), *, seed: int = 0,
                  velocity_yx: tuple[float, float] = (0.0, 2.0), start_yx: tuple[float, float] = (60.0, 24.0),
                  occluder_x: tuple[int, int] = (80, 136), noise: float = 4.0) -> SyntheticSequence:
    """A target moving at constant velocity that passes behind a static occluder.

    The occluder is a grey textured band covering columns occluder_x[0]..occluder_x[1]-1 over the whole
    height, drawn over the target; ground truth is NaN while the target is completely behind it. With the
    defaults the band is 56 px wide, the target 16 px and the speed 2 px/frame: 20 frames fully hidden.
    """
    rng = np.random.default_rng(seed)
    H, W = frame_hw
    background = _texture(rng, H, W, 16, [(30, 60, 160), (60, 170, 80)])
    target_tex = _texture(rng, 256, 256, 6, [(220, 40, 30), (250, 220, 60)])
    band = _texture(rng, H, occluder_x[1] - occluder_x[0], 8, [(90, 90, 90), (180, 180, 180)])
    frames = np.empty((num_frames, H, W, 3), np.uint8)
    boxes = np.empty((num_frames, 4), np.float32)
    th, tw = target_hw
    for t in range(num_frames):
        cy, cx = start_yx[0] + velocity_yx[0] * t, start_yx[1] + velocity_yx[1] * t
        x0, y0 = cx - tw / 2, cy - th / 2
        tgt = _warp_target(target_tex, x0, y0, th, tw, (H, W))
        inside = tgt[..., 0] >= 0
        img = background.copy()
        img[inside] = tgt[inside]
        img[:, occluder_x[0]:occluder_x[1]] = band
        img = img + rng.normal(0, noise, img.shape).astype(np.float32)
        frames[t] = np.clip(img, 0, 255).astype(np.uint8)
        hidden = x0 >= occluder_x[0] and x0 + tw <= occluder_x[1]
        boxes[t] = (np.nan,) * 4 if hidden else (x0, y0, tw, th)
    return SyntheticSequence(frames=frames, boxes_xywh=boxes, name="crossing")


def blank_frames(sequence: SyntheticSequence, frames: Iterable[int], value: int = 0) -> SyntheticSequence:
    """A copy of `sequence` whose frames at the given indices are constant `value` (a dropped frame or
    an exposure glitch); their ground truth is kept (the target is still there, only not seen)."""
    out = sequence.frames.copy()
    out[list(frames)] = value
    return dataclasses.replace(sequence, frames=out)
