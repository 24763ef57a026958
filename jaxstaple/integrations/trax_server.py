"""`jaxstaple-trax`: jaxstaple as a TraX server, so the VOT toolkit (`vot evaluate`) runs it.

    pip install 'jaxstaple[trax]'          # vot-trax, the TraX reference implementation's Python wrapper
    jaxstaple-trax --tracker ours [--set fixed_area=4096]

trackers.ini of a VOT workspace:

    [jaxstaple]
    label = jaxstaple
    protocol = trax
    command = jaxstaple-trax --tracker ours

The VOT toolkit starts the command with the TraX streams on its stdin/stdout (or a socket named by
TRAX_SOCKET; the library picks it up). The server offers rectangle and polygon regions and path or
memory images (colour channel). On `initialize` it reads the frame (cv2, BGR -> RGB; a memory image
as it comes), takes the region's box (a polygon: its axis-aligned min/max box, as the `vot` dataset
loader does) in VOT's 0-based pixel coordinates, and starts a jaxstaple tracker; on `frame` it
steps and replies with the rectangle. A supervised experiment re-initialises with a new
`initialize` request, which starts a fresh tracker. Logs go to stderr (the protocol's stream is
stdout; the TraX parser skips anything that is not a message).
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

__all__ = ["main", "region_to_box", "JaxstapleTraxTracker"]


def region_to_box(region) -> np.ndarray:
    """(x, y, w, h) of a TraX Rectangle (its bounds) or Polygon (min/max of its points), float64[4]."""
    from trax.region import Region
    if region.type == Region.RECTANGLE:
        return np.asarray(region.bounds(), dtype=np.float64)
    if region.type == Region.POLYGON:
        pts = np.asarray([region.get(i) for i in range(region.size())], dtype=np.float64)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])
    raise ValueError(f"unsupported TraX region type {region.type!r} (rectangle or polygon)")


def _frame(images) -> np.ndarray:
    """uint8[H, W, 3] RGB of the colour image of a TraX request (a path or a memory image)."""
    from trax.image import Image, ImageChannel
    image = images.get(ImageChannel.COLOR)
    if image is None:
        raise ValueError("the TraX request has no colour image")
    if image.type() == Image.PATH:
        import cv2
        path = image.path()
        bgr = cv2.imread(path, cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"cannot read the frame {path}")
        return np.ascontiguousarray(bgr[..., ::-1])
    if image.type() == Image.MEMORY:
        arr = image.array()
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[..., 0]
        if arr.ndim == 2:
            arr = np.repeat(arr[..., None], 3, axis=-1)
        return np.ascontiguousarray(arr.astype(np.uint8))
    raise ValueError(f"unsupported TraX image type {image.type()!r} (path or memory)")


class JaxstapleTraxTracker:
    """One jaxstaple tracker per initialisation: `initialize(frame, box)`, `frame(frame) -> box`."""

    def __init__(self, config):
        self.config = config
        self._tracker = None
        self._state = None

    def initialize(self, rgb: np.ndarray, box) -> np.ndarray:
        from ..api import make_tracker
        from ..core.geometry import geometry_for
        from ..io.validation import check_box
        b = check_box(np.asarray(box, dtype=np.float64), rgb.shape[:2])
        self._tracker = make_tracker(self.config, geometry_for(self.config, b, rgb.shape[:2]))
        self._state = self._tracker.init(rgb, b)
        return np.asarray(b, dtype=np.float64)

    def frame(self, rgb: np.ndarray) -> np.ndarray:
        if self._state is None:
            raise RuntimeError("a TraX frame request before initialize")
        self._state, out = self._tracker.step(self._state, rgb)
        return np.asarray(out.box_xywh, dtype=np.float64)


def _parse_sets(values) -> dict:
    """--set key=value (value as JSON when it parses: numbers, true/false; else the string)."""
    out = {}
    for item in values or ():
        if "=" not in item:
            raise SystemExit(f"jaxstaple-trax: error: --set takes key=value, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def main(argv=None) -> int:
    """Serve one TraX session until the client quits; 0 on a normal end, 1 after an error (reported
    to the client as the quit reason and on stderr)."""
    import dataclasses

    parser = argparse.ArgumentParser(prog="jaxstaple-trax", description=__doc__.split("\n\n")[0])
    parser.add_argument("--tracker", default="staple", help="a jaxstaple preset (staple, ours, ...)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a StapleConfig field (repeatable), e.g. --set fixed_area=4096")
    parser.add_argument("--log", default=None, help="a file for the TraX library's log")
    args = parser.parse_args(argv)

    from .. import configs
    try:
        config = configs.by_name(args.tracker)
        overrides = _parse_sets(args.set)
        if overrides:
            config = dataclasses.replace(config, **overrides)
    except (ValueError, TypeError) as exc:
        print(f"jaxstaple-trax: error: {exc}", file=sys.stderr)
        return 2

    try:
        from trax import TraxStatus
        from trax.image import Image
        from trax.region import Rectangle, Region
        from trax.server import Server
    except ImportError:
        print("jaxstaple-trax: error: the TraX bindings are missing: pip install 'jaxstaple[trax]' (vot-trax)",
              file=sys.stderr)
        return 2

    tracker = JaxstapleTraxTracker(config)
    server = Server([Region.RECTANGLE, Region.POLYGON], [Image.PATH, Image.MEMORY],
                    tracker_name=f"jaxstaple-{args.tracker}", tracker_family="jaxstaple",
                    log=args.log if args.log else False)
    try:
        while True:
            request = server.wait()
            if request.type == TraxStatus.QUIT:
                break
            rgb = _frame(request.image)
            if request.type == TraxStatus.INITIALIZE:
                if not request.objects:
                    raise ValueError("initialize request without a region")
                box = tracker.initialize(rgb, region_to_box(request.objects[0][0]))
            elif request.type == TraxStatus.FRAME:
                box = tracker.frame(rgb)
            else:
                continue
            x, y, w, h = (float(v) for v in box)
            server.status([(Rectangle.create(x, y, w, h), {})])
    except Exception as exc:          # tell the client why, then stop
        print(f"jaxstaple-trax: error: {exc}", file=sys.stderr)
        try:
            server.quit(reason=str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        except Exception:
            pass
        return 1
    try:
        server.quit()
    except Exception:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
