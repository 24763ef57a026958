"""Is a 9-point grid faster as one `jaxstaple sweep` than as 9 separate `jaxstaple eval` runs?

    python experiments/bench_sweep.py ROOT [--tracker ours] [--set lambda_apce=0.2,0.3,0.4 --set lambda_f=0.3,0.4,0.5]
        [--modes sweep,evals,evals@old,evals-nocache,sweep@preoptax] [--tree old=DIR --tree preoptax=DIR]
        [--sequences a,b] [--work DIR] [--json OUT]

Every run is a fresh `nice` Python process, one after another, timed from the outside (wall clock:
interpreter start, imports, dataset loading, compiling, tracking, the report), as a user would run
the commands:

- `sweep`: `jaxstaple.run.sweep.sweep(ROOT, tracker, grid, OUT)`, the whole grid in one process;
- `evals`: one `jaxstaple.run.evaluation.evaluate(ROOT, (tracker,), OUT_i,
  RunOptions(config_overrides=setting_i))` process per setting (what `jaxstaple eval` runs, plus the override the
  CLI has no flag for);
- `evals-nocache`: `evals` without the persistent compilation cache;
- `<mode>@<label>`: that mode with the tree `--tree <label>=DIR` first on sys.path (e.g. `evals@old`:
  `git archive` of the commit before the static/traced split, where every setting has programs of its
  own; `sweep@preoptax`: the sweep before the model updates went through optax).

Each mode gets a fresh persistent compilation cache folder (`JAXSTAPLE_CACHE_DIR`, enabled as the CLI
enables it; `evals-nocache`: none), shared by the processes of that mode, so a mode's later processes
may load programs its earlier ones compiled. Each process is timed by wall clock and by CPU seconds
(user + system, all threads: steadier than wall time when other users load the machine), with the
1-minute load average before and after. Each process reports its own counts: traces of the batched
programs (`jaxstaple.batch.program._TRACES`, summed over every program), XLA backend compilations and
persistent-cache hits (jax.monitoring). At the end the box files of every pair of modes are compared, file
by file.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np
from doc_tables import run_info

CHILD = textwrap.dedent('''
    import json, sys, time
    t_start = time.perf_counter()
    mode, root, tracker, out, settings, report_path, sequences = sys.argv[1:8]
    settings = json.loads(settings)
    sequences = sequences.split(",") if sequences else None
    counts = {"backend_compiles": 0, "cache_hits": 0, "compile_s": 0.0}
    import jax
    def on_duration(event, duration, **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            counts["backend_compiles"] += 1
            counts["compile_s"] += duration
    def on_event(event, **kw):
        if event == "/jax/compilation_cache/cache_hits":
            counts["cache_hits"] += 1
    jax.monitoring.register_event_duration_secs_listener(on_duration)
    jax.monitoring.register_event_listener(on_event)
    from jaxstaple.cli.streams import cache_note
    from jaxstaple.run.compilation_cache import enable_compilation_cache
    enable_compilation_cache(cache_note)
    from jaxstaple.batch import program
    from jaxstaple.run.options import RunOptions
    if mode == "sweep":
        from jaxstaple.run.sweep import sweep
        summary = sweep(root, tracker, settings, out, RunOptions(progress=False, sequences=sequences))
        grid = summary.sweep
        info = {"frames": grid.frames, "seconds": grid.seconds, "compile_s": grid.compile_s,
                "programs": grid.programs, "traces": grid.traces, "failed": summary.failed}
    else:
        from jaxstaple.run.evaluation import evaluate
        summary = evaluate(root, (tracker,), out, RunOptions(progress=False, config_overrides=settings,
                                                             sequences=sequences))
        t = summary.trackers[tracker]
        info = {"frames": t.frames, "seconds": t.seconds, "compile_s": t.compile_s, "failed": summary.failed}
    info["traces"] = sum(program._TRACES.values())   # every program's traces (num_traces: one program's)
    info["jax_compile_s"] = counts.pop("compile_s")
    info.update(counts)
    info["in_process_s"] = time.perf_counter() - t_start
    info["jaxstaple"] = __import__("jaxstaple").__file__
    open(report_path, "w").write(json.dumps(info))
''')


def _grid(items):
    settings = {}
    for item in items:
        name, _, values = item.partition("=")
        settings[name] = [float(v) if "." in v or "e" in v else int(v) for v in values.split(",")]
    return [dict(zip(settings, combo)) for combo in itertools.product(*settings.values())], settings


def _run(mode, root, tracker, out, settings, cache, pythonpath=None, sequences=""):
    env = dict(os.environ, JAXSTAPLE_CACHE_DIR=cache)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.NamedTemporaryFile("r", suffix=".json") as report:
        load0, usage0 = os.getloadavg()[0], resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(["nice", sys.executable, "-c", CHILD, mode, str(root), tracker, str(out),
                               json.dumps(settings), report.name, sequences or ""], env=env, capture_output=True,
                              text=True, cwd=tempfile.gettempdir())
        wall = time.perf_counter() - t0
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise SystemExit(f"{mode} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        info = json.loads(pathlib.Path(report.name).read_text())
    info["wall_s"] = wall
    # CPU seconds of the process (user + system, all its threads): less sensitive than wall time to
    # other users' load on a shared machine; and the 1-minute load average before and after
    info["cpu_s"] = (usage.ru_utime - usage0.ru_utime) + (usage.ru_stime - usage0.ru_stime)
    info["load"] = [load0, os.getloadavg()[0]]
    return info


def _compare(reference: pathlib.Path, other: pathlib.Path):
    """(files byte-equal, files compared, max abs box difference in px) between two result folders."""
    same = total = 0
    worst = 0.0
    for path in sorted(reference.glob("*.txt")):
        total += 1
        twin = other / path.name
        if twin.read_bytes() == path.read_bytes():
            same += 1
            continue
        a = np.loadtxt(path, delimiter=","), np.loadtxt(twin, delimiter=",")
        worst = max(worst, float(np.nanmax(np.abs(a[0] - a[1]))))
    return same, total, worst


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root")
    p.add_argument("--tracker", default="ours")
    p.add_argument("--set", dest="settings", action="append", default=None)
    p.add_argument("--modes", default="sweep,evals,evals@old")
    p.add_argument("--sequences", default="", help="only these sequences (a,b,...)")
    p.add_argument("--tree", action="append", default=[], metavar="LABEL=DIR",
                   help="a source tree for the modes named <mode>@LABEL (e.g. old=/tmp/old: the code before the split)")
    p.add_argument("--work", default=None, help="folder for the result folders and caches (default: a temp dir)")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    items = args.settings or ["lambda_apce=0.2,0.3,0.4", "lambda_f=0.3,0.4,0.5"]
    points, settings = _grid(items)
    work = pathlib.Path(args.work or tempfile.mkdtemp(prefix="bench_sweep_"))
    work.mkdir(parents=True, exist_ok=True)
    from jaxstaple.run.sweep import setting_name
    names = [setting_name(args.tracker, pt) for pt in points]
    root = pathlib.Path(args.root).resolve()
    record = {"kind": "bench_sweep", **run_info(argv, note="wall and CPU seconds of fresh nice processes, one after another"),
              "root": str(root), "tracker": args.tracker, "settings": settings, "modes": {}}
    trees = dict(t.split("=", 1) for t in args.tree)
    for mode in args.modes.split(","):
        kind, _, label = mode.partition("@")
        cache = "" if kind == "evals-nocache" else str(work / f"cache-{mode}")
        pythonpath = None
        if label:
            if label not in trees:
                raise SystemExit(f"{mode} needs --tree {label}=DIR")
            pythonpath = str(pathlib.Path(trees[label]).resolve())
        runs = []
        t0 = time.perf_counter()
        if kind == "sweep":
            runs.append(_run("sweep", root, args.tracker, work / mode, settings, cache, pythonpath, args.sequences))
        else:
            for i, pt in enumerate(points):
                runs.append(_run("eval", root, args.tracker, work / mode / f"{i}", pt, cache, pythonpath,
                                 args.sequences))
                print(f"  {mode} {i + 1}/{len(points)}: {runs[-1]['wall_s']:.1f} s", file=sys.stderr, flush=True)
        total = time.perf_counter() - t0
        record["modes"][mode] = {"wall_s": total, "runs": runs, "cpu_s": sum(r["cpu_s"] for r in runs),
                                 "load": [min(r["load"][0] for r in runs), max(r["load"][1] for r in runs)],
                                 "traces": sum(r["traces"] for r in runs),
                                 "backend_compiles": sum(r["backend_compiles"] for r in runs),
                                 "cache_hits": sum(r["cache_hits"] for r in runs),
                                 "compile_s": sum(r["compile_s"] for r in runs),
                                 "tracking_s": sum(r["seconds"] for r in runs),
                                 "frames": sum(r["frames"] for r in runs)}
        m = record["modes"][mode]
        print(f"{mode}: {total:.1f} s wall, {m['cpu_s']:.1f} s CPU, load {m['load']}, {m['frames']} frames, "
              f"traces {m['traces']}, backend compiles {m['backend_compiles']}, cache hits {m['cache_hits']}, "
              f"compile {m['compile_s']:.1f} s, tracking {m['tracking_s']:.1f} s", file=sys.stderr, flush=True)

    def folder(mode, i, name):
        return work / mode / name if mode.startswith("sweep") else work / mode / f"{i}" / args.tracker

    for a, b in itertools.combinations(record["modes"], 2):     # every pair of modes, file by file
        same = total = 0
        worst = 0.0
        for i, name in enumerate(names):
            s_, t_, w_ = _compare(folder(a, i, name), folder(b, i, name))
            same, total, worst = same + s_, total + t_, max(worst, w_)
        record.setdefault("pairs", {})[f"{a} vs {b}"] = {"byte_equal": same, "files": total, "max_abs_px": worst}
        print(f"{a} vs {b}: {same}/{total} box files byte-equal, max abs difference {worst:.3g} px", file=sys.stderr)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps({"modes": {m: {k: v for k, v in r.items() if k != "runs"} for m, r in record["modes"].items()},
                      "pairs": record.get("pairs", {})}, indent=1))


if __name__ == "__main__":
    main()
