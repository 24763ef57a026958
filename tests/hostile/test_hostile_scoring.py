"""Hostile inputs of the scoring side: report, export, show and the result files they read.

Each row of CASES runs one command line in-process (tests/hostile/_hostile.py) on a small tree that its setup
builds (tests/_fixtures.py: three folder sequences, alpha / beta / gamma, 12 / 15 / 9 frames; beta
has NaN ground-truth rows) and checks the exit code, the one-line message and what is left behind:
nothing of the user's overwritten, no stray files, tables whose rows keep their columns. The cases
that need a full disk or an interrupted write are the functions after the table (ENOSPC is
simulated by monkeypatching the writers, which raise the OSError a full file system gives).
Plots are drawn with the OpenCV backend (JAXSTAPLE_PLOTS=opencv): the same files, ten times faster.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import os
import pathlib
import re
import shutil
import warnings
import zipfile

import cv2
import numpy as np
import pytest
from _fixtures import make_dataset, make_results, write_gt_result
from _hostile import Case, all_of, case_ids, run_case

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.io.outputs import MANIFEST
from jaxstaple.scoring import export as export_mod
from jaxstaple.scoring import plots, report, report_files, results
from jaxstaple.scoring.export import TARGETS, export_results


@pytest.fixture(autouse=True)
def _opencv_plots(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "opencv")


# ----------------------------------------------------------------------------- trees

def snapshot(folder) -> dict[str, bytes]:
    """{relative path: bytes} of every file under `folder` (symbolic links not followed)."""
    folder = pathlib.Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def tree(tmp: pathlib.Path, *, trackers=("perfect",), rename=None, full=False) -> dict:
    """ROOT (make_dataset, sequences renamed by `rename`) and OUT with a ground-truth result and times
    per sequence for each of `trackers` (full: make_results' perfect / noisy / partial instead)."""
    root, out = tmp / "data", tmp / "out"
    root.mkdir()
    out.mkdir()
    make_dataset(root)
    for old, new in (rename or {}).items():
        os.rename(root / old, root / new)
    seqs, fails = load_dataset(root)
    assert not fails
    if full:
        make_results(out, seqs)
    for t in trackers:
        for s in seqs:
            write_gt_result(out, t, s)
    return {"root": root, "out": out, "seqs": {s.name: s for s in seqs}}


def with_tree(**kw):
    """A setup: `tree` with these arguments, and a snapshot of OUT as ctx['before']."""
    def setup(tmp):
        ctx = tree(tmp, **kw)
        ctx["before"] = snapshot(ctx["out"])
        return ctx
    return setup


def with_file(rel: str, data, *, then=None, **kw):
    """A setup: `tree`, then OUT/<rel> replaced by `data` (str or bytes; None removes it)."""
    def setup(tmp):
        ctx = tree(tmp, **kw)
        path = ctx["out"] / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if data is None:
            path.unlink()
        elif isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data)
        if then is not None:
            ctx.update(then(tmp, ctx) or {})
        ctx["before"] = snapshot(ctx["out"])
        return ctx
    return setup


# a blank PNG of the report plots' canvas size (io.outputs.PLOT_PNG_SIZE), as an older report left one
PLOT_PNG = cv2.imencode(".png", np.full((720, 960, 3), 255, np.uint8))[1].tobytes()


def rows(n: int, row: str) -> str:
    return "".join(f"{row}\n" for _ in range(n))


ALPHA = 12          # frames of make_dataset's sequences
BETA = 15


# ----------------------------------------------------------------------------- checks

def unchanged(ctx, result):
    """OUT holds exactly what it held before the command."""
    assert snapshot(ctx["out"]) == ctx["before"]


def sources_unchanged(ctx, result):
    """OUT's files from before are byte-identical and no tracker folder was added (an export may add
    its own folder, OUT/export/)."""
    after = snapshot(ctx["out"])
    assert {k: after.get(k) for k in ctx["before"]} == ctx["before"]
    assert results.list_trackers(ctx["out"]) == sorted({k.split(os.sep)[0] for k in ctx["before"]
                                                        if k.endswith(".txt") and os.sep in k})


def no_stray(ctx, result):
    """No hidden temporary file or staging folder left anywhere under the tree."""
    stray = [p for p in pathlib.Path(ctx["tmp"]).rglob(".*") if p.name not in (results.LOCK_FILE, MANIFEST)]
    assert not stray, stray


def _unescaped(text: str, ch: str) -> int:
    return len(re.findall(r"(?<!\\)" + re.escape(ch), text))


def tables_intact(ctx, result):
    """report.csv: every row 13 cells, one per (tracker, sequence) of report.json plus OVERALL;
    report.md: every table row as many unescaped '|' as its header; report.tex: 4 '&' a row."""
    out = ctx["out"]
    rep = json.loads((out / "report.json").read_text())
    table = list(csv.reader(io.StringIO((out / "report.csv").read_text(), newline="")))
    assert all(len(r) == 13 for r in table), table
    pairs = {(r[0], r[1]) for r in table[1:]}
    expected = {(t, s) for t, e in rep["trackers"].items() for s in [*e["sequences"], "OVERALL"]}
    assert pairs == expected
    lines = (out / "report.md").read_text().splitlines()
    header = None
    for line in lines:
        if not line.startswith("|"):
            header = None
            continue
        header = header if header is not None else _unescaped(line, "|")
        assert _unescaped(line, "|") == header, line
    body = (out / "report.tex").read_text().split("\\midrule", 1)[1].split("\\bottomrule")[0]
    for line in body.splitlines():
        if line.strip() and line.strip() != "\\midrule":
            assert _unescaped(line, "&") == 4, line
            stripped = line.replace("$^*$", "")
            assert not any(_unescaped(stripped, c) for c in "$%#_"), line
    assert not re.search(r"[\x00-\x08\x0b-\x1f]", (out / "report.tex").read_text())


def holds(predicate):
    """A check from a predicate (ctx, result) -> bool: it must be true."""
    def check(ctx, result):
        assert predicate(ctx, result), f"predicate false: {predicate.__code__.co_firstlineno}"
    return check


def scored(*names):
    """The report ranks exactly these trackers."""
    def check(ctx, result):
        rep = json.loads((ctx["out"] / "report.json").read_text())
        assert sorted(rep["trackers"]) == sorted(names)
    return check


def zip_holds(*names, zip_rel="exp/perfect.zip"):
    def check(ctx, result):
        assert sorted(zipfile.ZipFile(ctx["tmp"] / zip_rel).namelist()) == sorted(names)
    return check


REPORT = ["report", "{out}", "--root", "{root}"]
SHOW = ["show", "{out}", "--root", "{root}", "--seq", "alpha", "--render", "{tmp}/show.png"]


def export(to, *extra):
    return ["export", "{out}", "--root", "{root}", "--to", to, *extra]


def link(name, target_key=None, target=None):
    """A setup step: {tmp}/<name> a symbolic link to ctx[target_key] (or to `target`, relative to tmp)."""
    def then(tmp, ctx):
        os.symlink(ctx[target_key] if target_key else tmp / target, tmp / name)
        return {name.replace("-", "_"): tmp / name}
    return then


def earlier_export(tmp, ctx):
    """An earlier trackingnet export with a zip into {tmp}/exp, of the whole ROOT; then ROOT loses
    gamma (a smaller selection now)."""
    export_results(ctx["out"], ctx["root"], "trackingnet", export_mod.ExportOptions(dest=tmp / "exp", zip=True))
    shutil.rmtree(ctx["root"] / "gamma")


def stale_file(tmp, ctx):
    (tmp / "exp" / "perfect").mkdir(parents=True)
    (tmp / "exp" / "perfect" / "old_run.txt").write_text("1,2,3,4\n")


def out_parent_dataset_name(tmp, ctx):
    return {"outname": ctx["out"].name, "outparent": ctx["out"].parent}


def got10k_alpha(tmp, ctx):
    """alpha becomes a GOT-10k sequence (its meta.json), and an earlier export left a sequence folder
    of another run in DEST/GOT-10k/perfect."""
    meta = ctx["root"] / "alpha" / "meta.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "dataset": "GOT-10k"}))
    old = tmp / "exp" / "GOT-10k" / "perfect" / "old"
    old.mkdir(parents=True)
    (old / "old_001.txt").write_text("1,2,3,4\n")


def report_before(tmp, ctx):
    """A report already in OUT: ctx['before'] (taken after this) then holds its files."""
    report.build_report(ctx["out"], ctx["root"])


def weird_tracker_case(tag: str, name: str) -> Case:
    """A tracker folder named `name` next to 'perfect': the report's tables keep their columns."""
    return Case(f"report-tracker-name-{tag}", REPORT, code=0, setup=with_tree(trackers=("perfect", name)),
                check=all_of(tables_intact, scored("perfect", name), no_stray))


def weird_sequence_case(tag: str, name: str) -> Case:
    """Sequence alpha renamed `name`: report.csv, .md and .tex keep their columns."""
    return Case(f"report-seq-name-{tag}", REPORT, code=0, setup=with_tree(rename={"alpha": name}),
                check=all_of(tables_intact, no_stray))


# ----------------------------------------------------------------------------- the table

CASES = [
    # --- case 3: export into OUT itself, or into its tracker folders
    *[Case(f"export-dest-is-out-{to}", export(to, "--dest", "{out}"), says=r"results folder itself",
           setup=with_tree(full=True), check=all_of(unchanged, no_stray)) for to in TARGETS],
    Case("export-dest-inside-tracker", export("trackingnet", "--dest", "{out}/perfect/sub"),
         says=r"inside the tracker folder .*perfect", setup=with_tree(), check=unchanged),
    Case("export-dest-inside-tracker-times", export("lasot", "--dest", "{out}/perfect/times"),
         says=r"inside the tracker folder", setup=with_tree(), check=unchanged),
    Case("export-dest-symlink-to-out", export("trackingnet", "--dest", "{tmp}/alias"),
         says=r"results folder itself", setup=with_file("perfect/alpha.txt", rows(ALPHA, "nan,nan,nan,nan"),
                                                         then=link("alias", "out")), check=unchanged),
    Case("export-dest-symlink-into-tracker", export("lasot", "--dest", "{tmp}/alias/x"),
         says=r"inside the tracker folder",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"),
                         then=lambda tmp, ctx: os.symlink(ctx["out"] / "perfect", tmp / "alias")),
         check=unchanged),
    Case("export-pysot-dataset-name-onto-out", export("pysot", "--dest", "{outparent}", "--dataset-name", "{outname}"),
         says=r"among the results", setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"),
                                                    then=out_parent_dataset_name), check=unchanged),
    Case("export-dest-dangling-symlink", export("trackingnet", "--dest", "{tmp}/gone"),
         says=r"symbolic link to .* which does not exist",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=link("gone", target="nowhere")),
         check=unchanged),
    Case("export-dest-is-a-file", export("trackingnet", "--dest", "{out}/perfect/alpha.txt"), says=r"is a file",
         setup=with_tree(), check=unchanged),
    Case("export-dest-in-out-not-a-tracker", export("lasot", "--dest", "{out}/submission"), code=0,
         setup=with_tree(full=True), check=all_of(sources_unchanged, no_stray)),
    Case("export-trackingnet-nan-rows-stay-in-source", export("trackingnet", "--dest", "{tmp}/exp"), code=0,
         setup=with_tree(), check=all_of(unchanged, lambda ctx, r: (ctx["tmp"] / "exp/perfect/beta.txt")
                                         .read_text().splitlines()[4] == "0,0,0,0")),
    *[Case(f"export-default-dest-{to}", export(to), code=0, setup=with_tree(full=True),
           check=all_of(sources_unchanged, no_stray)) for to in TARGETS],
    # --- case 22: names that would leave --dest
    Case("export-dataset-name-dotdot", export("pysot", "--dest", "{tmp}/exp", "--dataset-name", "../../x"),
         says=r"--dataset-name '\.\./\.\./x' must be a plain folder name", setup=with_tree(),
         check=all_of(unchanged, lambda ctx, r: not (ctx["tmp"].parent / "x").exists())),
    Case("export-dataset-name-slash", export("got10k", "--dest", "{tmp}/exp", "--dataset-name", "a/b"),
         says=r"plain folder name", setup=with_tree(), check=unchanged),
    Case("export-dataset-name-dot", export("got10k", "--dest", "{tmp}/exp", "--dataset-name", ".."),
         says=r"plain folder name", setup=with_tree(), check=unchanged),
    Case("export-param-dotdot", export("pytracking", "--dest", "{tmp}/exp", "--param", "../../x"),
         says=r"--param '\.\./\.\./x' must be a plain folder name", setup=with_tree(),
         check=all_of(unchanged, lambda ctx, r: not (ctx["tmp"].parent / "x").exists())),
    Case("export-param-absolute", export("pytracking", "--dest", "{tmp}/exp", "--param", "/tmp/x"),
         says=r"plain folder name", setup=with_tree(), check=unchanged),
    Case("export-tracker-dotdot", export("trackingnet", "--trackers", ".."), says=r"plain name", setup=with_tree(),
         check=unchanged),
    Case("export-unknown-tracker", export("trackingnet", "--trackers", "ghost"), says=r"ghost does not exist",
         setup=with_tree(), check=unchanged),
    # --- case 4: the server zip holds exactly this export's files
    # a result file an export would leave beside its own in a tracker folder (a toolkit would score both) is
    # refused since the twentieth look (before: exit 0, the zip right but the folder mixed)
    Case("export-zip-stale-file", export("trackingnet", "--dest", "{tmp}/exp", "--zip"),
         says=r"holds 1 result file this export does not write \(old_run\.txt\)",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=stale_file),
         check=lambda ctx, r: (ctx["tmp"] / "exp" / "perfect" / "old_run.txt").read_text() == "1,2,3,4\n"
         and not (ctx["tmp"] / "exp" / "perfect" / "alpha.txt").exists()),
    Case("export-zip-after-larger-root", export("trackingnet", "--dest", "{tmp}/exp", "--zip"),
         says=r"holds 1 result file this export does not write \(gamma\.txt\)",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=earlier_export),
         check=lambda ctx, r: (ctx["tmp"] / "exp" / "perfect" / "gamma.txt").is_file()),
    Case("export-zip-dot-named-sequence", export("trackingnet", "--dest", "{tmp}/exp", "--zip"), code=0,
         setup=with_tree(rename={"alpha": ".alpha"}), check=zip_holds(".alpha.txt", "beta.txt", "gamma.txt")),
    Case("export-got10k-zip-stale-sequence", export("got10k", "--dest", "{tmp}/exp", "--zip"),
         says=r"holds 1 result file this export does not write \(old/old_001\.txt\)",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=got10k_alpha),
         check=lambda ctx, r: not (ctx["tmp"] / "exp" / "GOT-10k" / "perfect.zip").exists()),
    Case("export-no-complete-results", export("trackingnet", "--dest", "{tmp}/exp", "--trackers", "perfect"),
         says=r"no complete results", setup=with_file("perfect/alpha.txt", "1,2,3,4\n", then=lambda tmp, ctx: [
             (ctx["out"] / "perfect" / f"{s}.txt").write_text("1,2,3,4\n") for s in ("beta", "gamma")] and None),
         check=unchanged),
    Case("export-zip-wrong-target", export("pysot", "--zip"), says=r"--zip packs", setup=with_tree(), check=unchanged),
    # --- export reads results with the report's reader
    Case("export-malformed-result", export("trackingnet", "--dest", "{tmp}/exp"),
         says=r"alpha\.txt: line 3: cannot parse",
         setup=with_file("perfect/alpha.txt", rows(2, "1,2,3,4") + "x,y,z,w\n" + rows(ALPHA - 3, "1,2,3,4")),
         check=unchanged),
    Case("export-short-result-is-missing", export("trackingnet", "--dest", "{tmp}/exp"), code=0,
         setup=with_file("perfect/alpha.txt", "1,2,3,4\n"), check=unchanged),
    Case("export-huge-value", export("trackingnet", "--dest", "{tmp}/exp"), says=r"line 1: value 1e\+300 is beyond",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1e300,1,5,5")), check=unchanged),

    # --- case 6: a tracker that cannot be scored is never silently absent
    Case("report-named-tracker-all-short", [*REPORT, "--trackers", "perfect,x"],
         says=r"tracker x: nothing can be scored: .*x/alpha\.txt: 1 lines, expected 12",
         setup=with_file("x/alpha.txt", "1,2,3,4\n", then=lambda tmp, ctx: [
             (ctx["out"] / "x" / f"{s}.txt").write_text("1,2,3,4\n") for s in ("beta", "gamma")] and None),
         check=unchanged),
    Case("report-named-tracker-all-garbage", [*REPORT, "--trackers", "perfect,x"],
         says=r"x/alpha\.txt: line 1 has 1 values",
         setup=with_file("x/alpha.txt", rows(ALPHA, "garbage")), check=unchanged),
    Case("report-named-tracker-no-files", [*REPORT, "--trackers", "perfect,x"],
         says=r"tracker x: nothing can be scored: .*holds no result file",
         setup=with_file("x/notes.txt", "hello\n"), check=unchanged),
    Case("report-unnamed-unscorable-tracker-shown", REPORT, code=0,
         setup=with_file("x/alpha.txt", "1,2,3,4\n"),
         check=all_of(lambda ctx, r: "not scored: x: " in r.stdout and "not scored: x: " in
                      (ctx["out"] / "report.md").read_text(), scored("perfect"))),
    Case("report-unknown-tracker", [*REPORT, "--trackers", "perfect,ghost"], says=r"ghost does not exist",
         setup=with_tree(), check=unchanged),
    Case("report-ok", REPORT, code=0, setup=with_tree(full=True),
         check=all_of(tables_intact, scored("perfect", "noisy", "partial"), no_stray)),

    # --- case 9: names that are table syntax
    weird_sequence_case("comma", "a,b"),
    weird_sequence_case("pipe", "a|b"),
    weird_sequence_case("double-quote", 'a"b'),
    weird_sequence_case("apostrophe", "a'b"),
    weird_sequence_case("dollar-amp-percent-hash", "a$b&c%d#e"),
    weird_sequence_case("unicode", "Größe-ß-目标"),
    weird_sequence_case("pipe-comma-quote", 'x|y,"z"'),
    weird_tracker_case("comma", "t,1"),
    weird_tracker_case("pipe", "t|1"),
    weird_tracker_case("double-quote", 't"1'),
    weird_tracker_case("apostrophe", "t'1"),
    weird_tracker_case("dollar", "t$1"),
    weird_tracker_case("ampersand", "t&1"),
    weird_tracker_case("percent", "t%1"),
    weird_tracker_case("hash", "t#1"),
    weird_tracker_case("newline", "t\n1"),
    weird_tracker_case("tab", "t\t1"),
    weird_tracker_case("angle-brackets", "t<1>"),
    weird_tracker_case("unicode", "Träcker-目标"),
    Case("report-compare-pipe-names", [*REPORT, "--compare", "t|1,perfect"], code=0,
         setup=with_tree(trackers=("perfect", "t|1")), check=tables_intact),
    Case("report-tracker-backslash-folder", REPORT, says=r"cannot name a result file",
         setup=with_file("a\\b/alpha.txt", rows(ALPHA, "1,1,5,5")),
         check=unchanged),

    # --- malformed result files of every kind (OUT/perfect/alpha.txt): an error naming file and line
    Case("result-3-columns", REPORT, says=r"alpha\.txt: line 1 has 3 values, expected 4",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,2,3")), check=unchanged),
    Case("result-5-columns", REPORT, says=r"alpha\.txt: line 1 has 5 values, expected 4",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,2,3,4,5")), check=unchanged),
    Case("result-mot-6-columns", REPORT, says=r"line 1 has 6 values",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,10,10,20,20")), check=unchanged),
    Case("result-text", REPORT, says=r"alpha\.txt: line 1: cannot parse 'left,top,width,height'",
         setup=with_file("perfect/alpha.txt", "left,top,width,height\n" + rows(ALPHA - 1, "1,2,3,4")),
         check=unchanged),
    Case("result-inf", REPORT, says=r"alpha\.txt: line 1: infinite value",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "inf,1,5,5")), check=unchanged),
    Case("result-1e999", REPORT, says=r"infinite value", setup=with_file("perfect/alpha.txt", rows(ALPHA, "1e999,1,5,5")),
         check=unchanged),
    Case("result-1e300", REPORT, says=r"alpha\.txt: line 1: value 1e\+300 is beyond",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1e300,1e300,1e300,1e300")), check=unchanged),
    Case("result-binary", REPORT, says=r"alpha\.txt: line 1: not UTF-8",
         setup=with_file("perfect/alpha.txt", b"\xff\xfe\x00\x01" * 40), check=unchanged),
    Case("result-blank-line-inside", REPORT, says=r"alpha\.txt: line 3 has 0 values",
         setup=with_file("perfect/alpha.txt", rows(2, "1,2,3,4") + "\n" + rows(ALPHA - 2, "1,2,3,4")),
         check=unchanged),
    Case("result-comma-decimals", REPORT, says=r"alpha\.txt: line 1: both ',' and ';'.*comma decimals",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "51,5;47,0;25,0;62,0")), check=unchanged),
    # the ground truth's row rules hold for result files too (before: read as 4 values / as 10, silently)
    Case("result-empty-value", REPORT, says=r"alpha\.txt: line 1: value 2 is empty",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "10,,20,30,40")), check=unchanged),
    Case("result-underscore-digits", REPORT, says=r"alpha\.txt: line 1: cannot parse '1_0,2,3,4'",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1_0,2,3,4")), check=unchanged),
    # ... and what a report accepts: a miss, an empty box, separators, a short file (incomplete)
    Case("result-nan-rows-are-misses", REPORT, code=0,
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "nan,nan,nan,nan")),
         check=holds(lambda ctx, r: json.loads((ctx["out"] / "report.json").read_text())
         ["trackers"]["perfect"]["sequences"]["alpha"]["precision_20"] == 0.0)),
    Case("result-negative-size-is-empty-box", REPORT, code=0,
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "100,100,-5,-5"))),
    Case("result-tabs-spaces-semicolons", REPORT, code=0,
         setup=with_file("perfect/alpha.txt", rows(4, "1\t2\t3\t4") + rows(4, "1 2 3 4") + rows(4, "1;2;3;4"))),
    Case("result-empty-file-is-incomplete", REPORT, code=0, setup=with_file("perfect/alpha.txt", ""),
         check=holds(lambda ctx, r: "incomplete 1 (alpha)" in (ctx["out"] / "report.md").read_text())),
    Case("result-one-line-too-many-is-incomplete", REPORT, code=0,
         setup=with_file("perfect/alpha.txt", rows(ALPHA + 1, "1,2,3,4")),
         check=holds(lambda ctx, r: "incomplete 1 (alpha)" in (ctx["out"] / "report.md").read_text())),
    Case("result-beyond-int32-is-scored", REPORT, code=0,
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "3e9,-3e9,4e9,5e9"))),
    # --- times files: absent is allowed (no FPS), anything else but one duration per frame is an error
    Case("times-missing-no-fps", REPORT, code=0, setup=with_file("perfect/times/alpha_time.txt", None),
         check=holds(lambda ctx, r: json.loads((ctx["out"] / "report.json").read_text())
         ["trackers"]["perfect"]["sequences"]["alpha"]["fps"] is None)),
    Case("times-short", REPORT, says=r"times file .*alpha_time\.txt: 11 lines, expected 12",
         setup=with_file("perfect/times/alpha_time.txt", rows(ALPHA - 1, "0.01")), check=unchanged),
    Case("times-negative", REPORT, says=r"alpha_time\.txt: line 1: time -0\.5 is not a duration",
         setup=with_file("perfect/times/alpha_time.txt", "-0.5\n" + rows(ALPHA - 1, "0.6")), check=unchanged),
    Case("times-nan", REPORT, says=r"alpha_time\.txt: line 2: time nan is not a duration",
         setup=with_file("perfect/times/alpha_time.txt", "0.1\nnan\n" + rows(ALPHA - 2, "0.1")), check=unchanged),
    Case("times-inf", REPORT, says=r"alpha_time\.txt: line 1: infinite",
         setup=with_file("perfect/times/alpha_time.txt", rows(ALPHA, "inf")), check=unchanged),
    Case("times-text", REPORT, says=r"alpha_time\.txt: line 1: cannot parse",
         setup=with_file("perfect/times/alpha_time.txt", rows(ALPHA, "fast")), check=unchanged),
    Case("times-two-columns", REPORT, says=r"alpha_time\.txt: line 1 has 2 values, expected 1",
         setup=with_file("perfect/times/alpha_time.txt", rows(ALPHA, "0.1,0.2")), check=unchanged),

    # --- OUT and --include problems
    Case("report-empty-out", REPORT, says=r"no results in", setup=lambda tmp: {**tree(tmp, trackers=()), "before": {}},
         check=unchanged),
    Case("report-out-is-a-file", ["report", "{out}/perfect/alpha.txt", "--root", "{root}"], says=r"is a file, not a folder",
         setup=with_tree(), check=unchanged),
    Case("report-out-missing", ["report", "{tmp}/nope", "--root", "{root}"], says=r"nope does not exist",
         setup=with_tree(), check=unchanged),
    Case("report-out-dangling-symlink", ["report", "{tmp}/gone", "--root", "{root}"],
         says=r"gone is a symbolic link to .*nowhere, which does not exist",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=link("gone", target="nowhere")),
         check=unchanged),
    Case("report-include-no-equals", [*REPORT, "--include", "ext"], says=r"--include takes NAME=PATH", setup=with_tree(),
         check=unchanged),
    Case("report-include-missing-folder", [*REPORT, "--include", "ext={tmp}/nope"], says=r"no such folder",
         setup=with_tree(), check=unchanged),
    Case("report-include-name-clash", [*REPORT, "--include", "perfect={out}/perfect"], says=r"already has a tracker",
         setup=with_tree(), check=unchanged),
    Case("report-include-dotdot-name", [*REPORT, "--include", "..={out}/perfect"], says=r"cannot name a result file",
         setup=with_tree(), check=unchanged),
    Case("report-include-all-malformed", [*REPORT, "--include", "ext={tmp}/ext"],
         says=r"tracker ext: nothing can be scored: .*ext/alpha\.txt: line 1",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=lambda tmp, ctx: [
             (tmp / "ext").mkdir(), *[(tmp / "ext" / f"{s}.txt").write_text("what\n") for s in ("alpha", "beta", "gamma")]]
             and None), check=unchanged),
    Case("report-include-ok", [*REPORT, "--include", "ext={out}/perfect"], code=0, setup=with_tree(),
         check=scored("perfect", "ext")),
    # before (abf1351, the hostile round's F-223): alpha.txt beside Alpha.txt made 'ext' incomplete (2/3) with
    # no word why, and the report was written
    Case("report-include-two-spellings", [*REPORT, "--include", "ext={tmp}/ext"],
         says=r"ext: several result files for sequence 'alpha': Alpha\.txt, alpha\.txt",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=lambda tmp, ctx: [
             (tmp / "ext").mkdir(), *[(tmp / "ext" / f"{s}.txt").write_text(rows(ALPHA, "1,1,5,5"))
                                      for s in ("alpha", "Alpha", "beta", "gamma")]] and None), check=unchanged),
    # before (abf1351, the hostile round's F-617): a tracker folder named plots was neither scored nor listed as
    # left out, and the report wrote its plots among that tracker's results
    # before (abf1351, the hostile round's F-480): a sequence the --ranges table made unloadable left the report
    # with exit 0 and a table saying nothing of it (only report.md / report.json listed it)
    Case("report-a-sequence-not-loaded", [*REPORT, "--ranges", "{tmp}/ranges.csv"], code=1, one_line=False,
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=lambda tmp, ctx: (tmp / "ranges.csv")
                         .write_text("name,start,end\nalpha,3,400\n") and None),
         check=holds(lambda ctx, r: re.search(r"1 not loaded \(not in the report\):\n  alpha: ",
                                                                r.stdout) is not None)),
    Case("report-tracker-named-plots", REPORT, says=r"plots holds result files .*a tracker cannot be named 'plots'",
         setup=with_file("plots/alpha.txt", rows(ALPHA, "1,1,5,5")), check=unchanged),
    Case("report-highlight-unknown", [*REPORT, "--highlight", "ghost"], says=r"--highlight: unknown tracker",
         setup=with_tree(), check=unchanged),
    Case("report-json-is-a-folder", REPORT, says=r"out/report\.json: Is a directory",
         setup=with_file("report.json/keep.txt", "mine"), check=all_of(unchanged, no_stray)),
    Case("report-plots-is-a-file", REPORT, says=r"out/plots",
         setup=with_file("plots", "a file where the plots go"), check=all_of(unchanged, no_stray)),
    Case("report-again-same-bytes", REPORT, code=0, setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"),
                                                                     then=report_before),
         check=all_of(unchanged, no_stray)),
    Case("times-is-a-folder", REPORT, says=r"alpha_time\.txt: Is a directory",
         setup=with_file("perfect/times/alpha_time.txt", None, then=lambda tmp, ctx: (
             ctx["out"] / "perfect" / "times" / "alpha_time.txt").mkdir()), check=unchanged),
    # an older report's plot (the plots' canvas: what the guard adopts under a plot's name) is removed
    Case("report-stale-plots-replaced", REPORT, code=0,
         setup=with_file("plots/attr_OLD_precision.png", PLOT_PNG, then=lambda tmp, ctx: (ctx["out"] / "plots" / "mine.txt")
                         .write_text("kept") and None),
         check=holds(lambda ctx, r: not (ctx["out"] / "plots/attr_OLD_precision.png").exists()
         and (ctx["out"] / "plots/mine.txt").read_text() == "kept")),

    # --- case 14 (and 24): show on what report scores
    Case("show-beyond-int32", SHOW, code=0, setup=with_file("perfect/alpha.txt", rows(ALPHA, "3e9,-3e9,4e9,5e9")),
         check=holds(lambda ctx, r: (ctx["tmp"] / "show.png").stat().st_size > 0)),
    Case("show-negative-beyond-int32", SHOW, code=0, setup=with_file("perfect/alpha.txt", rows(ALPHA, "-5e12,-5e12,1e13,1e13"))),
    Case("show-nan-rows", SHOW, code=0, setup=with_file("perfect/alpha.txt", rows(ALPHA, "nan,nan,nan,nan"))),
    Case("show-1e300", SHOW, says=r"tracker perfect: .*alpha\.txt: line 1: value 1e\+300 is beyond",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1e300,1,5,5")),
         check=holds(lambda ctx, r: not (ctx["tmp"] / "show.png").exists())),
    Case("show-malformed", SHOW, says=r"alpha\.txt: line 1 has 3 values",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,2,3"))),
    Case("show-unknown-sequence", ["show", "{out}", "--root", "{root}", "--seq", "nope"], says=r"--seq nope",
         setup=with_tree(), check=unchanged),

    # --- eval's resume and case 19: a dangling OUT (neither tracks a frame: no compile)
    Case("eval-resume-all-complete", ["eval", "{root}", "--trackers", "staple", "--out", "{out}", "--no-progress"],
         code=0, setup=with_tree(trackers=("staple",)),
         check=holds(lambda ctx, r: "0 done, 3 already complete, 0 failed" in r.stdout
                     and (ctx["out"] / "report.json").is_file())),
    Case("eval-out-dangling-symlink", ["eval", "{root}", "--trackers", "staple", "--out", "{tmp}/gone"],
         says=r"gone is a symbolic link to .*nowhere, which does not exist",
         setup=with_file("perfect/alpha.txt", rows(ALPHA, "1,1,5,5"), then=link("gone", target="nowhere")),
         check=holds(lambda ctx, r: not (ctx["tmp"] / "nowhere").exists())),
]


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_scoring(case, tmp_path):
    run_case(case, tmp_path)


# ----------------------------------------------------------------------------- full disks and interrupted writes

def _main(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    import contextlib
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def _disk_full_after(monkeypatch, ok_writes: int):
    """Every atomic write after the first `ok_writes` raises ENOSPC naming its file, as a full file
    system does (results' writer, and the plots' own reference to it)."""
    real = results.atomic_write_bytes
    count = {"n": 0}

    def write(path, data):
        count["n"] += 1
        if count["n"] > ok_writes:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data)

    monkeypatch.setattr(results, "atomic_write_bytes", write)
    monkeypatch.setattr(plots, "atomic_write_bytes", write)
    return count


REPORT_FILES = ("report.json", "report.md", "report.csv", "report.tex")


def _report_state(out: pathlib.Path) -> dict:
    return {k: v for k, v in snapshot(out).items() if k in REPORT_FILES or k.startswith("plots")}


@pytest.mark.parametrize("ok_writes", [0, 2, 5])
def test_eval_report_full_disk_exits_nonzero_and_keeps_the_old_report(tmp_path, monkeypatch, ok_writes):
    """Case 8: eval (every sequence already complete: nothing tracked, no compile) ends with a report
    that a full disk stops after `ok_writes` files: exit 1, the reason on stderr naming OUT's file,
    and the previous report (json, md, csv, tex, plots) exactly as it was: all or nothing."""
    ctx = tree(tmp_path, trackers=("staple",))
    assert _main(["report", ctx["out"], "--root", ctx["root"]])[0] == 0
    old = _report_state(ctx["out"])
    for s in ctx["seqs"].values():          # the next report would differ: a second tracker
        write_gt_result(ctx["out"], "other", s)
    _disk_full_after(monkeypatch, ok_writes)
    code, stdout, stderr = _main(["eval", ctx["root"], "--trackers", "staple", "--out", ctx["out"], "--no-progress"])
    assert code == 1, (stdout, stderr)
    assert "3 already complete" in stdout
    assert re.search(r"no report: .*out/(report\.|plots/).*No space left on device", stderr), stderr
    assert ".report." not in stderr                     # the file meant, not the staged one
    assert _report_state(ctx["out"]) == old
    assert not list(ctx["out"].glob(".report.*"))


def test_report_full_disk_is_one_line_and_keeps_the_old_report(tmp_path, monkeypatch):
    ctx = tree(tmp_path, trackers=("perfect",))
    assert _main(["report", ctx["out"], "--root", ctx["root"]])[0] == 0
    old = _report_state(ctx["out"])
    write_gt_result(ctx["out"], "other", ctx["seqs"]["alpha"])
    _disk_full_after(monkeypatch, 4)            # json, md, csv, tex written: the plots fail
    code, _, stderr = _main(["report", ctx["out"], "--root", ctx["root"]])
    assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
    assert re.search(r"out/plots/precision\.png: No space left on device", stderr), stderr
    assert _report_state(ctx["out"]) == old and not list(ctx["out"].glob(".report.*"))


def test_report_rename_failure_puts_the_old_files_back(tmp_path, monkeypatch):
    """A rename that fails half way through the swap (say the third) restores what was renamed."""
    ctx = tree(tmp_path, trackers=("perfect",))
    assert _main(["report", ctx["out"], "--root", ctx["root"]])[0] == 0
    old = _report_state(ctx["out"])
    write_gt_result(ctx["out"], "other", ctx["seqs"]["alpha"])
    real, moved_in = os.replace, []

    def replace(src, dst):
        staged_in = ".report." in str(src) and ".old" not in str(src) and ".report." not in str(dst)
        if staged_in and len(moved_in) < 3:       # a staged file renamed into OUT: the third one fails
            moved_in.append(dst)
            if len(moved_in) == 3:
                raise OSError(errno.EXDEV, os.strerror(errno.EXDEV))
        return real(src, dst)

    monkeypatch.setattr(report_files.os, "replace", replace)
    code, _, stderr = _main(["report", ctx["out"], "--root", ctx["root"]])
    assert code == 2 and len(moved_in) == 3 and "out/" in stderr, stderr
    assert _report_state(ctx["out"]) == old and not list(ctx["out"].glob(".report.*"))


def test_lock_file_on_a_full_disk_is_named(tmp_path, monkeypatch):
    """Case 19: ENOSPC while eval writes its pid into the lock file: one line naming the lock file."""
    ctx = tree(tmp_path, trackers=("staple",))

    def pwrite(fd, data, offset):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))     # what os.pwrite raises: no file name

    monkeypatch.setattr(results.os, "pwrite", pwrite)
    code, _, stderr = _main(["eval", ctx["root"], "--trackers", "staple", "--out", ctx["out"], "--no-progress"])
    assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
    assert re.search(r"out/\.jaxstaple-eval\.lock: No space left on device", stderr), stderr


def test_staged_file_on_a_full_disk_names_the_target(tmp_path, monkeypatch):
    """Case 19: a StagedFile whose flush hits a full disk names the file asked for; the old one stays."""
    from jaxstaple.io.staging import StagedFile
    target = tmp_path / "boxes.txt"
    target.write_text("1.000,2.000,3.000,4.000\n")     # a box file (what track writes): the guard replaces it
    staged = StagedFile(target, "--out")
    staged.open().write("new\n")

    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OSError) as info:
        staged.commit()
    monkeypatch.undo()
    staged.discard()
    assert info.value.filename == str(target) and info.value.errno == errno.ENOSPC
    assert target.read_text() == "1.000,2.000,3.000,4.000\n" and sorted(p.name for p in tmp_path.iterdir()) == ["boxes.txt"]


# ----------------------------------------------------------------------------- resume: what "done" means

def test_done_needs_both_files_and_the_box_file_comes_last(tmp_path, monkeypatch):
    """Case 10: a box file with the right number of lines is not a finished sequence without its
    times file; a write cut short after the times (the box file last) leaves no box file, so the
    new times never pair with the old boxes."""
    ctx = tree(tmp_path, trackers=())
    seq = ctx["seqs"]["alpha"]
    rng = np.random.default_rng(0)
    (ctx["out"] / "staple").mkdir()
    boxes = ctx["out"] / "staple" / "alpha.txt"
    # an earlier box file of jaxstaple's (its record names it: a lone box file of the user's is never replaced)
    from jaxstaple.io import outputs
    outputs.write_text(boxes, "".join(f"{x:.3f},{y:.3f},{w:.3f},{h:.3f}\n" for x, y, w, h in rng.uniform(0, 100, (ALPHA, 4))),
                       root=ctx["out"])
    assert not results.is_done(ctx["out"], "staple", seq)          # random boxes, no times file
    times = ctx["out"] / "staple" / "times" / "alpha_time.txt"
    times.parent.mkdir()
    times.write_text(rows(ALPHA - 1, "0.01"))
    assert not results.is_done(ctx["out"], "staple", seq)          # a short times file
    times.write_text(rows(ALPHA, "-0.01"))
    assert not results.is_done(ctx["out"], "staple", seq)          # negative times
    times.unlink()

    def cut(*args, **kw):
        raise KeyboardInterrupt          # the run is stopped between the times file and the box file

    monkeypatch.setattr(results, "write_boxes", cut)
    with pytest.raises(KeyboardInterrupt):
        results.write_result(ctx["out"], "staple", seq, seq.gt_xywh, np.full(ALPHA, 0.02))
    monkeypatch.undo()
    assert times.is_file() and not boxes.exists()    # the random boxes never pair with the new times
    assert not results.is_done(ctx["out"], "staple", seq)
    results.write_result(ctx["out"], "staple", seq, seq.gt_xywh, np.full(ALPHA, 0.02))
    assert results.is_done(ctx["out"], "staple", seq)


def test_eval_resume_redoes_boxes_without_times(tmp_path):
    """Case 10 as eval sees it: its list of sequences to run (`is_done`) holds the one whose box file
    eval did not write (no compile: the list is checked, not run)."""
    from jaxstaple.run import evaluation as runner
    ctx = tree(tmp_path, trackers=("staple",))
    (ctx["out"] / "staple" / "times" / "beta_time.txt").unlink()
    assert "results.is_done(out, spec.name, s, options.accept_damaged)" in pathlib.Path(runner.__file__).read_text()
    todo = [s for s in ctx["seqs"].values() if not results.is_done(ctx["out"], "staple", s)]
    assert [s.name for s in todo] == ["beta"]


# ----------------------------------------------------------------------------- huge values: one line, no warnings

@pytest.mark.parametrize("command", ["report", "show", "export"])
def test_huge_values_give_one_line_without_numpy_warnings(tmp_path, command):
    """Case 24: 1e300 in a result file is refused by the reader before any arithmetic: exit 2, one
    line, and no RuntimeWarning (turned into errors here, so one would fail the command)."""
    ctx = tree(tmp_path)
    (ctx["out"] / "perfect" / "alpha.txt").write_text(rows(ALPHA, "1e300,1e300,1e300,1e300"))
    argv = {"report": ["report", ctx["out"], "--root", ctx["root"]],
            "show": ["show", ctx["out"], "--root", ctx["root"], "--seq", "alpha", "--render", tmp_path / "s.png"],
            "export": ["export", ctx["out"], "--root", ctx["root"], "--to", "pysot", "--dest", tmp_path / "exp"]}[command]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code, _, stderr = _main(argv)
    assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
    assert "alpha.txt: line 1: value 1e+300 is beyond" in stderr


def test_export_zip_names_match_the_summary(tmp_path):
    """Case 4: the summary's count of exported sequences is the zip's count of entries."""
    ctx = tree(tmp_path, rename={"alpha": ".alpha"})
    summary = export_results(ctx["out"], ctx["root"], "trackingnet", export_mod.ExportOptions(dest=tmp_path / "exp", zip=True))
    names = zipfile.ZipFile(tmp_path / "exp" / "perfect.zip").namelist()
    assert len(names) == len(summary.trackers["perfect"].exported) == 3


def test_export_guard_refuses_every_path_among_the_results(tmp_path):
    """The guard behind case 3: OUT itself, a .txt directly in a folder of OUT, anything in a tracker
    folder; fine elsewhere in OUT (OUT/export/...) and outside it."""
    ctx = tree(tmp_path)
    guard = export_mod._OutGuard(ctx["out"], ["perfect"])
    for bad in ("x.txt", "new/alpha.txt", "perfect/deep/er/alpha.txt"):
        with pytest.raises(cli.UserError, match="among the results"):
            guard(ctx["out"] / bad)
    for good in (ctx["out"] / "export/pysot/OTB100/perfect/alpha.txt", ctx["out"] / "sub/perfect.zip",
                 tmp_path / "elsewhere/alpha.txt"):
        assert guard(good) == good


def test_a_reader_that_goes_away_does_not_cut_the_report_short(tmp_path):
    # before (abf1351, the hostile round's F-503): `jaxstaple eval ... | head -1` ended in "jaxstaple eval:
    # error: Broken pipe", exit 2, for a run that had done its work (and a print half way would stop it there)
    import subprocess
    import sys
    ctx = tree(tmp_path)
    env = {**os.environ, "JAXSTAPLE_PLOTS": "opencv"}
    proc = subprocess.Popen([sys.executable, "-m", "jaxstaple.cli", "report", str(ctx["out"]), "--root",
                             str(ctx["root"])], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    proc.stdout.close()                 # the reader is gone before the first line
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0 and stderr == "", stderr
    assert json.loads((ctx["out"] / "report.json").read_text())["trackers"]["perfect"]["num_sequences"] == 3


# ----------------------------------------------------------------------------- a twentieth look: an interrupted swap
# before (the hostile round's F3): `_swap_in` undid its renames only on OSError, so Ctrl-C or SIGTERM during the
# swap left OUT with part of each report and `write_report`'s cleanup deleted the old one's files (hidden in the
# stage's .old/); a SIGKILL left them there for good, and no later report looked

_SWAP_OLD_FILES = 13            # the base's old report: 4 texts and 9 plots, all moved out (2 of them stale LR plots)
_SWAP_MOVES = 2 * 13            # then the new report's 4 texts and 9 plots (2 SV plots the old one lacks) moved in


def _swap_move(src, dst) -> bool:
    """Whether an os.replace is one of the swap's: between the stage and OUT (not a write inside the stage)."""
    return (".report." in str(src)) != (".report." in str(dst))


@pytest.fixture(scope="module")
def swap_base(tmp_path_factory):
    """OUT holding a complete report of 'perfect' drawn with ROOT's alpha set aside (plots of FM, FOC/OV, LR), and
    ROOT with alpha back and gamma set aside, 'other' added: the next report changes every text and plot, draws
    SV plots the old one lacks and leaves its LR plots stale. (the tree, the old report's files)."""
    tmp = tmp_path_factory.mktemp("swap")
    ctx = tree(tmp, trackers=("perfect",))
    root, away = ctx["root"], tmp / "away"
    away.mkdir()
    os.rename(root / "alpha", away / "alpha")
    assert _main(["report", ctx["out"], "--root", root])[0] == 0
    os.rename(away / "alpha", root / "alpha")
    os.rename(root / "gamma", away / "gamma")
    for name in ("alpha", "beta"):
        write_gt_result(ctx["out"], "other", ctx["seqs"][name])
    old = _report_state(ctx["out"])
    check = tmp_path_factory.mktemp("swap_new") / "t"
    shutil.copytree(tmp, check, symlinks=True)
    assert _main(["report", check / "out", "--root", check / "data"])[0] == 0
    new = _report_state(check / "out")
    assert len(old) == len(new) == _SWAP_OLD_FILES and not set(old.items()) & set(new.items())
    return tmp, old


def _swap_copy(swap_base, tmp_path) -> tuple[pathlib.Path, pathlib.Path]:
    """(OUT, ROOT) of a fresh copy of the swap base."""
    shutil.copytree(swap_base[0], tmp_path / "t", symlinks=True)
    return tmp_path / "t" / "out", tmp_path / "t" / "data"


def _new_report_here(swap_base, tmp_path) -> dict:
    """The files of the new report written uninterrupted into a fresh copy at `_swap_copy`'s place (its texts
    name the paths), which replaces what the test left there."""
    shutil.rmtree(tmp_path / "t")
    out, root = _swap_copy(swap_base, tmp_path)
    assert _main(["report", out, "--root", root])[0] == 0
    return _report_state(out)


def _interrupt_swap_at(monkeypatch, at: set, exc, when: str) -> dict:
    """os.replace raises `exc` on the swap's renames numbered `at` (1-based), `when` 'before' the rename is done
    or 'after' it (the signal landing as the rename returns)."""
    real, count = os.replace, {"n": 0, "raised": 0}

    def replace(src, dst):
        swap = _swap_move(src, dst)
        count["n"] += swap
        hit = swap and count["n"] in at
        if hit and when == "before":
            count["raised"] += 1
            raise exc
        real(src, dst)
        if hit:
            count["raised"] += 1
            raise exc

    monkeypatch.setattr(report_files.os, "replace", replace)
    return count


def _assert_old_report(out: pathlib.Path, old: dict) -> None:
    assert _report_state(out) == old          # byte for byte, no file more or less
    assert not list(out.glob(".report.*"))


@pytest.mark.parametrize("when", ["before", "after"])
@pytest.mark.parametrize("k", [1, 2, 7, _SWAP_OLD_FILES, _SWAP_OLD_FILES + 1, 20, _SWAP_MOVES])
def test_ctrl_c_during_the_swap_keeps_the_old_report(swap_base, tmp_path, monkeypatch, k, when):
    """Ctrl-C on the swap's k-th rename (moving the old files out, then the new ones in): exit 130 with one
    line, and OUT holds the old report exactly."""
    out, root = _swap_copy(swap_base, tmp_path)
    count = _interrupt_swap_at(monkeypatch, {k}, KeyboardInterrupt(), when)
    code, _, stderr = _main(["report", out, "--root", root])
    assert count["raised"] == 1 and code == 130, (count, code, stderr)
    assert stderr.strip().splitlines()[-1] == "jaxstaple: interrupted", stderr
    _assert_old_report(out, swap_base[1])


@pytest.mark.parametrize("k,when", [(3, "after"), (_SWAP_OLD_FILES + 1, "before"), (22, "after")])
def test_sigterm_during_the_swap_keeps_the_old_report(swap_base, tmp_path, monkeypatch, k, when):
    """SIGTERM (`Terminated`) on the k-th rename: exit 143, the old report whole."""
    from jaxstaple.io.interrupts import Terminated
    out, root = _swap_copy(swap_base, tmp_path)
    count = _interrupt_swap_at(monkeypatch, {k}, Terminated(), when)
    code, _, stderr = _main(["report", out, "--root", root])
    assert count["raised"] == 1 and code == 143, (count, code, stderr)
    _assert_old_report(out, swap_base[1])


@pytest.mark.parametrize("k,when", [(5, "before"), (_SWAP_MOVES - 1, "after")])
def test_any_exception_during_the_swap_keeps_the_old_report_and_goes_on_unchanged(swap_base, tmp_path, monkeypatch,
                                                                                  k, when):
    """Not only interrupts: a SystemExit(143) on the k-th rename goes on as it was, the old report whole."""
    out, root = _swap_copy(swap_base, tmp_path)
    count = _interrupt_swap_at(monkeypatch, {k}, SystemExit(143), when)
    with pytest.raises(SystemExit) as info:
        _main(["report", out, "--root", root])
    assert info.value.code == 143 and count["raised"] == 1
    _assert_old_report(out, swap_base[1])


def test_a_record_that_fails_during_the_swap_keeps_the_old_report(swap_base, tmp_path, monkeypatch):
    """A UserError (the record of OUT unwritable) while the new files go in: exit 2, one line, the old report."""
    from jaxstaple.io import outputs
    out, root = _swap_copy(swap_base, tmp_path)
    real, seen = outputs.record, []

    def record(target, source, **kw):
        seen.append(target)
        if len(seen) == 4:
            raise cli.UserError(f"report file {target}: cannot record it")
        return real(target, source, **kw)

    monkeypatch.setattr(outputs, "record", record)
    code, _, stderr = _main(["report", out, "--root", root])
    assert code == 2 and len(seen) == 4 and "cannot record it" in stderr, stderr
    _assert_old_report(out, swap_base[1])


@pytest.mark.parametrize("when", ["before", "after"])
@pytest.mark.parametrize("k", [6, _SWAP_OLD_FILES + 3])
def test_more_interrupts_during_the_undo_do_not_stop_it(swap_base, tmp_path, monkeypatch, k, when):
    """Ctrl-C on the k-th rename, and again on each of the first two renames that put things back: the undo
    goes on to the end, the first interrupt is what the command ends with (exit 130)."""
    out, root = _swap_copy(swap_base, tmp_path)
    count = _interrupt_swap_at(monkeypatch, {k, k + 1, k + 2}, KeyboardInterrupt(), when)
    code, _, stderr = _main(["report", out, "--root", root])
    assert count["raised"] == 3 and code == 130, (count, code, stderr)
    _assert_old_report(out, swap_base[1])


# a `jaxstaple report` SIGKILL-ed (by itself) on the swap's k-th rename, 'before' or 'after' it is done
_KILLED_REPORT = """
import os, signal, sys
from jaxstaple import cli
k, when, out, root = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
real, n = os.replace, [0]
def replace(src, dst):
    swap = ('.report.' in str(src)) != ('.report.' in str(dst))
    n[0] += swap
    if swap and n[0] == k and when == 'before':
        os.kill(os.getpid(), signal.SIGKILL)
    real(src, dst)
    if swap and n[0] == k:
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
cli.main(['report', out, '--root', root])
"""


def _kill_report_at(out: pathlib.Path, root: pathlib.Path, k: int, when: str) -> pathlib.Path:
    """Run the report in a process SIGKILL-ed on the swap's k-th rename; the stage it leaves in OUT."""
    import signal
    import subprocess
    import sys
    env = {**os.environ, "JAXSTAPLE_PLOTS": "opencv"}
    proc = subprocess.run([sys.executable, "-c", _KILLED_REPORT, str(k), when, str(out), str(root)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    stages = list(out.glob(".report.*"))
    assert len(stages) == 1 and (stages[0] / ".old").is_dir(), stages
    return stages[0]


def _failing_report(monkeypatch, out: pathlib.Path, root: pathlib.Path) -> None:
    """A report that a full disk stops at its first staged file (after any clean-up of OUT before it)."""
    _disk_full_after(monkeypatch, 0)
    code, _, stderr = _main(["report", out, "--root", root])
    monkeypatch.undo()
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "opencv")
    assert code == 2 and "No space left on device" in stderr, stderr


@pytest.mark.parametrize("k,when", [(7, "before"), (_SWAP_OLD_FILES, "after"), (20, "before")])
def test_the_next_report_puts_back_what_a_killed_swap_hid(swap_base, tmp_path, monkeypatch, k, when):
    """SIGKILL during the swap (old files moved out, some new ones perhaps in): the next report into OUT first
    puts the old report back from the killed one's stage and removes that stage; a full disk then stops it,
    and OUT holds the old report exactly. A report after that writes the new one."""
    out, root = _swap_copy(swap_base, tmp_path)
    _kill_report_at(out, root, k, when)
    assert _report_state(out) != swap_base[1]
    _failing_report(monkeypatch, out, root)
    _assert_old_report(out, swap_base[1])
    assert _main(["report", out, "--root", root])[0] == 0
    assert not list(out.glob(".report.*"))
    assert _report_state(out) == _new_report_here(swap_base, tmp_path)


def test_a_swap_killed_after_its_last_rename_leaves_the_new_report(swap_base, tmp_path, monkeypatch):
    """SIGKILL just after the swap's last rename (before the stage was removed): OUT holds the complete new
    report; the next report removes the stage and its copy of the old files, and keeps that report."""
    out, root = _swap_copy(swap_base, tmp_path)
    _kill_report_at(out, root, _SWAP_MOVES, "after")
    _failing_report(monkeypatch, out, root)
    assert not list(out.glob(".report.*"))
    assert _report_state(out) == _new_report_here(swap_base, tmp_path)


def test_the_stage_of_a_running_report_is_left_alone(swap_base, tmp_path, monkeypatch):
    """A stage in OUT whose process still runs (the killed stage handed to a live process's id) is not touched
    by another report; once that process has ended, the next report puts its old files back."""
    import subprocess
    import sys
    out, root = _swap_copy(swap_base, tmp_path)
    stage = _kill_report_at(out, root, 20, "before")
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)"])
    try:
        running = stage.with_name(f".report.{live.pid}.{stage.name.rsplit('.', 1)[-1]}")
        os.rename(stage, running)
        kept, hidden = snapshot(running), _report_state(out)
        _failing_report(monkeypatch, out, root)
        assert snapshot(running) == kept and _report_state(out) == hidden
    finally:
        live.kill()
        live.wait()
    _failing_report(monkeypatch, out, root)
    _assert_old_report(out, swap_base[1])


# ----------------------------------------------------------------------------- a twenty-first look: a Ctrl-C lost
# (a fresh round on the swap: 3 of 24 Ctrl-C's during `report` were lost, exit 0, the old report replaced)

def _interrupt_while_rendering(monkeypatch, then=None):
    """The Ctrl-C handler runs while the report is rendered but its KeyboardInterrupt is lost (taken by a GC
    callback, as `io.interrupts` describes): only the pending flag stays; `then` raises afterwards."""
    from jaxstaple.io import interrupts
    from jaxstaple.scoring import report_files
    original = report_files.format_latex

    def format_latex(report):
        text = original(report)
        interrupts._pending_ctrl_c = True
        if then is not None:
            raise then
        return text
    monkeypatch.setattr(report_files, "format_latex", format_latex)


def test_a_ctrl_c_lost_while_the_report_is_drawn_stops_it_before_the_swap(swap_base, tmp_path, monkeypatch):
    """Before: exit 0 and the new report in place of the old one the user meant to keep."""
    out, root = _swap_copy(swap_base, tmp_path)
    _interrupt_while_rendering(monkeypatch)
    code, _, stderr = _main(["report", out, "--root", root])
    assert code == 130 and stderr.strip().splitlines()[-1] == "jaxstaple: interrupted", (code, stderr)
    _assert_old_report(out, swap_base[1])


def test_an_error_a_ctrl_c_caused_inside_a_library_is_the_interrupt(swap_base, tmp_path, monkeypatch):
    """Before: exit 2, 'jaxstaple: error: Invalid affine transformation matrix' (matplotlib's, for a Ctrl-C)."""
    out, root = _swap_copy(swap_base, tmp_path)
    _interrupt_while_rendering(monkeypatch, then=ValueError("Invalid affine transformation matrix"))
    code, _, stderr = _main(["report", out, "--root", root])
    assert code == 130 and "affine" not in stderr, (code, stderr)
    _assert_old_report(out, swap_base[1])
