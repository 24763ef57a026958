"""`jaxstaple export` (jaxstaple.scoring.export), `results.read_external_boxes` and the got10k Tracker
adapter: every target read back with the conventions of its toolkit, and with the toolkit itself
where it installs here (got10k for GOT-10k, vot-toolkit's trajectory reader for VOT)."""
from __future__ import annotations

import argparse
import ast
import os
import pathlib
import re
import zipfile

import cv2
import numpy as np
import pytest
from _fixtures import EVAL_BATCH_SIZE
from _fixtures import SMALL_64 as SMALL  # 16x16 cells: the programs compile in seconds

from jaxstaple import cli
from jaxstaple.datasets import load_dataset, withheld_ground_truth
from jaxstaple.io import outputs
from jaxstaple.io.errors import UserError
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.scoring import export, metrics, results

FRAME_HW = (96, 128)


# ----------------------------------------------------------------------------- trees


def write_jpgs(folder: pathlib.Path, frames, names) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for frame, name in zip(frames, names):
        cv2.imwrite(str(folder / name), np.ascontiguousarray(frame[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 95])


def csv_rows(boxes) -> str:
    return "".join(",".join(f"{v:.2f}" for v in row) + "\n" for row in boxes)


def make_got10k(root: pathlib.Path) -> pathlib.Path:
    """GOT-10k/val (2 sequences, one frame fully covered) and GOT-10k/test (2, first box only)."""
    # the targets' aspect buckets (1, -2, 0, -2), frame size and B are the eval tests' (GOOD, EVAL_BATCH_SIZE):
    # the run below reads their three programs back from the session's cache
    specs = {"val": [("GOT-10k_Val_000001", 8, (20, 16), 0), ("GOT-10k_Val_000002", 7, (14, 20), 1)],
             "test": [("GOT-10k_Test_000001", 6, (20, 20), 2), ("GOT-10k_Test_000002", 9, (16, 24), 3)]}
    for split, seqs in specs.items():
        for name, n, target_hw, seed in seqs:
            s = make_sequence(n, FRAME_HW, target_hw, seed=seed)
            folder = root / split / name
            write_jpgs(folder, s.frames, [f"{t + 1:08d}.jpg" for t in range(n)])
            gt = s.boxes_xywh.astype(np.float64)
            (folder / "groundtruth.txt").write_text(csv_rows(gt if split == "val" else gt[:1]))
            if split == "val":
                cover = ["8"] * n
                cover[3] = "0"                                # frame 3 fully covered: left out
                (folder / "cover.label").write_text("\n".join(cover) + "\n")
                (folder / "absence.label").write_text("\n".join("1" if c == "0" else "0" for c in cover) + "\n")
                (folder / "cut_by_image.label").write_text("0\n" * n)
                (folder / "meta_info.ini").write_text(
                    f"[METAINFO]\nobject_class: thing\nresolution: ({FRAME_HW[1]}, {FRAME_HW[0]})\n")
        (root / split / "list.txt").write_text("\n".join(n for n, *_ in seqs) + "\n")
    return root


@pytest.fixture(scope="module")
def got10k_eval(tmp_path_factory):
    """One `jaxstaple eval` over the GOT-10k tree (both splits): the results every GOT-10k test uses."""
    from jaxstaple.run.evaluation import evaluate
    from jaxstaple.run.options import RunOptions

    base = tmp_path_factory.mktemp("got10k")
    root = make_got10k(base / "GOT-10k")
    out = base / "out"
    # whole frames (crop="full", not the default crops: exports do not depend on them): the programs of the
    # other eval tests, not crop programs of its own
    summary = evaluate(root, ("staple",), out, RunOptions(config_overrides=SMALL, progress=False, report=False,
                                                          crop="full", batch_size=EVAL_BATCH_SIZE))
    assert summary.failed == [] and len(summary.trackers["staple"].done) == 4
    return root, out


def boxes_for(seq, rng, nan_at=None) -> np.ndarray:
    """Predictions near the ground truth (0-based), the initial box on frame 0, NaN on `nan_at`."""
    gt = np.nan_to_num(seq.gt_xywh, nan=5.0)
    pred = gt + rng.normal(0, 1.5, size=gt.shape)
    pred[:, 2:] = np.abs(pred[:, 2:]) + 1
    pred[0] = seq.gt_xywh[0]
    if nan_at is not None:
        pred[nan_at] = np.nan
    return pred


def tiny_frames(folder: pathlib.Path, names) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        cv2.imwrite(str(folder / name), np.full((8, 10, 3), 10 * i, np.uint8))


def box_rows(n, x0=3.0):
    return "".join(f"{x0 + i},{4 + i},5,6\n" for i in range(n))


def fake_run(root, fmt="auto", nan_at=2, times=True, tracker="trk"):
    """Result files for every sequence of ROOT (no tracking), one NaN row each; returns (seqs, out, boxes)."""
    seqs, fails = load_dataset(root, fmt)
    assert fails == [] and seqs
    out = root.parent / (root.name + "_out")
    rng = np.random.default_rng(0)
    written = {}
    for s in seqs:
        pred = boxes_for(s, rng, nan_at)
        results.write_result(out, tracker, s, pred, np.full(s.num_frames, 0.01) if times else None)
        written[s.name] = results.read_boxes(out, tracker, s)      # what was written, rounded to %.3f
    return {s.name: s for s in seqs}, out, written


def make_otb(root: pathlib.Path) -> pathlib.Path:
    tiny_frames(root / "Jogging" / "img", [f"{i:04d}.jpg" for i in range(1, 6)])
    (root / "Jogging" / "groundtruth_rect.1.txt").write_text(box_rows(5))
    (root / "Jogging" / "groundtruth_rect.2.txt").write_text(box_rows(5, 20.0))
    tiny_frames(root / "Human4" / "img", [f"{i:04d}.jpg" for i in range(1, 6)])
    (root / "Human4" / "groundtruth_rect.1.txt").write_text("")
    (root / "Human4" / "groundtruth_rect.2.txt").write_text(box_rows(5))
    tiny_frames(root / "Basketball" / "img", [f"{i:04d}.jpg" for i in range(1, 6)])
    (root / "Basketball" / "groundtruth_rect.txt").write_text(box_rows(5))
    return root


def make_uav(root: pathlib.Path) -> pathlib.Path:
    tiny_frames(root / "data_seq" / "UAV123" / "car1", [f"{i:06d}.jpg" for i in range(1, 8)])
    (root / "anno" / "UAV123").mkdir(parents=True)
    (root / "anno" / "UAV123" / "car1_1.txt").write_text(box_rows(4))
    (root / "anno" / "UAV123" / "car1_2.txt").write_text("9,4,5,6\nNaN,NaN,NaN,NaN\n11,6,5,6\n12,7,5,6\n")
    return root


# ----------------------------------------------------------------------------- GOT-10k (with eval and got10k)


@pytest.mark.e2e
def test_eval_runs_on_the_test_split_and_exports_the_server_zip(got10k_eval):
    root, out = got10k_eval
    seqs, _ = load_dataset(root / "test")
    assert all(withheld_ground_truth(s) for s in seqs)
    for s in seqs:
        assert results.is_done(out, "staple", s)            # one row per frame although gt has one
    summary = export.export_results(out, root / "test", "got10k", export.ExportOptions(zip=True))
    dest = pathlib.Path(summary.dest)
    assert dest == out / "export" / "got10k"
    tdir = dest / "GOT-10k" / "staple"
    for s in seqs:
        boxes = np.loadtxt(tdir / s.name / f"{s.name}_001.txt", delimiter=",")    # got10k's reader
        assert boxes.shape == (s.num_frames, 4)
        np.testing.assert_allclose(boxes, results.read_boxes(out, "staple", s), atol=5e-4)   # 0-based
        times = np.loadtxt(tdir / s.name / f"{s.name}_time.txt", delimiter=",")
        assert times.shape == (s.num_frames,) and np.all(times >= 0)
    (zpath,) = summary.zips
    assert pathlib.Path(zpath) == dest / "GOT-10k" / "staple.zip"
    with zipfile.ZipFile(zpath) as zf:
        names = sorted(zf.namelist())
        assert names == sorted(f"{s.name}/{s.name}{suffix}" for s in seqs for suffix in ("_001.txt", "_time.txt"))
        first = zf.read(f"{seqs[0].name}/{seqs[0].name}_001.txt").decode().splitlines()
        assert len(first) == seqs[0].num_frames and len(first[0].split(",")) == 4


def _clip(boxes, bound):
    """got10k's rect_iou(bound=(W, H)) clipping, so both sides score the same boxes."""
    b = boxes.copy()
    b[:, 0] = np.clip(b[:, 0], 0, bound[0])
    b[:, 1] = np.clip(b[:, 1], 0, bound[1])
    b[:, 2] = np.clip(b[:, 2], 0, bound[0] - b[:, 0])
    b[:, 3] = np.clip(b[:, 3], 0, bound[1] - b[:, 1])
    return b


def test_got10k_toolkit_scores_the_exported_val_results(got10k_eval, tmp_path):
    """got10k's ExperimentGOT10k.report reads `--to got10k` output and finds the AO / SR that
    jaxstaple's metrics give with got10k's protocol (frame 0 out, frames pooled)."""
    pytest.importorskip("got10k")
    from got10k.experiments import ExperimentGOT10k

    root, out = got10k_eval
    dest = tmp_path / "results"
    export.export_results(out, root / "val", "got10k", export.ExportOptions(dest=dest))
    exp = ExperimentGOT10k(str(root), subset="val", result_dir=str(dest), report_dir=str(tmp_path / "reports"))
    exp.result_dir = str(dest / "GOT-10k")
    perf = exp.report(["staple"])["staple"]
    seqs, _ = load_dataset(root / "val")
    scores = []
    for s in seqs:
        bound = ast.literal_eval((pathlib.Path(s.frame_paths[0]).parent / "meta_info.ini").read_text()
                                 .split("resolution: ")[1].splitlines()[0])
        pred = _clip(results.read_boxes(out, "staple", s), bound)
        gt = _clip(np.asarray(s.gt_xywh), bound)
        scores.append(metrics.evaluate_sequence(pred, gt, s.name, exclude_first_frame=True))
        assert perf["seq_wise"][s.name]["ao"] == pytest.approx(scores[-1].ao, abs=1e-6)
    overall = metrics.summarize(scores)
    assert perf["overall"]["ao"] == pytest.approx(overall.ao_pooled, abs=1e-6)
    assert perf["overall"]["sr"] == pytest.approx(overall.sr50_pooled, abs=1e-6)
    assert overall.ao > 0.5                                   # the synthetic target is easy to follow


def test_got10k_adapter_runs_in_got10k_experiment(got10k_eval, tmp_path):
    """The got10k Tracker adapter driven by got10k's own ExperimentGOT10k.run (PIL RGB frames), with
    GOT-10k's 0-based boxes: the boxes equal jaxstaple.track's on the same frames."""
    pytest.importorskip("got10k")
    from got10k.experiments import ExperimentGOT10k

    import jaxstaple as js
    from jaxstaple import configs
    from jaxstaple.integrations.got10k import Got10kTracker

    root, _ = got10k_eval
    tracker = Got10kTracker("staple", name="jaxstaple", one_based=False, config_overrides=SMALL)
    exp = ExperimentGOT10k(str(root), subset="val", result_dir=str(tmp_path / "r"), report_dir=str(tmp_path / "p"))
    exp.run(tracker)
    seqs, _ = load_dataset(root / "val")
    cfg = configs.by_name("staple", **SMALL)
    for s in seqs:
        got = np.loadtxt(tmp_path / "r" / "GOT-10k" / "jaxstaple" / s.name / f"{s.name}_001.txt", delimiter=",")
        frames = np.stack([cv2.imread(p)[..., ::-1] for p in s.frame_paths])
        want = js.track(cfg, frames, s.init_box_xywh)
        np.testing.assert_allclose(got, want, atol=2e-3)    # %.3f in got10k's file
        assert not (tmp_path / "r" / "GOT-10k" / "jaxstaple" / s.name / f"{s.name}_002.txt").exists()  # deterministic
    perf = exp.report(["jaxstaple"])["jaxstaple"]
    assert perf["overall"]["ao"] > 0.5


def test_got10k_adapter_one_based_boxes_and_images():
    from PIL import Image

    from jaxstaple.integrations.got10k import Got10kTracker

    s = make_sequence(4, FRAME_HW, (20, 16), seed=4)
    t = Got10kTracker("staple", config_overrides=SMALL, one_based=True)     # OTB-style 1-based boxes
    assert t.name == "staple" and t.is_deterministic and t.one_based
    assert not Got10kTracker("staple").one_based     # the default: GOT-10k's boxes as they are
    box1 = s.boxes_xywh[0].astype(np.float64) + [1, 1, 0, 0]
    t.init(Image.fromarray(s.frames[0]).convert("L"), box1)         # any PIL mode: converted to RGB
    a = t.update(Image.fromarray(s.frames[1]))
    z = Got10kTracker("staple", config_overrides=SMALL, one_based=False)
    # uint8 RGB arrays work too: the same grey first frame, as an array, with the 0-based box
    z.init(np.asarray(Image.fromarray(s.frames[0]).convert("L").convert("RGB")), s.boxes_xywh[0])
    b = z.update(s.frames[1])
    np.testing.assert_allclose(a, b + [1, 1, 0, 0], atol=1e-4)
    assert a.shape == (4,) and a.dtype == np.float64
    with pytest.raises(RuntimeError, match="before init"):
        Got10kTracker("staple").update(s.frames[0])


# ----------------------------------------------------------------------------- other targets


def test_pysot_names_separator_and_nan(tmp_path):
    by, out, written = fake_run(make_otb(tmp_path / "OTB"))
    summary = export.export_results(out, tmp_path / "OTB", "pysot")
    folder = pathlib.Path(summary.dest) / "OTB100" / "trk"
    assert sorted(p.name for p in folder.iterdir()) == ["Basketball.txt", "Human4-2.txt", "Jogging-1.txt",
                                                        "Jogging-2.txt"]
    for name, file in (("Jogging.1", "Jogging-1"), ("Human4", "Human4-2"), ("Basketball", "Basketball")):
        with open(folder / f"{file}.txt") as f:   # pysot-toolkit's reader: split(','), float()
            traj = np.array([list(map(float, x.strip().split(","))) for x in f.readlines()])
        want = by[name].to_dataset_convention(written[name])                   # 1-based, as OTB's gt
        np.testing.assert_allclose(traj, want, atol=5e-4)
        assert np.isnan(traj[2]).all()


@pytest.mark.parametrize("target", [t for t in export.TARGETS])
def test_every_file_lies_in_the_top_folders_and_a_dataset_there_is_refused(tmp_path, target):
    """`top_folders` (what the refusal of a dataset root inside DEST compares against) holds every file each target
    writes, and no other folder; a dataset moved into one of them is refused before anything is written, naming
    it, while the same dataset elsewhere under DEST (beside the export's folders) is exported."""
    by, out, _ = fake_run(make_otb(tmp_path / "OTB"))
    dest = tmp_path / "dest"
    export.export_results(out, tmp_path / "OTB", target, export.ExportOptions(dest=dest))
    tops = export.top_folders(target, ["trk"], by.values())
    written = {p.relative_to(dest).parts[0] for p in dest.rglob("*") if p.is_file() and p.name != outputs.MANIFEST}
    assert written == set(tops), (written, tops)
    inside = dest / tops[0] / "data"
    os.rename(tmp_path / "OTB", inside)
    before = sorted(dest.rglob("*"))
    with pytest.raises(UserError, match=rf"dataset root {re.escape(str(inside))} is inside .*{re.escape(tops[0])}, "
                                        r"a folder this export writes into"):
        export.export_results(out, inside, target, export.ExportOptions(dest=dest))
    assert sorted(dest.rglob("*")) == before
    beside = dest / "my_data"
    os.rename(inside, beside)
    export.export_results(out, beside, target, export.ExportOptions(dest=dest))


def test_pytracking_names_tabs_and_zero_rows(tmp_path):
    by, out, written = fake_run(make_otb(tmp_path / "OTB"))
    dest = tmp_path / "pyt"
    export.export_results(out, tmp_path / "OTB", "pytracking", export.ExportOptions(dest=dest, param="p1"))
    folder = dest / "trk" / "p1"
    names = sorted(p.name for p in folder.iterdir())
    assert "Jogging_1.txt" in names and "Human4_2.txt" in names and "Jogging_1_time.txt" in names
    got = np.loadtxt(folder / "Jogging_1.txt", delimiter="\t")       # pytracking's load_text
    want = by["Jogging.1"].to_dataset_convention(written["Jogging.1"])
    np.testing.assert_allclose(got[[0, 1, 3, 4]], want[[0, 1, 3, 4]], atol=5e-4)
    np.testing.assert_array_equal(got[2], [0, 0, 0, 0])   # pytracking refuses NaN; a 0-size box is its "no box"
    assert not np.isnan(got).any()
    np.testing.assert_allclose(np.loadtxt(folder / "Jogging_1_time.txt"), 0.01)
    # UAV123 sequences get pytracking's uav_ prefix
    _, uout, _ = fake_run(make_uav(tmp_path / "UAV123"))
    export.export_results(uout, tmp_path / "UAV123", "pytracking", export.ExportOptions(dest=tmp_path / "pyu"))
    assert sorted(p.name for p in (tmp_path / "pyu" / "trk" / "default").glob("*[0-9].txt")) == [
        "uav_car1_1.txt", "uav_car1_2.txt"]


def test_got10k_otb_layout(tmp_path):
    by, out, written = fake_run(make_otb(tmp_path / "OTB"))
    dest = tmp_path / "results"
    export.export_results(out, tmp_path / "OTB", "got10k", export.ExportOptions(dest=dest))
    folder = dest / "OTB2015" / "trk"                    # ExperimentOTB(version=2015).result_dir
    got = np.loadtxt(folder / "Jogging.1.txt", delimiter=",")     # got10k's own naming (Jogging.1)
    np.testing.assert_allclose(got, by["Jogging.1"].to_dataset_convention(written["Jogging.1"]), atol=5e-4)
    assert np.isnan(got[2]).all()
    np.testing.assert_allclose(np.loadtxt(folder / "times" / "Jogging.1_time.txt"), 0.01)
    export.export_results(out, tmp_path / "OTB", "got10k", export.ExportOptions(dest=dest, dataset_name="OTBtb100"))
    assert (dest / "OTBtb100" / "trk" / "Basketball.txt").is_file()


def test_uav123_mat_structs(tmp_path):
    import scipy.io

    by, out, written = fake_run(make_uav(tmp_path / "UAV123"))
    dest = tmp_path / "mat"
    export.export_results(out, tmp_path / "UAV123", "uav123-mat", export.ExportOptions(dest=dest))
    assert sorted(p.name for p in (dest / "results_OPE").iterdir()) == ["car1_1_trk.mat", "car1_2_trk.mat"]
    m = scipy.io.loadmat(dest / "results_OPE" / "car1_2_trk.mat")     # as MATLAB's load() sees it
    assert m["results"].shape == (1, 1) and m["results"].dtype == object     # results{1}: a 1x1 cell
    assert set(m["results"][0, 0].dtype.names) >= {"res", "type", "fps", "len", "annoBegin", "startFrame"}
    r = scipy.io.loadmat(dest / "results_OPE" / "car1_2_trk.mat", squeeze_me=True,
                         struct_as_record=False)["results"]
    assert r.type == "rect" and r.len == 4
    assert r.startFrame == 4                             # car1_2 starts at frame 4 of car1 (tiled ranges)
    assert r.annoBegin == 4                              # as the toolkit's own files: annoBegin = startFrame
    assert r.fps == pytest.approx(100.0)
    want = by["car1_2"].to_dataset_convention(written["car1_2"])      # 1-based, as the toolkit's anno
    assert r.res.shape == (4, 4)
    np.testing.assert_allclose(r.res, want, atol=5e-4)
    assert np.isnan(r.res[2]).all()


def test_vot_trajectories(tmp_path):
    root = tmp_path / "vot"
    for name in ("bag", "ball1"):
        tiny_frames(root / name / "color", [f"{i:08d}.jpg" for i in range(1, 6)])
        (root / name / "groundtruth.txt").write_text(box_rows(5))
    by, out, written = fake_run(root)
    dest = tmp_path / "votres"
    export.export_results(out, root, "vot", export.ExportOptions(dest=dest))
    folder = dest / "trk" / "unsupervised" / "bag"
    lines = (folder / "bag_001.txt").read_text().splitlines()
    assert lines[0] == "1" and lines[2] == "0" and len(lines) == 5
    np.testing.assert_allclose([float(v) for v in lines[1].split(",")], written["bag"][1], atol=5e-4)  # 0-based
    assert len((folder / "bag_time.txt").read_text().splitlines()) == 5
    try:    # vot-toolkit: its results storage reads <tracker>/<experiment>/<seq>/<seq>_001.txt + _time.value
        from vot.region import Special
        from vot.region.shapes import Rectangle
        from vot.tracker.results import Results, Trajectory
        from vot.workspace.storage import LocalStorage
    except Exception:   # vot-toolkit not installed here: the text checks above stand for it
        return
    traj = Trajectory.read(Results(LocalStorage(str(folder))), "bag_001")
    assert len(traj) == 5
    r0, r1, r2 = traj.region(0), traj.region(1), traj.region(2)
    assert isinstance(r0, Special) and r0.code == Trajectory.INITIALIZATION
    assert isinstance(r2, Special) and r2.code == Trajectory.UNKNOWN
    assert isinstance(r1, Rectangle)
    np.testing.assert_allclose([r1.x, r1.y, r1.width, r1.height], written["bag"][1], atol=5e-4)
    assert traj.properties(1)["time"] == pytest.approx(0.01)


def test_lasot_toolkit_layout(tmp_path):
    root = tmp_path / "LaSOT"
    for cls, n in (("airplane", 1), ("bear", 2)):
        seq = root / cls / f"{cls}-{n}"
        tiny_frames(seq / "img", [f"{i:08d}.jpg" for i in range(1, 6)])
        (seq / "groundtruth.txt").write_text(box_rows(5))
        (seq / "full_occlusion.txt").write_text("0,0,0,0,0\n")
        (seq / "out_of_view.txt").write_text("0,0,0,1,0\n")
    by, out, written = fake_run(root)
    dest = tmp_path / "tracking_results"
    export.export_results(out, root, "lasot", export.ExportOptions(dest=dest))
    got = np.loadtxt(dest / "trk_tracking_result" / "airplane-1.txt", delimiter=",")   # dlmread
    want = by["airplane-1"].to_dataset_convention(written["airplane-1"])
    np.testing.assert_allclose(got[[0, 1, 3, 4]], want[[0, 1, 3, 4]], atol=5e-4)
    np.testing.assert_array_equal(got[2], 0)


def test_trackingnet_server_zip(tmp_path):
    root = tmp_path / "TrackingNet"
    for name in ("abc_0", "-x_1"):
        tiny_frames(root / "TEST" / "frames" / name, [f"{i}.jpg" for i in range(6)])
        (root / "TEST" / "anno").mkdir(parents=True, exist_ok=True)
        (root / "TEST" / "anno" / f"{name}.txt").write_text(box_rows(1))
    by, out, written = fake_run(root)
    summary = export.export_results(out, root, "trackingnet", export.ExportOptions(zip=True))
    (zpath,) = summary.zips
    with zipfile.ZipFile(zpath) as zf:
        assert sorted(zf.namelist()) == ["-x_1.txt", "abc_0.txt"]        # flat, one file per sequence
        rows = [list(map(float, r.split(","))) for r in zf.read("abc_0.txt").decode().splitlines()]
    assert len(rows) == 6 and rows[2] == [0, 0, 0, 0]
    np.testing.assert_allclose(rows[1], written["abc_0"][1], atol=5e-4)        # 0-based


# ----------------------------------------------------------------------------- the subcommand


def test_add_export_parser_and_bad_input(tmp_path, capsys):
    by, out, _ = fake_run(make_otb(tmp_path / "OTB"), times=False)
    parser = argparse.ArgumentParser(prog="jaxstaple")
    sub = parser.add_subparsers(dest="command")
    cli.add_export_parser(sub)
    args = parser.parse_args(["export", str(out), "--to", "pysot", "--root", str(tmp_path / "OTB")])
    assert args.func is cli.cmd_export and args.func(args) == 0
    printed = capsys.readouterr()
    assert "trk: 4 sequences" in printed.out and "no times file" in printed.err
    with pytest.raises(SystemExit):
        parser.parse_args(["export", str(out), "--to", "nope", "--root", "x"])
    bad = [dict(out=tmp_path / "none", root=tmp_path / "OTB", target="pysot"),
           dict(out=out, root=tmp_path / "nowhere", target="pysot"),
           dict(out=out, root=tmp_path / "OTB", target="pysot", trackers="ghost"),
           dict(out=out, root=tmp_path / "OTB", target="pysot", trackers="../x"),
           dict(out=out, root=tmp_path / "OTB", target="pysot", zip=True),
           dict(out=out, root=tmp_path / "OTB", target="vot2"),
           dict(out=tmp_path / "OTB", root=tmp_path / "OTB", target="pysot")]
    for kw in bad:
        with pytest.raises(UserError) as info:
            export.export_results(kw.pop("out"), kw.pop("root"), kw.pop("target"), export.ExportOptions(**kw))
        assert "\n" not in str(info.value)
    # a results folder whose files are incomplete for this dataset: nothing to export
    other = tmp_path / "other"
    tiny_frames(other / "Solo" / "img", [f"{i:04d}.jpg" for i in range(1, 4)])
    (other / "Solo" / "groundtruth_rect.txt").write_text(box_rows(3))
    with pytest.raises(UserError, match="no complete results"):
        export.export_results(out, other, "pysot")


# ----------------------------------------------------------------------------- --include: published results


def test_read_external_boxes_naming_separators_and_convention(tmp_path):
    by, _, _ = fake_run(make_otb(tmp_path / "OTB"))
    ext = tmp_path / "ECO-HC"
    ext.mkdir()
    rows = np.array([[1, 2, 3, 4], [2, 3, 4, 5], [np.nan] * 4, [4, 5, 6, 7], [5, 6, 7, 8]], dtype=float)
    (ext / "jogging_1.txt").write_text("".join(f"{a}\t{b}\t{c}\t{d}\n" for a, b, c, d in rows))  # pytracking/pysot
    (ext / "Jogging-2.txt").write_text("".join(f"{a} {b}  {c},{d}\n" for a, b, c, d in rows))
    (ext / "human4_2.txt").write_text("".join(f"{a},{b},{c},{d}\n" for a, b, c, d in rows))
    got = results.read_external_boxes(ext, by["Jogging.1"])
    np.testing.assert_array_equal(got[0], [0, 1, 3, 4])          # published OTB results are 1-based
    assert np.isnan(got[2]).all()
    np.testing.assert_array_equal(results.read_external_boxes(ext, by["Jogging.2"])[3], [3, 4, 6, 7])
    np.testing.assert_array_equal(results.read_external_boxes(ext, by["Human4"])[4], [4, 5, 7, 8])
    np.testing.assert_array_equal(results.read_external_boxes(ext, by["Human4"], one_based=False)[4], [5, 6, 7, 8])
    with pytest.raises(FileNotFoundError, match="Basketball"):
        results.read_external_boxes(ext, by["Basketball"])
    (ext / "Basketball.txt").write_text("1,2,3,4\n1,2,3\n")
    with pytest.raises(ValueError, match=r"Basketball.txt: line 2 has 3 values"):
        results.read_external_boxes(ext, by["Basketball"])
    (ext / "Basketball.txt").write_text("1,2,3,4\n")
    with pytest.raises(ValueError, match=r"Basketball.txt: 1 line, expected 5"):
        results.read_external_boxes(ext, by["Basketball"])
    (ext / "Basketball.txt").write_text("1,2,3,4\n" * 4 + "1,x,3,4\n")
    with pytest.raises(ValueError, match=r"Basketball.txt: line 5: cannot parse"):
        results.read_external_boxes(ext, by["Basketball"])
    (ext / "JOGGING.1.txt").write_text("".join("1,2,3,4\n" for _ in range(5)))
    with pytest.raises(ValueError, match="several result files"):
        results.read_external_boxes(ext, by["Jogging.1"])


def test_read_external_boxes_uav_prefix_and_nested_layout(tmp_path):
    by, _, _ = fake_run(make_uav(tmp_path / "UAV123"))
    ext = tmp_path / "AutoTrack"
    ext.mkdir()
    (ext / "uav_car1_1.txt").write_text("".join(f"{i},2,3,4\n" for i in range(1, 5)))
    np.testing.assert_array_equal(results.read_external_boxes(ext, by["car1_1"])[:, 0], [0, 1, 2, 3])
    (ext / "car1_2").mkdir()
    (ext / "car1_2" / "car1_2_001.txt").write_text("".join(f"{i},2,3,4\n" for i in range(1, 5)))
    assert results.external_result_file(ext, "car1_2") == ext / "car1_2" / "car1_2_001.txt"


def test_got10k_adapter_fallback_track_contract(tmp_path):
    """Without the got10k package the adapter keeps got10k's documented `track` contract: PIL RGB
    frames, init on frame 0 with the given box, update after it, boxes[0] = the given box."""
    from PIL import Image

    from jaxstaple.integrations.got10k import _FallbackBase

    calls = []

    class Recorder(_FallbackBase):
        def init(self, image, box):
            calls.append(("init", image.mode, tuple(box)))

        def update(self, image):
            calls.append(("update", image.mode))
            return np.array([1.0, 2.0, 3.0, 4.0]) * len(calls)

    paths = []
    for i in range(3):
        p = tmp_path / f"{i}.png"
        Image.fromarray(np.full((6, 8), 40 * i, np.uint8)).save(p)      # grey files: converted to RGB
        paths.append(str(p))
    t = Recorder("rec", is_deterministic=True)
    boxes, times = t.track(paths, np.array([5.0, 6.0, 7.0, 8.0]))
    assert calls == [("init", "RGB", (5.0, 6.0, 7.0, 8.0)), ("update", "RGB"), ("update", "RGB")]
    np.testing.assert_array_equal(boxes, [[5, 6, 7, 8], [2, 4, 6, 8], [3, 6, 9, 12]])
    assert times.shape == (3,) and t.name == "rec" and t.is_deterministic
