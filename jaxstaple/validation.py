"""Host-side checks of what users pass in: clear ValueErrors instead of NaN boxes or JAX tracebacks."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["check_frame", "check_box", "as_rgb_uint8"]


def check_frame(frame, expected_hw=None, what: str = "frame") -> None:
    """Raise ValueError unless `frame` is uint8[H, W, 3] (RGB) of size `expected_hw` (when given).
    Works on NumPy arrays, JAX arrays and tracers alike (only static shape and dtype are read)."""
    shape = tuple(getattr(frame, "shape", ()))
    dtype = getattr(frame, "dtype", None)
    if len(shape) == 2:
        raise ValueError(f"{what} is greyscale with shape {shape}; pass uint8[H, W, 3] RGB "
                         "(e.g. np.repeat(frame[..., None], 3, axis=-1))")
    if len(shape) != 3:
        raise ValueError(f"{what} must be uint8[H, W, 3] RGB, got shape {shape}")
    if shape[2] == 4:
        raise ValueError(f"{what} has 4 channels (RGBA) with shape {shape}; drop alpha: frame[..., :3]")
    if shape[2] != 3:
        raise ValueError(f"{what} must have 3 channels (RGB), got shape {shape}")
    if dtype is None or np.dtype(dtype) != np.uint8:
        raise ValueError(f"{what} must have dtype uint8 (0..255), got {dtype}; "
                         "convert with (np.clip(frame, 0, 1) * 255).astype(np.uint8) for float images in [0, 1]")
    if shape[0] < 8 or shape[1] < 8:
        raise ValueError(f"{what} is too small ({shape[0]}x{shape[1]}); need at least 8x8 pixels")
    if expected_hw is not None and tuple(shape[:2]) != tuple(expected_hw):
        raise ValueError(f"{what} has size {shape[1]}x{shape[0]} (WxH) but the sequence started with "
                         f"{expected_hw[1]}x{expected_hw[0]}; all frames of a sequence must have one size")


def check_box(box_xywh, frame_hw) -> np.ndarray:
    """Validate an (x, y, w, h) box, 0-based pixels, against the frame size; returns float32[4].
    Raises ValueError for a wrong length, non-finite values, w or h <= 0, or a box wholly outside the
    frame. Boxes touching or crossing the border, and tiny ones, are fine."""
    try:
        box = np.asarray(box_xywh, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"box must be 4 numbers (x, y, w, h), got {box_xywh!r}") from None
    if box.shape != (4,):
        raise ValueError(f"box must be 4 numbers (x, y, w, h), got {box.size} values")
    if not np.all(np.isfinite(box)):
        raise ValueError(f"box has non-finite values: {box.tolist()}")
    x, y, w, h = box
    if w <= 0 or h <= 0:
        raise ValueError(f"box width and height must be > 0, got w={w:g}, h={h:g}")
    H, W = frame_hw
    if x >= W or y >= H or x + w <= 0 or y + h <= 0:
        raise ValueError(f"box (x={x:g}, y={y:g}, w={w:g}, h={h:g}) lies wholly outside the {W}x{H} frame")
    return box.astype(np.float32)


def as_rgb_uint8(frame_bgr_or_grey) -> np.ndarray:
    """OpenCV-style frame (BGR uint8[H, W, 3], BGRA, or grey uint8[H, W]) -> RGB uint8[H, W, 3]."""
    f = np.asarray(frame_bgr_or_grey)
    if f.dtype != np.uint8:
        raise ValueError(f"frame must have dtype uint8, got {f.dtype}")
    if f.ndim == 2:
        return np.repeat(f[..., None], 3, axis=-1)
    if f.ndim == 3 and f.shape[2] == 4:
        f = f[..., :3]
    if f.ndim != 3 or f.shape[2] != 3:
        raise ValueError(f"frame must be [H, W], [H, W, 3] or [H, W, 4], got shape {f.shape}")
    return np.ascontiguousarray(f[..., ::-1])
