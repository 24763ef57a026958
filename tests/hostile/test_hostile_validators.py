"""One validator per kind of input, and the datasets' hostile cases:
frame listing (`track`'s folders and globs, the loaders: io/listing.py), per-frame label files by their
domain and length and 0/1 attribute vectors (datasets/_io.py), box conventions by one table
(datasets/sequence.py BOX_CONVENTIONS, read by the loaders and meta.json alike; `export --to vot`
writes VOT's 0-based convention), and the dataset layouts (VOT's list.txt, LaSOT's two copies, OTB or
DTB70, test splits by their name).

Rows run `jaxstaple.cli.main` in this process (tests/hostile/_hostile.py). Nothing compiles: `track` rows are
refused by the listing before any frame is decoded, or (valid rows) by the library's minimum frame
size (4x4 frames, before any compile), which proves the frames were found; dataset rows use `report`
on a tree of one sequence (its one-line error carries the loader's message) or `export` (no plots).
Each row that reproduces a case of the issue says what happened before (e4c19d0).
"""
from __future__ import annotations

import pathlib
import warnings

import cv2
import numpy as np
import pytest
from _hostile import Case, case_ids, run_case

from jaxstaple.datasets import format_names, get_format, load_dataset
from jaxstaple.datasets.sequence import BOX_CONVENTIONS, dataset_is_one_based, known_convention
from jaxstaple.io import frames as frames_mod
from jaxstaple.scoring import results

_JPG = cv2.imencode(".jpg", np.full((16, 16, 3), 90, np.uint8))[1].tobytes()
_JPG4 = cv2.imencode(".jpg", np.full((4, 4, 3), 90, np.uint8))[1].tobytes()


def numbered(first: int, last: int, digits: int = 4, ext: str = ".jpg", prefix: str = "") -> list[str]:
    return [f"{prefix}{i:0{digits}d}{ext}" for i in range(first, last + 1)]


def rows(n: int, x0: int = 10) -> str:
    """n distinct x,y,w,h rows (x grows by 1 a frame, so a misalignment shows)."""
    return "".join(f"{x0 + i},20,30,40\n" for i in range(n))


def frames_in(folder: pathlib.Path, names, data: bytes = _JPG) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_bytes(data)
    return folder


def with_out(root: pathlib.Path, tmp: pathlib.Path, **more) -> dict:
    (tmp / "out").mkdir(exist_ok=True)
    return {"root": root, "out": tmp / "out", "tmp": tmp, **more}


REPORT = ["report", "{out}", "--root", "{root}"]
REPORT_FMT = ["report", "{out}", "--root", "{root}", "--format", "{format}"]
EXPORT_VOT = ["export", "{out}", "--to", "vot", "--root", "{root}", "--dest", "{tmp}/dest"]
TRACK = ["track", "{src}", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"]
TOO_SMALL = r"frame is too small \(4x4, HxW\)"     # the library's check: the frames were found, in order


def no_output(ctx, result):
    assert not (ctx["tmp"] / "b.txt").exists()


# ----------------------------------------------------------------------------- 1. frame listing (track)

def track_folder(names, *, dirs=(), glob_: str | None = None, sub: str = "seq"):
    """setup: tmp/<sub> holding 4x4 frames `names` (a name with '/' makes a subfolder) and folders `dirs`;
    {src} is the folder, or `glob_` under tmp."""
    def setup(tmp):
        d = tmp / sub
        d.mkdir(parents=True)
        for name in names:
            (d / name).parent.mkdir(parents=True, exist_ok=True)
            (d / name).write_bytes(_JPG4)
        for name in dirs:
            (d / name).mkdir(parents=True)
        return {"src": str(d / glob_) if glob_ else d, "tmp": tmp}
    return setup


TRACKS = [
    # before (e4c19d0): tracked with exit 0; box line i was no longer frame i from frame 5 on
    Case("track-folder-missing-0005", TRACK, 2, r"frame 0005\.jpg is missing \(numbers jump from 0004\.jpg to "
         r"0006\.jpg\).*box lines", track_folder(numbered(1, 4) + numbered(6, 8)), check=no_output),
    # before (e4c19d0): the folder was skipped, tracked with exit 0 (a hole where frame 5 is)
    Case("track-folder-with-folder-0005", TRACK, 2, r"0005\.jpg is a folder, not a frame file",
         track_folder(numbered(1, 4) + numbered(6, 8), dirs=["0005.jpg"]), check=no_output),
    # before (e4c19d0): sorted by file name only: partA/0001, partB/0001, partA/0002, ...
    Case("track-glob-same-numbers-in-two-folders", TRACK, 2, r"matches frame 1 in two folders .*partA.*partB.*"
         r"cannot be told", track_folder([f"part{p}/{n}" for p in "AB" for n in numbered(1, 3)], glob_="*/*.jpg"),
         check=no_output),
    Case("track-glob-two-folders-one-series", TRACK, 2, TOO_SMALL,
         track_folder([f"partA/{n}" for n in numbered(1, 3)] + [f"partB/{n}" for n in numbered(4, 6)],
                      glob_="*/*.jpg")),
    Case("track-glob-two-folders-series-reversed", TRACK, 2, r"frame numbers go back from .*partA.*0006\.jpg to "
         r".*partB.*0001\.jpg",
         track_folder([f"partA/{n}" for n in numbered(4, 6)] + [f"partB/{n}" for n in numbered(1, 3)],
                      glob_="*/*.jpg"), check=no_output),
    Case("track-glob-gap", TRACK, 2, r"frame 0003\.jpg is missing",
         track_folder(numbered(1, 2) + numbered(4, 6), glob_="*.jpg"), check=no_output),
    Case("track-glob-matches-a-folder", TRACK, 2, r"0002\.jpg matches .* but is a folder, not a frame file",
         track_folder(numbered(1, 1) + numbered(3, 4), dirs=["0002.jpg"], glob_="*.jpg"), check=no_output),
    Case("track-folder-frame-twice", TRACK, 2, r"two files for frame 3 \(0003\.jpg, 0003\.png\)",
         track_folder(numbered(1, 4) + ["0003.png"]), check=no_output),
    Case("track-folder-stray-image", TRACK, 2, r"cover\.jpg has no frame number among numbered frames",
         track_folder(numbered(1, 4) + ["cover.jpg"]), check=no_output),
    Case("track-folder-subsampled-stride", TRACK, 2, TOO_SMALL, track_folder(["0001.jpg", "0003.jpg", "0005.jpg"])),
    Case("track-folder-unnumbered", TRACK, 2, TOO_SMALL, track_folder(["a.jpg", "b.jpg", "c.jpg"])),
    Case("track-folder-from-zero", TRACK, 2, TOO_SMALL, track_folder(["0.jpg", "1.jpg", "2.jpg"])),
    Case("track-img-subfolder-gap", ["track", "{tmp}/seq", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"], 2,
         r"frame 0003\.jpg is missing", track_folder(["img/0001.jpg", "img/0002.jpg", "img/0004.jpg"]), check=no_output),
]


def folder_tree(names=None, *, dirs=(), meta=None, gt: str | None = None):
    """setup: a `folder` dataset ROOT (tmp/data) with one sequence 'seq' (16x16 frames in img/)."""
    def setup(tmp):
        root = tmp / "data"
        img = frames_in(root / "seq" / "img", numbered(1, 12) if names is None else names)
        for name in dirs:
            (img / name).mkdir()
        (root / "seq" / "groundtruth.txt").write_text(rows(12) if gt is None else gt)
        if meta is not None:
            (root / "seq" / "meta.json").write_text(meta)
        return with_out(root, tmp)
    return setup


LISTING_LOADERS = [
    # before (e4c19d0): the loaders skipped a folder with a frame's name (it only showed as a gap, if at all)
    Case("folder-dataset-folder-named-frame", REPORT, 2, r"0005\.jpg is a folder, not a frame file",
         folder_tree(numbered(1, 4) + numbered(6, 13), dirs=["0005.jpg"])),
]


# ----------------------------------------------------------------------------- 2. label files, attribute vectors

def got10k_tree(*, absence: str | None = None, cover: str | None = None, n: int = 5, gt_rows: int | None = None,
                split: str = "val", kind: str = "Val"):
    """setup: ROOT = tmp/<split>, one GOT-10k sequence of n 16x16 frames with the given label files."""
    def setup(tmp):
        root = tmp / split
        seq = frames_in(root / f"GOT-10k_{kind}_000001", numbered(1, n, 8))
        (seq / "groundtruth.txt").write_text(rows(n if gt_rows is None else gt_rows))
        (seq / "absence.label").write_text("0\n" * n if absence is None else absence)
        if cover is not None:
            (seq / "cover.label").write_text(cover)
        (root / "list.txt").write_text(f"GOT-10k_{kind}_000001\n")
        return with_out(root, tmp)
    return setup


def lasot_tree(*, occlusion: str | None = None, gt_rows: int = 5, n: int = 5, flat=False, nested=True,
               also_in: str | None = None):
    def setup(tmp):
        root = tmp / "lasot"
        where = ([root / "airplane" / "airplane-1"] if nested else []) + ([root / "airplane-1"] if flat else [])
        where += [root / also_in / "airplane-1"] if also_in else []
        for seq in where:
            frames_in(seq / "img", numbered(1, n, 8))
            (seq / "groundtruth.txt").write_text(rows(gt_rows).replace("\n", "\n"))
            (seq / "full_occlusion.txt").write_text(",".join("0" * n) if occlusion is None else occlusion)
            (seq / "out_of_view.txt").write_text(",".join("0" * n))
        return with_out(root, tmp)
    return setup


def otb_tree(att: str | None = None, digits: int = 4, n: int = 6, videos=("Basketball",)):
    def setup(tmp):
        root = tmp / "otb"
        for v in videos:
            frames_in(root / v / "img", numbered(1, n, digits))
            (root / v / "groundtruth_rect.txt").write_text(rows(n))
        if att is not None:
            (root / "anno" / "att").mkdir(parents=True)
            (root / "anno" / "att" / f"{videos[0]}.txt").write_text(att)
        return with_out(root, tmp, format="otb")
    return setup


def vot_tree(tags: dict | None = None, *, n: int = 10, listing: str | None = None, seq: str = "seq"):
    def setup(tmp):
        root = tmp / "vot"
        if seq:
            frames_in(root / seq / "color", numbered(1, n, 8))
            (root / seq / "groundtruth.txt").write_text(rows(n))
            for name, text in (tags or {}).items():
                (root / seq / name).write_text(text)
        else:
            root.mkdir(parents=True)
        if listing is not None:
            (root / "list.txt").write_text(listing)
        return with_out(root, tmp, format="vot")
    return setup


def uavdt_tree(att: str):
    def setup(tmp):
        root = tmp / "uavdt"
        frames_in(root / "UAV-benchmark-S" / "S0101", numbered(1, 5, 6, prefix="img"))
        (root / "anno" / "att").mkdir(parents=True)
        (root / "anno" / "S0101_gt.txt").write_text(rows(5))
        (root / "anno" / "att" / "S0101_att.txt").write_text(att)
        return with_out(root, tmp)
    return setup


LABELS = [
    # before (e4c19d0): -1 / 2 / 0.5 were read as "> 0 hides": -1 showed the frame, 2 and 0.5 hid it
    Case("got10k-absence-minus-one", REPORT, 2,
         r"absence\.label: value 2 is -1; a GOT-10k absence flag is 0 or 1; 1 = target absent",
         got10k_tree(absence="0\n-1\n0\n0\n0\n")),
    Case("got10k-absence-two", REPORT, 2, r"absence\.label: value 3 is 2; a GOT-10k absence flag is 0 or 1",
         got10k_tree(absence="0\n0\n2\n0\n0\n")),
    Case("got10k-absence-half", REPORT, 2, r"absence\.label: value 1 is 0\.5; a GOT-10k absence flag is 0 or 1",
         got10k_tree(absence="0.5\n0\n0\n0\n0\n")),
    # before (e4c19d0): cover 9 / -3 were taken (-3 hid the frame as 0 does, 9 showed it)
    Case("got10k-cover-nine", REPORT, 2, r"cover\.label: value 2 is 9; a GOT-10k cover bin is 0\.\.8",
         got10k_tree(cover="8\n9\n8\n8\n8\n")),
    Case("got10k-cover-minus-three", REPORT, 2, r"cover\.label: value 4 is -3; a GOT-10k cover bin is 0\.\.8",
         got10k_tree(cover="8\n8\n8\n-3\n8\n")),
    Case("got10k-cover-short", REPORT, 2, r"cover\.label: 4 per-frame values, expected 5", got10k_tree(cover="8\n8\n8\n8\n")),
    Case("got10k-absence-nan", REPORT, 2, r"absence\.label: NaN", got10k_tree(absence="0\nnan\n0\n0\n0\n")),
    Case("lasot-occlusion-two", REPORT, 2, r"full_occlusion\.txt: value 3 is 2; a LaSOT full-occlusion flag is 0 or 1",
         lasot_tree(occlusion="0,0,2,0,0")),
    Case("lasot-occlusion-long", REPORT, 2, r"full_occlusion\.txt: 6 per-frame values, expected 5",
         lasot_tree(occlusion="0,0,0,0,0,1")),
    # before (e4c19d0): taken as written (flags > 0 set: IV and OCC; -1 ignored)
    Case("otb-attribute-vector-out-of-domain", REPORT_FMT, 2, r"Basketball\.txt: attribute flag 3 \(SV\) is 2; a 0/1 "
         r"attribute vector holds only 0 and 1 \(2 such flags\)", otb_tree("1,0,2,0,0,0,0,0,0,0,-1")),
    Case("uavdt-attribute-vector-out-of-domain", REPORT, 2, r"attribute flag 1 \(BC\) is 3",
         uavdt_tree("3,0,0,0,0,0,0,0")),
    # before (e4c19d0): 2 rows for 10 frames set the attribute (rows were never counted)
    Case("vot-tag-two-rows-for-ten-frames", REPORT_FMT, 2, r"occlusion\.tag: 2 per-frame values, expected 10",
         vot_tree({"occlusion.tag": "1\n0\n"})),
    Case("vot-tag-value-three", REPORT_FMT, 2, r"camera_motion\.tag: value 4 is 3; a VOT per-frame tag is 0 or 1",
         vot_tree({"camera_motion.tag": "0\n0\n0\n3\n" + "0\n" * 6})),
    Case("vot-tag-minus-one", REPORT_FMT, 2, r"occlusion\.tag: value 1 is -1",
         vot_tree({"occlusion.tag": "-1\n" + "0\n" * 9})),
]


# ----------------------------------------------------------------------------- 3. box conventions

def first_x_of_vot_export(expected_x: float, note: bool):
    """check: line 2 of the exported VOT trajectory (frame 1's box) starts with `expected_x`, and the
    export's note about the shift is there (or not)."""
    def check(ctx, result):
        files = sorted((ctx["tmp"] / "dest").rglob("*_001.txt"))
        assert files, result
        first = files[0].read_text().splitlines()[1].split(",")
        assert float(first[0]) == pytest.approx(expected_x, abs=1e-9), first
        assert ("shifted by -1 px" in result.stderr) == note, result.stderr
    return check


def folder_with_results(meta: str | None):
    """setup: a folder tree of one 12-frame sequence (meta.json `meta`), its ground truth as tracker t's results."""
    def setup(tmp):
        ctx = folder_tree(meta=meta)(tmp)
        seqs, fails = load_dataset(ctx["root"])
        assert not fails
        for s in seqs:
            results.write_result(ctx["out"], "t", s, s.gt_xywh, np.full(s.num_frames, 0.01))
        return ctx
    return setup


CONVENTIONS = [
    # before (e4c19d0): written as loaded (1-based, x = 11 for the file's 11), while the VOT toolkit and
    # jaxstaple-trax read them 0-based: a workspace made from the export started the tracker 1 px off
    Case("export-vot-of-1-based-dataset", EXPORT_VOT, 0, r"note: VOT trajectories are 0-based .* 1 1-based "
         r"sequences \(OTB100\) were shifted by -1 px", folder_with_results('{"dataset": "OTB100"}'),
         check=first_x_of_vot_export(10.0, note=True)),
    Case("export-vot-of-0-based-dataset", EXPORT_VOT, 0, None, folder_with_results('{"dataset": "VOT"}'),
         check=first_x_of_vot_export(11.0, note=False)),
]


# ----------------------------------------------------------------------------- 4. datasets

def trackingnet_tree(chunk: str, gt_rows: int, n: int = 5):
    def setup(tmp):
        root = tmp / "trackingnet"
        frames_in(root / chunk / "frames" / "a1", [f"{i}.jpg" for i in range(n)])
        (root / chunk / "anno").mkdir(parents=True)
        (root / chunk / "anno" / "a1.txt").write_text(rows(gt_rows))
        return with_out(root, tmp)
    return setup


def visdrone_tree(root_name: str, gt_rows: int, n: int = 4):
    def setup(tmp):
        root = tmp / root_name
        frames_in(root / "sequences" / "s1", numbered(1, n, 7, prefix="img"))
        (root / "annotations").mkdir(parents=True)
        (root / "annotations" / "s1.txt").write_text(rows(gt_rows))
        return with_out(root, tmp)
    return setup


def loaded_with_withheld(ctx, result):
    seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs and np.isnan(seqs[0].gt_xywh[1:]).all()


DATASETS = [
    # before (e4c19d0): the name was dropped from the list without a Failure ("no sequences")
    Case("vot-list-names-missing-folder", REPORT_FMT, 2, r"ghost: missing sequence folder .*ghost \(listed in .*list\.txt\)",
         vot_tree(listing="ghost\n", seq="")),
    # before (e4c19d0): the flat copy was taken, the nested one ignored
    Case("lasot-flat-and-nested-copy", REPORT, 2, r"sequence 'airplane-1' is in both .*airplane-1 and .*airplane-1",
         lasot_tree(flat=True, nested=True)),
    Case("lasot-same-name-in-two-class-folders", REPORT, 2, r"sequence 'airplane-1' is in both .*airplane.*airplane-1 "
         r"and .*bird.*airplane-1", lasot_tree(also_in="bird")),
    Case("lasot-one-row-ground-truth", REPORT, 2, r"one box for 5 frames, but only a test split .*LaSOT publishes "
         r"every box", lasot_tree(gt_rows=1)),
    # before (e4c19d0): reported as a withheld test split, exit 0
    Case("got10k-val-cut-to-one-row", REPORT, 2, r"groundtruth\.txt: one box for 5 frames, but only a test split "
         r"publishes the first box alone \(GOT-10k's test/ split.*a ground truth cut short",
         got10k_tree(gt_rows=1, absence="0\n")),
    Case("trackingnet-train-cut-to-one-row", REPORT, 2, r"a1\.txt: one box for 5 frames.*TrackingNet's TEST chunk",
         trackingnet_tree("TRAIN_0", 1)),
    Case("visdrone-val-cut-to-one-row", REPORT, 2, r"s1\.txt: one box for 4 frames.*test-challenge",
         visdrone_tree("VisDrone2019-SOT-val", 1)),
    # the real test splits keep loading with their first box only (the metrics leave them to the server)
    Case("got10k-test-split-withheld", REPORT, 2, r"withheld|server|no complete", got10k_tree(
        gt_rows=1, split="test", kind="Test"), check=loaded_with_withheld),
    Case("trackingnet-test-chunk-withheld", REPORT, 2, r"withheld|server|no complete", trackingnet_tree("TEST", 1),
         check=loaded_with_withheld),
    Case("visdrone-test-challenge-withheld", REPORT, 2, r"withheld|server|no complete",
         visdrone_tree("VisDrone2019-SOT-test-challenge", 1), check=loaded_with_withheld),
]

CASES = TRACKS + LISTING_LOADERS + LABELS + CONVENTIONS + DATASETS


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_validator(case, tmp_path):
    run_case(case, tmp_path)


# ----------------------------------------------------------------------------- checks beyond one command line

def test_glob_over_two_folders_keeps_one_series_in_path_order(tmp_path):
    """The one rule for globs: natural order of the whole path (partA before partB, 2 before 10)."""
    track_folder([f"partA/{n}" for n in ("1.jpg", "2.jpg", "3.jpg")] + [f"partB/{n}" for n in ("4.jpg", "10.jpg")]
                 + ["partB/5.jpg", "partB/6.jpg", "partB/7.jpg", "partB/8.jpg", "partB/9.jpg"])(tmp_path)
    paths = frames_mod.open_source(str(tmp_path / "seq" / "*" / "*.jpg")).paths
    names = [str(pathlib.Path(p).relative_to(tmp_path / "seq")) for p in paths]
    assert names == [f"partA/{i}.jpg" for i in (1, 2, 3)] + [f"partB/{i}.jpg" for i in range(4, 11)]


def test_labels_written_as_floats_still_load(tmp_path):
    """1.0 is the integer 1 (a label file written by NumPy's savetxt): in the domain, so it loads."""
    ctx = got10k_tree(absence="0.0\n1.0\n0\n0\n0\n", cover="8\n8.0\n0\n3\n8\n")(tmp_path)
    seqs, fails = load_dataset(ctx["root"])
    assert not fails and np.isnan(seqs[0].gt_xywh).any(axis=1).tolist() == [False, True, True, False, False]


def test_vot_empty_tag_file_tags_no_frame_and_full_tags_load(tmp_path):
    ctx = vot_tree({"occlusion.tag": "", "camera_motion.tag": "0\n" * 9 + "1\n", "size_change.tag": "0\n" * 10})(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "vot")
    assert not fails and seqs[0].attributes == ("camera_motion",)


def test_vot_list_keeps_order_and_reports_every_missing_name(tmp_path):
    ctx = vot_tree(listing="ghost\nseq\nghost2\n")(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "vot")
    assert [s.name for s in seqs] == ["seq"]
    assert [f.name for f in fails] == ["ghost", "ghost2"] and all("listed in" in f.message for f in fails)


def test_attribute_table_of_numbers_is_refused(tmp_path):
    """ROOT/attributes.json holds codes; a 0/1 vector there has no order (before: '1', '0' became codes)."""
    ctx = folder_tree()(tmp_path)
    (ctx["root"] / "attributes.json").write_text('{"seq": [1, 0, 1]}')
    seqs, fails = load_dataset(ctx["root"])
    # the user's table cannot be applied: the dataset is refused, naming the table (before a later round: every
    # sequence scored with the files' attributes, the table listed as "1 not loaded")
    assert seqs == [] and [f.name for f in fails] == [str(ctx["root"])]
    assert "attributes.json" in fails[0].message and "attributes are codes such as" in fails[0].message
    (ctx["root"] / "attributes.json").write_text('{"seq": ["SV", "FM"]}')
    seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs[0].attributes == ("SV", "FM")


def test_vot_list_with_a_name_twice_loads_it_once(tmp_path):
    ctx = vot_tree(listing="seq\nseq\n")(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "vot")
    assert not fails and [s.name for s in seqs] == ["seq"]


def test_otb_attribute_vector_of_zeros_and_ones_still_loads(tmp_path):
    ctx = otb_tree("1,0,1,0,0,0,0,0,0,0,1")(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "otb")
    assert not fails and seqs[0].attributes == ("IV", "SV", "LR")       # the toolkit's columns: IV OPR SV ...


def test_dtb70_detection_says_which_and_why(tmp_path):
    # before (e4c19d0): an OTB tree with 5-digit frame names was read as DTB70 without a word, and its
    # attribute vector mapped to DTB70's names (flag 1 = SV instead of IV)
    ctx = otb_tree("1,0,0,0,0,0,0,0,0,0,0", digits=5)(tmp_path)
    with pytest.warns(UserWarning, match=r"read as DTB70 because most videos' frames have 5-digit names .*"
                                         r"DTB70's order .*pass --format otb"):
        seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs[0].dataset == "DTB70" and seqs[0].attributes == ("SV",)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a named format is no guess: no note
        seqs, fails = load_dataset(ctx["root"], "otb")
    assert not fails and seqs[0].attributes == ("IV",)


def test_dtb70_detection_note_is_one_line_on_the_cli(tmp_path):
    # before (e4c19d0): the CLI printed the note in Python's warning format, two lines ("registry.py:257:
    # UserWarning: ..." and the source line), breaking the one-line rule. A report gives its load warnings once it
    # is written, so a refusal stays one line (before, the note came first and the error was the second line).
    import subprocess
    import sys
    ctx = otb_tree("1,0,0,0,0,0,0,0,0,0,0", digits=5)(tmp_path)
    (tmp_path / "empty_out").mkdir()
    argv = [sys.executable, "-m", "jaxstaple.cli", "report", str(tmp_path / "empty_out"), "--root", str(ctx["root"])]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    lines = done.stderr.splitlines()
    assert done.returncode == 2 and len(lines) == 1 and lines[0].startswith("jaxstaple: error: no results"), done.stderr
    (tmp_path / "empty_out" / "trk").mkdir()
    (tmp_path / "empty_out" / "trk" / "Basketball.txt").write_text(rows(6))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    lines = done.stderr.splitlines()
    assert done.returncode == 0 and len(lines) == 1, done.stderr
    assert lines[0].startswith("jaxstaple: warning: ") and "read as DTB70" in lines[0], done.stderr


def test_otb_tree_detects_without_a_note(tmp_path):
    ctx = otb_tree(digits=4)(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs[0].dataset == "OTB100"


# ----------------------------------------------------------------------------- box conventions: one table

def test_every_loader_takes_its_convention_from_the_one_table():
    for name in format_names():
        fmt = get_format(name)
        assert fmt.one_based == dataset_is_one_based(fmt.dataset), name
        if name != "folder":
            assert known_convention(fmt.dataset) is not None, f"{name}: label {fmt.dataset!r} not in BOX_CONVENTIONS"


@pytest.mark.parametrize("label", sorted({get_format(n).dataset for n in format_names()} - {"unknown"}))
def test_meta_json_label_reads_like_its_loader(tmp_path, label):
    # before (e4c19d0): a folder tree whose meta.json said "LaSOT" (or "VisDrone-SOT") was read 0-based
    # while the lasot (visdrone) loader read the same files 1-based: a 1 px shift between the two
    ctx = folder_tree(meta=f'{{"dataset": "{label}"}}')(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "folder")
    assert not fails
    loader = next(get_format(n) for n in format_names() if get_format(n).dataset == label)
    assert seqs[0].one_based == loader.one_based
    assert seqs[0].gt_xywh[0, 0] == (9.0 if loader.one_based else 10.0)


def test_lasot_folder_tree_and_lasot_loader_agree(tmp_path):
    """The issue's pair: the same files read by `lasot` and as a folder tree labelled LaSOT give one box."""
    lasot = lasot_tree()(tmp_path)
    by_loader = load_dataset(lasot["root"], "lasot")[0][0]
    seq = tmp_path / "as_folder" / "airplane-1"
    frames_in(seq / "img", numbered(1, 5, 8))
    (seq / "groundtruth.txt").write_text(rows(5))
    (seq / "meta.json").write_text('{"dataset": "LaSOT"}')
    by_folder = load_dataset(tmp_path / "as_folder", "folder")[0][0]
    np.testing.assert_array_equal(by_folder.gt_xywh, by_loader.gt_xywh)


def test_shared_data_labels_keep_their_convention():
    """The labels of ../shared/data's meta.json files read as before (valid inputs unchanged)."""
    expected = {"DTB70": True, "OTB100": True, "UAV123_10fps": True, "VOT": False, "VOT2015": False, "unknown": False}
    assert {label: dataset_is_one_based(label) for label in expected} == expected
    assert all(isinstance(one_based, bool) and prefix and benchmark for prefix, one_based, benchmark, _ in BOX_CONVENTIONS)


# ----------------------------------------------------------------------------- --include (scoring/results.py)

def test_include_with_two_spellings_of_one_sequence_is_an_error(tmp_path):
    # before (e4c19d0): bag.txt was taken and Bag.txt ignored, although the docs call two spellings an error
    folder = tmp_path / "published"
    folder.mkdir()
    (folder / "bag.txt").write_text(rows(3))
    (folder / "Bag.txt").write_text(rows(3, x0=50))
    with pytest.raises(ValueError, match=r"several result files for sequence 'bag'"):
        results.external_result_file(folder, "bag")


# ----------------------------------------------------------------------------- hostile round (abf1351): folder
# format's layouts and row counts, frame-range tables naming a sequence twice

def flat_folder_tree(n: int = 8, gt_rows: int | None = 8, *, stray: bool = False, good: bool = False):
    """setup: a `folder` ROOT (tmp/data) whose sequence 's' holds its n frames directly (no img/) beside
    groundtruth.txt (`gt_rows` rows, None: no file); `stray`: a folder 'notes' with a text file only;
    `good`: a well-formed sequence 'ok' beside it."""
    def setup(tmp):
        root = tmp / "data"
        frames_in(root / "s", numbered(1, n))
        if gt_rows is not None:
            (root / "s" / "groundtruth.txt").write_text(rows(gt_rows))
        if stray:
            (root / "notes").mkdir()
            (root / "notes" / "readme.txt").write_text("how the clips were cut\n")
        if good:
            frames_in(root / "ok" / "img", numbered(1, 4))
            (root / "ok" / "groundtruth.txt").write_text(rows(4))
        return with_out(root, tmp, format="folder")
    return setup


def vot_one_row_tree(tmp):
    ctx = vot_tree(n=8)(tmp)
    (ctx["root"] / "seq" / "groundtruth.txt").write_text(rows(1))
    return ctx


def ranged_folder_tree(table_name: str, table: str):
    """setup: a `folder` ROOT with sequence car1_1 (8 frames in img/, 5 rows) and a frame-range table
    tmp/<table_name> holding `table` ({ranges})."""
    def setup(tmp):
        root = tmp / "data"
        frames_in(root / "car1_1" / "img", numbered(1, 8))
        (root / "car1_1" / "groundtruth.txt").write_text(rows(5))
        (tmp / table_name).write_text(table)
        return with_out(root, tmp, format="folder", ranges=tmp / table_name)
    return setup


REPORT_RANGES = ["report", "{out}", "--root", "{root}", "--format", "{format}", "--ranges", "{ranges}"]

HOSTILE_ROUND = [
    # before (abf1351, the hostile round's F-164): `--format folder` returned ([], []): the sequence was dropped
    # without a Failure and eval said only "no sequences found". Refused, not accepted: the folder format's
    # documented layout is <seq>/img/* (docs/evaluation.md, folder.py's docstring, ../shared/data); frames beside
    # groundtruth.txt are VOT's and GOT-10k's layout, and reading both would leave a folder holding img/ and
    # frames of its own with two meanings.
    Case("folder-frames-directly-in-sequence-folder", REPORT_FMT, 2, r"data/s: 8 frames directly in the sequence "
         r"folder, but the folder format reads frames from .*data/s/img/ .*move them into img/", flat_folder_tree()),
    # before (abf1351, the hostile round's F-521): the same, with a stray folder beside it (still ignored)
    Case("folder-frames-directly-and-a-stray-folder", REPORT_FMT, 2, r"8 frames directly in the sequence folder",
         flat_folder_tree(stray=True)),
    # before (abf1351, the hostile round's F-164): frames but neither img/ nor groundtruth.txt: dropped silently
    Case("folder-frames-without-groundtruth", REPORT_FMT, 2, r"data/s: 8 frames directly in the sequence folder",
         flat_folder_tree(gt_rows=None)),
    # before (abf1351, the hostile round's F-172): loaded as a 1-frame sequence without a word
    Case("folder-one-row-groundtruth-for-8-frames", REPORT, 2, r"groundtruth\.txt: one box \(1 row\) for 8 frames "
         r"in .*img, but only a test split publishes the first box alone and the folder format has none: a ground "
         r"truth cut short", folder_tree(numbered(1, 8), gt=rows(1))),
    # before (abf1351, the hostile round's F-172, the same pairing in the vot loader): a 1-frame sequence
    Case("vot-one-row-groundtruth-for-8-frames", REPORT_FMT, 2, r"groundtruth\.txt: one box \(1 row\) for 8 frames.*"
         r"the vot format has none", vot_one_row_tree),
    # before (abf1351, the hostile round's F-279): accepted, the last row won (boxes one frame off)
    Case("ranges-csv-sequence-twice", REPORT_RANGES, 2, r"frame-range table .*r\.csv: sequence 'car1_1' is given "
         r"twice, line 1 \('car1_1,1,5'\) and line 2 \('car1_1,2,6'\); which one is meant",
         ranged_folder_tree("r.csv", "car1_1,1,5\ncar1_1,2,6\n")),
    Case("ranges-csv-with-header-sequence-twice", REPORT_RANGES, 2, r"sequence 'car1_1' is given twice, line 2 "
         r"\('car1_1 car1 1 5'\) and line 4", ranged_folder_tree("r.txt", "name folder start end\ncar1_1 car1 1 5\n"
                                                                 "# again\ncar1_1 car1 2 6\n")),
    # before (abf1351, the hostile round's F-553): json.loads kept the last of the two keys
    Case("ranges-json-duplicate-key", REPORT_RANGES, 2, r"frame-range table .*r\.json: key 'car1_1' is given twice "
         r"in one object \(line 2 and line 3\)", ranged_folder_tree(
             "r.json", '{\n "car1_1": {"start_frame": 1, "end_frame": 5},\n "car1_1": {"start_frame": 2, '
                       '"end_frame": 6}\n}\n')),
    Case("ranges-json-duplicate-key-in-a-group", REPORT_RANGES, 2, r"key 'car1_1' is given twice in one object "
         r"\(line 3 and line 4\)", ranged_folder_tree(
             "r.json", '{"UAV20L": {"car1_1": {"start_frame": 1, "end_frame": 5}},\n "UAV123": {\n'
                       '  "car1_1": {"start_frame": 1, "end_frame": 5},\n  "car1_1": {"start_frame": 2, '
                       '"end_frame": 6}}}\n')),
    Case("ranges-matlab-sequence-twice", REPORT_RANGES, 2, r"configSeqs\.m: sequence 'car1_1 \(in UAV123\)' is given "
         r"twice, line 2 .* and line 3", ranged_folder_tree(
             "configSeqs.m", "seqUAV123 = {\nstruct('name','car1_1','path','x\\car1\\','startFrame',1,'endFrame',5),...\n"
                             "struct('name','car1_1','path','x\\car1\\','startFrame',2,'endFrame',6)};\n")),
]


@pytest.mark.parametrize("case", HOSTILE_ROUND, ids=case_ids(HOSTILE_ROUND))
def test_hostile_round_datasets(case, tmp_path):
    run_case(case, tmp_path)


def test_folder_frames_in_sequence_folder_is_a_failure_and_others_load(tmp_path):
    # before (abf1351, the hostile round's F-164 / F-521): ([], []): 's' dropped, no Failure; 'ok' loaded alone
    ctx = flat_folder_tree(stray=True, good=True)(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "folder")
    assert [s.name for s in seqs] == ["ok"]
    assert [f.name for f in fails] == ["s"]           # the stray folder (no frames, no groundtruth.txt) is no sequence
    assert "directly in the sequence folder" in fails[0].message and "img/" in fails[0].message
    # groundtruth.txt without any frame: a Failure naming the missing img/ folder
    for p in (ctx["root"] / "s").glob("*.jpg"):
        p.unlink()
    seqs, fails = load_dataset(ctx["root"], "folder")
    assert [f.name for f in fails] == ["s"] and "missing frame folder" in fails[0].message
    assert fails[0].message.count(str(ctx["root"] / "s" / "img")) == 1


def test_folder_row_counts(tmp_path):
    """One row beside several frames is refused (F-172); fewer rows than frames otherwise keeps the first T
    (documented), one row for one frame, or a range entry of one frame, loads."""
    ctx = folder_tree(numbered(1, 8), gt=rows(1))(tmp_path)
    seqs, fails = load_dataset(ctx["root"])
    # before (abf1351, the hostile round's F-172): one sequence of 1 frame, no Failure
    assert not seqs and "one box (1 row) for 8 frames" in fails[0].message
    (ctx["root"] / "seq" / "groundtruth.txt").write_text(rows(5))
    seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs[0].num_frames == 5
    table = tmp_path / "one.csv"
    table.write_text("seq,3,3\n")
    (ctx["root"] / "seq" / "groundtruth.txt").write_text(rows(1))
    seqs, fails = load_dataset(ctx["root"], "folder", ranges=table)
    assert not fails and [pathlib.Path(p).name for p in seqs[0].frame_paths] == ["0003.jpg"]
    table.write_text("seq,7,8\n")
    seqs, fails = load_dataset(ctx["root"], "folder", ranges=table)
    assert not seqs and "7..8 give 2 images but the ground truth has 1 boxes" in fails[0].message
    for p in list((ctx["root"] / "seq" / "img").glob("*.jpg"))[1:]:
        p.unlink()
    seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs[0].num_frames == 1


def test_range_table_two_groups_for_one_sequence_none_chosen(tmp_path):
    """A grouped table whose groups both place car1_1, read for a dataset none of them names (a folder tree):
    before (abf1351, the hostile round's F-279) the last group won; now the sequence fails, naming both."""
    ctx = ranged_folder_tree("r.json", '{"UAV123": {"car1_1": {"start_frame": 1, "end_frame": 5}},\n'
                                       ' "UAV20L": {"car1_1": {"start_frame": 2, "end_frame": 6}}}\n')(tmp_path)
    seqs, fails = load_dataset(ctx["root"], "folder", ranges=ctx["ranges"])
    assert not seqs and [f.name for f in fails] == ["car1_1"]
    assert "'car1_1' has two entries (group 'UAV123' and group 'UAV20L': 1..5 and 2..6)" in fails[0].message
    # one group, or one entry each: loads
    (tmp_path / "r.json").write_text('{"UAV123": {"car1_1": {"start_frame": 2, "end_frame": 6}}}')
    seqs, fails = load_dataset(ctx["root"], "folder", ranges=ctx["ranges"])
    assert not fails and pathlib.Path(seqs[0].frame_paths[0]).name == "0002.jpg"


def test_json_files_of_a_dataset_refuse_a_key_twice(tmp_path):
    # before (abf1351, as the hostile round's F-553 for range tables): the last key won in attributes.json and
    # meta.json too (meta.json's "dataset" twice decided the box convention silently)
    ctx = folder_tree(meta='{"dataset": "VOT",\n "dataset": "OTB100"}')(tmp_path)
    seqs, fails = load_dataset(ctx["root"])
    assert not seqs and "meta.json" in fails[0].message and "key 'dataset' is given twice in one object (line 1 " \
        "and line 2)" in fails[0].message
    (ctx["root"] / "seq" / "meta.json").write_text('{"dataset": "VOT", "derived": {"derived_tags": ["FM"]}}')
    (ctx["root"] / "attributes.json").write_text('{"seq": ["SV"], "seq": ["FM"]}')
    seqs, fails = load_dataset(ctx["root"])
    assert seqs == [] and [f.name for f in fails] == [str(ctx["root"])]      # refused: the table cannot be applied
    assert "attributes.json" in fails[0].message and "key 'seq' is given twice in one object (both on line 1)" in \
        fails[0].message
    # the same key in two different objects is no duplicate
    (ctx["root"] / "seq" / "meta.json").write_text('{"dataset": "VOT", "derived": {"dataset": "x", "derived_tags": []}}')
    (ctx["root"] / "attributes.json").unlink()
    seqs, fails = load_dataset(ctx["root"])
    assert not fails and seqs[0].dataset == "VOT"


def test_a_first_frame_flagged_hidden_is_kept_with_a_word(tmp_path):
    # before (abf1351, the hostile round's F-593): LaSOT's full_occlusion.txt flagging frame 1 was ignored
    # without a word: the first box (which initialises the tracker) stays, and is scored as every first frame is
    ctx = lasot_tree(occlusion="1,0,1,0,0")(tmp_path)
    with pytest.warns(UserWarning, match=r"full_occlusion\.txt: the first frame is flagged as hidden, but its box "
                                         r"initialises the tracker"):
        seqs, fails = load_dataset(ctx["root"], "lasot")
    assert not fails and not np.isnan(seqs[0].gt_xywh[0]).any() and np.isnan(seqs[0].gt_xywh[2]).all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # no flag on the first frame: no word
        load_dataset(lasot_tree(occlusion="0,0,1,0,0")(tmp_path / "other")["root"], "lasot")


def test_a_key_twice_on_one_json_line_says_so(tmp_path):
    # the hostile round's recheck: a one-line JSON table named "line 1 and line 1"
    from jaxstaple.datasets import _io
    from jaxstaple.io.errors import DatasetError
    table = tmp_path / "r.json"
    table.write_text('{"car1_1": {"start_frame": 1}, "car1_1": {"start_frame": 2}}')
    with pytest.raises(DatasetError, match=r"key 'car1_1' is given twice in one object \(both on line 1\)"):
        _io.read_json(table, "frame-range table")
