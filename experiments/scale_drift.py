"""Does the scale estimate drift over a very long run? A clip played forward and back (ping-pong) to N frames.

    python experiments/scale_drift.py [SEQ_DIR] [--frames 10000] [--trackers staple,exact=staple:geometry=exact]

The truth of a ping-pong clip returns to the first box every two passes, so a box that keeps growing
(or shrinking) pass after pass is a bias of the scale estimate, not the target. Prints, every pass, the
tracked box size at the clip's first frame next to the truth there, and the truth's largest size.
Default clip: DragonBaby of ../shared/data/sequences (640x360, box 56x65, truth at most 108x129).
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import cv2
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from accuracy import parse_spec, split_specs  # noqa: E402  (same tracker-spec syntax as the accuracy harness)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seq", nargs="?", default=str(HERE.parent.parent / "shared/data/sequences/DragonBaby"))
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--trackers", default="staple,exact=staple:geometry=exact,bucketed=staple:geometry=bucketed")
    args = ap.parse_args(argv)
    import jaxstaple as js
    from jaxstaple.datasets import load_dataset

    root = pathlib.Path(args.seq)
    seqs, _ = load_dataset(str(root.parent), "auto", [root.name])
    seq = seqs[0]
    frames = [np.ascontiguousarray(cv2.imread(p)[..., ::-1]) for p in seq.frame_paths]
    n = len(frames)
    order = [i for k in range(args.frames // n + 2) for i in (range(n) if k % 2 == 0 else range(n - 1, -1, -1))]
    order = order[: args.frames]
    gt = seq.gt_xywh
    print(f"{root.name}: {n} frames, first box {gt[0][2]:.0f}x{gt[0][3]:.0f}, truth at most "
          f"{np.nanmax(gt[:, 2]):.0f}x{np.nanmax(gt[:, 3]):.0f}; ping-pong to {len(order)} frames")
    for spec in split_specs(args.trackers):
        label, preset, over = parse_spec(spec)
        cfg = js.configs.by_name(preset, **over)
        t0 = time.perf_counter()
        boxes = js.track(cfg, (frames[i] for i in order), gt[0])
        at_first = [boxes[t] for t in range(len(order)) if order[t] == 0]
        sizes = " ".join(f"{b[2]:.0f}x{b[3]:.0f}" for b in at_first[:: max(1, len(at_first) // 10)])
        print(f"{label:10s} box at frame 0, every ~{2 * n * max(1, len(at_first) // 10)} frames: {sizes}; "
              f"final {boxes[-1][2]:.0f}x{boxes[-1][3]:.0f}, largest {boxes[:, 2].max():.0f}x{boxes[:, 3].max():.0f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
