"""Hostile writes (and the damaged-frame record): every command that writes goes
through the one write guard (jaxstaple.io.outputs). Each row runs a command line in-process
(tests/hostile/_hostile.py): a file of the user's where an output goes is refused and left as it was, no output
lands inside the dataset it reads, long names get short staging files, a video on a full disk is an error,
and a result tracked through damaged frames says so. `track` runs the stub tracker of conftest.py
(no compile); eval runs OpenCV's MIL baseline. Full disks are simulated by monkeypatching (CI has no root).
"""
from __future__ import annotations

import json
import os
import pathlib
import re

import cv2
import numpy as np
import pytest
from _fixtures import make_dataset, write_gt_result
from _hostile import BOX, Case, all_of, case_ids, eval_, run_case, stdout_says, write_tree

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.io import outputs
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.scoring import results

USER = "my own notes, not a result\n"
LONG_SEQ = "s" * 245                 # OUT/<tracker>/times/<seq>_time.txt is then 254 bytes: legal


@pytest.fixture(autouse=True)
def _quiet(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "opencv")
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")


# ----------------------------------------------------------------------------- trees

def with_files(ctx: dict, tmp: pathlib.Path, files: dict) -> dict:
    """`ctx` with `files` (path under tmp -> text or bytes) written, each named in ctx by its stem, and
    ctx['before']: the bytes of every file ctx names (what `kept` compares against)."""
    for rel, data in files.items():
        path = tmp / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
        ctx[pathlib.Path(rel).stem.replace(".", "_")] = path
    ctx["before"] = {k: pathlib.Path(v).read_bytes() for k, v in ctx.items()
                     if isinstance(v, pathlib.Path) and pathlib.Path(v).is_file()}
    return ctx


def scored(before=None, **files):
    """ROOT (three folder sequences alpha / beta / gamma) and OUT with a 'perfect' result for each; `files`:
    relative path under tmp -> text (or bytes) written there first, each named in ctx by its stem; `before(root)`
    changes the dataset before it is loaded and scored."""
    def setup(tmp: pathlib.Path) -> dict:
        root, out = tmp / "data", tmp / "out"
        root.mkdir()
        out.mkdir()
        make_dataset(root)
        if before is not None:
            before(root)
        seqs, _ = load_dataset(root)
        for s in seqs:
            write_gt_result(out, "perfect", s)
        ctx = {"root": root, "out": out, "frame": root / "alpha" / "img" / "00001.jpg", "dest": tmp / "dest"}
        return with_files(ctx, tmp, files)
    return setup


def runs(rename=None, truncate=None, **files):
    """_hostile's tiny tree (s1: 5 frames, s2: 4, 64x80) as {root}, OUT {out}, s1's frames {src};
    `rename` {old: new} sequence folders, `truncate` a frame (relative to root) cut to half; `files` as `scored`."""
    def setup(tmp: pathlib.Path) -> dict:
        root = write_tree(tmp / "data")
        for old, new in (rename or {}).items():
            os.rename(root / old, root / new)
        if truncate:
            data = (root / truncate).read_bytes()
            (root / truncate).write_bytes(data[:len(data) // 2])
        ctx = {"root": root, "out": tmp / "out", "src": root / "s1" / "img"}
        return with_files(ctx, tmp, files)
    return setup


def then(setup, *argv):
    """`setup`, then the command line `argv` run once (it must succeed): the state a rerun meets."""
    def both(tmp):
        ctx = {"tmp": tmp, **setup(tmp)}
        filled = [str(a).format(**{k: str(v) for k, v in ctx.items()}) for a in argv]
        assert cli.main(filled) == 0, filled
        return ctx
    return both


# ----------------------------------------------------------------------------- checks

def kept(*names):
    """A check: the files {name} hold what setup wrote (nothing of the user's replaced)."""
    def check(ctx, result):
        for name in names:
            assert pathlib.Path(ctx[name]).read_bytes() == ctx["before"][name], f"{name} was replaced"
    return check


def _label(root: pathlib.Path, label: str) -> None:
    """alpha's meta.json dataset label set to `label`."""
    meta = root / "alpha" / "meta.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "dataset": label}))


def _linked_tree(inner: str, store_as: str, out: str):
    """_hostile's tiny tree with ROOT/<inner> (a sequence or its frame folder) moved to tmp/<store_as> and linked
    back; OUT at tmp/<out>."""
    def setup(tmp: pathlib.Path) -> dict:
        ctx = runs()(tmp)
        moved = tmp / store_as
        moved.parent.mkdir(parents=True, exist_ok=True)
        os.rename(ctx["root"] / inner, moved)
        (ctx["root"] / inner).symlink_to(moved)
        return {**ctx, "out": tmp / out, "moved": moved, "store": tmp / "store"}
    return setup


def _lasot_linked_frames(tmp: pathlib.Path) -> dict:
    """A LaSOT tree of two airplane sequences (5 frames each) whose airplane-1/img (three levels below the root)
    is a link to tmp/store/frames/plots; OUT {out} = tmp/store/frames, so OUT/plots is that frame folder."""
    root, frames = tmp / "data", tmp / "store" / "frames" / "plots"
    for k, name in enumerate(("airplane-1", "airplane-2")):
        seq = root / "airplane" / name
        img = frames if k == 0 else seq / "img"
        img.mkdir(parents=True)
        synthetic = make_sequence(5, (64, 80), (16, 20), seed=k)
        for t, frame in enumerate(synthetic.frames):
            cv2.imwrite(str(img / f"{t + 1:08d}.jpg"), frame[..., ::-1])
        seq.mkdir(parents=True, exist_ok=True)
        (seq / "groundtruth.txt").write_text("".join("%d,%d,%d,%d\n" % tuple(np.round(b) + [1, 1, 0, 0])
                                                     for b in synthetic.boxes_xywh))
        for extra in ("full_occlusion.txt", "out_of_view.txt"):
            (seq / extra).write_text(",".join("0" * 5) + "\n")
    (root / "airplane" / "airplane-1" / "img").symlink_to(frames)
    return {"root": root, "out": tmp / "store" / "frames", "moved": frames}


def nothing_written_in(name):
    """A check: no file of jaxstaple's (a result, a record, a plot) under ctx[name]."""
    def check(ctx, result):
        found = [p for p in pathlib.Path(ctx[name]).rglob("*")
                 if p.suffix in (".txt", ".png", ".json", ".jsonl", ".md") and p.name != "groundtruth.txt"]
        assert not found, found
    return check


def _exported_then_changed(zip_of_mine=False):
    """`scored`, exported once (--to trackingnet into {dest}); then alpha's result in OUT moved by 1 px (a
    re-export would rewrite alpha.txt), and gamma.txt in DEST edited by the user or (`zip_of_mine`) a zip of the
    user's where --zip packs one. ctx['exported']: DEST's files after the first export, by relative path."""
    def setup(tmp):
        ctx = then(scored(), *EXPORT)(tmp)
        dest = ctx["dest"]
        ctx["exported"] = {p.relative_to(dest).as_posix(): p.read_bytes() for p in dest.rglob("*") if p.is_file()}
        seq = {s.name: s for s in load_dataset(ctx["root"])[0]}["alpha"]
        results.write_result(ctx["out"], "perfect", seq, seq.gt_xywh + [1, 0, 0, 0], np.full(seq.num_frames, 0.01))
        mine = (dest / "perfect.zip", b"my own zip") if zip_of_mine else (dest / "perfect" / "gamma.txt", USER.encode())
        mine[0].write_bytes(mine[1])
        ctx["exported"][mine[0].relative_to(dest).as_posix()] = mine[1]
        return ctx
    return setup


def dest_as_exported(ctx, result):
    """A check: DEST holds exactly what it held before the refused export (nothing rewritten, nothing added)."""
    dest = ctx["dest"]
    now = {p.relative_to(dest).as_posix(): p.read_bytes() for p in dest.rglob("*") if p.is_file()}
    assert now == ctx["exported"], sorted(set(now.items()) ^ set(ctx["exported"].items()))


def _dataset_into(tmp: pathlib.Path, where: str) -> pathlib.Path:
    """`scored`'s dataset moved to tmp/where (its results stay in OUT): the dataset inside an output folder."""
    target = tmp / where
    target.parent.mkdir(parents=True, exist_ok=True)
    os.rename(tmp / "data", target)
    return target


def no_plot_in(name):
    """A check: no report plot under ctx[name]/plots (the dataset that lies there got nothing)."""
    def check(ctx, result):
        plots = pathlib.Path(ctx[name]) / "plots"
        found = [p for p in plots.rglob("*") if p.suffix in (".png", ".pdf", ".svg")] if plots.is_dir() else []
        assert not found, found
    return check


def nothing_added(name):
    """A check: ctx[name] holds only the dataset's own files (sequence folders of frames, groundtruth, meta)."""
    def check(ctx, result):
        extra = [p for p in pathlib.Path(ctx[name]).rglob("*.txt") if p.name != "groundtruth.txt"]
        assert not extra, extra
    return check


def scored_without_s1(ctx, result):
    """A check: the run's report was written, scoring s2 and leaving out s1 (a file of the user's) as incomplete."""
    entry = json.loads((ctx["out"] / "report.json").read_text())["trackers"]["opencv_mil"]
    assert list(entry["sequences"]) == ["s2"], entry["sequences"].keys()
    assert "no report" not in result.stderr, result.stderr


def no_staging(ctx, result):
    """No staging file (.js-*) and no report stage left anywhere."""
    stray = [p for p in pathlib.Path(ctx["tmp"]).rglob(".*") if p.name.startswith((".js-", ".report."))]
    assert not stray, stray


def exists(*rels):
    def check(ctx, result):
        for rel in rels:
            assert (pathlib.Path(ctx["tmp"]) / rel).is_file(), rel
    return check


def absent(*rels):
    def check(ctx, result):
        for rel in rels:
            assert not (pathlib.Path(ctx["tmp"]) / rel).exists(), rel
    return check


def damaged_recorded(ctx, result):
    record = json.loads((ctx["out"] / "opencv_mil" / "damaged" / "s1.json").read_text())
    assert record["count"] == 1 and [f["index"] for f in record["frames"]] == [2]
    assert "ends before the image does" in record["frames"][0]["why"]
    assert "0003.jpg" in record["frames"][0]["file"]
    rep = json.loads((ctx["out"] / "report.json").read_text())
    assert rep["trackers"]["opencv_mil"]["damaged"] == {"s1": {"count": 1, "frames": [
        {"index": 2, "why": "the file ends before the image does"}]}}
    assert "s1: 1 damaged frame(s) tracked, frames 2 (the file ends before the image does)" in \
        (ctx["out"] / "report.md").read_text()
    assert "damaged" not in rep["trackers"]["opencv_mil"]["sequences"]["s2"]


def strict_rerun_kept(ctx, result):
    # s2 is complete; s1 is tracked again under the strict rule and fails on the frame, its accepted result kept
    assert "0 done, 1 already complete, 1 failed" in result.stdout
    assert re.search(r"opencv_mil/s1: frame .*0003\.jpg is damaged", result.stdout)
    assert (ctx["out"] / "opencv_mil" / "damaged" / "s1.json").is_file()
    seqs = {s.name: s for s in load_dataset(ctx["root"])[0]}
    assert results.is_done(ctx["out"], "opencv_mil", seqs["s1"], accept_damaged=True)


def linked(setup):
    """`setup`, and {tmp}/link: a symbolic link to ROOT."""
    def make(tmp):
        ctx = setup(tmp)
        (tmp / "link").symlink_to(ctx["root"], target_is_directory=True)
        return ctx
    return make


def link_at(setup, rel, dangling=False):
    """`setup`, and a symbolic link at {tmp}/rel (as {link}) to a file of the user's in another folder
    ({precious}: USER), or to a name that does not exist there (`dangling`)."""
    def make(tmp):
        ctx = setup(tmp)
        precious = tmp / "elsewhere" / "precious.txt"
        precious.parent.mkdir(exist_ok=True)
        if not dangling:
            precious.write_text(USER)
        link = tmp / rel
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(precious)
        ctx.update(link=link, precious=precious)
        return ctx
    return make


def link_kept(ctx, result):
    """A check: the link is still the user's link, its target as it was, nothing new beside the target."""
    link, precious = pathlib.Path(ctx["link"]), pathlib.Path(ctx["precious"])
    assert link.is_symlink() and os.readlink(link) == str(precious)
    assert [p.name for p in precious.parent.iterdir()] == ([precious.name] if precious.exists() else [])
    if precious.exists():
        assert precious.read_text() == USER


def folder_link(setup, rel, to):
    """`setup`, and {tmp}/rel a symbolic link to the folder `to` ({name} fields of ctx filled; created when
    missing), named {linked}; ctx['inside'] the names `to` held before."""
    def make(tmp):
        ctx = setup(tmp)
        target = pathlib.Path(to.format(**{"tmp": str(tmp), **{k: str(v) for k, v in ctx.items()}}))
        target.mkdir(parents=True, exist_ok=True)
        link = tmp / rel
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(target, target_is_directory=True)
        ctx.update(linked=target, inside=sorted(p.name for p in target.iterdir()))
        return ctx
    return make


def reported_then_plots_linked(tmp):
    """scored() with a report written, then OUT/plots replaced by a link to the dataset's frames ({linked})."""
    import shutil
    ctx = then(scored(), *REPORT)(tmp)
    shutil.rmtree(ctx["out"] / "plots")
    target = ctx["root"] / "alpha" / "img"
    (ctx["out"] / "plots").symlink_to(target, target_is_directory=True)
    ctx.update(linked=target, inside=sorted(p.name for p in target.iterdir()),
               report=(ctx["out"] / "report.md").read_bytes())
    return ctx


def earlier_report_kept(ctx, result):
    # a hostile round: the refused report had already removed report.csv / .json / .md / .tex
    assert (pathlib.Path(ctx["out"]) / "report.md").read_bytes() == ctx["report"]
    assert all((pathlib.Path(ctx["out"]) / f"report.{x}").is_file() for x in ("csv", "json", "tex"))


def linked_folder_kept(ctx, result):
    """A check: nothing was written into the folder the link leads to."""
    assert sorted(p.name for p in pathlib.Path(ctx["linked"]).iterdir()) == ctx["inside"]


def user_file_link(setup, rel, text, hard=False):
    """`setup`, and {tmp}/rel a symbolic link (`hard`: a second name, a hard link) to a file of the user's
    ({precious}, holding `text`)."""
    def make(tmp):
        ctx = setup(tmp)
        precious = tmp / "elsewhere" / "mine.txt"
        precious.parent.mkdir(exist_ok=True)
        precious.write_text(text)
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        if hard:
            os.link(precious, tmp / rel)
        else:
            (tmp / rel).symlink_to(precious)
        ctx.update(precious=precious, text=text)
        return ctx
    return make


def user_file_kept(ctx, result):
    assert pathlib.Path(ctx["precious"]).read_text() == ctx["text"]
    assert [p.name for p in pathlib.Path(ctx["precious"]).parent.iterdir()] == ["mine.txt"]


def older_tree(tmp: pathlib.Path) -> dict:
    """_hostile's tiny tree and an OUT as an older version left it (no record): s1's result and times
    written as plain files, in the formats eval writes, and an older report.md."""
    ctx = runs()(tmp)
    seq = {s.name: s for s in load_dataset(ctx["root"])[0]}["s1"]
    folder = ctx["out"] / "opencv_mil"
    (folder / "times").mkdir(parents=True)
    # in the dataset's convention, as eval writes it (a result that does not start at the first box is refused)
    shift = [1, 1, 0, 0] if seq.one_based else [0, 0, 0, 0]
    (folder / "s1.txt").write_text("".join("%.3f,%.3f,%.3f,%.3f\n" % tuple(b + shift) for b in seq.gt_xywh))
    (folder / "times" / "s1_time.txt").write_text("0.010000\n" * seq.num_frames)
    (ctx["out"] / "report.md").write_text("# Tracking report (OPE)\n\nold\n")
    assert not (ctx["out"] / outputs.MANIFEST).exists()
    return ctx


SWEEP = ["sweep", "{root}", "--out", "{out}", "--tracker", "staple", "--set", "learning_rate_cf=0.01", "--no-progress"]
SHOW = ["show", "{out}", "--root", "{root}", "--seq", "alpha"]
REPORT = ["report", "{out}", "--root", "{root}"]
EXPORT = ["export", "{out}", "--root", "{root}", "--to", "trackingnet", "--dest", "{dest}"]
TRACK = ["track", "{src}", "--box", BOX]
MIL = eval_()
LONG_OUT = "o" * 250 + ".txt"        # 254 bytes: the longest legal file name but one

CASES = [
    # --- (b) no output inside the dataset it reads
    # before (e4c19d0): the montage replaced the dataset's first frame, exit 0
    Case("show-render-onto-a-dataset-frame", [*SHOW, "--render", "{frame}"], says=r"inside the dataset root",
         setup=scored(), check=all_of(kept("frame"), no_staging)),
    # before (e4c19d0): a video was added to the sequence's frame folder, exit 0
    Case("show-render-video-into-the-frame-folder", [*SHOW, "--render", "{root}/alpha/img/clip.mp4"],
         says=r"inside the dataset root", setup=scored(), check=absent("data/alpha/img/clip.mp4")),
    Case("show-render-over-a-result-it-draws", [*SHOW, "--render", "{out}/perfect/alpha.png"], code=0,
         setup=scored(), check=exists("out/perfect/alpha.png")),       # a new file beside the results: fine
    Case("export-dest-inside-the-dataset", [*EXPORT[:-1], "{root}/exported"], says=r"inside the dataset root",
         setup=scored(), check=absent("data/exported")),
    Case("eval-out-inside-the-dataset", ["eval", "{root}", "--out", "{root}/results", "--trackers", "opencv_mil"],
         says=r"--out .*results is inside the dataset root", setup=runs(), check=absent("data/results")),
    Case("report-out-inside-the-dataset", ["report", "{root}/s1", "--root", "{root}", "--include", "x={root}/s1"],
         says=r"inside the dataset root", setup=runs(), check=absent("data/s1/report.json")),
    Case("track-render-picture-into-its-frames", [*TRACK, "--out", "{tmp}/b.txt", "--render", "{src}/m.png"],
         says=r"would be read as a frame", setup=runs(), check=absent("data/s1/img/m.png")),
    Case("track-out-beside-its-frames", [*TRACK, "--out", "{src}/boxes.txt"], code=0, setup=runs(),
         check=exists("data/s1/img/boxes.txt")),                        # a box file is no frame: allowed, as before
    Case("track-out-is-a-frame", [*TRACK, "--out", "{src}/0001.jpg"], says=r"would overwrite an input",
         setup=runs()),

    # --- (a) a file jaxstaple did not write is never replaced
    # before (e4c19d0): eval replaced the user's report.md silently (after tracking every sequence)
    Case("eval-over-users-report-md", [*MIL], says=r"report\.md exists and was not written by jaxstaple.*"
         r"move or delete it or use another --out", setup=runs(**{"out/report.md": USER}),
         check=all_of(kept("report"), absent("out/opencv_mil"))),
    # before (e4c19d0): eval replaced the user's report.tex silently
    Case("eval-over-users-report-tex", [*MIL], says=r"report\.tex exists and was not written by jaxstaple",
         setup=runs(**{"out/report.tex": "\\documentclass{article}\n"}), check=kept("report")),
    Case("report-over-users-report-md", REPORT, says=r"report\.md exists and was not written by jaxstaple",
         setup=scored(**{"out/report.md": USER}), check=all_of(kept("report"), absent("out/report.json"), no_staging)),
    # before (abf1351, the hostile round's F-207): a picture of the user's at OUT/plots/precision.png was replaced
    Case("report-over-users-picture-named-like-a-plot", REPORT, says=r"plots/precision\.png exists and was not written",
         setup=scored(**{"out/plots/precision.png": cv2.imencode(".png", np.zeros((48, 64, 3), np.uint8))[1].tobytes()}),
         check=kept("precision")),
    # before (abf1351, the hostile round's F-498): a file of the user's named like an older report's attribute plot
    # (one the new report does not draw) was deleted as a stale plot
    Case("report-over-users-file-named-like-a-stale-plot", REPORT, says=r"plots/attr_FOO_success\.png exists and was "
         r"not written", setup=scored(**{"out/plots/attr_FOO_success.png": "mine\n"}), check=kept("attr_FOO_success")),
    Case("report-over-users-report-csv", REPORT, says=r"report\.csv exists",
         setup=scored(**{"out/report.csv": "name,score\nme,1\n"}), check=kept("report")),
    Case("report-over-users-report-json", REPORT, says=r"report\.json exists",
         setup=scored(**{"out/report.json": '{"mine": true}\n'}), check=kept("report")),
    # a tree of an older version (no record): its report is jaxstaple's by its first line, and replaced
    Case("report-over-an-older-report", REPORT, code=0,
         setup=scored(**{"out/report.md": "# Tracking report (OPE)\n\nold\n",
                         "out/report.tex": "\\begin{tabular}{lrrrr}\n\\toprule\nTracker & old \\\\\n",
                         "out/report.csv": "tracker,sequence,complete\n", "out/report.json": '{"trackers": {}, "dataset": {}}'}),
         check=lambda ctx, r: "\nold\n" not in (ctx["out"] / "report.md").read_text()),   # the older body line
    Case("report-twice", REPORT, code=0, setup=then(scored(), *REPORT), check=no_staging),
    # before (e4c19d0): export replaced the user's file that carried an export's name
    Case("export-over-users-file", EXPORT, says=r"dest/perfect/alpha\.txt exists and was not written by jaxstaple",
         setup=scored(**{"dest/perfect/alpha.txt": USER}), check=kept("alpha")),
    Case("export-zip-over-users-zip", [*EXPORT, "--zip"], says=r"perfect\.zip exists and was not written",
         setup=scored(**{"dest/perfect.zip": b"PK\x05\x06" + bytes(18)}), check=kept("perfect")),
    Case("export-twice", EXPORT, code=0, setup=then(scored(), *EXPORT, "--zip")),
    # before (abf1351, the hostile round's F-323): a file of the user's at an export's path that reads like an
    # export's rows was adopted and replaced; an export replaces only what DEST's record names
    Case("export-over-a-box-like-file-of-the-users", EXPORT, says=r"dest/perfect/alpha\.txt exists and was not written",
         setup=scored(**{"dest/perfect/alpha.txt": "1.000,2.000,3.000,4.000\n"}), check=kept("alpha")),
    Case("show-over-users-picture", [*SHOW, "--render", "{tmp}/holiday.png"], says=r"holiday\.png exists and was "
         r"not written by jaxstaple.*name another --render", setup=scored(**{"holiday.png": b"\x89PNG mine"}),
         check=kept("holiday")),
    Case("show-default-montage-twice", SHOW, code=0, setup=then(scored(), *SHOW)),
    # before (e4c19d0): track replaced a file of the user's named by --out
    Case("track-out-over-users-file", [*TRACK, "--out", "{notes}"], says=r"notes\.txt exists and was not written",
         setup=runs(**{"notes.txt": USER}), check=kept("notes")),
    # before (e4c19d0): track replaced the dataset's ground truth with its boxes, exit 0
    Case("track-out-over-the-ground-truth", [*TRACK, "--out", "{root}/s1/groundtruth.txt"],
         says=r"groundtruth\.txt exists and was not written", setup=runs(), check=lambda ctx, r: (
             (ctx["root"] / "s1" / "groundtruth.txt").read_text().count("\n") == 5)),
    # before (abf1351, the hostile round's F-106): a box file of the user's that reads like track's ('%.3f' rows)
    # was adopted and replaced; a single output file is replaced only when the record names it
    Case("track-out-over-a-box-like-file-of-the-users", [*TRACK, "--out", "{old}"],
         says=r"old\.txt exists and was not written by jaxstaple", setup=runs(**{"old.txt": "1.000,2.000,3.000,4.000\n"}),
         check=kept("old")),
    Case("track-out-over-its-own-earlier-box-file", [*TRACK, "--out", "{tmp}/b.txt"], code=0,
         setup=then(runs(), *TRACK, "--out", "{tmp}/b.txt")),
    Case("track-render-over-users-video", [*TRACK, "--out", "{tmp}/b.txt", "--render", "{clip}"],
         says=r"clip\.mp4 exists and was not written", setup=runs(**{"clip.mp4": b"my holiday video"}),
         check=all_of(kept("clip"), absent("b.txt"))),
    Case("track-diagnostics-over-users-csv", [*TRACK, "--out", "{tmp}/b.txt", "--diagnostics", "{sheet}"],
         says=r"sheet\.csv exists and was not written", setup=runs(**{"sheet.csv": "a,b\n1,2\n"}), check=kept("sheet")),
    Case("track-render-twice", [*TRACK, "--out", "{tmp}/b.txt", "--render", "{tmp}/v.mp4"], code=0,
         setup=then(runs(), *TRACK, "--out", "{tmp}/b.txt", "--render", "{tmp}/v.mp4")),
    # before (abf1351, the hostile round's F-109): `--out /dev/stdout` behind a pipe hung (the guard read the
    # pipe to compare it with its record); a fifo, a device: refused in one line without reading them
    Case("track-out-is-a-fifo", [*TRACK, "--out", "{tmp}/pipe"], says=r"pipe is not a regular file",
         setup=lambda tmp: (lambda ctx: (os.mkfifo(tmp / "pipe"), ctx)[1])(runs()(tmp))),
    # before (abf1351, the hostile round's F-528): 'o/newdir2/' (a folder, by its slash) became a file named newdir2
    Case("track-out-with-a-trailing-slash", [*TRACK, "--out", "{tmp}/newdir/"], says=r"newdir/ ends with '/', so it "
         r"names a folder", setup=runs(), check=lambda ctx, r: not (ctx["tmp"] / "newdir").exists()),
    Case("track-out-is-dev-null", [*TRACK, "--out", "/dev/null"], says=r"/dev/null is not a regular file",
         setup=runs()),
    # every write refuses a symbolic link where its file goes: renamed over, the user's link would be gone;
    # opened through, a file in another folder replaced (and a record planted beside it)
    # a folder below OUT that is a link out of it: OUT/plots into a dataset's frames (before: 9 plots and a record
    # written among the frames, which `track` then refused to read), OUT/<tracker> or its times/ to a user's folder
    Case("report-plots-folder-links-into-the-dataset", REPORT, says=r"plots is a symbolic link out of",
         setup=folder_link(scored(), "out/plots", "{root}/alpha/img"), check=linked_folder_kept),
    Case("report-again-with-plots-linked-into-the-dataset", REPORT, says=r"plots is a symbolic link out of",
         setup=reported_then_plots_linked, check=all_of(linked_folder_kept, earlier_report_kept)),
    Case("eval-tracker-folder-links-elsewhere", MIL, says=r"out/opencv_mil is a symbolic link out of .*remove the link",
         setup=folder_link(runs(), "out/opencv_mil", "{tmp}/users_folder"), check=linked_folder_kept),
    Case("eval-times-folder-links-elsewhere", MIL, says=r"opencv_mil/times is a symbolic link out of",
         setup=folder_link(runs(), "out/opencv_mil/times", "{tmp}/users_folder"), check=linked_folder_kept),
    Case("export-subfolder-links-elsewhere", EXPORT, says=r"dest/perfect is a symbolic link out of",
         setup=folder_link(scored(), "dest/perfect", "{tmp}/users_folder"), check=linked_folder_kept),
    # the guard's own files as links to a user's file (before: the record appended to it, the lock's pid written)
    Case("record-is-a-link-to-a-users-file", [*TRACK, "--out", "{tmp}/b.txt"],
         says=r"its record .*\.jaxstaple-written\.jsonl is a symbolic link",
         setup=user_file_link(runs(), ".jaxstaple-written.jsonl", "my notes\n"), check=user_file_kept),
    Case("eval-lock-is-a-link-to-a-users-file", MIL, says=r"jaxstaple-eval\.lock is a symbolic link",
         setup=user_file_link(runs(), "out/.jaxstaple-eval.lock", "1234\n"), check=user_file_kept),
    # the same as hard links (before: the record line appended to the user's file, the pid written over its digits)
    Case("record-is-a-hard-link-to-a-users-file", [*TRACK, "--out", "{tmp}/b.txt"],
         says=r"its record .*\.jaxstaple-written\.jsonl is a hard link \(2 names",
         setup=user_file_link(runs(), ".jaxstaple-written.jsonl", "my notes\n", hard=True), check=user_file_kept),
    Case("eval-lock-is-a-hard-link-to-a-users-file", MIL, says=r"lock file .*jaxstaple-eval\.lock is a hard link",
         setup=user_file_link(runs(), "out/.jaxstaple-eval.lock", "1234\n", hard=True), check=user_file_kept),
    # was: "no report: .../plots/norm_precision.pdf: File exists", exit 1
    Case("report-plots-folder-is-a-file", REPORT, says=r"plots is a file, not the folder of the report's plots",
         setup=scored(**{"out/plots": USER}), check=kept("plots")),
    # was: the dataset inside OUT in the folder of a tracker's results got them among its files
    Case("eval-root-is-the-folder-of-a-trackers-results", ["eval", "{out}/opencv_mil", "--out", "{out}", "--trackers",
                                                            "opencv_mil", "--no-progress"],
         says=r"dataset root .*opencv_mil is inside .*opencv_mil, the folder where this run writes opencv_mil's results",
         setup=lambda tmp: {**runs()(tmp), "out": write_tree(tmp / "out" / "opencv_mil").parent}),
    Case("sweep-root-is-the-folder-of-a-settings-results", ["sweep", "{out}/staple@learning_rate_cf=0.01", "--out",
                                                             "{out}", "--tracker", "staple", "--set",
                                                             "learning_rate_cf=0.01", "--no-progress"],
         says=r"is inside .*staple@learning_rate_cf=0\.01, the folder where this run writes",
         setup=lambda tmp: {**runs()(tmp), "out": write_tree(tmp / "out" / "staple@learning_rate_cf=0.01").parent}),
    # before: the plots of eval's report (and of `report`) went into the dataset when it lay at OUT/plots, exit 0
    Case("eval-root-is-the-plots-folder", ["eval", "{out}/plots", "--out", "{out}", "--trackers", "opencv_mil",
                                           "--no-progress"],
         says=r"dataset root .*plots is inside .*plots, the folder of the report's plots: use another --out",
         setup=lambda tmp: {**runs()(tmp), "out": write_tree(tmp / "out" / "plots").parent}, check=no_plot_in("out")),
    Case("report-root-is-the-plots-folder", ["report", "{out}", "--root", "{out}/plots"],
         says=r"dataset root .*plots is inside .*plots, the folder of the report's plots",
         setup=lambda tmp: {**scored()(tmp), "moved": _dataset_into(tmp, "out/plots")}, check=no_plot_in("out")),
    # before: `export --to trackingnet` wrote DEST/perfect/<seq>.txt into a dataset kept at DEST/perfect, exit 0
    Case("export-root-inside-dest", ["export", "{out}", "--root", "{dest}/perfect", "--to", "trackingnet", "--dest",
                                     "{dest}"],
         says=r"dataset root .*dest/perfect is inside .*dest/perfect, a folder this export writes into",
         setup=lambda tmp: {**scored()(tmp), "moved": _dataset_into(tmp, "dest/perfect")}, check=nothing_added("dest")),
    # before: --to pysot / got10k made a folder of the meta.json label, which could leave DEST ('../escape'), exit 0
    Case("export-dataset-label-leaves-dest", [*EXPORT[:5], "pysot", "--dest", "{dest}"],
         says=r"sequence alpha's dataset label '\.\./escape' is not a plain folder name .*give --dataset-name",
         setup=scored(before=lambda root: _label(root, "../escape")), check=lambda ctx, r: not (
             ctx["dest"].parent / "escape").exists() or pytest.fail("escape/ written")),
    # before: an output under a linked sequence folder (ROOT/s1 -> store/s1) passed the resolved-root check, exit 0
    Case("eval-out-under-a-linked-sequence", ["eval", "{root}", "--out", "{root}/s1/out", "--trackers", "opencv_mil",
                                              "--no-progress"],
         says=r"--out .*s1/out is inside the dataset root", setup=_linked_tree("s1", "store/s1", "out"),
         check=nothing_written_in("moved")),
    # before: OUT/plots was s1's frame folder through a link (ROOT/s1/img -> store/frames/plots): plots among frames
    Case("eval-plots-is-a-linked-frame-folder", ["eval", "{root}", "--out", "{store}/frames", "--trackers", "opencv_mil",
                                                 "--no-progress"],
         says=r"dataset root .*data \(its folder .*s1/img, a link to .*plots\) is inside .*plots, the folder of the "
              r"report's plots",
         setup=_linked_tree("s1/img", "store/frames/plots", "out"), check=nothing_written_in("moved")),
    # before: a link three levels down (LaSOT's ROOT/<class>/<seq>/img) was past the two-level scan: the report's
    # plots were written among airplane-1's frames, exit 0
    Case("eval-plots-is-a-frame-folder-three-levels-down", ["eval", "{root}", "--out", "{out}", "--trackers",
                                                            "opencv_mil", "--no-progress"],
         says=r"the frames of sequence airplane-1 .* lie inside .*plots, the folder of the report's plots",
         setup=_lasot_linked_frames, check=nothing_written_in("moved")),
    # before: pytracking's a_time.txt held alpha_time's boxes over alpha's times, one of the two lost, exit 0
    Case("export-names-collide", [*EXPORT[:5], "pytracking", "--dest", "{dest}"],
         says=r"export: .*alpha_time\.txt would be written twice",
         setup=scored(before=lambda root: os.rename(root / "gamma", root / "alpha_time"))),
    # the remedy of a hard-linked record, pasted as it is, works in a folder with a space
    Case("hard-linked-record-remedy-is-quoted", [*TRACK, "--out", "{tmp}/my dir/b.txt"],
         says=r"\(cp -- '.*my dir/\.jaxstaple-written\.jsonl' '.*my dir/\.jaxstaple-written\.jsonl\.own' && mv -- ",
         setup=user_file_link(runs(), "my dir/.jaxstaple-written.jsonl", "my notes\n", hard=True), check=user_file_kept),
    # before: alpha.txt and beta.txt were rewritten, then gamma.txt (the user's) refused, exit 2: a mixed DEST
    Case("export-refused-half-way-writes-nothing", EXPORT, says=r"gamma\.txt was changed since jaxstaple wrote it",
         setup=_exported_then_changed(), check=dest_as_exported),
    # before: the results were written, then the user's zip refused
    Case("export-zip-over-users-zip-writes-nothing", [*EXPORT, "--zip"], says=r"perfect\.zip exists and was not written",
         setup=_exported_then_changed(zip_of_mine=True), check=dest_as_exported),
    Case("demo-boxes-is-a-link", ["demo", "--out", "{tmp}/d", "--frames", "2"], says=r"boxes\.txt is a symbolic link",
         setup=link_at(runs(), "d/boxes.txt"), check=link_kept),
    Case("report-md-is-a-link", REPORT, says=r"report\.md is a symbolic link", setup=link_at(scored(), "out/report.md"),
         check=link_kept),
    Case("export-file-is-a-link", EXPORT, says=r"alpha\.txt is a symbolic link",
         setup=link_at(scored(), "dest/perfect/alpha.txt"), check=link_kept),
    Case("show-render-is-a-link", [*SHOW, "--render", "{link}"], says=r"m\.png is a symbolic link",
         setup=link_at(scored(), "m.png"), check=link_kept),
    Case("eval-result-is-a-link", MIL, code=1, setup=link_at(runs(), "out/opencv_mil/s1.txt"), one_line=False,
         check=all_of(link_kept, exists("out/opencv_mil/s2.txt"),
                      stdout_says(r"opencv_mil/s1: result file .*s1\.txt is a symbolic link"))),
    Case("track-out-is-a-dangling-link", [*TRACK, "--out", "{link}"], says=r"b\.txt is a symbolic link",
         setup=link_at(runs(), "b.txt", dangling=True), check=link_kept),
    Case("demo-over-users-boxes", ["demo", "--out", "{tmp}/d", "--frames", "2"], says=r"boxes\.txt exists and was not",
         setup=runs(**{"d/boxes.txt": USER}), check=kept("boxes")),
    # the sequence fails before it is tracked (the others run); the report then refuses the foreign file as before
    # the report that ends the run scores the others (before abf1351's round, F-357: "no report: s1.txt: line 1 has
    # 3 values", no report at all)
    Case("eval-result-over-users-file", MIL, code=1, setup=runs(**{"out/opencv_mil/s1.txt": USER}),
         check=all_of(kept("s1"), exists("out/opencv_mil/s2.txt"),
                      stdout_says(r"opencv_mil/s1: result file .*s1\.txt exists and was not written by jaxstaple"),
             scored_without_s1), one_line=False),

    # before (abf1351, the hostile round's F-525): a box file of the user's in eval's number format, without a
    # times file, was adopted and replaced; eval's pair (boxes and times) is what an older tree holds
    Case("eval-result-over-users-box-like-file", MIL, code=1,
         setup=runs(**{"out/opencv_mil/s1.txt": "1.000,2.000,3.000,4.000\n" * 5}),
         check=all_of(kept("s1"), exists("out/opencv_mil/s2.txt"),
                      stdout_says(r"opencv_mil/s1: result file .*s1\.txt exists and was not written by jaxstaple"),
             scored_without_s1), one_line=False),
    # before (abf1351, the hostile round's F-505): a file of the user's at OUT/.jaxstaple-eval.lock was replaced
    # by a process id
    Case("eval-over-users-file-at-the-lock-name", MIL, says=r"jaxstaple-eval\.lock exists and is not jaxstaple's lock",
         setup=runs(**{"out/.jaxstaple-eval.lock": "my lock notes\n"}), check=kept("_jaxstaple-eval")),
    Case("export-mat-over-users-file", [*EXPORT[:-3], "uav123-mat", "--dest", "{dest}"],
         says=r"alpha_perfect\.mat exists and was not written", setup=scored(**{"dest/results_OPE/alpha_perfect.mat": USER}),
         check=kept("alpha_perfect")),
    Case("sweep-over-users-report-md", SWEEP, says=r"report\.md exists and was not written",
         setup=runs(**{"out/report.md": USER}), check=all_of(kept("report"), absent("out/sweep.json"))),
    Case("sweep-out-inside-the-dataset", [*SWEEP[:3], "{root}/sw", *SWEEP[4:]], says=r"inside the dataset root",
         setup=runs(), check=absent("data/sw")),
    Case("eval-out-through-a-link-into-the-dataset", ["eval", "{root}", "--out", "{tmp}/link/results", "--trackers",
         "opencv_mil"], says=r"inside the dataset root", setup=linked(runs()), check=absent("data/results")),
    Case("show-render-through-a-link-into-the-dataset", [*SHOW, "--render", "{tmp}/link/alpha/img/00002.jpg"],
         says=r"inside the dataset root", setup=linked(scored()), check=lambda ctx, r: (
             (ctx["root"] / "alpha" / "img" / "00002.jpg").read_bytes() == ctx["before"]["frame"])),
    # a tree an older version wrote (no record): its results resume, its report is replaced
    Case("eval-resumes-an-older-tree", MIL, code=0, setup=older_tree,
         check=lambda ctx, r: "1 done, 1 already complete" in r.stdout
         and "\nold\n" not in (ctx["out"] / "report.md").read_text()),     # the older body line (not 'threshold')

    # --- (d) staging names within the file system's limits, never in a message
    # before (e4c19d0): refused, '.<name>.<random>.txt' passed 255 bytes
    Case("track-out-254-character-name", [*TRACK, "--out", "{tmp}/" + LONG_OUT], code=0, setup=runs(),
         check=all_of(exists(LONG_OUT), no_staging)),
    Case("show-render-254-character-name", [*SHOW, "--render", "{tmp}/" + "v" * 250 + ".png"], code=0,
         setup=scored(), check=exists("v" * 250 + ".png")),
    # before (e4c19d0): the staging name of times/<seq>_time.txt passed 255 bytes and aborted the whole eval
    Case("eval-245-character-sequence-name", MIL, code=0, setup=runs(rename={"s1": LONG_SEQ}),
         check=all_of(exists(f"out/opencv_mil/{LONG_SEQ}.txt", f"out/opencv_mil/times/{LONG_SEQ}_time.txt"), no_staging)),

    # --- item 3: an accepted damaged frame is recorded beside the result and shown in the report
    # before (e4c19d0): nothing recorded it; the report carried no trace of the damaged frame
    Case("eval-accepted-damaged-frame-recorded", [*MIL, "--accept-damaged-frames"], code=0,
         setup=runs(truncate="s1/img/0003.jpg"), check=damaged_recorded),
    # before (e4c19d0): a strict rerun said "2 already complete" over the result made with the flag
    Case("eval-strict-rerun-after-damaged", MIL, code=1, one_line=False,
         setup=then(runs(truncate="s1/img/0003.jpg"), *MIL, "--accept-damaged-frames"), check=strict_rerun_kept),
    Case("eval-accepting-rerun-after-damaged", [*MIL, "--accept-damaged-frames"], code=0,
         setup=then(runs(truncate="s1/img/0003.jpg"), *MIL, "--accept-damaged-frames"),
         check=lambda ctx, r: "2 already complete" in r.stdout),
]


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_write(case, tmp_path, stub_tracker):  # noqa: F811
    run_case(case, tmp_path)


def test_repaired_frame_strict_rerun_replaces_and_drops_the_record(tmp_path):
    """Once the damaged frame decodes whole again, a strict rerun tracks it and the record goes."""
    ctx = runs(truncate="s1/img/0003.jpg")(tmp_path)
    argv = [a.format(root=ctx["root"], out=ctx["out"]) for a in MIL]
    assert cli.main([*argv, "--accept-damaged-frames"]) == 0
    write_tree(tmp_path / "fresh")
    (ctx["root"] / "s1" / "img" / "0003.jpg").write_bytes((tmp_path / "fresh" / "s1" / "img" / "0003.jpg").read_bytes())
    assert cli.main(argv) == 0
    assert not (ctx["out"] / "opencv_mil" / "damaged" / "s1.json").exists()
    assert "damaged" not in json.loads((ctx["out"] / "report.json").read_text())["trackers"]["opencv_mil"]


# ----------------------------------------------------------------------------- (c) full disks: what was written is checked

class _CutVideoWriter:
    """cv2.VideoWriter on a full disk: every call succeeds, and the file ends after 64 bytes."""
    real = cv2.VideoWriter

    def __init__(self, path, *args):
        self.path = path
        self.writer = self.real(path, *args)

    def isOpened(self):
        return self.writer.isOpened()

    def write(self, frame):
        self.writer.write(frame)

    def release(self):
        self.writer.release()
        with open(self.path, "r+b") as f:
            f.truncate(64)


# before (e4c19d0): `show --render v.mp4` on a full disk printed "wrote" and exited 0; the file could not be opened
def test_show_render_video_on_a_full_disk(tmp_path, monkeypatch):
    monkeypatch.setattr(cv2, "VideoWriter", _CutVideoWriter)
    ctx = scored()(tmp_path)
    target = tmp_path / "v.mp4"
    outputs.write_bytes(target, b"an earlier show's video", kind=None)
    case = Case("show-video-full-disk", [*SHOW, "--render", str(target)],
                says=r"v\.mp4: the video could not be written whole \(0 of 12 frames")
    _, result = _run(case, tmp_path, ctx)
    assert ".js-" not in result.stderr and "wrote" not in result.stdout
    assert target.read_bytes() == b"an earlier show's video"
    no_staging({"tmp": tmp_path}, result)


# before (e4c19d0): `track --render x.mp4` on a full disk printed "wrote" and exited 0; the file could not be opened
def test_track_render_video_on_a_full_disk(tmp_path, monkeypatch, stub_tracker):  # noqa: F811
    monkeypatch.setattr(cv2, "VideoWriter", _CutVideoWriter)
    case = Case("track-video-full-disk", [*TRACK, "--out", "{tmp}/b.txt", "--render", "{tmp}/x.mp4"], setup=runs(),
                says=r"x\.mp4: the video could not be written whole \(0 of 5 frames")
    ctx, result = run_case(case, tmp_path)
    assert ".js-" not in result.stderr and "written to" not in result.stdout
    assert not (tmp_path / "x.mp4").exists() and not (tmp_path / "b.txt").exists()
    no_staging(ctx, result)


def test_montage_on_a_full_disk(tmp_path, monkeypatch):
    """A montage whose bytes do not decode back (cut by a full disk) is an error, the old one kept."""
    ctx = scored()(tmp_path)
    real = cv2.imencode
    monkeypatch.setattr(cv2, "imencode", lambda ext, img: (True, real(ext, img)[1][:100]))
    case = Case("show-montage-full-disk", [*SHOW, "--render", str(tmp_path / "m.png")],
                says=r"m\.png: the picture could not be written whole")
    _run(case, tmp_path, ctx)
    assert not (tmp_path / "m.png").exists()


def _run(case, tmp_path, ctx):
    """run_case for a tree already built (`ctx`)."""
    return run_case(Case(case.id, case.argv, case.code, case.says, setup=lambda tmp: ctx), tmp_path)


@pytest.fixture
def tiny_disk(tmp_path):
    """A 64 KiB tmpfs (root only: skipped elsewhere, CI included), unmounted afterwards."""
    import subprocess
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (the monkeypatched full disks above run everywhere)")
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def _fill_disk(folder: pathlib.Path) -> None:
    """Fill the file system of `folder` to its last block (a file named 'filler')."""
    fd = os.open(folder / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            os.write(fd, b"\0" * 512)
    except OSError:
        pass
    finally:
        os.close(fd)


def test_show_render_video_on_a_real_full_disk(tmp_path, tiny_disk):
    """The same as the monkeypatched case, on a file system that is really full."""
    ctx = scored()(tmp_path)
    target = tiny_disk / "v.mp4"
    outputs.write_bytes(target, b"an earlier show's video", kind=None)
    _fill_disk(tiny_disk)
    # OpenCV cannot even open its writer here: the one line says so, naming the target
    case = Case("show-video-real-full-disk", [*SHOW, "--render", str(target)], says=r"v\.mp4.*a full disk")
    _, result = _run(case, tmp_path, ctx)
    assert ".js-" not in result.stderr and "wrote" not in result.stdout
    assert target.read_bytes() == b"an earlier show's video"
    assert sorted(p.name for p in tiny_disk.iterdir()) == sorted([outputs.MANIFEST, "filler", "v.mp4"])


def test_eval_of_a_test_split_is_no_failure(tmp_path):
    # before (abf1351, the hostile round's F-523): eval on a GOT-10k test split (the documented way to make a
    # server submission) wrote its results and exited 1 with "no report: ... withheld": a script could not
    # tell it from a failure
    root = tmp_path / "test"
    seq = root / "GOT-10k_Test_000001"
    seq.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for i in range(1, 5):
        cv2.imwrite(str(seq / f"{i:08d}.jpg"), rng.integers(0, 255, (64, 80, 3), dtype=np.uint8))
    (seq / "groundtruth.txt").write_text("10,10,20,16\n")
    (root / "list.txt").write_text("GOT-10k_Test_000001\n")
    case = Case("eval-test-split", ["eval", "{root}", "--out", "{tmp}/out", "--trackers", "opencv_mil", "--no-progress"],
                code=0, one_line=False, setup=lambda tmp: {"root": root},
                check=lambda ctx, r: "no report: the ground truth of every sequence is withheld" in r.stdout
                and (tmp_path / "out" / "opencv_mil" / "GOT-10k_Test_000001.txt").is_file() and r.stderr == "")
    run_case(case, tmp_path)


def test_track_out_on_a_real_full_disk_names_the_file(tmp_path, tiny_disk, stub_tracker):  # noqa: F811
    # before (abf1351, the hostile round's F-470): "jaxstaple: error: No space left on device", no file named
    _fill_disk(tiny_disk)
    case = Case("track-out-real-full-disk", [*TRACK, "--out", str(tiny_disk / "b.txt")],
                says=r"b\.txt: No space left on device|No space left on device: '\S*b\.txt'", setup=runs())
    _, result = run_case(case, tmp_path)
    assert ".js-" not in result.stderr
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["filler"]        # nothing left behind


@pytest.mark.parametrize("name, edit", [("report.md", lambda t: t + "\nMy conclusion: staple wins.\n"),
                                        ("report.csv", lambda t: t.replace("perfect", "MYEDIT"))])
def test_report_over_a_report_the_user_edited(tmp_path, name, edit):
    # before (6ff298c, a fresh hostile round's r9 / r10): a report file jaxstaple wrote and the user then edited was
    # adopted by its first lines (the rule for trees without a record) and replaced, the edit lost, exit 0
    ctx = scored()(tmp_path)
    argv = [a.format(**ctx) for a in REPORT]
    from jaxstaple import cli
    assert cli.main(argv) == 0
    target = ctx["out"] / name
    edited = edit(target.read_text())
    target.write_text(edited)
    case = Case(f"report-over-an-edited-{name}", REPORT, says=re.escape(name) + r" was changed since jaxstaple wrote it")
    _run(case, tmp_path, ctx)
    assert target.read_text() == edited


# ----------------------------------------------------------------------------- an export over an earlier one, and
# a server zip that lacks sequences (a hostile round's F4 and F5)

def _export_argv(target, *extra):
    return ["export", "{out}", "--root", "{root}", "--to", target, "--dest", "{dest}", *extra]


def _exported_then_dropped(target, *extra, seq="gamma", before=None):
    """`scored(before)`, exported once (--to target into {dest}); then `seq`'s result removed from OUT, so the next
    export writes the other two only. ctx['exported']: DEST's files after the first export, by relative path."""
    def setup(tmp):
        ctx = then(scored(before), *_export_argv(target, *extra))(tmp)
        dest = ctx["dest"]
        ctx["exported"] = {p.relative_to(dest).as_posix(): p.read_bytes() for p in dest.rglob("*") if p.is_file()}
        for path in (ctx["out"] / "perfect" / f"{seq}.txt", ctx["out"] / "perfect" / "times" / f"{seq}_time.txt"):
            path.unlink()
        return ctx
    return setup


def _dropped(tmp):
    """`scored` without gamma's result in OUT (nothing exported yet)."""
    ctx = scored()(tmp)
    (ctx["out"] / "perfect" / "gamma.txt").unlink()
    return ctx


def _got10k_test_split(tmp: pathlib.Path) -> dict:
    """A GOT-10k test split of three 4-frame sequences ({root}; first box only) and OUT {out} with a result for the
    first two; {dest} the export's folder."""
    root = tmp / "test"
    rng = np.random.default_rng(0)
    names = [f"GOT-10k_Test_{k:06d}" for k in (1, 2, 3)]
    for name in names:
        (root / name).mkdir(parents=True)
        for i in range(1, 5):
            cv2.imwrite(str(root / name / f"{i:08d}.jpg"), rng.integers(0, 255, (64, 80, 3), dtype=np.uint8))
        (root / name / "groundtruth.txt").write_text("10,10,20,16\n")
    (root / "list.txt").write_text("\n".join(names) + "\n")
    seqs = {s.name: s for s in load_dataset(root)[0]}
    for name in names[:2]:
        write_gt_result(tmp / "out", "perfect", seqs[name])
    return {"root": root, "out": tmp / "out", "dest": tmp / "dest"}


def _gamma_unreadable(root: pathlib.Path) -> None:
    (root / "gamma" / "groundtruth.txt").write_text("not,a,box\n")


# the folder each layout keeps the stray in (gamma's), and the stray files this export would have left beside its own
_EARLIER_EXPORT_STRAYS = {
    "pysot": (r"dest/VOT/perfect", r"1 result file", r"gamma\.txt"),
    "pytracking": (r"dest/perfect/default", r"2 result files", r"gamma\.txt, gamma_time\.txt"),
    "got10k": (r"dest/VOT/perfect", r"3 result files", r"unsupervised/gamma/gamma_001\.txt, "
               r"unsupervised/gamma/gamma_001_time\.value, unsupervised/gamma/gamma_time\.txt"),
    "uav123-mat": (r"dest/results_OPE", r"1 result file", r"gamma_perfect\.mat"),
    "vot": (r"dest/perfect", r"3 result files", r"unsupervised/gamma/gamma_001\.txt, "
            r"unsupervised/gamma/gamma_001_time\.value, unsupervised/gamma/gamma_time\.txt"),
    "lasot": (r"dest/perfect_tracking_result", r"1 result file", r"gamma\.txt"),
    "trackingnet": (r"dest/perfect", r"1 result file", r"gamma\.txt"),
}

EXPORT_OVER_AN_EXPORT = [
    # before: exit 0, the first export's gamma files left beside the second's alpha and beta (a toolkit pointed at
    # DEST scored two runs as one tracker); the pysot row is the hostile round's r14 (VOT/perfect/gamma.txt kept
    # although this export writes nothing into VOT/perfect: the tracker folder of a sequence it reads)
    *[Case(f"export-{target}-over-an-earlier-export-with-more-sequences", _export_argv(target),
           says=rf"{folder} holds {count} this export does not write \({files}\).*remove them or use another --dest",
           setup=_exported_then_dropped(target), check=dest_as_exported)
      for target, (folder, count, files) in _EARLIER_EXPORT_STRAYS.items()],
    # before: exit 0, DEST/perfect/gamma.txt kept beside a zip of alpha and beta
    Case("export-trackingnet-zip-over-an-earlier-export-with-more-sequences", _export_argv("trackingnet", "--zip"),
         says=r"dest/perfect holds 1 result file this export does not write \(gamma\.txt\).*remove them or use "
              r"another --dest",
         setup=_exported_then_dropped("trackingnet", "--zip"), check=dest_as_exported),
    # the rule's edges (passed before too): files that are no result of the layout (a note, a .DS_Store, a
    # subfolder's file), a killed write's staging file and another tracker's folder are not the export's business
    Case("export-beside-notes-staging-files-and-another-trackers-files", EXPORT, code=0,
         setup=then(scored(**{"dest/perfect/.DS_Store": b"\0\0", "dest/perfect/notes.md": USER,
                              "dest/perfect/old/alpha.txt": USER, "dest/perfect/.js-a1b2c3d4.txt": "1.000\n",
                              "dest/other/zeta.txt": USER}), *EXPORT),
         check=kept("_DS_Store", "notes", "alpha", "_js-a1b2c3d4", "zeta")),
    # a hidden name is a result like any other when the layout gives it one (a sequence named .beta has .beta.txt)
    Case("export-over-an-earlier-export-of-a-dot-named-sequence", EXPORT,
         says=r"dest/perfect holds 1 result file this export does not write \(\.beta\.txt\)",
         setup=_exported_then_dropped("trackingnet", seq=".beta", before=lambda root: os.rename(root / "beta",
                                                                                                root / ".beta")),
         check=dest_as_exported),
    # before (the hostile round's r13): "packed .../GOT-10k/perfect.zip" of 2 of the 3 sequences, exit 0, and only a
    # note on stdout; a server scores a submission whole
    Case("export-got10k-zip-lacking-a-sequence", _export_argv("got10k", "--zip"), code=1,
         says=r"no server zip for perfect .*GOT-10k/perfect\.zip not packed\): 1 of 3 sequences have no complete "
              r"result \(GOT-10k_Test_000003\)",
         setup=_got10k_test_split, check=all_of(
             absent("dest/GOT-10k/perfect.zip"),
             exists("dest/GOT-10k/perfect/GOT-10k_Test_000001/GOT-10k_Test_000001_001.txt"))),
    # before: "packed .../perfect.zip" of alpha and beta, exit 0
    Case("export-trackingnet-zip-lacking-a-sequence", _export_argv("trackingnet", "--zip"), code=1,
         says=r"no server zip for perfect .*perfect\.zip not packed\): 1 of 3 sequences have no complete result "
              r"\(gamma\)", setup=_dropped, check=all_of(absent("dest/perfect.zip"), exists("dest/perfect/alpha.txt"))),
    # before: exit 1 (gamma listed as not loaded), and the zip packed without gamma, nothing on stderr
    Case("export-trackingnet-zip-with-a-sequence-that-did-not-load", _export_argv("trackingnet", "--zip"), code=1,
         says=r"no server zip for perfect .*: 1 of 3 sequences did not load \(gamma\)",
         setup=scored(before=_gamma_unreadable), check=all_of(absent("dest/perfect.zip"), stdout_says(r"1 not loaded"))),
]


@pytest.mark.parametrize("case", EXPORT_OVER_AN_EXPORT, ids=case_ids(EXPORT_OVER_AN_EXPORT))
def test_export_over_an_export_and_incomplete_zips(case, tmp_path):
    run_case(case, tmp_path)
