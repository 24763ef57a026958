"""The hostile-input table of the datasets and frames: ground-truth rows of every wrong
shape, gaps and duplicates in frame numbering, odd file names and extensions, meta.json schema
violations, frame-range tables that are missing or malformed, unreadable trees, and paths with glob
characters; also the well-behaved variants that must keep working (code 0).

Each row runs `jaxstaple.cli.main` in this process (tests/hostile/_hostile.py). The commands are chosen so
that nothing is compiled: `report` (its dataset loads before anything else; the failing rows hold
one sequence, so the one-line error carries the loader's message), `export --to pysot` for the rows
that must load (cheap: no plots; `report --highlight NOSUCH` where --ranges is needed: it stops after
the dataset loaded and the results were scored, before the plots), `track` on 4x4 frames (refused by the library's frame check
before any compile, which proves the frames were found) and `eval` on 4x4 frames (refused per
sequence before tracking). Video truncation and frame order are checked on `frames.open_source`
directly (a `track` through them would compile).
"""
from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import typing

import cv2
import numpy as np
import pytest
from _hostile import Case, case_ids, run_case

from jaxstaple.datasets import load_dataset
from jaxstaple.io import frames as frames_mod
from jaxstaple.scoring import results

AS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
ROOT_SKIP = "running as root: chmod does not stop root from reading (the simulated-permission rows cover it)"

_JPG = cv2.imencode(".jpg", np.full((16, 16, 3), 90, np.uint8))[1].tobytes()
_JPG4 = cv2.imencode(".jpg", np.full((4, 4, 3), 90, np.uint8))[1].tobytes()
_PNG = cv2.imencode(".png", np.full((16, 16, 3), 90, np.uint8))[1].tobytes()
_WEBP = cv2.imencode(".webp", np.full((16, 16, 3), 90, np.uint8))[1].tobytes()

# a process-wide monkeypatch the simulated-permission setups use (set by the test for its row)
_PATCH: list = []


def numbered(first: int, last: int, digits: int = 4, ext: str = ".jpg", prefix: str = "") -> list[str]:
    return [f"{prefix}{i:0{digits}d}{ext}" for i in range(first, last + 1)]


def rows(n: int = 12) -> str:
    """n distinct x,y,w,h rows (x grows by 1 a frame, so a misalignment shows)."""
    return "".join(f"{10 + i},20,30,40\n" for i in range(n))


def _frame_bytes(name: str) -> bytes:
    suffix = pathlib.Path(name).suffix.lower()
    return {".png": _PNG, ".webp": _WEBP}.get(suffix, _JPG)


def write_seq(folder: pathlib.Path, *, gt: str | bytes | None = None, frames=None, meta=None,
              gt_name: str = "groundtruth.txt", img: str | None = "img") -> pathlib.Path:
    """One sequence folder: frames (names; default 0001..0012.jpg, 16x16) in folder/img (or the
    folder itself with img=None), the ground truth (default `rows()`) and meta.json (a dict is dumped,
    a str or bytes written as is)."""
    frame_dir = folder / img if img else folder
    frame_dir.mkdir(parents=True, exist_ok=True)
    for name in numbered(1, 12) if frames is None else frames:
        (frame_dir / name).write_bytes(_frame_bytes(name))
    gt = rows() if gt is None else gt
    (folder / gt_name).write_bytes(gt.encode() if isinstance(gt, str) else gt)
    if meta is not None:
        data = json.dumps(meta) if isinstance(meta, (dict, list, int)) else meta
        (folder / "meta.json").write_bytes(data.encode() if isinstance(data, str) else data)
    return folder


def tree(root_name: str = "data", then=None, **seq):
    """setup: ROOT (tmp/<root_name>) holding one folder-format sequence 'seq' (`write_seq(**seq)`), an
    empty OUT; `then(ctx)` may change the tree further (and add names to ctx)."""
    def setup(tmp: pathlib.Path) -> dict:
        root = tmp / root_name
        write_seq(root / "seq", **seq)
        (tmp / "out").mkdir()
        ctx = {"root": root, "out": tmp / "out", "seq": root / "seq", "tmp": tmp}
        if then is not None:
            ctx.update(then(ctx) or {})
        return ctx
    return setup


def loads(setup, expect=None):
    """setup for a row that must load: `setup`, then the loaded sequences' ground truth written as the
    results of tracker 't' (so `export` has something to export). expect(seqs) asserts what loaded."""
    def wrapped(tmp: pathlib.Path) -> dict:
        ctx = setup(tmp)
        seqs, failures = load_dataset(ctx["root"], ctx.get("format", "auto"), ranges=ctx.get("ranges"))
        assert not failures and seqs, failures
        if expect is not None:
            expect(seqs)
        for s in seqs:
            results.write_result(ctx["out"], "t", s, s.gt_xywh, np.full(s.num_frames, 0.01))
        return ctx
    return wrapped


REPORT = ["report", "{out}", "--root", "{root}"]
REPORT_FMT = ["report", "{out}", "--root", "{root}", "--format", "{format}"]
RANGES = ["report", "{out}", "--root", "{root}", "--ranges", "{ranges}"]
# report stops at --highlight after loading and scoring, before its plots (about 6 s a run on 2 busy cores):
# the rows that must load under --ranges use it, with the loaded sequences checked by `loads`
RANGES_LOADED = RANGES + ["--highlight", "nosuch"]
LOADED = r"--highlight: unknown tracker 'nosuch' \(trackers: t\)"
EXPORT = ["export", "{out}", "--to", "pysot", "--root", "{root}", "--dest", "{tmp}/dest"]
EXPORT_FMT = ["export", "{out}", "--to", "pysot", "--root", "{root}", "--dest", "{tmp}/dest", "--format", "{format}"]


def gt_bad(case_id: str, gt, says: str, **kw) -> Case:
    """A folder sequence whose groundtruth.txt is `gt`: report refuses it with `says`."""
    return Case(case_id, REPORT, 2, says, tree(gt=gt, **kw))


def first_box(*box, frames=None):
    """expect: one sequence whose first box is `box` (and, when given, whose frame file names are `frames`)."""
    def expect(seqs):
        assert len(seqs) == 1
        np.testing.assert_array_equal(seqs[0].gt_xywh[0], box)
        if frames is not None:
            assert [pathlib.Path(p).name for p in seqs[0].frame_paths] == frames
    return expect


def gt_ok(case_id: str, gt, box=(10, 20, 30, 40), **kw) -> Case:
    """A folder sequence whose groundtruth.txt is `gt` loads with first box `box` (exported: code 0)."""
    return Case(case_id, EXPORT, 0, None, loads(tree(gt=gt, **kw), first_box(*box)))


def nan_row(index: int):
    def expect(seqs):
        assert np.isnan(seqs[0].gt_xywh[index]).all() and not np.isnan(seqs[0].gt_xywh[0]).any()
    return expect


# ----------------------------------------------------------------------------- 1. ground-truth rows

def _gt_folder(ctx):
    (ctx["seq"] / "groundtruth.txt").unlink()
    (ctx["seq"] / "groundtruth.txt").mkdir()



GT_ROWS = [
    gt_bad("gt-6-values-mot", "1,1,10,10,20,20\n" + rows(11), r"groundtruth\.txt: line 1 has 6 values.*MOT"),
    gt_bad("gt-6-values-line-3", rows(2) + "3,1,10,10,20,20\n" + rows(9), r"groundtruth\.txt: line 3 has 6 values"),
    gt_bad("gt-10-values-mot", "1,1,10,10,20,20,1,-1,-1,-1\n" + rows(11), r"line 1 has 10 values"),
    gt_bad("gt-3-values", "10,20,30\n" + rows(11), r"groundtruth\.txt: line 1 has 3 values"),
    gt_bad("gt-5-values", "10,20,30,40,1\n" + rows(11), r"line 1 has 5 values"),
    gt_bad("gt-7-values", "10,20,30,40,1,2,3\n" + rows(11), r"line 1 has 7 values"),
    gt_bad("gt-1-value", "10\n" + rows(11), r"line 1 has 1 values"),
    gt_bad("gt-comma-decimals-semicolons", "51,5;47,0;25,0;62,0\n" + rows(11),
           r"groundtruth\.txt: line 1: both ',' and ';'.*comma decimals"),
    gt_bad("gt-comma-decimals-spaces", "51,5 47,0 25,0 62,0\n" + rows(11),
           r"groundtruth\.txt: line 1: 8 values separated by both commas and spaces"),
    gt_bad("gt-comma-decimals-tabs", "51,5\t47,0\t25,0\t62,0\n" + rows(11), r"line 1: 8 values separated by both"),
    gt_bad("gt-comma-decimals-later-line", rows(4) + "51,5;47,0;25,0;62,0\n" + rows(7), r"line 5: both ',' and ';'"),
    gt_bad("gt-mixed-comma-semicolon", "10,20;30,40\n" + rows(11), r"line 1: both ',' and ';'"),
    gt_bad("gt-empty-value", "10,,20,30,40\n" + rows(11), r"line 1: value 2 is empty"),
    gt_bad("gt-leading-separator", ",10,20,30,40\n" + rows(11), r"line 1: value 1 is empty"),
    gt_bad("gt-two-trailing-separators", "10,20,30,40,,\n" + rows(11), r"line 1: value 5 is empty"),
    gt_bad("gt-blank-line-in-the-middle", rows(5) + "\n" + rows(7), r"groundtruth\.txt: line 6 is empty"),
    gt_bad("gt-whitespace-line-in-the-middle", rows(5) + " \t \n" + rows(7), r"line 6 is empty"),
    gt_bad("gt-inf", rows(3) + "inf,20,30,40\n" + rows(8), r"line 4: infinite value"),
    gt_bad("gt-1e999", rows(3) + "1e999,20,30,40\n" + rows(8), r"line 4: infinite value"),
    gt_bad("gt-negative-width", rows(3) + "10,20,-30,40\n" + rows(8), r"line 4: negative width or height"),
    gt_bad("gt-negative-height", rows(6) + "10,20,30,-0.5\n" + rows(5), r"line 7: negative width or height"),
    gt_bad("gt-first-box-nan", "NaN,NaN,NaN,NaN\n" + rows(11), r"line 1: the first box .* is NaN"),
    gt_bad("gt-first-box-zero", "0,0,0,0\n" + rows(11), r"line 1: the first box .* has no area"),
    gt_bad("gt-words", rows(2) + "ten,20,30,40\n" + rows(9), r"line 3: cannot parse"),
    gt_bad("gt-underscore-number", "1_0,20,30,40\n" + rows(11), r"line 1: cannot parse"),
    gt_bad("gt-arabic-digits", "\u0661\u0660,20,30,40\n" + rows(11), r"line 1: cannot parse"),
    gt_bad("gt-hex-number", "0x10,20,30,40\n" + rows(11), r"line 1: cannot parse"),
    gt_bad("gt-not-utf8", rows(2).encode() + b"1\xff,2,3,4\n" + rows(9).encode(), r"line 3: not UTF-8"),
    gt_bad("gt-empty-file", "", r"groundtruth\.txt holds no boxes"),
    gt_bad("gt-only-blank-lines", "\n\n\n", r"groundtruth\.txt holds no boxes"),
    gt_bad("gt-huge-file", rows(20000), r"fewer frames than boxes \(12 images .*20000 boxes\)"),
    gt_bad("gt-more-rows-than-frames", rows(13), r"fewer frames than boxes"),
    Case("gt-missing", REPORT + ["--format", "folder"], 2, r"missing file .*seq/groundtruth\.txt",
         tree(then=lambda c: (c["seq"] / "groundtruth.txt").unlink())),
    Case("gt-is-a-folder", REPORT + ["--format", "folder"], 2, r"seq/groundtruth\.txt is a folder",
         tree(then=_gt_folder)),
    gt_ok("gt-commas", rows()),
    gt_ok("gt-semicolons", "10;20;30;40\n" + rows(11)),
    gt_ok("gt-tabs", "10\t20\t30\t40\n" + rows(11)),
    gt_ok("gt-spaces", "10 20 30 40\n" + rows(11)),
    gt_ok("gt-comma-and-spaces", "10, 20, 30, 40\n" + rows(11)),
    gt_ok("gt-otb-comma-and-tab", "10,20\t30, 40\n" + rows(11)),     # OTB files mix them
    gt_ok("gt-semicolon-and-tab", "10;20\t30; 40\n" + rows(11)),
    gt_ok("gt-trailing-comma", "10,20,30,40,\n" + rows(11)),
    gt_ok("gt-trailing-semicolon", "10;20;30;40;\n" + rows(11)),
    gt_ok("gt-decimals", "10.5,20.25,30,40\n" + rows(11), box=(10.5, 20.25, 30, 40)),
    gt_ok("gt-exponent", "1e1,2.0E1,30,40\n" + rows(11)),
    gt_ok("gt-trailing-blank-lines", rows() + "\n\n  \n"),
    gt_ok("gt-bom", "\ufeff" + rows()),
    gt_ok("gt-crlf", rows().replace("\n", "\r\n")),
    gt_ok("gt-bom-crlf", "\ufeff" + rows().replace("\n", "\r\n")),
    gt_ok("gt-no-final-newline", rows().rstrip("\n")),
    gt_ok("gt-fewer-rows-than-frames", rows(10)),
    Case("gt-nan-row-kept", EXPORT, 0, None, loads(tree(gt=rows(4) + "NaN,NaN,NaN,NaN\n" + rows(7)), nan_row(4))),
    Case("gt-partial-nan-row", EXPORT, 0, None, loads(tree(gt=rows(4) + "10,nan,30,40\n" + rows(7)), nan_row(4))),
    Case("gt-zero-box-later", EXPORT, 0, None, loads(tree(gt=rows(4) + "0,0,0,0\n" + rows(7)))),  # LaSOT's absent frames
    gt_ok("gt-polygon-8-values", "10,20,40,20,40,60,10,60\n" + rows(11)),        # min/max box of a polygon
    gt_ok("gt-polygon-rotated", "25,20,40,40,25,60,10,40\n" + rows(11)),
]


def vot_tree(gt):
    """setup: a VOT tree (ROOT/seq/color/00000001.jpg.., groundtruth.txt) with format=vot."""
    def setup(tmp):
        root = tmp / "data"
        write_seq(root / "seq", gt=gt, frames=numbered(1, 12, 8), img="color")
        (tmp / "out").mkdir()
        return {"root": root, "out": tmp / "out", "format": "vot"}
    return setup


def otb_tree(gt=None, frames=None):
    """setup: an OTB tree (ROOT/Couple/img/0001.jpg.., groundtruth_rect.txt) with format=otb."""
    def setup(tmp):
        root = tmp / "data"
        write_seq(root / "Couple", gt=gt, frames=frames, gt_name="groundtruth_rect.txt")
        (tmp / "out").mkdir()
        return {"root": root, "out": tmp / "out", "format": "otb"}
    return setup


VOT_OTB = [
    Case("vot-polygon", EXPORT_FMT, 0, None,
         loads(vot_tree("10,20,40,20,40,60,10,60\n" + rows(11)), first_box(10, 20, 30, 40))),
    Case("vot-4-values", EXPORT_FMT, 0, None, loads(vot_tree(rows()), first_box(10, 20, 30, 40))),
    Case("vot-polygon-nan-row", EXPORT_FMT, 0, None, loads(vot_tree(
        "10,20,40,20,40,60,10,60\n" + rows(4) + "NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n" + rows(6)), nan_row(5))),
    Case("vot-mask-rows", REPORT_FMT, 2, r"VOT mask annotations .* are not supported", vot_tree("m1,2,3,4\n" + rows(11))),
    Case("vot-ranges", RANGES_LOADED + ["--format", "vot"], 2, LOADED, loads(
        lambda tmp: {**vot_tree(rows(10))(tmp), "ranges": _ranges_file("r.csv", "seq,3,12\n")({"tmp": tmp})["ranges"]},
        first_box(10, 20, 30, 40, frames=numbered(3, 12, 8)))),
    Case("vot-polygon-6-values", REPORT_FMT, 2, r"line 1 has 6 values, expected 4 .* or 8",
         vot_tree("10,20,40,20,40,60\n" + rows(11))),
    Case("vot-polygon-10-values", REPORT_FMT, 2, r"line 1 has 10 values",
         vot_tree("10,20,40,20,40,60,10,60,1,1\n" + rows(11))),
    Case("vot-comma-decimals-8-tokens", REPORT_FMT, 2, r"line 1: 8 values separated by both",
         vot_tree("51,5 47,0 25,0 62,0\n" + rows(11))),
    Case("otb-comma-decimals", REPORT_FMT, 2, r"groundtruth_rect\.txt: line 1",
         otb_tree("51,5;47,0;25,0;62,0\n" + rows(11))),
    Case("otb-8-values", REPORT_FMT, 2, r"line 1 has 8 values, expected 4 values",
         otb_tree("10,20,40,20,40,60,10,60\n" + rows(11))),
    Case("otb-tabs", EXPORT_FMT, 0, None, loads(otb_tree("10\t20\t30\t40\n" + rows(11)), first_box(9, 19, 30, 40))),
    Case("otb-gap", REPORT_FMT, 2, r"frame 0005\.jpg is missing",
         otb_tree(rows(11), numbered(1, 4) + numbered(6, 12))),
]

# ----------------------------------------------------------------------------- 2. frame numbering

GAP = numbered(1, 4) + numbered(6, 12)


def frames_ok(case_id: str, frames, gt=None, names=None) -> Case:
    """A folder sequence with these frame files loads, paired with the frames `names` (in order)."""
    return Case(case_id, EXPORT, 0, None, loads(tree(frames=frames, gt=gt),
                                                first_box(10, 20, 30, 40, frames=names)))


def _symlinked_frames(ctx):
    store = ctx["tmp"] / "store"
    store.mkdir()
    for p in sorted((ctx["seq"] / "img").iterdir()):
        target = store / p.name
        p.rename(target)
        p.symlink_to(target)


def _symlinked_img(ctx):
    img = ctx["seq"] / "img"
    img.rename(ctx["tmp"] / "elsewhere")
    img.symlink_to(ctx["tmp"] / "elsewhere", target_is_directory=True)


def _broken_link(ctx):
    p = ctx["seq"] / "img" / "0005.jpg"
    p.unlink()
    p.symlink_to(ctx["tmp"] / "gone.jpg")


def _ranges_file(name: str, text: str):
    def then(ctx):
        path = ctx["tmp"] / name
        path.write_text(text)
        return {"ranges": path}
    return then


FRAMES = [
    Case("gap-in-the-middle", REPORT, 2, r"seq/groundtruth\.txt .*frame 0005\.jpg is missing.*0004\.jpg to 0006\.jpg",
         tree(frames=GAP, gt=rows(11))),
    Case("gap-more-frames-than-rows", REPORT, 2, r"frame 0005\.jpg is missing", tree(frames=GAP, gt=rows(10))),
    Case("gap-two-frames", REPORT, 2, r"frame 0003\.jpg is missing",
         tree(frames=numbered(1, 2) + numbered(4, 7) + numbered(9, 14), gt=rows(12))),
    Case("gap-several-in-a-row", REPORT, 2, r"frame 0005\.jpg is missing",
         tree(frames=numbered(1, 4) + numbered(9, 16), gt=rows(12))),
    Case("gap-at-the-end", REPORT, 2, r"fewer frames than boxes \(11 images", tree(frames=numbered(1, 11), gt=rows(12))),
    Case("gap-after-the-used-frames", EXPORT, 0, None,    # frames beyond the ground truth are not paired
         loads(tree(frames=numbered(1, 10) + numbered(14, 15), gt=rows(10)))),
    frames_ok("gap-at-the-start-is-an-offset", numbered(303, 314, 6), names=numbered(303, 314, 6)),  # UAV123 sub-sequence
    Case("gap-in-an-offset-sequence", REPORT, 2, r"frame 000310\.jpg is missing",
         tree(frames=numbered(303, 309, 6) + numbered(311, 316, 6), gt=rows(12))),
    Case("gap-prefixed-names", REPORT, 2, r"frame img00005\.jpg is missing",
         tree(frames=numbered(1, 4, 5, prefix="img") + numbered(6, 12, 5, prefix="img"), gt=rows(11))),
    Case("duplicate-frame-jpg-png", REPORT, 2, r"two files for frame 3 \(0003\.jpg, 0003\.png\)",
         tree(frames=numbered(1, 12) + ["0003.png"])),
    Case("duplicate-frame-padding", REPORT, 2, r"two files for frame 3",
         tree(frames=numbered(1, 12) + ["3.jpg"])),
    Case("duplicate-frame-copy", REPORT, 2, r"two files for frame 2",
         tree(frames=numbered(1, 12) + ["0002 copy.jpg"])),
    Case("two-numbering-series", REPORT, 2, r"frame numbers go back from left0006\.jpg to right0001\.jpg",
         tree(frames=numbered(1, 6, prefix="left") + numbered(1, 6, prefix="right"))),
    Case("stray-unnumbered-image", REPORT, 2, r"cover\.jpg has no frame number",
         tree(frames=numbered(1, 12, prefix="img") + ["cover.jpg"])),
    frames_ok("frames-mixed-extensions", numbered(1, 6) + numbered(7, 12, ext=".png"),
              names=numbered(1, 6) + numbered(7, 12, ext=".png")),
    frames_ok("frames-uppercase-extension", numbered(1, 12, ext=".JPG"), names=numbered(1, 12, ext=".JPG")),
    frames_ok("frames-jpeg-extension", numbered(1, 12, ext=".jpeg")),
    frames_ok("frames-webp", numbered(1, 12, ext=".webp"), names=numbered(1, 12, ext=".webp")),
    frames_ok("frames-webp-uppercase", numbered(1, 12, ext=".WEBP")),
    frames_ok("frames-non-image-files-ignored", numbered(1, 12) + ["Thumbs.db", "notes.txt", "0013.txt"],
              names=numbered(1, 12)),
    Case("frame-replaced-by-non-image", REPORT, 2, r"frame 0005\.jpg is missing",
         tree(frames=numbered(1, 4) + ["0005.txt"] + numbered(6, 12))),
    frames_ok("frames-hidden-appledouble", numbered(1, 12) + numbered(1, 12, prefix="._"), names=numbered(1, 12)),
    frames_ok("frames-hidden-file-sorting-first", numbered(1, 12, prefix="img") + [".img0000.jpg"],
              names=numbered(1, 12, prefix="img")),
    frames_ok("frames-unpadded-natural-order", [f"{i}.jpg" for i in range(1, 13)],
              names=[f"{i}.jpg" for i in range(1, 13)]),
    frames_ok("frames-unnumbered", [f"{c}.jpg" for c in "abcdefghijkl"], names=[f"{c}.jpg" for c in "abcdefghijkl"]),
    frames_ok("frames-stride-2", [f"{i:04d}.jpg" for i in range(2, 26, 2)]),      # a subsampled copy
    Case("frames-symlinked", EXPORT, 0, None, loads(tree(then=_symlinked_frames))),
    Case("frames-symlinked-folder", EXPORT, 0, None, loads(tree(then=_symlinked_img))),
    Case("frame-broken-symlink", REPORT, 2, r"frame .*0005\.jpg is a broken symbolic link", tree(then=_broken_link)),
    Case("frames-none", REPORT, 2, r"fewer frames than boxes \(0 images", tree(frames=[])),
    Case("gap-followed-by-ranges", RANGES_LOADED, 2, LOADED,          # the table says the sequence is frames 6..12
         loads(tree(frames=GAP, gt=rows(7), then=_ranges_file("r.csv", "seq,6,12\n")),
               first_box(10, 20, 30, 40, frames=numbered(6, 12)))),
    Case("ranges-start-frame-missing", RANGES, 2, r"frame 0001\.jpg .* is missing",
         tree(frames=numbered(2, 13), then=_ranges_file("r.csv", "seq,1,12\n"))),
    Case("ranges-gap-inside-the-range", RANGES, 2, r"frames 1\.\.12 give 11 images",
         tree(frames=GAP + ["0013.jpg"], then=_ranges_file("r.csv", "seq,1,12\n"))),
]


def uav_gap(tmp):
    """A UAV123 tree whose video folder lacks frame 000005 (the sequence needs frames 1..12)."""
    root = tmp / "UAV123"
    video = root / "data_seq" / "UAV123" / "car1"
    video.mkdir(parents=True)
    for name in numbered(1, 4, 6) + numbered(6, 13, 6):
        (video / name).write_bytes(_JPG)
    (root / "anno" / "UAV123").mkdir(parents=True)
    (root / "anno" / "UAV123" / "car1.txt").write_text(rows(12))
    (tmp / "out").mkdir()
    return {"root": root, "out": tmp / "out"}


def got10k_gap(tmp):
    """A GOT-10k split whose sequence lacks frame 00000005."""
    root = tmp / "val"
    seq = root / "GOT-10k_Val_000001"
    write_seq(seq, frames=numbered(1, 4, 8) + numbered(6, 13, 8), img=None)
    (seq / "absence.label").write_text("0\n" * 12)
    (tmp / "out").mkdir()
    return {"root": root, "out": tmp / "out"}


OTHER_LAYOUTS = [
    Case("uav123-gap", REPORT, 2, r"frame 000005\.jpg is missing", uav_gap),
    Case("got10k-gap", REPORT, 2, r"frame 00000005\.jpg is missing", got10k_gap),
]

# ----------------------------------------------------------------------------- 13. meta.json


def meta_bad(case_id: str, meta, says: str) -> Case:
    return Case(case_id, REPORT, 2, r"seq/meta\.json: " + says, tree(meta=meta))


def attributes(*codes):
    def expect(seqs):
        assert seqs[0].attributes == codes
    return expect


META = [
    meta_bad("meta-derived-number", {"dataset": "OTB100", "derived": 7}, r"field 'derived' must be an object"),
    meta_bad("meta-derived-list", {"derived": ["FM"]}, r"field 'derived' must be an object"),
    meta_bad("meta-derived-string", {"derived": "FM"}, r"field 'derived' must be an object"),
    meta_bad("meta-derived-tags-string", {"derived": {"derived_tags": "FM"}},
             r"field 'derived\.derived_tags' must be a list of strings.*a string \('FM'\)"),
    meta_bad("meta-derived-tags-numbers", {"derived": {"derived_tags": [1, 2]}}, r"field 'derived\.derived_tags'"),
    meta_bad("meta-derived-tags-object", {"derived": {"derived_tags": {"FM": 1}}}, r"field 'derived\.derived_tags'"),
    meta_bad("meta-derived-tags-nested-list", {"derived": {"derived_tags": [["FM"]]}}, r"field 'derived\.derived_tags'"),
    meta_bad("meta-dataset-number", {"dataset": 7}, r"field 'dataset' must be a string.*a number \(7\)"),
    meta_bad("meta-dataset-list", {"dataset": ["OTB100"]}, r"field 'dataset' must be a string"),
    meta_bad("meta-dataset-boolean", {"dataset": True}, r"field 'dataset'.*a boolean"),
    meta_bad("meta-dataset-object", {"dataset": {"name": "OTB100"}}, r"field 'dataset'.*an object"),
    meta_bad("meta-official-number", {"official_attributes": 3}, r"field 'official_attributes'"),
    meta_bad("meta-official-numbers", {"official_attributes": [1, 2]}, r"field 'official_attributes'"),
    meta_bad("meta-official-object", {"official_attributes": {"SV": 1}}, r"field 'official_attributes'"),
    meta_bad("meta-not-an-object", ["OTB100"], r"expected a JSON object, got a list"),
    meta_bad("meta-a-number", 7, r"expected a JSON object, got a number"),
    meta_bad("meta-invalid-json", '{"dataset": "OTB100",}', r"line 1: not valid JSON"),
    meta_bad("meta-truncated-json", '{"dataset": "OT', r"line 1: not valid JSON"),
    meta_bad("meta-not-utf8", b'{"dataset": "\xff"}', r"line 1: not UTF-8"),
    Case("meta-null-fields", EXPORT, 0, None, loads(
        tree(meta={"dataset": None, "official_attributes": None, "derived": None}), attributes())),
    Case("meta-derived-tags-null", EXPORT, 0, None, loads(tree(meta={"derived": {"derived_tags": None}}), attributes())),
    Case("meta-empty-object", EXPORT, 0, None, loads(tree(meta={}), first_box(10, 20, 30, 40))),
    Case("meta-extra-fields", EXPORT, 0, None, loads(tree(meta={"dataset": "VOT", "n_frames": "twelve", "x": [1]}))),
    Case("meta-derived-tags", EXPORT, 0, None, loads(
        tree(meta={"derived": {"derived_tags": ["FM", "FOC/OV(NaN rows)"], "n_fast": 3}}), attributes("FM", "FOC/OV"))),
    Case("meta-official-string", EXPORT, 0, None, loads(
        tree(meta={"dataset": "OTB100", "official_attributes": "SV, FM  (official)", "derived": {"derived_tags": ["LR"]}}),
        attributes("SV", "FM"))),
    Case("meta-official-list", EXPORT, 0, None, loads(tree(meta={"official_attributes": ["SV", "OCC"]}),
                                                      attributes("SV", "OCC"))),
    Case("meta-one-based-dataset", EXPORT, 0, None, loads(tree(meta={"dataset": "UAV123_10fps"}), first_box(9, 19, 30, 40))),
    Case("meta-bom", EXPORT, 0, None, loads(tree(meta="\ufeff" + json.dumps({"dataset": "OTB100"})),
                                            first_box(9, 19, 30, 40))),
]

# ----------------------------------------------------------------------------- 21. frame-range tables


def ranges_case(case_id: str, name: str, text: str, code: int, says: str | None, **seq) -> Case:
    """report --ranges TABLE (tmp/<name> holding `text`) on a folder sequence."""
    return Case(case_id, RANGES, code, says, tree(then=_ranges_file(name, text), **seq))


def _ranges_dir(ctx):
    (ctx["tmp"] / "ranges").mkdir()
    return {"ranges": ctx["tmp"] / "ranges"}


def _ranges_missing(ctx):
    return {"ranges": ctx["tmp"] / "nosuch.csv"}


def _got10k_with_ranges(tmp):
    ctx = got10k_gap(tmp)
    seq = ctx["root"] / "GOT-10k_Val_000001"
    (seq / "00000005.jpg").write_bytes(_JPG)
    (tmp / "r.csv").write_text("GOT-10k_Val_000001,1,12\n")
    return {**ctx, "ranges": tmp / "r.csv"}


def _ranges_bytes(data: bytes):
    def then(ctx):
        (ctx["tmp"] / "r.csv").write_bytes(data)
        return {"ranges": ctx["tmp"] / "r.csv"}
    return then


def _ranges_unreadable(ctx):
    path = ctx["tmp"] / "r.csv"
    path.write_text("seq,1,12\n")
    path.chmod(0)
    return {"ranges": path}


RANGE_TABLES = [
    Case("ranges-missing-file", RANGES, 2, r"missing frame-range table .*nosuch\.csv", tree(then=_ranges_missing)),
    Case("ranges-a-folder", RANGES, 2, r"frame-range table .*ranges is a folder", tree(then=_ranges_dir)),
    ranges_case("ranges-invalid-json", "r.json", '{"seq": {"start_frame": 1,}}', 2, r"r\.json: line 1: not valid JSON"),
    ranges_case("ranges-json-not-object", "r.json", "[1, 2]", 2, r"r\.json: expected a JSON object"),
    ranges_case("ranges-json-no-start", "r.json", '{"seq": {"end_frame": 12}}', 2, r"entry 'seq' has no start_frame"),
    ranges_case("ranges-json-float-start", "r.json", '{"seq": {"start_frame": 2.7, "end_frame": 12}}', 2,
                r"entry 'seq': start/end frames must be integers, got 2\.7"),
    ranges_case("ranges-json-boolean-start", "r.json", '{"seq": {"start_frame": true, "end_frame": 12}}', 2,
                r"must be integers, got True"),
    ranges_case("ranges-json-string-start", "r.json", '{"seq": {"start_frame": "one", "end_frame": 12}}', 2,
                r"must be integers"),
    ranges_case("ranges-negative-start", "r.csv", "seq,-3,8\n", 2, r"r\.csv: line 1: frame numbers cannot be negative"),
    ranges_case("ranges-end-before-start", "r.csv", "seq,12,1\n", 2, r"line 1: the end frame 1 comes before the start"),
    ranges_case("ranges-csv-wrong-count", "r.csv", "seq,1\n", 2, r"r\.csv: line 1: expected 'name,start,end'"),
    ranges_case("ranges-csv-first-row-bad-number", "r.csv", "seq,1.5,12\n", 2, r"line 1: start/end frames must be integers"),
    ranges_case("ranges-csv-later-row-bad-number", "r.csv", "name,start,end\nseq,1,x12\n", 2, r"line 2: start/end frames"),
    ranges_case("ranges-bad-name", "r.csv", "../x,1,12\n", 2, r"not a usable sequence name"),
    ranges_case("ranges-matlab-no-entries", "configSeqs.m", "seqs = {};\n", 2, r"configSeqs\.m: no struct"),
    ranges_case("ranges-empty-csv", "r.csv", "# nothing\n", 2, r"frame-range table .*r\.csv holds no entries"),
    Case("ranges-not-utf8", RANGES, 2, r"r\.csv: line 2: not UTF-8", tree(then=_ranges_bytes(b"seq,1,12\n\xff\n"))),
    ranges_case("ranges-out-of-range", "r.csv", "seq,100,111\n", 2,
                r"frames 100\.\.111 from .*r\.csv: line 1\): frames 100\.\.111 give 0 images"),
    ranges_case("ranges-too-short", "r.csv", "seq,1,6\n", 2, r"frames 1\.\.6 give 6 images but the ground truth has 12"),
    Case("ranges-format-takes-none", ["report", "{out}", "--root", "{root}", "--ranges", "{ranges}"], 2,
         r"the got10k format takes none", _got10k_with_ranges),
    Case("ranges-otb-missing-file", REPORT_FMT + ["--ranges", "{tmp}/nosuch.csv"], 2, r"missing frame-range table",
         otb_tree()),
    Case("ranges-csv", RANGES, 0, None, loads(tree(then=_ranges_file("r.csv", "name,start,end\nseq,1,12\nother,5,9\n")))),
    Case("ranges-json", RANGES_LOADED, 2, LOADED,
         loads(tree(then=_ranges_file("r.json", '{"seq": {"start_frame": 1, "end_frame": 12}}')))),
    Case("ranges-json-integral-float", RANGES_LOADED, 2, LOADED,
         loads(tree(then=_ranges_file("r.json", '{"seq": {"start_frame": 1.0, "end_frame": 12}}')))),
    Case("ranges-matlab", RANGES_LOADED, 2, LOADED, loads(tree(then=_ranges_file(
        "configSeqs.m", "seqs={struct('name','seq','path','x','startFrame',1,'endFrame',12)};\n")))),
    Case("ranges-later-start", RANGES_LOADED, 2, LOADED,     # 12 rows placed at frames 3..14 of a 14-frame folder
         loads(tree(frames=numbered(1, 14), then=_ranges_file("r.csv", "seq,3,14\n")),
               first_box(10, 20, 30, 40, frames=numbered(3, 14)))),
]
RANGE_TABLES.append(Case("ranges-unreadable", RANGES, 2, r"cannot read frame-range table .*Permission denied",
                         tree(then=_ranges_unreadable)))

# ----------------------------------------------------------------------------- 19. unreadable trees, odd roots


def _deny(path_of, method: str = "scandir"):
    """then: make reading one folder raise PermissionError (os.scandir / Path.iterdir on it), as a
    chmod 000 folder would for a user who is not root (root reads everything)."""
    def then(ctx):
        target = pathlib.Path(path_of(ctx))
        monkeypatch = _PATCH[0]
        if method == "scandir":
            real = os.scandir

            def scandir(path="."):
                if pathlib.Path(path) == target:
                    raise PermissionError(13, "Permission denied", str(path))
                return real(path)
            monkeypatch.setattr(os, "scandir", scandir)
        real_iterdir = pathlib.Path.iterdir

        def iterdir(self):
            if self == target:
                raise PermissionError(13, "Permission denied", str(self))
            return real_iterdir(self)
        monkeypatch.setattr(pathlib.Path, "iterdir", iterdir)
    return then


def _chmod(path_of, mode=0):
    def then(ctx):
        pathlib.Path(path_of(ctx)).chmod(mode)
    return then


ROOTS = [
    Case("root-unreadable-simulated", REPORT, 2, r"cannot read dataset root .*data: Permission denied",
         tree(then=_deny(lambda c: c["root"]))),
    Case("root-unlistable-by-detection-simulated", REPORT, 2,
         r"cannot detect the dataset format of .*data: cannot read .*data: Permission denied",
         tree(then=_deny(lambda c: c["root"], method="iterdir"))),
    Case("img-folder-unreadable-simulated", REPORT, 2, r"cannot read frame folder .*seq/img: Permission denied",
         tree(then=_deny(lambda c: c["seq"] / "img", method="iterdir"))),
    Case("root-missing", ["report", "{out}", "--root", "{tmp}/nosuch"], 2, r"nosuch does not exist", tree()),
    Case("root-is-a-file", ["report", "{out}", "--root", "{seq}/groundtruth.txt"], 2, r"groundtruth\.txt does not exist",
         tree()),
    Case("root-empty", REPORT, 2, r"cannot detect the dataset format", tree(then=lambda c: shutil.rmtree(c["seq"]))),
    Case("root-with-brackets", EXPORT, 0, None, loads(tree(root_name="data[1]"))),
    Case("root-with-star", EXPORT, 0, None, loads(tree(root_name="data*x"))),
    Case("root-with-question-mark", EXPORT, 0, None, loads(tree(root_name="data?"))),
    Case("root-with-spaces", EXPORT, 0, None, loads(tree(root_name="my data"))),
    Case("report-well-formed", REPORT, 0, r"^$", loads(tree(meta={"dataset": "OTB100"}))),
]
for case_id, path_of in (("root-unreadable-chmod", lambda c: c["root"]),
                         ("gt-unreadable-chmod", lambda c: c["seq"] / "groundtruth.txt"),
                         ("img-unreadable-chmod", lambda c: c["seq"] / "img")):
    ROOTS.append(Case(case_id, REPORT, 2, r"Permission denied", tree(then=_chmod(path_of))))

# ----------------------------------------------------------------------------- 16-18. track and eval


def track_tree(folder: str, names=None, then=None):
    """setup: tmp/<folder> holding 4x4 frames (the library refuses them at init, before any compile:
    the message proves that `track` found the frames)."""
    def setup(tmp):
        d = tmp / folder
        d.mkdir(parents=True)
        for name in names or numbered(1, 3):
            (d / name).write_bytes(_JPG4 if not name.endswith(".webp") else cv2.imencode(
                ".webp", np.zeros((4, 4, 3), np.uint8))[1].tobytes())
        ctx = {"src": d, "tmp": tmp}
        if then is not None:
            ctx.update(then(ctx) or {})
        return ctx
    return setup


def no_output(ctx, result):
    assert not (ctx["tmp"] / "b.txt").exists()


TRACK = ["track", "{src}", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"]
TOO_SMALL = r"frame is too small \(4x4, HxW\)"     # the library's check: the frames were found


def eval_tiny(tmp):
    """A folder dataset of 4x4 frames (eval must refuse them as track and the library do)."""
    root = tmp / "data"
    folder = root / "seq" / "img"
    folder.mkdir(parents=True)
    for name in numbered(1, 4):
        (folder / name).write_bytes(_JPG4)
    (root / "seq" / "groundtruth.txt").write_text("0,0,2,2\n" * 4)
    return {"root": root, "out": tmp / "out"}


def eval_failed(ctx, result):
    """eval reports its failures on stdout (one per sequence, exit 1): the frame and the minimum."""
    assert re.search(r"staple/seq: frame .*seq/img/0001\.jpg is too small \(4x4, HxW\); need at least 8x8",
                     result.stdout), result.stdout
    assert not (ctx["out"] / "staple" / "seq.txt").exists()     # nothing tracked, no result written


TRACKS = [
    Case("track-folder-with-brackets", TRACK, 2, TOO_SMALL, track_tree("seq[1]"), check=no_output),
    Case("track-folder-with-star", TRACK, 2, TOO_SMALL, track_tree("seq*x"), check=no_output),
    Case("track-folder-with-question-mark", TRACK, 2, TOO_SMALL, track_tree("seq?"), check=no_output),
    Case("track-glob-in-bracket-folder", ["track", "{src}/*.jpg", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"], 2,
         TOO_SMALL, track_tree("seq[1]")),
    Case("track-glob", ["track", "{src}/*.jpg", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"], 2, TOO_SMALL,
         track_tree("seq")),
    Case("track-glob-no-match", ["track", "{src}/*.png", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"], 2,
         r"no images match", track_tree("seq")),
    Case("track-webp-folder", TRACK, 2, TOO_SMALL, track_tree("seq", numbered(1, 3, ext=".webp"))),
    Case("track-uppercase-extension", TRACK, 2, TOO_SMALL, track_tree("seq", numbered(1, 3, ext=".JPG"))),
    Case("track-img-subfolder", ["track", "{tmp}/seq", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"], 2, TOO_SMALL,
         track_tree("seq/img")),
    Case("track-missing-source", ["track", "{tmp}/nosuch", "--box", "1,1,2,2", "--out", "{tmp}/b.txt"], 2,
         r"nosuch: no such file or folder", track_tree("seq")),
    Case("track-empty-folder", TRACK, 2, r"folder holds no images", track_tree("seq", ["notes.txt"])),
    Case("track-broken-symlink-frame", TRACK, 2, r"0002\.jpg is a broken symbolic link", track_tree(
        "seq", then=lambda c: ((c["src"] / "0002.jpg").unlink(), (c["src"] / "0002.jpg").symlink_to(c["tmp"] / "x"))
        and None), check=no_output),
    Case("eval-frames-below-minimum", ["eval", "{root}", "--out", "{out}", "--no-progress"], 1, None, eval_tiny,
         check=eval_failed, one_line=False),
]



class _FakeOut(typing.NamedTuple):
    box_xywh: np.ndarray


class _FakeTracker:
    """Stands in for the JAX tracker (no compile): the box of frame t has x = the frame's mean grey
    level, so the boxes file shows which frame came in which order."""

    def init(self, frame, box):
        return 0

    def step(self, state, frame):
        return state, _FakeOut(np.array([float(frame.mean()), 1.0, 2.0, 2.0], np.float32))


def fake_tracker(setup):
    """setup, with jaxstaple.make_tracker replaced by `_FakeTracker` for this row."""
    def wrapped(tmp):
        import jaxstaple
        _PATCH[0].setattr(jaxstaple, "make_tracker", lambda *a, **k: _FakeTracker())
        return setup(tmp)
    return wrapped


def video_files(cut: bool):
    def setup(tmp):
        path = _video(tmp / "v.avi")
        if cut:
            data = path.read_bytes()
            path.write_bytes(data[:len(data) // 2])
        return {"src": path}
    return setup


def grey_frames(names):
    """setup: tmp/seq holding 16x16 frames, the i-th of `names` at grey level 10 * (i + 1)."""
    def setup(tmp):
        (tmp / "seq").mkdir()
        for i, name in enumerate(names):
            cv2.imwrite(str(tmp / "seq" / name), np.full((16, 16, 3), 10 * (i + 1), np.uint8))
        return {"src": tmp / "seq"}
    return setup


def boxes_x(count: int, rising: bool = True):
    """check: b.txt holds `count` boxes; with `rising`, their x (the fake tracker's grey level) rises
    frame by frame (the frames came in name order)."""
    def check(ctx, result):
        lines = (ctx["tmp"] / "b.txt").read_text().splitlines()
        assert len(lines) == count, lines
        xs = [float(line.split(",")[0]) for line in lines[1:]]
        # flat JPEG frames 10 grey levels apart: decoding moves a level by far less than 10
        assert not rising or (xs == sorted(xs) and len(set(xs)) == len(xs)), xs
    return check


VIDEO_TRACK = ["track", "{src}", "--box", "1,1,20,20", "--out", "{tmp}/b.txt"]
TRACKS += [
    Case("track-truncated-video", VIDEO_TRACK, 2, r"v\.avi ends after \d of the 10 frames its container announces",
         fake_tracker(video_files(cut=True)), check=no_output),
    Case("track-truncated-video-accepted", VIDEO_TRACK + ["--accept-damaged-frames"], 0, None,
         fake_tracker(video_files(cut=True)), check=lambda c, r: ("1 damaged frames tracked" in r.stdout) or (
             pytest.fail(r.stdout))),
    Case("track-whole-video", VIDEO_TRACK, 0, None, fake_tracker(video_files(cut=False)),
         check=boxes_x(10, rising=False)),
    Case("track-natural-frame-order", ["track", "{src}", "--box", "1,1,4,4", "--out", "{tmp}/b.txt"], 0, None,
         fake_tracker(grey_frames([f"{i}.jpg" for i in range(1, 13)])), check=boxes_x(12)),
]

CASES = GT_ROWS + VOT_OTB + FRAMES + OTHER_LAYOUTS + META + RANGE_TABLES + ROOTS + TRACKS
_CHMOD = {"ranges-unreadable", "root-unreadable-chmod", "gt-unreadable-chmod", "img-unreadable-chmod"}


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_input(case, tmp_path, monkeypatch):
    if case.id in _CHMOD and AS_ROOT:
        pytest.skip(ROOT_SKIP)
    _PATCH[:] = [monkeypatch]
    try:
        run_case(case, tmp_path)
    finally:
        _PATCH.clear()
        for p in tmp_path.rglob("*"):           # chmod rows: let pytest clean the tree up
            if not p.is_symlink():
                p.chmod(0o755)


# ----------------------------------------------------------------------------- frames.open_source directly


def _video(path: pathlib.Path, n: int = 10) -> pathlib.Path:
    rng = np.random.default_rng(0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (96, 64))
    for _ in range(n):
        writer.write(rng.integers(0, 255, (64, 96, 3), dtype=np.uint8))
    writer.release()
    return path


def test_truncated_video_is_refused(tmp_path):
    """An MJPEG AVI cut in half: cv2 reads 5 of the 10 frames its header announces and then stops
    without an error; the reader says so instead of ending quietly."""
    path = _video(tmp_path / "v.avi")
    data = path.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[:len(data) // 2])
    source = frames_mod.open_source(str(cut))
    assert source.length == 10
    read = []
    with pytest.raises(frames_mod.FrameError, match=r"cut\.avi ends after \d of the 10 frames"):
        for frame in source:
            read.append(frame)
    assert 0 < len(read) < 10
    accepted = frames_mod.open_source(str(cut), accept_damaged=True)
    assert len(list(accepted)) == len(read) and accepted.damaged == 1


def test_whole_video_reads_every_frame(tmp_path):
    source = frames_mod.open_source(str(_video(tmp_path / "v.avi")))
    assert len(list(source)) == 10 and source.damaged == 0


def test_track_lists_frames_like_the_loaders(tmp_path):
    """`track`'s folder and glob listing is the loaders': natural order (1, 2, 10, not 1, 10, 2),
    hidden files left out, .webp and upper-case extensions in."""
    # frames 1..11 unpadded (a gap such as 2 -> 10 is now refused, tests/io/test_listing.py)
    names = [f"{i}.jpg" for i in range(1, 12)] + ["12.WEBP", ".5.jpg", "notes.txt"]
    for name in names:
        (tmp_path / name).write_bytes(_JPG)
    expected = [f"{i}.jpg" for i in range(1, 12)] + ["12.WEBP"]
    assert [pathlib.Path(p).name for p in frames_mod.open_source(str(tmp_path)).paths] == expected
    globbed = frames_mod.open_source(str(tmp_path / "*.jpg")).paths
    assert [pathlib.Path(p).name for p in globbed] == expected[:11]
