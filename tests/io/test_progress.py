"""Progress and speed figures: elapsed time and ETA on the bar, periodic lines on a
non-terminal, the summary's frames/s equal to the bar's, got10k's mean(1/t) only under its protocol."""
from __future__ import annotations

import io
import re

import numpy as np
import pytest

import jaxstaple.io.progress as progress
from jaxstaple import cli
from jaxstaple.io.progress import SequenceProgress


class Clock:
    """A stand-in for time.perf_counter that moves only when told."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", c)
    return c


def test_bar_shows_elapsed_and_eta(clock):
    bar = SequenceProgress("staple", 4, stream=io.StringIO(), total_frames=400)
    assert bar.line().endswith("elapsed 0:00, ETA ?")               # nothing tracked yet: no rate
    clock.now += 30.0
    bar.update(frames=100, done=1)
    # 100 of 400 frames in 30 s: 90 s to go at that rate
    assert bar.line().endswith("3.3 frames/s wall clock, elapsed 0:30, ETA 1:30")
    clock.now += 3600.0
    bar.update(frames=300, done=3)
    assert bar.line().endswith("elapsed 1:00:30, ETA 0:00")
    by_sequences = SequenceProgress("x", 4, stream=io.StringIO())     # no frame total: by sequences
    clock.now += 10.0
    by_sequences.update(done=1)
    assert by_sequences.line().endswith("ETA 0:30")


def test_non_terminal_writes_periodic_lines_and_the_last(clock):
    stream = io.StringIO()
    bar = SequenceProgress("staple", 30, stream=stream, interval=10.0)
    for _ in range(30):                      # 30 sequences, one a second
        clock.now += 1.0
        bar.update(frames=5, done=1)
    bar.close()
    lines = stream.getvalue().splitlines()
    # the first sequence, then one line per 10 s (at 11, 21 s), then the last at close: not 30 lines
    assert len(lines) == 4, lines
    assert lines[-1].startswith("staple [####################] 30/30 sequences, 150 frames, 5.0 frames/s")
    assert "\r" not in stream.getvalue()
    bar.close()                              # closing twice writes nothing more
    assert len(stream.getvalue().splitlines()) == 4


def test_elapsed_stops_at_close(clock):
    bar = SequenceProgress("s", 1, stream=io.StringIO())
    clock.now += 4.0
    bar.update(frames=8, done=1)
    bar.close()
    clock.now += 100.0
    assert bar.elapsed() == pytest.approx(4.0)


def test_eval_summary_frames_per_second_is_the_bars(tmp_path, capsys):
    """`eval`'s summary line and the bar's last line print the same wall-clock frames/s (one clock)."""
    from _fixtures import GOOD, make_tree
    tree = make_tree(tmp_path / "data", GOOD[:2])
    code = cli.main(["eval", str(tree), "--out", str(tmp_path / "out"), "--trackers", "opencv_mil"])
    captured = capsys.readouterr()
    assert code == 0, captured
    bar = re.findall(r"([\d.]+) frames/s wall clock, elapsed", captured.err)
    summary = re.findall(r"opencv_mil: .*?, ([\d.]+) frames/s wall clock", captured.out)
    assert bar and summary and bar[-1] == summary[0], (captured.err, captured.out)


def test_report_speed_definitions(tmp_path):
    """FPS: frames / summed time by default, got10k's mean(1/t) under --protocol got10k, each named."""
    from _fixtures import HAND_GT, HAND_PRED, write_gt_tree, write_native_results

    from jaxstaple.scoring.report import ReportOptions, build_report
    root = write_gt_tree(tmp_path / "data", {"clip": HAND_GT})
    times = np.array([0.1, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
    write_native_results(tmp_path / "out", root, {"clip": HAND_PRED}, seconds={"clip": times})
    t = build_report(tmp_path / "out", root).trackers["trk"]
    assert t.fps == pytest.approx(7 / 0.16, abs=0.005)                 # 43.75
    assert "FPS (tracker time)" in (tmp_path / "out" / "report.md").read_text()
    g = build_report(tmp_path / "out", root, ReportOptions(protocol="got10k")).trackers["trk"]
    assert g.fps == pytest.approx((10 + 6 * 100) / 7, abs=0.005)       # 87.14
    assert "FPS (got10k: mean 1/t)" in (tmp_path / "out" / "report.md").read_text()
