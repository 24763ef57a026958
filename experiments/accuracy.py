"""How precise is each tracker variant on the dev sequences, sequence by sequence, beyond noise (paired intervals)?

    python experiments/accuracy.py --trackers staple,ours,exact=staple:geometry=exact \
        [--roots ../shared/data/sequences,$JAXSTAPLE_EXTRA_DATA] [--out /tmp/jaxstaple-acc] [--procs 2]
        [--compare ours:staple,staple:port] [--half a|b|all] [--table out.md] [--json out.json]

A tracker spec is `preset`, or `label=preset:field=value;field=value` (values parsed as Python literals).
Each (tracker, sequence) runs alone (js.track) in one of `--procs` worker processes, each pinned to its
own core; results are cached under OUT/<label>/<seq>.npz (boxes, per-frame diagnostics, step time), so a
rerun only tracks what is missing (delete the folder to redo it). `port` is pyCFTrackers' Staple from
../shared/data/reference. The halves: sequences sorted by name, alternating (a = even index, b = odd),
so tuning on one half and reporting the other is one flag.

Re-detection jumps: every frame whose re-detection was accepted is logged with the IoU (vs the ground
truth) of the box the CF alone proposed and of the accepted box; a jump "helped" when the IoU rose by
more than 0.1, "hurt" when it fell by more than 0.1.

--json writes every figure of the Markdown (experiments/doc_tables.py renders the docs' tables from it),
with full-precision floats and null for a missing figure: `json_record` below gives the layout. Besides the
whole run, "subsets" holds each set (root) and each half on its own: what `--roots DIR` and `--half a|b`
would print (the same sequences, the same bootstrap seed), and each dataset row (UAV123_10fps, DTB70, UAVDT,
OTB, other: experiments/devset.py reads it from the sequences' meta.json).

OUT/<label>/spec.json records the preset and overrides a label's results were tracked with; a later run that
gives the same label another spec is refused (`check_cache_label`). experiments/select.py tracks and scores
through `track_missing` and `collect` here, on the same cache.
"""
from __future__ import annotations

import argparse
import ast
import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import os
import pathlib
import sys
import time

import devset
import numpy as np
from doc_tables import run_info

HERE = pathlib.Path(__file__).resolve().parent
DEFAULT_ROOTS = [str(HERE.parent.parent / "shared" / "data" / "sequences"),
                 os.environ.get("JAXSTAPLE_EXTRA_DATA", str(pathlib.Path.home() / "jaxstaple-data" / "extra"))]
REFERENCE = HERE.parent.parent / "shared" / "data" / "reference" / "pycftrackers_staple"
# the paper's 42-dim template needs van de Weijer's table; without it the built-in approximation runs
_W2C = HERE.parent.parent / "shared" / "data" / "color_names" / "w2c.npy"
if "JAXSTAPLE_COLOR_NAMES" not in os.environ and _W2C.is_file():
    os.environ["JAXSTAPLE_COLOR_NAMES"] = str(_W2C)


def split_specs(text: str):
    """Split a comma-separated list of specs, keeping commas inside parentheses (tuple values)."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch == "("
        depth -= ch == ")"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    return [s for s in out + [cur] if s]


def parse_spec(spec: str):
    """'label=preset:a=1;b=x' -> (label, preset, overrides)."""
    label, _, rest = spec.partition("=") if "=" in spec.split(":")[0] else (spec.split(":")[0], "", spec)
    preset, _, over = rest.partition(":")
    overrides = {}
    for item in filter(None, over.split(";")):
        k, _, v = item.partition("=")
        try:
            overrides[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            overrides[k] = v
    return label, preset, overrides


def _pin(cores):
    """Pin this worker to the next free core of the pool's queue (one core per worker)."""
    if hasattr(os, "sched_setaffinity"):
        core = cores.get()
        if core is not None:
            os.sched_setaffinity(0, {core})


def _enable_compilation_cache():
    """Workers share JAX's persistent compilation cache ($JAXSTAPLE_ACC_JAX_CACHE, default
    ~/jaxstaple-data/jax-cache; empty: off): presets whose static parts agree (ours, ours_plus and their
    number overrides) run one program per (aspect bucket, frame size), compiled once for all of them.
    Measured under load on this 2-core machine: one compile of the ours program took 2.5-3.5 min."""
    folder = os.environ.get("JAXSTAPLE_ACC_JAX_CACHE", str(pathlib.Path.home() / "jaxstaple-data" / "jax-cache"))
    if folder:
        import jax
        jax.config.update("jax_compilation_cache_dir", folder)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def track_job(preset, overrides, frame_paths, init_box, out_path):
    """Worker: track one sequence, save boxes and diagnostics to out_path (.npz)."""
    import cv2
    if preset.startswith("opencv_"):
        return _opencv_job(preset, frame_paths, init_box, out_path)
    _enable_compilation_cache()
    import jaxstaple as js
    cfg = js.configs.by_name(preset, **overrides)
    frames = [np.ascontiguousarray(cv2.imread(p)[..., ::-1]) for p in frame_paths]
    js.track(cfg, frames[:2], init_box)            # compile outside the timed run
    t0 = time.perf_counter()
    boxes, outs = js.track(cfg, frames, init_box, return_outputs=True)
    elapsed = time.perf_counter() - t0
    fields = {k: np.stack([np.asarray(getattr(o, k)) for o in outs]) for k in outs[0]._fields} if outs else {}
    tmp = out_path.with_suffix(".tmp.npz")
    np.savez(tmp, boxes=boxes, seconds=elapsed, **fields)
    os.replace(tmp, out_path)
    return out_path.name


def _opencv_job(preset, frame_paths, init_box, out_path):
    """An OpenCV baseline (opencv_csrt, opencv_kcf: needs opencv-contrib) on BGR frames, timed per update;
    a failed update keeps the previous box, as `jaxstaple eval` does."""
    import cv2

    from jaxstaple.run.baselines import opencv_factory
    factory = opencv_factory(preset[len("opencv_"):])
    if factory is None:
        raise ValueError(f"this cv2 has no {preset} (install opencv-contrib-python-headless)")
    frames = [cv2.imread(p) for p in frame_paths]
    boxes = np.empty((len(frames), 4))
    boxes[0] = init_box
    tracker = factory()
    tracker.init(frames[0], tuple(int(np.floor(v + 0.5)) for v in init_box))
    t0 = time.perf_counter()
    for t in range(1, len(frames)):
        ok, rect = tracker.update(frames[t])
        boxes[t] = rect if ok else boxes[t - 1]
    elapsed = time.perf_counter() - t0
    tmp = out_path.with_suffix(".tmp.npz")
    np.savez(tmp, boxes=boxes, seconds=elapsed)
    os.replace(tmp, out_path)
    return out_path.name


def load_sequences(roots):
    from jaxstaple.datasets import load_dataset
    seqs = {}
    for root in roots:
        if not pathlib.Path(root).is_dir():
            print(f"skipped root {root}: not a folder", file=sys.stderr)
            continue
        found, failures = load_dataset(root, "auto", None)
        for f in failures:
            print(f"skipped {f.name}: {f.message}", file=sys.stderr)
        for s in found:
            seqs[s.name] = (s, pathlib.Path(root).name)
    return dict(sorted(seqs.items()))


def port_boxes(name, set_name):
    path = REFERENCE / set_name / f"{name}.txt"
    if not path.is_file():
        return None
    from jaxstaple.datasets.sequence import from_dataset_convention
    return from_dataset_convention(np.loadtxt(path, delimiter=",", ndmin=2), one_based=True)   # files are 1-based


def jumps(result, gt):
    """(iou_cf, iou_after) for each accepted re-detection frame of a result."""
    from jaxstaple.reference.tracker import center_to_box
    from jaxstaple.scoring import metrics
    if "redetect_accepted" not in result.files or "candidate_center_yx" not in result.files:
        return []
    acc = np.nonzero(result["redetect_accepted"])[0]
    out = []
    for i in acc:
        t = i + 1
        if np.isnan(gt[t]).any():
            continue
        box = result["boxes"][t]
        c = result["candidate_center_yx"][i]
        cf_box = center_to_box(c, box[[3, 2]])     # the CF's position with the accepted box's size
        out.append((float(metrics.iou(cf_box[None], gt[t][None])[0]), float(metrics.iou(box[None], gt[t][None])[0])))
    return out


def within_010(a, b):
    """(sequences whose precision differs by at most 0.10, sequences in common) of two score maps."""
    pa = {n: v[0] for n, v in a.items()}
    pb = {n: v[0] for n, v in b.items()}
    return sum(abs(pa[n] - pb[n]) <= 0.10 for n in pa if n in pb), len(set(pa) & set(pb))


def _num(x):
    """A float for JSON; None for a missing figure (NaN: no frames timed, no sequence scored)."""
    return None if x is None or math.isnan(x) else float(x)


def comparison_record(a, b, sa, sb):
    """compare.compare_scores of A and B as JSON (None when they share no sequence): what
    format_comparison prints, with full-precision floats, and for a pair with the port the count
    of sequences within 0.10 of precision."""
    from jaxstaple.scoring import compare
    try:
        c = compare.compare_scores(a, sa, b, sb)
    except ValueError:
        return None
    return {"a": a, "b": b, "sequences": len(c.sequences),
            "precision": dataclasses.asdict(c.precision), "auc": dataclasses.asdict(c.auc),
            "gained": [[s, d] for s, d in c.gained], "lost": [[s, d] for s, d in c.lost],
            "within_0_10": within_010(sa, sb)[0] if "port" in (a, b) else None}


def json_record(specs, names, set_of, half_of, scores, fps, jump_log, counts, pairs, set_order, rows=None):
    """Every figure of the Markdown output as one JSON-able dict:

    kind "accuracy"; flip_threshold, tie_tolerance (jaxstaple.scoring.compare's);
    sequences: [{name, set, half}] in table order;
    trackers: [{label, preset, overrides, sequences (how many scored), precision, auc (means over them),
               frames_per_s, redetect: {frames, accepted, helped, hurt},
               hurt_jumps: [[sequence, IoU of the CF box, IoU after]],
               per_sequence: {name: {set, half, precision, auc}}}];
    comparisons: [{a, b, sequences, precision: {metric, mean_a, mean_b, mean_diff, ci_low, ci_high, wins,
                  losses, ties}, auc: {...}, gained: [[sequence, difference]], lost: [...],
                  within_0_10: count or null (pairs with the port only)}], one per --compare pair;
    subsets: [{by: "set" | "half" | "dataset", name, sequences, means: {label: {precision, auc}}, comparisons: [...]}];
    with rows ({sequence: dataset row}, `dataset_rows`) each sequence also has its "dataset" and subsets hold
    one entry per dataset row (devset.ROWS) besides the sets and halves.
    """
    from jaxstaple.scoring import compare
    trackers = []
    for label, preset, over in specs:
        sc = {n: scores[label][n] for n in names if n in scores[label]}
        frames, accepted, helped, hurt = counts[label]
        trackers.append({
            "label": label, "preset": preset, "overrides": over, "sequences": len(sc),
            "precision": _num(np.mean([v[0] for v in sc.values()])) if sc else None,
            "auc": _num(np.mean([v[1] for v in sc.values()])) if sc else None,
            "frames_per_s": _num(fps[label]),
            "redetect": {"frames": frames, "accepted": accepted, "helped": helped, "hurt": hurt},
            "hurt_jumps": [[n, b, a] for n, b, a in jump_log[label] if b - a > 0.1],
            "per_sequence": {n: dict({"set": set_of[n], "half": half_of[n], "precision": _num(p), "auc": _num(a)},
                                     **({"dataset": rows[n]} if rows else {})) for n, (p, a) in sc.items()}})
    subsets = []
    groupings = [("set", set_of, set_order), ("half", half_of, "ab")] + ([("dataset", rows, devset.ROWS)] if rows else [])
    for by, group, order in groupings:
        for name in order:
            part = [n for n in names if group[n] == name]
            if not part:
                continue
            sub = {label: {n: scores[label][n] for n in part if n in scores[label]} for label, _, _ in specs}
            subsets.append({"by": by, "name": name, "sequences": len(part),
                            "means": {lb: {"precision": _num(np.mean([v[0] for v in s.values()])),
                                           "auc": _num(np.mean([v[1] for v in s.values()]))} for lb, s in sub.items() if s},
                            "comparisons": [c for c in (comparison_record(a, b, sub[a], sub[b]) for a, b in pairs) if c]})
    return {"kind": "accuracy", "flip_threshold": compare.FLIP_THRESHOLD, "tie_tolerance": compare.TIE_TOLERANCE,
            "sequences": [dict({"name": n, "set": set_of[n], "half": half_of[n]}, **({"dataset": rows[n]} if rows else {}))
                          for n in names],
            "trackers": trackers, "comparisons": [comparison_record(a, b, scores[a], scores[b]) for a, b in pairs],
            "subsets": subsets}


def _spec_record(preset, overrides):
    """What OUT/<label>/spec.json says a label's cached results were tracked with."""
    return {"preset": preset, "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in overrides.items()}}


def check_cache_label(out, label, preset, overrides):
    """Refuse a cache folder whose results belong to another configuration: OUT/<label>/spec.json records
    the preset and overrides a label was first tracked with (written here when missing), and a rerun that
    gives the same label another spec raises ValueError naming both, instead of scoring the old boxes
    under the new name."""
    folder = pathlib.Path(out) / label
    folder.mkdir(parents=True, exist_ok=True)
    want = _spec_record(preset, overrides)
    path = folder / "spec.json"
    if path.is_file():
        have = json.loads(path.read_text())
        if have != want:
            raise ValueError(f"{folder} holds results of {have}, not of {want}: give this tracker another label "
                             "or another --out")
    else:
        path.write_text(json.dumps(want, sort_keys=True) + "\n")


def track_missing(specs, names, seqs, out, procs):
    """Track every (tracker, sequence) of specs x names whose result file OUT/<label>/<seq>.npz is missing,
    tracker by tracker and longest sequences first, in `procs` pinned worker processes (track_job); a failed job is reported on
    stderr and the others go on. Results already there are never re-tracked."""
    out = pathlib.Path(out)
    todo = []
    for label, preset, over in specs:
        if label == "port":
            continue
        check_cache_label(out, label, preset, over)
        for n in names:
            p = out / label / f"{n}.npz"
            if not p.is_file():
                s = seqs[n][0]
                todo.append((len(s.frame_paths), label, preset, over, list(s.frame_paths), s.gt_xywh[0], p))
    # tracker by tracker (in --trackers order), longest sequences first: the workers then compile different
    # sequences' programs side by side, and a later tracker sharing a program finds it in the cache
    rank = {label: i for i, (label, _, _) in enumerate(specs)}
    todo.sort(key=lambda j: (rank[j[1]], -j[0]))
    if not todo:
        return
    ctx = multiprocessing.get_context("spawn")
    usable = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    t0 = time.time()
    # fresh workers every few jobs: each (config, aspect bucket, frame size) compiles its own program,
    # and workers that kept them all ran out of memory (LLVM "Cannot allocate memory") on 2 x 12 GB.
    # (max_tasks_per_child hung on Python 3.11 here, so: one pool per chunk of jobs.)
    chunk = 6 * procs
    done = 0
    for start in range(0, len(todo), chunk):
        cores = ctx.Queue()
        for i in range(procs):
            cores.put(usable[i % len(usable)] if usable else None)
        with concurrent.futures.ProcessPoolExecutor(procs, mp_context=ctx, initializer=_pin,
                                                    initargs=(cores,)) as pool:
            futs = {pool.submit(track_job, *j[2:]): j for j in todo[start:start + chunk]}
            for f in concurrent.futures.as_completed(futs):
                j = futs[f]
                done += 1
                try:
                    f.result()
                except Exception as e:  # report and go on: one broken sequence must not lose the others
                    print(f"FAILED {j[1]} {j[6].stem}: {e}", file=sys.stderr)
                print(f"[{done}/{len(todo)}] {j[1]} {j[6].stem} ({time.time() - t0:.0f} s)", file=sys.stderr,
                      flush=True)


def import_results(label, preset, overrides, folders, names, seqs, out):
    """Copy the results `jaxstaple eval` / `jaxstaple sweep` wrote for one tracker (FOLDER/<seq>.txt in the
    dataset's box convention, FOLDER/times/<seq>_time.txt) into the cache as OUT/<label>/<seq>.npz (0-based
    boxes, seconds = the summed step times), for every sequence of `names` that has one in some folder and
    no cached result yet; `label`'s spec.json is written or checked as for tracking (check_cache_label).
    Eval tracks on a padded canvas with one program per aspect bucket, where js.track compiles one per
    (bucket, frame size): 12 programs instead of 34 for the 46 dev sequences, and the boxes are those of
    tracking alone (docs/batch.md). The files hold no per-frame diagnostics, so re-detection counts of an
    imported label are unknown (`collect`). Returns how many were imported."""
    from jaxstaple.scoring import results
    out = pathlib.Path(out)
    check_cache_label(out, label, preset, overrides)
    done = 0
    for n in names:
        dest = out / label / f"{n}.npz"
        if dest.is_file():
            continue
        for folder in folders:
            folder = pathlib.Path(folder)
            if not (folder / f"{n}.txt").is_file():
                continue
            r = results.read_result(folder.parent, folder.name, seqs[n][0])
            seconds = float(np.sum(r.times[1:])) if r.times is not None else 0.0   # frame 0 is init
            tmp = dest.with_suffix(".tmp.npz")
            np.savez(tmp, boxes=r.boxes.astype(np.float32), seconds=seconds, imported_from=str(folder))
            os.replace(tmp, dest)
            done += 1
            break
    return done


def link_root(roots, folder):
    """One dataset folder of symlinks to every sequence folder of `roots` (the first root wins a name), so
    that `jaxstaple eval` sees all of them in one run: its padded canvas (and so its programs) is chosen
    over the whole set, and two roots would compile two sets. Returns the folder."""
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for root in roots:
        root = pathlib.Path(root)
        if not root.is_dir():
            continue
        for d in sorted(root.iterdir()):
            link = folder / d.name
            if d.is_dir() and not link.exists():
                link.symlink_to(d.resolve())
    return folder


def eval_missing(specs, names, seqs, out, eval_root, eval_out, procs=1):
    """Track the specs' missing (label, sequence) results with `jaxstaple eval`'s machinery
    (jaxstaple.run.evaluation.evaluate on `eval_root`, the preset with the spec's overrides, every field a
    StapleConfig field, static switches included) into EVAL_OUT/<label>/<preset>/<seq>.txt, then import them
    into the cache (import_results). Resumable: eval skips finished sequences, the import finished labels.
    One program per aspect bucket over the whole set instead of js.track's one per (bucket, frame size): the
    difference that makes a 46-sequence run of a new static switch fit this machine. The compile cache is
    accuracy.py's (_enable_compilation_cache). Re-detection counts of such labels are unknown."""
    from jaxstaple.run.evaluation import evaluate
    from jaxstaple.run.options import RunOptions
    _enable_compilation_cache()
    out, eval_out = pathlib.Path(out), pathlib.Path(eval_out)
    for label, preset, over in specs:
        if label == "port" or preset.startswith("opencv_"):
            continue
        check_cache_label(out, label, preset, over)
        todo = [n for n in names if not (out / label / f"{n}.npz").is_file()]
        if not todo:
            continue
        t0 = time.time()
        # every name, done or not: eval picks its canvas (and so its programs) from the selected sequences
        summary = evaluate(str(eval_root), [preset], str(eval_out / label),
                           RunOptions(sequences=tuple(names), config_overrides=over or None, report=False,
                                      progress=False, procs=procs))
        for line in summary.failed:
            print(f"FAILED {label} {line}", file=sys.stderr)
        got = import_results(label, preset, over, [eval_out / label / preset], names, seqs, out)
        print(f"{label}: {len(todo)} tracked by eval, {got} imported ({time.time() - t0:.0f} s)", file=sys.stderr,
              flush=True)


def collect(specs, names, seqs, out):
    """Score the cached results: (scores {label: {seq: (precision, auc)}}, fps {label: frames/s},
    jump_log {label: [(seq, IoU of the CF box, IoU after)]}, counts {label: (re-detection frames, accepted,
    helped, hurt)}, all None for a label with imported results). A (tracker, sequence) without a result file
    is left out of its map."""
    from jaxstaple.scoring import metrics
    out = pathlib.Path(out)
    scores, fps, jump_log, redet = {}, {}, {}, {}
    for label, _, _ in specs:
        scores[label] = {}
        frames_total, secs, jl, nre, unknown = 0, 0.0, [], 0, False
        for n in names:
            s, set_name = seqs[n]
            gt = s.gt_xywh
            if label == "port":
                boxes = port_boxes(n, set_name)
                if boxes is None:
                    continue
            else:
                p = out / label / f"{n}.npz"
                if not p.is_file():
                    continue
                r = np.load(p)
                boxes = r["boxes"]
                frames_total += len(boxes)
                secs += float(r["seconds"])
                jl += [(n,) + j for j in jumps(r, gt)]
                if "redetected" in r.files:
                    nre += int(r["redetected"].sum())
                elif "imported_from" in r.files:
                    unknown = True      # imported eval results hold no per-frame diagnostics: counts unknown
            sc = metrics.evaluate_sequence(boxes, gt, n)
            scores[label][n] = (sc.precision, sc.auc)
        fps[label] = frames_total / secs if secs else float("nan")
        jump_log[label], redet[label] = jl, (None if unknown else nre)
    counts = {}
    for label, _, _ in specs:
        jl = jump_log[label]
        if redet[label] is None:
            counts[label] = (None, None, None, None)
            continue
        counts[label] = (redet[label], len(jl), sum(after - before > 0.1 for _, before, after in jl),
                         sum(before - after > 0.1 for _, before, after in jl))
    return scores, fps, jump_log, counts


def dataset_rows(seqs, names):
    """{sequence: its per-dataset row} (devset.dataset_row: UAV123_10fps, DTB70, UAVDT, OTB, other)."""
    return {n: devset.describe(seqs[n][0])[0] for n in names}


def dataset_lines(specs, names, rows, scores):
    """The Markdown table of per-dataset means: one row per dataset (devset.ROWS order) and all."""
    labels = [label for label, _, _ in specs if scores[label]]
    lines = ["Per dataset (precision / AUC, means over the row's sequences):", "",
             "| dataset | sequences | " + " | ".join(labels) + " |", "|---|---:|" + "---:|" * len(labels)]
    for row in list(devset.ROWS) + ["all"]:
        part = [n for n in names if row == "all" or rows[n] == row]
        if not part:
            continue
        cells = []
        for label in labels:
            got = [scores[label][n] for n in part if n in scores[label]]
            cells.append(f"{np.mean([g[0] for g in got]):.3f} / {np.mean([g[1] for g in got]):.3f}" if got else "-")
        lines.append(f"| {row} | {len(part)} | " + " | ".join(cells) + " |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trackers", default="staple")
    ap.add_argument("--roots", default=",".join(DEFAULT_ROOTS))
    ap.add_argument("--out", default="/tmp/jaxstaple-acc")
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--compare", default="", help="A:B pairs, comma-separated (port = the reference Staple)")
    ap.add_argument("--half", default="all", choices=("a", "b", "all"))
    ap.add_argument("--sequences", default="")
    ap.add_argument("--table", help="also write the Markdown tables here")
    ap.add_argument("--json", help="also write every figure as JSON here (json_record: the layout)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE.parent))
    from jaxstaple.scoring import compare

    seqs = load_sequences(args.roots.split(","))
    # the halves: every loaded sequence by name, alternating, whatever --sequences selects
    half_of = {n: "ab"[i % 2] for i, n in enumerate(seqs)}
    names = [n for n in seqs if (not args.sequences or n in args.sequences.split(","))
             and args.half in ("all", half_of[n])]
    specs = [parse_spec(s) for s in split_specs(args.trackers)]
    out = pathlib.Path(args.out)
    track_missing(specs, names, seqs, out, args.procs)
    scores, fps, jump_log, counts = collect(specs, names, seqs, out)
    rows = dataset_rows(seqs, names)
    lines = [f"{len(names)} sequences ({args.half}); precision@20 / AUC, means over sequences", "",
             "| tracker | precision | AUC | frames/s | re-det. frames | accepted | helped | hurt |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for label, _, _ in specs:
        sc = scores[label]
        if not sc:
            continue
        p = np.mean([v[0] for v in sc.values()])
        a = np.mean([v[1] for v in sc.values()])
        frames, accepted, helped, hurt = counts[label]
        lines.append(f"| {label} ({len(sc)}) | {p:.3f} | {a:.3f} | {fps[label]:.1f} | {frames} | {accepted} | "
                     f"{helped} | {hurt} |")
    lines += ["", "Per-sequence precision:", "",
              "| sequence | " + " | ".join(l for l, _, _ in specs) + " |",
              "|---|" + "---:|" * len(specs)]
    for n in names:
        lines.append(f"| {n} | " + " | ".join(f"{scores[l][n][0]:.2f}" if n in scores[l] else "-"
                                              for l, _, _ in specs) + " |")
    lines += [""] + dataset_lines(specs, names, rows, scores)
    pairs = [tuple(pair.split(":")) for pair in filter(None, args.compare.split(","))]
    for a, b in pairs:
        lines += ["", compare.format_comparison(compare.compare_scores(a, scores[a], b, scores[b]))]
        if b == "port" or a == "port":
            close, common = within_010(scores[a], scores[b])
            lines.append(f"Per-sequence precision within 0.10: {close} of {common}.")
    for label, _, _ in specs:
        bad = [(n, round(b, 2), round(a, 2)) for n, b, a in jump_log[label] if b - a > 0.1]
        if bad:
            lines.append(f"\n{label}: jumps that hurt (sequence, IoU of the CF box, IoU after): {bad}")
    text = "\n".join(lines)
    print(text)
    if args.table:
        pathlib.Path(args.table).write_text(text + "\n")
    if args.json:
        record = json_record(specs, names, {n: seqs[n][1] for n in names}, half_of, scores, fps, jump_log, counts, pairs,
                             [pathlib.Path(r).name for r in args.roots.split(",")], rows)
        record.update(run_info(argv, note="frames/s: each sequence alone (js.track, frames decoded beforehand, compile "
                                          "excluded) in --procs pinned worker processes, measured by the run that "
                                          "tracked it (results are cached under --out): comparable within a run"))
        record.update(roots=args.roots.split(","), half=args.half, procs=args.procs)
        pathlib.Path(args.json).write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
