"""Which JPEG decoder that installs here is fastest on the dev frames, and are its pixels cv2's?

    python experiments/bench_decode.py [--root ../shared/data/sequences] [--frames 200] [--json OUT.json]

For every 1280x720 JPEG frame of the dev sequences (up to --frames), each decoder turns the file into an
RGB uint8[720, 1280, 3] array (file read included, as `track` and `eval` do it); the figure is the median
time per frame over --repeats passes. Pixels are compared with cv2.imread's (BGR -> RGB): 'identical'
means every byte of every frame is equal. Decoders that are not installed are reported as such.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import pathlib
import statistics
import sys
import time

import cv2
import numpy as np
from doc_tables import run_info

# the package behind each decoder, for its version in the JSON
PACKAGES = {"simplejpeg": "simplejpeg", "PyTurboJPEG": "PyTurboJPEG", "Pillow": "Pillow"}


def _cv2_imread(path):
    return cv2.cvtColor(cv2.imread(str(path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def _cv2_imdecode(path):
    data = np.frombuffer(pathlib.Path(path).read_bytes(), np.uint8)
    return cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def decoders() -> dict:
    """{name: decode(path) -> RGB uint8[H, W, 3]} or {name: 'why it is unavailable'}."""
    out = {"cv2.imread": _cv2_imread, "cv2.imdecode": _cv2_imdecode}
    try:
        import simplejpeg

        def _simplejpeg(path):
            return simplejpeg.decode_jpeg(pathlib.Path(path).read_bytes(), colorspace="RGB")

        def _simplejpeg_fast(path):
            return simplejpeg.decode_jpeg(pathlib.Path(path).read_bytes(), colorspace="RGB",
                                          fastdct=True, fastupsample=True)
        out["simplejpeg"] = _simplejpeg
        out["simplejpeg (fastdct, fastupsample)"] = _simplejpeg_fast
    except ImportError as exc:
        out["simplejpeg"] = f"not installed ({exc})"
    try:
        from turbojpeg import TJPF_RGB, TurboJPEG
        jpeg = TurboJPEG()

        def _turbo(path):
            return jpeg.decode(pathlib.Path(path).read_bytes(), pixel_format=TJPF_RGB)
        out["PyTurboJPEG"] = _turbo
    except Exception as exc:     # ImportError, or OSError: the wrapper is there but libturbojpeg.so is not
        out["PyTurboJPEG"] = f"unavailable ({' '.join(str(exc).split())[:90]})"
    try:
        from PIL import Image

        def _pillow(path):
            with Image.open(path) as im:
                return np.asarray(im.convert("RGB"))
        out["Pillow"] = _pillow
    except ImportError as exc:
        out["Pillow"] = f"not installed ({exc})"
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--root", default=str(pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "sequences"))
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args(argv)
    paths = []
    for seq in sorted(pathlib.Path(args.root).iterdir()):
        for f in sorted((seq / "img").glob("*.jpg")):
            if len(paths) < args.frames and cv2.imread(str(f)).shape[:2] == (720, 1280):
                paths.append(f)
            else:
                break
    if not paths:
        print(f"no 1280x720 JPEG frames under {args.root}", file=sys.stderr)
        return 2
    reference = [_cv2_imread(f) for f in paths]      # also brings every file into the page cache
    available = {n: fn for n, fn in decoders().items() if not isinstance(fn, str)}
    rows = {n: {"available": False, "why": fn} for n, fn in decoders().items() if isinstance(fn, str)}
    passes = {n: [] for n in available}
    for _ in range(args.repeats):          # decoders interleaved per pass: a busy spell hits all of them
        for name, fn in available.items():
            t0 = time.perf_counter()
            for f in paths:
                fn(f)
            passes[name].append((time.perf_counter() - t0) / len(paths))
    base = statistics.median(passes["cv2.imread"])
    for name, fn in available.items():
        diffs = [int(np.abs(fn(f).astype(np.int16) - ref).max()) for f, ref in zip(paths, reference)]
        identical = all(d == 0 for d in diffs)
        ms = 1e3 * statistics.median(passes[name])
        rows[name] = {"available": True, "ms_per_frame": ms, "speedup_vs_imread": base * 1e3 / ms,
                      "identical_to_cv2": identical, "max_abs_diff": max(diffs),
                      "frames_differing": sum(d > 0 for d in diffs)}
        verdict = ("identical to cv2.imread" if identical else
                   f"differs: max |diff| {max(diffs)} on {rows[name]['frames_differing']} frames")
        print(f"{name:36s} {ms:6.2f} ms/frame  {base * 1e3 / ms:4.2f}x  {verdict}")
    for name, row in rows.items():
        if not row["available"]:
            print(f"{name:36s} {row['why']}")
    for name, package in PACKAGES.items():
        try:
            rows[name]["version"] = importlib.metadata.version(package)
        except (KeyError, importlib.metadata.PackageNotFoundError):
            pass
    summary = {"kind": "bench_decode", **run_info(argv), "frames": len(paths), "frame_hw": [720, 1280],
               "repeats": args.repeats, "decoders": rows, "cv2": cv2.__version__}
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
