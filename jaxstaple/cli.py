"""The `jaxstaple` command: track, demo, eval, report.

Bad input ends with a one-line message on stderr and exit code 2; Ctrl-C keeps what was written.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

__all__ = ["main"]


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def _parse_box(text: str) -> np.ndarray:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise CliError(f"--box must be x,y,w,h (four numbers), got {text!r}") from None
    if len(vals) != 4:
        raise CliError(f"--box must be x,y,w,h (four numbers), got {len(vals)} values")
    return np.asarray(vals, np.float32)


def _config(args):
    from . import configs
    overrides = {}
    if getattr(args, "color_names", None):
        overrides["color_names_path"] = args.color_names
    try:
        return configs.by_name(args.tracker, **overrides)
    except TypeError as e:
        raise CliError(f"tracker {args.tracker!r} does not take that option: {e}") from None


def _scalar_fields(out) -> dict:
    """Per-frame diagnostics of a StepOutput: every scalar field."""
    fields = {}
    for name, value in out._asdict().items():
        arr = np.asarray(value)
        if arr.ndim == 0:
            fields[name] = arr.item()
    return fields


def cmd_track(args) -> int:
    import jaxstaple as js
    from .frames import open_source
    from .progress import Progress
    from .render import Renderer
    from .validation import check_box, check_frame

    source = open_source(args.source)
    box = _parse_box(args.box)
    cfg = _config(args)
    frames = iter(source)
    try:
        first = next(frames)
    except StopIteration:
        raise CliError(f"{args.source}: no frames") from None
    box = check_box(box, first.shape[:2])
    from .geometry import geometry_for
    geometry = geometry_for(cfg, box, first.shape[:2])
    tracker = js.make_tracker(cfg, geometry)
    out_path = pathlib.Path(args.out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    renderer = Renderer(args.render) if args.render else None
    diag = open(args.diagnostics, "w") if args.diagnostics else None
    written = 0
    with open(out_path, "w") as out_file, Progress(source.length, "frames", "track") as bar:
        try:
            state = tracker.init(first, box)
            out_file.write("%.3f,%.3f,%.3f,%.3f\n" % tuple(box)); out_file.flush()
            written = 1
            if renderer:
                renderer.add(first, box, text="frame 0")
            header_done = False
            for t, frame in enumerate(frames, start=1):
                check_frame(frame, first.shape[:2], what=f"frame {t}")
                state, out = tracker.step(state, frame)
                b = np.asarray(out.box_xywh)
                out_file.write("%.3f,%.3f,%.3f,%.3f\n" % tuple(b)); out_file.flush()
                written += 1
                if diag is not None:
                    fields = _scalar_fields(out)
                    if not header_done:
                        diag.write("frame," + ",".join(fields) + "\n")
                        header_done = True
                    diag.write(f"{t}," + ",".join(f"{float(v):.6g}" for v in fields.values()) + "\n")
                if renderer:
                    renderer.add(frame, b, text=f"frame {t}")
                bar.update(1)
        except KeyboardInterrupt:
            print(f"\ninterrupted: {written} boxes written to {out_path}", file=sys.stderr)
            return 130
        finally:
            if renderer:
                renderer.close()
            if diag is not None:
                diag.close()
    print(f"{written} boxes written to {out_path}" + (f", video {args.render}" if args.render else ""))
    return 0


def cmd_demo(args) -> int:
    import jaxstaple as js
    from .eval import metrics
    from .render import Renderer
    from .synthetic import make_sequence

    seq = make_sequence(args.frames, (240, 320), (36, 30), seed=7, speed=3.0, zoom_per_frame=1.003)
    cfg = _config(args)
    t0 = time.perf_counter()
    boxes = js.track(cfg, seq.frames, seq.boxes_xywh[0])
    elapsed = time.perf_counter() - t0
    score = metrics.evaluate_sequence(boxes, seq.boxes_xywh, "synthetic")
    out_dir = pathlib.Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    for path in (out_dir / "demo.mp4", out_dir / "demo.png"):
        r = Renderer(path)
        for f, b, g in zip(seq.frames, boxes, seq.boxes_xywh):
            r.add(f, b, g)
        r.close()
    np.savetxt(out_dir / "boxes.txt", boxes, fmt="%.3f", delimiter=",")
    print(f"tracker {args.tracker} on a synthetic {len(seq.frames)}-frame sequence (320x240):")
    print(f"  precision@20px {score.precision:.3f}   success AUC {score.auc:.3f}   "
          f"{len(seq.frames) / elapsed:.1f} frames/s including compilation")
    print(f"  wrote {out_dir / 'demo.mp4'}, {out_dir / 'demo.png'}, {out_dir / 'boxes.txt'}")
    return 0


def cmd_report(args) -> int:
    from .eval.report import report_main
    return report_main(args.out, args.root, args.format, compare=args.compare)


def _parser() -> argparse.ArgumentParser:
    from .configs import PRESETS
    p = argparse.ArgumentParser(prog="jaxstaple", description="Staple + APCE confidence + MFO re-detection, in JAX")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("track", help="track one target through a video, a folder of frames or a glob")
    t.add_argument("source", help="video file, folder of images, or a glob such as 'seq/*.jpg'")
    t.add_argument("--box", required=True, help="initial box x,y,w,h (0-based pixels)")
    t.add_argument("--out", default="boxes.txt", help="output boxes, one x,y,w,h line per frame (default boxes.txt)")
    t.add_argument("--render", help="write an annotated .mp4 video (or a .png montage)")
    t.add_argument("--tracker", default="staple", choices=sorted(PRESETS), help="preset (default staple)")
    t.add_argument("--diagnostics", help="per-frame diagnostics CSV (confidence, fusion weight, re-detection)")
    t.add_argument("--color-names", help="Color Names table (w2c .npy or .mat) for the 42-dim template")
    t.set_defaults(func=cmd_track)
    d = sub.add_parser("demo", help="track a built-in synthetic sequence and print precision and success")
    d.add_argument("--out", default="jaxstaple-demo", help="folder for demo.mp4, demo.png, boxes.txt")
    d.add_argument("--tracker", default="staple", choices=sorted(PRESETS))
    d.add_argument("--frames", type=int, default=120)
    d.add_argument("--color-names", help=argparse.SUPPRESS)
    d.set_defaults(func=cmd_demo)
    r = sub.add_parser("report", help="recompute metrics and plots from result files")
    r.add_argument("out", help="results folder written by `jaxstaple eval`")
    r.add_argument("--root", required=True, help="dataset root (for the ground truth)")
    r.add_argument("--format", default="auto")
    r.add_argument("--compare", action="append", metavar="A,B",
                   help="paired comparison of tracker A minus tracker B over their common sequences: mean "
                        "difference of precision and AUC with a bootstrap 95%% interval, sequences won / "
                        "lost / tied, sequences that flipped; added to report.md, report.json and stdout. "
                        "Repeat the flag or separate pairs with ';' (--compare 'A,B;C,D')")
    r.set_defaults(func=cmd_report)
    sub.add_parser("eval", help="batched evaluation over a benchmark (see `jaxstaple eval -h`)", add_help=False)
    return p


def _enable_compilation_cache() -> None:
    """Persist compiled programs between CLI runs (first call ~5 s -> ~1.5 s on 2 cores, SPEC 8).
    JAXSTAPLE_CACHE_DIR overrides the folder; set it to an empty string to disable."""
    import os
    folder = os.environ.get("JAXSTAPLE_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "jaxstaple", "jax"))
    if not folder:
        return
    try:
        import jax
        jax.config.update("jax_compilation_cache_dir", folder)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except Exception:   # an unwritable home must never stop tracking
        pass


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    _enable_compilation_cache()
    if argv and argv[0] == "eval":
        try:
            from .eval.runner import eval_main
        except ImportError as e:
            print(f"jaxstaple: error: eval is unavailable: {e}", file=sys.stderr)
            return 2
        return eval_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except (CliError, ValueError, FileNotFoundError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"jaxstaple: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
