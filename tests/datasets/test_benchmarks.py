"""Loaders of the large benchmarks (GOT-10k, LaSOT + extension, TrackingNet, VisDrone-SOT, UAVTrack112,
UAVDark135, UAV20L ranges) on small synthetic trees written here, and auto-detection's refusals."""
from __future__ import annotations

import pathlib

import cv2
import numpy as np
import pytest

from jaxstaple.datasets import AmbiguousFormat, detect_candidates, detect_format, load_dataset, withheld_ground_truth
from jaxstaple.datasets import lasot as lasot_mod
from jaxstaple.datasets.sequence import check_sequence_name


def write_frames(folder: pathlib.Path, names) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        assert cv2.imwrite(str(folder / name), np.full((4, 6, 3), (i * 9) % 256, np.uint8))


def write_rows(path: pathlib.Path, rows, sep=",") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(sep.join(str(v) for v in row) + "\n" for row in rows))


def boxes(n, x0=10.0):
    return [[x0 + i, 20.0 + i, 5.0, 7.0] for i in range(n)]


def names(first, last, digits, prefix="", ext=".jpg"):
    return [f"{prefix}{i:0{digits}d}{ext}" for i in range(first, last + 1)]


def load_all(root, fmt="auto", **kw):
    seqs, fails = load_dataset(root, fmt, **kw)
    return {s.name: s for s in seqs}, fails


def frame_names(seq):
    return [pathlib.Path(p).name for p in seq.frame_paths]


# ----------------------------------------------------------------------------- GOT-10k


def make_got10k_split(split: pathlib.Path, kind: str, n: int = 5) -> None:
    split.mkdir(parents=True, exist_ok=True)
    listed = []
    for k in (1, 2):
        name = f"GOT-10k_{kind}_{k:06d}"
        listed.append(name)
        seq = split / name
        write_frames(seq, names(1, n, 8))
        if kind == "Test":
            write_rows(seq / "groundtruth.txt", boxes(1, 30.0 + k))     # the test split: first box only
        else:
            write_rows(seq / "groundtruth.txt", boxes(n, 30.0 + k))
            (seq / "absence.label").write_text("0\n0\n1\n0\n0\n")      # frame 2 absent
            (seq / "cover.label").write_text("8\n8\n0\n3\n0\n")        # frame 4 fully covered
            (seq / "cut_by_image.label").write_text("0\n0\n0\n0\n0\n")
            (seq / "meta_info.ini").write_text("[METAINFO]\nresolution: (6, 4)\n")
    (split / "list.txt").write_text("\n".join(listed) + "\n")


def test_got10k_val_is_not_read_as_vot_and_absent_frames_are_nan(tmp_path):
    val = tmp_path / "val"
    make_got10k_split(val, "Val")
    assert detect_format(val) == "got10k"          # it also passes VOT's test; got10k supersedes vot
    assert "vot" not in detect_candidates(val)
    by, fails = load_all(val)
    assert fails == [] and list(by) == ["GOT-10k_Val_000001", "GOT-10k_Val_000002"]
    s = by["GOT-10k_Val_000001"]
    assert s.dataset == "GOT-10k" and not s.one_based and s.attributes == ()   # labels are not attributes
    assert frame_names(s) == names(1, 5, 8)
    np.testing.assert_array_equal(s.gt_xywh[0], [31.0, 20.0, 5.0, 7.0])       # 0-based: as written
    nan = np.isnan(s.gt_xywh).any(axis=1)
    assert nan.tolist() == [False, False, True, False, True]                 # absence 1 or cover 0
    assert not withheld_ground_truth(s)
    # the dataset root with its split folders lists every split
    make_got10k_split(tmp_path / "test", "Test")
    assert detect_format(tmp_path) == "got10k"
    by, fails = load_all(tmp_path)
    assert fails == [] and len(by) == 4


def test_got10k_test_split_first_box_only(tmp_path):
    make_got10k_split(tmp_path, "Test")
    by, fails = load_all(tmp_path)
    assert fails == []
    s = by["GOT-10k_Test_000002"]
    assert s.num_frames == 5 and not np.isnan(s.gt_xywh[0]).any() and np.isnan(s.gt_xywh[1:]).all()
    np.testing.assert_array_equal(s.init_box_xywh, [32.0, 20.0, 5.0, 7.0])
    assert withheld_ground_truth(s)


def test_got10k_names_without_labels_and_bad_files(tmp_path):
    # a test split copy without list.txt: the GOT-10k names alone tell it from VOT
    make_got10k_split(tmp_path, "Test")
    (tmp_path / "list.txt").unlink()
    assert detect_format(tmp_path) == "got10k"
    # a listed sequence without its folder, and a label file of the wrong length
    val = tmp_path.parent / (tmp_path.name + "_val")
    make_got10k_split(val, "Val")
    (val / "list.txt").write_text("GOT-10k_Val_000001\nGOT-10k_Val_000002\nGOT-10k_Val_000009\n")
    (val / "GOT-10k_Val_000002" / "absence.label").write_text("0\n0\n")
    by, fails = load_all(val)
    assert list(by) == ["GOT-10k_Val_000001"]
    msg = {f.name: f.message for f in fails}
    assert "absence.label: 2 per-frame values, expected 5" in msg["GOT-10k_Val_000002"]
    assert "missing sequence folder" in msg["GOT-10k_Val_000009"]


def test_plain_vot_tree_stays_vot(tmp_path):
    write_frames(tmp_path / "bag", names(1, 3, 8))
    write_rows(tmp_path / "bag" / "groundtruth.txt", boxes(3))
    assert detect_format(tmp_path) == "vot"


# ----------------------------------------------------------------------------- LaSOT


def make_lasot_seq(root: pathlib.Path, cls: str, n: int, frames: int = 6, flat: bool = False) -> pathlib.Path:
    seq = (root / f"{cls}-{n}") if flat else (root / cls / f"{cls}-{n}")
    write_frames(seq / "img", names(1, frames, 8))
    write_rows(seq / "groundtruth.txt", boxes(frames, 50.0 + n))
    (seq / "full_occlusion.txt").write_text(",".join("1" if i == 2 else "0" for i in range(frames)) + "\n")
    (seq / "out_of_view.txt").write_text(",".join("1" if i == 4 else "0" for i in range(frames)) + "\n")
    (seq / "nlp.txt").write_text("a thing\n")
    return seq


def test_lasot_layout_flags_and_convention(tmp_path):
    make_lasot_seq(tmp_path, "airplane", 1)
    make_lasot_seq(tmp_path, "airplane", 10)
    make_lasot_seq(tmp_path, "airplane", 2)
    make_lasot_seq(tmp_path, "bear", 2)
    assert detect_format(tmp_path) == "lasot"
    by, fails = load_all(tmp_path)
    assert fails == [] and list(by) == ["airplane-1", "airplane-2", "airplane-10", "bear-2"]
    s = by["airplane-1"]
    assert s.dataset == "LaSOT" and s.one_based
    np.testing.assert_array_equal(s.gt_xywh[0], [50.0, 19.0, 5.0, 7.0])      # 1-based: x, y minus 1
    assert np.isnan(s.gt_xywh).any(axis=1).tolist() == [False, False, True, False, True, False]
    # a flat copy also passes folder's test: lasot supersedes it
    flat = tmp_path.parent / (tmp_path.name + "_flat")
    make_lasot_seq(flat, "cat", 3, flat=True)
    assert detect_candidates(flat) == ["lasot"]
    assert list(load_all(flat)[0]) == ["cat-3"]


def test_lasot_test_split_list_and_split_file(tmp_path):
    assert len(lasot_mod.LASOT_TEST) == 280 and len(set(lasot_mod.LASOT_TEST)) == 280
    assert len(lasot_mod.LASOT_CLASSES) == 70
    assert all(sum(n.startswith(c + "-") and n[len(c) + 1:].isdigit() for n in lasot_mod.LASOT_TEST) == 4
               for c in lasot_mod.LASOT_CLASSES)
    assert {"airplane-1", "airplane-9", "airplane-13", "airplane-15", "volleyball-19"} <= set(lasot_mod.LASOT_TEST)
    for n in lasot_mod.LASOT_TEST:
        check_sequence_name(n, "LASOT_TEST")
    make_lasot_seq(tmp_path, "airplane", 1)     # in the test split
    make_lasot_seq(tmp_path, "airplane", 2)     # a training sequence
    by, fails = load_all(tmp_path, "lasot_test")
    assert list(by) == ["airplane-1"] and len(fails) == 279
    assert all("missing sequence folder" in f.message for f in fails)
    assert "lasot_test" not in detect_candidates(tmp_path)
    (tmp_path / "testing_set.txt").write_text("airplane-2\n")
    by, fails = load_all(tmp_path, "lasot_test")
    assert list(by) == ["airplane-2"] and fails == []


def test_lasot_extension_and_mixed_tree_is_refused(tmp_path):
    make_lasot_seq(tmp_path, "atv", 1)
    make_lasot_seq(tmp_path, "wingsuit", 10)
    assert detect_format(tmp_path) == "lasot_ext"
    by, fails = load_all(tmp_path)
    assert fails == [] and list(by) == ["atv-1", "wingsuit-10"] and by["atv-1"].dataset == "LaSOT_ext"
    make_lasot_seq(tmp_path, "airplane", 1)
    assert detect_candidates(tmp_path) == ["lasot", "lasot_ext"] and detect_format(tmp_path) is None
    seqs, fails = load_dataset(tmp_path)
    assert seqs == [] and len(fails) == 1 and fails[0].name == str(tmp_path)
    msg = fails[0].message
    assert "\n" not in msg and "lasot, lasot_ext" in msg and "--format lasot or --format lasot_ext" in msg
    assert str(AmbiguousFormat(tmp_path, ["lasot", "lasot_ext"])) == msg
    # naming the format loads only that part
    assert list(load_all(tmp_path, "lasot")[0]) == ["airplane-1"]


def test_lasot_flag_file_of_wrong_length(tmp_path):
    seq = make_lasot_seq(tmp_path, "bird", 2)
    (seq / "out_of_view.txt").write_text("0,0,0\n")
    by, fails = load_all(tmp_path)
    assert by == {} and "out_of_view.txt: 3 per-frame values, expected 6" in fails[0].message


# ----------------------------------------------------------------------------- TrackingNet


def make_trackingnet_chunk(chunk: pathlib.Path, seqs, test=False, n=5):
    for name in seqs:
        write_frames(chunk / "frames" / name, [f"{i}.jpg" for i in range(n + 7)][:n])
        write_rows(chunk / "anno" / f"{name}.txt", boxes(1 if test else n, 5.0))


def test_trackingnet_chunks_numeric_frames_and_test_split(tmp_path):
    make_trackingnet_chunk(tmp_path / "TRAIN_0", ["-3Xz5s0jZZY_0", "a1"], n=12)
    make_trackingnet_chunk(tmp_path / "TRAIN_11", ["b2"])
    make_trackingnet_chunk(tmp_path / "TEST", ["t1"], test=True)
    assert detect_format(tmp_path) == "trackingnet"
    by, fails = load_all(tmp_path)
    assert fails == [] and sorted(by) == sorted(["-3Xz5s0jZZY_0", "a1", "b2", "t1"])
    a1 = by["a1"]
    assert frame_names(a1) == [f"{i}.jpg" for i in range(12)]        # 0, 1, ..., 10, 11 (numeric order)
    assert not a1.one_based and a1.dataset == "TrackingNet"
    np.testing.assert_array_equal(a1.gt_xywh[11], [16.0, 31.0, 5.0, 7.0])
    t1 = by["t1"]
    assert withheld_ground_truth(t1) and t1.num_frames == 5
    # one chunk as ROOT
    assert list(load_all(tmp_path / "TEST")[0]) == ["t1"]
    # a name in two chunks is an error naming both
    make_trackingnet_chunk(tmp_path / "TRAIN_1", ["a1"])
    seqs, fails = load_dataset(tmp_path)
    assert seqs == [] and "TRAIN_0" in fails[0].message and "TRAIN_1" in fails[0].message


# ----------------------------------------------------------------------------- VisDrone-SOT


def test_visdrone_sot(tmp_path):
    name = "uav0000003_00000_s"
    write_frames(tmp_path / "sequences" / name, names(1, 4, 7, prefix="img"))
    rows = boxes(4)
    write_rows(tmp_path / "annotations" / f"{name}.txt", rows)
    # the test-challenge split (first box only) is its own ROOT, named as VisDrone ships it (
    # a one-row ground truth elsewhere is a file cut short, not a withheld split)
    challenge = tmp_path / "VisDrone2019-SOT-test-challenge"
    write_frames(challenge / "sequences" / "challenge1", names(1, 3, 7, prefix="img"))
    write_rows(challenge / "annotations" / "challenge1.txt", boxes(1))
    write_rows(tmp_path / "attributes" / f"{name}_attr.txt", [[0, 1, 0, 1]])
    assert detect_format(tmp_path) == "visdrone"
    by, fails = load_all(tmp_path)
    assert fails == []
    s = by[name]
    assert s.one_based and s.dataset == "VisDrone-SOT" and frame_names(s) == names(1, 4, 7, prefix="img")
    np.testing.assert_array_equal(s.gt_xywh[0], [9.0, 19.0, 5.0, 7.0])
    assert s.attributes == ()                  # a 0/1 vector without attribute_names.txt: no order assumed
    by_challenge, fails = load_all(challenge)
    assert fails == [] and withheld_ground_truth(by_challenge["challenge1"])
    (tmp_path / "attributes" / "attribute_names.txt").write_text("ARC\nBC\nCM\nFM\n")
    assert load_all(tmp_path)[0][name].attributes == ("BC", "FM")


# ----------------------------------------------------------------------------- UAVTrack112, UAVDark135, UAV20L


@pytest.mark.parametrize("folder, fmt, label", [("UAVTrack112", "uavtrack112", "UAVTrack112"),
                                                ("UAVDark135", "uavdark135", "UAVDark135"),
                                                ("UAV123", "uav123", "UAV123")])
def test_flat_vision4robotics_sets(tmp_path, folder, fmt, label):
    root = tmp_path / folder
    write_frames(root / "data_seq" / "air conditioning box1", names(1, 3, 5))
    write_rows(root / "anno" / "air conditioning box1.txt", boxes(3))
    write_rows(root / "anno" / "att" / "air conditioning box1.txt", [[1, 0, 1]])
    assert detect_candidates(root) == [fmt]
    by, fails = load_all(root)
    assert fails == [] if fmt != "uav123" else len(fails) == 1   # UAV123's 12-flag order rejects 3 flags
    if fmt != "uav123":
        s = by["air conditioning box1"]
        assert s.dataset == label and s.one_based and s.attributes == ()
        np.testing.assert_array_equal(s.gt_xywh[0], [9.0, 19.0, 5.0, 7.0])


def test_uav20l_ranges_from_uav123_configseqs(tmp_path):
    """UAV20L's sequences are whole UAV123 videos: the configSeqs table of the UAV123 toolkit (one
    file, seqUAV123 and seqUAV20L cell arrays) places person2_2 for UAV123 and person2 for UAV20L."""
    write_frames(tmp_path / "data_seq" / "UAV123" / "person2", names(1, 9, 6))
    write_rows(tmp_path / "anno" / "UAV123" / "person2_1.txt", boxes(4))
    write_rows(tmp_path / "anno" / "UAV123" / "person2_2.txt", boxes(4, 100.0))
    write_rows(tmp_path / "anno" / "UAV20L" / "person2.txt", boxes(9, 200.0))
    (tmp_path / "configSeqs.m").write_text(
        "seqUAV123 = {struct('name','person2_1','path','x\\person2\\','startFrame',1,'endFrame',4),...\n"
        "  struct('name','person2_2','path','x\\person2\\','startFrame',6,'endFrame',9)};\n"
        "seqUAV20L = {struct('name','person2','path','x\\person2\\','startFrame',1,'endFrame',9)};\n")
    # the official zip's anno/UAV123 + anno/UAV20L: uav123 supersedes uav20l (documented)
    assert detect_candidates(tmp_path) == ["uav123"]
    by, fails = load_all(tmp_path)
    assert fails == [] and frame_names(by["person2_2"]) == names(6, 9, 6)
    by, fails = load_all(tmp_path, "uav20l")
    assert fails == [] and list(by) == ["person2"] and frame_names(by["person2"]) == names(1, 9, 6)
    assert by["person2"].dataset == "UAV20L"
    # a UAV20L range that disagrees with the annotation is a Failure naming the file
    (tmp_path / "configSeqs.m").write_text(
        "seqUAV20L = {struct('name','person2','path','x\\person2\\','startFrame',2,'endFrame',9)};\n")
    seqs, fails = load_dataset(tmp_path, "uav20l")
    assert seqs == [] and "2..9 give 8 images" in fails[0].message and "person2.txt" in fails[0].message


# ----------------------------------------------------------------------------- the real-data tier


def test_new_formats_do_not_claim_the_shared_data(data_root):
    """../shared/data/sequences holds none of the new benchmarks: it must still load as `folder`."""
    assert detect_candidates(data_root / "sequences") == ["folder"]
