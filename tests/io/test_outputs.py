"""The one write guard (jaxstaple.io.outputs): the record, adoption of older outputs, the checks of
what was written, staging names, and outputs against inputs. Host-side only (no JAX, no tracking)."""
from __future__ import annotations

import errno
import json
import os
import pathlib

import cv2
import numpy as np
import pytest

from jaxstaple.io import outputs
from jaxstaple.io.errors import UserError


def _lines(folder) -> list[dict]:
    return [json.loads(x) for x in (pathlib.Path(folder) / outputs.MANIFEST).read_text().splitlines() if x.strip()]


def _hidden(folder) -> list[str]:
    return sorted(p.name for p in pathlib.Path(folder).iterdir() if p.name.startswith(".") and p.name != outputs.MANIFEST)


# ----------------------------------------------------------------------------- the record

def test_write_records_and_rewrites_its_own_file(tmp_path):
    target = tmp_path / "a.bin"
    outputs.write_bytes(target, b"\x00first", kind=None)
    assert outputs.is_ours(target)
    outputs.write_bytes(target, b"\x00second", kind=None)     # ours: replaced
    assert target.read_bytes() == b"\x00second"
    assert [e["path"] for e in _lines(tmp_path)] == ["a.bin", "a.bin"]
    assert _hidden(tmp_path) == []                            # no staging file left


def test_foreign_file_is_refused_and_left_as_it_was(tmp_path):
    target = tmp_path / "notes.bin"
    target.write_bytes(b"mine")
    with pytest.raises(UserError, match=r"notes\.bin exists and was not written by jaxstaple.*move or delete it"):
        outputs.write_bytes(target, b"new", kind=None)
    assert target.read_bytes() == b"mine"
    assert not (tmp_path / outputs.MANIFEST).exists()


def test_a_changed_file_is_no_longer_ours(tmp_path):
    target = tmp_path / "v.bin"
    outputs.write_bytes(target, b"ours", kind=None)
    target.write_bytes(b"edited by the user")
    assert not outputs.is_ours(target)
    with pytest.raises(UserError):
        outputs.write_bytes(target, b"again", kind=None)


def test_record_survives_a_line_cut_short(tmp_path):
    """kill -9 in the middle of an append leaves a line without its newline: skipped, and the next
    record starts on its own line."""
    outputs.write_bytes(tmp_path / "a.bin", b"a", kind=None)
    with open(tmp_path / outputs.MANIFEST, "ab") as f:
        f.write(b'{"path": "b.bin", "sha2')
    outputs.write_bytes(tmp_path / "c.bin", b"c", kind=None)
    assert outputs.is_ours(tmp_path / "a.bin") and outputs.is_ours(tmp_path / "c.bin")
    raw = (tmp_path / outputs.MANIFEST).read_bytes().splitlines()
    assert raw[1] == b'{"path": "b.bin", "sha2' and json.loads(raw[2])["path"] == "c.bin"


def test_a_hard_linked_copy_is_refused_until_its_record_is_its_own(tmp_path):
    """A `cp -al` copy of an output folder shares the record's file with the original: writing into the copy
    is refused (the original's record would list the copy's files), the message's own remedy (cp + mv) gives
    the copy a record of its own, and then the copy is written while the original's record stays as it was."""
    original, copy = tmp_path / "a", tmp_path / "b"
    outputs.write_bytes(original / "r.bin", b"\x00first", kind=None)
    copy.mkdir()
    for name in (outputs.MANIFEST, "r.bin"):
        os.link(original / name, copy / name)                 # what `cp -al a b` makes
    before = (original / outputs.MANIFEST).read_bytes()
    with pytest.raises(UserError, match=r"is a hard link \(2 names.*cp .* && mv ") as refused:
        outputs.write_bytes(copy / "s.bin", b"\x00second", kind=None)
    assert not (copy / "s.bin").exists() and (original / outputs.MANIFEST).read_bytes() == before
    record = copy / outputs.MANIFEST
    assert f"cp -- {record} {record}.own && mv -- {record}.own {record}" in str(refused.value)
    pathlib.Path(f"{record}.own").write_bytes(record.read_bytes())     # the remedy, as the message spells it
    os.replace(f"{record}.own", record)
    outputs.write_bytes(copy / "s.bin", b"\x00second", kind=None)
    outputs.write_bytes(copy / "r.bin", b"\x00rewritten", kind=None)   # the copy's own result: a new file renamed in
    assert (original / outputs.MANIFEST).read_bytes() == before
    assert (original / "r.bin").read_bytes() == b"\x00first" and outputs.is_ours(copy / "r.bin")


def test_writing_into_records_in_the_root(tmp_path):
    with outputs.writing_into(tmp_path):
        outputs.write_text(tmp_path / "x" / "y" / "r.txt", "1,2,3,4\n")
    assert [e["path"] for e in _lines(tmp_path)] == ["x/y/r.txt"]
    assert not (tmp_path / "x" / "y" / outputs.MANIFEST).exists()
    assert outputs.is_ours(tmp_path / "x" / "y" / "r.txt")


def test_record_is_appended_before_the_rename(tmp_path, monkeypatch):
    """A crash between the record and the rename leaves the old file and a record of bytes it does not
    hold: the old file is still not taken for the new one."""
    target = tmp_path / "t.bin"
    outputs.write_bytes(target, b"old", kind=None)

    def crash(*a):
        raise OSError(errno.EIO, "crash")
    monkeypatch.setattr(outputs.os, "replace", crash)
    with pytest.raises(OSError):
        outputs.write_bytes(target, b"new", kind=None)
    monkeypatch.undo()
    assert target.read_bytes() == b"old" and outputs.is_ours(target)
    assert len(_lines(tmp_path)) == 2 and _hidden(tmp_path) == []


# ----------------------------------------------------------------------------- adoption (trees of older versions)

@pytest.mark.parametrize("kind,text,ok", [
    ("table", "1.000,2.000,3.000,4.000\nnan,nan,nan,nan\n", True),    # eval's / track's boxes
    ("table", "0.010000\n0.020000\n", True),                          # times
    ("table", "1\n0\n1.0000,2.0000,3.0000,4.0000\n", True),           # a VOT trajectory
    ("table", "1.000\t2.000\t3.000\t4.000\n0\t0\t0\t0\n", True),     # pytracking's
    ("table", "1\t2\t3\t4\n", False),                               # whole pixels: a ground truth
    ("table", "1.00,2.00,3.00,4.00\n", False),                         # '%.2f': a ground truth
    ("table", "1.000,2.000\t3.000,4.000\n", False),                   # mixed separators
    ("table", "1.0000,2.0000,3.0000,4.0000,5.0000,6.0000,7.0000,8.0000\n", False),   # a polygon
    ("table", "my notes\n", False),
    ("table", "", False),
    ("diagnostics", "frame,apce,fmax\n1,0.5,0.25\n2,1e-05,12\n", True),
    ("diagnostics", "frame,apce\nhello\n", False),
    ("report-md", "# Tracking report (OPE)\n\nDataset: ...\n", True),
    ("report-md", "# My report\n", False),
    ("report-csv", "tracker,sequence,complete\n", True),
    ("report-tex", "\\begin{tabular}{lrrrr}\n\\toprule\nTracker & Precision@20px & Success AUC \\\\\n", True),
    # before (abf1351, the hostile round's F-500): a thesis table of the user's that begins a tabular was replaced
    ("report-tex", "\\begin{tabular}{ll}\nmy thesis table & 1 \\\\\n\\end{tabular}\n", False),
    ("report-tex", "\\documentclass{article}\n", False),
    ("report-json", json.dumps({"trackers": {}, "dataset": {}}), True),
    ("report-json", json.dumps({"mine": 1}), False),
    ("sweep-json", json.dumps({"tracker": "ours", "settings": []}), True),
    (None, "1,2,3,4\n", False),
])
def test_adoptable(tmp_path, kind, text, ok):
    path = tmp_path / "f"
    path.write_text(text)
    assert outputs.adoptable(path, kind) is ok


def test_an_annotation_is_never_adopted(tmp_path):
    """A GOT-10k ground truth ('%.4f' rows, as VOT trajectories) is not a jaxstaple table by its name."""
    gt = tmp_path / "groundtruth.txt"
    gt.write_text("1.0000,2.0000,3.0000,4.0000\n")
    assert not outputs.adoptable(gt, "table")
    with pytest.raises(UserError, match="groundtruth.txt exists and was not written"):
        outputs.write_text(gt, "5.000,6.000,7.000,8.000\n")


def test_kind_for_names():
    assert outputs.kind_for("OUT/report.md") == "report-md"
    assert outputs.kind_for("OUT/plots/attr_IV_success.png") == "plot"
    assert outputs.kind_for("OUT/t/seq.txt") == "table"
    assert outputs.kind_for("OUT/t/damaged/seq.json") == "damaged-json"
    assert outputs.kind_for("x.mp4") is None


def test_a_plot_is_adopted_by_what_it_is_not_only_its_name(tmp_path):
    """An older plot (the plots' canvas, or matplotlib's PDF / SVG) is adopted; a user's picture that happens
    to be named plots/precision.png is not (before: any file with a plot's name under plots/ was replaced)."""
    import cv2

    from jaxstaple.scoring import plots
    assert outputs.PLOT_PNG_SIZE == (plots._WIDTH, plots._HEIGHT)      # the rule follows the drawing
    folder = tmp_path / "plots"
    folder.mkdir()
    ours, mine = folder / "precision.png", folder / "success.png"
    ours.write_bytes(cv2.imencode(".png", np.full((720, 960, 3), 255, np.uint8))[1].tobytes())
    mine.write_bytes(cv2.imencode(".png", np.zeros((480, 640, 3), np.uint8))[1].tobytes())
    assert outputs.adoptable(ours, "plot") and not outputs.adoptable(mine, "plot")
    (folder / "precision.pdf").write_bytes(b"%PDF-1.4\n1 0 obj << /Producer (Matplotlib pdf backend v3.9) >>")
    (folder / "success.pdf").write_bytes(b"%PDF-1.4\n1 0 obj << /Producer (LibreOffice) >>")
    assert outputs.adoptable(folder / "precision.pdf", "plot")
    assert not outputs.adoptable(folder / "success.pdf", "plot")
    with pytest.raises(UserError, match="success.png exists and was not written"):
        outputs.check_replaceable(mine)


def test_remove_refuses_a_foreign_file(tmp_path):
    (tmp_path / "r.txt").write_text("not numbers\n")
    with pytest.raises(UserError, match="r.txt"):
        outputs.remove(tmp_path / "r.txt")
    assert (tmp_path / "r.txt").exists()
    (tmp_path / "s.txt").write_text("1.000,2.000,3.000,4.000\n")     # reads as a result: adopted, removed
    outputs.remove(tmp_path / "s.txt")
    assert not (tmp_path / "s.txt").exists()


# ----------------------------------------------------------------------------- staging names

def test_staging_name_is_short_for_a_254_character_target(tmp_path):
    name = "b" * 250 + ".txt"                                  # 254 bytes: a legal name
    target = tmp_path / name
    outputs.write_text(target, "1,2,3,4\n")
    assert target.read_text() == "1,2,3,4\n"
    staged = outputs.StagedFile(tmp_path / ("c" * 250 + ".mp4"), "--render")
    try:
        assert len(staged.temp.name) <= 21 and staged.temp.suffix == ".mp4"
        assert staged.temp.name.startswith(outputs.STAGING_PREFIX)
    finally:
        staged.discard()
    assert outputs.staging_suffix("x." + "y" * 40) == ".tmp"


def test_full_disk_names_the_target_not_the_staging_file(tmp_path, monkeypatch):
    target = tmp_path / "boxes.txt"
    target.write_text("1.000,2.000,3.000,4.000\n")
    real = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(outputs.os, "fsync", full)
    with pytest.raises(OSError) as info:
        outputs.write_text(target, "5,6,7,8\n")
    monkeypatch.setattr(outputs.os, "fsync", real)
    assert info.value.filename == str(target) and ".js-" not in str(info.value)
    assert target.read_text() == "1.000,2.000,3.000,4.000\n" and _hidden(tmp_path) == []


def test_read_back_mismatch_is_an_error(tmp_path, monkeypatch):
    """A write the file system took but did not keep (what a full disk can do to buffered data)."""
    target = tmp_path / "r.txt"
    monkeypatch.setattr(pathlib.Path, "read_bytes", lambda self: b"short")
    with pytest.raises(OSError, match="read back differs"):
        outputs.write_text(target, "1,2,3,4\n")
    monkeypatch.undo()
    assert not target.exists() and _hidden(tmp_path) == []


# ----------------------------------------------------------------------------- checks of videos and pictures

def _video(path, frames: int):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 48))
    for i in range(frames):
        w.write(np.full((48, 64, 3), i * 20, np.uint8))
    w.release()


def test_check_video_counts_frames(tmp_path):
    path = tmp_path / "v.mp4"
    _video(path, 5)
    outputs.check_video(path, 5)
    with pytest.raises(UserError, match=r"4 of 6 frames|5 of 6 frames"):
        outputs.check_video(path, 6, shown="out.mp4")
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(path.read_bytes()[:200])                   # what a full disk leaves
    with pytest.raises(UserError, match=r"out\.mp4: the video could not be written whole \(0 of 5"):
        outputs.check_video(cut, 5, shown="out.mp4")


def test_check_image(tmp_path):
    path = tmp_path / "m.png"
    cv2.imwrite(str(path), np.zeros((10, 20, 3), np.uint8))
    outputs.check_image(path, (10, 20))
    path.write_bytes(path.read_bytes()[:30])
    with pytest.raises(UserError, match="picture could not be written whole"):
        outputs.check_image(path, (10, 20))


def test_staged_commit_runs_the_check_and_keeps_the_old_file(tmp_path):
    target = tmp_path / "v.mp4"
    outputs.write_bytes(target, b"old video", kind=None)
    staged = outputs.StagedFile(target, "--render", kind=None)
    try:
        staged.temp.write_bytes(b"not a video")
        with pytest.raises(UserError, match=r"v\.mp4"):
            staged.commit(lambda temp: outputs.check_video(temp, 3, str(target)))
    finally:
        staged.discard()
    assert target.read_bytes() == b"old video" and _hidden(tmp_path) == []


# ----------------------------------------------------------------------------- outputs against inputs

def test_check_outputs(tmp_path):
    root = tmp_path / "data"
    (root / "seq" / "img").mkdir(parents=True)
    frame = root / "seq" / "img" / "0001.jpg"
    frame.write_bytes(b"x")
    with pytest.raises(UserError, match=r"--render .*0001\.jpg is inside the dataset root"):
        outputs.check_outputs([("--render", str(frame))], roots=[("the dataset root", str(root))])
    with pytest.raises(UserError, match="would overwrite an input"):
        outputs.check_outputs([("--out", str(frame))], inputs=[("a frame", str(frame))])
    with pytest.raises(UserError, match="name the same file"):
        outputs.check_outputs([("--out", "a.txt"), ("--render", "./a.txt")])
    with pytest.raises(UserError, match="would be read as a frame"):
        outputs.check_outputs([("--render", str(root / "seq" / "img" / "m.png"))],
                              frame_folders=[("the folder of frames", str(root / "seq" / "img"))])
    # a box file beside the frames is no frame; outside the dataset, anything goes
    outputs.check_outputs([("--out", str(root / "seq" / "img" / "boxes.txt"))],
                          frame_folders=[("the folder of frames", str(root / "seq" / "img"))])
    outputs.check_outputs([("--render", str(tmp_path / "v.mp4"))], roots=[("the dataset root", str(root))])
    os.symlink(root, tmp_path / "alias")                        # a symbolic link into the dataset is the dataset
    with pytest.raises(UserError, match="inside the dataset root"):
        outputs.check_outputs([("--render", str(tmp_path / "alias" / "x.png"))], roots=[("the dataset root", str(root))])
