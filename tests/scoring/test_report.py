"""Reports: a report covers every tracker under OUT, incomplete trackers are not ranked,
one FPS definition, the report command's options, CSV and LaTeX outputs, rounded JSON numbers."""
from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from _fixtures import report_csv_rows, report_tree, write_folder_sequence, write_gt_result

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.run import baselines
from jaxstaple.run import evaluation as runner
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring.render import format_latex, ranked
from jaxstaple.scoring.report import ReportOptions, build_report


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root, out, seqs = report_tree(tmp_path_factory)     # the same 3-sequence tree as test_results_report
    # 'solo' is perfect on the one sequence it has: before, a tracker like it was ranked first
    write_gt_result(out, "solo", next(s for s in seqs if s.name == "gamma"))
    return root, out, seqs, build_report(out, root)


@pytest.mark.e2e
def test_incomplete_trackers_are_marked_and_not_ranked(built):
    root, out, _, report = built
    assert [n for n, _ in ranked(report)] == ["perfect", "noisy"]
    assert report.coverage.incomplete_trackers == ["partial", "solo"]
    assert report.trackers["solo"].auc > report.trackers["noisy"].auc   # would have ranked 1st/2nd
    md = (out / "report.md").read_text()
    assert "| solo* |" in md and "| partial* |" in md
    with_all = build_report(out, root, ReportOptions(include_incomplete=True))
    assert [n for n, _ in ranked(with_all)][:2] == ["perfect", "solo"]
    build_report(out, root)       # leave the default report on disk for the other tests


def test_json_numbers_are_rounded(built):
    _, out, _, report = built
    text = (out / "report.json").read_text()
    assert not re.search(r"\d\.\d{7,}", text)                   # before: 0.15000000000000002 and the like
    assert report.thresholds.success_iou[3] == 0.15
    assert report.trackers["noisy"].fps == 25.0


def test_csv_has_a_row_per_sequence_and_overall(built):
    _, out, seqs, report = built
    rows = report_csv_rows(out)
    noisy = [r for r in rows if r["tracker"] == "noisy"]
    assert [r["sequence"] for r in noisy] == sorted((s.name for s in seqs), key=str.lower) + ["OVERALL"]
    overall = noisy[-1]
    assert float(overall["auc"]) == pytest.approx(report.trackers["noisy"].auc, abs=1e-6)  # %.6g text
    assert {r["complete"] for r in rows if r["tracker"] == "solo"} == {"0"}


def test_latex_booktabs_table(built):
    _, out, _, report = built
    tex = (out / "report.tex").read_text()
    assert tex == format_latex(report)
    for word in (r"\toprule", r"\midrule", r"\bottomrule", r"\begin{tabular}{lrrrr}"):
        assert word in tex
    perfect = next(line for line in tex.splitlines() if line.startswith("perfect "))
    assert r"\textbf{1.000}" in perfect                          # best precision in bold
    solo = next(line for line in tex.splitlines() if line.startswith("solo"))
    assert "$^*$" in solo and r"\textbf" not in solo             # incomplete: marked, never bold
    # the default protocol's tex shows what report.md shows (normalized precision, AO, SR and
    # the per-attribute table), not only the first table
    noisy = report.trackers["noisy"]
    assert "Norm. precision@0.2 & Norm. precision AUC & AO (seq. mean) & SR@0.5 (seq. mean) & SR@0.75 (seq. mean)" in tex
    assert (f"noisy & {noisy.norm_precision:.3f} & {noisy.norm_precision_auc:.3f} & {noisy.ao:.3f} & "
            f"{noisy.sr50:.3f} & {noisy.sr75:.3f} \\\\") in tex
    fm = noisy.attributes["FM"]
    assert "% per attribute: precision@20px / AUC (sequences)" in tex
    assert f"FM & {fm.precision_20:.3f} / {fm.auc:.3f} ({fm.num_sequences})" in tex
    report = dataclasses.replace(report, trackers={"my_tracker": report.trackers["perfect"]})
    assert r"my\_tracker" in format_latex(report)


@pytest.mark.e2e
def test_report_command_options(built, capsys):
    root, out, _, _ = built
    assert cli.main(["report", str(out), "--root", str(root), "--trackers", "perfect,noisy"]) == 0
    printed = capsys.readouterr().out
    assert "| perfect |" in printed and "partial" not in printed and "FPS (tracker time)" in printed
    assert json.loads((out / "report.json").read_text())["trackers"].keys() == {"perfect", "noisy"}
    assert cli.main(["report", str(out), "--root", str(root), "--format", "bogus"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'bogus'" in err and "folder" in err   # lists the choices
    assert cli.main(["report", str(out), "--root", str(root), "--highlight", "nosuch"]) == 2
    assert "unknown tracker 'nosuch'" in capsys.readouterr().err
    build_report(out, root)       # leave the full report for the other tests


def test_eval_report_keeps_earlier_trackers(tmp_path):
    """Before: `eval --trackers staple` after a run with `ours` rewrote report.json without `ours`."""
    root, out = tmp_path / "data", tmp_path / "out"
    for i, name in enumerate(("alpha", "beta")):
        write_folder_sequence(root, name, 5, i)
    seqs, _ = load_dataset(root)
    for s in seqs:                         # an earlier run's results
        write_gt_result(out, "earlier", s)
    if baselines.opencv_factory("mil") is None:
        pytest.skip("this cv2 has no TrackerMIL (the run needs some tracker that compiles nothing)")
    summary = runner.evaluate(root, ("opencv_mil",), out, RunOptions(progress=False))
    assert summary.trackers["opencv_mil"].done == ["alpha", "beta"]
    assert set(summary.report.trackers) == {"earlier", "opencv_mil"}


def test_version(capsys):
    from importlib import metadata
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"jaxstaple {metadata.version('jaxstaple')}"


@pytest.mark.e2e
def test_include_published_results_and_benchmark_metrics(built, tmp_path, capsys):
    """--include NAME=PATH scores another tracker's raw result files (any separator, the dataset's
    own convention, sequence-name variants) beside OUT's; the new metrics are in every table."""
    root, out, seqs, _ = built
    ext = tmp_path / "ECO-HC"
    ext.mkdir()
    for s in seqs:
        native = np.nan_to_num(s.gt_xywh, nan=50.0) + ([1.0, 1.0, 0, 0] if s.one_based else 0.0)
        sep = "\t" if s.name == "alpha" else " "
        (ext / f"{s.name}.txt").write_text("".join(sep.join(f"{v:.2f}" for v in r) + "\n" for r in native))
    assert cli.main(["report", str(out), "--root", str(root), "--include", f"eco_hc={ext}"]) == 0
    report = json.loads((out / "report.json").read_text())
    eco = report["trackers"]["eco_hc"]
    assert eco["external"] == str(ext) and eco["num_sequences"] == 3 and eco["fps"] is None
    # the same boxes as 'perfect' (OUT's ground-truth copy): the same scores, conventions included
    for key in ("precision_20", "auc", "ao", "sr50", "norm_precision"):
        assert eco[key] == report["trackers"]["perfect"][key], key
    assert report["trackers"]["perfect"]["ao"] == 1.0 and report["trackers"]["perfect"]["sr75"] == 1.0
    md = (out / "report.md").read_text()
    assert "| Norm. precision@0.2 |" in md and "| eco_hc |" in md
    assert (out / "plots" / "norm_precision.png").is_file()
    rows = report_csv_rows(out)
    assert {"ao", "sr50", "sr75", "norm_precision"} <= set(rows[0])
    capsys.readouterr()
    assert cli.main(["report", str(out), "--root", str(root), "--include", "broken"]) == 2
    assert "NAME=PATH" in capsys.readouterr().err
    build_report(out, root)       # leave the default report for the other tests


def _plot_files(out):
    folder = out / "plots"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


@pytest.mark.plots
def test_report_plots_with_matplotlib_then_none(tmp_path_factory, monkeypatch):
    """The tests' reports draw with OpenCV (PNG only, tests/conftest.py); a user's, with matplotlib
    installed, writes each plot as PNG, PDF and SVG, recorded by the write guard; JAXSTAPLE_PLOTS=none then
    writes the tables only and takes the older report's plots away (plots/ always shows one report)."""
    pytest.importorskip("matplotlib")
    root, out, _ = report_tree(tmp_path_factory)
    build_report(out, root)
    names = _plot_files(out)
    for stem in ("precision", "success"):
        assert {f"{stem}.png", f"{stem}.pdf", f"{stem}.svg"} <= set(names)
    assert (out / "plots" / "precision.pdf").read_bytes().startswith(b"%PDF")
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "none")
    build_report(out, root)
    assert _plot_files(out) == [] and (out / "report.md").is_file()
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "nothing")
    with pytest.raises(cli.UserError, match=r"JAXSTAPLE_PLOTS='nothing': use auto, matplotlib, opencv or none"):
        build_report(out, root)
