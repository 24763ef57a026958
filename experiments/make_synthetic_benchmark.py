"""Write a synthetic benchmark tree (the `folder` layout) for end-to-end runs where no dataset is at hand.

    python experiments/make_synthetic_benchmark.py OUT [--sequences 32] [--frames 100] [--hw 720,1280] [--procs N]

OUT/<seq>/img/0001.jpg ...  JPEG frames (quality 90), OUT/<seq>/groundtruth.txt (0-based x,y,w,h) and
meta.json. Targets of 30-120 px, seeded per sequence (the same tree on every machine). Encoding runs on
--procs processes (default: all cores).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import pathlib
import sys

import cv2
import numpy as np

from jaxstaple.io.synthetic import make_sequence


def write_one(out: str, index: int, frames: int, hw) -> str:
    rng = np.random.default_rng(index)
    target = (int(rng.integers(30, 121)), int(rng.integers(30, 121)))
    seq = make_sequence(frames, hw, target, seed=index, speed=float(rng.uniform(1.0, 6.0)))
    folder = pathlib.Path(out) / f"synth{index:03d}"
    (folder / "img").mkdir(parents=True, exist_ok=True)
    for t, frame in enumerate(seq.frames):
        cv2.imwrite(str(folder / "img" / f"{t + 1:04d}.jpg"), frame[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
    (folder / "groundtruth.txt").write_text("".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n" for x, y, w, h in seq.boxes_xywh))
    (folder / "meta.json").write_text(json.dumps({"dataset": "synthetic"}))
    return folder.name


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("--sequences", type=int, default=32)
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--hw", default="720,1280")
    p.add_argument("--procs", type=int, default=os.cpu_count() or 1)
    args = p.parse_args(argv)
    hw = tuple(int(v) for v in args.hw.split(","))
    with concurrent.futures.ProcessPoolExecutor(args.procs) as pool:
        names = list(pool.map(write_one, [args.out] * args.sequences, range(args.sequences),
                              [args.frames] * args.sequences, [hw] * args.sequences))
    print(f"wrote {len(names)} sequences x {args.frames} frames ({hw[1]}x{hw[0]}) under {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
