"""Hostile inputs that gave a wrong score with exit 0 (a fresh helper's scoring round): each row builds
the smallest tree that showed it, and checks the number jaxstaple gives against one worked out here
from the benchmark's own rule, or the one-line refusal where the input could mean two things.

- GOT-10k's AO pools the frames, the default protocol's is a mean over sequences (the two order these trackers
  differently): a GOT-10k tree's success legend and table say which one they show.
- pytracking builds OTB's Tiger1 from frame 6 (its `initOmit`) and cuts a longer result to that length:
  the export leaves the first 5 rows out, so row k meets frame k + 5.
- A folder named `Jogging.1` beside Jogging/'s groundtruth_rect.1.txt: two sequences, one name.
- `--include X=A --include X=B`: which folder is X?
- LaSOT_ext is scored by pysot's LaSOT rule, like LaSOT.
- A dataset label is read one way for boxes and scores ('GOT10k' as GOT-10k, 'TB-100' as OTB: 1-based).
- A VOT toolkit trajectory (frame codes) given as results is named as one.

A second fresh round, on those fixes: the AO legend only where the protocol defines AO (pysot and otb show
their AUC) and decided by every sequence's label through the table (two spellings of GOT-10k in one tree);
two sequences that --include's spelling-insensitive match cannot tell apart; OTB ground truth numbered two
ways (.01 beside .1), and a padded number found; a Tiger1 too short for pytracking's omit; TB-100's export
folder; a polygon given as results. A third: the legend's AO is the one its curves show (the mean over
sequences under the default protocol); Human4 beside Human4_2 for --include; a plain ground truth beside
numbered ones; a stray folder named like a target; TB-50's and other OTB spellings' export folders. A fourth:
a Tiger1 copy already starting on frame 6; pytracking's own Tiger1 given to --include; OTB targets already
split into folders, exported under each toolkit's spelling. An eighth, on the first round's quiet leftovers:
attribute codes spelled two ways ('SV' and 'sv'; 'FOC/OV' and 'FOC_OV', whose plots shared one file); results
one pixel off the first box (the other box convention); result files of sequences the dataset does not have. A
ninth, fresh, on those: punctuation inside a code ('S-V'), a code without a letter ('?'), blank codes and stray
entries of attributes.json, one warning for moves and conventions that differ by sequence, pytracking's times,
a failed OTB video's targets, hidden and '.TXT' files, unreadable --include files, load warnings before an
error, a warning kept in report.json. A tenth, fresh: a file name that is not UTF-8, attribute codes in other
scripts (their plots' file names), very long codes, a tracker folder of '.TXT' files, '(none)' in a meta.json
list, a bad attributes.json, a stray <seq>.1.txt, an attribute order listing a code twice, a hidden VOT tag. An
eleventh, fresh: names that are not UTF-8 elsewhere (a sequence, ROOT, a tag, an --include name), multi-word codes in
attribute files, an attributes.json that is a broken link or spelt in capitals, combining marks and NFD names, a
sequence named OVERALL, report.tex's per-attribute header, a pytracking layout inside OUT. A twelfth, fresh:
a 0/1 vector with one odd flag, several lines of short codes, export leaving out what did not load, meta.json's
semicolons, attribute_names.txt in OTB and DTB70 trees, commas inside explanations, quoted codes. A thirteenth,
fresh: OTB's column order (the toolkit's perfPlot.m), its att files of two-target videos, other syntaxes read as
codes, numbers as codes, list items checked alike, flags only ASCII numbers, inline comments.
"""
from __future__ import annotations

import pathlib
import shutil
import unicodedata

import cv2
import numpy as np
import pytest
from _fixtures import NAN, spy_success_plots, write_gt_tree, write_native_results

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.scoring import results
from jaxstaple.scoring.export import export_results
from jaxstaple.scoring.report import ReportOptions, build_report


@pytest.fixture(autouse=True)
def _opencv_plots(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "opencv")


def _iou(a, b) -> float:
    """IoU of two (x, y, w, h) boxes, continuous (the default protocol's)."""
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def _shifted(gt, dx):
    return [[x + dx, y, w, h] for x, y, w, h in gt]


def test_got10k_legend_says_which_ao_it_shows(tmp_path, monkeypatch):
    # A is exact on the 4-frame clip and 8 px off on the 21-frame one, B the reverse: their means over
    # sequences tie, GOT-10k's pooled AO (frame 0 left out) puts B far ahead. Before: the default protocol's
    # legend showed the mean under the title "legend: AO", read as GOT-10k's.
    short = [[10, 10, 10, 10]] * 4
    long = [[20, 10, 10, 10]] * 21
    root = write_gt_tree(tmp_path / "data", {"s": short, "l": long}, label="GOT-10k")
    write_native_results(tmp_path / "out", root, {"s": short, "l": _shifted(long, 8)}, tracker="A")
    write_native_results(tmp_path / "out", root, {"s": _shifted(short, 8), "l": long}, tracker="B")
    off = _iou([0, 0, 10, 10], [8, 0, 10, 10])                      # 2 / 18
    pooled = {"A": (3 * 1.0 + 20 * off) / 23, "B": (3 * off + 20 * 1.0) / 23}
    mean = {"A": (1.0 + off) / 2, "B": (off + 1.0) / 2}
    assert pooled["B"] > pooled["A"] + 0.5 and mean["A"] == mean["B"]     # the case means what it says
    # the report keeps 6 decimals (5e-7 of rounding), far below the 0.66 between the pooled two
    _, (title, scores) = _legend(monkeypatch, tmp_path / "out", root)
    assert title.endswith("legend: AO (seq. mean)") and scores == pytest.approx(mean, abs=1e-6)
    assert "| AO (seq. mean) | SR@0.5 (seq. mean) | SR@0.75 (seq. mean) |" in (tmp_path / "out" / "report.md").read_text()
    _, (title, scores) = _legend(monkeypatch, tmp_path / "out", root, protocol="got10k")
    assert title.endswith("legend: AO (pooled)") and scores == pytest.approx(pooled, abs=1e-6)


def _otb_sequence(root: pathlib.Path, name: str, gt: np.ndarray, gt_file: str = "groundtruth_rect.txt") -> None:
    img = root / name / "img"
    img.mkdir(parents=True, exist_ok=True)
    for t in range(len(gt)):
        cv2.imwrite(str(img / f"{t + 1:04d}.jpg"), np.full((60, 80, 3), 30 + t, np.uint8))
    (root / name / gt_file).write_text("".join(",".join(f"{v:g}" for v in row) + "\n" for row in gt))


def test_pytracking_export_of_tiger1_starts_where_pytracking_does(tmp_path, capsys):
    root = tmp_path / "OTB"
    gt = np.array([[5 + 2 * t, 10, 12, 14] for t in range(30)], np.float64)      # 1-based, moving 2 px a frame
    _otb_sequence(root, "Tiger1", gt)
    _otb_sequence(root, "Tiger2", gt)
    seqs, fails = load_dataset(root)
    assert not fails and sorted(s.name for s in seqs) == ["Tiger1", "Tiger2"]
    for s in seqs:
        results.write_result(tmp_path / "out", "trk", s, s.gt_xywh, np.full(30, 0.01))
    assert cli.main(["export", str(tmp_path / "out"), "--to", "pytracking", "--root", str(root)]) == 0
    assert "initOmit" in capsys.readouterr().err
    folder = tmp_path / "out" / "export" / "pytracking" / "trk" / "default"
    # pytracking: frames start+5 .. end and ground_truth_rect[5:]; its row k is frame k + 5 (1-based boxes)
    np.testing.assert_allclose(np.loadtxt(folder / "Tiger1.txt", delimiter="\t"), gt[5:], atol=1e-3)
    assert len((folder / "Tiger1_time.txt").read_text().split()) == 25
    np.testing.assert_allclose(np.loadtxt(folder / "Tiger2.txt", delimiter="\t"), gt, atol=1e-3)   # no omit there


def _jogging(root: pathlib.Path, beside: str | None = None, video: str = "Jogging",
             first: str = "groundtruth_rect.1.txt") -> np.ndarray:
    """A two-target OTB video (default Jogging: `first` holds target 1, boxes gt; groundtruth_rect.2.txt target 2,
    gt + 20) under root, and a folder `beside` (gt + 40)."""
    gt = np.array([[10, 10, 12, 14]] * 5, np.float64)
    _otb_sequence(root, video, gt, first)
    _otb_sequence(root, video, gt + 20, "groundtruth_rect.2.txt")
    if beside:
        _otb_sequence(root, beside, gt + 40)
    return gt


def test_a_folder_named_like_another_folders_target_is_refused(tmp_path):
    root = tmp_path / "OTB"
    _jogging(root, "Jogging.1")
    seqs, fails = load_dataset(root)
    assert seqs == [] and len(fails) == 1
    msg = fails[0].message
    assert "two sequences named 'Jogging.1'" in msg and "groundtruth_rect.1.txt" in msg and "Jogging.1" in msg


def test_include_with_one_name_twice_is_refused(tmp_path, capsys):
    root = write_gt_tree(tmp_path / "data", {"a": [[5, 5, 10, 10]] * 4})
    write_native_results(tmp_path / "out", root, {"a": [[5, 5, 10, 10]] * 4})
    for name in ("pubA", "pubB"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "a.txt").write_text("5,5,10,10\n" * 4)
    argv = ["report", str(tmp_path / "out"), "--root", str(root),
            "--include", f"X={tmp_path / 'pubA'}", "--include", f"X={tmp_path / 'pubB'}"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--include X= is given twice" in err[0] and "pubA" in err[0] and "pubB" in err[0]


@pytest.mark.parametrize("label", ["LaSOT", "LaSOT_ext"])
def test_pysot_scores_lasot_ext_absent_frames_as_lasot(tmp_path, label):
    # 10 frames, 2 absent (NaN ground truth), the result exact elsewhere: pysot's LaSOT rule keeps the 8
    # present frames but divides by all 10, so precision@20 is 8 / 10 for both labels
    gt = [[10 + t, 10, 12, 12] for t in range(10)]
    gt[3] = gt[4] = NAN
    root = write_gt_tree(tmp_path / "data", {"a": gt}, label=label)
    pred = [[10 + t, 10, 12, 12] for t in range(10)]
    write_native_results(tmp_path / "out", root, {"a": pred})
    t = build_report(tmp_path / "out", root, ReportOptions(protocol="pysot")).trackers["trk"]
    assert t.precision_20 == pytest.approx(0.8, abs=1e-12)


def test_a_label_is_read_one_way_for_boxes_and_scores(tmp_path):
    # GOT-10k spellings leave frame 0 out of AO; TB-100 is OTB-2015 (1-based boxes)
    from jaxstaple.datasets.sequence import benchmark_of, known_convention
    for label in ("GOT-10k", "GOT10k", "got-10k"):
        assert benchmark_of(label) == "GOT-10k" and known_convention(label) is False
    for label in ("TB-100", "TB100", "TB-50", "OTB100"):
        assert benchmark_of(label) == "OTB" and known_convention(label) is True
    assert benchmark_of("LaSOT_ext") == "LaSOT" and benchmark_of("my clips") is None
    gt = [[10, 10, 10, 10]] * 5
    pred = [[10, 10, 10, 10]] + [[15, 10, 10, 10]] * 4           # frame 0 right, the rest IoU 5 / 15
    ao = {}
    for label in ("GOT-10k", "GOT10k", "got-10k"):
        root = write_gt_tree(tmp_path / label / "data", {"a": gt}, label=label)
        write_native_results(tmp_path / label / "out", root, {"a": pred})
        ao[label] = build_report(tmp_path / label / "out", root).trackers["trk"].ao
    # frames 1-4 only: 4 x (5 / 15) / 4 (frame 0 in: 3 / 5 x ... = 0.47); 1e-6: the report's 6 decimals
    assert ao == pytest.approx({k: 1 / 3 for k in ao}, abs=1e-6)
    root = write_gt_tree(tmp_path / "tb" / "data", {"a": gt}, label="TB-100")
    seqs, _ = load_dataset(root)
    np.testing.assert_array_equal(seqs[0].gt_xywh[0], [9, 9, 10, 10])     # 1-based on the way in
    # and the got10k export writes 'GOT10k' sequences in GOT-10k's layout, under the toolkit's folder name
    export_results(tmp_path / "GOT10k" / "out", tmp_path / "GOT10k" / "data", "got10k")
    assert (tmp_path / "GOT10k" / "out" / "export" / "got10k" / "GOT-10k" / "trk" / "a" / "a_001.txt").is_file()


def test_a_vot_trajectory_given_to_include_is_named_as_one(tmp_path, capsys):
    # before: "line 1 has 1 values, expected 4" without saying what the file is
    root = write_gt_tree(tmp_path / "data", {"a": [[5, 5, 10, 10]] * 3})
    write_native_results(tmp_path / "out", root, {"a": [[5, 5, 10, 10]] * 3})
    (tmp_path / "vot").mkdir()
    (tmp_path / "vot" / "a.txt").write_text("1\n5,5,10,10\n0\n")
    argv = ["report", str(tmp_path / "out"), "--root", str(root), "--include", f"V={tmp_path / 'vot'}"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a.txt: line 1 has 1 values" in err[0] and "VOT-toolkit trajectory" in err[0]


# ----------------------------------------------------------------------------- a second fresh round on the fixes

def _legend(monkeypatch, out, root, **options):
    """(report, (title, scores) of its success.png) of OUT on ROOT."""
    seen = spy_success_plots(monkeypatch)
    rep = build_report(out, root, ReportOptions(**options))
    return rep, seen["success.png"]


@pytest.mark.parametrize("protocol", ["pysot", "otb"])
def test_got10k_tree_under_a_protocol_without_ao_shows_its_auc(tmp_path, monkeypatch, protocol):
    # before: every legend "[nan]" under a title claiming AO: pysot and otb define no AO
    gt = [[10, 10, 10, 10]] * 6
    root = write_gt_tree(tmp_path / "data", {"a": gt}, label="GOT-10k")
    write_native_results(tmp_path / "out", root, {"a": _shifted(gt, 3)})
    rep, (title, scores) = _legend(monkeypatch, tmp_path / "out", root, protocol=protocol)
    assert title is None and scores is None and rep.trackers["trk"].auc > 0      # the AUC legend


def test_got10k_tree_with_two_spellings_of_its_label_is_one_got10k_tree(tmp_path, monkeypatch):
    # before: labels 'GOT-10k' and 'GOT10k' gave AUC legends (the literal label decided), AO everywhere else
    gt = [[10, 10, 10, 10]] * 6
    root = write_gt_tree(tmp_path / "data", {"a": gt}, label="GOT-10k")
    write_gt_tree(root, {"b": gt}, label="GOT10k")
    write_native_results(tmp_path / "out", root, {"a": _shifted(gt, 3), "b": gt})
    rep, (title, scores) = _legend(monkeypatch, tmp_path / "out", root)
    assert title.endswith("legend: AO (seq. mean)") and scores == {"trk": rep.trackers["trk"].ao}


def test_include_cannot_tell_two_sequences_apart_is_refused(tmp_path, capsys):
    # OTB's Jogging.1 beside a video of the user's named JOGGING-1 (not a copy of Jogging's target: those are
    # refused when loading, beside the video): --include's match ignores case, '.', '-', so before one
    # published Jogging_1.txt was scored for both and the tracker ranked as complete
    root = tmp_path / "OTB"
    _jogging(root, "JOGGING-1")
    seqs, fails = load_dataset(root)
    assert not fails and sorted(s.name for s in seqs) == ["JOGGING-1", "Jogging.1", "Jogging.2"]
    for s in seqs:
        results.write_result(tmp_path / "out", "trk", s, s.gt_xywh, np.full(5, 0.01))
    (tmp_path / "pub").mkdir()
    (tmp_path / "pub" / "Jogging_1.txt").write_text("51,51,12,14\n" * 5)
    argv = ["report", str(tmp_path / "out"), "--root", str(root), "--include", f"pub={tmp_path / 'pub'}"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'Jogging.1' and 'JOGGING-1'" in err[0]


def test_otb_ground_truth_numbered_two_ways_is_refused_and_a_padded_number_is_found(tmp_path):
    gt = np.array([[10, 10, 12, 14]] * 5, np.float64)
    # groundtruth_rect.01.txt beside .1.txt: before, one of the two silently never loaded
    _otb_sequence(tmp_path / "A", "Jogging", gt, "groundtruth_rect.1.txt")
    _otb_sequence(tmp_path / "A", "Jogging", gt + 20, "groundtruth_rect.01.txt")
    _otb_sequence(tmp_path / "A", "Jogging", gt + 40, "groundtruth_rect.2.txt")
    seqs, fails = load_dataset(tmp_path / "A")
    assert seqs == [] and "both the ground truth of target 1" in fails[0].message
    # only .01 and .2: before, Jogging.1 failed naming a groundtruth_rect.1.txt nobody wrote
    _otb_sequence(tmp_path / "B", "Jogging", gt + 20, "groundtruth_rect.01.txt")
    _otb_sequence(tmp_path / "B", "Jogging", gt + 40, "groundtruth_rect.2.txt")
    seqs, fails = load_dataset(tmp_path / "B")
    assert not fails and [s.name for s in seqs] == ["Jogging.1", "Jogging.2"]
    np.testing.assert_array_equal(seqs[0].gt_xywh[0], gt[0] + 20 - [1, 1, 0, 0])     # .01's boxes, 1-based


def test_pytracking_export_of_a_tiger1_too_short_for_its_omit_is_refused(tmp_path, capsys):
    root = tmp_path / "OTB"
    _otb_sequence(root, "Tiger1", np.array([[5, 10, 12, 14]] * 4, np.float64))
    seqs, _ = load_dataset(root)
    results.write_result(tmp_path / "out", "trk", seqs[0], seqs[0].gt_xywh, np.full(4, 0.01))
    assert cli.main(["export", str(tmp_path / "out"), "--to", "pytracking", "--root", str(root)]) == 2
    assert "Tiger1 has 4 rows" in capsys.readouterr().err
    assert not (tmp_path / "out" / "export" / "pytracking" / "trk").exists()     # before: an empty box file


@pytest.mark.parametrize("target, folder", [("pysot", "OTB100"), ("got10k", "OTB2015")])
def test_tb100_exports_into_the_otb100_folder(tmp_path, target, folder):
    root = write_gt_tree(tmp_path / "data", {"a": [[5, 5, 10, 10]] * 3}, label="TB-100")
    write_native_results(tmp_path / "out", root, {"a": [[5, 5, 10, 10]] * 3})
    export_results(tmp_path / "out", root, target)
    assert (tmp_path / "out" / "export" / target / folder / "trk" / "a.txt").is_file()


def test_a_polygon_given_as_results_is_named_as_one(tmp_path, capsys):
    root = write_gt_tree(tmp_path / "data", {"a": [[5, 5, 10, 10]] * 2})
    write_native_results(tmp_path / "out", root, {"a": [[5, 5, 10, 10]] * 2})
    (tmp_path / "poly").mkdir()
    (tmp_path / "poly" / "a.txt").write_text("5,5,15,5,15,15,5,15\n" * 2)
    assert cli.main(["report", str(tmp_path / "out"), "--root", str(root), "--include", f"P={tmp_path / 'poly'}"]) == 2
    assert "a polygon x1,y1,...,x4,y4" in capsys.readouterr().err


# ----------------------------------------------------------------------------- a third round

def test_include_refuses_human4_beside_human4_2(tmp_path, capsys):
    # pysot's Human4-2.txt is Human4's file (the alias): before, with a folder tree of Human4 and Human4_2,
    # that one file was scored for both
    root = write_gt_tree(tmp_path / "data", {"Human4": [[5, 5, 10, 10]] * 3, "Human4_2": [[9, 9, 10, 10]] * 3})
    write_native_results(tmp_path / "out", root, {"Human4": [[5, 5, 10, 10]] * 3, "Human4_2": [[9, 9, 10, 10]] * 3})
    (tmp_path / "pub").mkdir()
    (tmp_path / "pub" / "Human4-2.txt").write_text("9,9,10,10\n" * 3)
    assert cli.main(["report", str(tmp_path / "out"), "--root", str(root), "--include", f"p={tmp_path / 'pub'}"]) == 2
    assert "'Human4' and 'Human4_2'" in capsys.readouterr().err


def test_otb_plain_ground_truth_beside_target_1_fails_that_sequence_alone(tmp_path):
    # before: Human4, Human4.1 and Human4.2, a copy of target 1 scored twice
    gt = np.array([[10, 10, 12, 14]] * 5, np.float64)
    for name in ("groundtruth_rect.txt", "groundtruth_rect.1.txt", "groundtruth_rect.2.txt"):
        _otb_sequence(tmp_path / "OTB", "Human4", gt, name)
    _otb_sequence(tmp_path / "OTB", "Car4", gt)
    seqs, fails = load_dataset(tmp_path / "OTB")
    assert [s.name for s in seqs] == ["Car4"] and [f.name for f in fails] == ["Human4"]      # the others load
    assert "groundtruth_rect.txt beside groundtruth_rect.1.txt" in fails[0].message


def test_otb_plain_ground_truth_beside_target_2_is_targets_1_and_2(tmp_path):
    # a fork of the OTB download script writes target 1 as the plain file: it loaded before the refusal
    # above was first written too widely (a fifth round found it), and loads again
    _jogging(tmp_path / "OTB", first="groundtruth_rect.txt")
    seqs, fails = load_dataset(tmp_path / "OTB")
    assert not fails and [s.name for s in seqs] == ["Jogging", "Jogging.2"]


def test_a_stray_folder_named_like_a_target_does_not_hide_it(tmp_path):
    gt = _jogging(tmp_path / "OTB")
    (tmp_path / "OTB" / "Jogging.2").mkdir()            # no img/: not a sequence
    seqs, fails = load_dataset(tmp_path / "OTB")
    assert not fails and [s.name for s in seqs] == ["Jogging.1", "Jogging.2"]    # before: Jogging.2 failed
    np.testing.assert_array_equal(seqs[1].gt_xywh[0], gt[0] + 20 - [1, 1, 0, 0])


@pytest.mark.parametrize("label, target, folder", [("TB-50", "got10k", "OTBtb50"), ("OTB-2015", "got10k", "OTB2015"),
                                                   ("OTB-2015", "pysot", "OTB100"), ("otb100", "pysot", "OTB100")])
def test_otb_spellings_export_into_the_toolkits_folders(tmp_path, label, target, folder):
    root = write_gt_tree(tmp_path / "data", {"a": [[5, 5, 10, 10]] * 3}, label=label)
    write_native_results(tmp_path / "out", root, {"a": [[5, 5, 10, 10]] * 3})
    export_results(tmp_path / "out", root, target)
    assert (tmp_path / "out" / "export" / target / folder / "trk" / "a.txt").is_file()


# ----------------------------------------------------------------------------- a fourth round

def _tiger1_result(tmp_path: pathlib.Path, frames: int = 12, first_frame: int = 1) -> tuple[pathlib.Path, np.ndarray]:
    """OTB ROOT holding Tiger1 (1-based boxes moving 2 px a frame; frame files numbered from `first_frame`) and
    OUT/trk's exact result of it; returns (ROOT, its ground truth)."""
    root = tmp_path / "OTB"
    gt = np.array([[5 + 2 * t, 10, 12, 14] for t in range(frames)], np.float64)
    _otb_sequence(root, "Tiger1", gt)
    img = root / "Tiger1" / "img"
    for t in reversed(range(frames)):
        (img / f"{t + 1:04d}.jpg").rename(img / f"{t + first_frame:04d}.jpg")
    seqs, fails = load_dataset(root)
    assert not fails and seqs[0].num_frames == frames
    results.write_result(tmp_path / "out", "trk", seqs[0], seqs[0].gt_xywh, np.full(frames, 0.01))
    return root, gt



def test_pytracking_export_of_a_tiger1_already_starting_on_frame_6_is_not_cut_again(tmp_path):
    # before: the 5 rows were cut by name, so a copy that already starts on frame 6 lost 5 more
    root, gt = _tiger1_result(tmp_path, first_frame=6)       # frames 0006.jpg .. 0017.jpg
    export_results(tmp_path / "out", root, "pytracking")
    rows = np.loadtxt(tmp_path / "out" / "export" / "pytracking" / "trk" / "default" / "Tiger1.txt", delimiter="\t")
    np.testing.assert_allclose(rows, gt, atol=1e-3)         # row k is frame k + 6, as pytracking reads it


def test_include_of_pytrackings_own_tiger1_says_why_it_is_short(tmp_path, capsys):
    root, gt = _tiger1_result(tmp_path)
    (tmp_path / "pt").mkdir()
    np.savetxt(tmp_path / "pt" / "Tiger1.txt", gt[5:], delimiter="\t", fmt="%d")     # pytracking's 7 rows
    assert cli.main(["report", str(tmp_path / "out"), "--root", str(root), "--include", f"pt={tmp_path / 'pt'}"]) == 2
    err = capsys.readouterr().err
    assert "7 lines, expected 12" in err and "initOmit" in err and "5 NaN rows in front" in err


@pytest.mark.parametrize("folder, pysot, pytracking", [("Human4-2", "Human4-2", "Human4_2"),
                                                       ("Jogging_1", "Jogging-1", "Jogging_1")])
def test_otb_targets_split_into_folders_export_under_the_toolkits_names(tmp_path, folder, pysot, pytracking):
    # before: a folder already split as Human4-2 went to pytracking as Human4-2.txt ("Result not found" there)
    root = tmp_path / "OTB"
    _otb_sequence(root, folder, np.array([[10, 10, 12, 14]] * 4, np.float64))
    seqs, _ = load_dataset(root)
    results.write_result(tmp_path / "out", "trk", seqs[0], seqs[0].gt_xywh, np.full(4, 0.01))
    export_results(tmp_path / "out", root, "pysot")
    export_results(tmp_path / "out", root, "pytracking")
    assert (tmp_path / "out" / "export" / "pysot" / "OTB100" / "trk" / f"{pysot}.txt").is_file()
    assert (tmp_path / "out" / "export" / "pytracking" / "trk" / "default" / f"{pytracking}.txt").is_file()


# ----------------------------------------------------------------------------- a fifth round

def test_a_pysot_style_copy_per_target_is_one_sequence_each(tmp_path):
    # pysot-toolkit's README copies Jogging into Jogging-1/ and Jogging-2/, each keeping both numbered files:
    # before, each copy was split again (Jogging-1.1, Jogging-1.2, ...: targets counted twice)
    gt = _jogging(tmp_path / "OTB")
    for k in (1, 2):
        shutil.copytree(tmp_path / "OTB" / "Jogging", tmp_path / "OTB" / f"Jogging-{k}")
    shutil.rmtree(tmp_path / "OTB" / "Jogging")
    seqs, fails = load_dataset(tmp_path / "OTB")
    assert not fails and [s.name for s in seqs] == ["Jogging-1", "Jogging-2"]
    np.testing.assert_array_equal(seqs[1].gt_xywh[0], gt[0] + 20 - [1, 1, 0, 0])     # Jogging-2: target 2
    for s in seqs:
        results.write_result(tmp_path / "out", "trk", s, s.gt_xywh, np.full(5, 0.01))
    export_results(tmp_path / "out", tmp_path / "OTB", "got10k")           # got10k's names: Jogging.1, Jogging.2
    assert sorted(p.name for p in (tmp_path / "out" / "export" / "got10k" / "OTB2015" / "trk").glob("*.txt")) == [
        "Jogging.1.txt", "Jogging.2.txt"]


def test_pysot_export_of_tiger1_starts_where_pysot_does(tmp_path, capsys):
    # pysot's OTB100.json holds Tiger1's 349 frames from frame 6: before, all 354 rows were written
    root, gt = _tiger1_result(tmp_path)
    assert cli.main(["export", str(tmp_path / "out"), "--to", "pysot", "--root", str(root)]) == 0
    assert "initOmit" in capsys.readouterr().err
    rows = np.loadtxt(tmp_path / "out" / "export" / "pysot" / "OTB100" / "trk" / "Tiger1.txt", delimiter=",")
    np.testing.assert_allclose(rows, gt[5:], atol=1e-3)


def test_a_tiger1_copy_starting_after_frame_6_cannot_be_lined_up(tmp_path, capsys):
    # before: exported whole to pytracking, every row one frame early there
    root, _ = _tiger1_result(tmp_path, frames=8, first_frame=7)     # frames 0007.jpg ..
    assert cli.main(["export", str(tmp_path / "out"), "--to", "pytracking", "--root", str(root)]) == 2
    assert "starts on frame 7" in capsys.readouterr().err


# ----------------------------------------------------------------------------- a sixth round

def test_a_users_video_named_like_a_copy_keeps_all_its_targets(tmp_path):
    # before (the fifth round's rule, too wide): car_1/ with .1 and .2 loaded target 1 only
    _jogging(tmp_path / "OTB", video="car_1")
    seqs, fails = load_dataset(tmp_path / "OTB")
    assert not fails and [s.name for s in seqs] == ["car_1.1", "car_1.2"]
    for s in seqs:
        results.write_result(tmp_path / "out", "trk", s, s.gt_xywh, np.full(5, 0.01))
    export_results(tmp_path / "out", tmp_path / "OTB", "pysot")
    assert sorted(p.name for p in (tmp_path / "out" / "export" / "pysot" / "OTB100" / "trk").glob("*.txt")) == [
        "car_1-1.txt", "car_1-2.txt"]                      # its own name kept, the target as pysot writes it


@pytest.mark.parametrize("copy", ["Jogging-1", "Human4-2"])
def test_copies_beside_the_video_they_were_copied_from_are_read_once(tmp_path, copy):
    # pysot-toolkit's README copies Jogging to Jogging-1/ and Jogging-2/ and keeps Jogging/: before, the copies
    # were loaded beside the video's own targets, each target scored twice. Now the copies are left out, saying so.
    _jogging(tmp_path / "OTB")
    _otb_sequence(tmp_path / "OTB", "Human4", np.array([[10, 10, 12, 14]] * 5, np.float64), "groundtruth_rect.2.txt")
    shutil.copytree(tmp_path / "OTB" / copy.split("-")[0], tmp_path / "OTB" / copy)
    with pytest.warns(UserWarning, match=f"{copy} is a copy of .* the target is scored once"):
        seqs, fails = load_dataset(tmp_path / "OTB")
    assert not fails and [s.name for s in seqs] == ["Human4", "Jogging.1", "Jogging.2"]


def test_two_copies_of_one_target_are_refused(tmp_path):
    # a last check: Jogging-1/ and Jogging_1/ without Jogging/ loaded both, target 1 scored twice
    _jogging(tmp_path / "OTB")
    for copy in ("Jogging-1", "Jogging_1"):
        shutil.copytree(tmp_path / "OTB" / "Jogging", tmp_path / "OTB" / copy)
    shutil.rmtree(tmp_path / "OTB" / "Jogging")
    seqs, fails = load_dataset(tmp_path / "OTB")
    assert seqs == [] and "are both copies of Jogging's target 1" in fails[0].message


# ----------------------------------------------------------------------------- an eighth look: the quiet leftovers

@pytest.mark.parametrize("a, b", [("SV", "sv"), ("FOC/OV", "FOC_OV"), ("SV", "S-V"), ("FOC/OV", "FOCOV")])
def test_attribute_codes_spelled_two_ways_are_refused(tmp_path, capsys, a, b):
    # before: two per-attribute rows (and for FOC/OV, FOC_OV one plot file written twice, the second over the first)
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt, "z": gt}, attributes={"x": [a, "OCC"], "y": [a], "z": [b]})
    seqs, fails = load_dataset(root)
    assert seqs == [] and f"{a!r} (2: x, y) and {b!r} (1: z) differ only in case or punctuation" in fails[0].message
    (tmp_path / "out" / "trk").mkdir(parents=True)
    (tmp_path / "out" / "trk" / "x.txt").write_text("5,5,10,10\n" * 3)
    assert cli.main(["report", str(tmp_path / "out"), "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "one attribute or two?" in err[0]


def test_attribute_codes_spelled_alike_are_one_attribute(tmp_path):
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt}, attributes={"x": ["SV", "OCC"], "y": ["SV"]})
    write_native_results(tmp_path / "out", root, {"x": gt, "y": gt})
    rep = build_report(tmp_path / "out", root)
    assert sorted(rep.trackers["trk"].attributes) == ["OCC", "SV"] and rep.trackers["trk"].attributes["SV"].num_sequences == 2


def test_include_results_one_pixel_off_the_first_box_are_named(tmp_path, capsys):
    # published 0-based results beside a 1-based (UAV123) tree: every box 1 px up and left, scored as read, and
    # before without a word (precision stays 1 at 20 px; AUC drops)
    gt = {"a": [[5, 5, 10, 10], [7, 5, 10, 10], [9, 6, 10, 10]], "b": [[20, 8, 12, 9]] * 3}
    root = write_gt_tree(tmp_path / "data", gt, label="UAV123")
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "pub").mkdir()
    for name, rows in gt.items():
        (tmp_path / "pub" / f"{name}.txt").write_text("".join(f"{x - 1},{y - 1},{w},{h}\n" for x, y, w, h in rows))
    argv = ["report", str(tmp_path / "out"), "--root", str(root), "--include", f"P={tmp_path / 'pub'}"]
    assert cli.main(argv) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(err) == 1 and "P: in 2 of 2 sequences the first box is the ground truth's first box moved by one " \
                             "pixel: (-1, -1) px in a, b (read as 1-based)" in err[0]
    # the tracker's own results (the first box as given) draw no such line
    assert "trk:" not in err[0]


def test_a_first_box_off_along_one_axis_only_is_not_a_convention(tmp_path):
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, {"a": [[6, 5, 10, 10]] * 3})
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        build_report(tmp_path / "out", root)


def test_result_files_of_sequences_the_dataset_lacks_are_named(tmp_path, capsys):
    # before: S1.txt beside s1.txt and a result of a sequence missing from ROOT were left out in silence
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"s1": gt, "s2": gt})
    write_native_results(tmp_path / "out", root, {"s1": gt, "s2": gt})
    for stray in ("S1.txt", "gone.txt"):
        (tmp_path / "out" / "trk" / stray).write_text("5,5,10,10\n" * 3)
    (tmp_path / "pub").mkdir()
    for name in ("S1.txt", "s2.txt", "other.txt"):     # S1.txt is s1's in another tracker's folder (any case)
        (tmp_path / "pub" / name).write_text("5,5,10,10\n" * 3)
    argv = ["report", str(tmp_path / "out"), "--root", str(root), "--include", f"P={tmp_path / 'pub'}"]
    assert cli.main(argv) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert any("trk: 2 result files in" in e and "name no sequence of the dataset (gone.txt, S1.txt): not scored" in e
               for e in err), err
    assert any("P: 1 result file in" in e and "names no sequence of the dataset (other.txt)" in e for e in err), err
    assert len(err) == 2


# ----------------------------------------------------------------------------- a ninth, fresh round on the eighth

def _report_warnings(capsys, argv) -> tuple[int, list[str]]:
    code = cli.main(argv)
    return code, [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def test_an_attribute_code_without_a_letter_or_digit_is_refused(tmp_path, capsys):
    # before: '?' beside 'attr' gave two rows whose plots were both attr_attr_*.png (the second over the first)
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt}, attributes={"x": ["attr"], "y": ["?"]})
    seqs, fails = load_dataset(root)
    assert seqs == [] and "attribute code '?' (1: y) has no letter or digit" in fails[0].message
    (tmp_path / "out" / "trk").mkdir(parents=True)
    (tmp_path / "out" / "trk" / "x.txt").write_text("5,5,10,10\n" * 3)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root)])
    assert code == 2 and len(err) == 1 and err[0].count(str(root)) == 1, err   # ROOT named once (before: three times)


def test_attribute_table_blank_codes_and_stray_entries(tmp_path):
    # before: "(none)" and "  " became an attribute named '' (its own row and plots); entries A and zzz, which name
    # no sequence, changed nothing without a word
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"a": gt, "b": gt})
    (root / "attributes.json").write_text('{"a": ["SV", "(none)", "  "], "A": ["FM"], "zzz": ["OCC"]}')
    with pytest.warns(UserWarning, match=r"attributes.json: 2 entries name no sequence of the dataset \('A', 'zzz'\)"):
        seqs, fails = load_dataset(root)
    assert not fails and {s.name: s.attributes for s in seqs} == {"a": ("SV",), "b": ()}


def test_one_pixel_warning_names_each_move_and_convention(tmp_path, capsys):
    # before: one direction and one convention for every sequence listed ("(a, b) moved by (+1, +1), read as 1-based")
    gt = {"a": [[5, 5, 10, 10]] * 3, "b": [[20, 8, 12, 9]] * 3, "c": [[30, 8, 12, 9]] * 3}
    root = write_gt_tree(tmp_path / "data", gt, label="UAV123")
    (root / "c" / "meta.json").write_text('{"dataset": "VOT2018"}')        # a mixed tree: c is 0-based
    (tmp_path / "pub").mkdir()
    moves = {"a": 1, "b": -1, "c": -1}
    for name, rows in gt.items():
        d = moves[name]
        (tmp_path / "pub" / f"{name}.txt").write_text("".join(f"{x + d},{y + d},{w},{h}\n" for x, y, w, h in rows))
    write_native_results(tmp_path / "out", root, gt)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root),
                                          "--include", f"P={tmp_path / 'pub'}"])
    assert code == 0 and len(err) == 1, err
    for part in ("(+1, +1) px in a (read as 1-based)", "(-1, -1) px in b (read as 1-based)",
                 "(-1, -1) px in c (read as 0-based)"):
        assert part in err[0], err


def test_files_that_belong_to_a_sequence_are_not_called_strays(tmp_path, capsys):
    # before: pytracking's a_time.txt, a failed Jogging's Jogging.1.txt / .2.txt and hidden files were named as
    # results of no sequence, while a b.TXT (never read) was not named
    root = tmp_path / "OTB"
    gt = _jogging(root, beside="Car")
    (root / "Jogging" / "groundtruth_rect.txt").write_text("10,10,12,14\n" * 5)      # plain beside .1: Jogging fails
    out = tmp_path / "out" / "trk"
    out.mkdir(parents=True)
    for name, boxes in (("Car", gt + 40), ("Jogging.1", gt), ("Jogging.2", gt + 20)):
        (out / f"{name}.txt").write_text("".join(",".join(f"{v:g}" for v in r) + "\n" for r in boxes))
    (out / ".js-staging-1.txt").write_text("1,2,3,4\n")
    (out / "._Car.txt").write_text("junk")
    (tmp_path / "pub").mkdir()
    (tmp_path / "pub" / "car.txt").write_text("".join(",".join(f"{v:g}" for v in r) + "\n" for r in gt + 40))
    (tmp_path / "pub" / "car_time.txt").write_text("0.01\n" * 5)
    (tmp_path / "pub" / "Jogging.TXT").write_text("10,10,12,14\n" * 5)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root),
                                          "--include", f"P={tmp_path / 'pub'}"])
    warned = [e for e in err if "warning" in e and "name" in e and "no sequence" in e]
    assert code == 1 and len(warned) == 1, err            # exit 1: Jogging did not load
    assert "P: 1 result file in" in warned[0] and "(Jogging.TXT)" in warned[0], err


def test_an_unreadable_include_file_is_said_on_the_console(tmp_path, capsys):
    # before: the tracker dropped out of the ranking (incomplete) with exit 0; the reason was only in report.json
    gt = {"a": [[5, 5, 10, 10]] * 3, "b": [[20, 8, 12, 9]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "pub").mkdir()
    (tmp_path / "pub" / "a.txt").write_text("5,5,10,10\n" * 3)
    (tmp_path / "pub" / "b.txt").write_text("20,8,12,9\n20,8,twelve,9\n20,8,12,9\n")
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root),
                                          "--include", f"P={tmp_path / 'pub'}"])
    assert code == 0 and len(err) == 1 and "P: 1 result file could not be scored" in err[0] and "b.txt" in err[0], err


def test_report_json_keeps_the_warnings(tmp_path):
    # before: a second build_report in one process printed nothing (Python shows a warning once per place) and
    # report.json / report.md kept none of it
    import json
    gt = {"s1": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "out" / "trk" / "gone.txt").write_text("5,5,10,10\n" * 3)
    for _ in range(2):
        rep = build_report(tmp_path / "out", root)
        assert rep.warnings and "name" in rep.warnings[0] and "(gone.txt)" in rep.warnings[0]
        assert json.loads((tmp_path / "out" / "report.json").read_text())["warnings"] == rep.warnings
        assert "(gone.txt)" in (tmp_path / "out" / "report.md").read_text()


def _vot_sequence(folder):
    """A 3-frame VOT sequence (40x40 frames, one box) at `folder`, without tags; returns the folder."""
    (folder / "color").mkdir(parents=True)
    for t in range(3):
        cv2.imwrite(str(folder / "color" / f"{t + 1:08d}.jpg"), np.full((40, 40, 3), 50, np.uint8))
    (folder / "groundtruth.txt").write_text("5,5,10,10\n" * 3)
    return folder


def test_small_messages(tmp_path, capsys):
    # --include of a file said "no such folder"; an unscored tracker holding A.txt for sequence a was said to hold
    # no result file; a VOT occlusion.tag beside occlusion.label listed occlusion twice
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "f.txt").write_text("x")
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root),
                                          "--include", f"P={tmp_path / 'f.txt'}"])
    assert code == 2 and "is a file, not a folder" in err[0]
    (tmp_path / "out" / "odd").mkdir()
    (tmp_path / "out" / "odd" / "A.txt").write_text("5,5,10,10\n" * 3)
    rep = build_report(tmp_path / "out", root)
    assert "holds no result file for any of the 1 sequences (A.txt names none of them)" in rep.unscored["odd"]
    vot = _vot_sequence(tmp_path / "vot" / "seq")
    for ext in (".tag", ".label"):
        (vot / f"occlusion{ext}").write_text("0\n1\n0\n")
    seqs, fails = load_dataset(tmp_path / "vot", "vot")
    assert not fails and seqs[0].attributes == ("occlusion",)


# ----------------------------------------------------------------------------- a tenth, fresh round on the ninth

def test_a_file_name_that_is_not_utf8_does_not_stop_the_report(tmp_path, capsys):
    # before: "'utf-8' codec can't encode character '\\udcff'", exit 2, nothing written (the stray warning in report.md)
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    odd = (tmp_path / "out" / "trk").as_posix().encode() + b"/bad\xff\nname.txt"
    with open(odd, "w") as f:
        f.write("5,5,10,10\n" * 3)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root)])
    assert code == 0 and len(err) == 1 and "(bad\\xff\\nname.txt)" in err[0], err
    md = (tmp_path / "out" / "report.md").read_text()          # Markdown escapes the backslashes again
    assert "bad" in md and "xff" in md and "nname.txt" in md
    os_folder = (tmp_path / "out").as_posix().encode() + b"/caf\xe9"
    import os
    os.mkdir(os_folder)
    with open(os_folder + b"/a.txt", "w") as f:
        f.write("5,5,10,10\n" * 3)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root)])
    assert code == 2 and len(err) == 1 and "caf\\xe9 has a name that is not UTF-8 text" in err[0], err


@pytest.mark.parametrize("a, b", [("ßV", "V"), ("\u212aV", "KV"), ("CAFE", "CAFE\u0301")])
def test_codes_in_other_scripts_have_plot_files_of_their_own(tmp_path, a, b):
    # before: ßV and V (the Kelvin sign's KV and KV; a decomposed CAFÉ and CAFE) passed the check but shared one plot
    # file, one attribute's plots lost; now codes are told apart as their plots' file names are
    from jaxstaple.scoring.report_files import attribute_file_stem
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt}, attributes={"x": [a], "y": [b]})
    seqs, fails = load_dataset(root)
    if unicodedata.normalize("NFC", a) == unicodedata.normalize("NFC", b):     # the Kelvin sign is K: one code
        assert not fails and seqs[0].attributes == seqs[1].attributes
    elif attribute_file_stem(a).casefold() == attribute_file_stem(b).casefold():
        assert seqs == [] and "differ only in case or punctuation" in fails[0].message
    else:
        assert not fails
        write_native_results(tmp_path / "out", root, {"x": gt, "y": gt})
        build_report(tmp_path / "out", root)
        plots = sorted(p.name for p in (tmp_path / "out" / "plots").glob("attr_*_success.png"))
        assert len(plots) == 2, plots


@pytest.mark.parametrize("a, b", [("遮挡", "光照"), ("ÖV", "ÜV"), ("CAFÉ", "CAF"), ("Σ", "Δ")])
def test_codes_in_other_scripts_are_not_refused(tmp_path, a, b):
    # before: 遮挡 and Σ were refused as having no letter or digit, ÖV / ÜV and CAFÉ / CAF as one code
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt}, attributes={"x": [a], "y": [b]})
    seqs, fails = load_dataset(root)
    assert not fails and {s.name: s.attributes for s in seqs} == {"x": (a,), "y": (b,)}
    write_native_results(tmp_path / "out", root, {"x": gt, "y": gt})
    rep = build_report(tmp_path / "out", root)
    assert sorted(rep.trackers["trk"].attributes) == sorted([a, b])
    assert len(list((tmp_path / "out" / "plots").glob("attr_*_success.png"))) == 2


def test_a_code_too_long_for_a_file_name_is_refused_before_any_work(tmp_path):
    # before: refused only when the plots were written ("File name too long"): eval tracked everything first
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt}, attributes={"x": ["A" * 240]})
    seqs, fails = load_dataset(root)
    assert seqs == [] and "would name its plots' files with 240 bytes, over 200" in fails[0].message


def test_a_tracker_folder_of_upper_case_txt_files_is_said(tmp_path):
    # before: OUT/upper/ holding only a.TXT was left out of the report without a word
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "out" / "upper").mkdir()
    (tmp_path / "out" / "upper" / "a.TXT").write_text("5,5,10,10\n" * 3)
    rep = build_report(tmp_path / "out", root)
    assert "only '.txt' files are read (a.TXT)" in rep.unscored["upper"]


def test_none_in_a_meta_list_and_a_bad_attribute_table(tmp_path):
    # before: ["SV", "(none)"] refused the dataset over a code '' nobody wrote; a bad attributes.json was "1 not
    # loaded" while every sequence was scored with the files' attributes instead
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt}, attributes={"x": ["SV"]})
    (root / "x" / "meta.json").write_text('{"dataset": "UAV123", "official_attributes": ["SV", "(none)"]}')
    seqs, fails = load_dataset(root)
    assert not fails and seqs[0].attributes == ("SV",)
    (root / "attributes.json").write_text('{"x": "FM"}')
    seqs, fails = load_dataset(root)
    assert seqs == [] and "entry 'x': a list of codes such as" in fails[0].message


def test_a_stray_target_result_of_a_loaded_sequence_is_named(tmp_path, capsys):
    # before: a.1.txt beside a.txt was never named (the exemption for a failed OTB video's targets held for all)
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "out" / "trk" / "a.1.txt").write_text("5,5,10,10\n" * 3)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root)])
    assert code == 0 and len(err) == 1 and "(a.1.txt)" in err[0], err


def test_attribute_order_listing_a_code_twice_and_a_hidden_vot_tag(tmp_path):
    # before: attribute_names.txt with SV twice made two flag positions mean SV; macOS's ._occlusion.tag failed its
    # VOT sequence with a parse error
    from jaxstaple.datasets._io import attribute_order
    att = tmp_path / "att"
    att.mkdir()
    (att / "attribute_names.txt").write_text("SV\nFM\nSV\n")
    with pytest.raises(Exception, match="attribute 'SV' is listed 2 times"):
        attribute_order(att, ("SV", "FM"))
    vot = _vot_sequence(tmp_path / "vot" / "seq")
    (vot / "occlusion.tag").write_text("0\n1\n0\n")
    (vot / "._occlusion.tag").write_bytes(b"\x00\x05\x16\x07 Mac OS X")
    seqs, fails = load_dataset(tmp_path / "vot", "vot")
    assert not fails and seqs[0].attributes == ("occlusion",)


# ----------------------------------------------------------------------------- an eleventh, fresh round on the tenth

def _odd(path: pathlib.Path, suffix: bytes) -> bytes:
    return path.as_posix().encode() + suffix


def test_names_that_are_not_utf8_are_refused_in_one_line_before_scoring(tmp_path, capsys):
    # before: "'utf-8' codec can't encode character '\\udcff'", naming no path, after all the scoring
    import os
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    shutil.copytree(root / "a", os.fsdecode(_odd(root, b"/seq\xff")))
    seqs, fails = load_dataset(root)
    assert seqs == [] and "is not UTF-8 text" in fails[0].message
    shutil.rmtree(os.fsdecode(_odd(root, b"/seq\xff")))
    odd_root = os.fsdecode(_odd(tmp_path, b"/root\xff"))
    shutil.copytree(root, odd_root)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", odd_root])
    assert code == 2 and len(err) == 1 and "root\\xff: its path is not UTF-8 text" in err[0], err
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root), "--include",
                                          os.fsdecode(b"t\xff=") + str(tmp_path / "out" / "trk")])
    assert code == 2 and len(err) == 1 and "the name is not UTF-8 text" in err[0], err
    vot = _vot_sequence(tmp_path / "vot" / "seq")
    with open(_odd(vot, b"/occ\xfflusion.tag"), "w") as f:
        f.write("0\n1\n0\n")
    seqs, fails = load_dataset(tmp_path / "vot", "vot")
    assert seqs == [] and "is not UTF-8 text" in fails[0].message


def test_attribute_files_keep_multi_word_codes(tmp_path):
    # before: "Scale Variation, Fast Motion" became four attributes (Scale, Variation, Fast, Motion)
    from jaxstaple.datasets._io import attribute_order, read_attribute_file
    f = tmp_path / "att.txt"
    f.write_text("Scale Variation, Fast Motion\n")
    assert read_attribute_file(f, None) == ("Scale Variation", "Fast Motion")
    f.write_text("Scale Variation\nFast  Motion\n")
    assert read_attribute_file(f, None) == ("Scale Variation", "Fast Motion")
    f.write_text("SV FM\n")                        # two codes, or one name? refused
    with pytest.raises(Exception, match="several codes, or one attribute named so"):
        read_attribute_file(f, None)
    (tmp_path / "attribute_names.txt").write_text("Scale Variation\nFast Motion\n")   # one code per line
    assert attribute_order(tmp_path, ()) == ("Scale Variation", "Fast Motion")


@pytest.mark.parametrize("how", ["broken-link", "folder", "capitals"])
def test_an_attribute_table_that_cannot_be_read_is_not_ignored(tmp_path, how):
    # before: a broken link, a folder or Attributes.json was ignored in silence
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt})
    if how == "broken-link":
        (root / "attributes.json").symlink_to(tmp_path / "nowhere.json")
    elif how == "folder":
        (root / "attributes.json").mkdir()
    else:
        (root / "Attributes.json").write_text('{"x": ["SV"]}')
    seqs, fails = load_dataset(root)
    assert seqs == [] and ("not a readable file" in fails[0].message or "(lower case)" in fails[0].message)


@pytest.mark.parametrize("a, b", [("कि", "का"), ("שָׁ", "שׁ")])
def test_codes_told_apart_by_their_vowel_signs(tmp_path, a, b):
    # before: vowel signs and niqqud counted as punctuation: two codes refused as one
    from jaxstaple.scoring.report_files import attribute_file_stem
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt}, attributes={"x": [a], "y": [b]})
    seqs, fails = load_dataset(root)
    assert not fails and attribute_file_stem(a) != attribute_file_stem(b)
    assert attribute_file_stem("ที") == "ที"          # Thai: the vowel stays in the file name


def test_an_nfd_code_is_the_nfc_code(tmp_path):
    # before: éclairage in NFC and in NFD (macOS's file names) were refused as two spellings that print alike
    gt = [[5, 5, 10, 10]] * 3
    nfc, nfd = unicodedata.normalize("NFC", "éclairage"), unicodedata.normalize("NFD", "éclairage")
    root = write_gt_tree(tmp_path / "data", {"x": gt, "y": gt}, attributes={"x": [nfc], "y": [nfd]})
    seqs, fails = load_dataset(root)
    assert not fails and seqs[0].attributes == seqs[1].attributes == (nfc,)


def test_a_sequence_named_overall_is_refused(tmp_path, capsys):
    # before: report.csv held two rows trk,OVERALL (the sequence's and the summary), a reader could take either
    gt = {"OVERALL": [[5, 5, 10, 10]] * 3, "b": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    code, err = _report_warnings(capsys, ["report", str(tmp_path / "out"), "--root", str(root)])
    assert code == 2 and len(err) == 1 and "a sequence is named OVERALL" in err[0], err


def test_latex_per_attribute_header_escapes_names_for_latex(tmp_path):
    # before: the header carried Markdown escapes (a backslash before the bar) and an incomplete tracker's 'B*'
    gt = {"x": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt, attributes={"x": ["SV"]})
    write_native_results(tmp_path / "out", root, gt, tracker="v1|v2")
    tex = (build_report(tmp_path / "out", root) and (tmp_path / "out" / "report.tex").read_text())
    header = next(line for line in tex.splitlines() if line.startswith("Attribute & "))
    assert header == r"Attribute & v1\textbar{}v2 \\", header      # before: v1\textbackslash{}\textbar{}v2


def test_a_pytracking_layout_inside_out_is_said(tmp_path):
    # before: OUT/pytrk/default/*.txt was left out of the report without a word
    gt = {"a": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (tmp_path / "out" / "pytrk" / "default").mkdir(parents=True)
    (tmp_path / "out" / "pytrk" / "default" / "a.txt").write_text("5,5,10,10\n" * 3)
    rep = build_report(tmp_path / "out", root)
    assert any("pytrk/default/" in w and "--include NAME=PATH" in w for w in rep.warnings or []), rep.warnings


# ----------------------------------------------------------------------------- a twelfth, fresh round on the eleventh

@pytest.mark.parametrize("flags", ["1,0,0.5,0,0,0,0,0,0,0,0", "1,0,nan,0,0,0,0,0,0,0,0", "1,0,O,0,0,0,0,0,0,0,0",
                                   "IV SV OCC\n1,0,0,0,0,0,0,0,0,0,0", "true,false,0,0,0,0,0,0,0,0,0"])
def test_a_vector_with_an_odd_flag_is_refused_not_read_as_codes(tmp_path, flags):
    # before: the file went to the code reader, the report scored rows named '1', '0', '0.5', exit 0
    from jaxstaple.datasets._io import read_attribute_file
    f = tmp_path / "Basketball.txt"
    f.write_text(flags)
    with pytest.raises(Exception, match="attribute flag|numbers and words mixed"):
        read_attribute_file(f, ("IV", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OPR", "OV", "BC", "LR"))
    f.write_text("1, 0,1.0,0,0,0,0,0,0,0,-0\r\n")   # what is a 0/1 vector stays one
    assert read_attribute_file(f, ("IV", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OPR", "OV", "BC", "LR")) == ("IV", "OCC")


def test_several_lines_of_short_codes_are_refused_and_names_are_one_code(tmp_path):
    # before: 'SV FM' / 'OCC IV' on two lines were two multi-word codes; 'Scale Variation' alone was refused
    from jaxstaple.datasets._io import read_attribute_file
    f = tmp_path / "a.txt"
    f.write_text("SV FM\nOCC IV\n")
    with pytest.raises(Exception, match="several codes, or one attribute named so"):
        read_attribute_file(f, None)
    f.write_text("Scale Variation\n")
    assert read_attribute_file(f, None) == ("Scale Variation",)
    f.write_text('Scale Variation (size changes, e.g. 2x), FM  % MATLAB comment\n# a comment\n')
    assert read_attribute_file(f, None) == ("Scale Variation", "FM")


def test_export_says_which_sequences_did_not_load(tmp_path, capsys):
    # before: a complete result of a sequence that failed to load was left out of the export, exit 0
    gt = {"a": [[5, 5, 10, 10]] * 3, "b": [[5, 5, 10, 10]] * 3}
    root = write_gt_tree(tmp_path / "data", gt)
    write_native_results(tmp_path / "out", root, gt)
    (root / "b" / "groundtruth.txt").write_text("5,5,10\n" * 3)
    assert cli.main(["export", str(tmp_path / "out"), "--to", "pysot", "--root", str(root)]) == 1
    out = capsys.readouterr().out
    assert "1 not loaded (not exported):" in out and "b:" in out


def test_meta_string_codes_split_as_attribute_files_do(tmp_path):
    # before: "SV; FM" was one code 'SV; FM' (the sequence out of the SV and FM rows); ["SV, FM"] in attributes.json too
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt})
    (root / "x" / "meta.json").write_text('{"dataset": "UAV123", "official_attributes": "SV; FM (fast motion)"}')
    seqs, fails = load_dataset(root)
    assert not fails and seqs[0].attributes == ("SV", "FM")
    (root / "attributes.json").write_text('{"x": ["SV, FM"]}')
    seqs, fails = load_dataset(root)
    assert seqs == [] and "'SV, FM' holds a separator: one code or several?" in fails[0].message


@pytest.mark.parametrize("fmt, digits", [("otb", 4), ("dtb70", 5)])
def test_attribute_names_txt_orders_otb_and_dtb70_vectors(tmp_path, fmt, digits):
    # before: OTB and DTB70 trees ignored anno/att/attribute_names.txt (UAV123's read it)
    root = tmp_path / "tree"
    img = root / "Basketball" / "img"
    img.mkdir(parents=True)
    for t in range(3):
        cv2.imwrite(str(img / f"{t + 1:0{digits}d}.jpg"), np.full((40, 40, 3), 50, np.uint8))
    (root / "Basketball" / "groundtruth_rect.txt").write_text("5,5,10,10\n" * 3)
    att = root / "anno" / "att"
    att.mkdir(parents=True)
    (att / "Basketball.txt").write_text("1,0,0,0,0,0,0,0,0,0,1")
    (att / "attribute_names.txt").write_text("\n".join(f"A{k}" for k in range(1, 12)))
    seqs, fails = load_dataset(root, fmt)
    assert not fails and seqs[0].attributes == ("A1", "A11")


# ----------------------------------------------------------------------------- a thirteenth, fresh round on the twelfth

def test_otb_vectors_in_the_toolkits_columns(tmp_path):
    # before: OTB vectors were read as IV SV OCC DEF MB FM IPR OPR OV BC LR; the toolkit's perfPlot.m reads its
    # anno/att columns as IV OPR SV OCC DEF MB FM IPR OV BC LR, which gives the official lists (DragonBaby: SV OCC MB
    # FM IPR OPR OV, as ../shared/data's meta.json says; the old order gained DEF and lost MB)
    root = tmp_path / "OTB"
    _otb_sequence(root, "DragonBaby", np.array([[10, 10, 12, 14]] * 3, np.float64))
    (root / "anno" / "att").mkdir(parents=True)
    (root / "anno" / "att" / "DragonBaby.txt").write_text("0,1,1,1,0,1,1,1,1,0,0\n")
    seqs, fails = load_dataset(root, "otb")
    assert not fails and set(seqs[0].attributes) == {"SV", "OCC", "MB", "FM", "IPR", "OPR", "OV"}


def test_a_two_target_videos_att_files_as_the_toolkit_names_them(tmp_path):
    # before: anno/att/Jogging-1.txt (the toolkit's name) was never read for the target Jogging.1
    root = tmp_path / "OTB"
    _jogging(root)
    (root / "anno" / "att").mkdir(parents=True)
    (root / "anno" / "att" / "Jogging-1.txt").write_text("0,0,0,1,0,0,0,0,0,0,0\n")
    (root / "anno" / "att" / "Jogging-2.txt").write_text("0,0,0,1,1,0,0,0,0,0,0\n")
    by = {s.name: s.attributes for s in load_dataset(root, "otb")[0]}
    assert by == {"Jogging.1": ("OCC",), "Jogging.2": ("OCC", "DEF")}


@pytest.mark.parametrize("text", ["SV=1, FM=0", '["OCC", "IV"]', "{SV, FM}", "SV，FM FS"])
def test_other_syntaxes_are_not_read_as_codes(tmp_path, text):
    # before: 'SV=1' and 'FM=0' became attributes (a sequence without fast motion got an FM-like row), '["OCC"' and
    # 'IV"]' too; a full-width comma separated nothing
    from jaxstaple.datasets._io import read_attribute_file
    f = tmp_path / "a.txt"
    f.write_text(text)
    with pytest.raises(Exception, match="not a plain code|several codes, or one attribute"):
        read_attribute_file(f, None)
    f.write_text("SV，FM、OCC")                  # full-width and ideographic commas separate
    assert read_attribute_file(f, None) == ("SV", "FM", "OCC")


def test_numbers_and_joined_codes_in_json_lists_are_refused(tmp_path):
    # before: meta.json "1,0,1,..." gave codes '1' and '0'; ["SV, FM"] in a meta.json list was one code while
    # attributes.json refused it; ["SV FM"] in a list was one code
    gt = [[5, 5, 10, 10]] * 3
    root = write_gt_tree(tmp_path / "data", {"x": gt})
    for meta, says in (('"official_attributes": "1,0,1,0"', "is a number, not a code"),
                       ('"official_attributes": ["SV, FM"]', "holds a separator"),
                       ('"derived": {"derived_tags": ["SV FM"]}', "several codes, or one attribute")):
        (root / "x" / "meta.json").write_text('{"dataset": "UAV123", ' + meta + "}")
        seqs, fails = load_dataset(root)
        assert seqs == [] and says in fails[0].message, (meta, fails)
    (root / "x" / "meta.json").write_text('{"dataset": "UAV123"}')
    (root / "attributes.json").write_text('{"x": ["1", "0"]}')
    seqs, fails = load_dataset(root)
    assert seqs == [] and "is a number, not a code" in fails[0].message


@pytest.mark.parametrize("flag", ["0_1", "\u0661"])
def test_flags_are_ascii_numbers(tmp_path, flag):
    # before: float() read '0_1' and Arabic-Indic '١' as 1
    from jaxstaple.datasets._io import read_attribute_file
    f = tmp_path / "a.txt"
    f.write_text(f"1,0,{flag},0,0,0,0,0,0,0,0")
    with pytest.raises(Exception, match="numbers and words mixed"):
        read_attribute_file(f, ("IV", "OPR", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OV", "BC", "LR"))


def test_comments_in_attribute_files(tmp_path):
    # before: 'SV # scale changes' was the code 'SV # scale changes'; a '#' header above a vector was refused
    from jaxstaple.datasets._io import read_attribute_file
    f = tmp_path / "a.txt"
    f.write_text("SV # scale changes\nFM\n")
    assert read_attribute_file(f, None) == ("SV", "FM")
    f.write_text("# IV OPR SV OCC DEF MB FM IPR OV BC LR\n1,0,1,0,0,0,0,0,0,0,0\n")
    assert read_attribute_file(f, ("IV", "OPR", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OV", "BC", "LR")) == ("IV", "SV")


def test_vot_tags_pass_the_check_every_code_passes(tmp_path):
    # a review after the thirteenth round: VOT tag names were the one source of codes not checked as codes
    vot = _vot_sequence(tmp_path / "vot" / "seq")
    (vot / "SV=1.tag").write_text("0\n1\n0\n")
    seqs, fails = load_dataset(tmp_path / "vot", "vot")
    assert seqs == [] and "'SV=1' is not a plain code" in fails[0].message
