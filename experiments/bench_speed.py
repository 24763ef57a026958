"""How many frames per second does the jitted step run here, beside OpenCV's CSRT and KCF when available?

    python experiments/bench_speed.py [--frames 60] [--repeats 5] [--trackers staple,ours] [--json OUT.json]
                                      [--frame-sizes 640x360,1280x720] [--targets 40,100] [--opencv CSRT,KCF]

(Run it with PYTHONPATH set to the checkout to time: the script's folder, not the working directory,
is first on sys.path, so an installed jaxstaple would be timed otherwise; the header line prints
which one was imported.)

Frames are preloaded (synthetic, deterministic); each figure is the median over `repeats` runs of
`frames` steps after a warm-up, timed with the result blocked on. Ratios are measured in the same run.
--json writes the figures: rows [{frame_hw: [h, w], target_px, fps: {tracker: frames/s},
ratio_to_first: {tracker: fps of the first jaxstaple tracker / its fps}}] (OpenCV's as opencv_csrt, opencv_kcf).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import time

import cv2
import jax
import numpy as np
from doc_tables import run_info

import jaxstaple as js
from jaxstaple.io.synthetic import make_sequence


def _time(fn, repeats):
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


def bench_jax(tracker, frames, box, repeats):
    state = tracker.init(frames[0], box)
    jax.block_until_ready(tracker.step(state, frames[1]))   # compile + warm-up

    def run():
        s = state
        for f in frames[1:]:
            s, out = tracker.step(s, f)
        jax.block_until_ready(out.box_xywh)
    return (len(frames) - 1) / _time(run, repeats)


def bench_cv(factory, frames, box, repeats):
    bgr = [np.ascontiguousarray(f[..., ::-1]) for f in frames]

    def run():
        trk = factory()
        trk.init(bgr[0], tuple(int(v) for v in box))
        for f in bgr[1:]:
            trk.update(f)
    return (len(frames) - 1) / _time(run, repeats)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--trackers", default="staple", help="comma-separated jaxstaple presets")
    ap.add_argument("--json", help="write the figures to this JSON file")
    ap.add_argument("--frame-sizes", default="640x360,1280x720", help="comma-separated WxH frame sizes")
    ap.add_argument("--targets", default="40,100", help="comma-separated square target sides in px")
    ap.add_argument("--opencv", default="CSRT,KCF", help="comma-separated OpenCV trackers ('' for none)")
    args = ap.parse_args(argv)
    rows = []
    cv_factories = {}
    for name in (n.strip() for n in args.opencv.split(",") if n.strip()):
        f = getattr(cv2, f"Tracker{name}_create", None) or getattr(getattr(cv2, "legacy", None), f"Tracker{name}_create", None)
        if f is not None:
            cv_factories[name] = f
    print(f"jaxstaple from {pathlib.Path(js.__file__).parent}")
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}, opencv {cv2.__version__}"
          f"{'' if cv_factories else ' (no contrib: CSRT/KCF skipped; pip install opencv-contrib-python-headless)'}")
    print(f"{'frame':>9} {'target':>6} {'tracker':>12} {'fps':>8} {'ratio':>24}")
    sizes = [tuple(int(v) for v in reversed(wh.lower().split("x"))) for wh in args.frame_sizes.split(",")]
    for frame_hw in sizes:
        for side in (int(v) for v in args.targets.split(",")):
            seq = make_sequence(args.frames, frame_hw, (side, side), seed=3)
            box = seq.boxes_xywh[0]
            results = {}
            for name in args.trackers.split(","):
                results[name] = bench_jax(js.make_tracker(js.configs.by_name(name)), seq.frames, box, args.repeats)
            for name, fac in cv_factories.items():
                results["opencv_" + name.lower()] = bench_cv(fac, seq.frames, box, args.repeats)
            base = results[args.trackers.split(",")[0]]
            for name, fps in results.items():
                first = args.trackers.split(",")[0]
                ratio = "" if name == first else f"{first} / {name} = {base / fps:.2f}x"
                print(f"{frame_hw[1]:>4}x{frame_hw[0]:<4} {side:>4}px {name:>12} {fps:8.1f} {ratio:>24}", flush=True)
            rows.append({"frame_hw": list(frame_hw), "target_px": side, "fps": results,
                         "ratio_to_first": {n: base / fps for n, fps in results.items() if n != first}})
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"kind": "bench_speed", **run_info(argv, note="preloaded synthetic frames, compile excluded, median of --repeats"),
             "frames": args.frames, "repeats": args.repeats, "trackers": args.trackers.split(","),
             "opencv": cv2.__version__, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
