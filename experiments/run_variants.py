"""How do the trackers and their ablations compare on a benchmark root (precision, success, re-detection, frames/s)?

    python experiments/run_variants.py ROOT [--set NAME] [--out table.md] [--sequences a,b] [--format auto]
                                       [--json OUT.json]

Sets: variants (the presets and each change on its own), geometry (fixed / exact / 2-tap patches),
lambdas (a 3 x 3 grid of lambda_apce x lambda_f), tune (history x gate x updates while unreliable, the
grid of docs/results.md "Confidence gate"), tune2 (three more all-frame-history rows of that table),
tune3 (reliable-only history with the scale frozen), search (re-detection region 4 / 5 / 6 target
sizes), accept (acceptance ratio and margin), updates (normal / slow / freeze).
For paired comparisons over the 31 sequences with intervals use experiments/accuracy.py instead.

Each sequence is tracked alone (js.track), one after another; frames are decoded before timing, and
frames/s counts the steps after the first one of each sequence (compilation excluded). Numbers are
means over sequences (frames with NaN ground truth left out), as `jaxstaple report` computes them.
--json writes the table's figures: rows [{tracker, precision, auc, redetect_fraction, frames_per_s,
per_sequence: {name: {precision, auc}}}].
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time

import cv2
import numpy as np
from doc_tables import run_info

import jaxstaple as js
from jaxstaple import configs
from jaxstaple.datasets import load_dataset
from jaxstaple.scoring import metrics


def variant_set(name: str) -> dict:
    """name -> StapleConfig for one experiment set."""
    staple, mf, ours = configs.staple(), configs.staple_mf(), configs.ours()
    r = dataclasses.replace
    if name == "variants":
        return {
            "staple": staple,
            "staple_mf": mf,
            "ours": ours,
            "ours_occlusion": configs.ours_occlusion(),
            "staple + adaptive fusion": r(staple, adaptive_fusion=True),
            "staple_mf + gaussian init": r(mf, mfo_gaussian_init=True),
            "staple_mf + pheromone": r(mf, mfo_pheromone=True),
            "staple_mf + 42-dim template": r(mf, template_kind="cn_grey_hog"),
            "ours - adaptive fusion": r(ours, adaptive_fusion=False),
            "ours, HOG-only template": r(ours, template_kind="hog"),
        }
    if name == "geometry":
        return {"staple fixed": staple, "staple exact": r(staple, geometry="exact"),
                "staple fixed, taps 2": r(staple, subwindow_taps=2)}
    if name == "lambdas":
        return {f"ours lambda_apce={a} lambda_f={f}": r(ours, lambda_apce=a, lambda_f=f)
                for a in (0.3, 0.4, 0.5) for f in (0.5, 0.6, 0.7)}
    if name == "tune":
        out = {}
        for a, f in ((0.2, 0.3), (0.3, 0.4), (0.4, 0.5)):
            for u in ("normal", "slow", "freeze"):
                out[f"ours all-frame history, lambda_apce={a} lambda_f={f}, {u} updates"] = r(
                    ours, history_reliable_only=False, lambda_apce=a, lambda_f=f, unreliable_update=u)
        return out
    if name == "tune2":
        return {f"ours all-frame history, lambda_apce={a} lambda_f={f}, {u} updates": r(
                    ours, history_reliable_only=False, lambda_apce=a, lambda_f=f, unreliable_update=u)
                for a, f, u in ((0.4, 0.5, "freeze"), (0.3, 0.4, "freeze"), (0.4, 0.5, "slow"))}
    if name == "tune3":
        return {f"ours reliable-only history, lambda_apce={a} lambda_f={f}, {u}, scale frozen": r(
                    ours, history_reliable_only=True, lambda_apce=a, lambda_f=f, unreliable_update=u,
                    freeze_scale_while_unreliable=True)
                for a, f, u in ((0.3, 0.4, "freeze"), (0.2, 0.3, "freeze"), (0.3, 0.4, "slow"))}
    if name == "search":
        return {f"ours, search region {k} target sizes": r(ours, redetect_search_factor=k) for k in (4, 5, 6)}
    if name == "accept":
        return {f"ours, accept ratio {q} margin {m}": r(ours, redetect_min_ratio=q, redetect_accept_margin=m)
                for q, m in ((0.95, 0.05), (0.9, 0.1))}
    if name == "updates":
        return {f"ours unreliable_update={u}": r(ours, unreliable_update=u) for u in ("normal", "slow", "freeze")}
    raise SystemExit(f"unknown set {name!r}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root")
    ap.add_argument("--set", default="variants")
    ap.add_argument("--format", default="auto")
    ap.add_argument("--sequences")
    ap.add_argument("--out")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    names = args.sequences.split(",") if args.sequences else None
    seqs, failures = load_dataset(args.root, args.format, names)
    for f in failures:
        print(f"skipped {f.name}: {f.message}", file=sys.stderr)
    frames = {s.name: [np.ascontiguousarray(cv2.imread(p)[..., ::-1]) for p in s.frame_paths] for s in seqs}
    rows, records = [], []
    for label, cfg in variant_set(args.set).items():
        scores, redet, n_steps, t_steps = [], 0, 0, 0.0
        for s in seqs:
            fr = frames[s.name]
            gt = np.asarray(s.gt_xywh, np.float64)
            # time the steps only: a warm call compiles (cached per config and frame size) first
            js.track(cfg, fr[:2], gt[0])
            t0 = time.perf_counter()
            boxes, outs = js.track(cfg, fr, gt[0], return_outputs=True)
            t_steps += time.perf_counter() - t0
            n_steps += len(fr)
            redet += sum(bool(o.redetected) for o in outs)
            scores.append(metrics.evaluate_sequence(boxes, gt, s.name))
        summ = metrics.summarize(scores)
        per_seq = " ".join(f"{sc.name}:{sc.precision:.2f}" for sc in scores)
        rows.append((label, summ.precision, summ.auc, redet / max(n_steps - len(seqs), 1), n_steps / t_steps, per_seq))
        records.append({"tracker": label, "precision": float(summ.precision), "auc": float(summ.auc),
                        "redetect_fraction": rows[-1][3], "frames_per_s": rows[-1][4],
                        "per_sequence": {sc.name: {"precision": float(sc.precision), "auc": float(sc.auc)} for sc in scores}})
        print(f"{label:34s} prec {summ.precision:.3f} auc {summ.auc:.3f} redet {rows[-1][3]:.3f} "
              f"{rows[-1][4]:6.1f} fps | {per_seq}", flush=True)
    table = ["| tracker | precision@20 | success AUC | re-detection frames | frames/s |", "|---|---|---|---|---|"]
    table += [f"| {r[0]} | {r[1]:.3f} | {r[2]:.3f} | {r[3]:.1%} | {r[4]:.1f} |" for r in rows]
    text = "\n".join(table)
    print(text)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"kind": "run_variants", **run_info(argv, note="frames decoded before timing, compile excluded, one sequence "
                                                           "after another: frames/s comparable within a run"),
             "set": args.set, "root": args.root, "rows": records}, indent=1) + "\n")
    if args.out:
        pathlib.Path(args.out).write_text(text + "\n\nPer-sequence precision:\n\n" +
                                          "\n".join(f"- {r[0]}: {r[5]}" for r in rows) + "\n")


if __name__ == "__main__":
    main()
