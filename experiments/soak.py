"""Soak: does a long run through `tracker.step` leak or slow down, and does `jaxstaple eval` survive a kill -9?

    python experiments/soak.py                              # both modes, 10,000 frames each
    python experiments/soak.py --mode step --frames 20000
    python experiments/soak.py --mode eval --eval-frames 4000 --json soak.json

step: one synthetic sequence (jaxstaple.io.synthetic.make_sequence, played forwards and backwards so the
      motion stays continuous however long the run) through one Tracker's jitted `step`. Every
      --every frames it prints the process RSS (VmRSS from /proc/self/status; the peak from
      getrusage where /proc is missing), the median / p99 / max step time of that window (each step
      waited for with block_until_ready) and the mean IoU with the ground truth. Memory that grows
      window after window is a leak; step times that climb are one too (or a retrace).
eval: the same number of frames written as a `folder` dataset (JPEG frames + groundtruth.txt, several
      sequences of one size so one program serves all), then
        1. `jaxstaple eval` uninterrupted into OUT_ref;
        2. `jaxstaple eval` into OUT_kill, killed with SIGKILL about halfway (part-way through a
           sequence), then the same command again (the resume);
      and checks that every result file visible right after the kill was complete, that the resume
      redid only the unfinished sequences (the finished files untouched) and that every result file
      equals the uninterrupted run's byte for byte. Peak RSS of each eval process (VmHWM) is sampled.

--json PATH writes every figure. Run it under `nice` on a shared machine.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
from doc_tables import run_info


def rss_mb(pid: int | str = "self", field: str = "VmRSS") -> float | None:
    """Resident set size (or VmHWM, its peak) of a process in MiB; for ourselves without /proc, the
    peak from getrusage."""
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    if pid == "self":
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return None


def iou(a, b) -> float:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return inter / union if union > 0 else 0.0


def pingpong(t: int, n: int) -> int:
    """Frame index of step t when a sequence of n frames is played forwards, backwards, forwards..."""
    if n < 2:
        return 0
    period = 2 * (n - 1)
    k = t % period
    return k if k < n else period - k


def parse_hw(text: str) -> tuple[int, int]:
    h, w = (int(v) for v in text.lower().split("x"))
    return h, w


# ----------------------------------------------------------------------------- step soak

def step_soak(args) -> dict:
    import jax

    import jaxstaple as js
    from jaxstaple.io.synthetic import make_sequence

    loop = max(2, min(args.frames + 1, args.loop))
    t0 = time.perf_counter()
    seq = make_sequence(loop, args.frame_hw, args.target_hw, seed=args.seed)
    gen_s = time.perf_counter() - t0
    trk = js.make_tracker(js.configs.by_name(args.tracker))
    rss_start = rss_mb()
    t0 = time.perf_counter()
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    jax.block_until_ready(state)
    init_s = time.perf_counter() - t0
    print(f"step soak: {args.tracker}, {args.frames} frames of {args.frame_hw[1]}x{args.frame_hw[0]} "
          f"(a {loop}-frame synthetic sequence played back and forth, target {args.target_hw[1]}x"
          f"{args.target_hw[0]}), {jax.default_backend()}; init + compile {init_s:.1f} s", flush=True)
    print(f"{'frames':>13} {'RSS MiB':>8} {'median ms':>9} {'p99 ms':>7} {'max ms':>7} {'mean IoU':>8}", flush=True)
    windows, times, ious = [], [], []
    first_step_s = None
    for t in range(1, args.frames + 1):
        i = pingpong(t, loop)
        s = time.perf_counter()
        state, out = trk.step(state, seq.frames[i])
        box = jax.block_until_ready(out.box_xywh)
        dt = time.perf_counter() - s
        if t == 1:
            first_step_s = dt           # includes the step's compile: not a window figure
        else:
            times.append(dt)
        ious.append(iou(np.asarray(box, np.float64), seq.boxes_xywh[i]))
        if t % args.every == 0 or t == args.frames:
            ms = np.asarray(times) * 1e3
            w = dict(first=t - len(ious) + 1, last=t, rss_mb=round(rss_mb(), 1),
                     median_ms=round(float(np.median(ms)), 3) if ms.size else None,
                     p99_ms=round(float(np.percentile(ms, 99)), 3) if ms.size else None,
                     max_ms=round(float(ms.max()), 3) if ms.size else None,
                     mean_iou=round(float(np.mean(ious)), 3))
            windows.append(w)
            print(f"{w['first']:>6}-{w['last']:<6} {w['rss_mb']:>8.1f} {w['median_ms'] or 0:>9.2f} "
                  f"{w['p99_ms'] or 0:>7.2f} {w['max_ms'] or 0:>7.2f} {w['mean_iou']:>8.3f}", flush=True)
            times, ious = [], []
    rss = [w["rss_mb"] for w in windows]
    growth = round(rss[-1] - rss[0], 1) if len(rss) > 1 else 0.0
    print(f"RSS: {rss_start:.1f} MiB before init, {rss[0]:.1f} after the first window, {rss[-1]:.1f} at the end "
          f"({growth:+.1f} MiB after the first window); first step (with its compile) {first_step_s:.1f} s", flush=True)
    return dict(tracker=args.tracker, frames=args.frames, frame_hw=list(args.frame_hw), target_hw=list(args.target_hw),
                loop_frames=loop, backend=jax.default_backend(), sequence_s=round(gen_s, 2),
                init_compile_s=round(init_s, 2), first_step_s=round(first_step_s, 2), rss_before_init_mb=round(rss_start, 1),
                rss_growth_after_first_window_mb=growth, windows=windows)


# ----------------------------------------------------------------------------- eval soak

def write_dataset(root: pathlib.Path, total: int, count: int, frame_hw, target_hw, seed: int) -> list[str]:
    """`count` sequences of about total / count frames each, one frame size: <root>/<name>/img/NNNN.jpg,
    groundtruth.txt (0-based x,y,w,h), meta.json."""
    import cv2

    from jaxstaple.io.synthetic import make_sequence

    names = []
    per = [total // count + (1 if k < total % count else 0) for k in range(count)]
    for k, n in enumerate(per):
        name = f"soak{k:02d}"
        seq = make_sequence(max(2, n), frame_hw, target_hw, seed=seed + k)
        img = root / name / "img"
        img.mkdir(parents=True)
        for t, frame in enumerate(seq.frames):
            cv2.imwrite(str(img / f"{t + 1:05d}.jpg"), frame[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 92])
        (root / name / "groundtruth.txt").write_text(
            "".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n" for x, y, w, h in seq.boxes_xywh))
        (root / name / "meta.json").write_text(json.dumps({"dataset": "synthetic"}))
        names.append(name)
    return names


def eval_command(root, out, tracker) -> list[str]:
    exe = shutil.which("jaxstaple", path=os.pathsep.join([str(pathlib.Path(sys.executable).parent),
                                                          os.environ.get("PATH", "")]))
    head = [exe] if exe else [sys.executable, "-c", "import sys; from jaxstaple.cli import main; sys.exit(main())"]
    return head + ["eval", str(root), "--out", str(out), "--trackers", tracker, "--format", "folder", "--no-progress"]


def run_watched(cmd, *, kill_when=None, poll_s=0.05):
    """Run cmd, sampling its peak RSS; kill_when(elapsed_s) -> True sends SIGKILL. Returns
    (returncode, wall_s, peak_rss_mb, stdout, stderr, killed_at_s)."""
    with tempfile.TemporaryFile("w+") as so, tempfile.TemporaryFile("w+") as se:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=so, stderr=se, text=True)
        peak, killed_at = 0.0, None
        while proc.poll() is None:
            hwm = rss_mb(proc.pid, "VmHWM")
            peak = max(peak, hwm or 0.0)
            if kill_when is not None and killed_at is None and kill_when(time.perf_counter() - start):
                os.kill(proc.pid, signal.SIGKILL)
                killed_at = time.perf_counter() - start
            time.sleep(poll_s)
        wall = time.perf_counter() - start
        so.seek(0)
        se.seek(0)
        return proc.returncode, wall, round(peak, 1), so.read(), se.read(), killed_at


def result_files(out: pathlib.Path, tracker: str) -> dict[str, bytes]:
    folder = out / tracker
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.txt"))} if folder.is_dir() else {}


def eval_soak(args) -> dict:
    total, count = args.eval_frames, max(2, args.eval_sequences)
    base = pathlib.Path(tempfile.mkdtemp(prefix="jaxstaple-soak-"))
    try:
        root = base / "data"
        t0 = time.perf_counter()
        names = write_dataset(root, total, count, args.frame_hw, args.target_hw, args.seed)
        print(f"\neval soak: {args.tracker}, {total} frames as {count} sequences of {args.frame_hw[1]}x"
              f"{args.frame_hw[0]} JPEGs (written in {time.perf_counter() - t0:.1f} s to {root})", flush=True)

        ref_out, kill_out = base / "out_ref", base / "out_kill"
        rc, wall, peak, so, se, _ = run_watched(eval_command(root, ref_out, args.tracker))
        if rc != 0:
            raise SystemExit(f"uninterrupted eval failed (exit {rc}): {se.strip()[-2000:]}")
        ref = result_files(ref_out, args.tracker)
        print(f"  uninterrupted: exit {rc}, {wall:.1f} s ({total / wall:.0f} frames/s incl. decode and compile), "
              f"peak RSS {peak:.0f} MiB, {len(ref)} result files", flush=True)

        # the kill: once half the sequences are written, wait about half a sequence more (so it lands
        # part-way through one), then kill -9. The time per sequence is measured in this run itself
        # (between result files): it may compile faster than the first run (JAX's persistent cache).
        state = {"seen": {}, "half_at": None, "per_seq": None}
        folder = kill_out / args.tracker
        half = max(1, count // 2)

        def kill_when(elapsed):
            names_now = [p.name for p in folder.glob("*.txt")] if folder.is_dir() else []
            for n in names_now:
                state["seen"].setdefault(n, elapsed)
            if state["half_at"] is None and len(names_now) >= half:
                stamps = sorted(state["seen"].values())
                state["half_at"] = elapsed
                state["per_seq"] = ((stamps[-1] - stamps[0]) / (len(stamps) - 1) if len(stamps) > 1
                                    else wall / count)
            return state["half_at"] is not None and elapsed >= state["half_at"] + 0.5 * state["per_seq"]

        rc_k, wall_k, peak_k, so_k, se_k, killed_at = run_watched(eval_command(root, kill_out, args.tracker),
                                                                  kill_when=kill_when, poll_s=0.02)
        at_kill = result_files(kill_out, args.tracker)
        hidden = sorted(p.name for p in folder.iterdir() if p.name.startswith(".")) if folder.is_dir() else []
        mtimes = {n: (folder / n).stat().st_mtime_ns for n in at_kill}
        complete_at_kill = all(ref.get(n) == data for n, data in at_kill.items())
        print(f"  killed: exit {rc_k} after {wall_k:.1f} s, {len(at_kill)} of {count} result files at the kill, "
              f"all complete and equal to the uninterrupted run's: {complete_at_kill}"
              + (f"; leftover temp files {hidden}" if hidden else ""), flush=True)

        rc_r, wall_r, peak_r, so_r, se_r, _ = run_watched(eval_command(root, kill_out, args.tracker))
        resumed = result_files(kill_out, args.tracker)
        line = next((ln for ln in so_r.splitlines() if re.match(rf"{re.escape(args.tracker)}: \d+ done", ln)), "")
        m = re.match(r".*?(\d+) done, (\d+) already complete", line)
        done_r, skipped_r = (int(m.group(1)), int(m.group(2))) if m else (None, None)
        untouched = all((folder / n).stat().st_mtime_ns == t for n, t in mtimes.items())
        identical = resumed == ref and sorted(ref) == sorted(f"{n}.txt" for n in names)
        print(f"  resumed: exit {rc_r}, {wall_r:.1f} s, peak RSS {peak_r:.0f} MiB; {done_r} done, {skipped_r} "
              f"already complete; finished files untouched: {untouched}; all {len(resumed)} result files "
              f"byte-identical to the uninterrupted run: {identical}", flush=True)
        ok = rc_k == -signal.SIGKILL and 0 < len(at_kill) < count and complete_at_kill and rc_r == 0 \
            and untouched and identical and skipped_r == len(at_kill) and done_r == count - len(at_kill)
        print(f"  kill/resume check: {'PASS' if ok else 'FAIL'}", flush=True)
        if not ok and se_r.strip():
            print("  resume stderr tail:", se_r.strip()[-1000:], flush=True)
        return dict(tracker=args.tracker, frames=total, sequences=count, frame_hw=list(args.frame_hw),
                    uninterrupted=dict(exit=rc, wall_s=round(wall, 1), peak_rss_mb=peak, frames_per_s=round(total / wall, 1)),
                    killed=dict(exit=rc_k, wall_s=round(wall_k, 1), killed_at_s=round(killed_at or 0, 1),
                                peak_rss_mb=peak_k, results_at_kill=len(at_kill),
                                all_complete_at_kill=complete_at_kill, leftover_temp_files=hidden),
                    resumed=dict(exit=rc_r, wall_s=round(wall_r, 1), peak_rss_mb=peak_r, done=done_r,
                                 already_complete=skipped_r, finished_untouched=untouched,
                                 identical_to_uninterrupted=identical),
                    passed=ok)
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)
        else:
            print(f"  kept {base}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mode", choices=("step", "eval", "both"), default="both")
    p.add_argument("--frames", type=int, default=10_000, help="frames through tracker.step (default 10000)")
    p.add_argument("--eval-frames", type=int, default=None, help="frames through jaxstaple eval (default: --frames)")
    p.add_argument("--eval-sequences", type=int, default=10, help="sequences the eval frames are split into")
    p.add_argument("--tracker", default="staple", help="preset (staple, staple_mf, ours, ...)")
    p.add_argument("--frame-hw", type=parse_hw, default=(240, 320), help="HxW (default 240x320)")
    p.add_argument("--target-hw", type=parse_hw, default=(40, 32), help="HxW of the synthetic target")
    p.add_argument("--loop", type=int, default=1000, help="length of the synthetic sequence the step soak loops over")
    p.add_argument("--every", type=int, default=1000, help="report every this many frames")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=pathlib.Path, default=None, help="write the figures here")
    p.add_argument("--keep", action="store_true", help="keep the eval soak's temporary dataset and results")
    args = p.parse_args(argv)
    if args.frames < 1 or args.every < 1:
        p.error("--frames and --every must be >= 1")
    args.eval_frames = args.frames if args.eval_frames is None else args.eval_frames
    figures = {"kind": "soak", **run_info(argv, note="run it under nice on a shared machine: step times follow the load")}
    if args.mode in ("step", "both"):
        figures["step"] = step_soak(args)
    if args.mode in ("eval", "both"):
        figures["eval"] = eval_soak(args)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0 if figures.get("eval", {}).get("passed", True) else 1


if __name__ == "__main__":
    sys.exit(main())
