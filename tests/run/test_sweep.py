"""`jaxstaple sweep` (jaxstaple.run.sweep): a grid of traced numbers as lanes of one compiled program.

On a tiny synthetic tree in the `folder` layout with a small config (fixed 48 x 48 patch): the grid's
folder names, one-line errors for fields that cannot be swept, ONE trace for a 4-point grid, result
files byte-equal to `evaluate` runs of each setting, resuming, the same files from two worker processes
(`--procs 2`, resuming a half-done OUT), and the shared decoding of a sequence's frames by the settings
that track it in lockstep."""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import multiprocessing
import pathlib
import shutil

import cv2
import numpy as np
import pytest
from _fixtures import SMALL_48_FIXED_BINS8 as SMALL  # whole-frame programs shared with tests/batch/test_tail.py

from jaxstaple import batch, cli
from jaxstaple.io.errors import UserError
from jaxstaple.io.shared_frames import SharedFrames
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.run import evaluation as runner
from jaxstaple.run import sweep as sw
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results

SETTINGS = {"learning_rate_cf": [0.01, 0.05], "merge_factor": [0.2, 0.45]}
B = 4
SEQS = [("s1", 9, (72, 96), (16, 14), 0), ("s2", 6, (64, 80), (14, 18), 1), ("s3", 7, (72, 96), (18, 16), 2)]


def _write_tree(root: pathlib.Path) -> pathlib.Path:
    for name, num_frames, frame_hw, target_hw, seed in SEQS:
        seq = make_sequence(num_frames, frame_hw, target_hw, seed=seed)
        (root / name / "img").mkdir(parents=True)
        for t, frame in enumerate(seq.frames):
            cv2.imwrite(str(root / name / "img" / f"{t + 1:04d}.jpg"), frame[..., ::-1])
        (root / name / "groundtruth.txt").write_text(
            "".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n" for x, y, w, h in seq.boxes_xywh.astype(np.float64)))
        (root / name / "meta.json").write_text(json.dumps({"dataset": "synthetic"}))
    return root


# ----------------------------------------------------------------------------- the grid

def test_grid_names_and_order():
    # staple_mf: template_interval acts only with re-detection (staple refuses it: test_hostile_runs.py)
    points = sw.grid("staple_mf", ["learning_rate_cf=0.01,0.05", "template_interval=2,4"])
    assert [p.name for p in points] == [
        "staple_mf@learning_rate_cf=0.01+template_interval=2", "staple_mf@learning_rate_cf=0.01+template_interval=4",
        "staple_mf@learning_rate_cf=0.05+template_interval=2", "staple_mf@learning_rate_cf=0.05+template_interval=4"]
    assert points[3].config.learning_rate_cf == 0.05 and points[3].config.template_interval == 4
    assert isinstance(points[0].config.template_interval, int)
    assert len({p.config.static() for p in points}) == 1      # one static part: one program
    for p in points:
        results.result_path(".", p.name, "x")                  # a plain folder name
    assert sw.grid("ours", {"lambda_": [1e-05]})[0].name == "ours@lambda_=1e-05"


@pytest.mark.parametrize("items, words", [
    (["num_scales=17,33"], ["num_scales", "static field"]),
    (["redetection=0,1"], ["redetection", "static field"]),
    (["lambda_apse=0.2"], ["lambda_apse", "no such config field"]),
    (["fusion_weight_bounds=0.1"], ["fusion_weight_bounds", "tuple"]),
    (["lambda_apce=0.2,x"], ["lambda_apce", "'x' is not a number"]),
    (["template_interval=2.5"], ["template_interval", "not an integer"]),
    (["lambda_apce=0.2,0.2"], ["lambda_apce", "repeated"]),
    (["lambda_apce=0.2", "lambda_apce=0.3"], ["lambda_apce", "twice"]),
    (["lambda_apce"], ["FIELD=V1,V2"]),
    (["learning_rate_cf=0.5,1.5"], ["learning_rate_cf=1.5", "[0, 1]"]),    # the config's own check, named
])
def test_unusable_settings_are_one_line_errors(items, words):
    with pytest.raises(UserError) as info:
        sw.grid("ours", items)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


def test_cli_parser_and_a_static_field(tmp_path):
    parser = argparse.ArgumentParser()
    cli.add_sweep_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sweep", str(tmp_path), "--set", "lambda_apce=0.2,0.3", "--set", "lambda_f=0.3",
                              "--out", str(tmp_path / "out")])
    assert args.func is cli.cmd_sweep and args.tracker == "ours" and args.settings == ["lambda_apce=0.2,0.3",
                                                                                      "lambda_f=0.3"]
    args = parser.parse_args(["sweep", str(tmp_path), "--set", "num_scales=17", "--out", str(tmp_path / "out")])
    with pytest.raises(UserError, match="num_scales: a static field"):
        args.func(args)
    assert not (tmp_path / "out").exists()                     # refused before any work


# ----------------------------------------------------------------------------- a run

@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return _write_tree(tmp_path_factory.mktemp("data"))


@pytest.fixture(scope="module")
def swept(tree, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    err = io.StringIO()
    batch.forget_programs()       # trace counts from zero, whatever this process traced before
    with contextlib.redirect_stderr(err):
        # whole frames (crop="full"): the trace counts below are those of the canvas program and its tail
        # widths, all warmed up front; the default crops are checked against these files in
        # test_crops_by_default_give_the_same_files
        summary = sw.sweep(tree, "staple", SETTINGS, out, RunOptions(batch_size=B, config_overrides=SMALL, crop="full"))
    return out, summary, err.getvalue()


def test_one_trace_for_the_whole_grid(swept):
    out, summary, err = swept
    assert not summary.failed, summary.failed
    grid = summary.sweep
    # one program for the grid, and its tail widths 2 and 1 (compiled with it, before the clock)
    assert grid.programs == 1 and grid.traces == 1 + len(batch.tail_widths(B)) == 3
    assert [len(s.done) for s in grid.settings] == [len(SEQS)] * 4
    assert grid.frames == 4 * sum(n for _, n, *_ in SEQS)
    # B = 4 lanes for 4 settings: each sequence's settings step in lockstep and share one decoder
    assert grid.decoders == len(SEQS)
    names = sorted(s.name for s in grid.settings)
    assert sorted(summary.report.trackers) == names      # report compares the settings
    manifest = json.loads((out / sw.MANIFEST).read_text())
    assert [s["name"] for s in manifest["settings"]] == [s.name for s in grid.settings]
    assert "sequences" in err


@pytest.mark.parametrize("index", [0, 3])
def test_results_equal_an_eval_of_each_setting(tree, swept, tmp_path, index):
    out, summary, _ = swept
    name, values = summary.sweep.settings[index].name, summary.sweep.settings[index].values
    with contextlib.redirect_stderr(io.StringIO()):
        runner.evaluate(tree, ("staple",), tmp_path, RunOptions(batch_size=B, report=False,
                                                                 config_overrides={**SMALL, **values}))
    for seq_name, *_ in SEQS:
        assert (out / name / f"{seq_name}.txt").read_bytes() == (tmp_path / "staple" / f"{seq_name}.txt").read_bytes()
        times = np.loadtxt(out / name / "times" / f"{seq_name}_time.txt")
        assert times.shape == (dict((s[0], s[1]) for s in SEQS)[seq_name],) and np.all(times > 0)


def test_crops_by_default_give_the_same_files(tree, swept, tmp_path):
    # the default (crop="auto"): lanes carry crops; one program for the grid still, and the same bytes
    out, summary, _ = swept
    with contextlib.redirect_stderr(io.StringIO()):
        cropped = sw.sweep(tree, "staple", SETTINGS, tmp_path, RunOptions(batch_size=B, config_overrides=SMALL,
                                                                          report=False))
    assert RunOptions().crop == "auto" and not cropped.failed
    assert cropped.sweep.programs == 1 and cropped.sweep.stats.lanes.crop_programs >= 1
    for setting in summary.sweep.settings:
        for seq_name, *_ in SEQS:
            assert (tmp_path / setting.name / f"{seq_name}.txt").read_bytes() == \
                (out / setting.name / f"{seq_name}.txt").read_bytes(), (setting.name, seq_name)


def test_settings_change_the_result(swept):
    out, summary, _ = swept
    first, last = (out / summary.sweep.settings[i].name / "s1.txt" for i in (0, 3))
    assert first.read_bytes() != last.read_bytes()


def test_rerun_resumes(tree, swept):
    out, summary, _ = swept
    name = summary.sweep.settings[1].name
    (out / name / "s2.txt").unlink()
    with contextlib.redirect_stderr(io.StringIO()):
        again = sw.sweep(tree, "staple", SETTINGS, out, RunOptions(batch_size=B, config_overrides=SMALL, report=False,
                                                                   crop="full"))
    done = {s.name: s.done for s in again.sweep.settings}
    assert done == {s.name: (["s2"] if s.name == name else []) for s in summary.sweep.settings}
    # neither the B = 4 program nor its tail widths are traced again; the one job left runs in the 1-lane one
    assert again.sweep.traces == 3 and again.sweep.stats.lanes.shrinks == 1


# ----------------------------------------------------------------------------- worker processes

@pytest.fixture(scope="module")
def swept_procs2(tree, swept, tmp_path_factory):
    """A --procs 2 run of the same grid into an OUT that already holds one setting's s1 (resumed)."""
    out1, summary1, _ = swept
    out = tmp_path_factory.mktemp("sweep_procs2")
    kept = summary1.sweep.settings[0].name
    (out / kept / "times").mkdir(parents=True)
    for rel in ("s1.txt", "times/s1_time.txt"):
        shutil.copyfile(out1 / kept / rel, out / kept / rel)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        summary = sw.sweep(tree, "staple", SETTINGS, out, RunOptions(batch_size=B, config_overrides=SMALL, procs=2,
                                                                    report=False, crop="full"))
    return out, summary, err.getvalue(), kept


def test_two_processes_write_the_same_files(swept, swept_procs2):
    out1, summary1, _ = swept
    out, summary, err, kept = swept_procs2
    assert not summary.failed, summary.failed
    assert multiprocessing.active_children() == []
    grid = summary.sweep
    stats = grid.stats
    assert stats.procs == 2 and len(stats.workers) == 2 and summary1.sweep.stats.procs == 1 and not summary1.sweep.stats.workers
    # each worker compiled the one program of the grid and its tail widths 2 and 1, once each, before the clock
    assert grid.programs == 1 and grid.traces == 3
    assert all(w.programs == 1 and w.traces == 3 for w in stats.workers)
    assert grid.compile_s == stats.warm_up_s > 0
    assert stats.lanes.lane_frames == 4 * sum(n for _, n, *_ in SEQS) - SEQS[0][1]
    assert "2 worker processes" in err
    done = {s.name: (sorted(s.done), s.skipped) for s in grid.settings}
    names = [s.name for s in summary1.sweep.settings]
    all_seqs = sorted(s[0] for s in SEQS)
    assert done == {n: ([q for q in all_seqs if n != kept or q != "s1"], ["s1"] if n == kept else [])
                    for n in names}
    assert grid.frames == 4 * sum(n for _, n, *_ in SEQS) - SEQS[0][1]
    assert json.loads((out / sw.MANIFEST).read_text()) == json.loads((out1 / sw.MANIFEST).read_text())
    for name in names:
        for seq_name, num_frames, *_ in SEQS:
            assert (out / name / f"{seq_name}.txt").read_bytes() == (out1 / name / f"{seq_name}.txt").read_bytes()
            assert np.loadtxt(out / name / "times" / f"{seq_name}_time.txt").shape == (num_frames,)


@pytest.mark.parametrize("value, words", [("0", "--procs: must be a positive integer"),
                                          ("two", "positive integer or 'auto'")])
def test_unusable_procs_is_one_line(tree, tmp_path, monkeypatch, value, words):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")      # the CLI must not touch the persistent JAX cache
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = cli.main(["sweep", str(tree), "--set", "lambda_apce=0.2,0.3", "--out", str(tmp_path / "o"),
                         "--procs", value])
    assert code == 2 and err.getvalue().count("\n") == 1 and words in err.getvalue(), err.getvalue()
    assert not (tmp_path / "o").exists()                     # refused before any work


# ----------------------------------------------------------------------------- shared decoding

class _Reader:
    """A fake FrameReader over frames start.. (an int per frame), counting what it decodes."""

    def __init__(self, log, start, total, fail_at=None):
        self.log, self.next, self.total, self.fail_at, self.damaged = log, start, total, fail_at, 0
        self.closed = False

    def __iter__(self):
        return self

    def __next__(self):
        if self.next == self.fail_at:
            raise ValueError(f"frame {self.next} is damaged")
        if self.next >= self.total:
            raise StopIteration
        self.log.append(self.next)
        self.next += 1
        return self.next - 1

    def close(self):
        self.closed = True


def _share(total, max_lag=3, fail_at=None):
    log, readers = [], []

    def open_reader(start):
        readers.append(_Reader(log, start, total, fail_at))
        return readers[-1]
    return SharedFrames(open_reader, max_lag=max_lag), log, readers


def test_lockstep_consumers_share_one_decoder():
    share, log, readers = _share(6)
    a, b, c = share.consumer(), share.consumer(), share.consumer()
    got = [[next(x) for x in (a, b, c)] for _ in range(6)]
    assert got == [[t] * 3 for t in range(6)] and log == list(range(6)) and len(readers) == 1
    for x in (a, b, c):
        with pytest.raises(StopIteration):
            next(x)
        x.close()
    assert readers[0].closed


def test_late_or_lagging_consumers_read_on_their_own():
    share, log, readers = _share(8, max_lag=3)
    a, b = share.consumer(), share.consumer()
    assert (next(a), next(b)) == (0, 0)
    assert [next(a) for _ in range(4)] == [1, 2, 3, 4]          # a runs 3 frames ahead of b
    assert len(readers) == 2 and readers[1].next == 1           # b was moved to its own decoder at frame 1
    assert [next(b) for _ in range(7)] == list(range(1, 8))
    late = share.consumer()
    assert next(late) == 0 and len(readers) == 3                # a has gone past frame 3: a decoder of its own
    a.close(), b.close(), late.close()
    assert all(r.closed for r in readers)


def test_sequential_consumers_hold_no_frames():
    share, log, readers = _share(5)
    for _ in range(2):                                          # B = 1: one job after the other
        x = share.consumer()
        assert list(x) == list(range(5))
        assert not x.group.buffer or len(x.group.buffer) <= 3
        x.close()
    assert len(readers) == 2


def test_a_decoding_error_reaches_every_consumer():
    share, log, readers = _share(6, fail_at=2)
    a, b = share.consumer(), share.consumer()
    for _ in range(2):
        next(a), next(b)
    for x in (a, b):
        with pytest.raises(ValueError, match="frame 2"):
            next(x)
    assert len(readers) == 1
