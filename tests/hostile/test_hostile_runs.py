"""The hostile-input table of `track`, `eval` and `sweep`, and the library's own hostile cases.

Every row runs `jaxstaple.cli.main` in this process (tests/hostile/_hostile.py) against a tiny tree: two
folder sequences of 5 and 4 frames (64x80). Nothing here compiles a tracker: the refusals come before
any tracking, `eval` rows that run use OpenCV's MIL (no JAX), and `track` rows that run use a stub
tracker (`stub_tracker`: the command's checks, outputs and signals are under test here; the tracker
itself is tested in test_tracker.py and test_reliability.py). The library cases (state of another
config, empty batches) share one module-scoped tiny tracker; the one init it compiles is the only
compile of the module.
"""
from __future__ import annotations

import multiprocessing
import os
import pathlib
import signal
import threading
import time
import types

import numpy as np
import pytest
from _fixtures import SMALL_48_FIXED_BINS8 as SMALL  # the tiny tracker of test_sweep
from _hostile import BOX, FRAME_HW, Case, all_of, case_ids, eval_, held_out, no_out, run_case, tree, write_clip, write_tree

import jaxstaple
from jaxstaple import configs
from jaxstaple.batch.scheduler import track_batch
from jaxstaple.batch.stats import LaneStats
from jaxstaple.core.config import StapleConfig
from jaxstaple.datasets import load_dataset
from jaxstaple.io.errors import UserError, WorkerError
from jaxstaple.io.outputs import MANIFEST, write_text
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.run import baselines, procs, provenance
from jaxstaple.run import evaluation as runner
from jaxstaple.run import sweep as sw
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")      # the CLI must not write the user's JAX cache


# ----------------------------------------------------------------------------- trees

def video(tmp: pathlib.Path) -> dict:
    """A 5-frame MJPEG AVI as {video} (and the tree)."""
    ctx = tree()(tmp)
    ctx["video"] = write_clip(tmp / "clip.avi")
    return ctx


def with_links(tmp: pathlib.Path) -> dict:
    """The tree, {b} an existing boxes file 'keep', {link} a symlink to it, {hard} a hard link, {dirlink}
    a symlink to tmp."""
    ctx = tree()(tmp)
    b = tmp / "b.txt"
    b.write_text("keep\n")
    (tmp / "link.txt").symlink_to(b)
    os.link(b, tmp / "hard.txt")
    (tmp / "dirlink").symlink_to(tmp, target_is_directory=True)
    (tmp / "sub").mkdir()
    ctx.update(b=b, link=tmp / "link.txt", hard=tmp / "hard.txt", dirlink=tmp / "dirlink")
    return ctx


def done_sweep(tmp: pathlib.Path) -> dict:
    """The tree and an OUT where both settings of `--tracker staple --set learning_rate_cf=0.01,0.02`
    are complete for both sequences (as eval writes them), so the sweep tracks nothing."""
    ctx = tree()(tmp)
    seqs, _ = load_dataset(ctx["root"])
    for value in (0.01, 0.02):
        for seq in seqs:
            results.write_result(ctx["out"], f"staple@learning_rate_cf={value}", seq, seq.gt_xywh,
                                 np.full(seq.num_frames, 0.01))
    return ctx


# ----------------------------------------------------------------------------- checks

def untouched(*names, text="keep\n"):
    """A check: the files {name} still hold `text` (nothing of the user's overwritten)."""
    def check(ctx, result):
        for name in names:
            assert pathlib.Path(ctx[name]).read_text() == text, f"{name} was overwritten"
    return check


def no_hidden_files(ctx, result):
    """No staged temporaries (.<name>.<random>) left anywhere under tmp (OUT's lock file is meant to stay)."""
    stray = [p for p in pathlib.Path(ctx["tmp"]).rglob(".*") if p.is_file()
             and p.name not in (results.LOCK_FILE, MANIFEST)]
    assert stray == [], stray


def same_video(ctx, result):
    assert pathlib.Path(ctx["video"]).stat().st_size == ctx["video_size"]


def video_kept(tmp):
    ctx = video(tmp)
    ctx["video_size"] = ctx["video"].stat().st_size
    return ctx


def boxes_written(n):
    def check(ctx, result):
        lines = pathlib.Path(ctx["tmp"], "boxes.txt").read_text().splitlines()
        assert len(lines) == n and all(len(line.split(",")) == 4 for line in lines), lines
        no_hidden_files(ctx, result)
    return check


def track(*extra, source="{src}"):
    return ["track", source, "--box", BOX, "--out", "{tmp}/boxes.txt", *extra]


def sweep(*sets, tracker="ours", extra=()):
    argv = ["sweep", "{root}", "--out", "{out}", "--tracker", tracker, "--no-progress", *extra]
    for s in sets:
        argv += ["--set", s]
    return argv


TEN = ",".join(str(v / 10) for v in range(1, 11))       # 0.1 .. 1.0: ten values

# ----------------------------------------------------------------------------- the table

CASES = [
    # --- case 5: two outputs of `track` naming one file (every pair, every spelling), or an input
    Case("track-out-diag-same", track("--diagnostics", "{tmp}/boxes.txt"), says=r"--out and --diagnostics name "
         r"the same file", setup=tree(**{"boxes.txt": "keep\n"}), check=untouched("boxes_txt")),
    Case("track-out-render-same", ["track", "{src}", "--box", BOX, "--out", "{tmp}/m.png", "--render", "{tmp}/m.png"],
         says=r"--out and --render name the same file", setup=tree(), check=no_hidden_files),
    Case("track-diag-render-same", track("--diagnostics", "{tmp}/m.png", "--render", "{tmp}/m.png"),
         says=r"--diagnostics and --render name the same file", setup=tree()),
    Case("track-all-three-same", ["track", "{src}", "--box", BOX, "--out", "{tmp}/x.png", "--diagnostics",
                                  "{tmp}/x.png", "--render", "{tmp}/x.png"], says=r"--out and --diagnostics",
         setup=tree()),
    Case("track-same-dot-spelling", ["track", "{src}", "--box", BOX, "--out", "{b}", "--diagnostics", "{tmp}/./b.txt"],
         says=r"--out and --diagnostics name the same file", setup=with_links, check=untouched("b")),
    Case("track-same-dotdot-spelling", ["track", "{src}", "--box", BOX, "--out", "{b}", "--diagnostics",
                                        "{tmp}/sub/../b.txt"], says=r"same file", setup=with_links, check=untouched("b")),
    Case("track-same-through-symlink", ["track", "{src}", "--box", BOX, "--out", "{b}", "--diagnostics", "{link}"],
         says=r"same file", setup=with_links, check=untouched("b")),
    Case("track-same-through-folder-symlink", ["track", "{src}", "--box", BOX, "--out", "{b}", "--render",
                                               "{dirlink}/b.txt"], says=r"same file", setup=with_links,
         check=untouched("b")),
    Case("track-same-hard-link", ["track", "{src}", "--box", BOX, "--out", "{b}", "--diagnostics", "{hard}"],
         says=r"same file", setup=with_links, check=untouched("b")),
    Case("track-render-over-source-video", ["track", "{video}", "--box", BOX, "--out", "{tmp}/boxes.txt",
                                            "--render", "{video}"], says=r"--render .*clip\.avi is SOURCE.*overwrite",
         setup=video_kept, check=same_video),
    Case("track-out-over-a-frame", ["track", "{src}", "--box", BOX, "--out", "{src}/0003.jpg"],
         says=r"--out .*0003\.jpg is a frame of SOURCE", setup=tree()),
    Case("track-diag-over-color-names", track("--color-names", "{tmp}/w2c.npy", "--diagnostics", "{tmp}/w2c.npy"),
         says=r"--diagnostics .*w2c\.npy is --color-names", setup=tree(**{"w2c.npy": "keep\n"}),
         check=untouched("w2c_npy")),
    # --- --box malformed in every way (before or against the first frame; nothing written)
    Case("box-three-values", ["track", "{src}", "--box", "1,2,3"], says=r"--box must be x,y,w,h.*3 values",
         setup=tree()),
    Case("box-five-values", ["track", "{src}", "--box", "1,2,3,4,5"], says=r"5 values", setup=tree()),
    Case("box-letters", ["track", "{src}", "--box", "a,b,c,d"], says=r"--box must be x,y,w,h", setup=tree()),
    Case("box-empty", ["track", "{src}", "--box", ""], says=r"--box must be x,y,w,h.*0 values", setup=tree()),
    Case("box-semicolons", ["track", "{src}", "--box", "1;2;3;4"], says=r"--box must be x,y,w,h", setup=tree()),
    Case("box-nan", ["track", "{src}", "--box", "nan,25,14,16", "--out", "{tmp}/boxes.txt"],
         says=r"--box values must be finite", setup=tree(), check=no_hidden_files),
    Case("box-inf", ["track", "{src}", "--box", "35,25,inf,16", "--out", "{tmp}/boxes.txt"],
         says=r"--box values must be finite", setup=tree(), check=no_hidden_files),
    Case("box-zero-width", ["track", "{src}", "--box", "35,25,0,16", "--out", "{tmp}/boxes.txt"],
         says=r"--box .*width and height must be > 0", setup=tree(), check=no_hidden_files),
    Case("box-negative-height", ["track", "{src}", "--box", "35,25,14,-16", "--out", "{tmp}/boxes.txt"],
         says=r"--box .*must be > 0", setup=tree()),
    Case("box-outside-frame", ["track", "{src}", "--box", "500,500,10,10", "--out", "{tmp}/boxes.txt"],
         says=r"--box .*wholly outside the 80x64 frame", setup=tree(), check=no_hidden_files),
    Case("box-beyond-float32", ["track", "{src}", "--box", "1e39,25,14,16", "--out", "{tmp}/boxes.txt"],
         says=r"--box values must fit in float32", setup=tree()),
    # --- other track inputs
    Case("track-source-missing", ["track", "{tmp}/nothing", "--box", BOX], says=r"nothing: no such file or folder",
         setup=tree()),
    Case("track-out-is-a-folder", ["track", "{src}", "--box", BOX, "--out", "{tmp}"], says=r"--out .* is a folder",
         setup=tree()),
    Case("track-unknown-tracker", track("--tracker", "nosuch"), says=r"argument --tracker: invalid choice",
         setup=tree()),
    Case("track-box-missing", ["track", "{src}"], says=r"--box", setup=tree()),
    # --- case 19 and every numeric flag of eval with -1 / 0 / abc / huge
    Case("eval-workers-negative", eval_("--workers", "-3"), says=r"argument --workers: must be a positive integer",
         setup=tree(), check=no_out),
    Case("eval-workers-zero", eval_("--workers", "0"), says=r"argument --workers: .*>= 1", setup=tree(), check=no_out),
    Case("eval-workers-letters", eval_("--workers", "abc"), says=r"argument --workers: .*'abc'", setup=tree()),
    Case("eval-workers-fraction", eval_("--workers", "1.5"), says=r"argument --workers", setup=tree()),
    Case("eval-batch-size-zero", eval_("--batch-size", "0"), says=r"argument --batch-size: .*>= 1", setup=tree(),
         check=no_out),
    Case("eval-batch-size-negative", eval_("--batch-size", "-1"), says=r"argument --batch-size", setup=tree()),
    Case("eval-batch-size-letters", eval_("--batch-size", "x"), says=r"argument --batch-size", setup=tree()),
    Case("eval-batch-size-huge", eval_("--batch-size", "1000000000", trackers="staple"),
         says=r"--batch-size must be at most 65536", setup=tree(), check=no_out),
    Case("eval-procs-zero", eval_("--procs", "0"), says=r"argument --procs: .*positive integer or 'auto'",
         setup=tree(), check=no_out),
    Case("eval-procs-negative", eval_("--procs", "-2"), says=r"argument --procs", setup=tree()),
    Case("eval-procs-letters", eval_("--procs", "two"), says=r"argument --procs: .*'two'", setup=tree()),
    # --- --trackers unknown / empty / duplicated / a path
    Case("eval-tracker-unknown", eval_(trackers="nosuch"), says=r"unknown tracker 'nosuch'", setup=tree(),
         check=no_out),
    Case("eval-trackers-empty", eval_(trackers=""), says=r"no tracker given", setup=tree(), check=no_out),
    Case("eval-trackers-only-commas", eval_(trackers=",,"), says=r"no tracker given", setup=tree()),
    Case("eval-trackers-duplicated", eval_(trackers="opencv_mil,opencv_mil"), says=r"opencv_mil more than once",
         setup=tree(), check=no_out),
    Case("eval-tracker-is-a-path", eval_(trackers="../x"), says=r"tracker name", setup=tree(), check=no_out),
    Case("eval-baseline-missing-from-cv2", eval_(trackers="opencv_nosuch"), says=r"TrackerNOSUCH_create",
         setup=tree(), check=no_out),
    # --- OUT, ROOT, selection, engine
    Case("eval-out-is-a-file", ["eval", "{root}", "--out", "{f_txt}", "--trackers", "opencv_mil"],
         says=r"--out .*f\.txt is a file", setup=tree(**{"f.txt": "keep\n"}), check=untouched("f_txt")),
    Case("eval-root-missing", ["eval", "{tmp}/none", "--out", "{out}"], says=r"is not a folder", setup=tree()),
    Case("eval-root-is-a-file", ["eval", "{f_txt}", "--out", "{out}"], says=r"is not a folder",
         setup=tree(**{"f.txt": "x"})),
    Case("eval-sequences-select-nothing", eval_("--sequences", "nope"), says=r"--sequences selects nothing: .*nope",
         setup=tree(), check=no_out),
    Case("eval-address-without-ray", eval_("--address", "auto"), says=r"needs engine 'ray'", setup=tree(),
         check=no_out),
    Case("eval-engine-unknown", eval_("--engine", "spark"), says=r"argument --engine: invalid choice", setup=tree()),
    Case("eval-format-unknown", eval_("--format", "nosuch"), says=r"argument --format: invalid choice", setup=tree()),
    Case("eval-crop-unknown", eval_("--crop", "half"), says=r"argument --crop: invalid choice", setup=tree()),
    # --- case 12: a first box MIL would hang on fails that sequence (exit 1), the other is scored
    Case("eval-mil-tiny-first-box", eval_(), code=1, one_line=False, setup=tree(first_box=(30.0, 30.0, 3.0, 3.0)),
         check=lambda ctx, r: (assert_in("3x3 px is too small for an OpenCV baseline", r.stdout),
                               assert_done(ctx, "opencv_mil", ["s2"], ["s1"]))),
    # --- case 11: sweep fields, values and sizes
    Case("sweep-field-the-preset-ignores", sweep("lambda_apce=0.1,0.9", tracker="staple"),
         says=r"--set lambda_apce: the staple preset does not use it.*same boxes", setup=tree(), check=no_out),
    Case("sweep-lambda_f-staple", sweep("lambda_f=0.3,0.5", tracker="staple"), says=r"does not use it", setup=tree()),
    Case("sweep-fusion_delta-without-adaptive-fusion", sweep("fusion_delta=0.01,0.1", tracker="staple_mf"),
         says=r"fusion_delta: the staple_mf preset does not use it.*adaptive_fusion", setup=tree()),
    Case("sweep-slow-factor-without-slow-updates", sweep("unreliable_lr_factor=0.1,0.5", tracker="staple_mf"),
         says=r"unreliable_lr_factor.*unreliable_update == 'slow'", setup=tree()),
    Case("sweep-mfo-field-without-redetection", sweep("mfo_spiral_b=0.5,1", tracker="staple"),
         says=r"mfo_spiral_b.*redetection", setup=tree()),
    Case("sweep-coast-without-motion-prior", sweep("redetect_max_coast=10,20", tracker="staple_mf"),
         says=r"redetect_max_coast.*redetect_motion_prior", setup=tree()),
    Case("sweep-unknown-field", sweep("lambda_apse=0.2"), says=r"lambda_apse: no such config field", setup=tree()),
    Case("sweep-static-field", sweep("num_scales=17,33"), says=r"num_scales: a static field", setup=tree()),
    Case("sweep-inf", sweep("lambda_apce=0.2,inf"), says=r"lambda_apce: inf is not a setting", setup=tree(),
         check=no_out),
    Case("sweep-minus-inf", sweep("lambda_f=-inf"), says=r"-inf is not a setting", setup=tree()),
    Case("sweep-nan", sweep("lambda_apce=nan"), says=r"NaN is not a setting", setup=tree()),
    Case("sweep-output-sigma-zero", sweep("output_sigma_factor=0,0.0625"),
         says=r"output_sigma_factor=0\.0: output_sigma_factor must be > 0", setup=tree(), check=no_out),
    Case("sweep-scale-step-one", sweep("scale_step=1,1.02"), says=r"scale_step must be > 1", setup=tree()),
    Case("sweep-lambda-negative", sweep("lambda_=-1"), says=r"lambda_ must be > 0", setup=tree()),
    Case("sweep-learning-rate-above-one", sweep("learning_rate_cf=0.5,1.5"), says=r"learning_rate_cf=1\.5.*\[0, 1\]",
         setup=tree()),
    Case("sweep-template-interval-zero", sweep("template_interval=0,4"), says=r"template_interval must be >= 1",
         setup=tree()),
    Case("sweep-lambda_apce-negative", sweep("lambda_apce=-0.2"), says=r"lambda_apce must be >= 0", setup=tree()),
    Case("sweep-int-field-fraction", sweep("template_interval=2.5"), says=r"'2\.5' is not an integer", setup=tree()),
    Case("sweep-value-letters", sweep("lambda_apce=0.2,abc"), says=r"'abc' is not a number", setup=tree()),
    Case("sweep-empty-list", sweep("lambda_apce="), says=r"--set takes FIELD=V1,V2", setup=tree()),
    Case("sweep-only-commas", sweep("lambda_apce=,,"), says=r"lambda_apce: no values", setup=tree()),
    Case("sweep-duplicate-values", sweep("lambda_apce=0.2,0.20"), says=r"a value is repeated", setup=tree()),
    Case("sweep-field-twice", sweep("lambda_apce=0.2", "lambda_apce=0.3"), says=r"given twice", setup=tree()),
    Case("sweep-no-field", sweep("=0.2"), says=r"--set takes FIELD=V1,V2", setup=tree()),
    Case("sweep-no-set", ["sweep", "{root}", "--out", "{out}"], says=r"--set", setup=tree()),
    Case("sweep-10000-settings", sweep(f"lambda_apce={TEN}", f"lambda_f={TEN}", f"merge_factor={TEN}",
                                       f"learning_rate_cf={TEN}"),
         says=r"10,000 settings.*pass --yes", setup=tree(), check=no_out),
    Case("sweep-2000-jobs", sweep(f"lambda_apce={TEN}", f"lambda_f={TEN}", f"merge_factor={TEN}"),
         says=r"1,000 settings x 2 sequences = 2,000 jobs.*--yes", setup=tree(), check=no_out),
    Case("sweep-huge-grid-even-with-yes", sweep(*(f"{f}={TEN}" for f in ("lambda_apce", "lambda_f", "merge_factor",
                                                                       "learning_rate_cf", "learning_rate_pwp",
                                                                       "fusion_delta")), extra=("--yes",)),
         says=r"1,000,000 settings, more than the 100,000", setup=tree(), check=no_out),
    Case("sweep-workers-negative", sweep("lambda_apce=0.2", extra=("--workers", "-3")), says=r"argument --workers",
         setup=tree(), check=no_out),
    Case("sweep-batch-size-zero", sweep("lambda_apce=0.2", extra=("--batch-size", "0")), says=r"argument --batch-size",
         setup=tree()),
    Case("sweep-procs-letters", sweep("lambda_apce=0.2", extra=("--procs", "x")), says=r"argument --procs",
         setup=tree()),
    Case("sweep-out-is-a-file", ["sweep", "{root}", "--out", "{f_txt}", "--set", "lambda_apce=0.2"],
         says=r"--out .*is a file", setup=tree(**{"f.txt": "keep\n"}), check=untouched("f_txt")),
    Case("sweep-sequences-select-nothing", sweep("lambda_apce=0.2", extra=("--sequences", "nope")),
         says=r"--sequences selects nothing", setup=tree(), check=no_out),
    Case("sweep-unknown-preset", sweep("lambda_apce=0.2", tracker="nosuch"), says=r"argument --tracker", setup=tree()),
    # --- well-behaved inputs keep working (exit 0)
    Case("ok-track-distinct-outputs", track("--diagnostics", "{tmp}/diag.csv"), code=0,
         check=all_of(boxes_written(5), lambda ctx, r: (assert_in("5 boxes written", r.stdout),
                                                         assert_lines(ctx["tmp"] / "diag.csv", 5))), setup=tree()),
    Case("ok-track-negative-origin-box", ["track", "{src}", "--box", "-5,-5,20,20", "--out", "{tmp}/boxes.txt"],
         code=0, check=boxes_written(5), setup=tree()),
    # an earlier box file of track's, in its folder's record (the write guard replaces only those)
    Case("ok-track-replaces-its-own-earlier-output", track(), code=0, check=boxes_written(5),
         setup=lambda tmp: (tree()(tmp), write_text(tmp / "boxes.txt", "1.000,2.000,3.000,4.000\n", kind=None))[0]),
    Case("ok-track-outputs-in-a-new-folder", ["track", "{src}", "--box", BOX, "--out", "{tmp}/new/deep/boxes.txt"],
         code=0, setup=tree(), check=lambda ctx, r: assert_lines(ctx["tmp"] / "new/deep/boxes.txt", 5)),
    Case("ok-eval-mil", eval_(), code=0, setup=tree(),
         check=lambda ctx, r: (assert_done(ctx, "opencv_mil", ["s1", "s2"], []), no_hidden_files(ctx, r))),
    Case("ok-sweep-all-complete-prints-job-count", sweep("learning_rate_cf=0.01,0.02", tracker="staple"), code=0,
         says=r"sweep staple: 2 settings x 2 sequences = 4 jobs", setup=done_sweep),
    Case("ok-sweep-yes-passes-the-job-check", sweep(f"lambda_apce={TEN}", f"lambda_f={TEN}", f"merge_factor={TEN}",
                                                     extra=("--yes",)),
         says=r"another jaxstaple eval", setup=held_out),   # the plan line only once OUT is held
]


def assert_lines(path, n):
    lines = pathlib.Path(path).read_text().splitlines()
    assert len(lines) == n, lines


def assert_in(text, where):
    assert text in where, where


def assert_done(ctx, tracker, done, missing):
    seqs = {s.name: s for s in load_dataset(ctx["root"])[0]}
    for name in done:
        assert results.is_done(ctx["out"], tracker, seqs[name]), name
    for name in missing:
        assert not results.result_path(ctx["out"], tracker, name).exists(), name


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_run(case, tmp_path, stub_tracker):
    run_case(case, tmp_path)
    if case.code == 2:                   # refused before any tracking
        assert stub_tracker.made == 0, case.id


# ----------------------------------------------------------------------------- case 23: SIGTERM

def test_sigterm_to_track_keeps_boxes_and_removes_temporaries(tmp_path, stub_tracker):
    """SIGTERM while tracking: one line, exit 143, the boxes so far renamed into place, no hidden
    temporary left (before: the process died at once, leaving .boxes.txt.XXXX.txt and no message)."""
    def on_step(t):
        if t == 2:
            signal.raise_signal(signal.SIGTERM)
    stub_tracker.on_step = on_step
    case = Case("sigterm-track", track("--diagnostics", "{tmp}/diag.csv"), code=143,
                says=r"^jaxstaple track: terminated \(SIGTERM\): 2 boxes written to .*boxes\.txt$", setup=tree(),
                check=all_of(boxes_written(2), lambda ctx, r: assert_lines(ctx["tmp"] / "diag.csv", 2)))
    run_case(case, tmp_path)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL      # the handler is the command's only


class _SignalOnDelete:
    """Sends `signum` (SIGTERM) from __del__: Python swallows the handler's exception there (as in a GC
    callback)."""

    def __init__(self, signum=signal.SIGTERM):
        self.signum = signum

    def __del__(self):
        signal.raise_signal(self.signum)


@pytest.fixture
def python_ctrl_c():
    """Python's own Ctrl-C handler, as in a process started from a terminal: pytest started as a shell's
    background job (`pytest ... &`, nohup) inherits SIGINT ignored, and the CLI leaves an ignored SIGINT alone."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


@pytest.mark.parametrize("signum, code, words", [(signal.SIGTERM, 143, r"terminated \(SIGTERM\)"),
                                                 (signal.SIGINT, 130, r"interrupted")], ids=["sigterm", "ctrl-c"])
def test_a_signal_swallowed_by_a_callback_still_stops_track(signum, code, words, tmp_path, stub_tracker,
                                                            python_ctrl_c):
    """A SIGTERM or Ctrl-C that lands in a GC callback (measured: JAX's _xla_gc_callback during a compile; for
    Ctrl-C the run went on to exit 0) loses its exception; the pending signal stops the run at the next frame,
    with no 'Exception ignored' traceback, and Python's own Ctrl-C handler is back after the run."""
    def on_step(t):
        if t == 2:
            obj = _SignalOnDelete(signum)
            del obj                        # the handler raises inside __del__: swallowed
    stub_tracker.on_step = on_step
    case = Case("swallowed", track(), code=code,
                says=rf"^jaxstaple track: {words}: 3 boxes written to .*boxes\.txt$", setup=tree(),
                check=boxes_written(3))
    run_case(case, tmp_path)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


class FakeBaseline:
    """An OpenCV-style tracker that keeps its box; `on_update(seq_index, frame_index)` runs first."""
    started = 0

    def __init__(self, on_update):
        self.on_update, self.index, self.t = on_update, FakeBaseline.started, 0
        FakeBaseline.started += 1

    def init(self, frame, rect):
        self.rect = rect

    def update(self, frame):
        self.t += 1
        self.on_update(self.index, self.t)
        return True, self.rect


def fake_baseline(monkeypatch, on_update):
    FakeBaseline.started = 0
    monkeypatch.setattr(runner, "resolve_baseline", lambda name: lambda: FakeBaseline(on_update))


def test_sigterm_to_eval_keeps_finished_sequences(tmp_path, monkeypatch, stub_tracker):
    """SIGTERM during the second sequence: one line, exit 143, the first sequence's result kept (a
    rerun resumes), no temporary left (before: killed without a word)."""
    def on_update(seq, t):
        if seq == 1 and t == 2:
            signal.raise_signal(signal.SIGTERM)     # from the baseline's thread: Python runs it in the main one
            time.sleep(1.0)                         # ... which must stop the run before this sequence ends
    fake_baseline(monkeypatch, on_update)
    case = Case("sigterm-eval", eval_(trackers="opencv_fake"), code=143,
                says=r"^jaxstaple eval: terminated \(SIGTERM\); finished sequences are kept in .*out \(rerun to resume\)$",
                setup=tree(), check=lambda ctx, r: (assert_done(ctx, "opencv_fake", ["s1"], ["s2"]),
                                                    no_hidden_files(ctx, r)))
    run_case(case, tmp_path)


# ----------------------------------------------------------------------------- case 12: a stuck baseline

def test_stuck_baseline_fails_its_sequence_and_the_run_goes_on(tmp_path, monkeypatch, stub_tracker):
    """A baseline whose update never returns (as MIL on a tiny box) fails that sequence after
    STALL_S without a frame; the next sequence is tracked (before: the run hung forever)."""
    release = threading.Event()

    def on_update(seq, t):
        if seq == 0 and t == 1:
            release.wait()                   # stuck, as MIL's C++ loop
    fake_baseline(monkeypatch, on_update)
    monkeypatch.setattr(baselines, "STALL_S", 0.5)
    try:
        case = Case("stuck-baseline", eval_(trackers="opencv_fake"), code=1, one_line=False, setup=tree(),
                    check=lambda ctx, r: (assert_in("opencv_fake stopped responding on frame 1 of s1", r.stdout),
                                          assert_done(ctx, "opencv_fake", ["s2"], ["s1"])))
        run_case(case, tmp_path)
    finally:
        release.set()


def test_baseline_guard_refuses_tiny_rects_before_opencv_sees_them():
    """Rects with a side under MIN_BOX_SIDE never reach the tracker (MIL hangs on them); 5x5 does."""
    calls = []
    seq = types.SimpleNamespace(name="s", init_box_xywh=np.array([10.0, 10.0, 4.4, 30.0]), num_frames=1)
    with pytest.raises(ValueError, match=r"s: initial box 4x30 px is too small.*>= 5 px"):
        baselines.track_baseline(lambda: calls.append(1), iter(()), seq, (64, 80), LaneStats(), lambda: None)
    assert calls == []
    seq.init_box_xywh = np.array([10.0, 10.0, 4.5, 5.0])       # rounds to 5x5: allowed
    frame = np.zeros((64, 80, 3), np.uint8)
    stats = LaneStats()
    boxes, _ = baselines.track_baseline(lambda: FakeBaseline(lambda *a: None), iter([frame]), seq, (64, 80), stats,
                                        lambda: None)
    assert boxes.shape == (1, 4)


# ----------------------------------------------------------------------------- case 20: one failure, one code

def test_worker_write_error_is_the_users_error():
    """A worker that failed writing a result (an OSError) is reported as the UserError one process
    gives (CLI exit 2), not as a dead worker (WorkerError, exit 1); a worker that died of a bug stays
    a WorkerError."""
    def supervise(users: bool):
        reader, writer = multiprocessing.Pipe(duplex=False)
        writer.send(("crash", 0, "/out/staple/s1.txt: No space left on device", users))
        writer.close()
        done_r, done_w = os.pipe()
        os.close(done_w)                               # readable at once: the worker has exited
        process = types.SimpleNamespace(exitcode=1, sentinel=done_r)
        worker = procs._Proc(0, None, process, reader)
        try:
            procs._supervise([worker], threading.Event(), types.SimpleNamespace(), None, [], time.perf_counter(),
                             lambda s: None)
        finally:
            os.close(done_r)
    with pytest.raises(UserError) as info:
        supervise(True)
    assert not isinstance(info.value, WorkerError)
    assert str(info.value) == "/out/staple/s1.txt: No space left on device"
    with pytest.raises(WorkerError, match=r"worker 0 failed: .*No space"):
        supervise(False)


# ----------------------------------------------------------------------------- case 19 in the library

@pytest.mark.parametrize("run", ["evaluate", "sweep"])
@pytest.mark.parametrize("workers", [-3, 0, 2.5, "x"])
def test_library_workers_name_the_flag(tmp_path, run, workers):
    """The options of either run refuse them when made, naming the flag."""
    root = write_tree(tmp_path / "data")
    with pytest.raises(UserError, match=r"--workers \(frame-decoding threads\) must be a positive integer"):
        if run == "evaluate":
            runner.evaluate(root, "opencv_mil", tmp_path / "out", RunOptions(workers=workers))
        else:
            sw.sweep(root, "ours", {"lambda_apce": [0.2]}, tmp_path / "out", RunOptions(workers=workers))
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- case 11 in the library

@pytest.mark.parametrize("field, value, words", [
    ("output_sigma_factor", 0.0, "output_sigma_factor must be > 0"),
    ("lambda_", -1.0, "lambda_ must be > 0"),
    ("scale_step", 1.0, "scale_step must be > 1"),
    ("scale_step", 0.98, "scale_step must be > 1"),
    ("lambda_apce", float("inf"), "lambda_apce must be finite"),
    ("merge_factor", float("nan"), "merge_factor must"),
    ("template_ano_gammas", (0.04, float("nan"), -45.0, 0.75), "template_ano_gammas must be finite"),
    ("template_interval", 0, "template_interval must be >= 1"),
    ("fusion_delta", 1.5, "fusion_delta must be >= 0.0 and <= 1.0"),
    ("mfo_sigma_factor", 0.0, "mfo_sigma_factor must be > 0"),
    ("redetect_sigma_max_growth", 0.5, "redetect_sigma_max_growth must be >= 1"),
])
def test_config_refuses_nonsense_numbers(field, value, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        StapleConfig(**{field: value})


def test_presets_pass_the_checks_and_unused_fields_are_named():
    for name in configs.PRESETS:
        configs.by_name(name)
    staple, ours = configs.staple(), configs.ours()
    assert "redetection" in sw.unused_reason(staple, "lambda_apce")
    assert sw.unused_reason(ours, "lambda_apce") is None
    assert "redetection" in sw.unused_reason(staple, "history_reset_after")
    assert sw.unused_reason(configs.ours_plus(), "history_reset_after") is None
    assert sw.unused_reason(configs.staple(unreliable_update="slow"), "lambda_apce") is None   # R slows learning
    assert sw.unused_reason(staple, "learning_rate_cf") is None        # always acts
    assert sw.unused_reason(ours, "mfo_velocity_factor") is not None   # ours follows the motion prior instead
    assert sw.unused_reason(ours.static(), "redetect_max_coast") is None   # a StaticConfig works too


# ----------------------------------------------------------------------------- case 15: the library


@pytest.fixture(scope="module")
def staple_state():
    """(tracker, state, frames): a tiny staple Tracker initialised on a synthetic sequence (one compile)."""
    seq = make_sequence(3, FRAME_HW, (16, 14), seed=0)
    tracker = jaxstaple.make_tracker(configs.staple(**SMALL))
    return tracker, tracker.init(seq.frames[0], seq.boxes_xywh[0]), seq.frames


def test_state_of_another_config_names_the_fields(staple_state):
    """Before: TypeError 'mul got incompatible shapes (42,5,3), (31,5,3)' from inside the trace."""
    _, state, frames = staple_state
    other = jaxstaple.make_tracker(configs.ours(**SMALL))
    with pytest.raises(ValueError) as info:
        other.step(state, frames[1])
    message = str(info.value)
    assert "another config" in message and "\n" not in message
    for field in ("template_kind ('hog' there, 'cn_grey_hog' here)", "redetection (False there, True here)"):
        assert field in message, message


def test_state_of_another_numbers_only_is_accepted(staple_state):
    """Numbers are traced (not part of a state's shape or code): another learning rate steps the state."""
    tracker, state, frames = staple_state
    other = jaxstaple.make_tracker(configs.staple(**SMALL, learning_rate_cf=0.02))
    other._check_origin(state)          # the check `step` makes first: passes, no compile needed
    assert other.config.static() == tracker.config.static()


@pytest.mark.parametrize("sequences, words", [
    ([], "sequences is empty: give at least one"),
    ([(np.zeros((0, 64, 80, 3), np.uint8), [1, 1, 5, 5])], r"sequences\[0\]: frames is empty \(shape \(0, 64, 80, 3\)\)"),
    ([([], [1, 1, 5, 5])], r"sequences\[0\]: frames is empty"),
    ([(np.zeros((2, 64, 80), np.uint8), [1, 1, 5, 5])], r"sequences\[0\]: frames has shape \(2, 64, 80\)"),
    ([np.zeros((3, 64, 80, 3), np.uint8)], r"sequences\[0\] must be a \(frames, box_xywh\) pair"),
    (None, "sequences must be a list"),
])
def test_track_batch_says_what_is_empty(sequences, words):
    with pytest.raises(ValueError, match=words):
        track_batch(configs.staple(**SMALL), sequences, batch_size=1)



# ----------------------------------------------------------------------------- a twentieth look: what made a result
# (a fresh round on long jobs: a resumed run skipped results of another configuration or of other data as done)

def _moved_first_box(ctx):
    """s1's first frame re-annotated 30 px to the right, the sequence as long as before."""
    gt = ctx["root"] / "s1" / "groundtruth.txt"
    rows = gt.read_text().splitlines()
    x, y, w, h = (float(v) for v in rows[0].split(","))
    gt.write_text("\n".join([f"{x + 30:.2f},{y:.2f},{w:.2f},{h:.2f}", *rows[1:]]) + "\n")


def test_resume_refuses_results_of_a_reannotated_first_box(tmp_path):
    """Before: 'already complete', the old result scored against the new ground truth, exit 0."""
    ctx, _ = run_case(Case("first run", eval_(), code=0, setup=tree()), tmp_path)
    before = (ctx["out"] / "opencv_mil" / "s1.txt").read_bytes()
    _moved_first_box(ctx)
    argv = [a.format(**{k: str(v) for k, v in ctx.items()}) for a in eval_()]
    run_case(Case("rerun", argv, says=r"s1\.txt does not start at the first ground-truth box.*move it away"), tmp_path)
    assert (ctx["out"] / "opencv_mil" / "s1.txt").read_bytes() == before         # nothing tracked, nothing replaced


def _done_staple_folder(tmp_path, **overrides):
    """The tree and an OUT whose staple/ holds complete results (as eval writes them) and the config record
    of staple with `overrides`: a run before this one, with other numbers."""
    root = write_tree(tmp_path / "data")
    out = tmp_path / "out"
    seqs, _ = load_dataset(root)
    config = configs.staple(**overrides)
    for seq in seqs:
        boxes = np.repeat(np.asarray(seq.init_box_xywh, np.float64)[None], seq.num_frames, 0)
        results.write_result(out, "staple", seq, boxes, np.full(seq.num_frames, 0.01))
    provenance.write_config(out, "staple", provenance.record_of("staple", config))
    return root, out


def test_resume_refuses_a_folder_of_another_configuration(tmp_path):
    """Before: the default run skipped the results tracked with learning_rate_cf 0.5 as done, and one 'staple'
    row mixed two configurations, nothing in OUT saying which."""
    root, out = _done_staple_folder(tmp_path, learning_rate_cf=0.5)
    with pytest.raises(UserError, match=r"another configuration \(learning_rate_cf: 0\.5 there, 0\.01 now\)"):
        runner.evaluate(root, ("staple",), out, RunOptions(progress=False, report=False))
    # the same numbers resume (nothing to track: no compile), and the record names every field
    summary = runner.evaluate(root, ("staple",), out, RunOptions(progress=False, report=False,
                                                                 config_overrides={"learning_rate_cf": 0.5}))
    assert summary.trackers["staple"].skipped == ["s1", "s2"]
    import json
    record = json.loads((out / "staple" / provenance.RECORD).read_text())
    assert record["config"]["learning_rate_cf"] == 0.5 and record["color_names"] == "unused"


def test_sweep_refuses_a_setting_folder_of_other_overrides(tmp_path):
    """A sweep's folder names carry the swept values only: a setting folder tracked with other overrides."""
    root, out = _done_staple_folder(tmp_path, learning_rate_cf=0.02, n_bins=16)
    name = "staple@learning_rate_cf=0.02"
    (out / "staple").rename(out / name)
    provenance.write_config(out, name, provenance.record_of(name, configs.staple(learning_rate_cf=0.02, n_bins=16)))
    with pytest.raises(UserError, match=r"another configuration \(n_bins: 16 there, 32 now\)"):
        sw.sweep(root, "staple", {"learning_rate_cf": [0.02]}, out, RunOptions(progress=False, report=False))


def test_an_older_folder_without_a_record_gets_one_with_a_note(tmp_path, capsys):
    """The note even without progress (before, from a fresh round: --no-progress hid it, and results of an
    unknown configuration were taken as this run's without a word)."""
    root, out = _done_staple_folder(tmp_path)
    (out / "staple" / provenance.RECORD).unlink()
    runner.evaluate(root, ("staple",), out, RunOptions(report=False, progress=False))
    assert "without a config.json" in capsys.readouterr().err
    assert (out / "staple" / provenance.RECORD).is_file()


def test_sweep_values_equal_as_float32_are_one_setting():
    """Before: two folders (0.1 and 0.1000000001) of the same boxes, ranked as two settings."""
    with pytest.raises(UserError, match=r"a value is repeated \(0\.1, 0\.1000000001: equal as float32"):
        sw.parse_settings(["learning_rate_cf=0.1,0.1000000001"])
    assert sw.parse_settings(["template_interval=16777216,16777217"])       # int32 counts compare as ints


def test_sweep_json_keeps_the_settings_of_an_earlier_sweep(tmp_path):
    """Before: a second sweep into OUT rewrote sweep.json with its own settings only, while OUT and its report
    held the first sweep's folders too."""
    import json
    out = tmp_path / "out"
    first = sw.grid("staple", {"learning_rate_cf": [0.01, 0.02]})
    second = sw.grid("staple", {"learning_rate_cf": [0.03]})
    for p in first + second:
        (out / p.name).mkdir(parents=True)
    sw._write_manifest(out, "staple", first)
    sw._write_manifest(out, "staple", second)
    manifest = json.loads((out / sw.MANIFEST).read_text())
    assert [s["name"] for s in manifest["settings"]] == [p.name for p in first + second]
    assert manifest["fields"] == ["learning_rate_cf"]
    (out / first[0].name).rmdir()                       # a folder moved away leaves the manifest with it
    sw._write_manifest(out, "staple", second)
    assert [s["name"] for s in json.loads((out / sw.MANIFEST).read_text())["settings"]] == [first[1].name, second[0].name]


def test_a_signal_during_the_commands_imports_waits_for_them():
    """Before: Ctrl-C in the first half second of `jaxstaple eval` raised inside the imports (a traceback, exit
    -2), or inside jaxlib's native import (SIGABRT, SIGSEGV, a half-imported jax and exit 1). Now the program's
    imports and JAX's run with both signals held, raised once the block is done."""
    from jaxstaple.io.interrupts import Terminated, held
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    # a pytest-xdist worker may ignore SIGINT (SIG_IGN: held leaves an ignored signal ignored): the test's own
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for sig, raised in ((signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, Terminated)):
        reached = []
        with pytest.raises(raised):
            with held():
                os.kill(os.getpid(), sig)
                time.sleep(0.05)                    # the handler has run: only recorded
                reached.append(True)
        assert reached == [True]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler        # handlers given back
    assert signal.getsignal(signal.SIGTERM) is before[signal.SIGTERM]
    signal.signal(signal.SIGINT, before[signal.SIGINT])
    from jaxstaple import entry
    assert "jaxstaple.entry:main" in (pathlib.Path(entry.__file__).parents[1] / "pyproject.toml").read_text()


def test_a_record_of_a_folder_whose_results_are_gone_is_replaced(tmp_path):
    """A folder whose results were all moved away (or never written: every sequence failed) holds no run to mix
    with: the new configuration is taken, not refused."""
    import json
    root, out = _done_staple_folder(tmp_path, learning_rate_cf=0.5)
    for p in (out / "staple").glob("*.txt"):
        p.unlink()
    seqs, _ = load_dataset(root)
    notes, to_write = provenance.check_resumable(out, {"staple": provenance.record_of("staple", configs.staple())}, seqs)
    assert notes == [] and list(to_write) == ["staple"]
    provenance.write_configs(out, to_write)
    assert json.loads((out / "staple" / provenance.RECORD).read_text())["config"]["learning_rate_cf"] == 0.01
    # and a record equal to this run's is not written again
    assert provenance.check_resumable(out, {"staple": provenance.record_of("staple", configs.staple())}, seqs)[1] == {}


def test_a_folder_recorded_as_another_trackers_is_refused(tmp_path):
    """Before (a fresh round): every OpenCV baseline records no config, so a folder copied from opencv_csrt to
    opencv_mil resumed as done; the record's tracker is compared now."""
    root, out = _done_staple_folder(tmp_path)
    (out / "staple").rename(out / "opencv_mil")
    provenance.write_config(out, "opencv_mil", provenance.record_of("opencv_csrt", None))
    with pytest.raises(UserError, match=r'another configuration \(tracker: "opencv_csrt" there, "opencv_mil" now'):
        runner.evaluate(root, ("opencv_mil",), out, RunOptions(progress=False, report=False))


def test_a_record_that_is_a_folder_says_what_to_do(tmp_path):
    root, out = _done_staple_folder(tmp_path)
    (out / "staple" / provenance.RECORD).unlink()
    (out / "staple" / provenance.RECORD).mkdir()
    with pytest.raises(UserError, match=r"config\.json: not a config record jaxstaple wrote .*move it away"):
        runner.evaluate(root, ("staple",), out, RunOptions(progress=False, report=False))
