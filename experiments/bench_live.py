"""Does the tracker keep up with a live source? A local video played at its own frame rate through the live
path (`io.live`: the reader thread of `jaxstaple track --realtime`), for staple, ours and OpenCV's CSRT / KCF
in the same harness: latency (capture -> box) p50 / p99, frames dropped, CPU cores used.

    python experiments/bench_live.py [--seconds 4] [--fps 30,60] [--frame-sizes 640x360,1280x720]
                                     [--trackers staple,ours] [--opencv CSRT,KCF] [--target 40] [--json OUT.json]

(Run it with PYTHONPATH set to the checkout to time; CSRT and KCF need opencv-contrib (the README,
"Baselines"), e.g. `pip install --target /tmp/cvcontrib opencv-contrib-python-headless==<the same version>`
and PYTHONPATH=/tmp/cvcontrib:.; without it they are skipped, and the header line says why.)

For each frame size a synthetic video (a target moving over a textured background, `io.synthetic`) is
written with cv2.VideoWriter (MJPG) into a temporary folder, `--seconds` long at each rate. Each row opens
it as `file://` (`io.live.open_live`: opened once, decoded on the reader thread) in a real-time `Feed`
paced at the row's rate from when the tracker is ready (its init and the step's compile are not in the
row), and runs `io.live.follow`, the loop of `jaxstaple.track_stream` and `jaxstaple track`, with the
tracker: jaxstaple's Tracker, or an OpenCV tracker behind the same init / step. Latency: from the frame's
capture (the reader stamps it when the frame is due) to its box on the host; frames 1.. (frame 0 is the
initialisation). Dropped: frames replaced in the newest-frame slot while the step was busy. CPU cores: the
process's CPU time (every thread: the decoder, XLA's pool) over the row's wall time.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import pathlib
import tempfile
import time
from typing import NamedTuple

import cv2
import numpy as np
from doc_tables import run_info

import jaxstaple as js
from jaxstaple.core.geometry import geometry_for
from jaxstaple.io import live
from jaxstaple.io.synthetic import make_sequence


class _CvOut(NamedTuple):
    box_xywh: np.ndarray
    reliable: np.ndarray


class CvAdapter:
    """An OpenCV tracker (cv2.TrackerCSRT_create, ...) behind `io.live.follow`'s init(frame, box) / step(state,
    frame) on RGB frames, so it runs in the same harness as jaxstaple's; reliable is update's ok."""

    def __init__(self, factory):
        self._tracker = factory()

    def init(self, frame, box):
        self._tracker.init(np.ascontiguousarray(frame[..., ::-1]), tuple(int(round(float(v))) for v in box))
        return None

    def step(self, state, frame):
        ok, rect = self._tracker.update(np.ascontiguousarray(frame[..., ::-1]))
        return state, _CvOut(np.asarray(rect, np.float32), np.asarray(bool(ok)))


def opencv_factories(names: list[str]) -> tuple[dict, str]:
    """({name: constructor}, why those missing are missing)."""
    found = {}
    for name in names:
        for module in (cv2, getattr(cv2, "legacy", None)):
            f = getattr(module, f"Tracker{name}_create", None) if module is not None else None
            if f is not None:
                found[name] = f
                break
    missing = [n for n in names if n not in found]
    why = (f"; {', '.join(missing)} skipped: this cv2 ({cv2.__version__}, {cv2.__file__}) has no Tracker<NAME>_create "
           f"(they need opencv-contrib-python-headless: README, 'Baselines')") if missing else ""
    return found, why


def write_video(path: pathlib.Path, frame_hw: tuple[int, int], n: int, fps: float, target: int) -> np.ndarray:
    """An MJPG video of a synthetic sequence; returns its first box."""
    seq = make_sequence(n, frame_hw, (target, target), seed=5, speed=2.0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (frame_hw[1], frame_hw[0]))
    if not writer.isOpened():
        raise SystemExit(f"cv2.VideoWriter cannot write {path} (MJPG)")
    for f in seq.frames:
        writer.write(np.ascontiguousarray(f[..., ::-1]))
    writer.release()
    return seq.boxes_xywh[0]


def run_row(video: pathlib.Path, fps: float, make_tracker, box: np.ndarray, warm_up: bool) -> dict:
    """One tracker through `video` played at `fps`: latency p50 / p99 (ms), tracked, dropped, CPU cores."""
    feed = live.Feed(live.open_live(video.resolve().as_uri()), realtime=True, stall_timeout=30.0, pace_fps=fps)
    clock: dict[str, float] = {}

    def ready():
        feed.settle()
        clock["wall"], clock["cpu"] = time.perf_counter(), time.process_time()
    latencies = []
    first = next(feed)
    tracker = make_tracker(first.image)
    for r in live.follow(tracker, itertools.chain([first], feed), box, ready=ready, warm_up=warm_up):
        if r.output is not None:
            latencies.append(r.latency_ms)
    wall, cpu = time.perf_counter() - clock["wall"], time.process_time() - clock["cpu"]
    feed.close()
    p50, p99 = np.percentile(latencies, [50, 99]) if latencies else (float("nan"), float("nan"))
    return {"latency_p50_ms": round(float(p50), 2), "latency_p99_ms": round(float(p99), 2),
            "latency_max_ms": round(float(max(latencies, default=float("nan"))), 2), "tracked": len(latencies) + 1,
            "dropped": feed.dropped, "produced": feed.produced, "cpu_cores": round(cpu / wall, 2) if wall > 0 else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="length of each row's video (default 4 s)")
    ap.add_argument("--fps", default="30,60", help="comma-separated source rates")
    ap.add_argument("--frame-sizes", default="640x360,1280x720", help="comma-separated WxH frame sizes")
    ap.add_argument("--trackers", default="staple,ours", help="comma-separated jaxstaple presets")
    ap.add_argument("--opencv", default="CSRT,KCF", help="comma-separated OpenCV trackers ('' for none)")
    ap.add_argument("--target", type=int, default=40, help="square target side in px (default 40)")
    ap.add_argument("--json", help="write the rows to this JSON file")
    args = ap.parse_args(argv)
    rates = [float(v) for v in args.fps.split(",")]
    sizes = [tuple(int(v) for v in reversed(wh.lower().split("x"))) for wh in args.frame_sizes.split(",")]
    presets = [n.strip() for n in args.trackers.split(",") if n.strip()]
    factories, why = opencv_factories([n.strip() for n in args.opencv.split(",") if n.strip()])
    import jax
    print(f"jaxstaple from {pathlib.Path(js.__file__).parent}; jax {jax.__version__} on {jax.devices()[0].platform}, "
          f"opencv {cv2.__version__}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}{why}")
    print(f"{'frame':>9} {'fps':>4} {'tracker':>12} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'tracked':>7} "
          f"{'dropped':>7} {'cores':>5}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_live.") as tmp:
        for frame_hw in sizes:
            for fps in rates:
                video = pathlib.Path(tmp) / f"{frame_hw[1]}x{frame_hw[0]}_{fps:g}.avi"
                box = write_video(video, frame_hw, max(2, int(round(args.seconds * fps))), fps, args.target)
                trackers = {}
                for name in presets:
                    cfg = js.configs.by_name(name)
                    trackers[name] = (lambda image, cfg=cfg: js.make_tracker(cfg, geometry_for(cfg, box, image.shape[:2])),
                                      True)
                for name, factory in factories.items():
                    trackers[f"opencv_{name.lower()}"] = (lambda image, factory=factory: CvAdapter(factory), False)
                for name, (make, warm) in trackers.items():
                    row = {"frame_hw": list(frame_hw), "fps": fps, "tracker": name,
                           **run_row(video, fps, make, box, warm)}
                    rows.append(row)
                    print(f"{frame_hw[1]:>4}x{frame_hw[0]:<4} {fps:>4g} {name:>12} {row['latency_p50_ms']:7.1f} "
                          f"{row['latency_p99_ms']:7.1f} {row['latency_max_ms']:7.1f} {row['tracked']:>7} "
                          f"{row['dropped']:>7} {row['cpu_cores']:>5}", flush=True)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"kind": "bench_live", **run_info(argv, note="a local video paced at its rate through io.live's real-time "
                                                         "reader; compile excluded"),
             "seconds": args.seconds, "opencv": cv2.__version__, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
