"""Does batched evaluation (jaxstaple.batch) track more frames per second than sequences one by one?

    python experiments/bench_batch.py [ROOT] [--batch-sizes 1,4,16,64] [--tracker staple]
                                      [--max-frames N] [--workers 4] [--procs 1,2] [--proc-workers N]
                                      [--crop full,auto,single] [--tail auto,none]

ROOT defaults to ../shared/data/sequences (the dev sequences). Every mode tracks the same frames
(the first --max-frames of each sequence, all by default), in one run:

  sequential/preloaded  each sequence alone through `make_tracker` (unpadded frames), one after
                        another, frames already in memory: the tracker alone
  sequential/e2e        the same, each frame decoded (`frames.decode_frame`, the decoder of `track` and
                        `eval`) right before its step: decode not overlapped
  batch B/preloaded     the lane scheduler with B lanes, frames in memory
  batch B/e2e           the lane scheduler fed by `io.frames.FrameReader` (a decode thread pool)
                        (each batch row once per --crop mode: lanes carry whole canvas frames, "full",
                        or crops around what the step reads, "auto", with the lanes grouped by crop
                        class as `jaxstaple eval` runs them (`batch.GeometryScheduler`), or "single",
                        one crop size for every lane (no grouping); KiB/lane-step = frame pixels
                        handed to `advance` per lane slot, "fallbacks" = calls run on a larger crop)
                        and once per --tail mode: "auto", the tail shrinks to B/2 ... 1 lanes
                        (`batch.tail_widths`), "none", B lanes to the end; "ms/slot" = compute
                        seconds per lane slot (busy or idle), "idle" = the fraction of slots idle)
  procs P/e2e           P worker processes, each pinned to its own cores, each a lane scheduler with
                        B = 1 and its own decode pool (--proc-workers threads), pulling sequences
                        longest first from a shared queue and writing result files into a temporary
                        folder: what `jaxstaple eval --procs P --batch-size 1` runs (jaxstaple.run.procs)

    python experiments/bench_batch.py --step-sweep 1,16,64,256,1024 --trackers staple,ours [--json OUT]

--step-sweep measures the batched step alone (`batch.advance_fn`) on a synthetic 1280x720 sequence
(--sweep-frame-hw), the same frames in every lane, already on the device: compile time (the first
call), frames/s (B lanes x steps / time, the boxes fetched to the host every step, as an evaluation
needs them), the state's bytes per lane, and the device's peak memory where the backend reports it
(`Device.memory_stats`, GPUs). A batch size whose projected time exceeds --time-budget is skipped.

Compilation is done before timing (a warm-up per program) and reported apart. The columns say where
the time goes: compute (time in the tracker: `advance` calls, or init/step with the box fetched),
decode (time spent decoding, or waiting for decoded frames in the batched e2e runs, i.e. what the
pool did not hide) and pack (padding frames into the canvas); for procs rows these are summed over
the workers (so compute can exceed the wall time). The ratio compares a mode with the sequential
run of the same kind (preloaded with preloaded, e2e with e2e). Worker processes compile (spawn,
import, compile) before they all start together: that time is reported apart.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import os
import pathlib
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np
from doc_tables import run_info

import jaxstaple as js
from jaxstaple import batch
from jaxstaple.batch import program as batch_program
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.datasets import load_dataset
from jaxstaple.io.frames import FrameReader, decode_frame, read_ahead_depth

DEFAULT_ROOT = pathlib.Path("..") / "shared" / "data" / "sequences"


def load(root, max_frames):
    seqs, failures = load_dataset(root)
    for f in failures:
        print(f"skipped {f}", file=sys.stderr)
    if max_frames:
        seqs = [dataclasses.replace(s, frame_paths=s.frame_paths[:max_frames], gt_xywh=s.gt_xywh[:max_frames])
                for s in seqs]
    return seqs


def sequential(tracker, seqs, frames=None):
    """Each sequence alone, one after another. frames: preloaded list per sequence, or None to decode
    each frame just before its step. Returns (wall_s, compute_s, decode_s)."""
    compute = decode = 0.0
    t_start = time.perf_counter()
    for i, seq in enumerate(seqs):
        for t, path in enumerate(seq.frame_paths):
            t0 = time.perf_counter()
            frame = frames[i][t] if frames is not None else decode_frame(path)[0]
            t1 = time.perf_counter()
            if t == 0:
                state = tracker.init(frame, seq.init_box_xywh)
                jax.block_until_ready(state.center_yx)
            else:
                state, out = tracker.step(state, frame)
                np.asarray(out.box_xywh)           # the box on the host, as an evaluation needs it
            decode += t1 - t0
            compute += time.perf_counter() - t1
    return time.perf_counter() - t_start, compute, decode


def batched(config, seqs, batch_size, canvas_hw, sizes, frames=None, pool=None, depth=8, crop="full", boxes=(),
            tail="auto"):
    """All sequences through the lane scheduler. crop: "full" (whole canvas frames), "auto" (crops, the lanes
    grouped by crop class as `jaxstaple eval` runs them: `batch.GeometryScheduler`, each group's crop sized
    from its jobs' first boxes) or "single" (one LaneScheduler, one crop size from the median of `boxes`,
    (init_box_xywh, frame_hw) pairs, else of these sequences' first boxes: the crops before the grouping);
    tail: "auto" (shrink in the tail) or "none". Returns (wall_s, the scheduler's LaneStats, its crop sizes:
    a list of (h, w), empty for whole frames)."""
    tails = "auto" if tail == "auto" else ()
    pairs = list(boxes) or [(s.init_box_xywh, sizes[s.name]) for s in seqs]
    scheduler: batch.GeometryScheduler | batch.LaneScheduler
    if crop == "auto":
        scheduler = batch.GeometryScheduler(config, batch_size=batch_size, canvas_hw=canvas_hw, crop_hw="auto",
                                            tail=tails)
        scheduler.warm_up(pairs, tail=True)
    else:
        scheduler = batch.LaneScheduler(config, batch_size=batch_size, canvas_hw=canvas_hw,
                                        crop_hw="auto" if crop == "single" else crop, tail=tails)
        scheduler.choose_crop(pairs)
        scheduler.warm_up(tail=True)          # the tail widths' programs too (with crops: at their first tail)
    order = sorted(range(len(seqs)), key=lambda i: -seqs[i].num_frames)   # longest first, as jaxstaple.run.evaluation does
    seqs = [seqs[i] for i in order]
    frames = None if frames is None else [frames[i] for i in order]
    if frames is not None:
        jobs = [batch.Job(s.name, iter(f), sizes[s.name], s.init_box_xywh, s.num_frames) for s, f in zip(seqs, frames)]
    else:
        jobs = (batch.Job(s.name, FrameReader(pool, s.frame_paths, sizes[s.name], depth=depth), sizes[s.name],
                          s.init_box_xywh, s.num_frames) for s in seqs)
    compiled = scheduler.stats.warm_up_s       # compiles before the clock
    t0 = time.perf_counter()
    for res in scheduler.run(jobs):
        if res.error:
            raise RuntimeError(f"{res.job.name}: {res.error}")
    # a crop size or tail width met for the first time compiles during the run (outside every frame's
    # time, in warm_up_s): not timed here
    wall = time.perf_counter() - t0 - (scheduler.stats.warm_up_s - compiled)
    crops = (scheduler.crop_sizes if isinstance(scheduler, batch.GeometryScheduler)
             else [scheduler.crop_hw] if scheduler.crop_hw else [])
    return wall, scheduler.stats, crops


def in_procs(name, config, seqs, procs, canvas_hw, sizes, decode_threads):
    """All sequences on `procs` pinned worker processes (jaxstaple.run.procs.ProcsEngine, B = 1 each),
    results into a temporary folder. Returns the EngineStats (warm_up_s: spawn + compile; run_s: the tracking wall)."""
    from jaxstaple.io.progress import SequenceProgress as Progress
    from jaxstaple.run.options import RunOptions
    from jaxstaple.run.procs import ProcsEngine
    from jaxstaple.run.tasks import Jobs, RunJob
    failures = []

    def on_end(job, error, damaged):
        if error:
            failures.append(f"{job.seq.name}: {error}")
    with tempfile.TemporaryDirectory(prefix="bench_procs_") as out:
        order = sorted(seqs, key=lambda s: -s.num_frames)        # longest first, as eval hands them out
        jobs = Jobs(name, config, tuple(RunJob(s, name) for s in order), sizes, canvas_hw, out)
        options = RunOptions(batch_size=1, workers=decode_threads, procs=procs)
        stats = ProcsEngine().run(jobs, options, on_end, Progress(name, len(seqs), enabled=False))
    if failures:
        raise RuntimeError("; ".join(failures))
    return stats


def _device_memory():
    """(bytes in use, peak bytes) of the first device, or (None, None) where the backend does not say."""
    stats = jax.devices()[0].memory_stats() if hasattr(jax.devices()[0], "memory_stats") else None
    if not stats:
        return None, None
    return stats.get("bytes_in_use"), stats.get("peak_bytes_in_use")


def step_sweep(tracker_names, batch_sizes, frame_hw=(720, 1280), target_hw=(80, 60), steps=20,
               time_budget_s=300.0, fixed_area=None):
    """Frames/s of the batched step for each tracker and B (see the module docstring). Returns rows."""
    from jaxstaple.core.geometry import geometry_for
    from jaxstaple.io.synthetic import make_sequence
    seq = make_sequence(steps + 1, frame_hw, target_hw, seed=3, speed=4.0)
    rows = []
    spent = 0.0
    for name in tracker_names:
        config = js.configs.by_name(name)
        if fixed_area:
            config = dataclasses.replace(config, fixed_area=fixed_area)
        box = np.asarray(seq.boxes_xywh[0], np.float32)
        geometry = geometry_for(config, box, frame_hw)
        table = batch_program.color_table(config)
        last_per_frame = None
        for b in batch_sizes:
            if last_per_frame is not None and spent + last_per_frame * b * (steps + 2) > time_budget_s:
                rows.append({"tracker": name, "batch_size": b, "skipped": "over the time budget"})
                print(f"{name:>7} B={b:5d}: skipped (projected over the {time_budget_s:.0f} s budget)", flush=True)
                continue
            advance = batch.advance_fn(config, geometry, tuple(frame_hw), b)
            state = batch.empty_state(config, geometry, tuple(frame_hw), b)
            state_bytes = sum(leaf.nbytes for leaf in jax.tree.leaves(state)) / b
            lanes = lambda a: jnp.broadcast_to(jnp.asarray(a), (b,) + np.shape(a))   # noqa: E731
            hw = lanes(np.asarray(frame_hw, np.float32))
            boxes = lanes(box)
            keys = lanes(batch.default_key())
            on, off = jnp.ones(b, bool), jnp.zeros(b, bool)
            t0 = time.perf_counter()
            frame0 = lanes(seq.frames[0])
            state, out, _ = advance(state, batch.LaneInputs(frame0, hw, boxes, keys, on, on), table)  # trace + compile + init
            jax.block_until_ready(state)
            compile_s = time.perf_counter() - t0
            seconds = 0.0
            for t in range(1, steps + 1):
                frame = lanes(seq.frames[t])
                jax.block_until_ready(frame)
                t0 = time.perf_counter()
                state, out, _ = advance(state, batch.LaneInputs(frame, hw, boxes, keys, off, on), table)
                np.asarray(out.box_xywh)
                seconds += time.perf_counter() - t0
            in_use, peak = _device_memory()
            fps = b * steps / seconds
            last_per_frame = seconds / (b * steps)
            spent += compile_s + seconds
            rows.append({"tracker": name, "batch_size": b, "frame_hw": list(frame_hw), "steps": steps,
                         "compile_s": compile_s, "frames_per_s": fps, "ms_per_call": 1e3 * seconds / steps,
                         "state_bytes_per_lane": state_bytes, "device_bytes_in_use": in_use,
                         "device_peak_bytes": peak})
            mem = "" if peak is None else f", device peak {peak / 2**20:.0f} MiB"
            print(f"{name:>7} B={b:5d}: compile {compile_s:6.1f} s, {fps:9.1f} frames/s "
                  f"({1e3 * seconds / steps:7.2f} ms per call), state {state_bytes / 2**10:.0f} KiB per lane{mem}",
                  flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", default=str(DEFAULT_ROOT))
    ap.add_argument("--batch-sizes", default="1,4,16,64")
    ap.add_argument("--tracker", default="staple", help="a jaxstaple preset (configs.by_name)")
    ap.add_argument("--max-frames", type=int, default=0, help="first N frames of each sequence (0: all)")
    ap.add_argument("--fixed-area", type=float, default=None, help="override the config's fixed_area (quick runs)")
    ap.add_argument("--workers", type=int, default=min(4, os.cpu_count() or 1), help="decode threads")
    ap.add_argument("--procs", default="", help="worker-process counts for the 'procs P' e2e rows, e.g. 1,2")
    ap.add_argument("--proc-workers", type=int, default=None,
                    help="decode threads per worker process (default: jaxstaple.run.procs' default)")
    ap.add_argument("--step-sweep", default="", metavar="B,...",
                    help="only the batched-step sweep at these batch sizes (synthetic frames, see above)")
    ap.add_argument("--trackers", default="staple,ours", help="presets of the step sweep")
    ap.add_argument("--sweep-frame-hw", default="720,1280", help="frame size H,W of the step sweep")
    ap.add_argument("--sweep-steps", type=int, default=20, help="timed steps per batch size")
    ap.add_argument("--time-budget", type=float, default=300.0, help="seconds the step sweep may take")
    ap.add_argument("--crop", default="full,auto",
                    help="lane inputs of the batch rows, a list of full (whole canvas frames), auto (crops around "
                         "what the step reads, the lanes grouped by crop class, docs/batch.md: what eval runs) and "
                         "single (crops of one size for every lane: no grouping), e.g. full,auto: a row per batch "
                         "size each")
    ap.add_argument("--tail", default="auto",
                    help="tail of the batch rows, a list of auto (shrink to fewer lanes when no job is left) and "
                         "none (B lanes to the end), e.g. auto,none: a row per batch size and crop each")
    ap.add_argument("--json", help="write every figure of this run to this JSON file")
    args = ap.parse_args(argv)
    tails = [t.strip() for t in args.tail.split(",") if t.strip()]
    if not tails or set(tails) - {"auto", "none"}:
        ap.error(f"--tail takes auto and/or none, got {args.tail!r}")
    crops = [c.strip() for c in args.crop.split(",") if c.strip()]
    if not crops or set(crops) - {"full", "auto", "single"}:
        ap.error(f"--crop takes full, auto and/or single, got {args.crop!r}")
    meta = {"jax": jax.__version__, "platform": jax.devices()[0].platform, "device": str(jax.devices()[0]),
            "cpus": os.cpu_count()}
    if args.step_sweep:
        rows = step_sweep([t.strip() for t in args.trackers.split(",") if t.strip()],
                          [int(b) for b in args.step_sweep.split(",") if b.strip()],
                          tuple(int(v) for v in args.sweep_frame_hw.split(",")), steps=args.sweep_steps,
                          time_budget_s=args.time_budget, fixed_area=args.fixed_area)
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps({"kind": "bench_batch", **run_info(argv), "meta": meta,
                                                           "step_sweep": rows}, indent=1) + "\n")
        return
    sizes_b = [int(b) for b in args.batch_sizes.split(",") if b.strip()]
    procs_list = [int(p) for p in args.procs.split(",") if p.strip()]
    # one geometry for every lane: this benchmark measures the batched program itself (with the default
    # "bucketed" geometry, eval runs one such program per aspect bucket: docs/design.md)
    config = js.configs.by_name(args.tracker, geometry="fixed")
    if args.fixed_area:
        config = dataclasses.replace(config, fixed_area=args.fixed_area)
    seqs = load(args.root, args.max_frames)
    if not seqs:
        raise SystemExit(f"no sequences under {args.root}")
    num_frames = sum(s.num_frames for s in seqs)
    load0 = os.getloadavg()
    print(f"jax {jax.__version__} on {jax.devices()[0].platform} ({os.cpu_count()} cpus), tracker {args.tracker}, "
          f"{len(seqs)} sequences, {num_frames} frames, {args.workers} decode threads; "
          f"load average {load0[0]:.1f} / {load0[1]:.1f} / {load0[2]:.1f} (1/5/15 min) at start", flush=True)

    t0 = time.perf_counter()
    frames = [[decode_frame(p)[0] for p in s.frame_paths] for s in seqs]
    decode_1t = time.perf_counter() - t0
    sizes = {s.name: f[0].shape[:2] for s, f in zip(seqs, frames)}
    canvas = (max(h for h, _ in sizes.values()), max(w for _, w in sizes.values()))
    pixels = sum(f[0].shape[0] * f[0].shape[1] * len(f) for f in frames)
    with concurrent.futures.ThreadPoolExecutor(args.workers) as pool:
        t0 = time.perf_counter()
        list(pool.map(decode_frame, [p for s in seqs for p in s.frame_paths]))
        decode_pool = time.perf_counter() - t0
    print(f"decode: {num_frames / decode_1t:.0f} frames/s on one thread, {num_frames / decode_pool:.0f} frames/s "
          f"on {args.workers} threads ({pixels / num_frames / 1e6:.2f} Mpixel per frame on average); "
          f"canvas {canvas[1]}x{canvas[0]}", flush=True)

    rows = []
    tracker = js.make_tracker(config, fixed_geometry(config))
    t0 = time.perf_counter()
    for hw in sorted(set(sizes.values())):      # warm-up: one (init, step) compile per frame size
        s, f = next((s, f) for s, f in zip(seqs, frames) if sizes[s.name] == hw)
        jax.block_until_ready(tracker.step(tracker.init(f[0], s.init_box_xywh), f[1 % len(f)]))
    print(f"sequential: compiled {len(set(sizes.values()))} frame sizes in {time.perf_counter() - t0:.1f} s", flush=True)
    wall, compute, decode = sequential(tracker, seqs, frames)
    frame_bytes = pixels * 3 / num_frames          # each step gets its own unpadded frame
    rows.append(("sequential", "-", "preloaded", wall, compute, decode, 0.0, "-", frame_bytes, 0, "-",
                 compute / num_frames, 0.0))
    wall, compute, decode = sequential(tracker, seqs, None)
    rows.append(("sequential", "-", "e2e", wall, compute, decode, 0.0, "-", frame_bytes, 0, "-",
                 compute / num_frames, 0.0))
    base = {"preloaded": rows[0][3], "e2e": rows[1][3]}
    _print_rows(rows[:2], num_frames, base)

    with concurrent.futures.ThreadPoolExecutor(args.workers) as pool:
        boxes = [(s.init_box_xywh, sizes[s.name]) for s in seqs]   # "auto" crops: one size for every row
        for b in sizes_b:
            for crop, tail in [(c, t) for c in crops for t in tails]:
                t0 = time.perf_counter()     # warm-up: compile this B's program on a two-frame job
                s0, f0 = seqs[0], frames[0]
                batched(config, [dataclasses.replace(s0, frame_paths=s0.frame_paths[:2], gt_xywh=s0.gt_xywh[:2])],
                        b, canvas, sizes, [f0[:2]], crop=crop, boxes=boxes, tail=tail)
                print(f"batch {b} ({crop}, tail {tail}): compiled in {time.perf_counter() - t0:.1f} s", flush=True)
                new = []
                wall, st, _ = batched(config, seqs, b, canvas, sizes, frames, crop=crop, boxes=boxes, tail=tail)
                new.append(_batch_row(b, "preloaded", wall, st, crop, tail))
                depth = read_ahead_depth(b)
                wall, st, crop_hw = batched(config, seqs, b, canvas, sizes, None, pool, depth, crop=crop, boxes=boxes,
                                            tail=tail)
                new.append(_batch_row(b, "e2e", wall, st, crop, tail))
                _print_rows(new, num_frames, base)
                print(f"           {st.calls} calls, {st.lane_slots} lane slots for {num_frames} frames "
                      f"({1 - num_frames / st.lane_slots:.0%} of the slots idle; {st.shrinks} shrinks in the "
                      f"tail); lanes carry {_carried(crop_hw)}, {st.fallback_calls} calls on a larger crop or whole "
                      f"frames (fallback)", flush=True)
                rows += new

    for p in procs_list:
        st = in_procs(args.tracker, config, seqs, p, canvas, sizes, args.proc_workers)
        cores = " | ".join("all" if c is None else ",".join(map(str, c)) for c in st.cores)
        print(f"procs {p}: {st.procs} workers on cores {cores}, {st.decode_threads} decode thread(s) each; "
              f"spawn + compile {st.warm_up_s:.1f} s (excluded); workers ran dry at "
              f"{', '.join('%.1f' % w.end_s for w in st.workers)} s", flush=True)
        lanes = st.lanes
        slot_bytes = lanes.pixel_bytes / lanes.lane_slots if lanes.lane_slots else float("nan")
        slots = lanes.lane_slots or num_frames
        new = [(f"procs {p}", 1, "e2e", st.run_s, lanes.device_s, lanes.wait_s, lanes.pack_s, "full", slot_bytes,
                lanes.fallback_calls, "-", lanes.device_s / slots, 1 - num_frames / slots)]
        _print_rows(new, num_frames, base)
        rows += new
    load1 = os.getloadavg()
    print(f"\nload average {load1[0]:.1f} / {load1[1]:.1f} / {load1[2]:.1f} at the end")
    print("\nsummary")
    _print_rows(rows, num_frames, base, header=True)
    if args.json:
        keys = ("mode", "batch_size", "kind", "wall_s", "compute_s", "decode_s", "pack_s", "crop",
                "pixel_bytes_per_lane_step", "fallback_calls", "tail", "compute_s_per_lane_slot", "idle_fraction")
        table = [dict(zip(keys, r), frames_per_s=num_frames / r[3], ratio=base[r[2]] / r[3]) for r in rows]
        pathlib.Path(args.json).write_text(json.dumps({"kind": "bench_batch", **run_info(argv),
                                                       "meta": dict(meta, tracker=args.tracker, root=args.root,
                                                                    frames=num_frames, workers=args.workers),
                                                       "dataset_runs": table}, indent=1) + "\n")


def _batch_row(b, kind, wall, st, crop, tail):
    """A summary row of one lane-scheduler run; pixel bytes per lane step = bytes of frame pixels handed to
    `advance` over the lane slots (the lanes of every call: idle lanes' inputs move too); compute per lane
    slot = device seconds over those slots; idle = the fraction of slots without a frame."""
    return ("batch", b, kind, wall, st.device_s, st.wait_s, st.pack_s, crop,
            st.pixel_bytes / st.lane_slots, st.fallback_calls, tail, st.device_s / st.lane_slots,
            1 - st.lane_frames / st.lane_slots)


def _carried(sizes):
    return "whole canvas frames" if not sizes else ", ".join(f"{w}x{h}" for h, w in sizes) + " crops"


def _print_rows(rows, num_frames, base, header=True):
    if header:
        print(f"{'mode':>10} {'B':>3} {'kind':>9} {'wall s':>8} {'frames/s':>9} {'ratio':>6} "
              f"{'compute s':>10} {'decode s':>9} {'pack s':>7} {'crop':>5} {'tail':>5} {'ms/slot':>8} {'idle':>5} "
              f"{'KiB/lane-step':>13} {'fallbacks':>9}")
    for mode, b, kind, wall, compute, decode, pack, crop, slot_bytes, fallbacks, tail, per_slot, idle in rows:
        print(f"{mode:>10} {b!s:>3} {kind:>9} {wall:8.1f} {num_frames / wall:9.1f} {base[kind] / wall:6.2f} "
              f"{compute:10.1f} {decode:9.1f} {pack:7.1f} {crop:>5} {tail:>5} {1e3 * per_slot:8.2f} {idle:5.0%} "
              f"{slot_bytes / 1024:13.1f} {fallbacks:9d}", flush=True)


if __name__ == "__main__":
    main()
