"""Where the test suite's compile time goes: totals, per test file, and the programs over 1 s by kind, from the
per-test compile log that tests/conftest.py writes with JAXSTAPLE_TEST_COMPILE_LOG=FOLDER.

    JAXSTAPLE_TEST_COMPILE_LOG=/tmp/clog python -m pytest -q
    python experiments/compile_log.py /tmp/clog [--files 30] [--heavy 1.0]

Answers: how much of the tier's CPU is tracing, lowering and backend compiling, which files hold the heavy programs,
and how many of those there are (docs/results.md, "Test suite": the floor).
"""
from __future__ import annotations

import argparse
import collections
import json
import pathlib

KINDS = {"jit(advance)": "lane programs (advance: vmapped init + step)", "jit(checked_step)": "one sequence's step",
         "jit(step)": "one sequence's step", "jit(checked_init)": "one sequence's init", "jit(init)": "one sequence's init"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=pathlib.Path, help="the JAXSTAPLE_TEST_COMPILE_LOG folder (<worker>.jsonl)")
    parser.add_argument("--files", type=int, default=30, help="test files to list (most compile time first)")
    parser.add_argument("--heavy", type=float, default=1.0, help="backend seconds from which a program is heavy")
    args = parser.parse_args()
    rows = [json.loads(line) for path in sorted(args.folder.glob("*.jsonl")) for line in path.read_text().splitlines()]
    if not rows:
        raise SystemExit(f"compile_log: no <worker>.jsonl rows in {args.folder}")
    total = {k: sum(r[k] for r in rows) for k in ("trace_s", "lower_s", "compile_s", "compiles", "cache_hits")}
    print(f"{len(rows)} tests compiled something: trace {total['trace_s']:.0f} s, lower {total['lower_s']:.0f} s, "
          f"backend {total['compile_s']:.0f} s; {total['compiles']} backend compiles, {total['cache_hits']} cache hits")
    files: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0.0, 0, 0])
    kinds: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0])
    heavy_tests, heavy_trace = 0, 0.0
    for r in rows:
        heavy = [p for p in r["programs"] if p[1] > args.heavy]
        f = files[r["test"].split("::")[0]]
        f[0] += r["trace_s"] + r["lower_s"] + r["compile_s"]
        f[1] += r["compile_s"]
        f[2] += r["compiles"]
        f[3] += len(heavy)
        if heavy:
            heavy_tests += 1
            heavy_trace += r["trace_s"] + r["lower_s"]
        for name, seconds, _ in heavy:
            kind = kinds[KINDS.get(name.split(" ")[0], "other (tests' own jits of steps, crops, MFO)")]
            kind[0] += 1
            kind[1] += seconds
    print("\n| compile s (trace+lower+backend) | backend s | compiles | heavy | test file |\n|---:|---:|---:|---:|---|")
    for name, (all_s, backend, n, heavy) in sorted(files.items(), key=lambda kv: -kv[1][0])[:args.files]:
        print(f"| {all_s:.1f} | {backend:.1f} | {n} | {heavy} | {name} |")
    print(f"\n| programs over {args.heavy:g} s | backend s | kind |\n|---:|---:|---|")
    for kind, (n, seconds) in sorted(kinds.items(), key=lambda kv: -kv[1][1]):
        print(f"| {n} | {seconds:.1f} | {kind} |")
    print(f"\nthe {heavy_tests} tests that compile them: {heavy_trace:.0f} s of tracing and lowering")


if __name__ == "__main__":
    main()
