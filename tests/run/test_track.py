"""`jaxstaple track` on live video: --jsonl lines that parse and match --out, --realtime over a
paced local video with a slow step (drops counted in the summary), a stalled source (the timeout's message,
the boxes so far kept), Ctrl-C's summary line. The tracker is a stub (no compile): what is checked is the live
path, not the tracker. The refusals (a camera that does not exist, bad flag values, '-' and links as outputs,
a FIFO) are rows of tests/hostile/test_hostile_live.py."""
from __future__ import annotations

import json
import re
import threading

import numpy as np
import pytest
from _fixtures import StubTracker, write_video

import jaxstaple
from jaxstaple import cli
from jaxstaple.io import live

BOX = "10,10,20,16"
N_FRAMES = 24


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")


@pytest.fixture
def stub(monkeypatch):
    """`jaxstaple track` builds this StubTracker (make_tracker is looked up on the package at run time)."""
    tracker = StubTracker()
    monkeypatch.setattr(jaxstaple, "make_tracker", lambda cfg, geometry=None: tracker)
    return tracker


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    frames = [np.full((48, 64, 3), 8 * i, np.uint8) for i in range(N_FRAMES)]
    return write_video(tmp_path_factory.mktemp("video") / "clip.avi", frames, fps=30.0)


def _one_error_line(capsys, *needles) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def _boxes(path) -> list[list[float]]:
    return [[float(v) for v in line.split(",")] for line in path.read_text().splitlines()]


@pytest.mark.parametrize("realtime", [False, True])
def test_jsonl_lines_parse_and_match_out(realtime, video, tmp_path, stub, capsys):
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    argv = ["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", str(jsonl)]
    assert cli.main(argv + (["--realtime", "--source-fps", "1000"] if realtime else [])) == 0
    lines = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert [line["box"] for line in lines] == _boxes(out)             # line k of --jsonl is line k of --out
    frames = [line["frame"] for line in lines]
    assert frames == sorted(set(frames)) and frames[0] == 0
    if not realtime:
        assert frames == list(range(N_FRAMES))
    for k, line in enumerate(lines[1:], start=1):   # the stub's flags by its step k (tests/_fixtures.py)
        assert line["reliable"] is (k % 5 != 4) and line["lost"] is not line["reliable"]
        assert line["redetected"] is (k % 5 == 0) and line["found"] is (k % 10 == 0)
        assert line["latency_ms"] >= 0 and isinstance(line["t_capture"], float)
    said = capsys.readouterr().out
    assert re.search(rf"{len(lines)} boxes written to .*boxes\.txt \(frames {len(lines)}, dropped \d+, latency p50", said)


def test_jsonl_to_stdout_holds_only_the_json_lines(video, tmp_path, stub, capsys):
    out = tmp_path / "boxes.txt"
    assert cli.main(["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", "-"]) == 0
    captured = capsys.readouterr()
    lines = [json.loads(line) for line in captured.out.splitlines()]       # every stdout line is JSON
    assert [line["box"] for line in lines] == _boxes(out) and len(lines) == N_FRAMES
    assert "boxes written to" in captured.err


def test_realtime_with_a_slow_step_counts_the_drops(video, tmp_path, stub, capsys):
    # the video played at 1000 fps against a 20 ms step: it outruns the tracker ~20 times over, so frames are
    # dropped; the check is that tracked + dropped = the video's frames, and the lines say which were tracked
    stub.step_s = 0.02
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    assert cli.main(["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", str(jsonl), "--realtime",
                     "--source-fps", "1000"]) == 0
    said = capsys.readouterr().out
    tracked, dropped = (int(v) for v in re.search(r"\(frames (\d+), dropped (\d+),", said).groups())
    lines = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert dropped > 0 and tracked == len(lines) == len(_boxes(out))
    assert tracked + dropped == N_FRAMES
    assert sum(line["dropped"] for line in lines) == dropped
    assert lines[-1]["frame"] == N_FRAMES - 1                           # the newest frame is never dropped


class _StallingCapture:
    """A camera's cv2.VideoCapture that sends `n` frames, then nothing (read fails, as an unplugged one)."""

    def __init__(self, n: int):
        self.n, self.sent = n, 0

    def read(self):
        if self.sent >= self.n:
            threading.Event().wait(0.01)
            return False, None
        self.sent += 1
        return True, np.full((48, 64, 3), 10 * self.sent, np.uint8)

    def get(self, prop):
        import cv2
        return 40.0 * self.sent if prop == cv2.CAP_PROP_POS_MSEC else 0.0     # a camera: no frame count

    def release(self):
        pass


def test_a_stalled_source_ends_with_the_timeout_and_keeps_the_boxes(tmp_path, stub, capsys, monkeypatch):
    monkeypatch.setattr(live, "open_live", lambda text: live.LiveSource("camera 0", _StallingCapture(4)))
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    rc = cli.main(["track", "0", "--box", BOX, "--out", str(out), "--jsonl", str(jsonl), "--stall-timeout", "0.3"])
    assert rc == 2
    _one_error_line(capsys, "camera 0 sent no frame for 0.3 s (--stall-timeout)", f"4 boxes kept in {out}")
    assert len(_boxes(out)) == 4                                        # renamed into place, not discarded
    assert [json.loads(line)["source_ms"] for line in jsonl.read_text().splitlines()] == [40.0, 80.0, 120.0, 160.0]


def test_ctrl_c_ends_a_live_run_with_the_summary(video, tmp_path, stub, capsys):
    def on_step(t):
        if t == 3:
            raise KeyboardInterrupt
    stub.on_step = on_step
    out = tmp_path / "boxes.txt"
    assert cli.main(["track", str(video), "--box", BOX, "--out", str(out), "--realtime"]) == 130
    err = _one_error_line(capsys)
    assert re.fullmatch(r"jaxstaple track: interrupted: 3 boxes written to .*boxes\.txt \(frames 3, dropped \d+, "
                        r"latency p50 [\d.]+ ms / p99 [\d.]+ ms\)", err), err
    assert len(_boxes(out)) == 3


def test_sigterm_ends_a_live_run_with_the_summary(video, tmp_path, stub, capsys):
    import signal

    def on_step(t):
        if t == 2:
            signal.raise_signal(signal.SIGTERM)
    stub.on_step = on_step
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    assert cli.main(["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", str(jsonl), "--realtime"]) == 143
    err = _one_error_line(capsys)
    assert re.fullmatch(r"jaxstaple track: terminated \(SIGTERM\): 2 boxes written to .*boxes\.txt \(frames 2, "
                        r"dropped \d+, latency p50 [\d.]+ ms / p99 [\d.]+ ms\)", err), err
    assert len(_boxes(out)) == 2 and len(jsonl.read_text().splitlines()) == 2
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_bad_box_leaves_an_earlier_jsonl_as_it_was(video, tmp_path, stub, capsys):
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    assert cli.main(["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", str(jsonl)]) == 0
    before = jsonl.read_text()
    assert cli.main(["track", str(video), "--box", "-100,-100,25,20", "--out", str(out), "--jsonl", str(jsonl)]) == 2
    assert jsonl.read_text() == before


class _ClosingStdout:
    """A stdout whose reader goes away after `lines` lines (`| head -2`): the next write is a broken pipe."""

    def __init__(self, lines: int) -> None:
        self.left, self.got = lines, []

    def write(self, text: str) -> int:
        if self.left <= 0:
            raise BrokenPipeError(32, "Broken pipe")
        self.got.append(text)
        self.left -= text.count("\n")
        return len(text)

    def flush(self) -> None:
        pass

    def fileno(self) -> int:
        raise ValueError("no file descriptor")


def test_a_closed_stdout_ends_the_run_and_keeps_what_it_got(video, tmp_path, stub, capsys, monkeypatch):
    # hostile 34: --jsonl - | head -1 tracked on silently to the end and exited 0
    fake = _ClosingStdout(2)
    monkeypatch.setattr("sys.stdout", fake)
    out = tmp_path / "boxes.txt"
    assert cli.main(["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", "-"]) == 141
    err = _one_error_line(capsys, "jaxstaple track: stdout closed after 2 lines: 2 boxes written to")
    assert "frames 2" in err
    assert [json.loads(line)["box"] for line in "".join(fake.got).splitlines()] == _boxes(out)
    assert len(_boxes(out)) == 2 and stub.steps < N_FRAMES - 1      # it stopped, not tracked to the end


def test_stall_timeout_zero_waits_for_ever_and_bad_values_say_the_rule():
    from jaxstaple.cli import flags
    from jaxstaple.run.track import TrackRequest, _frames_of
    assert flags.seconds_flag("0") == 0 and flags.seconds_flag("2.5") == 2.5
    for bad in ("-1", "nan", "inf", "soon"):
        with pytest.raises(Exception, match=r"must be a number of seconds > 0 \(0: wait for ever\)"):
            flags.seconds_flag(bad)
    request = TrackRequest(source="0", box=np.float32([1, 1, 4, 4]), box_text="1,1,4,4", stall_timeout=0.0)
    feed = _frames_of(request, live.LiveSource("camera 0", _StallingCapture(1)))
    try:
        assert feed.stall_timeout is None                   # 0: no timeout (not the 10 s default)
    finally:
        feed.close()


def test_a_truncated_video_keeps_the_frames_tracked_in_out_as_in_jsonl(video, tmp_path, stub, capsys):
    # hostile 49: --out was not written while --jsonl held the frames before the video ended short
    data = video.read_bytes()
    short = tmp_path / "short.avi"
    short.write_bytes(data[:len(data) * 6 // 10])
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    assert cli.main(["track", str(short), "--box", BOX, "--out", str(out), "--jsonl", str(jsonl)]) == 2
    err = _one_error_line(capsys, "ends after", "boxes kept in", f"{out} and {jsonl}")
    lines = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert 0 < len(lines) < N_FRAMES and [line["box"] for line in lines] == _boxes(out)
    assert f"{len(lines)} boxes kept" in err


@pytest.mark.parametrize("realtime", [False, True])
def test_an_interrupt_before_the_first_box_leaves_out_and_jsonl_as_they_were(realtime, video, tmp_path, stub,
                                                                            capsys, monkeypatch):
    # hostile 40: Ctrl-C during the first compile replaced --out by an empty file while --jsonl kept the
    # previous run's lines
    out, jsonl = tmp_path / "boxes.txt", tmp_path / "live.jsonl"
    argv = ["track", str(video), "--box", BOX, "--out", str(out), "--jsonl", str(jsonl)]
    assert cli.main(argv) == 0
    before = out.read_text(), jsonl.read_text()
    capsys.readouterr()

    def compiling(frame, box):
        raise KeyboardInterrupt
    monkeypatch.setattr(stub, "init", compiling)
    assert cli.main(argv + (["--realtime"] if realtime else [])) == 130
    _one_error_line(capsys, "interrupted: before the first box: nothing written")
    assert (out.read_text(), jsonl.read_text()) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".js-")] == []      # no staging file left


def test_a_video_path_gives_the_positions_a_file_url_gives(video, tmp_path, stub, capsys):
    # hostile 2: a plain video path gave source_ms null on every line, the same file as file:// its positions
    runs = {}
    for name, source in (("path", str(video)), ("url", video.resolve().as_uri())):
        jsonl = tmp_path / f"{name}.jsonl"
        assert cli.main(["track", source, "--box", BOX, "--out", str(tmp_path / f"{name}.txt"),
                         "--jsonl", str(jsonl)]) == 0
        runs[name] = [json.loads(line)["source_ms"] for line in jsonl.read_text().splitlines()]
    assert runs["path"] == runs["url"] and len(runs["path"]) == N_FRAMES
    # the positions of a 30 fps video: 1000 / 30 ms apart (to the 3 decimals a line holds)
    assert runs["path"] == pytest.approx([1000 * i / 30 for i in range(N_FRAMES)], abs=0.01)
