"""How fast does `jaxstaple eval` run end to end on one machine: sequential (--procs 1), --procs N or
--engine ray with N workers (in one run, on the same frames)?

    python experiments/bench_ray.py [ROOT] [--workers 2] [--tracker staple] [--max-frames N] [--json OUT]

ROOT defaults to ../shared/data/sequences (the dev set). Every mode is one `runner.evaluate` call
(B = 1, the CPU default; the default bucketed geometry; no report), into its own temporary OUT, as
the CLI runs it:

  sequential   --procs 1: the lane scheduler in this process, a decode thread pool
  procs N      --procs N: N worker processes pinned to their own cores (jaxstaple.run.procs)
  ray N        --engine ray: a local Ray cluster started by the call (2 CPUs here), N actors pinned to
               their own cores, the driver writing the results (jaxstaple.run.ray_engine)

Columns: e2e = the whole call (start-up, compilation or loading it from the cache, tracking,
writing); warm-up = what comes before the first frame (spawning processes / starting Ray and its
actors, compiling), with Ray's own start-up (`ray.init` of a local cluster) apart; tracking = the
rest (the summary's `seconds`; for ray it includes stopping the local cluster, shown apart).
Every program is compiled once into a temporary persistent compilation cache before the first mode,
so each mode loads it as a rerun of the CLI does (the sequential mode finds it compiled in this
process already: its warm-up is ~0). The box files of every mode are compared with the sequential
run's (byte for byte). Several modes may be given, repeated too (--modes procs,ray,procs,ray): the
machine's load moves the figures by 10-20 % from one run to the next here.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import os
import pathlib
import shutil
import sys
import tempfile
import time

import jax
from doc_tables import run_info

import jaxstaple as js
from jaxstaple.batch.scheduler import GeometryScheduler
from jaxstaple.datasets import load_dataset
from jaxstaple.io.frames import first_frame_sizes
from jaxstaple.run import evaluation as runner
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results

DEFAULT_ROOT = pathlib.Path("..") / "shared" / "data" / "sequences"


def _truncated_root(root: pathlib.Path, max_frames: int, into: pathlib.Path) -> pathlib.Path:
    """A copy of a folder-format tree (groundtruth.txt, img/, meta.json) cut to its first N frames:
    links to the first N images, the first N ground-truth lines."""
    for folder in sorted(p for p in root.iterdir() if (p / "img").is_dir()):
        (into / folder.name / "img").mkdir(parents=True)
        for path in sorted((folder / "img").iterdir())[:max_frames]:
            os.symlink(path.resolve(), into / folder.name / "img" / path.name)
        lines = (folder / "groundtruth.txt").read_text().splitlines(keepends=True)[:max_frames]
        (into / folder.name / "groundtruth.txt").write_text("".join(lines))
        if (folder / "meta.json").is_file():
            shutil.copy(folder / "meta.json", into / folder.name / "meta.json")
    return into


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", default=str(DEFAULT_ROOT))
    ap.add_argument("--workers", type=int, default=2, help="N: worker processes / Ray actors")
    ap.add_argument("--tracker", default="staple", help="a jaxstaple preset (configs.by_name)")
    ap.add_argument("--max-frames", type=int, default=0, help="first N frames of each sequence (0: all)")
    ap.add_argument("--fixed-area", type=float, default=None, help="override the config's fixed_area (quick runs)")
    ap.add_argument("--modes", default="sequential,procs,ray", help="which modes, in this order")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    overrides = {"fixed_area": args.fixed_area} if args.fixed_area else None
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_ray_"))
    try:
        root = pathlib.Path(args.root)
        if args.max_frames:
            root = _truncated_root(root, args.max_frames, tmp / "data")
        jax.config.update("jax_compilation_cache_dir", str(tmp / "jax_cache"))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        seqs, failures = load_dataset(root)
        if failures or not seqs:
            raise SystemExit(f"{root}: {len(seqs)} sequences, failures {failures}")
        num_frames = sum(s.num_frames for s in seqs)
        config = js.configs.by_name(args.tracker)
        if overrides:
            config = dataclasses.replace(config, **overrides)
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            sizes, _ = first_frame_sizes(pool, seqs)
        canvas = (max(h for h, _ in sizes.values()), max(w for _, w in sizes.values()))
        t0 = time.perf_counter()
        scheduler = GeometryScheduler(config, batch_size=1, canvas_hw=canvas)
        scheduler.warm_up([(s.init_box_xywh, sizes[s.name]) for s in seqs])
        load0 = os.getloadavg()
        print(f"jax {jax.__version__} on {jax.devices()[0].platform}, {os.cpu_count()} cpus, tracker "
              f"{args.tracker}, {len(seqs)} sequences, {num_frames} frames, canvas {canvas[1]}x{canvas[0]}; "
              f"{scheduler.num_programs} programs compiled into the cache in {time.perf_counter() - t0:.1f} s; "
              f"load average {load0[0]:.1f} / {load0[1]:.1f} / {load0[2]:.1f} at start", flush=True)
        rows = []
        n = args.workers
        reference = None             # the sequential run's OUT
        for i, mode in enumerate(m.strip() for m in args.modes.split(",") if m.strip()):
            kwargs = {"sequential": {}, "procs": {"procs": n}, "ray": {"engine": "ray", "procs": n}}[mode]
            label = mode if mode == "sequential" else f"{mode} {n}"
            out = tmp / f"out{i}-{mode}"
            t0 = time.perf_counter()
            options = RunOptions(batch_size=1, progress=False, report=False, config_overrides=overrides, **kwargs)
            summary = runner.evaluate(root, (args.tracker,), out, options)
            wall = time.perf_counter() - t0
            entry = summary.trackers[args.tracker]
            if entry.failed or len(entry.done) != len(seqs):
                raise SystemExit(f"{label}: failed {entry.failed}")
            stats = entry.stats
            row = {"mode": label, "e2e_s": wall, "warm_up_s": entry.compile_s,
                   "ray_init_s": stats.ray_init_s, "ray_shutdown_s": stats.ray_shutdown_s,
                   "tracking_s": entry.seconds,
                   "e2e_fps": num_frames / wall, "tracking_fps": num_frames / entry.seconds,
                   "cores": stats.cores, "device_s": stats.lanes.device_s, "wait_s": stats.lanes.wait_s,
                   "workers_end_s": [w.end_s for w in stats.workers],
                   "workers_up_s": [w.placed_s for w in stats.workers],
                   "workers_compile_s": [w.compile_s for w in stats.workers]}
            if mode == "sequential" and reference is None:
                reference = out
            elif reference is not None:
                row["boxes_identical_to_sequential"] = all(
                    results.result_path(out, args.tracker, s.name).read_bytes()
                    == results.result_path(reference, args.tracker, s.name).read_bytes() for s in seqs)
            rows.append(row)
            ray_part = f" (Ray start {row['ray_init_s']:.1f} s)" if row["ray_init_s"] is not None else ""
            ray_stop = (f" (Ray shutdown {row['ray_shutdown_s']:.1f} s of it)" if row["ray_shutdown_s"] is not None
                        else "")
            print(f"{label:>12}: e2e {wall:6.1f} s = {row['e2e_fps']:6.1f} frames/s; warm-up {row['warm_up_s']:5.1f} s"
                  f"{ray_part}; tracking {entry.seconds:6.1f} s{ray_stop} = {row['tracking_fps']:6.1f} frames/s"
                  + ("" if "boxes_identical_to_sequential" not in row
                     else f"; boxes identical to sequential: {row['boxes_identical_to_sequential']}"), flush=True)
            if row["workers_end_s"]:
                print(f"{'':>12}  tracker time {row['device_s']:.1f} s, waiting for frames {row['wait_s']:.1f} s "
                      f"(summed over the workers); workers ran dry at "
                      f"{', '.join('%.1f' % e for e in row['workers_end_s'])} s", flush=True)
            if any(v is not None for v in row["workers_up_s"]):
                print(f"{'':>12}  Ray actors up at {', '.join('%.1f' % e for e in row['workers_up_s'])} s into the "
                      f"call, compiled (from the cache) in {', '.join('%.1f' % e for e in row['workers_compile_s'])} s",
                      flush=True)
        load1 = os.getloadavg()
        print(f"load average {load1[0]:.1f} / {load1[1]:.1f} / {load1[2]:.1f} at the end")
        base = next((r for r in rows if r["mode"] == "sequential"), None)
        print(f"\n{'mode':>12} {'e2e s':>7} {'e2e f/s':>8} {'ratio':>6} {'warm-up s':>10} {'ray init s':>11} "
              f"{'track s':>8} {'track f/s':>10} {'ratio':>6}")
        for r in rows:
            e_ratio = base["e2e_s"] / r["e2e_s"] if base else float("nan")
            t_ratio = base["tracking_s"] / r["tracking_s"] if base else float("nan")
            ray_init = "-" if r["ray_init_s"] is None else f"{r['ray_init_s']:.1f}"
            print(f"{r['mode']:>12} {r['e2e_s']:7.1f} {r['e2e_fps']:8.1f} {e_ratio:6.2f} {r['warm_up_s']:10.1f} "
                  f"{ray_init:>11} {r['tracking_s']:8.1f} {r['tracking_fps']:10.1f} {t_ratio:6.2f}")
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps(
                {"kind": "bench_ray", **run_info(argv),
                 "meta": {"jax": jax.__version__, "cpus": os.cpu_count(), "tracker": args.tracker,
                          "root": str(args.root), "frames": num_frames, "load_start": load0, "load_end": load1},
                 "rows": rows}, indent=1) + "\n")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
