"""Paired comparisons (scoring.compare) and `jaxstaple report --compare` end to end (no tracking, no device)."""
from __future__ import annotations

import json
import math
import pathlib

import cv2
import numpy as np
import pytest

from jaxstaple.datasets import load_dataset
from jaxstaple.scoring import compare, results
from jaxstaple.scoring.compare import compare_scores, format_comparison, paired_bootstrap, parse_compare_pairs
from jaxstaple.scoring.report import ReportOptions, build_report

# ----------------------------------------------------------------------------- paired_bootstrap


def test_bootstrap_mean_is_exact_and_inside_the_interval():
    d = [0.25, -0.5, 1.0, 0.75, 0.0, -0.125, 0.5, 1.0]   # binary fractions: the mean is exact
    mean, lo, hi = paired_bootstrap(d)
    assert mean == 0.359375
    assert min(d) <= lo < mean < hi <= max(d)
    narrower = paired_bootstrap(d, level=0.5)
    assert narrower[0] == mean and lo <= narrower[1] <= narrower[2] <= hi


def test_bootstrap_constant_diff_has_zero_width():
    mean, lo, hi = paired_bootstrap(np.full(12, 0.25))
    assert mean == lo == hi == 0.25
    assert paired_bootstrap([-0.4]) == (-0.4, -0.4, -0.4)            # n = 1
    assert all(math.isnan(v) for v in paired_bootstrap([]))          # n = 0


def test_bootstrap_same_seed_same_interval():
    d = np.random.default_rng(3).normal(0.05, 0.3, size=25)
    assert paired_bootstrap(d, seed=11) == paired_bootstrap(d, seed=11)
    assert paired_bootstrap(d, seed=11)[1:] != paired_bootstrap(d, seed=12)[1:]
    assert paired_bootstrap(d, seed=11)[0] == paired_bootstrap(d, seed=12)[0]   # the mean has no seed


# ----------------------------------------------------------------------------- compare_scores

# (precision, auc) of A and B; only_a / only_b are not common and must be left out.
A = {"s1": (0.9, 0.7), "s2": (0.5, 0.4), "s3": (0.2, 0.2), "s4": (0.6, 0.5), "s5": (0.5, 0.5),
     "s6": (0.3, 0.3), "s7": (0.8, 0.6), "only_a": (1.0, 1.0)}
B = {"s1": (0.1, 0.1), "s2": (0.505, 0.4), "s3": (0.7, 0.6), "s4": (0.4, 0.45), "s5": (0.5, 0.5),
     "s6": (0.65, 0.62), "s7": (0.4, 0.3), "only_b": (0.0, 0.0)}


def test_compare_scores_hand_computed():
    assert compare.TIE_TOLERANCE == 0.01 and compare.FLIP_THRESHOLD == 0.3   # the thresholds used below
    c = compare_scores("A", A, "B", B)
    assert c.sequences == ("s1", "s2", "s3", "s4", "s5", "s6", "s7")
    # precision d = +0.8, -0.005 (tie), -0.5, +0.2, 0 (tie), -0.35, +0.4
    p = c.precision
    assert (p.wins, p.losses, p.ties) == (3, 2, 2)
    assert p.mean_diff == pytest.approx(0.545 / 7, abs=1e-12)
    assert p.mean_a == pytest.approx(3.8 / 7, abs=1e-12) and p.mean_b == pytest.approx(3.255 / 7, abs=1e-12)
    assert p.ci_low < p.mean_diff < p.ci_high
    # auc d = +0.6, 0, -0.4, +0.05, 0, -0.32, +0.3
    a = c.auc
    assert (a.wins, a.losses, a.ties) == (3, 2, 2)
    assert a.mean_diff == pytest.approx(0.23 / 7, abs=1e-12)
    # flipped: |precision d| >= 0.3; +0.2 (s4) is drift, not a flip
    assert [s for s, _ in c.gained] == ["s1", "s7"] and [s for s, _ in c.lost] == ["s3", "s6"]
    assert [d for _, d in c.gained] == pytest.approx([0.8, 0.4])
    assert [d for _, d in c.lost] == pytest.approx([-0.5, -0.35])
    d = c.as_dict()
    assert d["num_sequences"] == 7 and d["gained"] == [["s1", 0.8], ["s7", 0.4]]
    assert d["precision"]["wins"] == 3 and d["precision"]["mean_diff"] == round(0.545 / 7, 4)
    # B against A: every sign flips, gained and lost swap
    r = compare_scores("B", B, "A", A)
    assert (r.precision.wins, r.precision.losses) == (2, 3)
    assert r.precision.mean_diff == pytest.approx(-p.mean_diff, abs=1e-12)
    assert [s for s, _ in r.gained] == ["s3", "s6"] and [s for s, _ in r.lost] == ["s1", "s7"]
    md = format_comparison(c)
    assert "**A vs B** (7 sequences" in md and "| precision |" in md and "3 / 2 / 2" in md
    assert "gained s1 (+0.80), s7 (+0.40); lost s3 (-0.50), s6 (-0.35)" in md


def test_compare_scores_no_common_sequence():
    with pytest.raises(ValueError, match="A and B have no sequence in common"):
        compare_scores("A", {"x": (1.0, 1.0)}, "B", {"y": (1.0, 1.0)})


def test_parse_compare_pairs():
    assert parse_compare_pairs(None) == []
    assert parse_compare_pairs(["a,b", " c , d ;e,f;"]) == [("a", "b"), ("c", "d"), ("e", "f")]
    assert parse_compare_pairs("a,b") == [("a", "b")]
    for bad in ("a", "a,b,c", "a,", ",b"):
        with pytest.raises(ValueError, match="--compare takes A,B"):
            parse_compare_pairs([bad])


# ----------------------------------------------------------------------------- CLI end to end

LENGTHS = {"alpha": 8, "beta": 6, "gamma": 10, "delta": 5}


def make_dataset(root: pathlib.Path) -> None:
    """Folder-format sequences (no meta.json: 0-based boxes as they are), 4x4 black frames."""
    rng = np.random.default_rng(5)
    for name, n in LENGTHS.items():
        img = root / name / "img"
        img.mkdir(parents=True)
        for i in range(n):
            cv2.imwrite(str(img / f"{i + 1:05d}.jpg"), np.zeros((4, 4, 3), np.uint8))
        gt = np.concatenate([np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + 100, rng.uniform(10, 30, (n, 2))], 1)
        (root / name / "groundtruth.txt").write_text("\n".join(",".join(f"{v:.2f}" for v in r) for r in gt) + "\n")


def make_results(out: pathlib.Path, seqs) -> None:
    """ours: the ground truth on alpha, beta, gamma. staple: right on alpha, lost (500 px away) on
    beta, right on gamma's first 4 of 10 frames only (precision 0.4). solo: only delta."""
    for s in seqs:
        gt = s.gt_xywh.copy()
        far = gt + [500.0, 500.0, 0.0, 0.0]
        if s.name == "delta":
            results.write_boxes(out, "solo", s, gt)
            continue
        results.write_boxes(out, "ours", s, gt)
        staple = {"alpha": gt, "beta": far, "gamma": np.concatenate([gt[:4], far[4:]])}[s.name]
        results.write_boxes(out, "staple", s, staple)


@pytest.fixture()
def folders(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")   # the CLI must not touch the persistent JAX cache
    root, out = tmp_path / "data", tmp_path / "out"
    make_dataset(root)
    seqs, fails = load_dataset(root)
    assert not fails and len(seqs) == 4
    out.mkdir()
    make_results(out, seqs)
    return root, out


def run_cli(*argv) -> int:
    from jaxstaple.cli import main
    return main(["report", *map(str, argv)])


def test_cli_report_compare(folders, capsys):
    root, out = folders
    assert run_cli(out, "--root", root, "--compare", "ours,staple", "--compare", "staple,ours;ours,staple") == 0
    printed = capsys.readouterr().out
    assert "| Tracker | Precision@20px |" in printed and "## Comparisons" in printed
    assert "**ours vs staple** (3 sequences" in printed and "**staple vs ours** (3 sequences" in printed
    report = json.loads((out / "report.json").read_text())
    comps = report["comparisons"]
    assert [(c["a"], c["b"]) for c in comps] == [("ours", "staple"), ("staple", "ours"), ("ours", "staple")]
    c = comps[0]
    assert c["num_sequences"] == 3 and c["sequences"] == ["alpha", "beta", "gamma"]   # not solo's delta
    # precision d: alpha 0, beta 1, gamma 0.6; AUC: IoU 1 passes 20 of 21 thresholds, IoU 0 none
    p = c["precision"]
    assert (p["wins"], p["losses"], p["ties"]) == (2, 0, 1)
    assert p["mean_a"] == 1.0 and p["mean_diff"] == round(1.6 / 3, 4)
    assert p["ci_low"] <= p["mean_diff"] <= p["ci_high"]
    auc = c["auc"]
    assert auc["mean_diff"] == round((20 / 21) * (1 + 0.6) / 3, 4) and auc["wins"] == 2 and auc["ties"] == 1
    assert c["gained"] == [["beta", 1.0], ["gamma", 0.6]] and c["lost"] == []
    assert c["tie_tolerance"] == compare.TIE_TOLERANCE and c["flip_threshold"] == compare.FLIP_THRESHOLD
    assert c["bootstrap"] == {"num_resamples": 10000, "level": 0.95, "seed": 0}
    assert comps[1]["precision"]["mean_diff"] == -p["mean_diff"]
    assert comps[1]["lost"] == [["beta", -1.0], ["gamma", -0.6]]
    assert comps[2] == c                                            # same seed, same interval
    md = (out / "report.md").read_text()
    assert md.count("## Comparisons") == 1 and "**ours vs staple**" in md
    assert "gained beta (+1.00), gamma (+0.60); lost none" in md


def test_cli_report_without_compare_is_unchanged(folders, capsys):
    root, out = folders
    assert run_cli(out, "--root", root) == 0
    assert "Comparisons" not in capsys.readouterr().out
    assert json.loads((out / "report.json").read_text())["comparisons"] == []
    assert "Comparisons" not in (out / "report.md").read_text()


@pytest.mark.parametrize("pair, message", [
    ("ours,ghost", "unknown tracker 'ghost'"),
    ("ours,solo", "ours and solo have no sequence in common"),
    ("ours", "--compare takes A,B"),
    ("ours,ours", "compares a tracker with itself"),
])
def test_cli_report_compare_bad_pair(folders, capsys, pair, message):
    root, out = folders
    assert run_cli(out, "--root", root, "--compare", pair) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxstaple: error: ") and message in lines[0]
    assert captured.out == ""
    assert not (out / "report.json").exists() and not (out / "report.md").exists()   # nothing written


def test_build_report_compare_argument(folders):
    root, out = folders
    report = build_report(out, root, ReportOptions(compare=[("staple", "ours")]))
    assert report.comparisons[0].result.a == "staple" and report.comparisons[0].result.precision.losses == 2


def test_cli_report_compare_tracker_without_complete_results(folders, capsys):
    root, out = folders
    (out / "broken").mkdir()
    (out / "broken" / "alpha.txt").write_text("1,2,3,4\n")   # incomplete: the tracker is skipped
    assert run_cli(out, "--root", root, "--compare", "broken,ours") == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "tracker 'broken' has no complete result" in err[0]
