"""The hostile-input table of `track` on live sources and live outputs (--realtime, --jsonl, --stall-timeout,
--source-fps, camera indices, stream URLs, pipelines).

Every row runs `jaxstaple.cli.main` in this process (tests/hostile/_hostile.py) against a tiny tree and a
5-frame MJPEG video; `track` builds the stub tracker (`stub_tracker`: nothing compiles). A refusal must be
one line, exit 2, before anything is written: the checks below also look at what was left behind. Where a
row says "was", it is a case a hostile round found silent or wrong and the fix it pins.
The behaviour of a run that goes through (lines that match --out, drops counted, a stall's boxes kept, a
closed stdout) is in tests/run/test_track.py and tests/io/test_live.py.
"""
from __future__ import annotations

import os
import pathlib

import pytest
from _hostile import BOX, Case, case_ids, run_case, tree, write_clip

from jaxstaple.io import live


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")      # the CLI must not write the user's JAX cache


@pytest.fixture(autouse=True)
def _no_gstreamer(monkeypatch):
    # the rows about pipelines check the message of an OpenCV without GStreamer (this one's may have it)
    monkeypatch.setattr(live, "has_gstreamer", lambda: False)


def video(tmp: pathlib.Path) -> dict:
    """The tree and a 5-frame MJPEG AVI as {video}; {work} an empty folder for outputs."""
    ctx = tree()(tmp)
    (tmp / "work").mkdir()
    ctx.update(video=write_clip(tmp / "clip.avi"), work=tmp / "work")
    return ctx


def linked(tmp: pathlib.Path) -> dict:
    """video(), and {link}: a symbolic link in {work} to a user's file in {precious}."""
    ctx = video(tmp)
    (tmp / "precious").mkdir()
    (tmp / "precious" / "results.dat").write_text("mine\n")
    (tmp / "work" / "link.dat").symlink_to(tmp / "precious" / "results.dat")
    ctx.update(link=tmp / "work" / "link.dat", precious=tmp / "precious")
    return ctx


def users_jsonl(tmp: pathlib.Path) -> dict:
    """video(), and {jsonl}: a JSON-lines file of the user's own (no jaxstaple record names it)."""
    ctx = video(tmp)
    path = tmp / "work" / "live.jsonl"
    path.write_text('{"frame": 0, "mine": true}\n')
    ctx["jsonl"] = path
    return ctx


def backed_up_jsonl(tmp: pathlib.Path) -> dict:
    """video(), a first run's {work}/live.jsonl, and {backup}: a hard link to it (`ln live.jsonl backup`)."""
    from jaxstaple import cli
    ctx = video(tmp)
    jsonl = tmp / "work" / "live.jsonl"
    assert cli.main(["track", str(ctx["video"]), "--box", BOX, "--out", str(tmp / "work" / "b.txt"),
                     "--jsonl", str(jsonl)]) == 0
    os.link(jsonl, tmp / "backup.jsonl")
    ctx.update(jsonl=jsonl, backup=tmp / "backup.jsonl", before=jsonl.read_text())
    return ctx


def backup_kept(ctx, result):
    assert pathlib.Path(ctx["backup"]).read_text() == ctx["before"]
    assert pathlib.Path(ctx["jsonl"]).read_text() != ctx["before"]          # the rerun wrote its own lines


def truncated(tmp: pathlib.Path) -> dict:
    """video(), and {cut}: its file cut to 60% of its bytes (the container still announces 5 frames)."""
    ctx = video(tmp)
    data = ctx["video"].read_bytes()
    (tmp / "cut.avi").write_bytes(data[:len(data) * 6 // 10])
    ctx["cut"] = tmp / "cut.avi"
    return ctx


def fifo(tmp: pathlib.Path) -> dict:
    ctx = video(tmp)
    os.mkfifo(tmp / "ff.avi")
    ctx["fifo"] = tmp / "ff.avi"
    return ctx


def nothing_written(ctx, result):
    """Refused before any work: {work} is as the setup left it (no output, no staging file)."""
    work = pathlib.Path(ctx["work"])
    assert sorted(p.name for p in work.iterdir()) == sorted(
        p.name for p in (pathlib.Path(ctx[k]) for k in ("link", "jsonl") if k in ctx) if p.parent == work)


def precious_kept(ctx, result):
    nothing_written(ctx, result)
    assert (pathlib.Path(ctx["precious"]) / "results.dat").read_text() == "mine\n"
    assert sorted(p.name for p in pathlib.Path(ctx["precious"]).iterdir()) == ["results.dat"]


def users_jsonl_kept(ctx, result):
    assert pathlib.Path(ctx["jsonl"]).read_text() == '{"frame": 0, "mine": true}\n'


def five_lines_each(ctx, result):
    """A 5-frame video tracked in real time: nothing dropped (the stub keeps up), one box and one JSON line a frame."""
    work = pathlib.Path(ctx["work"])
    assert len((work / "b.txt").read_text().splitlines()) == 5
    assert len((work / "live.jsonl").read_text().splitlines()) == 5


def beside(*names, link=None):
    """video(), run from {tmp} (the test chdirs there), with folders `names` (a/b/c made as a path) and, if
    given, a dangling symbolic link named `link`: a source name that is also a path here."""
    def setup(tmp: pathlib.Path) -> dict:
        ctx = video(tmp)
        for name in names:
            (tmp / name).mkdir(parents=True)
        if link is not None:
            (tmp / link).symlink_to(tmp / "gone" / "flight.mp4")
        return ctx
    return setup


def track(source="{video}", *extra, out="{work}/b.txt"):
    return ["track", source, "--box", BOX, "--out", out, *extra]


CASES = [
    # --- sources that are not there or not what they look like
    Case("camera-that-does-not-exist", track("97"), says=r"error: camera 97: cannot open it", setup=video,
         check=nothing_written),
    Case("pipeline-without-gstreamer", track("videotestsrc ! videoconvert ! appsink"), says=r"has no GStreamer",
         setup=video, check=nothing_written),
    # was: reported as a pipeline only, never as the missing file it may be
    Case("missing-file-with-a-bang", track("nofile!x.avi"),
         says=r"nofile!x\.avi: no such file, and not a GStreamer pipeline here", setup=video, check=nothing_written),
    # was: an empty SOURCE (an unset "$VIDEO") tracked the current folder's images, exit 0
    Case("source-empty", track(""), says=r"SOURCE is empty", setup=video, check=nothing_written),
    # was: the path was read silently where the name is also a camera index or a stream URL
    Case("camera-index-beside-a-folder", track("0"), says=r"'0' names both camera 0 and the folder 0 here: "
         r"write \./0", setup=beside("0"), check=nothing_written),
    Case("camera-index-beside-a-dangling-link", track("1"), says=r"names both camera 1 and the link 1",
         setup=beside(link="1"), check=nothing_written),
    Case("stream-url-beside-a-folder", track("rtsp://h/cam"),
         says=r"names both the rtsp stream rtsp://h/cam and the folder rtsp:/h/cam", setup=beside("rtsp:/h/cam"),
         check=nothing_written),
    # was: ' 0' and other scripts' digits opened camera 0
    Case("camera-index-with-a-space", track(" 0"), says=r"' 0': no such file or folder", setup=video,
         check=nothing_written),
    Case("camera-index-in-arabic-digits", track("\u0660"), says=r"no such file or folder", setup=video,
         check=nothing_written),
    # was: 'no such file or folder' alone for a scheme track does not open
    Case("stream-scheme-unknown", track("rtp://127.0.0.1:5000"), says=r"rtp:// is not a stream scheme track opens",
         setup=video, check=nothing_written),
    Case("stream-url-with-one-slash", track("rtsp:/h/cam"), says=r"not a rtsp stream: a stream URL is rtsp://",
         setup=video, check=nothing_written),
    # was: read as a GStreamer pipeline ('no such file, and not a GStreamer pipeline here')
    Case("glob-with-a-bang", track("{tmp}/seq/[!x]*.jpg"), says=r"no images match", setup=video,
         check=nothing_written),
    # was: the video was tracked although the slash names a folder
    Case("trailing-slash-on-a-video", track("{video}/"), says=r"names a folder \(its trailing slash\)", setup=video,
         check=nothing_written),
    # was: 'no such file ()': the name had been read as the URL's host
    Case("file-url-with-two-slashes", track("file://clip.avi"), says=r"three slashes.*read as the URL's host",
         setup=video, check=nothing_written),
    Case("file-url-of-a-missing-file", track("file:///nowhere/clip.avi"), says=r"/nowhere/clip\.avi", setup=video,
         check=nothing_written),
    # was: open() on a FIFO nobody writes blocked for ever, deaf to Ctrl-C and --stall-timeout
    Case("fifo-as-the-video", track("{fifo}", "--stall-timeout", "3"), says=r"ff\.avi is not a regular file",
         setup=fifo, check=nothing_written),
    # was: named by a file:// URL, a truncated video ended as if whole (exit 0); by its path it is refused
    Case("file-url-of-a-truncated-video", track("{cut_url}"), says=r"cut\.avi ends after \d of the 5 frames its "
         r"container announces", setup=lambda tmp: {**(c := truncated(tmp)), "cut_url": c["cut"].as_uri()}),
    # --- the live flags' values
    Case("stall-timeout-negative", track("{video}", "--stall-timeout", "-1"), says=r"--stall-timeout.*seconds",
         setup=video, check=nothing_written),
    Case("stall-timeout-nan", track("{video}", "--stall-timeout", "nan"), says=r"--stall-timeout.*seconds",
         setup=video, check=nothing_written),
    Case("stall-timeout-inf", track("{video}", "--stall-timeout", "inf"), says=r"--stall-timeout.*seconds",
         setup=video, check=nothing_written),
    Case("stall-timeout-word", track("{video}", "--stall-timeout", "soon"), says=r"--stall-timeout.*seconds",
         setup=video, check=nothing_written),
    Case("source-fps-zero", track("{video}", "--realtime", "--source-fps", "0"), says=r"--source-fps.*frames",
         setup=video, check=nothing_written),
    Case("source-fps-negative", track("{video}", "--realtime", "--source-fps", "-30"), says=r"--source-fps",
         setup=video, check=nothing_written),
    # was: silently ignored without --realtime
    Case("source-fps-without-realtime", track("{video}", "--source-fps", "10"),
         says=r"--source-fps 10 is the rate --realtime plays.*add --realtime", setup=video, check=nothing_written),
    # --- outputs: '-' is stdout for --jsonl only; links and a user's file are never replaced
    # was: --out - wrote a file named '-'
    Case("out-dash", track("{video}", "--jsonl", "-", out="-"), says=r"--out -: --out is a file, not stdout",
         setup=video, check=nothing_written),
    Case("diagnostics-dash", track("{video}", "--jsonl", "-", "--diagnostics", "-"),
         says=r"--diagnostics -: --diagnostics is a file, not stdout", setup=video, check=nothing_written),
    Case("render-dash", track("{video}", "--render", "-"), says=r"--render -: --render is a file, not stdout",
         setup=video, check=nothing_written),
    # was: a linked --jsonl replaced the link's target and planted a record beside it
    Case("jsonl-symlink", track("{video}", "--jsonl", "{link}"), says=r"--jsonl .*link\.dat is a symbolic link",
         setup=linked, check=precious_kept),
    Case("out-symlink", track("{video}", out="{link}"), says=r"--out .*link\.dat is a symbolic link", setup=linked,
         check=precious_kept),
    Case("diagnostics-symlink", track("{video}", "--diagnostics", "{link}"),
         says=r"--diagnostics .*link\.dat is a symbolic link", setup=linked, check=precious_kept),
    # was: a user's own JSON-lines file was replaced
    Case("jsonl-over-a-users-file", track("{video}", "--jsonl", "{jsonl}"), says=r"live\.jsonl", setup=users_jsonl,
         check=users_jsonl_kept),
    Case("jsonl-is-a-folder", track("{video}", "--jsonl", "{work}"), says=r"--jsonl .*work is a folder; name a file", setup=video,
         check=nothing_written),
    Case("jsonl-and-out-the-same-file", track("{video}", "--jsonl", "{work}/b.txt"), says=r"--out and --jsonl",
         setup=video, check=nothing_written),
    # was: the rerun emptied the file in place, so a hard-linked backup of the first run lost its lines
    Case("jsonl-rerun-keeps-a-hard-linked-backup", track("{video}", "--jsonl", "{jsonl}", "--source-fps", "50",
                                                           "--realtime"), code=0, setup=backed_up_jsonl,
         check=backup_kept),
    # --- what runs: a video played live through the stub, every output written
    Case("video-played-realtime", track("{video}", "--realtime", "--jsonl", "{work}/live.jsonl"), code=0,
         setup=video, check=five_lines_each),
]


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_live(case, tmp_path, stub_tracker, monkeypatch):
    monkeypatch.chdir(tmp_path)          # a name like '0' is looked up where the command runs
    run_case(case, tmp_path)
