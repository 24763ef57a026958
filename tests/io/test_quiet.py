"""io/quiet.py: what C libraries write on fd 2 during a decode is taken off the terminal and handed back
(fd-level output is only visible to pytest's capfd or a subprocess, not to contextlib.redirect_stderr)."""
from __future__ import annotations

import concurrent.futures
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from jaxstaple.io import frames, quiet


def test_decoder_lines_are_captured_not_printed(capfd):
    with quiet.capture() as said:
        os.write(2, b"libpng warning: iCCP: known incorrect sRGB profile\n")
        os.write(2, b"Corrupt JPEG data: 12 extraneous bytes before marker 0xd9\n")
    assert said.lines == ["libpng warning: iCCP: known incorrect sRGB profile",
                          "Corrupt JPEG data: 12 extraneous bytes before marker 0xd9"]
    assert said.corrupt() == ["Corrupt JPEG data: 12 extraneous bytes before marker 0xd9"]
    assert capfd.readouterr().err == ""


def test_other_lines_go_back_to_stderr(capfd):
    """A line that is no decoder's (another thread's progress line) is written back, never lost."""
    with quiet.capture() as said:
        os.write(2, b"[3/10] Basketball: 725 frames\n")
        os.write(2, b"libpng error: Read Error\n")
    assert said.lines == ["libpng error: Read Error"] and not said.corrupt()
    assert capfd.readouterr().err == "[3/10] Basketball: 725 frames\n"


def test_fd2_restored_after_an_exception(capfd):
    with pytest.raises(RuntimeError):
        with quiet.capture():
            os.write(2, b"libtiff: inside\n")
            raise RuntimeError("boom")
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"


def test_nested_capture_sees_its_own_part(capfd):
    with quiet.capture() as outer:
        os.write(2, b"libpng warning: one\n")
        with quiet.capture() as inner:
            os.write(2, b"libpng warning: two\n")
    assert inner.lines == ["libpng warning: two"]
    assert outer.lines == ["libpng warning: one", "libpng warning: two"]
    assert capfd.readouterr().err == ""


def test_summary_is_one_tidy_line():
    lines = ["[ERROR:0@0.354] global loadsave.cpp:621 imread_ imread_('cut.bmp'): can't read data: OpenCV(5.1.0) "
             "/io/opencv/modules/imgcodecs/src/bitstrm.cpp:77: error: (-2:Unspecified error) Unexpected end of "
             "input stream in function 'readBlock'",
             "[mov,mp4,m4a,3gp,3g2,mj2 @ 0x55d1c0a3b2c0] moov atom not found",
             "[mov,mp4,m4a,3gp,3g2,mj2 @ 0x55d1c0a3b2c0] moov atom not found"]
    text = quiet.summarise(lines)
    assert text == ("imread_('cut.bmp'): can't read data: Unexpected end of input stream in function 'readBlock'; "
                    "[mov,mp4,m4a,3gp,3g2,mj2] moov atom not found")
    assert len(quiet.summarise(["libpng warning: " + "x" * 500])) == 300


def test_real_libjpeg_warning_is_captured(tmp_path, capfd):
    ok, buf = cv2.imencode(".jpg", np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8))
    data = bytearray(buf.tobytes())
    sos = data.rfind(b"\xff\xda")
    data[sos + (len(data) - sos) // 2] ^= 0x55
    with quiet.capture() as said:
        img = cv2.imdecode(np.frombuffer(bytes(data), np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and said.corrupt() and said.corrupt()[0].startswith("Corrupt JPEG data")
    assert capfd.readouterr().err == ""


def test_pool_decodes_never_share_a_capture(tmp_path, monkeypatch, capfd):
    """Frames decoded on a thread pool (as FrameReader does): the corrupt JPEG's warning is always its
    own, a valid frame decoded at the same time is never blamed for it, and nothing reaches fd 2."""
    monkeypatch.setenv("JAXSTAPLE_JPEG_DECODER", "cv2")      # every JPEG through cv2 and the capture
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (64, 96, 3), dtype=np.uint8)
    good = bytearray(cv2.imencode(".jpg", img)[1].tobytes())
    bad = bytearray(good)
    sos = bad.rfind(b"\xff\xda")
    bad[sos + (len(bad) - sos) // 2] ^= 0x55
    paths = []
    for i in range(40):
        p = tmp_path / f"{i:03d}{'.png' if i % 4 == 1 else '.jpg'}"
        if i % 4 == 1:
            cv2.imwrite(str(p), img)
        else:
            p.write_bytes(bytes(bad if i % 4 == 0 else good))
        paths.append(p)
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda p: frames.decode_frame(p, accept_damaged=True, with_reason=True)[1],
                                paths * 3))
    for p, reason in zip(paths * 3, results):
        damaged_file = int(p.stem) % 4 == 0
        assert (reason is not None) == damaged_file, (p, reason)
        assert reason is None or "Corrupt JPEG data" in reason
    assert capfd.readouterr().err == ""


def test_capture_without_fd2():
    """fd 2 closed (a daemon's stderr): the decode runs without a capture instead of failing."""
    code = ("import os; os.close(2)\n"
            "from jaxstaple.io import quiet\n"
            "with quiet.capture() as said:\n    pass\n"
            "print('ok', said.lines)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok []", out


def test_shared_captures_run_at_the_same_time(capfd):
    """Decodes on a pool are not serialised: two shared captures are open at once (a barrier both must
    reach inside their capture; with one lock around every capture it would time out)."""
    import threading
    barrier = threading.Barrier(2, timeout=20)
    got = {}

    def work(name, line):
        with quiet.capture(shared=True) as said:
            barrier.wait()
            if line:
                os.write(2, line)
            barrier.wait()
        got[name] = said.lines
    threads = [threading.Thread(target=work, args=("a", b"libpng warning: from a\n")),
               threading.Thread(target=work, args=("b", None))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got["a"] == ["libpng warning: from a"]
    assert got["b"] == ["libpng warning: from a"]        # a neighbour's line: why `call` decodes again alone
    assert capfd.readouterr().err == ""


def test_call_decodes_again_alone_when_a_line_shows_up(capfd):
    runs = []

    def decode(loud):
        runs.append(loud)
        if loud:
            os.write(2, b"Corrupt JPEG data: 3 extraneous bytes before marker 0xd9\n")
        return "frame"
    result, said = quiet.call(decode, False)
    assert result == "frame" and not said and runs == [False]          # nothing printed: one run
    result, said = quiet.call(decode, True)
    assert result == "frame" and runs[1:] == [True, True] and said.corrupt()
    assert capfd.readouterr().err == ""
