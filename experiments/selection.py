"""Does a choice among candidate configurations hold out of fold (folds grouped by source video)?

    python experiments/selection.py --candidates "ours,ours_plus,g3=ours:lambda_apce=0.3;lambda_f=0.4" \
        [--baselines staple] [--reference ours] [--k 4] [--seed 0] [--criterion precision|auc] \
        [--roots ../shared/data/sequences,$JAXSTAPLE_EXTRA_DATA] [--out DIR] [--procs 2] \
        [--table out.md] [--json out.json]

A tracker spec is accuracy.py's (`preset` or `label=preset:field=value;field=value`). Every (tracker,
sequence) is tracked once by accuracy.py's machinery (`track_missing`) into OUT/<label>/<seq>.npz and scored
from there (`collect`), so a rerun with more candidates tracks only the new ones, and accuracy.py with the
same --out reads the same boxes.

The selection, k-fold over sequences:

1. Folds (`make_folds`): sequences are grouped by source video (experiments/devset.py: the image folder of
   meta.json; Jogging-1/-2 share OTB's Jogging frames, group2_1/_2/_3 are sub-clips of UAV123's group2), and
   whole groups are dealt to k folds in an order fixed by --seed: largest group first, each to the fold
   with the fewest sequences of its dataset row (UAV123_10fps, DTB70, UAVDT, OTB, other), then the fewest
   sequences. The clips of one video never sit on both sides of a split.
2. For each fold f, the candidate with the best criterion on the other k - 1 folds is chosen (`choose`):
   --criterion precision (default) is the mean precision@20 over those sequences, ties broken by mean AUC,
   then by the order of --candidates; auc the other way round. The chosen candidate's scores on fold f are
   the out-of-fold scores of f's sequences (`out_of_fold`); fold f's own scores never enter its choice.
3. Reported: the out-of-fold mean over all sequences, its paired bootstrap interval against --reference
   (jaxstaple.scoring.compare, the same seed and resampling as accuracy.py), the sequences that flipped
   (precision changed by compare.FLIP_THRESHOLD or more: a track kept by one and lost by the other), and
   the same per dataset row and for the UAV rows together. In-sample means of every candidate are printed
   beside it for context; a preset's claim is the out-of-fold figure.

--json writes every figure (kind "selection"; `selection_record` gives the layout). `--import LABEL=DIR` takes a
tracker's boxes from `jaxstaple eval` / `jaxstaple sweep` result folders instead of tracking it here (one
program per aspect bucket on a padded canvas instead of one per bucket and frame size; the same boxes):
re-detection counts are then unknown ("-"). `--eval-out DIR` does the tracking that way itself for every
candidate and baseline still missing (`accuracy.eval_missing`, any StapleConfig field, static switches
included: DIR/<label>/<preset>/<seq>.txt, over DIR/_root, a folder of links to every root), then imports:
12 programs per static configuration for the 46 instead of 34, the same boxes (docs/results.md).

(Not `experiments/select.py`: that name is the standard library's `select`, and with experiments/ first on
sys.path, as it is for every script here, multiprocessing's `selectors` imported that file instead and
accuracy.py stopped at its imports.)
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import sys
from collections.abc import Callable, Mapping, Sequence

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
UAV_ROWS = ("UAV123_10fps", "DTB70", "UAVDT")      # the aerial rows, reported together as "UAV"
CRITERIA = ("precision", "auc")


def make_folds(groups: Mapping[str, str], k: int, seed: int, strata: Mapping[str, str] | None = None) -> dict[str, int]:
    """{sequence: fold in 0..k-1}, whole groups (groups: {sequence: group}) to one fold each.

    Groups are dealt largest first (ties in an order drawn with `seed`), each to the fold with the fewest
    sequences of the group's stratum (strata: {sequence: row}; a group's stratum is its first member's in
    sorted order), then the fewest sequences, then the lowest index. Deterministic for a seed; needs at
    least k groups."""
    if k < 2:
        raise ValueError(f"k must be at least 2, got {k}")
    members: dict[str, list[str]] = {}
    for name in sorted(groups):
        members.setdefault(groups[name], []).append(name)
    if len(members) < k:
        raise ValueError(f"{len(members)} source videos cannot fill {k} folds")
    keys = sorted(members)
    order = np.random.default_rng(seed).permutation(len(keys))
    dealt = sorted((keys[i] for i in order), key=lambda g: -len(members[g]))    # stable: the seed breaks ties
    total = [0] * k
    per_row: list[dict[str, int]] = [{} for _ in range(k)]
    fold_of: dict[str, int] = {}
    for g in dealt:
        row = strata[members[g][0]] if strata else ""
        f = min(range(k), key=lambda i: (per_row[i].get(row, 0), total[i], i))
        for name in members[g]:
            fold_of[name] = f
        total[f] += len(members[g])
        per_row[f][row] = per_row[f].get(row, 0) + len(members[g])
    return fold_of


def criterion_key(scores: Mapping[str, tuple[float, float]], names: Sequence[str], criterion: str) -> tuple[float, float]:
    """The value to maximise over `names`: (mean precision, mean AUC) for "precision", (AUC, precision) for "auc"."""
    p = float(np.mean([scores[n][0] for n in names]))
    a = float(np.mean([scores[n][1] for n in names]))
    return (p, a) if criterion == "precision" else (a, p)


def choose(candidates: Sequence[str], scores: Mapping[str, Mapping[str, tuple[float, float]]],
           train: Sequence[str], criterion: str = "precision") -> str:
    """The candidate with the largest criterion_key over the training sequences; the first listed wins a tie."""
    best, best_key = None, None
    for label in candidates:
        key = criterion_key(scores[label], train, criterion)
        if best_key is None or key > best_key:
            best, best_key = label, key
    return best


@dataclasses.dataclass(frozen=True)
class OutOfFold:
    """The result of `out_of_fold`."""

    scores: dict[str, tuple[float, float]]          # sequence -> the (precision, auc) of its fold's choice
    chosen: dict[int, str]                          # fold -> the candidate chosen without it
    source: dict[str, str]                          # sequence -> that candidate's label
    train: dict[int, dict[str, tuple[float, float]]]   # fold -> {candidate: criterion_key on the other folds}


def out_of_fold(candidates: Sequence[str], scores: Mapping[str, Mapping[str, tuple[float, float]]],
                folds: Mapping[str, int], criterion: str = "precision",
                chooser: Callable[..., str] = choose) -> OutOfFold:
    """For each fold, choose among `candidates` on the other folds' sequences (chooser(candidates, scores,
    train, criterion)) and take the chosen one's scores on the fold's own. Every candidate needs a score
    on every sequence of `folds` (ValueError naming what is missing: a choice over unequal sets is not a
    choice)."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    for label in candidates:
        missing = sorted(set(folds) - set(scores[label]))
        if missing:
            raise ValueError(f"{label} has no result for {', '.join(missing)}")
    oof, chosen, source, train_keys = {}, {}, {}, {}
    for f in sorted(set(folds.values())):
        held = sorted(n for n in folds if folds[n] == f)
        train = sorted(n for n in folds if folds[n] != f)
        label = chooser(list(candidates), scores, train, criterion)
        chosen[f] = label
        train_keys[f] = {c: criterion_key(scores[c], train, criterion) for c in candidates}
        for n in held:
            oof[n] = scores[label][n]
            source[n] = label
    return OutOfFold(oof, chosen, source, train_keys)


def _mean(scores, names, i):
    vals = [scores[n][i] for n in names if n in scores]
    return float(np.mean(vals)) if vals else float("nan")


def _subsets(names, rows):
    """(name, sequences) of each dataset row present, the UAV rows together, and all."""
    out = [(r, [n for n in names if rows[n] == r]) for r in _row_order()]
    out.append(("UAV (" + " + ".join(UAV_ROWS) + ")", [n for n in names if rows[n] in UAV_ROWS]))
    out.append(("all", list(names)))
    return [(r, part) for r, part in out if part]


def _row_order():
    import devset
    return devset.ROWS


def _comparison_dict(c):
    return {"a": c.a, "b": c.b, "sequences": len(c.sequences), "precision": dataclasses.asdict(c.precision),
            "auc": dataclasses.asdict(c.auc), "gained": [list(x) for x in c.gained], "lost": [list(x) for x in c.lost]}


def selection_record(specs, candidates, reference, names, rows, videos, folds, result, scores, counts, args):
    """Every figure of the Markdown as one JSON-able dict:

    kind "selection"; k, seed, criterion, reference, flip_threshold;
    candidates / baselines: [{label, preset, overrides}];
    sequences: [{name, dataset, video, fold, chosen (the candidate its fold's choice took)}];
    folds: [{fold, sequences, chosen, train: {candidate: [criterion value, tie-break value]}}];
    trackers: [{label, candidate (bool), precision, auc (in-sample means over all), redetect: {frames, accepted,
               helped, hurt}, per_sequence: {name: [precision, auc]}}];
    out_of_fold: {precision, auc, per_sequence: {name: [precision, auc]}};
    subsets: [{name, sequences, means: {label | "out-of-fold": [precision, auc]},
               comparison: out-of-fold vs reference (compare_scores' fields, gained / lost: [[sequence, d]])}];
    comparisons: out-of-fold vs reference and each candidate vs reference over all.
    """
    from jaxstaple.scoring import compare
    oof = result.scores
    subsets = []
    for name, part in _subsets(names, rows):
        sub_oof = {n: oof[n] for n in part}
        means = {label: [_mean(scores[label], part, 0), _mean(scores[label], part, 1)] for label, _, _ in specs}
        means["out-of-fold"] = [_mean(sub_oof, part, 0), _mean(sub_oof, part, 1)]
        c = compare.compare_scores("out-of-fold", sub_oof, reference, {n: scores[reference][n] for n in part})
        subsets.append({"name": name, "sequences": len(part), "means": means, "comparison": _comparison_dict(c)})
    comparisons = [_comparison_dict(compare.compare_scores("out-of-fold", oof, reference, scores[reference]))]
    comparisons += [_comparison_dict(compare.compare_scores(c, scores[c], reference, scores[reference]))
                    for c in candidates if c != reference]
    spec_of = {label: {"label": label, "preset": preset, "overrides": over} for label, preset, over in specs}
    return {
        "kind": "selection", "k": args.k, "seed": args.seed, "criterion": args.criterion, "reference": reference,
        "flip_threshold": compare.FLIP_THRESHOLD,
        "candidates": [spec_of[c] for c in candidates],
        "baselines": [spec_of[label] for label, _, _ in specs if label not in candidates],
        "sequences": [{"name": n, "dataset": rows[n], "video": videos[n], "fold": folds[n], "chosen": result.source[n]}
                      for n in names],
        "folds": [{"fold": f, "sequences": sorted(n for n in names if folds[n] == f), "chosen": result.chosen[f],
                   "train": {c: list(v) for c, v in result.train[f].items()}} for f in sorted(result.chosen)],
        "trackers": [{"label": label, "candidate": label in candidates,
                      "precision": _mean(scores[label], names, 0), "auc": _mean(scores[label], names, 1),
                      "redetect": dict(zip(("frames", "accepted", "helped", "hurt"), counts[label])),
                      "per_sequence": {n: list(scores[label][n]) for n in names if n in scores[label]}}
                     for label, _, _ in specs],
        "out_of_fold": {"precision": _mean(oof, names, 0), "auc": _mean(oof, names, 1),
                        "per_sequence": {n: list(oof[n]) for n in names}},
        "subsets": subsets, "comparisons": comparisons}


def markdown(record) -> str:
    """The selection's tables from its record (what the script prints)."""
    from jaxstaple.scoring.markdown import md_escape
    ref = record["reference"]
    labels = [t["label"] for t in record["trackers"]]
    crit = record["criterion"]
    lines = [f"{len(record['sequences'])} sequences, {record['k']} folds grouped by source video (seed "
             f"{record['seed']}); choice by mean {crit} on the other folds; reference {ref}", "",
             "| fold | sequences | chosen | " + " | ".join(f"{md_escape(c['label'])} (train)" for c in record["candidates"])
             + " |", "|---:|---:|---|" + "---:|" * len(record["candidates"])]
    for f in record["folds"]:
        lines.append(f"| {f['fold']} | {len(f['sequences'])} | {md_escape(f['chosen'])} | "
                     + " | ".join(f"{f['train'][c['label']][0]:.3f}" for c in record["candidates"]) + " |")
    lines += ["", "| tracker | precision | AUC | re-det. frames | accepted | helped | hurt |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for t in record["trackers"]:
        r = {k: ("-" if v is None else v) for k, v in t["redetect"].items()}   # None: imported, not counted
        kind = " (candidate, in-sample)" if t["candidate"] else ""
        lines.append(f"| {md_escape(t['label'])}{kind} | {t['precision']:.3f} | {t['auc']:.3f} | {r['frames']} | "
                     f"{r['accepted']} | {r['helped']} | {r['hurt']} |")
    o = record["out_of_fold"]
    lines.append(f"| **out-of-fold** | **{o['precision']:.3f}** | **{o['auc']:.3f}** | | | | |")
    ref_prec = {t["label"]: t["per_sequence"] for t in record["trackers"]}[ref]
    # a flip as "name (reference's precision -> the other's)": the difference alone hides a 0.95 -> 0.60
    fmt = lambda items: ", ".join(f"{md_escape(s)} ({ref_prec[s][0]:.2f} -> {ref_prec[s][0] + d:.2f})"
                                  for s, d in items) or "none"
    lines += ["", f"Per dataset (precision / AUC; out-of-fold - {ref}: precision difference, bootstrap 95% interval, "
              "won / lost / tied; flips):", "",
              "| dataset | sequences | " + " | ".join(md_escape(x) for x in labels) + " | out-of-fold | "
              f"out-of-fold - {md_escape(ref)} | AUC difference | flips |",
              "|---|---:|" + "---:|" * (len(labels) + 1) + "---|---|---|"]
    for s in record["subsets"]:
        c = s["comparison"]
        p, a = c["precision"], c["auc"]
        cells = " | ".join(f"{s['means'][x][0]:.3f} / {s['means'][x][1]:.3f}" for x in labels + ["out-of-fold"])
        lines.append(f"| {s['name']} | {s['sequences']} | {cells} | {p['mean_diff']:+.3f} [{p['ci_low']:+.3f}, "
                     f"{p['ci_high']:+.3f}], {p['wins']} / {p['losses']} / {p['ties']} | {a['mean_diff']:+.3f} "
                     f"[{a['ci_low']:+.3f}, {a['ci_high']:+.3f}] | gained {fmt(c['gained'])}; lost {fmt(c['lost'])} |")
    lines += ["", "Paired against the reference over all sequences (bootstrap 95% interval of the mean difference):", "",
              "| A | precision A - " + md_escape(ref) + " | AUC A - " + md_escape(ref)
              + " | won / lost / tied | gained (>= flip) | lost (>= flip) |", "|---|---|---|---|---|---|"]
    for c in record["comparisons"]:
        p, a = c["precision"], c["auc"]
        lines.append(f"| {md_escape(c['a'])} | {p['mean_diff']:+.3f} [{p['ci_low']:+.3f}, {p['ci_high']:+.3f}] | "
                     f"{a['mean_diff']:+.3f} [{a['ci_low']:+.3f}, {a['ci_high']:+.3f}] | {p['wins']} / {p['losses']} / "
                     f"{p['ties']} | {fmt(c['gained'])} | {fmt(c['lost'])} |")
    lines += ["", "Per sequence (precision; the out-of-fold column is its fold's choice):", "",
              "| sequence | dataset | video | fold | " + " | ".join(md_escape(x) for x in labels) + " | out-of-fold (from) |",
              "|---|---|---|---:|" + "---:|" * len(labels) + "---|"]
    per = {t["label"]: t["per_sequence"] for t in record["trackers"]}
    for s in record["sequences"]:
        n = s["name"]
        cells = " | ".join(f"{per[x][n][0]:.2f}" if n in per[x] else "-" for x in labels)
        lines.append(f"| {md_escape(n)} | {s['dataset']} | {md_escape(s['video'])} | {s['fold']} | {cells} | "
                     f"{record['out_of_fold']['per_sequence'][n][0]:.2f} ({md_escape(s['chosen'])}) |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", required=True, help="tracker specs to choose among (accuracy.py's syntax)")
    ap.add_argument("--baselines", default="", help="tracker specs reported beside them, never chosen")
    ap.add_argument("--reference", default="ours", help="the label the out-of-fold figure is paired against")
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--criterion", default="precision", choices=CRITERIA)
    ap.add_argument("--roots", default=None, help="comma-separated dataset folders (default: accuracy.py's)")
    ap.add_argument("--out", default="/tmp/jaxstaple-acc", help="the result cache (accuracy.py's --out)")
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--sequences", default="", help="comma-separated names (default: every loaded sequence)")
    ap.add_argument("--import", dest="imports", action="append", default=[], metavar="LABEL=DIR[:DIR...]",
                    help="take LABEL's results from `jaxstaple eval` / `sweep` folders (DIR/<seq>.txt) instead of "
                         "tracking them (accuracy.import_results); repeatable")
    ap.add_argument("--eval-out", metavar="DIR",
                    help="track missing results with `jaxstaple eval`'s machinery (accuracy.eval_missing: one program "
                         "per aspect bucket over all the sequences, static switches included) into DIR/<label>/, "
                         "over a folder of links to every root (DIR/_root), and import them; re-detection counts "
                         "are then unknown")
    ap.add_argument("--eval-procs", type=int, default=1, help="eval's worker processes with --eval-out (default 1)")
    ap.add_argument("--table", help="also write the Markdown here")
    ap.add_argument("--json", help="also write every figure as JSON here (selection_record: the layout)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE.parent))
    sys.path.insert(0, str(HERE))
    import accuracy  # sets JAXSTAPLE_COLOR_NAMES for the workers, as accuracy.py's own runs do
    import devset
    from doc_tables import run_info

    roots = (args.roots or ",".join(accuracy.DEFAULT_ROOTS)).split(",")
    seqs = accuracy.load_sequences(roots)
    names = [n for n in seqs if not args.sequences or n in args.sequences.split(",")]
    cand_specs = [accuracy.parse_spec(s) for s in accuracy.split_specs(args.candidates)]
    base_specs = [accuracy.parse_spec(s) for s in accuracy.split_specs(args.baselines)]
    specs = base_specs + [s for s in cand_specs if s[0] not in {b[0] for b in base_specs}]
    candidates = [label for label, _, _ in cand_specs]
    labels = [label for label, _, _ in specs]
    if len(set(labels)) != len(labels):
        ap.error("a label is given twice")
    if args.reference not in labels:
        ap.error(f"--reference {args.reference} is not among the candidates or baselines")
    if "port" in candidates:
        ap.error("port (the reference port's boxes) cannot be a candidate")
    spec_of = {label: (preset, over) for label, preset, over in specs}
    for item in args.imports:
        label, _, folders = item.partition("=")
        if label not in spec_of or not folders:
            ap.error(f"--import {item}: give LABEL=DIR with LABEL one of the candidates or baselines")
        got = accuracy.import_results(label, *spec_of[label], folders.split(os.pathsep), names, seqs, pathlib.Path(args.out))
        print(f"{label}: {got} results imported", file=sys.stderr)
    if args.eval_out:
        root = accuracy.link_root(roots, pathlib.Path(args.eval_out) / "_root")
        accuracy.eval_missing(specs, names, seqs, pathlib.Path(args.out), root, pathlib.Path(args.eval_out),
                              args.eval_procs)
    accuracy.track_missing(specs, names, seqs, pathlib.Path(args.out), args.procs)
    scores, _, _, counts = accuracy.collect(specs, names, seqs, pathlib.Path(args.out))
    described = {n: devset.describe(seqs[n][0]) for n in names}
    rows = {n: d[0] for n, d in described.items()}
    videos = {n: d[1] for n, d in described.items()}
    folds = make_folds(videos, args.k, args.seed, strata=rows)
    try:
        result = out_of_fold(candidates, scores, folds, args.criterion)
        missing = sorted(set(names) - set(scores[args.reference]))
        if missing:
            raise ValueError(f"{args.reference} has no result for {', '.join(missing)}")
    except ValueError as e:
        print(f"error: {e} (see the FAILED lines above; rerun to track what is missing)", file=sys.stderr)
        return 2
    record = selection_record(specs, candidates, args.reference, names, rows, videos, folds, result, scores, counts, args)
    text = markdown(record)
    print(text)
    if args.table:
        pathlib.Path(args.table).write_text(text + "\n")
    if args.json:
        record.update(run_info(argv, note="scores of the cached results under --out; no timing figures"))
        record.update(roots=roots, out=args.out)
        pathlib.Path(args.json).write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
