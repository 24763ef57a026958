"""io.live: what names a live source, opening one (one line when it cannot be), the reader
thread of real time (the newest frame kept, drops counted), the stall timeout, the loop `follow`, and the
in-place JSON-lines file of `track --jsonl` (io.outputs.LiveFile). No JAX: the tracker is a stub."""
from __future__ import annotations

import json
import threading

import cv2
import numpy as np
import pytest
from _fixtures import StubTracker, paced_frames, wait_until, write_video

from jaxstaple.io import frames, live, outputs
from jaxstaple.io.errors import UserError

BOX = np.float32([10, 10, 20, 16])


@pytest.mark.parametrize("text, expected", [
    ("0", True), ("97", True), ("rtsp://drone.local:8554/cam", True), ("http://h/x.mjpg", True),
    ("file:///tmp/a.mp4", True), ("RTSP://H/x", True), ("videotestsrc ! videoconvert ! appsink", True),
    ("video.mp4", False), ("seq/*.jpg", False), ("ftp://h/x.mp4", False), ("-1", False), ("0.5", False),
    # not a camera: whitespace, five digits, other scripts' digits (which \d and int() would take)
    (" 0", False), ("0 ", False), ("00000", False), ("\u0660", False), ("\uff10", False),
    # a glob with '!' is a glob, not a pipeline
    ("seq/[!x]*.jpg", False), ("run!1/*.jpg", False), ("videotestsrc ! video/x-raw,width=[320] ! appsink", True),
])
def test_what_names_a_live_source(text, expected):
    assert live.is_live(text) is expected


def test_a_path_that_exists_is_never_live(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "clip.mp4").touch()
    (tmp_path / "rtsp:").mkdir()      # a folder whose name starts like a URL scheme is that folder
    assert not live.is_live("clip.mp4") and not live.is_live("rtsp:")


@pytest.mark.parametrize("make, kind", [(lambda p: p.mkdir(), "folder"), (lambda p: p.touch(), "file"),
                                        (lambda p: p.symlink_to("/nonexistent/flight.mp4"), "link")])
def test_a_camera_index_that_is_also_a_path_is_refused_naming_both(tmp_path, monkeypatch, make, kind):
    """'0' with a folder, file or (dangling) link named 0 here could mean camera 0 or that path: refused in one
    line that says how to name each; './0' is the path."""
    monkeypatch.chdir(tmp_path)
    make(tmp_path / "0")
    with pytest.raises(live.LiveError, match=rf"names both camera 0 and the {kind} 0 here: write \./0") as info:
        live.is_live("0")
    assert "\n" not in str(info.value)
    assert not live.is_live("./0") and live.is_live("1")


def test_a_stream_url_that_is_also_a_path_is_refused_naming_both(tmp_path, monkeypatch):
    """'rtsp://h/cam' is also the path rtsp:/h/cam (POSIX folds the two slashes): with that folder here,
    refused like a camera index that is a path; another URL of the same host is still a stream."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rtsp:" / "h" / "cam").mkdir(parents=True)
    with pytest.raises(live.LiveError, match=r"names both the rtsp stream rtsp://h/cam and the folder rtsp:/h/cam"):
        live.is_live("rtsp://h/cam")
    assert live.is_live("rtsp://h/other")
    (tmp_path / "rtsp:" / "u:secret@h").mkdir()
    with pytest.raises(live.LiveError, match=r"rtsp://u:\*\*\*@h") as info:       # the password stays out
        live.is_live("rtsp://u:secret@h")
    assert "secret" not in str(info.value)


def test_an_empty_source_is_refused():
    """'' (an unset "$VIDEO") would otherwise read the current folder's images."""
    for text in ("", "  "):
        with pytest.raises(live.LiveError, match="SOURCE is empty"):
            live.is_live(text)


@pytest.mark.parametrize("text, says", [
    ("rtp://127.0.0.1:5000", r"no such file or folder, and rtp:// is not a stream scheme track opens \(rtsp://"),
    ("rstp://h/cam", r"rstp:// is not a stream scheme"),
    ("rtsp:/h/cam", r"no such file or folder, and not a rtsp stream: a stream URL is rtsp://host/"),
    ("clip.mp4", r"^clip.mp4: no such file or folder$"), (" 0", r"^' 0': no such file or folder$"),
])
def test_a_name_that_looks_like_a_stream_says_why_it_is_neither(tmp_path, monkeypatch, text, says):
    monkeypatch.chdir(tmp_path)
    assert live.is_live(text) is False
    with pytest.raises(UserError, match=says):
        frames.open_source(text)


def test_a_trailing_slash_names_a_folder(tmp_path, monkeypatch):
    """'0/' on a video file named 0 would read the file: refused (the slash says folder)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "0").write_bytes(b"a video file named 0")      # refused before it is opened
    with pytest.raises(UserError, match=r"^0/: names a folder \(its trailing slash\), but 0 is not a folder"):
        frames.open_source("0/")


def test_an_upper_case_scheme_is_requested_in_lower_case(monkeypatch):
    """ffmpeg never requests 'HTTP://...' (a server saw no request): the URL goes out with its scheme in
    lower case, the rest as written."""
    opened = []

    class Capture:
        def __init__(self, target, api):
            opened.append(target)

        def isOpened(self):
            return False

        def release(self):
            pass

    monkeypatch.setattr(cv2, "VideoCapture", Capture)
    with pytest.raises(live.LiveError, match="cannot open it"):
        live.open_live("HTTP://127.0.0.1:1/V.avi")
    assert opened == ["http://127.0.0.1:1/V.avi"]


def test_a_camera_that_does_not_exist_is_one_line():
    with pytest.raises(live.LiveError, match=r"^camera 97: cannot open it \(no such camera") as info:
        live.open_live("97")
    assert "\n" not in str(info.value)


def test_a_pipeline_without_gstreamer_says_so_in_one_line():
    if live.has_gstreamer():
        pytest.skip("this OpenCV build has GStreamer: a pipeline is opened, not refused")
    with pytest.raises(live.LiveError, match="has no GStreamer") as info:
        live.open_live("videotestsrc ! videoconvert ! appsink")
    assert "\n" not in str(info.value)


def test_a_missing_file_name_with_a_bang_says_both_readings(monkeypatch):
    # hostile 7: 'nofile!x.avi' was reported as a GStreamer pipeline only, never as a missing file
    monkeypatch.setattr(live, "has_gstreamer", lambda: False)
    with pytest.raises(live.LiveError, match=r"^nofile!x\.avi: no such file, and not a GStreamer pipeline here: "
                                             r"this OpenCV build .* has no GStreamer"):
        live.open_live("nofile!x.avi")


def test_a_file_url_with_two_slashes_says_the_name_was_read_as_the_host(tmp_path, monkeypatch):
    # hostile 16: 'file://v.avi' said 'no such file ()'
    monkeypatch.chdir(tmp_path)
    with pytest.raises(live.LiveError, match=r"file:///absolute/path \(three slashes\): here 'v\.avi' was read as "
                                             r"the URL's host; write file:///.*/v\.avi$"):
        live.open_live("file://v.avi")


class _FiniteStream:
    """A capture of a whole file over http: `count` frames announced, `sent` of them arrive, then reads fail."""

    def __init__(self, count: int, sent: int) -> None:
        self.count, self.sent, self.read_n = count, sent, 0

    def read(self):
        if self.read_n >= self.sent:
            return False, None
        self.read_n += 1
        return True, np.zeros((8, 8, 3), np.uint8)

    def get(self, prop):
        return {cv2.CAP_PROP_FRAME_COUNT: float(self.count), cv2.CAP_PROP_POS_FRAMES: float(self.read_n),
                cv2.CAP_PROP_POS_MSEC: 40.0 * self.read_n}.get(prop, 0.0)

    def release(self):
        pass


def test_a_stream_of_a_whole_file_ends_at_its_frame_count_not_by_the_stall_timeout():
    # hostile 41: an http stream that sent the whole file waited the stall timeout and ended as 'stalled'
    feed = live.Feed(live.LiveSource("stream http://h/s.avi", _FiniteStream(5, 5)), realtime=False,
                     stall_timeout=30.0)
    assert [f.number for f in feed] == list(range(5))           # a StallError (after 30 s) would fail this
    cut = live.Feed(live.LiveSource("stream http://h/s.avi", _FiniteStream(10, 5)), realtime=False,
                    stall_timeout=0.2)
    with pytest.raises(live.StallError, match="sent no frame for 0.2 s"):
        list(cut)                                               # cut half way: still a stall


def test_a_url_password_is_not_shown():
    assert live._without_password("rtsp://pilot:s3cret@10.0.0.2:8554/cam") == "rtsp://pilot:***@10.0.0.2:8554/cam"


def test_a_file_url_is_read_once_whole_and_ends(tmp_path):
    frames = [np.full((48, 64, 3), 20 * i, np.uint8) for i in range(6)]
    path = write_video(tmp_path / "v.avi", frames)
    source = live.open_live(path.resolve().as_uri())
    assert source.ends and source.fps == pytest.approx(30.0)
    with live.Feed(source, realtime=False, stall_timeout=5.0) as feed:
        got = list(feed)
    cap = cv2.VideoCapture(str(path))
    want = [cap.read()[1][..., ::-1] for _ in frames]
    cap.release()
    assert [f.number for f in got] == list(range(6))
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a.image, b)
    assert [f.source_ms for f in got] == pytest.approx([1000 * i / 30 for i in range(6)], abs=1.0)


def _track(feed, step_s=0.0):
    tracker = StubTracker(step_s)
    return list(live.follow(tracker, feed, BOX)), tracker


def test_realtime_with_a_slow_step_drops_frames_and_counts_them():
    # 60 frames at 500 fps (2 ms apart) against a 40 ms step: the source outruns the tracker ~20 times over,
    # so frames must be dropped; what is checked is the accounting, not a time
    feed = live.Feed(paced_frames(60, fps=500), realtime=True, stall_timeout=10.0)
    results, _ = _track(feed, step_s=0.04)
    assert feed.dropped > 0
    assert feed.produced == 60 and len(results) == feed.delivered
    assert len(results) + feed.dropped == 60                       # tracked + dropped = produced
    assert sum(r.dropped_before for r in results) == feed.dropped
    numbers = [r.frame for r in results]
    assert numbers[-1] == 59                                       # the last frame is the newest: never dropped
    # each gap in the frame numbers is the frames dropped just before (frame 0 too may be, when the
    # reader sends frame 1 before the loop took it)
    assert results[0].dropped_before == numbers[0]
    assert all(b - a - 1 == r.dropped_before for a, b, r in zip(numbers, numbers[1:], results[1:]))


def test_without_realtime_every_frame_is_tracked():
    feed = live.Feed(paced_frames(30, fps=500), realtime=False, stall_timeout=10.0)
    results, _ = _track(feed, step_s=0.005)
    assert feed.dropped == 0 and [r.frame for r in results] == list(range(30))


def test_settle_lets_go_of_what_waited_while_the_tracker_started():
    # frame 0, then 19 frames while the tracker starts (the test holds them back until frame 0 is taken),
    # then a wait: those 19 are skipped, not dropped
    taken, release = threading.Event(), threading.Event()

    def source():
        frames = paced_frames(20, fps=10_000)
        yield next(frames)
        taken.wait(10.0)
        yield from frames
        release.wait(10.0)
    feed = live.Feed(source(), realtime=True, stall_timeout=10.0)
    first = next(feed)
    taken.set()
    assert wait_until(lambda: feed.produced == 20, timeout=10.0, interval=0.01)
    skipped = feed.settle()
    release.set()
    rest = list(feed)
    assert first.number == 0 and rest == [] and skipped == 19
    assert feed.skipped == 19 and feed.dropped == 0 and feed.delivered == feed.produced == 1


def test_a_probe_and_the_frames_it_replaced_are_skipped_not_dropped():
    # fresh start: the probe only starts the tracker; the frames it replaced in the slot before it was taken
    # are no drop of a tracked run either (no result carries them)
    release = threading.Event()

    def source():
        yield from paced_frames(3, fps=10_000)
        release.wait(10.0)
    feed = live.Feed(source(), realtime=True, stall_timeout=10.0)
    assert wait_until(lambda: feed.produced == 3, timeout=10.0, interval=0.01)
    probe = next(feed)
    assert probe.number == 2 and probe.dropped_before == 2
    assert feed.settle(probe=True) == 3
    release.set()
    assert list(feed) == [] and feed.dropped == 0 and feed.skipped == 3 and feed.delivered == feed.produced == 0


def test_a_stalled_source_is_an_error_after_the_timeout():
    release = threading.Event()
    feed = live.Feed(paced_frames(3, fps=1000, after=release.wait), realtime=True, stall_timeout=0.3,
                     description="camera 0")
    got = []
    try:
        with pytest.raises(live.StallError, match=r"camera 0 sent no frame for 0\.3 s \(--stall-timeout\)"):
            for frame in feed:
                got.append(frame.number)
    finally:
        release.set()
        feed.close()
    assert got[-1] == 2                  # the frames before the stall were handed over (the newest of them last)


def test_an_error_of_the_source_comes_after_the_frames_before_it():
    def broken():
        yield np.zeros((48, 64, 3), np.uint8)
        yield np.zeros((48, 64, 3), np.uint8)
        raise OSError("the cable came loose")
    with live.Feed(broken(), realtime=False) as feed:
        got = []
        with pytest.raises(OSError, match="cable"):
            for frame in feed:
                got.append(frame)
    assert len(got) == 2


def test_follow_gives_the_flags_and_the_latency_of_every_frame():
    frames = [np.zeros((48, 64, 3), np.uint8) for _ in range(21)]
    results = list(live.follow(StubTracker(), frames, BOX))
    assert [r.frame for r in results] == list(range(21))
    assert results[0].box == tuple(BOX.tolist()) and results[0].output is None
    assert [r.reliable for r in results] == [t % 5 != 4 for t in range(21)]
    assert [r.redetected for r in results] == [t % 5 == 0 and t > 0 for t in range(21)]
    assert [r.found for r in results] == [t % 10 == 0 and t > 0 for t in range(21)]
    assert all(r.latency_ms >= 0 for r in results)
    line = json.loads(results[4].json())
    assert set(line) == set(outputs.LIVE_JSONL_KEYS)
    assert line["lost"] is True and line["reliable"] is False and line["box"] == [14.0, 10.0, 20.0, 16.0]


def test_follow_refuses_a_frame_of_another_size():
    frames = [np.zeros((48, 64, 3), np.uint8), np.zeros((40, 64, 3), np.uint8)]
    with pytest.raises(ValueError, match="frame 1"):
        list(live.follow(StubTracker(), frames, BOX))


def test_the_summary_line():
    assert live.latency_summary([1.0, 2.0, 3.0], 4, 1) == "frames 4, dropped 1, latency p50 2.0 ms / p99 3.0 ms"
    # hostile 45: the frames let go while the tracker started are said too (frames + dropped + skipped = sent)
    assert (live.latency_summary([1.0], 2, 0, 298)
            == "frames 2, dropped 0, skipped 298 while starting, latency p50 1.0 ms / p99 1.0 ms")


def test_a_live_start_tracks_from_a_frame_read_after_the_compile():
    # hostile 46: frame 0 initialised, the step then compiled while the camera ran on (frames 1..44 let go),
    # and frame 45 was stepped from frame 0's box: the target had moved away. Now the first frame only starts
    # the tracker (init and step compiled on it), and the first frame tracked is one sent after the compile
    feed_box: list = []
    settled, probe_taken = threading.Event(), threading.Event()

    class Compiling(StubTracker):
        def init(self, frame, box):
            feed_box.append(int(frame[0, 0, 0]))           # which frame init ran on
            probe_taken.set()
            return super().init(frame, box)

        def step(self, state, frame):
            if self.steps == 0:                             # "the compile": the source sends frames 1..10 meanwhile
                assert wait_until(lambda: feed.produced == 11, timeout=10.0, interval=0.005)
            return super().step(state, frame)

    def source():
        frames = paced_frames(21, fps=10_000)
        yield next(frames)                                  # frame 0: taken before the next is sent
        probe_taken.wait(10.0)
        yield from (next(frames) for _ in range(10))       # 1..10 while the tracker starts
        settled.wait(10.0)
        yield from frames                                   # 11..20: sent once it is ready

    def ready():
        feed.settle(probe=True)
        settled.set()
    feed = live.Feed(source(), realtime=True, stall_timeout=10.0)
    tracker = Compiling()
    results = list(live.follow(tracker, feed, BOX, ready=ready, warm_up=True, fresh_start=True))
    first = results[0]
    assert first.frame >= 11 and first.output is None and first.box == tuple(float(v) for v in BOX)
    assert feed_box == [0, first.frame]                     # init on the probe, then on the first frame tracked
    assert feed.skipped == 11                               # the probe and frames 1..10
    assert len(results) + feed.dropped + feed.skipped == 21
    assert sum(r.dropped_before for r in results[1:]) + first.dropped_before == feed.dropped


# ----------------------------------------------------------------------------- the JSON-lines file


def test_the_jsonl_file_is_readable_line_by_line_and_recorded_when_closed(tmp_path):
    path = tmp_path / "live.jsonl"
    f = outputs.LiveFile(path, "--jsonl")
    f.write_line('{"frame": 0}')
    assert path.read_text() == '{"frame": 0}\n'       # flushed: a follower sees it before the run ends
    f.close()
    assert outputs.is_ours(path)
    again = outputs.LiveFile(path, "--jsonl")          # a file jaxstaple wrote may be written again
    again.write_line('{"frame": 1}')
    again.close()
    assert path.read_text() == '{"frame": 1}\n' and outputs.is_ours(path)


def test_a_run_that_fails_before_its_first_line_leaves_the_earlier_file(tmp_path):
    path = tmp_path / "live.jsonl"
    f = outputs.LiveFile(path, "--jsonl")
    f.write_line('{"frame": 0}')
    f.close()
    outputs.LiveFile(path, "--jsonl").close()          # checked, never opened: nothing written or recorded
    assert path.read_text() == '{"frame": 0}\n' and outputs.is_ours(path)


def test_the_jsonl_file_refuses_a_users_file(tmp_path):
    path = tmp_path / "notes.jsonl"
    path.write_text('{"mine": 1}\n')
    with pytest.raises(UserError, match="was not written by jaxstaple"):
        outputs.LiveFile(path, "--jsonl")
    assert path.read_text() == '{"mine": 1}\n'


def test_a_killed_runs_jsonl_file_is_taken_for_what_it_is(tmp_path):
    # a run killed before it closed its file: the record names the path (LIVE_MARK, written when the file
    # was opened), every line is one of track's, the last one cut short
    record = live.FrameResult(0, 1.0, None, (1.0, 2.0, 3.0, 4.0), True, False, 1.0)
    path = tmp_path / "live.jsonl"
    killed = outputs.LiveFile(path, "--jsonl")
    killed.write_line(record.json())
    with open(path, "a") as f:
        f.write(record.json()[:20])                     # kill -9 in the middle of a line; never closed
    assert outputs.LIVE_MARK in (tmp_path / outputs.MANIFEST).read_text()
    f2 = outputs.LiveFile(path, "--jsonl")
    f2.write_line(record.json())
    f2.close()
    assert path.read_text() == record.json() + "\n"


def test_a_copy_of_a_jsonl_jaxstaple_wrote_is_not_replaced(tmp_path):
    # hostile 53: a user's copy (cp results.jsonl keep.jsonl) reads exactly like track's file, but no record
    # names keep.jsonl: it is the user's
    record = live.FrameResult(0, 1.0, None, (1.0, 2.0, 3.0, 4.0), True, False, 1.0)
    ours = tmp_path / "results.jsonl"
    f = outputs.LiveFile(ours, "--jsonl")
    f.write_line(record.json())
    f.close()
    keep = tmp_path / "keep.jsonl"
    keep.write_bytes(ours.read_bytes())
    with pytest.raises(UserError, match="keep.jsonl exists and was not written by jaxstaple"):
        outputs.LiveFile(keep, "--jsonl")
    assert keep.read_bytes() == ours.read_bytes()


def test_a_jsonl_that_is_a_symbolic_link_is_refused(tmp_path):
    # hostile 55: a link to a jaxstaple jsonl in another folder: writing through it replaced that file and
    # planted a record there
    elsewhere = tmp_path / "precious"
    elsewhere.mkdir()
    target = elsewhere / "results.jsonl"
    f = outputs.LiveFile(target, "--jsonl")
    f.write_line('{"frame": 0}')
    f.close()
    before = target.read_bytes(), (elsewhere / outputs.MANIFEST).read_bytes()
    work = tmp_path / "work"
    work.mkdir()
    (work / "link.jsonl").symlink_to(target)
    with pytest.raises(UserError, match="link.jsonl is a symbolic link"):
        outputs.LiveFile(work / "link.jsonl", "--jsonl")
    assert (target.read_bytes(), (elsewhere / outputs.MANIFEST).read_bytes()) == before
