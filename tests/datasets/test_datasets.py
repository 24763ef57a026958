"""Dataset loaders: fixture trees of every native layout built in tmp_path, plus the real-data tier."""
from __future__ import annotations

import json
import pathlib
import warnings

import cv2
import numpy as np
import pytest

from jaxstaple.datasets import (
    Failure,
    Sequence,
    detect_format,
    format_names,
    from_dataset_convention,
    load_dataset,
    to_dataset_convention,
)

# ----------------------------------------------------------------------------- fixture helpers


def write_frames(folder: pathlib.Path, names) -> list[pathlib.Path]:
    """Tiny distinct images (4x6 px, grey level = index) written with cv2.imwrite."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, name in enumerate(names):
        img = np.full((4, 6, 3), (i * 7) % 256, dtype=np.uint8)
        path = folder / name
        assert cv2.imwrite(str(path), img)
        paths.append(path)
    return paths


def numbered(first: int, last: int, digits: int, prefix: str = "", ext: str = ".jpg") -> list[str]:
    return [f"{prefix}{i:0{digits}d}{ext}" for i in range(first, last + 1)]


def write_boxes(path: pathlib.Path, rows, sep: str = ",") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(sep.join(str(v) for v in row) + "\n" for row in rows))


def boxes(n: int, x0: float = 10.0) -> list[list[float]]:
    """n distinct boxes: x grows by 1 per frame so a pairing error shows."""
    return [[x0 + i, 20.0 + 2 * i, 5.0 + i % 3, 7.0] for i in range(n)]


def load_one(root, fmt, name, **kw) -> Sequence:
    seqs, fails = load_dataset(root, fmt, names=[name], **kw)
    assert not fails, fails
    assert len(seqs) == 1
    return seqs[0]


def frame_names(seq: Sequence) -> list[str]:
    return [pathlib.Path(p).name for p in seq.frame_paths]


# ----------------------------------------------------------------------------- conventions


def test_convention_round_trip():
    box = np.array([[0.0, 0.0, 5.0, 6.0], [np.nan] * 4, [10.5, 3.25, 1.0, 2.0]])
    native = to_dataset_convention(box, True)
    np.testing.assert_array_equal(native[0], [1.0, 1.0, 5.0, 6.0])
    assert np.isnan(native[1]).all()
    np.testing.assert_array_equal(from_dataset_convention(native, True), box)
    np.testing.assert_array_equal(to_dataset_convention(box, False), box)


def test_registry_lists_all_formats():
    assert set(format_names()) == {"folder", "uav123", "uav123_10fps", "uav20l", "uavdt", "dtb70", "otb", "vot",
                                   "got10k", "lasot", "lasot_test", "lasot_ext", "trackingnet", "visdrone",
                                   "uavtrack112", "uavdark135"}


def test_sequence_is_frozen_and_read_only():
    seq = Sequence("s", ("a.jpg", "b.jpg"), np.zeros((2, 4)), ("SV",), True, "OTB100")
    with pytest.raises(Exception):
        seq.name = "t"
    with pytest.raises(ValueError):
        seq.gt_xywh[0, 0] = 1.0
    with pytest.raises(ValueError, match="2 frames but 3 boxes"):
        Sequence("s", ("a.jpg", "b.jpg"), np.zeros((3, 4)))


# ----------------------------------------------------------------------------- folder


def make_folder_seq(root, name, frames, rows, meta=None):
    write_frames(root / name / "img", frames)
    write_boxes(root / name / "groundtruth.txt", rows)
    if meta is not None:
        (root / name / "meta.json").write_text(json.dumps(meta))


def test_folder_layout_meta_decides_convention(tmp_path):
    rows = boxes(4)
    rows[2] = ["NaN"] * 4
    make_folder_seq(tmp_path, "uavseq", numbered(303, 306, 6), rows,
                    {"dataset": "UAV123_10fps", "official_attributes": None,
                     "derived": {"derived_tags": ["FM", "FOC/OV(NaN rows)"]}})
    make_folder_seq(tmp_path, "votseq", numbered(1, 3, 8), boxes(3),
                    {"dataset": "VOT (bag; GT re-annotation)", "official_attributes": None})
    make_folder_seq(tmp_path, "otbseq", numbered(1, 3, 4), boxes(3),
                    {"dataset": "OTB100", "official_attributes": "SV, DEF, FM  (official OTB100 list)",
                     "derived": {"derived_tags": ["LR"]}})
    make_folder_seq(tmp_path, "nometa", numbered(1, 3, 4), boxes(3))
    assert detect_format(tmp_path) == "folder"
    seqs, fails = load_dataset(tmp_path)
    assert fails == []
    by = {s.name: s for s in seqs}
    assert sorted(by) == ["nometa", "otbseq", "uavseq", "votseq"]

    uav = by["uavseq"]
    assert uav.one_based and uav.dataset == "UAV123_10fps"
    assert frame_names(uav) == numbered(303, 306, 6)  # paired by sorted order, offset names kept
    np.testing.assert_array_equal(uav.gt_xywh[0], [9.0, 19.0, 5.0, 7.0])  # 1-based -> 0-based
    assert np.isnan(uav.gt_xywh[2]).all() and not np.isnan(uav.gt_xywh[3]).any()  # NaN row kept in place
    assert uav.attributes == ("FM", "FOC/OV")

    vot = by["votseq"]
    assert not vot.one_based and vot.dataset == "VOT"
    np.testing.assert_array_equal(vot.gt_xywh[0], [10.0, 20.0, 5.0, 7.0])  # taken as is

    otb = by["otbseq"]
    assert otb.one_based and otb.attributes == ("SV", "DEF", "FM")  # official list wins over derived

    nometa = by["nometa"]
    assert not nometa.one_based and nometa.dataset == "unknown"
    np.testing.assert_array_equal(nometa.gt_xywh[0], [10.0, 20.0, 5.0, 7.0])
    forced = load_one(tmp_path, "folder", "nometa", one_based=True)
    assert forced.one_based
    np.testing.assert_array_equal(forced.gt_xywh[0], [9.0, 19.0, 5.0, 7.0])


def test_failures_name_the_file_and_others_still_load(tmp_path):
    make_folder_seq(tmp_path, "good", numbered(1, 3, 4), boxes(3))
    make_folder_seq(tmp_path, "short", numbered(1, 2, 4), boxes(3))  # fewer frames than boxes
    make_folder_seq(tmp_path, "garbled", numbered(1, 3, 4), boxes(3))
    (tmp_path / "garbled" / "groundtruth.txt").write_text("1,2,3,4\n1,2,three,4\n1,2,3,4\n")
    write_frames(tmp_path / "nogt" / "img", numbered(1, 3, 4))  # no ground truth at all
    seqs, fails = load_dataset(tmp_path, "folder", names=["good", "short", "garbled", "nogt", "absent"])
    assert [s.name for s in seqs] == ["good"]
    msg = {f.name: f.message for f in fails}
    assert set(msg) == {"short", "garbled", "nogt", "absent"}
    assert "fewer frames than boxes" in msg["short"] and "short/groundtruth.txt" in msg["short"]
    assert "line 2" in msg["garbled"] and "garbled/groundtruth.txt" in msg["garbled"]
    assert "nogt" in msg["nogt"] and "groundtruth.txt" in msg["nogt"]
    assert "not found" in msg["absent"]
    assert all(isinstance(f, Failure) for f in fails)


def test_unknown_format_and_missing_root(tmp_path):
    seqs, fails = load_dataset(tmp_path, "nosuchformat")
    assert seqs == [] and len(fails) == 1 and "unknown dataset format 'nosuchformat'" in fails[0].message
    seqs, fails = load_dataset(tmp_path / "missing")
    assert seqs == [] and "is not a folder" in fails[0].message
    (tmp_path / "empty").mkdir()
    seqs, fails = load_dataset(tmp_path / "empty")
    assert seqs == [] and "cannot detect" in fails[0].message


# ----------------------------------------------------------------------------- UAV123 family


def make_uav(root, version="UAV123", frames_version=None):
    """car1 (10 frames) with car1_1..3 sharing one frame at each cut; boat (6 frames) with a NaN row;
    bird1 (12 frames) whose sub-sequences leave a gap (cannot be inferred)."""
    frames_version = frames_version or version
    data = root / "data_seq" / frames_version
    anno = root / "anno" / version
    write_frames(data / "car1", numbered(1, 10, 6))
    write_boxes(anno / "car1_1.txt", boxes(4, 100))  # frames 1..4
    write_boxes(anno / "car1_2.txt", boxes(4, 200))  # frames 4..7
    write_boxes(anno / "car1_3.txt", boxes(4, 300))  # frames 7..10
    write_frames(data / "boat", numbered(1, 6, 6))
    rows = boxes(6)
    rows[3] = ["NaN"] * 4
    write_boxes(anno / "boat.txt", rows)
    write_frames(data / "bird1", numbered(1, 12, 6))
    write_boxes(anno / "bird1_1.txt", boxes(3))  # frames 1..3
    write_boxes(anno / "bird1_2.txt", boxes(4))  # really frames 6..9: a gap before it
    return data, anno


def test_uav123_overlapping_subsequences_are_inferred(tmp_path):
    make_uav(tmp_path)
    assert detect_format(tmp_path) == "uav123"
    seqs, fails = load_dataset(tmp_path)
    by = {s.name: s for s in seqs}
    assert frame_names(by["car1_1"]) == numbered(1, 4, 6)
    assert frame_names(by["car1_2"]) == numbered(4, 7, 6)
    assert frame_names(by["car1_3"]) == numbered(7, 10, 6)
    assert by["car1_2"].one_based and by["car1_2"].dataset == "UAV123"
    np.testing.assert_array_equal(by["car1_2"].gt_xywh[0], [199.0, 19.0, 5.0, 7.0])
    boat = by["boat"]
    assert boat.num_frames == 6 and np.isnan(boat.gt_xywh[3]).all() and not np.isnan(boat.gt_xywh[4]).any()
    # bird1_1 starts at frame 1 by rule; bird1_2 cannot be placed without a table
    assert frame_names(by["bird1_1"]) == numbered(1, 3, 6)
    (fail,) = fails
    assert fail.name == "bird1_2" and "start_frame/end_frame" in fail.message and "bird1" in fail.message


def test_uav123_back_to_back_subsequences(tmp_path):
    anno = tmp_path / "anno" / "UAV123"
    write_frames(tmp_path / "data_seq" / "UAV123" / "person2", numbered(1, 7, 6))
    write_boxes(anno / "person2_1.txt", boxes(3))
    write_boxes(anno / "person2_2.txt", boxes(4))
    seq = load_one(tmp_path, "uav123", "person2_2")
    assert frame_names(seq) == numbered(4, 7, 6)


@pytest.mark.parametrize("table", ["json", "nested_json", "matlab", "csv"])
def test_uav123_range_table_places_gapped_subsequence(tmp_path, table):
    make_uav(tmp_path)
    if table == "json":
        path = tmp_path / "ranges.json"
        path.write_text(json.dumps({"bird1_2": {"folder_name": "bird1", "start_frame": 6, "end_frame": 9}}))
    elif table == "nested_json":
        path = tmp_path / "ranges.json"
        path.write_text(json.dumps({
            "UAV20L": {"bird1_2": {"folder_name": "bird1", "start_frame": 1, "end_frame": 4}},
            "UAV123": {"bird1_2": {"folder_name": "bird1", "start_frame": 6, "end_frame": 9}}}))
    elif table == "matlab":
        path = tmp_path / "configSeqs_test.m"
        path.write_text(
            "function seqs=configSeqs\nseqUAV123 = {struct('name','bird1_2','path','D:\\data_seq\\UAV123\\bird1\\',"
            "'startFrame',6,'endFrame',9,'nz',6,'ext','jpg','init_rect',[0,0,0,0]),...\n};\n")
    else:
        path = tmp_path / "ranges.csv"
        path.write_text("name,folder,start_frame,end_frame\n# comment\nbird1_2,bird1,6,9\n")
    seq = load_one(tmp_path, "uav123", "bird1_2", ranges=path)
    assert frame_names(seq) == numbered(6, 9, 6)


def test_uav123_table_found_next_to_data_and_length_checked(tmp_path):
    make_uav(tmp_path)
    # configSeqs*.m in the root is picked up without being named (as shipped with UAV123_10fps)
    (tmp_path / "configSeqs.m").write_text(
        "seqUAV123 = {struct('name','bird1_2','path','x\\bird1\\','startFrame',6,'endFrame',10,'nz',6)};\n")
    seqs, fails = load_dataset(tmp_path, "uav123", names=["bird1_2"])
    assert seqs == [] and "6..10 give 5 images" in fails[0].message and "bird1_2.txt" in fails[0].message
    # a table of another benchmark beside the data is not applied to this one
    (tmp_path / "configSeqs.m").unlink()
    (tmp_path / "configSeqs_UAV20L.m").write_text(
        "seqUAV20L = {struct('name','bird1_2','path','x\\bird1\\','startFrame',6,'endFrame',9,'nz',6)};\n")
    seqs, fails = load_dataset(tmp_path, "uav123", names=["bird1_2"])
    assert seqs == [] and "cannot infer" in fails[0].message
    (tmp_path / "configSeqs_UAV123.m").write_text(
        "seqUAV123 = {struct('name','bird1_2','path','x\\bird1\\','startFrame',6,'endFrame',9,'nz',6)};\n")
    assert frame_names(load_one(tmp_path, "uav123", "bird1_2")) == numbered(6, 9, 6)


def test_uav123_10fps_and_uav20l(tmp_path):
    ten = tmp_path / "ten"
    make_uav(ten, "UAV123_10fps")
    assert detect_format(ten) == "uav123_10fps"
    seq = load_one(ten, "auto", "car1_3")
    assert seq.dataset == "UAV123_10fps" and frame_names(seq) == numbered(7, 10, 6)

    long = tmp_path / "long"
    write_frames(long / "data_seq" / "UAV123" / "car1", numbered(1, 10, 6))  # UAV20L reuses UAV123 frames
    write_boxes(long / "anno" / "UAV20L" / "car1.txt", boxes(10))
    assert detect_format(long) == "uav20l"
    seq = load_one(long, "auto", "car1")
    assert seq.dataset == "UAV20L" and seq.num_frames == 10 and frame_names(seq)[0] == "000001.jpg"

    flat = tmp_path / "UAV123_10fps"  # a flat copy (data_seq/<video>, anno/<seq>.txt), as in tracker repos
    write_frames(flat / "data_seq" / "building5", numbered(1, 3, 6))
    write_boxes(flat / "anno" / "building5.txt", boxes(3))
    assert detect_format(flat) == "uav123_10fps"
    assert load_one(flat, "auto", "building5").num_frames == 3


def test_a_flat_uav_copy_read_as_uav123_by_default_says_so(tmp_path):
    """A flat data_seq/ + anno/ copy whose folder name names no version is read as UAV123, the one
    guess auto-detection makes: load_dataset warns, naming the formats to pass instead."""
    flat = tmp_path / "uavdata"
    write_frames(flat / "data_seq" / "bike1", numbered(1, 3, 6))
    write_boxes(flat / "anno" / "bike1.txt", boxes(3))
    with pytest.warns(UserWarning, match=r"read as UAV123 .*--format uav123_10fps"):
        seqs, failures = load_dataset(flat)
    assert [s.name for s in seqs] == ["bike1"] and not failures and seqs[0].dataset == "UAV123"
    named = tmp_path / "UAV123_copy"                      # the name says which: no warning
    write_frames(named / "data_seq" / "bike1", numbered(1, 3, 6))
    write_boxes(named / "anno" / "bike1.txt", boxes(3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert [s.name for s in load_dataset(named)[0]] == ["bike1"]
        assert [s.name for s in load_dataset(flat, "uav123")[0]] == ["bike1"]   # a named format: no guess


def test_uav123_attributes(tmp_path):
    _, anno = make_uav(tmp_path)
    (anno / "att").mkdir()
    (anno / "att" / "boat.txt").write_text("1,0,0,1,0,0,0,0,0,0,0,1\n")
    (anno / "att" / "car1_1.txt").write_text("FM, CM\n")
    by = {s.name: s for s in load_dataset(tmp_path, "uav123")[0]}
    assert by["boat"].attributes == ("SV", "FM", "SOB")
    assert by["car1_1"].attributes == ("FM", "CM")


# ----------------------------------------------------------------------------- UAVDT


def test_uavdt_layout(tmp_path):
    write_frames(tmp_path / "UAV-benchmark-S" / "S0101", numbered(1, 5, 6, prefix="img"))
    write_frames(tmp_path / "UAV-benchmark-S" / "S0102", numbered(1, 2, 6, prefix="img"))
    write_boxes(tmp_path / "anno" / "S0101_gt.txt", boxes(5))
    write_boxes(tmp_path / "anno" / "S0102_gt.txt", boxes(3))  # one box too many
    (tmp_path / "anno" / "att").mkdir()
    (tmp_path / "anno" / "att" / "S0101_att.txt").write_text("1 0 0 1 0 0 1 0\n")
    assert detect_format(tmp_path) == "uavdt"
    seqs, fails = load_dataset(tmp_path)
    (seq,) = seqs
    assert seq.name == "S0101" and seq.dataset == "UAVDT" and seq.one_based
    assert frame_names(seq) == numbered(1, 5, 6, prefix="img")
    np.testing.assert_array_equal(seq.gt_xywh[1], [10.0, 21.0, 6.0, 7.0])
    assert seq.attributes == ("BC", "SO", "SV")
    assert fails[0].name == "S0102" and "fewer frames than boxes" in fails[0].message


# ----------------------------------------------------------------------------- DTB70 and OTB


def test_dtb70_layout(tmp_path):
    for name in ("Gull2", "Animal1", "BMX2"):
        write_frames(tmp_path / name / "img", numbered(1, 4, 5))
        write_boxes(tmp_path / name / "groundtruth_rect.txt", boxes(4))
    (tmp_path / "anno" / "att").mkdir(parents=True)
    (tmp_path / "anno" / "att" / "Gull2.txt").write_text("0,1,0,1,0,1,0,0,0,1,0\n")
    assert detect_format(tmp_path) == "dtb70"
    by = {s.name: s for s in load_dataset(tmp_path)[0]}
    assert sorted(by) == ["Animal1", "BMX2", "Gull2"]
    gull = by["Gull2"]
    assert gull.dataset == "DTB70" and gull.one_based
    np.testing.assert_array_equal(gull.gt_xywh[0], [9.0, 19.0, 5.0, 7.0])
    assert gull.attributes == ("ARV", "DEF", "IPR", "SOA")  # the order the shared Gull2 meta.json confirms


def make_otb(root):
    # separators: tabs, spaces, commas and a mix
    write_frames(root / "Couple" / "img", numbered(1, 3, 4))
    (root / "Couple" / "groundtruth_rect.txt").write_text("51\t47\t25\t62\n47 42 24 62\n34,36\t24, 65\n\n")
    # David: ground truth starts at frame 300 of the folder
    write_frames(root / "David" / "img", numbered(1, 3, 4) + numbered(300, 304, 4))
    write_boxes(root / "David" / "groundtruth_rect.txt", boxes(4))
    # Football1: ground truth shorter than the folder -> first T frames
    write_frames(root / "Football1" / "img", numbered(1, 6, 4))
    write_boxes(root / "Football1" / "groundtruth_rect.txt", boxes(3))
    # two targets
    write_frames(root / "Jogging" / "img", numbered(1, 3, 4))
    write_boxes(root / "Jogging" / "groundtruth_rect.1.txt", boxes(3, 10))
    write_boxes(root / "Jogging" / "groundtruth_rect.2.txt", boxes(3, 50))
    # Human4: an empty .1 file next to the real .2 (as shipped); got-10k calls it Human4
    write_frames(root / "Human4" / "img", numbered(1, 3, 4))
    (root / "Human4" / "groundtruth_rect.1.txt").write_text("")
    write_boxes(root / "Human4" / "groundtruth_rect.2.txt", boxes(3, 70))
    # a video with an unusual start, placed by a table override
    write_frames(root / "Odd" / "img", numbered(1, 8, 4))
    write_boxes(root / "Odd" / "groundtruth_rect.txt", boxes(3))
    (root / "anno" / "att").mkdir(parents=True)
    # Couple's vector in the OTB toolkit's columns (IV OPR SV OCC DEF MB FM IPR OV BC LR, perfPlot.m's attName)
    (root / "anno" / "att" / "Couple.txt").write_text("0 1 1 0 1 0 1 0 0 1 0\n")


def test_otb_layout(tmp_path):
    make_otb(tmp_path)
    assert detect_format(tmp_path) == "otb"
    seqs, fails = load_dataset(tmp_path)
    assert fails == []
    by = {s.name: s for s in seqs}
    assert sorted(by) == ["Couple", "David", "Football1", "Human4", "Jogging.1", "Jogging.2", "Odd"]
    couple = by["Couple"]
    np.testing.assert_array_equal(couple.gt_xywh, [[50, 46, 25, 62], [46, 41, 24, 62], [33, 35, 24, 65]])
    # the official list (jwlim/tracker_benchmark_doc: SV, DEF, FM, OPR, BC), in the toolkit's column order
    assert couple.attributes == ("OPR", "SV", "DEF", "FM", "BC") and couple.dataset == "OTB100"
    assert frame_names(by["David"]) == numbered(300, 303, 4)
    assert frame_names(by["Football1"]) == numbered(1, 3, 4)
    assert frame_names(by["Jogging.1"]) == frame_names(by["Jogging.2"]) == numbered(1, 3, 4)
    assert by["Jogging.1"].gt_xywh[0, 0] == 9.0 and by["Jogging.2"].gt_xywh[0, 0] == 49.0
    assert by["Human4"].gt_xywh[0, 0] == 69.0
    assert frame_names(by["Odd"]) == numbered(1, 3, 4)


def test_otb_start_frame_override(tmp_path):
    make_otb(tmp_path)
    table = tmp_path / "offsets.csv"
    table.write_text("Odd,5,7\nJogging-2,2,4\n")  # the OTB toolkit's 'Jogging-2' spelling is accepted
    write_frames(tmp_path / "Jogging" / "img", numbered(4, 4, 4))
    seqs, fails = load_dataset(tmp_path, "otb", names=["Odd", "Jogging.2"], ranges=table)
    assert fails == []
    by = {s.name: s for s in seqs}
    assert frame_names(by["Odd"]) == numbered(5, 7, 4)
    assert frame_names(by["Jogging.2"]) == numbered(2, 4, 4)
    # a sequence_ranges.csv in the root is used without being named
    (tmp_path / "sequence_ranges.csv").write_text("Odd 6 8\n")
    assert frame_names(load_one(tmp_path, "otb", "Odd")) == numbered(6, 8, 4)


def test_otb_known_start_with_trimmed_copy(tmp_path):
    # a copy holding only the annotated frames of David (renumbered from 1) pairs as it is
    write_frames(tmp_path / "David" / "img", numbered(1, 4, 4))
    write_boxes(tmp_path / "David" / "groundtruth_rect.txt", boxes(4))
    assert frame_names(load_one(tmp_path, "otb", "David")) == numbered(1, 4, 4)


# ----------------------------------------------------------------------------- VOT


def test_vot_polygons_tags_and_layouts(tmp_path):
    write_frames(tmp_path / "bag" / "color", numbered(1, 3, 8))  # VOT2017+ layout
    (tmp_path / "bag" / "groundtruth.txt").write_text(
        "334.02,128.36,438.19,188.78,396.39,260.83,292.23,200.41\n"
        "399.31,186.3,350.5,248.34,254,172.42,302.81,110.38\n"
        "10,20,30,40\n")
    (tmp_path / "bag" / "occlusion.tag").write_text("0\n1\n0\n")
    (tmp_path / "bag" / "camera_motion.tag").write_text("0\n0\n0\n")
    write_frames(tmp_path / "ball1", numbered(1, 2, 8))  # VOT2013-16 layout: frames in the folder
    (tmp_path / "ball1" / "groundtruth.txt").write_text("1,1,5,1,5,4,1,4\nNaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n")
    write_frames(tmp_path / "mask" / "color", numbered(1, 1, 8))
    (tmp_path / "mask" / "groundtruth.txt").write_text("m10,20,4,4,1,2\n")
    (tmp_path / "list.txt").write_text("bag\nball1\nmask\n")
    assert detect_format(tmp_path) == "vot"
    seqs, fails = load_dataset(tmp_path)
    by = {s.name: s for s in seqs}
    bag = by["bag"]
    assert not bag.one_based and bag.dataset == "VOT" and bag.attributes == ("occlusion",)
    # the min/max box of the polygon, no offset (README of ../shared/data: bag's first row)
    np.testing.assert_allclose(bag.gt_xywh[0], [292.23, 128.36, 145.96, 132.47], atol=1e-9)  # float text round trip
    np.testing.assert_array_equal(bag.gt_xywh[2], [10, 20, 30, 40])
    np.testing.assert_array_equal(by["ball1"].gt_xywh[0], [1, 1, 4, 3])
    assert np.isnan(by["ball1"].gt_xywh[1]).all()
    (fail,) = fails
    assert fail.name == "mask" and "mask annotations" in fail.message


def test_native_layout_failures(tmp_path):
    otb = tmp_path / "otb"
    make_otb(otb)
    write_frames(otb / "NoTruth" / "img", numbered(1, 2, 4))
    seqs, fails = load_dataset(otb, "otb")
    assert len(seqs) == 7 and [f.name for f in fails] == ["NoTruth"]
    assert "missing ground truth" in fails[0].message and "NoTruth/groundtruth_rect.txt" in fails[0].message

    uav = tmp_path / "uav"
    make_uav(uav)
    write_boxes(uav / "anno" / "UAV123" / "ghost.txt", boxes(2))  # annotation without a frame folder
    seqs, fails = load_dataset(uav, "uav123", names=["ghost", "boat"])
    assert [s.name for s in seqs] == ["boat"]
    assert "no frame folder 'ghost'" in fails[0].message and "ghost.txt" in fails[0].message

    vot = tmp_path / "vot"
    write_frames(vot / "a" / "color", numbered(1, 2, 8))
    (vot / "a" / "groundtruth.txt").write_text("1,2,3,4\n5,6,7,8\n")
    write_frames(vot / "b" / "color", numbered(1, 2, 8))
    seqs, fails = load_dataset(vot)
    assert [s.name for s in seqs] == ["a"] and fails[0].name == "b" and "b/groundtruth.txt" in fails[0].message


def test_auto_prefers_native_layouts(tmp_path):
    # a UAVDT tree whose anno/ would otherwise look like nothing in particular
    write_frames(tmp_path / "UAV-benchmark-S" / "S0201", numbered(1, 2, 6, prefix="img"))
    write_boxes(tmp_path / "anno" / "S0201_gt.txt", boxes(2))
    assert detect_format(tmp_path) == "uavdt"


# ----------------------------------------------------------------------------- real data


@pytest.mark.realdata
def test_real_sequences_load(data_root):
    seqs, fails = load_dataset(data_root / "sequences")
    assert fails == []
    by = {s.name: s for s in seqs}
    assert sorted(by, key=str.lower) == sorted(
        ["group2_2", "boat1", "wakeboard10", "building5", "car16_1", "Gull2", "DragonBaby", "Couple", "bag",
         "ball1"], key=str.lower)
    assert sum(s.num_frames for s in seqs) == 1838
    expected_frames = {"group2_2": 289, "boat1": 301, "wakeboard10": 157, "building5": 161, "car16_1": 139,
                       "Gull2": 237, "DragonBaby": 113, "Couple": 140, "bag": 196, "ball1": 105}
    assert {n: s.num_frames for n, s in by.items()} == expected_frames
    assert {n for n, s in by.items() if s.one_based} == set(expected_frames) - {"bag", "ball1"}
    assert int(np.isnan(by["group2_2"].gt_xywh).any(axis=1).sum()) == 5
    assert pathlib.Path(by["group2_2"].frame_paths[0]).name == "000303.jpg"
    np.testing.assert_array_equal(by["Couple"].gt_xywh[0], [50, 46, 25, 62])  # file row 51,47,25,62
    np.testing.assert_array_equal(by["ball1"].gt_xywh[0], [492, 417, 47, 46])
    assert by["Gull2"].attributes == ("ARV", "DEF", "IPR", "SOA")
    for s in seqs:
        assert all(pathlib.Path(p).is_file() for p in (s.frame_paths[0], s.frame_paths[-1]))
        assert not np.isnan(s.gt_xywh[0]).any()  # frame 0 always has a box
        img = cv2.imread(s.frame_paths[0])
        assert img is not None and img.ndim == 3


# ----------------------------------------------------------------------------- the library's view


def test_library_callers_get_the_same_refusals(tmp_path):
    """load_dataset (not only the CLI) refuses a frame-range table it cannot use and names a gap;
    first_frame_sizes (eval's and sweep's first look at the frames) refuses frames below 8x8."""
    import concurrent.futures

    from jaxstaple.io.frames import first_frame_sizes

    make_folder_seq(tmp_path, "gap", numbered(1, 2, 4) + numbered(4, 5, 4), boxes(4))
    seqs, fails = load_dataset(tmp_path, "folder", ranges=tmp_path / "nosuch.json")
    assert seqs == [] and fails[0].name == str(tmp_path) and "missing frame-range table" in fails[0].message
    seqs, fails = load_dataset(tmp_path, "folder")
    assert seqs == [] and "frame 0003.jpg is missing" in fails[0].message
    (tmp_path / "gap" / "img" / "0003.jpg").write_bytes((tmp_path / "gap" / "img" / "0001.jpg").read_bytes())
    seqs, fails = load_dataset(tmp_path, "folder")
    assert not fails
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        sizes, errors = first_frame_sizes(pool, seqs)
    assert sizes == {} and "0001.jpg is too small (4x6, HxW)" in errors["gap"]      # write_frames: 4x6 px
