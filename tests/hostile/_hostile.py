"""The harness of the hostile-input suite: a case is a command line run against a small tree
that a setup function builds, with the exit code and the one-line message it must give.

Each table lives in its own test module (test_hostile_inputs.py: datasets and frames; test_hostile_scoring.py:
report, export, show; test_hostile_runs.py: track, eval, sweep and the library; test_hostile_numbers.py:
numbers outside their dtype, usage errors, API entries, the cache note) and is a list of `Case`:

    Case("gt-6-values", setup=gt_rows("1,1,10,10,20,20"), argv=["report", "{out}", "--root", "{root}"],
         code=2, says=r"groundtruth\\.txt.*line 1.*6 values")

`setup(tmp: pathlib.Path) -> dict` builds what the case needs under `tmp` and returns the names its argv
uses ({root}, {out}, ... are replaced by str(value)); `check(ctx, result)`, when given, asserts what the
case must leave behind (nothing overwritten, no stray file); a check that returns a value (a predicate)
must return a true one (`all_of` combines checks the same way; `stdout_says` asserts a pattern on stdout).
`run_case` runs `jaxstaple.cli.main` in this process (no subprocess, no compile unless the command tracks),
so a table of hundreds of rows stays fast.

A message is matched with `re.search` on the whole stderr, case-insensitively; every failing case must also
print exactly one line (the one-line rule) and never a traceback.

The tables of test_hostile_runs, test_hostile_numbers and test_hostile_writes share one tiny tree and its
pieces, kept here: `write_tree` (two folder sequences, s1: 5 frames, s2: 4, 64x80), the setups `tree(...)`
and `held_out`, the check `no_out` and the argv builder `eval_`, and `BOX` (a box inside s1's first frame); the
`stub_tracker` fixture (`track` without a compile) is in this folder's conftest.py.
"""
from __future__ import annotations

import contextlib
import dataclasses
import io
import pathlib
import re
from collections.abc import Callable

import cv2
import numpy as np

from jaxstaple import cli
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.scoring import results

__all__ = ["Case", "CaseResult", "run_case", "case_ids", "all_of", "stdout_says", "SEQS", "FRAME_HW", "BOX",
           "write_tree", "write_clip", "tree", "held_out", "no_out", "eval_"]


@dataclasses.dataclass(frozen=True)
class Case:
    """One hostile input: `id` names it in the test report; `argv` may use {name} fields from setup's dict."""
    id: str
    argv: list
    code: int = 2
    says: str | None = None                       # regex the stderr must contain (None: no message check)
    setup: Callable[[pathlib.Path], dict] | None = None
    check: Callable[[dict, CaseResult], None] | None = None
    one_line: bool = True                         # a failing case prints exactly one line on stderr


@dataclasses.dataclass(frozen=True)
class CaseResult:
    code: int
    stdout: str
    stderr: str


def _fill(arg, ctx: dict) -> str:
    return str(arg).format(**{k: str(v) for k, v in ctx.items()}) if isinstance(arg, str) else str(arg)


def run_case(case: Case, tmp: pathlib.Path) -> tuple[dict, CaseResult]:
    """Build the case's tree in `tmp`, run the command line in-process and check code, message and the
    one-line rule; returns (ctx, result) for further checks. Raises AssertionError naming the case."""
    ctx = {"tmp": tmp}
    if case.setup is not None:
        ctx.update(case.setup(tmp) or {})
    argv = [_fill(a, ctx) for a in case.argv]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    result = CaseResult(int(code), out.getvalue(), err.getvalue())
    where = f"case {case.id}: argv={argv}\nstdout={result.stdout!r}\nstderr={result.stderr!r}"
    assert result.code == case.code, f"exit {result.code}, expected {case.code}; {where}"
    assert "Traceback" not in result.stderr, where
    if case.says is not None:
        assert re.search(case.says, result.stderr, re.IGNORECASE | re.DOTALL), f"message does not match {case.says!r}; {where}"
    if case.code != 0 and case.one_line:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}; {where}"
    if case.check is not None:
        value = case.check(ctx, result)
        assert value is None or value, f"the check (line {case.check.__code__.co_firstlineno}) is false; {where}"
    return ctx, result


def all_of(*checks):
    """A check that runs every check; one that returns a value (a predicate) must return a true one."""
    def check(ctx, result):
        for c in checks:
            value = c(ctx, result)
            assert value is None or value, f"predicate false: line {c.__code__.co_firstlineno}"
    return check


def stdout_says(pattern: str):
    """A check: `pattern` (re.search, case-sensitive) is on stdout (a run that goes on after a sequence failed
    says why there, not on stderr)."""
    def check(ctx, result):
        assert re.search(pattern, result.stdout), f"stdout does not match {pattern!r}: {result.stdout!r}"
    return check


def case_ids(cases: list[Case]) -> list[str]:
    """The ids, checked unique (a duplicate id would hide a row in the report)."""
    ids = [c.id for c in cases]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    assert not duplicates, f"duplicate case ids: {duplicates}"
    return ids


# ----------------------------------------------------------------------------- the tiny tree

SEQS = (("s1", 5, 0), ("s2", 4, 1))
FRAME_HW = (64, 80)
BOX = "35,25,14,16"


def write_tree(root: pathlib.Path, first_box=None) -> pathlib.Path:
    """Two folder sequences under root (s1: 5 frames, s2: 4); `first_box` replaces s1's first row."""
    for name, n, seed in SEQS:
        seq = make_sequence(n, FRAME_HW, (16, 14), seed=seed)
        (root / name / "img").mkdir(parents=True)
        for t, frame in enumerate(seq.frames):
            cv2.imwrite(str(root / name / "img" / f"{t + 1:04d}.jpg"), frame[..., ::-1])
        rows = [tuple(b) for b in seq.boxes_xywh.astype(np.float64)]
        if first_box is not None and name == "s1":
            rows[0] = first_box
        (root / name / "groundtruth.txt").write_text("".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n"
                                                             for x, y, w, h in rows))
    return root


def write_clip(path: pathlib.Path) -> pathlib.Path:
    """A 5-frame MJPEG AVI (FRAME_HW, 10 fps) of a synthetic target at `path`."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (FRAME_HW[1], FRAME_HW[0]))
    for frame in make_sequence(5, FRAME_HW, (16, 14), seed=3).frames:
        writer.write(np.ascontiguousarray(frame[..., ::-1]))
    writer.release()
    return path


def tree(first_box=None, **extra):
    """A setup: the tree as {root}, OUT as {out} (not created), {src} s1's frame folder, {tmp}; plus
    `extra` files: name -> text written under tmp (its path as {name})."""
    def setup(tmp: pathlib.Path) -> dict:
        root = write_tree(tmp / "data", first_box)
        ctx = {"root": root, "out": tmp / "out", "src": root / "s1" / "img"}
        for name, text in extra.items():
            path = tmp / name
            path.write_text(text)
            ctx[name.replace(".", "_")] = path
        return ctx
    return setup


def held_out(tmp: pathlib.Path) -> dict:
    """The tree and an OUT that another run holds (its lock taken here), so a run that passes every
    check stops right after them, before tracking."""
    ctx = tree()(tmp)
    ctx["out"].mkdir()
    lock = results.exclusive_out(ctx["out"])
    lock.__enter__()
    ctx["lock"] = lock          # released when the case's ctx goes
    return ctx


def no_out(ctx, result):
    """Refused before any work: OUT was not even created."""
    assert not pathlib.Path(ctx["out"]).exists()


def eval_(*extra, trackers="opencv_mil"):
    return ["eval", "{root}", "--out", "{out}", "--trackers", trackers, "--no-progress", *extra]
