#!/usr/bin/env bash
# Every user-visible output of the CLI on a dataset and a synthetic tree, for before/after checks of a refactor:
#   experiments/tools/golden_outputs.sh CODE_DIR OUT_DIR [DATASET_ROOT]   (default ../shared/data/sequences)
# then compare two runs with experiments/tools/golden_compare.py OUT_A OUT_B. CODE_DIR is a checkout (a worktree of
# the commit before, say): its jaxstaple is the one run. OUT_DIR is replaced.
set -u
CODE=$(cd "$1" && pwd); OUT=$2; DEV=${3:-$CODE/../shared/data/sequences}
rm -rf "$OUT"; mkdir -p "$OUT"; OUT=$(cd "$OUT" && pwd)
export PYTHONPATH=$CODE
cd "$CODE"
J="python -m jaxstaple.cli"
step() { local name=$1; shift; "$@" > "$OUT/$name.stdout" 2> "$OUT/$name.stderr"; echo "$name $?" >> "$OUT/codes"; }
python -c "import jaxstaple; print(jaxstaple.__file__)" > "$OUT/which.txt"
step eval $J eval "$DEV" --trackers staple,ours --out "$OUT/dev" --procs 2 --no-progress
step report $J report "$OUT/dev" --root "$DEV"
step report_pysot $J report "$OUT/dev" --root "$DEV" --protocol pysot
for to in pysot pytracking got10k uav123-mat vot lasot trackingnet; do
  step "export_$to" $J export "$OUT/dev" --root "$DEV" --to $to --dest "$OUT/export/$to"
done
step syn python experiments/make_synthetic_benchmark.py --sequences 4 --frames 40 "$OUT/syn"
step sweep $J sweep "$OUT/syn" --tracker staple --set learning_rate_cf=0.01,0.02 --out "$OUT/sweep" --procs 2 --no-progress
step syneval $J eval "$OUT/syn" --trackers staple --out "$OUT/syneval" --no-progress
step demo $J demo --frames 30 --out "$OUT/demo"
echo done >> "$OUT/codes"
