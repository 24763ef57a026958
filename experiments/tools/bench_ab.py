"""Old vs new checkout in ONE process, interleaved, beside OpenCV KCF: frames/s and ratios.

    PYTHONPATH=.:/path/to/cv2 python experiments/tools/bench_ab.py OLD_CHECKOUT [--trackers staple,ours]
        [--targets 40,100] [--frame-hw 720,1280] [--frames 40] [--repeats 9]

OLD_CHECKOUT is a folder holding an older `jaxstaple/` package (e.g. `git archive REV jaxstaple | tar -x -C DIR`);
it is imported as `jaxstaple_old` (the package imports itself relatively). Every repeat runs each
(version, tracker) over the same preloaded frames and KCF once, in turn, so machine load hits all alike;
figures are medians over the repeats, ratios are of those medians. Besides wall-clock frames/s it reports
CPU time per frame (time.process_time, all threads), less sensitive to other processes on a loaded machine.
"""
from __future__ import annotations

import argparse
import importlib.util
import pathlib
import statistics
import sys
import time

import cv2
import jax
import numpy as np

import jaxstaple as js
from jaxstaple.io.synthetic import make_sequence


def load_as(alias: str, package_dir: pathlib.Path):
    spec = importlib.util.spec_from_file_location(alias, package_dir / "__init__.py",
                                                  submodule_search_locations=[str(package_dir)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[alias] = module
    spec.loader.exec_module(module)
    return module


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("--trackers", default="staple,ours")
    ap.add_argument("--targets", default="40,100")
    ap.add_argument("--frame-hw", default="720,1280")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args(argv)
    old = load_as("jaxstaple_old", pathlib.Path(args.old) / "jaxstaple")
    print(f"new: {pathlib.Path(js.__file__).parent}  old: {pathlib.Path(old.__file__).parent}")
    kcf = getattr(cv2, "TrackerKCF_create", None) or cv2.legacy.TrackerKCF_create
    frame_hw = tuple(int(v) for v in args.frame_hw.split(","))
    for side in (int(v) for v in args.targets.split(",")):
        seq = make_sequence(args.frames + 1, frame_hw, (side, side), seed=3)
        box = seq.boxes_xywh[0]
        runs = {}
        for tag, mod in (("old", old), ("new", js)):
            for name in args.trackers.split(","):
                trk = mod.make_tracker(mod.configs.by_name(name))
                state = trk.init(seq.frames[0], box)
                jax.block_until_ready(trk.step(state, seq.frames[1]))

                def run(trk=trk, state=state):
                    s = state
                    for f in seq.frames[1:]:
                        s, out = trk.step(s, f)
                    jax.block_until_ready(out.box_xywh)
                runs[f"{name} {tag}"] = run
        bgr = [np.ascontiguousarray(f[..., ::-1]) for f in seq.frames]

        def run_kcf():
            t = kcf()
            t.init(bgr[0], tuple(int(v) for v in box))
            for f in bgr[1:]:
                t.update(f)
        runs["opencv_kcf"] = run_kcf
        times = {k: [] for k in runs}
        cpu = {k: [] for k in runs}
        for _ in range(args.repeats):
            for k, fn in runs.items():
                t0, c0 = time.perf_counter(), time.process_time()
                fn()
                times[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
        fps = {k: args.frames / statistics.median(v) for k, v in times.items()}
        cpu_ms = {k: 1e3 * statistics.median(v) / args.frames for k, v in cpu.items()}
        print(f"\n{frame_hw[1]}x{frame_hw[0]} {side}px, median of {args.repeats} (wall f/s; CPU ms per frame, all threads)")
        for k, v in fps.items():
            print(f"  {k:14s} {v:7.1f} f/s   / KCF {v / fps['opencv_kcf']:5.2f}x   CPU {cpu_ms[k]:6.2f} ms/frame"
                  f"  KCF / it {cpu_ms['opencv_kcf'] / cpu_ms[k]:5.2f}x")
        for name in args.trackers.split(","):
            print(f"  {name}: CPU ms per frame new / old {cpu_ms[name + ' new'] / cpu_ms[name + ' old']:.3f}")
        for name in args.trackers.split(","):
            print(f"  {name}: new / old {fps[name + ' new'] / fps[name + ' old']:.3f}x")
        for tag in ("old", "new"):
            names = args.trackers.split(",")
            if len(names) > 1:
                print(f"  {names[1]} / {names[0]} ({tag}) {fps[names[1] + ' ' + tag] / fps[names[0] + ' ' + tag]:.2f}x")


if __name__ == "__main__":
    main()
