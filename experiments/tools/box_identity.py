"""Boxes of the staple and ours presets on synthetic and real sequences, to compare two checkouts bit for bit.

    PYTHONPATH=OLD python experiments/tools/box_identity.py --out old.npz
    PYTHONPATH=NEW python experiments/tools/box_identity.py --out new.npz
    python experiments/tools/box_identity.py --compare old.npz new.npz

Sequences: three synthetic ones (1280x720, 40 px and 100 px targets, and 640x360 moving/scaling) and the
first --frames frames of every folder under --sequences (img/*.jpg + groundtruth.txt, first box).
--compare prints, per tracker and sequence, the frames whose boxes differ and the largest difference.
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np


def _sequences(root: pathlib.Path, frames: int, only=()):
    from jaxstaple.io.synthetic import make_sequence
    for name, hw, side, kw in (("syn_720_40", (720, 1280), 40, {}), ("syn_720_100", (720, 1280), 100, {}),
                               ("syn_360_fast", (360, 640), 60, {"speed": 4.0, "zoom_per_frame": 1.005})):
        seq = make_sequence(frames, hw, (side, side), seed=3, **kw)
        yield name, list(seq.frames), np.asarray(seq.boxes_xywh[0], np.float32)
    import cv2
    for folder in sorted(p for p in root.iterdir() if (p / "img").is_dir()):
        if only and folder.name not in only:
            continue
        paths = sorted((folder / "img").glob("*.jpg"))[:frames]
        imgs = [np.ascontiguousarray(cv2.imread(str(p))[..., ::-1]) for p in paths]
        line = (folder / "groundtruth.txt").read_text().splitlines()[0]
        box = np.asarray([float(v) for v in line.replace("\t", ",").split(",")[:4]], np.float32)
        box[:2] -= 1.0   # 1-based MATLAB coordinates -> 0-based
        yield folder.name, imgs, box


def run(args):
    import jaxstaple as js
    print(f"jaxstaple from {pathlib.Path(js.__file__).parent}")
    out = {}
    only = [n for n in args.only.split(",") if n]
    for name, frames, box in _sequences(pathlib.Path(args.sequences), args.frames, only):
        for preset in args.trackers.split(","):
            trk = js.make_tracker(js.configs.by_name(preset))
            state = trk.init(frames[0], box)
            boxes = [box]
            for f in frames[1:]:
                state, o = trk.step(state, f)
                boxes.append(np.asarray(o.box_xywh))
            out[f"{preset}/{name}"] = np.stack(boxes)
        print(name, flush=True)
    np.savez(args.out, **out)


def compare(a_path, b_path):
    a, b = np.load(a_path), np.load(b_path)
    same = 0
    for key in sorted(set(a.files) | set(b.files)):
        if key not in a.files or key not in b.files:
            print(f"{key}: only in one file")
            continue
        x, y = a[key], b[key]
        diff = np.any(x != y, axis=1)
        if not diff.any():
            same += 1
            continue
        first = int(np.argmax(diff))
        print(f"{key}: {int(diff.sum())} of {len(diff)} frames differ, first at frame {first}, "
              f"max |diff| {float(np.max(np.abs(x - y))):.6g} px")
    print(f"{same} of {len(set(a.files) | set(b.files))} (tracker, sequence) runs bit-identical")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"))
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--trackers", default="staple,ours")
    ap.add_argument("--sequences", default="/work/shared/data/sequences")
    ap.add_argument("--only", default="", help="comma-separated real sequence names (default: all)")
    args = ap.parse_args(argv)
    if args.compare:
        compare(*args.compare)
    else:
        run(args)


if __name__ == "__main__":
    main()
