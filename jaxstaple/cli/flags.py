"""The values of the CLI's flags: argparse `type`s for the numeric flags, and `parse_box` for --box."""
from __future__ import annotations

import argparse
import re
from collections.abc import Callable

import numpy as np

from ..io.errors import UserError

__all__ = ["parse_box", "positive_int", "demo_frames", "procs_flag", "seconds_flag", "fps_flag"]

_BOX_SEPARATORS = re.compile(r"[,\s]+")


def parse_box(text: str) -> np.ndarray:
    """float32[4] (x, y, w, h) from 'x,y,w,h' (commas and/or spaces; negative values allowed)."""
    tokens = [t for t in _BOX_SEPARATORS.split(str(text).strip()) if t]
    try:
        vals = [float(v) for v in tokens]
    except ValueError:
        raise UserError(f"--box must be x,y,w,h: four numbers separated by commas, got {text!r}") from None
    if len(vals) != 4:
        raise UserError(f"--box must be x,y,w,h: four numbers separated by commas, got {len(vals)} value"
                        f"{'' if len(vals) == 1 else 's'} in {text!r}")
    if not all(np.isfinite(vals)):
        raise UserError(f"--box values must be finite, got {text!r}")
    limit = float(np.finfo(np.float32).max)
    if any(abs(v) > limit for v in vals):     # the cast would overflow to inf (with a numpy warning)
        raise UserError(f"--box values must fit in float32 (|v| <= {limit:.3g}), got {text!r}")
    return np.asarray(vals, np.float32)


def _int_flag(minimum: int, kind: str, why: str = "") -> Callable[[str], int]:
    """An argparse `type` for an integer >= `minimum`; argparse names the flag ('argument --workers: must
    be ...'), `kind` says what is wanted ('a positive integer'), `why` why the minimum is what it is."""
    def parse(text: str) -> int:
        try:
            value = int(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be {kind} (>= {minimum}{why}), got {value}")
        return value
    return parse


positive_int = _int_flag(1, "a positive integer")
# demo's --frames: the first frame only initialises the tracker
demo_frames = _int_flag(2, "an integer", ": the first frame only initialises")


def procs_flag(text: str) -> str:
    """--procs: 'auto' or an integer >= 1 (kept as text: the runner resolves 'auto')."""
    if str(text).strip().lower() == "auto":
        return "auto"
    try:
        return str(positive_int(text))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"must be a positive integer or 'auto', got {text!r}") from None



def _positive_number(kind: str) -> Callable[[str], float]:
    """An argparse `type` for a finite number > 0."""
    def parse(text: str) -> float:
        try:
            value = float(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        if not (value > 0 and value < float("inf")):
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}")
        return value
    return parse


def seconds_flag(text: str) -> float:
    """--stall-timeout: seconds without a frame before a live source counts as stopped; 0: wait for ever (the
    one check of `io.live.stall_timeout_of`, which `jaxstaple.track_stream` runs too)."""
    from ..io.live import stall_timeout_of
    try:
        return stall_timeout_of(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
# --source-fps: the rate a file, folder or glob is played at under --realtime
fps_flag = _positive_number("a number of frames per second > 0")
