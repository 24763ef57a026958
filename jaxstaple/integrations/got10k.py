"""A got10k `Tracker` (the got-10k toolkit's interface: `init(image, box)`, `update(image) -> box`).

    from got10k.experiments import ExperimentGOT10k
    from jaxstaple.integrations.got10k import Got10kTracker

    tracker = Got10kTracker("staple")                 # any jaxstaple preset name, or config=StapleConfig
    ExperimentGOT10k("data/GOT-10k", subset="val").run(tracker)

got10k's `Tracker.track(img_files, box)` calls `init(image, box)` on frame 0 and `update(image)` after
it, keeping the boxes as given and returned; Got10kTracker's own `track` (used with or without the
package) decodes the frame files with io/frames.py, the decoder of `track` and `eval` (Exif
orientation, the damaged-frame checks; the same pixels as got10k's PIL otherwise), not with PIL.
Those boxes are (x, y, w, h) in the dataset's own convention (got10k passes its annotation rows
unchanged). The default, `one_based=False`, takes them as they are: right for GOT-10k (the toolkit's
own benchmark), VOT and TrackingNet, whose boxes are 0-based. Pass `one_based=True` for got10k's
ExperimentOTB / ExperimentUAV123 / DTB70 / NfS / TColor128 runs, whose MATLAB boxes are 1-based
(x and y minus 1 on the way in, plus 1 on the way out, as jaxstaple's loaders do).

Images given to init / update may be frame file paths (decoded as above), PIL images (any mode;
converted to RGB) or uint8 arrays [H, W, 3] RGB. One jaxstaple
Tracker per sequence (its geometry comes from the first box); the compiled programs are shared by
every sequence of the same geometry. With the got10k package installed the class derives from
`got10k.trackers.Tracker` (its experiments accept it); `track` is the class's own either way.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..api import Tracker
    from ..core.config import StapleConfig

ImageLike = Any     # what init / update take: a frame file path, a PIL image or an RGB array

__all__ = ["Got10kTracker"]

try:  # the toolkit is optional: the adapter works without it
    from got10k.trackers import Tracker as _Base
except Exception:  # pragma: no cover - exercised only where got10k is missing
    _Base = None


def _timed_track(tracker: Any, img_files: Sequence[Any], box: Any, load: Callable[[Any], ImageLike],
                 shown: Callable[[ImageLike, np.ndarray], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """got10k's `Tracker.track` loop: (boxes float64[T, 4], times float64[T]) for the frame files, `load(file)`
    decoding each, `init` on frame 0 and `update` after it, each call timed; `shown(image, box)` per frame."""
    boxes = np.zeros((len(img_files), 4))
    boxes[0] = box
    times = np.zeros(len(img_files))
    for f, img_file in enumerate(img_files):
        image = load(img_file)
        start = time.time()
        if f == 0:
            tracker.init(image, box)
        else:
            boxes[f, :] = tracker.update(image)
        times[f] = time.time() - start
        if shown is not None:
            shown(image, boxes[f, :])
    return boxes, times


class _FallbackBase:
    """got10k.trackers.Tracker's documented contract, for use without the package (its `track` opens
    frames with PIL, as got10k's does; Got10kTracker's own `track` replaces it, with or without got10k)."""

    def __init__(self, name: str, is_deterministic: bool = False):
        self.name = name
        self.is_deterministic = is_deterministic

    def track(self, img_files: Sequence[Any], box: Any, visualize: bool = False) -> tuple[np.ndarray, np.ndarray]:
        from PIL import Image
        return _timed_track(self, img_files, box, lambda f: Image.open(f).convert("RGB"))


def _rgb(image: ImageLike, accept_damaged: bool = False) -> np.ndarray:
    """uint8[H, W, 3] RGB of a frame file (decoded by io.frames, as `track` and `eval` decode one), a PIL
    image (any mode) or an RGB array."""
    if isinstance(image, (str, os.PathLike)):
        from ..io.frames import decode_frame
        return decode_frame(image, accept_damaged=accept_damaged)[0]
    if hasattr(image, "convert") and hasattr(image, "mode"):
        if image.mode != "RGB":
            image = image.convert("RGB")
        return np.asarray(image, dtype=np.uint8)
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = np.repeat(arr[..., None], 3, axis=-1)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise ValueError(f"image must be a PIL image or uint8[H, W, 3] RGB, got shape {arr.shape}")
    return arr.astype(np.uint8, copy=False)


if TYPE_CHECKING:
    _TrackerBase = _FallbackBase
else:
    _TrackerBase = _Base or _FallbackBase


class Got10kTracker(_TrackerBase):
    """jaxstaple behind got10k's Tracker interface.

    Args:
      tracker: a jaxstaple preset name (`configs.by_name`: 'staple', 'ours', ...), ignored with `config`.
      name: the tracker's name in got10k's result folders (default: the preset name).
      config: a StapleConfig to use instead of a preset.
      one_based: the boxes' convention (see the module docstring); default False (GOT-10k's 0-based boxes).
      config_overrides: {field: value} applied to the preset (dataclasses.replace).
      accept_damaged: track damaged frame files (cut short, corrupt data) instead of raising FrameError
        (`track` and frame paths only; as `--accept-damaged-frames`).
    """

    def __init__(self, tracker: str = "staple", name: str | None = None, *, config: StapleConfig | None = None,
                 one_based: bool = False, config_overrides: dict[str, Any] | None = None, accept_damaged: bool = False):
        import dataclasses

        from .. import configs
        if config is None:
            config = configs.by_name(tracker)
        if config_overrides:
            config = dataclasses.replace(config, **dict(config_overrides))
        # the trackers draw from a fixed PRNG key: the same frames give the same boxes
        super().__init__(name=name or tracker, is_deterministic=True)
        self.config = config
        self.one_based = bool(one_based)
        self.accept_damaged = bool(accept_damaged)
        self._tracker: Tracker | None = None
        self._state: Any = None
        self.last_output: Any = None

    def _offset(self) -> float:
        return 1.0 if self.one_based else 0.0

    def init(self, image: ImageLike, box: Any) -> None:
        """Start on `image` (PIL or RGB array) at `box` (x, y, w, h) in the dataset's convention."""
        from ..api import make_tracker
        from ..core.geometry import geometry_for
        from ..io.validation import check_box
        rgb = _rgb(image, self.accept_damaged)
        b = np.asarray(box, dtype=np.float64)
        if b.shape != (4,):     # a 2x2 array is no box (never flattened into x, y, w, h)
            raise ValueError(f"box must be (x, y, w, h), got {np.asarray(box).shape}")
        b = b - np.array([self._offset(), self._offset(), 0.0, 0.0])
        b = check_box(b, rgb.shape[:2])
        tracker = make_tracker(self.config, geometry_for(self.config, b, rgb.shape[:2]))
        self._tracker = tracker
        self._state = tracker.init(rgb, b)

    def update(self, image: ImageLike) -> np.ndarray:
        """The box of the next frame: float64[4] (x, y, w, h) in the dataset's convention."""
        if self._state is None or self._tracker is None:
            raise RuntimeError("Got10kTracker.update called before init")
        self._state, out = self._tracker.step(self._state, _rgb(image, self.accept_damaged))
        self.last_output = out
        box = np.asarray(out.box_xywh, dtype=np.float64).copy()
        box[:2] += self._offset()
        return box

    def track(self, img_files: Sequence[Any], box: Any, visualize: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """got10k's `Tracker.track` contract: (boxes float64[T, 4], times float64[T]) for the frame files
        `img_files` from `box` on frame 0. The frames are decoded by io.frames, the decoder of `track` and
        `eval` (a damaged frame raises FrameError unless accept_damaged), not by PIL."""
        shown: Callable[[ImageLike, np.ndarray], None] | None = None
        if visualize and _Base is not None:
            from got10k.utils.viz import show_frame
            from PIL import Image as PILImage

            def show(image: ImageLike, box_xywh: np.ndarray) -> None:
                show_frame(PILImage.fromarray(image), box_xywh)
            shown = show
        return _timed_track(self, img_files, box, lambda f: _rgb(os.fspath(f), self.accept_damaged), shown)
