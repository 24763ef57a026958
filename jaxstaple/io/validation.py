"""Host-side checks of what users pass in: clear ValueErrors instead of NaN boxes or JAX tracebacks.

The frame contract: a frame is an array (NumPy, JAX, or a tracer: anything with a static `shape` and
`dtype`) of dtype uint8 and shape [H, W, 3] (RGB), H, W >= 8. Anything else is refused with a message
naming what was passed; nothing is converted silently (a nested Python list would become int64, a
float image in [0, 1] would need scaling). `as_rgb_uint8` (the OpenCV-style wrapper) also takes grey
[H, W] / [H, W, 1] and BGRA [H, W, 4] uint8 frames, as cv2 gives them.

The box contract: 4 real numbers (x, y, w, h) of shape (4,) (a 2x2 or 1x4 array is refused, not
flattened: [[x1, y1], [x2, y2]] would be read as x, y, w, h), 0-based pixels, finite (also as float32),
w, h > 0, the box overlapping the frame at least partly.
"""
from __future__ import annotations

import reprlib
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["check_frame", "check_box", "as_rgb_uint8", "describe", "MIN_FRAME_SIDE", "frame_size_problem"]

MIN_FRAME_SIDE = 8   # the smallest frame height and width anything tracks (the library, track, eval, sweep)

_repr = reprlib.Repr()
_repr.maxstring = 60
_repr.maxother = 60
_repr.maxlist = _repr.maxtuple = 6
_F32_MAX = float(np.finfo(np.float32).max)


def describe(value: object) -> str:
    """A short, one-line description of a value for an error message: its repr (truncated) for small
    Python objects, type, dtype and shape for arrays."""
    if value is None:
        return "None"
    shape, dtype = getattr(value, "shape", None), getattr(value, "dtype", None)
    if shape is not None and dtype is not None:
        return f"{type(value).__name__} of dtype {dtype} with shape {tuple(shape)}"
    return f"{type(value).__name__} {_repr.repr(value)}".replace("\n", " ")


def _not_an_array(frame: object, what: str) -> ValueError:
    """The error for a frame without a shape and dtype: say what it is, and for a sequence, what
    np.asarray would make of it."""
    if frame is None:
        return ValueError(f"{what} is None, not an image (cv2.imread / VideoCapture.read give None when they "
                          "cannot read); pass uint8[H, W, 3] RGB")
    name = type(frame).__name__
    if isinstance(frame, (list, tuple)):
        try:
            arr = np.asarray(frame)
            as_array = f"np.asarray gives {arr.dtype} with shape {arr.shape}"
        except (TypeError, ValueError):
            as_array = "not a rectangular array"
        return ValueError(f"{what} must be an array uint8[H, W, 3] (RGB), got a Python {name} ({as_array}); "
                          "pass a NumPy or JAX array, e.g. np.asarray(frame, dtype=np.uint8)")
    return ValueError(f"{what} must be an array uint8[H, W, 3] (RGB), got {describe(frame)}")


def _dtype_hint(dtype: np.dtype) -> str:
    if dtype.kind == "f":
        return "; convert float images in [0, 1] with (np.clip(frame, 0, 1) * 255).astype(np.uint8)"
    if dtype.kind in "iu":
        return "; convert with np.clip(frame, 0, 255).astype(np.uint8)"
    if dtype.kind == "b":
        return "; convert a mask with frame.astype(np.uint8) * 255"
    return ""


def check_frame(frame: Any, expected_hw: Sequence[int] | None = None, what: str = "frame") -> None:
    """Raise ValueError unless `frame` is uint8[H, W, 3] (RGB) of size `expected_hw` (when given).
    Works on NumPy arrays, JAX arrays and tracers alike (only static shape and dtype are read)."""
    shape, dtype = getattr(frame, "shape", None), getattr(frame, "dtype", None)
    if shape is None or dtype is None:
        raise _not_an_array(frame, what)
    try:
        shape = tuple(int(n) for n in shape)
        dtype = np.dtype(dtype)
    except TypeError:
        raise ValueError(f"{what} must be a NumPy or JAX array uint8[H, W, 3] (RGB), got "
                         f"{type(frame).__name__} of dtype {getattr(frame, 'dtype', None)}") from None
    if len(shape) == 2:
        raise ValueError(f"{what} is greyscale with shape {shape}; pass uint8[H, W, 3] RGB "
                         "(e.g. np.repeat(frame[..., None], 3, axis=-1))")
    if len(shape) != 3:
        raise ValueError(f"{what} must be uint8[H, W, 3] RGB, got shape {shape}")
    if shape[2] == 4:
        raise ValueError(f"{what} has 4 channels (RGBA) with shape {shape}; drop alpha: frame[..., :3]")
    if shape[2] != 3:
        raise ValueError(f"{what} must have 3 channels (RGB), got shape {shape}")
    if dtype != np.uint8:
        raise ValueError(f"{what} must have dtype uint8 (0..255), got {dtype}{_dtype_hint(dtype)}")
    problem = frame_size_problem(shape[0], shape[1])
    if problem:
        raise ValueError(f"{what} {problem}")
    if expected_hw is not None and tuple(shape[:2]) != tuple(expected_hw):
        raise ValueError(f"{what} has size {shape[1]}x{shape[0]} (WxH) but the sequence started with "
                         f"{expected_hw[1]}x{expected_hw[0]}; all frames of a sequence must have one size")


def frame_size_problem(h: int, w: int) -> str | None:
    """'is too small (4x4, HxW); need at least 8x8 pixels' for a frame below MIN_FRAME_SIDE, else None:
    the one wording of the one minimum, for the library and the commands alike."""
    if h < MIN_FRAME_SIDE or w < MIN_FRAME_SIDE:
        return f"is too small ({h}x{w}, HxW); need at least {MIN_FRAME_SIDE}x{MIN_FRAME_SIDE} pixels"
    return None


def _box_values(box_xywh: Any) -> np.ndarray:
    """The box as float64[4], or ValueError saying what was passed instead of 4 real numbers."""
    bad = ValueError(f"box must be 4 numbers (x, y, w, h), got {describe(box_xywh)}")
    if box_xywh is None or isinstance(box_xywh, (str, bytes, dict, set)):
        raise bad
    try:
        raw = np.asarray(box_xywh)
        if raw.dtype.kind in "iuf":
            box = raw.astype(np.float64)
        elif raw.dtype.kind == "O" and not any(v is None or isinstance(v, (str, bytes)) for v in raw.flat):
            box = np.array([float(v) for v in raw.flat], np.float64).reshape(raw.shape)   # e.g. Fractions
        else:                                                          # strings, booleans, complex, None
            raise bad
    except (TypeError, ValueError, OverflowError):
        raise bad from None
    if box.size == 4 and box.shape != (4,):      # [[x, y], [w, h]] or [[x1, y1], [x2, y2]]? never guessed
        raise ValueError(f"box must be 4 numbers (x, y, w, h) of shape (4,), got shape {box.shape}: "
                         f"{describe(box_xywh)}; pass the four values in one row, e.g. np.ravel(box) if it "
                         f"holds x, y, w, h")
    if box.shape != (4,):
        values = "1 value" if box.size == 1 else f"{box.size} values"
        raise ValueError(f"box must be 4 numbers (x, y, w, h), got {values}: {describe(box_xywh)}")
    return box


def check_box(box_xywh: Any, frame_hw: Sequence[int]) -> np.ndarray:
    """Validate an (x, y, w, h) box, 0-based pixels, against the frame size; returns float32[4].
    Raises ValueError for anything but 4 real numbers of shape (4,), non-finite values (also after the cast to
    float32), w or h <= 0, or a box wholly outside the frame. Boxes touching or crossing the border,
    tiny ones and ones larger than the frame are fine."""
    box = _box_values(box_xywh)
    if not np.all(np.isfinite(box)):
        raise ValueError(f"box has non-finite values: {box.tolist()}")
    if np.any(np.abs(box) > _F32_MAX):
        raise ValueError(f"box values must fit in float32 (|v| <= {_F32_MAX:.3g}), got {box.tolist()}")
    box = box.astype(np.float32)           # the checks below see the values the tracker will get
    x, y, w, h = (float(v) for v in box)
    if w <= 0 or h <= 0:
        raise ValueError(f"box width and height must be > 0, got w={w:g}, h={h:g}")
    H, W = frame_hw
    if x >= W or y >= H or x + w <= 0 or y + h <= 0:
        raise ValueError(f"box (x={x:g}, y={y:g}, w={w:g}, h={h:g}) lies wholly outside the {W}x{H} frame")
    return box


def as_rgb_uint8(frame_bgr_or_grey: Any, what: str = "frame") -> np.ndarray:
    """OpenCV-style frame (BGR uint8[H, W, 3], BGRA [H, W, 4], or grey [H, W] / [H, W, 1])
    -> RGB uint8[H, W, 3]. Sizes are checked by `check_frame` afterwards."""
    if getattr(frame_bgr_or_grey, "shape", None) is None or getattr(frame_bgr_or_grey, "dtype", None) is None:
        raise _not_an_array(frame_bgr_or_grey, what)
    f = np.asarray(frame_bgr_or_grey)
    if f.ndim == 3 and f.shape[2] == 1:
        f = f[..., 0]
    if f.ndim not in (2, 3) or (f.ndim == 3 and f.shape[2] not in (3, 4)):
        raise ValueError(f"{what} must be [H, W], [H, W, 1], [H, W, 3] or [H, W, 4] (grey, BGR or BGRA), "
                         f"got shape {f.shape}")
    if f.dtype != np.uint8:
        raise ValueError(f"{what} must have dtype uint8 (0..255), got {f.dtype}{_dtype_hint(f.dtype)}")
    if f.ndim == 2:
        return np.repeat(f[..., None], 3, axis=-1)
    return np.ascontiguousarray(f[:, :, 2::-1])
