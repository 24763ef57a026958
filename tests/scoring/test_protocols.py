"""Scoring protocols: jaxstaple, pysot, otb, got10k, each on a hand-computed case, pysot
and otb against loop implementations of the toolkits' documented rules on random trees with NaN rows
and boxes at the border, got10k against the toolkit itself where it is installed (extra [got10k])."""
from __future__ import annotations

import math
import pathlib

import cv2
import numpy as np
import pytest
from _fixtures import GT_TREE_FRAME_WH, HAND_GT, HAND_PRED, spy_success_plots, write_gt_tree, write_native_results

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.io.errors import UserError
from jaxstaple.scoring import export, protocols, results
from jaxstaple.scoring.report import ReportOptions, build_report

W, H = GT_TREE_FRAME_WH          # frame size of every synthetic tree here (got10k clips to it)
# per frame by hand (IoU; centre distance with the MATLAB centre x + (w-1)/2):
#   f0 IoU 90/110 = 9/11 (> 17 of the 21 thresholds 0..0.80), distance 1
#   f1 NaN ground truth;  f2 x = 0: IoU would be 0, distance 40 (centre 4.5 > 0);  f3 centre -1.5
#   f4 IoU 50/150 = 1/3 (> 7 thresholds 0..0.30), distance 5;  f5 IoU 0, distance 30;  f6 NaN prediction
HAND = {
    # pysot: all 7 frames in the denominator; success counts f0 (17) + f4 (7); precision hits f0, f1
    # (NaN: distance -1), f3 (centre <= 0: distance -1), f4
    "pysot": {"auc": 24 / (7 * 21), "precision_20": 4 / 7},
    # otb: f0's result is the ground truth (IoU 1: 20 thresholds), f6's NaN takes f5's box (IoU 1 with
    # f6's ground truth: 20), f4 7; precision hits everything but f5 (f1-f3 invalid: hits)
    "otb": {"auc": 47 / (7 * 21), "precision_20": 6 / 7},
    # jaxstaple: the NaN row left out (6 frames): success f0 17 + f4 7; precision f0, f4
    "jaxstaple": {"auc": 24 / (6 * 21), "precision_20": 2 / 6},
}


@pytest.fixture(scope="module")
def hand_tree(tmp_path_factory):
    base = tmp_path_factory.mktemp("hand")
    root = write_gt_tree(base / "data", {"clip": HAND_GT})
    out = base / "out"
    write_native_results(out, root, {"clip": HAND_PRED})
    return root, out


@pytest.mark.parametrize("protocol", sorted(HAND))
def test_hand_computed_case(hand_tree, protocol):
    root, out = hand_tree
    rep = build_report(out, root, ReportOptions(protocol=protocol))
    t = rep.trackers["trk"]
    # report.json rounds to 6 decimals: 5e-7 is that rounding
    assert t.auc == pytest.approx(HAND[protocol]["auc"], abs=5e-7)
    assert t.precision_20 == pytest.approx(HAND[protocol]["precision_20"], abs=5e-7)
    assert (rep.protocol is not None) == (protocol != "jaxstaple")      # the default report is unchanged


@pytest.mark.parametrize("protocol", sorted(HAND))
def test_hand_computed_case_through_the_library(protocol):
    from jaxstaple.scoring import evaluate_boxes
    shift = np.array([1.0, 1.0, 0.0, 0.0])                 # 1-based -> 0-based, as the loaders do
    s = evaluate_boxes(np.array(HAND_PRED) - shift, np.array(HAND_GT) - shift, protocol, one_based=True)
    # no file in between: the hand values up to float rounding of the curve means
    assert s.auc == pytest.approx(HAND[protocol]["auc"], abs=1e-12)
    assert s.precision == pytest.approx(HAND[protocol]["precision_20"], abs=1e-12)


# ----------------------------------------------------------------------------- the toolkits' rules, as loops

def _overlap(g, p):
    if any(math.isnan(v) for v in p):
        return math.nan                       # Python's max / min would pass a NaN over: say it here
    left, right = max(g[0], p[0]), min(g[0] + g[2], p[0] + p[2])
    top, bottom = max(g[1], p[1]), min(g[1] + g[3], p[1] + p[3])
    inter = max(0.0, right - left) * max(0.0, bottom - top)
    union = g[2] * g[3] + p[2] * p[3] - inter
    return max(min(1.0, inter / union), 0.0) if union != 0 else math.nan


def pysot_reference(gt, pred, absent_dropped=False):
    """pysot-toolkit's OPEBenchmark rules (its README / source, restated): success over
    np.arange(0, 1.05, 0.05) counts IoU > t where every ground-truth value is > 0; precision counts
    distance <= t, a ground-truth centre x+(w-1)/2, y+(h-1)/2 <= 0 counting as distance -1; normalized
    precision divides both centres by the ground-truth size + 1e-16; the denominator is every frame."""
    n = len(gt)
    if absent_dropped:
        keep = [not any(math.isnan(v) for v in g) for g in gt]
        gt = [g for g, k in zip(gt, keep) if k]
        pred = [p for p, k in zip(pred, keep) if k]
    succ = [sum(1 for g, p in zip(gt, pred) if all(v > 0 for v in g) and _overlap(g, p) > t) / n
            for t in np.arange(0, 1.05, 0.05)]

    def curve(scale, thresholds):
        out = []
        for t in thresholds:
            hits = 0
            for g, p in zip(gt, pred):
                sx, sy = scale(g)
                gc = ((g[0] + (g[2] - 1) / 2) / sx, (g[1] + (g[3] - 1) / 2) / sy)
                pc = ((p[0] + (p[2] - 1) / 2) / sx, (p[1] + (p[3] - 1) / 2) / sy)
                d = math.hypot(gc[0] - pc[0], gc[1] - pc[1]) if gc[0] > 0 and gc[1] > 0 else -1.0
                hits += d <= t
            out.append(hits / n)
        return out

    prec = curve(lambda g: (1.0, 1.0), range(51))
    norm = curve(lambda g: (g[2] + 1e-16, g[3] + 1e-16), np.arange(51) / 100)
    return float(np.mean(succ)), prec[20], norm[20]


def otb_reference(gt, pred):
    """The OTB / UAV123 MATLAB toolkit (calcSeqErrRobust + its OPE loop), restated: frame 1's result is
    the ground truth; a NaN / non-positive-size result takes the previous one where the ground truth
    is not NaN; a ground-truth row with a value <= 0 (or NaN) is a miss in success, a hit in
    precision; success over 0:0.05:1 (IoU > t), precision over 0:50 (error <= t), / (len + eps)."""
    res = [list(p) for p in pred]
    res[0] = list(gt[0])
    for i in range(1, len(res)):
        if (any(math.isnan(v) for v in pred[i]) and not any(math.isnan(v) for v in gt[i])) or \
                ((pred[i][2] <= 0 or pred[i][3] <= 0) and not any(math.isnan(v) for v in gt[i])):
            res[i] = res[i - 1]
    n = len(gt) + np.finfo(float).eps
    ok = [all(v > 0 for v in g) for g in gt]
    ious = [_overlap(g, r) if k else -1.0 for g, r, k in zip(gt, res, ok)]
    errs = [math.hypot(g[0] + g[2] / 2 - r[0] - r[2] / 2, g[1] + g[3] / 2 - r[1] - r[3] / 2) if k else -1.0
            for g, r, k in zip(gt, res, ok)]
    succ = [sum(1 for v in ious if v > t) / n for t in np.linspace(0, 1, 21)]
    return float(np.mean(succ)), sum(1 for e in errs if e <= 20) / n


def random_case(rng, n=40):
    """1-based ground truth walking across a W x H frame and past its left / top edges, NaN rows, and
    predictions near it (some NaN, some of zero width)."""
    xy = np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + [W / 2, H / 2]
    xy[n // 3: n // 2] -= [W / 2 + 8, 0]                     # a stretch past the left edge
    wh = rng.uniform(4, 14, (n, 2))
    gt = np.round(np.hstack([xy, wh]), 1)
    gt[rng.random(n) < 0.15] = np.nan
    gt[0] = [5, 5, 10, 10]
    pred = np.nan_to_num(gt, nan=20.0) + np.round(rng.normal(0, 3, (n, 4)), 1)
    pred[:, 2:] = np.abs(pred[:, 2:]) + 1
    pred[rng.random(n) < 0.1] = np.nan
    pred[rng.random(n) < 0.05, 2] = 0.0
    return gt, pred


@pytest.fixture(scope="module")
def random_tree(tmp_path_factory):
    base = tmp_path_factory.mktemp("random")
    rng = np.random.default_rng(21)
    cases = {f"s{i}": random_case(rng) for i in range(5)}
    root = write_gt_tree(base / "data", {k: g for k, (g, _) in cases.items()})
    out = base / "out"
    write_native_results(out, root, {k: p for k, (_, p) in cases.items()})
    assert sum(np.isnan(g).any(axis=1).sum() for g, _ in cases.values()) > 10       # NaN rows are there
    assert sum((g[:, :2] <= 0).any(axis=1).sum() for g, _ in cases.values()) > 5     # and boxes past the edge
    return root, out, cases


def test_pysot_equals_its_rules_on_nan_rows_and_border_boxes(random_tree):
    root, out, cases = random_tree
    t = build_report(out, root, ReportOptions(protocol="pysot")).trackers["trk"]
    want = np.array([pysot_reference(g.tolist(), p.tolist()) for g, p in cases.values()]).mean(axis=0)
    got = (t.auc, t.precision_20, t.norm_precision)
    np.testing.assert_allclose(got, want, atol=5e-7)       # report.json's 6-decimal rounding
    jax = build_report(out, root).trackers["trk"]
    assert abs(jax.auc - t.auc) > 0.01                # the protocols really differ here


def test_pysot_lasot_absent_frames_are_misses(tmp_path):
    rng = np.random.default_rng(5)
    gt, pred = random_case(rng)
    root = tmp_path / "data"
    write_gt_tree(root, {"cat-1": gt}, label="LaSOT")
    seqs = write_native_results(tmp_path / "out", root, {"cat-1": pred})
    assert seqs["cat-1"].dataset == "LaSOT"
    t = build_report(tmp_path / "out", root, ReportOptions(protocol="pysot")).trackers["trk"]
    want = pysot_reference(gt.tolist(), pred.tolist(), absent_dropped=True)
    np.testing.assert_allclose((t.auc, t.precision_20, t.norm_precision), want, atol=5e-7)


def test_otb_equals_the_matlab_rules(random_tree):
    root, out, cases = random_tree
    t = build_report(out, root, ReportOptions(protocol="otb")).trackers["trk"]
    want = np.array([otb_reference(g.tolist(), p.tolist()) for g, p in cases.values()]).mean(axis=0)
    np.testing.assert_allclose((t.auc, t.precision_20), want, atol=5e-7)
    assert t.ao is None and t.norm_precision is None           # the MATLAB toolkit defines neither


# ----------------------------------------------------------------------------- got10k

def test_got10k_clips_to_the_image_hand_case():
    """A ground-truth box running past the bottom edge (y 39 + h 10 > H 48) and a prediction below it:
    unclipped IoU 80/120 = 2/3; got10k clips both (gt h 9, prediction h 7): 70/90 = 7/9."""
    from jaxstaple.datasets.sequence import Sequence
    gt = np.array([[5, 5, 10, 10], [39, 39, 10, 10]], dtype=np.float64)
    pred = np.array([[5, 5, 10, 10], [39, 41, 10, 10]], dtype=np.float64)
    seq = Sequence("a", ("a.png", "b.png"), gt, (), False, "GOT-10k")
    s = protocols.score_sequence(pred, seq, "got10k", size=(W, H))
    assert s.num_valid == 1                                     # frame 0 left out
    assert s.ao == pytest.approx(7 / 9, abs=1e-12)
    j = protocols.score_sequence(pred, seq, "jaxstaple")
    assert j.ao == pytest.approx(2 / 3, abs=1e-12)


def test_got10k_pools_over_frames_hand_case():
    from jaxstaple.datasets.sequence import Sequence
    # sequence a: 1 scored frame with IoU 1; sequence b: 3 scored frames with IoU 0
    a = Sequence("a", ("x",) * 2, np.array([[1, 1, 4, 4]] * 2, float), (), False, "GOT-10k")
    b = Sequence("b", ("x",) * 4, np.array([[1, 1, 4, 4]] * 4, float), (), False, "GOT-10k")
    sa = protocols.score_sequence(a.gt_xywh, a, "got10k", size=(W, H))
    sb = protocols.score_sequence(b.gt_xywh + [20, 20, 0, 0], b, "got10k", size=(W, H))
    pooled = protocols.summarize([sa, sb], "got10k")
    assert pooled.ao == pytest.approx(1 / 4) and pooled.sr50 == pytest.approx(1 / 4)
    assert protocols.summarize([sa, sb]).ao == pytest.approx(1 / 2)            # jaxstaple: per sequence
    assert protocols.got10k_speed([np.array([0.1, 0.2]), np.array([0.0, 0.5])]) == pytest.approx((10 + 5 + 2) / 3)


def _got10k_tree(root: pathlib.Path, rng) -> dict:
    """A GOT-10k val split whose boxes run past the frame edges, with predictions near them."""
    names = []
    preds, times = {}, {}
    for i in range(3):
        name = f"GOT-10k_Val_{i + 1:06d}"
        names.append(name)
        n = 30
        xy = np.cumsum(rng.normal(0, 4, (n, 2)), axis=0) + [W / 2, H / 2]
        xy[n // 2:] += [W / 2, 0]                              # past the right edge
        gt = np.round(np.hstack([xy, rng.uniform(6, 16, (n, 2))]), 2)
        folder = root / "val" / name
        folder.mkdir(parents=True)
        for t in range(n):
            cv2.imwrite(str(folder / f"{t + 1:08d}.jpg"), np.full((H, W, 3), 60, np.uint8))
        (folder / "groundtruth.txt").write_text("".join(",".join(f"{v:.2f}" for v in r) + "\n" for r in gt))
        cover = ["8"] * n
        cover[5] = "0"
        (folder / "cover.label").write_text("\n".join(cover) + "\n")
        (folder / "absence.label").write_text("\n".join("1" if c == "0" else "0" for c in cover) + "\n")
        (folder / "cut_by_image.label").write_text("0\n" * n)
        (folder / "meta_info.ini").write_text(f"[METAINFO]\nobject_class: thing\nresolution: ({W}, {H})\n")
        pred = gt + np.round(rng.normal(0, 2, gt.shape), 2)
        pred[0] = gt[0]
        preds[name] = pred
        times[name] = rng.uniform(0.005, 0.05, n)
    (root / "val" / "list.txt").write_text("\n".join(names) + "\n")
    return preds, times


def test_got10k_protocol_equals_the_toolkit(tmp_path):
    """`report --protocol got10k` gives got10k's own ExperimentGOT10k.report numbers (AO, SR, speed)
    on exported results whose boxes run past the frame edge."""
    pytest.importorskip("got10k", reason="got10k (the [got10k] extra) is not installed")
    from got10k.experiments import ExperimentGOT10k

    rng = np.random.default_rng(3)
    root = tmp_path / "GOT-10k"
    preds, times = _got10k_tree(root, rng)
    seqs, _ = load_dataset(root / "val")
    out = tmp_path / "out"
    for s in seqs:
        results.write_result(out, "trk", s, preds[s.name], times[s.name])
    rep = build_report(out, root / "val", ReportOptions(protocol="got10k"))
    t = rep.trackers["trk"]
    dest = tmp_path / "export"
    export.export_results(out, root / "val", "got10k", export.ExportOptions(dest=dest))
    exp = ExperimentGOT10k(str(root), subset="val", result_dir=str(dest), report_dir=str(tmp_path / "reports"))
    exp.result_dir = str(dest / "GOT-10k")
    perf = exp.report(["trk"])["trk"]["overall"]
    # 6-decimal rounding of report.json; the times files hold 8 decimals (speed to 0.01 FPS)
    assert t.ao == pytest.approx(perf["ao"], abs=5e-7)
    assert t.sr50 == pytest.approx(perf["sr"], abs=5e-7)
    assert t.fps == pytest.approx(perf["speed_fps"], abs=0.006)
    jax = build_report(out, root / "val").trackers["trk"]
    assert abs(jax.ao_pooled - perf["ao"]) > 1e-3             # without clipping it differs


# ----------------------------------------------------------------------------- outputs

def test_report_outputs_show_the_protocol(random_tree, monkeypatch):
    root, out, _ = random_tree
    seen = spy_success_plots(monkeypatch)
    rep = build_report(out, root, ReportOptions(protocol="got10k"))
    t = rep.trackers["trk"]
    assert t.ao == t.ao_pooled and t.ao != pytest.approx(
        np.mean([r.ao for r in t.sequences.values()]), abs=1e-6)      # pooled, not the mean
    md = (out / "report.md").read_text()
    assert "| Tracker | AO (pooled) | SR@0.5 (pooled) | SR@0.75 (pooled) | FPS (got10k: mean 1/t) |" in md
    assert f"| {t.ao:.3f} |" in md and "Scoring protocol `got10k`" in md
    tex = (out / "report.tex").read_text()
    assert "AO (pooled) & SR@0.5 (pooled) & SR@0.75 (pooled)" in tex and rf"\textbf{{{t.ao:.3f}}}" in tex
    title, scores = seen["success.png"]
    assert "legend: AO (pooled)" in title and scores == {"trk": t.ao}
    rep = build_report(out, root, ReportOptions(protocol="pysot"))
    tex = (out / "report.tex").read_text()
    assert "Norm. precision@0.2" in tex and f"{rep.trackers['trk'].norm_precision:.3f}" in tex
    assert seen["success.png"] == (None, None)                       # AUC in the legend


def test_got10k_tree_legend_shows_ao_under_the_default_protocol(tmp_path, monkeypatch):
    seen = spy_success_plots(monkeypatch)
    preds, times = _got10k_tree(tmp_path / "GOT-10k", np.random.default_rng(4))
    seqs, _ = load_dataset(tmp_path / "GOT-10k" / "val")
    for s in seqs:
        results.write_result(tmp_path / "out", "trk", s, preds[s.name], times[s.name])
    t = build_report(tmp_path / "out", tmp_path / "GOT-10k" / "val").trackers["trk"]
    title, scores = seen["success.png"]
    # GOT-10k ranks by AO: the legend shows it, the default protocol's mean over sequences as its curves and
    # table do, and says so (the pooled AO under --protocol got10k; where the two differ:
    # tests/hostile/test_hostile_scores.py)
    assert title.endswith("legend: AO (seq. mean)") and scores == {"trk": t.ao} and t.ao != t.auc
    assert "| AO (seq. mean) |" in (tmp_path / "out" / "report.md").read_text()


def test_report_tex_per_attribute_table(tmp_path):
    root = write_gt_tree(tmp_path / "data", {"a": HAND_GT, "b": HAND_GT}, attributes={"a": ["SV"], "b": ["SV", "OV"]})
    write_native_results(tmp_path / "out", root, {"a": HAND_PRED, "b": HAND_GT})
    rep = build_report(tmp_path / "out", root, ReportOptions(protocol="pysot"))
    tex = (tmp_path / "out" / "report.tex").read_text()
    ov = rep.trackers["trk"].attributes["OV"]
    assert "% per attribute: precision@20px / AUC" in tex
    assert f"OV & {ov.precision_20:.3f} / {ov.auc:.3f} (1) \\\\" in tex


def test_cli_protocol_flag_and_errors(hand_tree, capsys, monkeypatch):
    root, out = hand_tree
    assert cli.main(["report", str(out), "--root", str(root), "--protocol", "otb"]) == 0
    assert f"{HAND['otb']['auc']:.3f}" in capsys.readouterr().out
    assert cli.main(["report", str(out), "--root", str(root), "--protocol", "vot"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--protocol" in err and "got10k" in err
    with pytest.raises(UserError, match="unknown scoring protocol 'nope'"):
        build_report(out, root, ReportOptions(protocol="nope"))
    # eval refuses an unknown protocol before any work, and hands --protocol to the run's report
    import jaxstaple.run.evaluation as runner
    from jaxstaple.run.options import RunOptions
    with pytest.raises(UserError, match="unknown scoring protocol 'bogus'"):
        runner.evaluate(root, out=out / "e", options=RunOptions(protocol="bogus"))
    assert not (out / "e").exists()
    got = {}

    def fake_evaluate(root, trackers, out, options):
        got["options"] = options
        raise KeyboardInterrupt           # stops cmd_eval right after the call (exit 130)

    monkeypatch.setattr(runner, "evaluate", fake_evaluate)
    assert cli.main(["eval", str(root), "--out", str(out / "e"), "--protocol", "pysot"]) == 130
    assert got["options"].protocol == "pysot"
