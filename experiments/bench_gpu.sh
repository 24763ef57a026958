#!/usr/bin/env bash
# What do lanes buy on an accelerator? The figures of docs/batch.md in one command, in under 10 minutes,
# written to one JSON file:
#
#   experiments/bench_gpu.sh [OUT_JSON] [ROOT]
#
# 1. the batched step alone at B = 1, 16, 64, 256, 1024 on 1280x720 frames, staple and ours: compile
#    time, frames/s, state bytes per lane, device peak memory (bench_batch.py --step-sweep);
# 2. a whole benchmark end to end with decoding (bench_batch.py on ROOT, or on a synthetic 1280x720
#    tree of 32 x 100 frames written first): sequential, B = 16 and 64, preloaded and decoded, lanes fed
#    whole frames, crops with the lanes grouped by crop class (what eval runs) and crops of one size for
#    every lane (--crop full,auto,single: equal boxes, bytes per lane-step, idle fraction and calls in the
#    table; on a GPU a call costs about the same whatever its lanes, so grouping, which runs the groups one
#    after another on fewer lanes, may lose there what it wins on a CPU: docs/batch.md "On an accelerator";
#    --tail none: the tail widths would add compiles, not figures).
# Runs from the source tree (PYTHONPATH), with the jax the machine has. OUT_JSON defaults to
# $OUT/bench_gpu.json where $OUT is set (the device tool), else /tmp/bench_gpu.json.
set -euo pipefail
cd "$(dirname "$0")/.."
result=${1:-${OUT:-/tmp}/bench_gpu.json}
root=${2:-}
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1 JAXSTAPLE_CACHE_DIR=""
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -c "import jax; print('jax', jax.__version__, jax.devices())"
start=$(date +%s)
timeout 260 python3 experiments/bench_batch.py --step-sweep 1,16,64,256,1024 --trackers staple,ours \
    --time-budget 200 --json "$work/step.json" || echo "step sweep stopped early (exit $?)"
if [ -z "$root" ]; then
    python3 experiments/make_synthetic_benchmark.py "$work/bench" --sequences 32 --frames 100
    root="$work/bench"
fi
workers=$(( $(nproc) > 2 ? $(nproc) - 2 : 1 ))
timeout 270 python3 experiments/bench_batch.py "$root" --batch-sizes 16,64 --workers "$workers" --crop full,auto,single --tail none \
    --json "$work/e2e.json" || echo "end-to-end run stopped early (exit $?)"
python3 - "$work" "$result" "$start" <<'PY'
import json, pathlib, sys, time
work, result, start = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), int(sys.argv[3])
merged = {"seconds": round(time.time() - start, 1)}
for part in ("step", "e2e"):
    f = work / f"{part}.json"
    merged[part] = json.loads(f.read_text()) if f.is_file() else None
result.write_text(json.dumps(merged, indent=1) + "\n")
print(f"wrote {result} ({merged['seconds']} s)")
PY
