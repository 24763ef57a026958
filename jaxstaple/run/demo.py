"""`jaxstaple demo`: track a built-in synthetic sequence, score it and write what it drew.

    result = run_demo("staple", 120, "jaxstaple-demo", jaxstaple.track)

Writes OUT/demo.mp4 (every frame, the box and the ground truth), OUT/demo.png (a montage) and
OUT/boxes.txt (one 'x,y,w,h' line per frame, '%.3f'), each through the write guard (`io.outputs`):
only files jaxstaple wrote are replaced, checked before any tracking.
"""
from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..io.errors import UserError

if TYPE_CHECKING:
    from ..core.config import StapleConfig
    from ..io.outputs import StrPath
    from ..io.synthetic import SyntheticSequence

__all__ = ["run_demo", "DemoResult", "DEMO_MAX_FRAMES", "DEMO_FRAME_HW"]

# the synthetic frames are made in memory: 230 KB each
DEMO_MAX_FRAMES = 5000
DEMO_FRAME_HW = (240, 320)
_FILES = ("demo.mp4", "demo.png", "boxes.txt")


@dataclasses.dataclass(frozen=True)
class DemoResult:
    """What a demo run measured and wrote: frames tracked, precision@20px and success AUC against the
    synthetic ground truth, seconds (compilation included) and the files, in `_FILES` order."""

    frames: int
    precision: float
    auc: float
    seconds: float
    files: tuple[pathlib.Path, ...]


def run_demo(tracker: str, frames: int, out: StrPath, track: Callable[[StapleConfig, np.ndarray, np.ndarray], np.ndarray],
             color_names: str | None = None) -> DemoResult:
    """Track the synthetic sequence of `frames` frames with the preset `tracker` through
    `track(config, frames, box)` (`jaxstaple.track`: the run layer does not import the API layer) and
    write its files under OUT. UserError for a frame count outside [2, DEMO_MAX_FRAMES] or an OUT that
    cannot be written, before any tracking."""
    from ..io import outputs
    from ..io.staging import writable_folder
    from ..io.synthetic import make_sequence
    from ..scoring import metrics
    from .track import preset_config
    if frames < 2:
        raise UserError(f"--frames must be at least 2 (the first frame only initialises), got {frames}")
    if frames > DEMO_MAX_FRAMES:
        raise UserError(f"--frames must be at most {DEMO_MAX_FRAMES:,} (the demo's frames are made in memory, "
                        f"230 KB each), got {frames:,}")
    out_dir = writable_folder(out, "--out")
    for name in _FILES:     # before tracking; only files the record names
        outputs.check_replaceable(out_dir / name, "--out", kind=None, elsewhere="name another --out")
    seq = make_sequence(frames, DEMO_FRAME_HW, (36, 30), seed=7, speed=3.0, zoom_per_frame=1.003)
    cfg = preset_config(tracker, color_names)
    t0 = time.perf_counter()
    boxes = track(cfg, seq.frames, seq.boxes_xywh[0])
    elapsed = time.perf_counter() - t0
    score = metrics.evaluate_sequence(boxes, seq.boxes_xywh, "synthetic")
    _write_files(out_dir, seq, boxes)
    return DemoResult(len(seq.frames), float(score.precision), float(score.auc), elapsed,
                      tuple(out_dir / name for name in _FILES))


def _write_files(out_dir: pathlib.Path, seq: SyntheticSequence, boxes: np.ndarray) -> None:
    """demo.mp4 and demo.png (boxes f32[T, 4] and the ground truth drawn on every frame), then boxes.txt,
    each through the write guard (io.outputs)."""
    from ..io import outputs
    from ..io.render import Renderer
    for path in (out_dir / "demo.mp4", out_dir / "demo.png"):
        staged = outputs.StagedFile(path, "--out", kind=None, elsewhere="name another --out")
        try:
            r = Renderer(staged.temp, shown=path)
            for f, b, g in zip(seq.frames, boxes, seq.boxes_xywh):
                r.add(f, b, g)
            r.close()
            staged.commit()
        finally:
            staged.discard()
    text = "".join("%.3f,%.3f,%.3f,%.3f\n" % tuple(b) for b in boxes)      # np.savetxt's bytes
    outputs.write_text(out_dir / "boxes.txt", text, "--out", kind=None, elsewhere="name another --out")
