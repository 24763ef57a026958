"""`jaxstaple eval` (jaxstaple.run.evaluation) on tiny synthetic fixture trees in the `folder` layout:
results written per sequence in the dataset's convention, reruns skip finished sequences, a run
killed with SIGKILL loses nothing it finished, bad input fails alone, unusable arguments exit 2."""
from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import signal
import subprocess
import sys
import textwrap

import cv2
import jax
import numpy as np
import pytest
from _fixtures import EVAL_BATCH_SIZE as B
from _fixtures import GOOD, KILL, make_tree, run_eval_main
from _fixtures import SMALL_64 as SMALL  # 16x16 cells: the batched program compiles in seconds

import jaxstaple as js
from jaxstaple import batch, configs
from jaxstaple.datasets import load_dataset
from jaxstaple.io.progress import SequenceProgress
from jaxstaple.run import baselines
from jaxstaple.run import evaluation as runner
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results

# ----------------------------------------------------------------------------- the SIGKILL run

KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from jaxstaple.io import frames
    from jaxstaple.run import evaluation as runner
    from jaxstaple.run.options import RunOptions
    decode = frames.decode_frame
    def slow_decode(*args, **kwargs):    # slow frames down so the kill lands while lanes are still running
        time.sleep(0.03)
        return decode(*args, **kwargs)
    frames.decode_frame = slow_decode
    runner.evaluate({root!r}, ("staple",), {out!r}, RunOptions(batch_size={b}, progress=False,
                    config_overrides={small!r}, workers=1, report=False))
""")


WATCH_SCRIPT = textwrap.dedent("""
    import os, pathlib, signal, sys, time
    pid, folder = int(sys.argv[1]), pathlib.Path(sys.argv[2])
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        done = sorted(p.name for p in folder.glob("[!.]*.txt")) if folder.is_dir() else []   # not the hidden .js-* staging files
        if done:
            os.kill(pid, signal.SIGKILL)
            print(",".join(done))
            break
        time.sleep(0.005)
""")


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """A real run in a subprocess (started first, so it compiles while this process does), killed with
    SIGKILL by a watchdog process (its own interpreter: this one may be busy compiling) as soon as the
    first result file appears."""
    base = tmp_path_factory.mktemp("kill")
    root, out = make_tree(base / "data", KILL), base / "out"
    script = KILL_SCRIPT.format(root=str(root), out=str(out), b=B, small=SMALL)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    watchdog = subprocess.Popen([sys.executable, "-c", WATCH_SCRIPT, str(proc.pid), str(out / "staple")],
                                stdout=subprocess.PIPE, text=True)
    yield root, out, proc, watchdog
    for p in (watchdog, proc):
        if p.poll() is None:
            p.kill()
        p.communicate()


# ----------------------------------------------------------------------------- the main run

@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return make_tree(tmp_path_factory.mktemp("data"), GOOD, bad=True)


@pytest.fixture(scope="module")
def evaluated(tree, tmp_path_factory, request):
    if any(item.name == "test_killed_run_loses_nothing" for item in request.session.items):
        request.getfixturevalue("killed_run")     # start it first when it will run (e2e tier): it compiles meanwhile
    out = tmp_path_factory.mktemp("out")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        # through the public name, `jaxstaple.evaluate`
        # crop="full": whole frames, as track_batch below runs them (the crop path's files equal these byte for
        # byte: tests/core/test_crops.py, tests/run/test_sweep.py)
        summary = js.evaluate(tree, ("staple",), out, js.RunOptions(batch_size=B, config_overrides=SMALL, crop="full"))
    return out, summary, err.getvalue()


def test_results_written_in_dataset_convention(tree, evaluated):
    out, summary, _ = evaluated
    staple = summary.trackers["staple"]
    assert sorted(staple.done) == sorted(s[0] for s in GOOD) and staple.skipped == []
    seqs, _ = load_dataset(tree, names=[s[0] for s in GOOD])
    # the same lanes on frames decoded the same way (same statics: no new compilation)
    frames = [np.stack([cv2.imread(p)[..., ::-1] for p in s.frame_paths]) for s in seqs]
    config = dataclasses.replace(configs.by_name("staple"), **SMALL)
    expected = batch.track_batch(config, [(f, s.init_box_xywh) for f, s in zip(frames, seqs)], batch_size=B,
                                 canvas_hw=(96, 128))
    for seq, boxes in zip(seqs, expected):
        assert results.is_done(out, "staple", seq)
        # files hold %.3f: half a 1e-3 step of rounding
        np.testing.assert_allclose(results.read_boxes(out, "staple", seq), boxes, rtol=0, atol=5e-4)
        times = results.read_times(out, "staple", seq)
        assert times is not None and times.shape == (seq.num_frames,) and np.all(times > 0)
    otb = next(s for s in seqs if s.name == "otbseq")
    first = (out / "staple" / "otbseq.txt").read_text().splitlines()[0].split(",")
    gt_line = (tree / "otbseq" / "groundtruth.txt").read_text().splitlines()[0].split(",")
    np.testing.assert_allclose([float(v) for v in first], [float(v) for v in gt_line], atol=5e-3)  # 1-based kept
    assert otb.one_based


def test_bad_input_fails_alone_with_a_message(tree, evaluated):
    _, summary, stderr = evaluated
    failed = summary.trackers["staple"].failed
    assert set(failed) == {"corrupt"}
    assert str(tree / "corrupt" / "img" / "0004.jpg") in failed["corrupt"]
    loads = {f.name: f.message for f in summary.load_failures}
    assert set(loads) == {"nogt", "short"}
    assert "groundtruth.txt" in loads["nogt"]
    assert "fewer frames than boxes" in loads["short"]
    assert len(summary.failed) == 3 and any("0004.jpg" in line for line in summary.failed)
    assert "0004.jpg" in stderr and "nogt" in stderr


def test_report_and_progress(evaluated):
    out, summary, stderr = evaluated
    assert summary.report_error is None
    report = json.loads((out / "report.json").read_text())
    assert report["trackers"]["staple"]["num_sequences"] == len(GOOD)
    assert (out / "plots" / "precision.png").is_file() and (out / "plots" / "success.png").is_file()
    assert report["trackers"]["staple"]["auc"] > 0.5      # the synthetic target is easy to follow
    assert f"{len(GOOD) + 1}/{len(GOOD) + 1} sequences" in stderr and "frames/s" in stderr


def test_rerun_skips_finished_sequences(tree, evaluated):
    out, _, _ = evaluated
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "staple").glob("[!.]*.txt")}
    summary = runner.evaluate(tree, ("staple",), out, RunOptions(batch_size=B, config_overrides=SMALL, crop="full",
                                                                 progress=False, report=False))
    staple = summary.trackers["staple"]
    assert staple.done == [] and sorted(staple.skipped) == sorted(s[0] for s in GOOD)
    assert list(staple.failed) == ["corrupt"]          # still bad, tried again
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "staple").glob("[!.]*.txt")}
    assert after == before


@pytest.mark.e2e
def test_killed_run_loses_nothing(killed_run):
    root, out, proc, watchdog = killed_run
    at_kill = watchdog.communicate(timeout=300)[0].strip()
    _, stderr = proc.communicate(timeout=60)
    assert at_kill, f"no result file appeared; stderr: {stderr[-2000:]!r}"
    assert proc.returncode == -signal.SIGKILL, (proc.returncode, stderr[-2000:])
    seqs, _ = load_dataset(root)
    finished = [s for s in seqs if results.is_done(out, "staple", s)]
    assert 1 <= len(finished) < len(seqs), f"the kill should land midway: {at_kill} at the kill"
    # every visible result file is complete (atomic writes); leftovers are hidden temp files only
    assert all(results.is_done(out, "staple", s) for s in seqs if results.result_path(out, "staple", s.name).exists())
    before = {s.name: (results.result_path(out, "staple", s.name).stat().st_mtime_ns,
                       results.result_path(out, "staple", s.name).read_bytes()) for s in finished}
    # the rerun leaves batch_size to its default: one lane on a CPU (docs/batch.md), B = 8 elsewhere
    summary = runner.evaluate(root, ("staple",), out, RunOptions(config_overrides=SMALL, progress=False))
    staple = summary.trackers["staple"]
    lanes, lane_stats = (1 if jax.default_backend() == "cpu" else 8), staple.stats.lanes
    assert lane_stats.calls * lanes >= lane_stats.lane_frames > (lane_stats.calls - 1) * lanes
    assert sorted(staple.skipped) == sorted(before) and not staple.failed
    assert sorted(staple.done + staple.skipped) == sorted(s.name for s in seqs)
    assert all(results.is_done(out, "staple", s) for s in seqs)
    for name, (mtime, data) in before.items():
        path = results.result_path(out, "staple", name)
        assert path.stat().st_mtime_ns == mtime and path.read_bytes() == data
    assert summary.report.trackers["staple"].num_sequences == len(seqs)


# ----------------------------------------------------------------------------- CLI and baselines

@pytest.mark.parametrize("argv, words", [
    (["/nonexistent/root", "--out", "X"], "is not a folder"),
    (["ROOT", "--out", "OUT", "--trackers", "staple,nosuch"], "unknown tracker 'nosuch'"),
    (["ROOT", "--out", "OUT", "--format", "nosuchformat"], "invalid choice: 'nosuchformat'"),
    (["ROOT", "--out", "OUT", "--batch-size", "0"], "--batch-size: must be a positive integer"),
    (["ROOT"], "--out"),
])
def test_unusable_arguments_exit_2_with_one_line(tree, tmp_path, argv, words):
    argv = [str(tree) if a == "ROOT" else str(tmp_path / "o") if a == "OUT" else a for a in argv]
    code, _, err = run_eval_main(argv)
    assert code == 2
    assert err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "o").exists()                   # nothing was run


def test_missing_opencv_tracker_is_one_line(tree, tmp_path):
    if baselines.opencv_factory("csrt") is not None:
        pytest.skip("this cv2 has CSRT (opencv-contrib installed)")
    code, _, err = run_eval_main([str(tree), "--out", str(tmp_path / "o"), "--trackers", "staple,opencv_csrt"])
    assert code == 2 and err.count("\n") == 1
    assert "opencv_csrt" in err and "opencv-contrib" in err


def test_opencv_baseline_through_the_cli(tree, tmp_path):
    """An OpenCV tracker this cv2 has (MIL is in the main modules) runs per sequence, same layout."""
    if baselines.opencv_factory("mil") is None:
        pytest.skip("this cv2 has no TrackerMIL")
    out = tmp_path / "o"
    code, stdout, err = run_eval_main([str(tree), "--out", str(out), "--trackers", "opencv_mil",
                                 "--sequences", "gamma,otbseq,corrupt,nosuch", "--no-progress"])
    assert code == 1                                          # corrupt and nosuch failed, the rest ran
    seqs, _ = load_dataset(tree, names=["gamma", "otbseq"])
    for seq in seqs:
        assert results.is_done(out, "opencv_mil", seq)
        boxes = results.read_boxes(out, "opencv_mil", seq)
        np.testing.assert_allclose(boxes[0], seq.gt_xywh[0], atol=5e-3)   # frame 0 = the given box
        assert results.read_times(out, "opencv_mil", seq) is not None
    assert "0004.jpg" in stdout and "nosuch" in stdout and "opencv_mil" in stdout
    assert (out / "report.json").is_file()


def test_progress_bar_redraws_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True
    stream = Tty()
    bar = SequenceProgress("staple", 3, stream=stream)
    bar.update(frames=10, force=True)
    bar.update(frames=5, done=1)
    bar.note("error: x")
    bar.close()
    text = stream.getvalue()
    assert text.count("\r") >= 3 and "1/3 sequences" in text and "15 frames" in text and "error: x\n" in text
    assert text.endswith("\n")
