"""Result files (got-10k layout, atomic writes) and reports recomputed from them."""
from __future__ import annotations

import json
import os
import pathlib

import cv2
import numpy as np
import pytest
from _fixtures import make_dataset, make_results

from jaxstaple.cli.report_commands import report_main
from jaxstaple.datasets import Sequence, load_dataset
from jaxstaple.scoring import metrics, results
from jaxstaple.scoring.plots import Curve, tracker_colour
from jaxstaple.scoring.render import format_json, format_table
from jaxstaple.scoring.report import ReportOptions, build_report


def seq_of(name="s", n=4, one_based=True) -> Sequence:
    gt = np.array([[10.0 + i, 20.0, 5.0, 6.0] for i in range(n)])
    return Sequence(name, tuple(f"{i:04d}.jpg" for i in range(n)), gt, (), one_based, "OTB100")


# ----------------------------------------------------------------------------- result files


def test_result_file_layout_and_convention(tmp_path):
    seq = seq_of(one_based=True)
    boxes = np.array([[0.0, 0.0, 5.0, 6.0], [1.23456, 2.5, 3.0, 4.0], [np.nan] * 4, [7.0, 8.0, 9.0, 10.0]])
    path = results.write_result(tmp_path, "trk", seq, boxes, times_s=[0.1, 0.2, 0.3, 0.4])
    assert path == tmp_path / "trk" / "s.txt"
    lines = path.read_text().splitlines()
    assert lines[0] == "1.000,1.000,5.000,6.000"  # dataset's 1-based convention, %.3f, commas
    assert lines[1] == "2.235,3.500,3.000,4.000"
    assert lines[2] == "nan,nan,nan,nan"
    back = results.read_boxes(tmp_path, "trk", seq)
    np.testing.assert_allclose(back, boxes, rtol=0, atol=5e-4, equal_nan=True)  # %.3f keeps half a 1e-3 step
    times = results.read_times(tmp_path, "trk", seq)
    np.testing.assert_allclose(times, [0.1, 0.2, 0.3, 0.4], rtol=0, atol=1e-6)  # written with %.6f
    assert (tmp_path / "trk" / "times" / "s_time.txt").is_file()
    zero_based = seq_of(one_based=False)
    results.write_boxes(tmp_path, "trk0", zero_based, boxes)
    assert (tmp_path / "trk0" / "s.txt").read_text().splitlines()[0] == "0.000,0.000,5.000,6.000"


def test_read_accepts_tabs_and_spaces(tmp_path):
    seq = seq_of(n=2, one_based=False)
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "s.txt").write_text("1\t2\t3\t4\n5 6 7 8\n")
    np.testing.assert_array_equal(results.read_boxes(tmp_path, "t", seq), [[1, 2, 3, 4], [5, 6, 7, 8]])


def test_is_done(tmp_path):
    seq = seq_of(n=3)
    assert not results.is_done(tmp_path, "t", seq)
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "s.txt").write_text("1,2,3,4\n1,2,3,4\n")  # one line short
    assert not results.is_done(tmp_path, "t", seq)
    (tmp_path / "t" / "s.txt").write_text("1,2,3,4\n1,2,x,4\n1,2,3,4\n")  # garbled
    assert not results.is_done(tmp_path, "t", seq)
    (tmp_path / "t" / "s.txt").write_text("1,2,3,4\n1,2,3,4\n1,2,3,4\n1,2,3,4\n")  # one line too many
    assert not results.is_done(tmp_path, "t", seq)
    # the hand-written file above is not one jaxstaple wrote: the write guard refuses to replace it
    with pytest.raises(ValueError, match=r"s\.txt exists and was not written by jaxstaple"):
        results.write_boxes(tmp_path, "t", seq, np.zeros((3, 4)))
    (tmp_path / "t" / "s.txt").unlink()
    results.write_boxes(tmp_path, "t", seq, np.zeros((3, 4)))
    assert not results.is_done(tmp_path, "t", seq)       # boxes without the times file: not eval's
    results.write_result(tmp_path, "t", seq, np.zeros((3, 4)), np.full(3, 0.01))
    assert results.is_done(tmp_path, "t", seq)
    with pytest.raises(ValueError, match=r"expected boxes of shape \(3, 4\)"):
        results.write_boxes(tmp_path, "t", seq, np.zeros((2, 4)))


def test_atomic_write_leaves_old_file_on_failure(tmp_path, monkeypatch):
    seq = seq_of(n=2)
    results.write_boxes(tmp_path, "t", seq, np.zeros((2, 4)))
    before = (tmp_path / "t" / "s.txt").read_text()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        results.write_boxes(tmp_path, "t", seq, np.ones((2, 4)))
    monkeypatch.undo()
    assert (tmp_path / "t" / "s.txt").read_text() == before
    assert sorted(p.name for p in (tmp_path / "t").iterdir()) == ["s.txt"]  # no temp file left behind


def test_list_trackers(tmp_path):
    for t in ("b", "a"):
        results.write_boxes(tmp_path, t, seq_of(n=1), np.zeros((1, 4)))
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "x.txt").write_text("")
    (tmp_path / "empty").mkdir()
    assert results.list_trackers(tmp_path) == ["a", "b"]


# ----------------------------------------------------------------------------- reports


ROUNDED = 5e-7     # report.json numbers are rounded to 6 decimals


def recompute(out: pathlib.Path, tracker: str, seq: Sequence) -> metrics.SequenceScore:
    """Independent reading of a result file: np.loadtxt, then the 1-based shift by hand."""
    boxes = np.loadtxt(out / tracker / f"{seq.name}.txt", delimiter=",", ndmin=2)
    if seq.one_based:
        boxes[:, :2] -= 1.0
    return metrics.evaluate_sequence(boxes, seq.gt_xywh, seq.name)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    out = tmp_path_factory.mktemp("out")
    make_dataset(root)
    seqs, fails = load_dataset(root)
    assert not fails and len(seqs) == 3
    make_results(out, seqs)
    report = build_report(out, root)
    return root, out, seqs, report


def test_report_numbers_equal_recomputation(built):
    root, out, seqs, report = built
    assert set(report.trackers) == {"perfect", "noisy", "partial"}
    for tracker in ("perfect", "noisy"):
        scores = [recompute(out, tracker, s) for s in seqs]
        overall = metrics.summarize(scores)
        entry = report.trackers[tracker]
        # same arithmetic on the same numbers; report.json rounds to 6 decimals, so they agree to 5e-7
        assert entry.precision_20 == pytest.approx(overall.precision, abs=ROUNDED)
        assert entry.auc == pytest.approx(overall.auc, abs=ROUNDED)
        np.testing.assert_allclose(entry.success_curve, overall.success_curve, rtol=0, atol=ROUNDED)
        np.testing.assert_allclose(entry.precision_curve, overall.precision_curve, rtol=0, atol=ROUNDED)
        for sc in scores:
            per = entry.sequences[sc.name]
            assert per.auc == pytest.approx(sc.auc, abs=ROUNDED)
            assert per.precision_20 == pytest.approx(sc.precision, abs=ROUNDED)
        attrs = metrics.per_attribute(scores, {s.name: s.attributes for s in seqs})
        assert set(entry.attributes) == set(attrs) == {"SV", "FM", "FOC/OV", "LR"}
        for a, summary in attrs.items():
            assert entry.attributes[a].auc == pytest.approx(summary.auc, abs=ROUNDED)
            assert entry.attributes[a].num_sequences == summary.num_sequences
        assert entry.missing == [] and entry.incomplete == []
    assert report.trackers["perfect"].precision_20 == 1.0
    # IoU 1 passes 20 of the 21 thresholds (never "> 1"); rounded to 6 decimals
    assert report.trackers["perfect"].auc == pytest.approx(20 / 21, abs=ROUNDED)
    assert report.trackers["perfect"].sequences["beta"].num_valid == 13  # two NaN rows left out
    # fps from the times files: frames / seconds
    # 0.01 s (0.04 s) per frame written as %.6f, FPS rounded to 2 decimals: exactly 100 and 25
    assert report.trackers["perfect"].fps == 100.0
    assert report.trackers["noisy"].fps == 25.0
    partial = report.trackers["partial"]
    assert partial.missing == ["alpha"] and partial.incomplete == ["beta"]
    assert partial.num_sequences == 1 and partial.fps is None
    # 'partial' scored 1 of the 3 sequences the others scored: incomplete, so not ranked
    assert partial.complete is False and report.trackers["perfect"].complete is True
    assert report.coverage.incomplete_trackers == ["partial"]
    # one sequence: the same mean of 21 fractions on both sides, up to the JSON float round trip
    assert partial.auc == pytest.approx(recompute(out, "partial", seqs[2]).auc, abs=ROUNDED)


def test_report_files(built):
    root, out, seqs, report = built
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk == json.loads(json.dumps(report.to_dict()))
    assert (out / "report.json").read_text() == format_json(report)       # the renderer's text, byte for byte
    md = (out / "report.md").read_text()
    for tracker in ("perfect", "noisy", "partial*"):
        # one row each in the overall table and in the benchmark-metrics table
        assert sum(line.startswith(f"| {tracker} |") for line in md.splitlines()) == 2
    table = format_table(report)
    rows = [r for r in table.splitlines()[2:] if r.startswith("|")]
    names = [r.split("|")[1].strip() for r in rows]
    # best AUC first among the complete trackers; the incomplete one last, marked
    assert names == ["perfect", "noisy", "partial*"]
    assert "| perfect | 1.000 | 0.952 | 100.0 | 3/3 |" in table
    assert "| partial* |" in table and "1/3 |" in table and "incomplete" in table
    assert "## Per attribute" in md and "## Per sequence" in md and "| beta |" in md


def test_plots_exist_and_are_not_blank(built):
    _, out, _, report = built
    names = ["precision.png", "success.png", "norm_precision.png"]
    for a in ("SV", "FM", "FOC_OV", "LR"):
        names += [f"attr_{a}_precision.png", f"attr_{a}_success.png"]
    for name in names:
        img = cv2.imread(str(out / "plots" / name))
        assert img is not None, name
        assert img.shape == (720, 960, 3)
        non_white = (img < 250).any(axis=2).mean()
        assert 0.02 < non_white < 0.5, (name, non_white)  # axes, grid, text and curves; mostly background
        # at least the best tracker's colour (fixed per name) is drawn (curve + legend swatch)
        best = np.abs(img.astype(int) - np.array(tracker_colour("perfect")[::-1])).sum(axis=2) < 40
        assert best.sum() > 200, name
    assert len(list((out / "plots").glob("*.png"))) == len(names)


def test_legend_label_format():
    assert Curve("ours", [0, 1], [1, 0], 0.6814).legend == "ours [0.681]"


def test_report_main_prints_table(built, capsys):
    root, out, _, _ = built
    assert report_main(out, root, ReportOptions(format="folder")) == 0
    printed = capsys.readouterr().out
    assert "| Tracker | Precision@20px | Success AUC | FPS (tracker time) | Sequences |" in printed
    assert "| noisy |" in printed


def test_report_main_bad_input(tmp_path):
    root = tmp_path / "data"
    make_dataset(root)
    with pytest.raises(ValueError, match="results folder .* does not exist"):
        report_main(tmp_path / "nope", root)
    (tmp_path / "out").mkdir()
    with pytest.raises(ValueError, match="no results in"):
        report_main(tmp_path / "out", root)
    with pytest.raises(ValueError, match="dataset root .* does not exist"):
        report_main(tmp_path / "out", tmp_path / "nodata")
    (tmp_path / "out" / "t").mkdir()
    (tmp_path / "out" / "t" / "alpha.txt").write_text("1,2,3,4\n")  # incomplete only
    with pytest.raises(ValueError, match="no complete results"):
        report_main(tmp_path / "out", root)
    # results read as their own dataset: refused before loading (no report is written into a dataset root)
    with pytest.raises(ValueError, match="is inside the dataset root"):
        report_main(tmp_path / "out", tmp_path / "out")
    (tmp_path / "empty_data" / "alpha").mkdir(parents=True)     # a dataset tree without a loadable sequence
    with pytest.raises(ValueError, match="no sequence could be loaded"):
        report_main(tmp_path / "out", tmp_path / "empty_data", ReportOptions(format="folder"))
    with pytest.raises(ValueError, match="tracker folder .* does not exist"):
        build_report(tmp_path / "out", root, ReportOptions(trackers=["ghost"]))


@pytest.mark.e2e
@pytest.mark.realdata
def test_real_data_report_static_box(data_root, tmp_path):
    """The whole chain (write in the dataset's convention, read back, score) on the real sequences:
    a box that never moves gives method.md §7's 0.101 / 0.083."""
    seqs, fails = load_dataset(data_root / "sequences")
    assert not fails
    for s in seqs:
        results.write_boxes(tmp_path, "static", s, np.repeat(s.gt_xywh[:1], s.num_frames, axis=0))
    report = build_report(tmp_path, data_root / "sequences")
    entry = report.trackers["static"]
    assert entry.num_sequences == 10
    assert round(entry.precision_20, 3) == 0.101 and round(entry.auc, 3) == 0.083  # method.md §7: 3 decimals
