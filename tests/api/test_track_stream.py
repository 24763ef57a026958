"""`jaxstaple.track_stream`: lazy (each result before the next frame is read), the boxes of
`track`, over any iterable, and in real time over a paced source with a slow step (drops counted)."""
from __future__ import annotations

import time

import numpy as np
import pytest
from _fixtures import SMALL_64 as SMALL  # 16x16 cells: compiles in seconds; shared with test_api

import jaxstaple as js
from jaxstaple.io.live import Feed
from jaxstaple.io.synthetic import make_sequence


@pytest.fixture(scope="module")
def seq():
    return make_sequence(16, (96, 128), (20, 16), seed=11, speed=2.0)


@pytest.fixture(scope="module")
def config():
    return js.configs.staple(**SMALL)


def test_results_come_one_by_one_as_frames_are_read(seq, config):
    read = []

    def frames():
        for t, f in enumerate(seq.frames):
            read.append(t)
            yield f
    stream = js.track_stream(config, frames(), seq.boxes_xywh[0])
    assert read == []                                   # nothing read before the first result is asked for
    for t, result in enumerate(stream):
        assert result.frame == t and read[-1] == t      # frame t's result before frame t + 1 is read
    assert read == list(range(len(seq.frames)))


def test_the_boxes_are_tracks(seq, config):
    results = list(js.track_stream(config, seq.frames, seq.boxes_xywh[0]))
    boxes = js.track(config, seq.frames, seq.boxes_xywh[0])
    np.testing.assert_array_equal(np.float32([r.box for r in results]), boxes)
    assert results[0].output is None and all(r.output is not None for r in results[1:])
    assert not any(r.redetected or r.found for r in results)        # plain Staple has no re-detection
    assert [r.reliable for r in results[1:]] == [bool(r.output.reliable) for r in results[1:]]


def test_realtime_with_a_slow_step_drops_and_counts(seq, config, monkeypatch):
    tracker_step = js.Tracker.step

    def slow_step(self, state, frame):
        time.sleep(0.03)
        return tracker_step(self, state, frame)

    def paced():
        for i in range(60):
            time.sleep(0.002)          # ~500 fps against a >= 30 ms step: the source outruns the tracker
            yield seq.frames[i % len(seq.frames)]
    feed = Feed(paced(), realtime=True, stall_timeout=30.0)
    monkeypatch.setattr(js.Tracker, "step", slow_step)
    results = list(js.track_stream(config, feed, seq.boxes_xywh[0]))
    # frames that came while the tracker started (init, the step's compile) are skipped, not dropped
    assert feed.dropped > 0
    assert len(results) + feed.dropped + feed.skipped == 60
    assert sum(r.dropped_before for r in results) == feed.dropped


def test_bad_frames_are_refused_with_tracks_messages(config, seq):
    with pytest.raises(ValueError, match="frames is empty"):
        list(js.track_stream(config, iter([]), seq.boxes_xywh[0]))
    with pytest.raises(ValueError, match="box"):
        list(js.track_stream(config, seq.frames, (1, 2, 0, 4)))


def test_a_source_name_is_a_str_a_path_or_a_camera_int(tmp_path, config, seq):
    """track_stream reads a source by name: a pathlib.Path is that path (its message is the str's), an int a
    camera index; bytes are refused naming what a name is. `track` takes frames only: a name passed to it
    says to use track_stream (before: 'frame 0 ... got str 'i'', its first character read as a frame)."""
    missing = tmp_path / "nothing.mp4"
    with pytest.raises(ValueError, match=r"nothing.mp4: no such file or folder"):
        next(js.track_stream(config, missing, seq.boxes_xywh[0]))
    with pytest.raises(ValueError, match=r"^camera 97: cannot open it"):
        next(js.track_stream(config, 97, seq.boxes_xywh[0]))
    with pytest.raises(ValueError, match=r"a source by name is a str .* or a pathlib.Path, got bytes"):
        js.track_stream(config, b"imgs", seq.boxes_xywh[0])
    for name in ("imgs", missing, b"imgs"):
        with pytest.raises(ValueError, match=r"track takes frames, not a source name .*jaxstaple.track_stream"):
            js.track(config, name, seq.boxes_xywh[0])


@pytest.mark.parametrize("kind", ["list", "array", "generator"])
def test_realtime_over_frames_nobody_paces_is_refused(kind, seq, config):
    # hostile 70: realtime=True over a list read all 15 frames at once, kept the last and put frame 0's box on
    # frame 14; such frames have no pace of their own, so real time over them is refused, before any frame
    frames = {"list": list(seq.frames), "array": np.stack(seq.frames), "generator": iter(seq.frames)}[kind]
    with pytest.raises(ValueError, match=r"realtime=True needs frames that arrive at their own pace.*Feed\("):
        js.track_stream(config, frames, seq.boxes_xywh[0], realtime=True)


def test_realtime_over_a_paced_feed_of_a_list_tracks_from_its_first_frame(seq, config):
    feed = Feed(list(seq.frames), realtime=True, pace_fps=1000.0)
    results = list(js.track_stream(config, feed, seq.boxes_xywh[0]))
    assert results[0].frame == 0 and results[0].box == tuple(float(v) for v in seq.boxes_xywh[0])


@pytest.mark.parametrize("value", [-1, float("nan"), float("inf"), "soon", True])
def test_a_bad_stall_timeout_is_refused_as_the_cli_refuses_it(value, seq, config):
    # hostile 69: stall_timeout=-1 / nan were taken (-1: 'sent no frame for -1 s'; nan: never stalls)
    with pytest.raises(ValueError, match=r"stall_timeout must be a number of seconds > 0 \(0: wait for ever\)"):
        js.track_stream(config, list(seq.frames), seq.boxes_xywh[0], stall_timeout=value)


def test_stall_timeout_zero_waits_for_ever(seq, config):
    results = list(js.track_stream(config, list(seq.frames[:3]), seq.boxes_xywh[0], stall_timeout=0))
    assert [r.frame for r in results] == [0, 1, 2]
