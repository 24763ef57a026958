"""Hostile decoders (and what third-party libraries print while decoding): the fast JPEG path equals
cv2 (Exif orientation wherever its block is), libjpeg's corrupt-data warnings make a frame damaged as a
cut file does, bytes after a JPEG's EOI are accepted, a 0-frame video is said to be one, and what C
libraries print on fd 2 ends up in the one-line error instead of on the terminal.

CLI rows run through tests/hostile/_hostile.py's `run_case` inside pytest's `capfd`, which also sees what C
code writes to fd 2 (run_case itself only captures Python's sys.stdout / sys.stderr): that must be
nothing. `track` runs with jaxstaple.make_tracker replaced by a fake (no compile).
"""
from __future__ import annotations

import io
import pathlib
import struct
import typing

import cv2
import numpy as np
import pytest
from _hostile import Case, case_ids, run_case

from jaxstaple.io import frames

# ----------------------------------------------------------------------------- JPEG makers


def picture(h=48, w=64, seed=0) -> np.ndarray:
    """BGR uint8[h, w, 3]: gradients plus noise (every block differs, so orientation and corruption show)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    base = np.stack([(x * 7) % 256, (y * 5) % 256, ((x + y) * 3) % 256], -1)
    return np.clip(base + rng.integers(-20, 20, base.shape), 0, 255).astype(np.uint8)


def jpeg(img=None, params=()) -> bytes:
    ok, buf = cv2.imencode(".jpg", picture() if img is None else img, list(params))
    assert ok
    return buf.tobytes()


def exif_segment(orientation: int, big_endian: bool = False) -> bytes:
    """An APP1 Exif segment whose IFD0 holds one entry: Orientation (0x0112, SHORT) = orientation."""
    e = ">" if big_endian else "<"
    tiff = ((b"MM" if big_endian else b"II") + struct.pack(e + "HI", 42, 8) + struct.pack(e + "H", 1)
            + struct.pack(e + "HHI", 0x0112, 3, 1) + struct.pack(e + "HH", orientation, 0) + struct.pack(e + "I", 0))
    payload = b"Exif\x00\x00" + tiff
    return b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload


def comment(n: int) -> bytes:
    """A COM segment of n bytes (at most 65533)."""
    return b"\xff\xfe" + struct.pack(">H", n + 2) + b"c" * n


def with_segments(data: bytes, *segments: bytes) -> bytes:
    """`data` (a JPEG) with `segments` inserted right after SOI."""
    return data[:2] + b"".join(segments) + data[2:]


def bit_flipped(data: bytes) -> bytes:
    """The JPEG with one byte of its entropy-coded data changed; SOS, EOI and the length stay."""
    sos = data.rfind(b"\xff\xda")
    at = sos + (len(data) - sos) // 2
    flipped = bytearray(data)
    flipped[at] ^= 0x55
    assert bytes(flipped).endswith(b"\xff\xd9") and len(flipped) == len(data)
    return bytes(flipped)


def cv2_read(path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None
    return img


@pytest.fixture(params=["auto", "cv2"])
def jpeg_decoder(request, monkeypatch):
    """Each decoder test runs with the simplejpeg fast path and with cv2 alone (JAXSTAPLE_JPEG_DECODER=cv2)."""
    if request.param == "auto":
        pytest.importorskip("simplejpeg")
    monkeypatch.setenv("JAXSTAPLE_JPEG_DECODER", request.param)
    return request.param


# ----------------------------------------------------------------------------- orientation


@pytest.mark.parametrize("where", ["first", "after-64KiB", "after-128KiB", "big-endian-after-64KiB"])
@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_anywhere_decodes_as_cv2(tmp_path, jpeg_decoder, where, orientation):
    # before (e4c19d0): an Exif block after 64 KiB was not seen by the simplejpeg path: the frame came
    # out unrotated (180 degrees off for orientation 3) while cv2.imread rotated it, with no word
    pad = {"first": [], "after-64KiB": [comment(60000), comment(10000)],
           "after-128KiB": [comment(65000), comment(65000), comment(100)],
           "big-endian-after-64KiB": [comment(65000), comment(2000)]}[where]
    data = with_segments(jpeg(), *pad, exif_segment(orientation, big_endian=where.startswith("big")))
    path = tmp_path / "f.jpg"
    path.write_bytes(data)
    got, damaged = frames.decode_frame(path, rgb=False)
    assert not damaged
    np.testing.assert_array_equal(got, cv2_read(path))          # exactly cv2's pixels, rotation included
    if orientation != 1:        # the test can fail: cv2 did turn the picture
        plain = cv2.imdecode(np.frombuffer(jpeg(), np.uint8), cv2.IMREAD_COLOR)
        assert got.shape != plain.shape or not np.array_equal(got, plain)


def test_exif_marker_walk_finds_late_block():
    data = with_segments(jpeg(), comment(65000), comment(65000), exif_segment(6))
    assert b"Exif" not in data[:65536]                         # the old 64 KiB window could not see it
    assert frames._jpeg_layout(data) == ("complete", True)
    assert frames._decode_jpeg_fast(data, True) is None         # the fast path steps aside for cv2


def test_unparsed_segments_fall_back_to_cv2(tmp_path, jpeg_decoder):
    """Bytes where a marker must be (here a segment length one short): orientation cannot be ruled out,
    so cv2 decodes; the pixels are cv2's either way."""
    data = jpeg()
    bad = data[:2] + b"\xff\xfe\x00\x05abcd" + data[2:]           # COM of length 5 with 4 bytes of payload
    assert frames._jpeg_layout(bad)[0] == "unparsed"
    assert frames._decode_jpeg_fast(bad, True) is None
    path = tmp_path / "f.jpg"
    path.write_bytes(bad)
    reference = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if reference is None:
        with pytest.raises(frames.FrameError):
            frames.decode_frame(path, rgb=False, accept_damaged=True)
    else:
        got, _ = frames.decode_frame(path, rgb=False, accept_damaged=True)
        np.testing.assert_array_equal(got, reference)


# ----------------------------------------------------------------------------- simplejpeg == cv2, a corpus


def _pil(img, **save) -> bytes:
    from PIL import Image
    mode = save.pop("mode", None)
    image = Image.fromarray(img[..., ::-1].copy())
    if mode:
        image = image.convert(mode)
    buf = io.BytesIO()
    image.save(buf, "JPEG", **save)
    return buf.getvalue()


def _corpus():
    out = {}
    sampling = {"444": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444, "422": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422,
                "411": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_411, "440": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_440}
    for h, w in [(1, 1), (7, 5), (17, 33), (121, 161)]:          # odd sizes: partial MCUs, upsampling edges
        img = picture(h, w, seed=h)
        out[f"baseline-{h}x{w}"] = lambda img=img: jpeg(img)
        out[f"progressive-{h}x{w}"] = lambda img=img: jpeg(img, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
        out[f"grey-{h}x{w}"] = lambda img=img: jpeg(np.ascontiguousarray(img[..., 0]))
        out[f"restart-{h}x{w}"] = lambda img=img: jpeg(img, [cv2.IMWRITE_JPEG_RST_INTERVAL, 1])
        out[f"optimized-q30-{h}x{w}"] = lambda img=img: jpeg(img, [cv2.IMWRITE_JPEG_OPTIMIZE, 1,
                                                                    cv2.IMWRITE_JPEG_QUALITY, 30])
        for name, factor in sampling.items():
            out[f"sampling{name}-{h}x{w}"] = lambda img=img, f=factor: jpeg(img, [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, f])
        # cv2 cannot write these: Pillow can (CMYK / Adobe, RGB without the YCbCr transform, progressive 4:2:0)
        out[f"pil-cmyk-{h}x{w}"] = lambda img=img: _pil(img, mode="CMYK")
        out[f"pil-grey-{h}x{w}"] = lambda img=img: _pil(img, mode="L")
        out[f"pil-rgb-no-transform-{h}x{w}"] = lambda img=img: _pil(img, keep_rgb=True)
        out[f"pil-progressive-420-{h}x{w}"] = lambda img=img: _pil(img, subsampling=2, progressive=True, optimize=True)
    return out


CORPUS = _corpus()


@pytest.mark.parametrize("name", list(CORPUS))
def test_generated_jpegs_decode_as_cv2(tmp_path, jpeg_decoder, name):
    """Where simplejpeg takes a JPEG its pixels are cv2's exactly; where they would differ (CMYK, RGB
    without transform) the fast path steps aside."""
    if name.startswith("pil-"):
        pytest.importorskip("PIL")
    try:
        data = CORPUS[name]()
    except (OSError, TypeError, ValueError) as exc:     # an older Pillow without keep_rgb
        pytest.skip(f"cannot write {name}: {exc}")
    path = tmp_path / "f.jpg"
    path.write_bytes(data)
    reference = cv2_read(path)
    got, damaged = frames.decode_frame(path, rgb=False)
    assert not damaged
    np.testing.assert_array_equal(got, reference)
    fast = frames._decode_jpeg_fast(data, False)
    if fast is not None:
        np.testing.assert_array_equal(fast, reference)
    rgb, _ = frames.decode_frame(path)
    np.testing.assert_array_equal(rgb, reference[..., ::-1])


# ----------------------------------------------------------------------------- damage


def test_bit_flipped_jpeg_is_damaged(tmp_path, jpeg_decoder, capfd):
    # before (e4c19d0): a bit-flipped JPEG that keeps its EOI decoded "fine"; only libjpeg's
    # "Corrupt JPEG data" line on stderr showed anything was wrong
    path = tmp_path / "f.jpg"
    path.write_bytes(bit_flipped(jpeg()))
    with pytest.raises(frames.FrameError, match=r"f\.jpg is damaged: the decoder reports corrupt data "
                                                r"\(Corrupt JPEG data.*\); pass --accept-damaged-frames"):
        frames.decode_frame(path)
    frame, reason = frames.decode_frame(path, accept_damaged=True, with_reason=True)
    assert reason.startswith("the decoder reports corrupt data (Corrupt JPEG data")
    assert capfd.readouterr().err == ""                                  # libjpeg's line was taken off fd 2
    np.testing.assert_array_equal(frame, cv2_read(path)[..., ::-1])     # the picture is cv2's


def test_cut_jpeg_reason_carries_libjpeg_line(tmp_path, capfd):
    data = jpeg()
    path = tmp_path / "cut.jpg"
    path.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(frames.FrameError, match=r"ends before the image does \(\d+ bytes; pass --accept"):
        frames.decode_frame(path)
    _frame, reason = frames.decode_frame(path, accept_damaged=True, with_reason=True)
    assert reason.startswith("the file ends before the image does") and "Premature end of JPEG file" in reason
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("tail", [b"\x00" * 100, b"garbage \xff\xda\x00\x01 more", b"\xff\xd8\xff\xe0 cut second image"])
def test_bytes_after_eoi_are_accepted(tmp_path, jpeg_decoder, tail):
    # before (e4c19d0): "frame ... is damaged: the file ends before the image does" for a complete
    # JPEG with bytes appended after EOI (cameras and editors write such files; cv2 decodes them)
    data = jpeg()
    path = tmp_path / "f.jpg"
    path.write_bytes(data + tail)
    got, damaged = frames.decode_frame(path, rgb=False)
    assert not damaged
    np.testing.assert_array_equal(got, cv2_read(path))
    np.testing.assert_array_equal(got, cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))


def test_frame_reader_keeps_the_reasons(tmp_path, jpeg_decoder):
    import concurrent.futures
    paths = []
    for i in range(6):
        p = tmp_path / f"{i + 1:04d}.jpg"
        p.write_bytes(bit_flipped(jpeg()) if i == 3 else jpeg())
        paths.append(p)
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        reader = frames.FrameReader(pool, paths, accept_damaged=True)
        assert len(list(reader)) == 6
        assert reader.damaged == 1 and reader.damage_reasons[0][0] == str(paths[3])
        assert "corrupt data" in reader.damage_reasons[0][1]
        strict = frames.FrameReader(pool, paths)
        with pytest.raises(frames.FrameError, match=r"0004\.jpg is damaged"):
            list(strict)


@pytest.mark.parametrize("ext", [".png", ".bmp", ".tiff"])
def test_cut_lossless_frame_is_one_message(tmp_path, ext, capfd):
    # before (e4c19d0): libpng's / OpenCV's lines on fd 2 around jaxstaple's own message
    ok, buf = cv2.imencode(ext, picture())
    data = buf.tobytes()
    path = tmp_path / f"f{ext}"
    path.write_bytes(data[:len(data) // 2])
    for accept in (False, True):
        with pytest.raises(frames.FrameError, match=rf"f\{ext}") as info:
            frames.decode_frame(path, accept_damaged=accept)
        assert "\n" not in str(info.value)
    assert capfd.readouterr().err == ""


# ----------------------------------------------------------------------------- videos


def _write_video(path: pathlib.Path, n: int, fourcc="MJPG"):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10, (96, 64))
    assert writer.isOpened()
    for i in range(n):
        writer.write(picture(64, 96, seed=i))
    writer.release()
    return path


def test_zero_frame_video_says_so(tmp_path, capfd):
    # before (e4c19d0): "cannot read video (not a video file, or no codec for it)" for a valid AVI of 0 frames
    path = _write_video(tmp_path / "empty.avi", 0)
    with pytest.raises(frames.FrameError, match=r"empty\.avi: the video holds no frames"):
        frames.open_source(str(path))
    assert capfd.readouterr().err == ""


def test_not_a_video_still_says_so(tmp_path, capfd):
    path = tmp_path / "notes.mp4"
    path.write_bytes(b"this is not a video\n" * 50)
    with pytest.raises(frames.FrameError, match=r"notes\.mp4: cannot read video \(not a video file"):
        frames.open_source(str(path))
    assert capfd.readouterr().err == ""


def test_whole_video_unchanged(tmp_path):
    path = _write_video(tmp_path / "v.avi", 5)
    got = list(frames.open_source(str(path)))
    cap = cv2.VideoCapture(str(path))
    want = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        want.append(frame[..., ::-1])
    cap.release()
    assert len(got) == len(want) == 5
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- the CLI: one line, nothing on fd 2


class _Out(typing.NamedTuple):
    box_xywh: np.ndarray


class _FakeTracker:
    """No compile: the box's x is the column of the frame's brightest column (orientation shows)."""

    def init(self, frame, box):
        return 0

    def step(self, state, frame):
        return state, _Out(np.array([float(np.argmax(frame.sum(axis=(0, 2)))), 1.0, 2.0, 2.0], np.float32))


def _folder(tmp, make_frame, n=4):
    (tmp / "seq").mkdir()
    for i in range(n):
        (tmp / "seq" / f"{i + 1:04d}.jpg").write_bytes(make_frame(i))
    return {"src": tmp / "seq"}


def frames_with(bad_index, bad):
    def setup(tmp):
        return _folder(tmp, lambda i: bad(jpeg()) if i == bad_index else jpeg())
    return setup


def lossless_cut(ext):
    def setup(tmp):
        (tmp / "seq").mkdir()
        for i in range(3):
            data = cv2.imencode(ext, picture())[1].tobytes()
            (tmp / "seq" / f"{i + 1:04d}{ext}").write_bytes(data[:len(data) // 2] if i == 1 else data)
        return {"src": tmp / "seq"}
    return setup


def video(n, cut=False, name="v.avi"):
    def setup(tmp):
        path = _write_video(tmp / name, n)
        if cut:
            data = path.read_bytes()
            path.write_bytes(data[:len(data) // 3])
        return {"src": path}
    return setup


def avi_flipped(tmp):
    """A 10-frame MJPEG AVI with two bytes changed in the middle of the file (inside a frame's JPEG data)."""
    path = _write_video(tmp / "v.avi", 10)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x55
    data[len(data) // 2 + 7] ^= 0x33
    path.write_bytes(bytes(data))
    return {"src": path}


def png_bad_idat(tmp):
    (tmp / "seq").mkdir()
    for i in range(3):
        data = bytearray(cv2.imencode(".png", picture())[1].tobytes())
        if i == 1:
            data[data.find(b"IDAT") + 20] ^= 0xFF        # the compressed image data, the IEND chunk intact
        (tmp / "seq" / f"{i + 1:04d}.png").write_bytes(bytes(data))
    return {"src": tmp / "seq"}


def not_written(ctx, result):
    assert not (ctx["tmp"] / "b.txt").exists()


def boxes(count):
    def check(ctx, result):
        assert len((ctx["tmp"] / "b.txt").read_text().splitlines()) == count
    return check


TRACK = ["track", "{src}", "--box", "1,1,8,8", "--out", "{tmp}/b.txt"]
CASES = [
    # before (e4c19d0): tracked, exit 0, with only libjpeg's "Corrupt JPEG data" line on stderr
    Case("track-bit-flipped-jpeg", TRACK, 2, r"^jaxstaple: error: frame \S*0003\.jpg is damaged: the decoder reports "
         r"corrupt data \(Corrupt JPEG data[^\n]*; pass --accept-damaged-frames", frames_with(2, bit_flipped), check=not_written),
    Case("track-bit-flipped-jpeg-accepted", TRACK + ["--accept-damaged-frames"], 0, None,
         frames_with(2, bit_flipped), check=lambda c, r: boxes(4)(c, r) or (
             "1 damaged frames tracked" in r.stdout or pytest.fail(r.stdout))),
    # before (e4c19d0): "frame .../0002.jpg is damaged: the file ends before the image does"
    Case("track-jpeg-bytes-after-eoi", TRACK, 0, None, frames_with(1, lambda d: d + b"\xff\xda trailer" * 8),
         check=lambda c, r: boxes(4)(c, r) or ("damaged" not in r.stdout or pytest.fail(r.stdout))),
    Case("track-cut-jpeg", TRACK, 2, r"0002\.jpg is damaged: the file ends before the image does",
         frames_with(1, lambda d: d[:len(d) // 2]), check=not_written),
    # before (e4c19d0): where libpng complains ("libpng error: Read Error") its lines were on stderr too
    Case("track-cut-png-accepted", TRACK + ["--accept-damaged-frames"], 2,
         r"0002\.png: not an image cv2 can decode", lossless_cut(".png"), check=not_written),
    Case("track-cut-png", TRACK, 2, r"0002\.png is damaged: the file ends before the image does",
         lossless_cut(".png"), check=not_written),
    # before (e4c19d0): OpenCV's "[ERROR:0@...] global loadsave.cpp..." lines on stderr
    Case("track-cut-bmp", TRACK, 2, r"0002\.bmp: not an image cv2 can decode \(.*Unexpected end of input",
         lossless_cut(".bmp"), check=not_written),
    Case("track-cut-tiff", TRACK, 2, r"0002\.tiff: not an image cv2 can decode \(TIFF", lossless_cut(".tiff"),
         check=not_written),
    # before (e4c19d0): "cannot read video (not a video file, or no codec for it)"
    Case("track-zero-frame-avi", TRACK, 2, r"v\.avi: the video holds no frames", video(0), check=not_written),
    Case("track-cut-avi", TRACK, 2, r"v\.avi ends after \d of the 10 frames", video(10, cut=True),
         check=not_written),
    Case("track-whole-avi", TRACK, 0, None, video(6), check=boxes(6)),
    # found in this round: ffmpeg's "[mjpeg @ 0x...] error count: 64" lines on stderr, the frame tracked
    Case("track-avi-corrupt-frame", TRACK, 2, r"frame \d+ \(0-based\) of video \S*v\.avi is damaged: the decoder "
         r"reports \[mjpeg\]", avi_flipped, check=not_written),
    Case("track-avi-corrupt-frame-accepted", TRACK + ["--accept-damaged-frames"], 0, None, avi_flipped,
         check=lambda c, r: boxes(10)(c, r) or ("1 damaged frames tracked" in r.stdout or pytest.fail(r.stdout))),
    # found in this round: libpng's "libpng error: IDAT: ..." line on stderr beside jaxstaple's
    Case("track-png-corrupt-idat", TRACK, 2, r"0002\.png: not an image cv2 can decode \(libpng error: IDAT",
         png_bad_idat, check=not_written),
]


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
@pytest.mark.parametrize("decoder", ["auto", "cv2"])
def test_hostile_decoder(case, decoder, tmp_path, monkeypatch, capfd):
    import jaxstaple
    monkeypatch.setenv("JAXSTAPLE_JPEG_DECODER", decoder)
    monkeypatch.setattr(jaxstaple, "make_tracker", lambda *a, **k: _FakeTracker())
    run_case(case, tmp_path)
    fd_level = capfd.readouterr()
    assert fd_level.err == "", f"case {case.id}: C libraries printed on fd 2: {fd_level.err!r}"


def test_late_exif_track_follows_cv2(tmp_path, monkeypatch, capfd):
    # before (e4c19d0): boxes from the unrotated frames (the fast path) differed from cv2's path
    import jaxstaple
    monkeypatch.setattr(jaxstaple, "make_tracker", lambda *a, **k: _FakeTracker())
    img = np.zeros((40, 60, 3), np.uint8)
    img[:, 5:8] = 255                                          # a bright column near the left edge
    data = with_segments(jpeg(img), comment(65000), comment(5000), exif_segment(3))
    ctx = _folder(tmp_path, lambda i: data, n=3)
    out = {}
    for decoder in ("auto", "cv2"):
        monkeypatch.setenv("JAXSTAPLE_JPEG_DECODER", decoder)
        case = Case(f"late-exif-{decoder}", ["track", str(ctx["src"]), "--box", "1,1,8,8", "--out",
                                             str(tmp_path / f"{decoder}.txt")], 0)
        run_case(case, tmp_path / decoder if (tmp_path / decoder).mkdir() is None else tmp_path)
        out[decoder] = (tmp_path / f"{decoder}.txt").read_text()
    assert out["auto"] == out["cv2"]
    xs = [float(line.split(",")[0]) for line in out["auto"].splitlines()[1:]]
    assert xs and all(x > 40 for x in xs)                      # rotated by 180 degrees: the column is at the right


# ----------------------------------------------------------------------------- the Color Names warning


def test_color_names_fallback_warning_is_one_line(tmp_path):
    # before (e4c19d0): Python's warning format, two lines ("...color_names_table.py:64: UserWarning: ..."
    # and the source line `warnings.warn(` below it)
    import os
    import subprocess
    import sys
    code = ("import warnings\n"
            "from jaxstaple.core.features.color_names_table import load_color_names\n"
            "load_color_names(); load_color_names()\n"
            "warnings.warn('another library', UserWarning)\n")
    script = tmp_path / "script.py"
    script.write_text(code)
    env = {k: v for k, v in os.environ.items() if k != "JAXSTAPLE_COLOR_NAMES"}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stderr.splitlines()
    ours = [line for line in lines if "Color Names" in line]
    assert ours == lines[:1], out.stderr                                    # once, and in one line
    assert ours[0].startswith("jaxstaple:0: ColorNamesFallbackWarning: Color Names: no w2c table given")
    # other libraries' warnings keep Python's own format (file:line, then the source line)
    assert len(lines) == 3 and "script.py:4: UserWarning: another library" in lines[1], out.stderr
    strict = subprocess.run([sys.executable, "-W", "error::UserWarning", str(script)], capture_output=True,
                            text=True, env=env, timeout=120)
    assert strict.returncode == 1 and "ColorNamesFallbackWarning" in strict.stderr    # filters still apply


# ----------------------------------------------------------------------------- jaxstaple-trax


def _trax_main(argv, capsys):
    """(exit code, stderr lines) of `jaxstaple-trax ARGV` run in this process (argv errors only: no session)."""
    from jaxstaple.integrations import trax_server
    try:
        code = trax_server.main(argv)
    except SystemExit as exc:
        code = exc.code
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    return code, err


@pytest.mark.parametrize("argv, says", [
    # before (e4c19d0): argparse's usage line and then the error: two lines
    (["--bogus"], r"^jaxstaple-trax: error: unrecognized arguments: --bogus"),
    (["--tracker"], r"^jaxstaple-trax: error: argument --tracker: expected one argument"),
    # before (e4c19d0): exit 1 (a SystemExit with a message)
    (["--set", "x"], r"--set takes KEY=VALUE .*got 'x'"),
    (["--set", "=3"], r"--set takes KEY=VALUE"),
    (["--set", "no_such_field=1"], r"--set no_such_field: not a StapleConfig field"),
    # before (e4c19d0): "out of bounds for int32" at the first frame, without the field's name
    (["--set", "template_interval=1099511627776"], r"template_interval must be .*int32"),
    (["--set", "redetect_max_coast=3e9"], r"redetect_max_coast"),
    (["--set", "lambda_=1e39"], r"lambda_ must be"),
    (["--tracker", "nope"], r"--tracker nope: unknown tracker"),
    # before (e4c19d0): a traceback (IsADirectoryError from the TraX library's FileLogger)
    (["--log", "{tmp}"], r"--log \S+: a folder"),
    (["--log", "{tmp}/file.txt/trax.log"], r"is a file, not a folder"),
])
def test_trax_bad_arguments_are_one_line_exit_2(argv, says, tmp_path, capsys):
    (tmp_path / "file.txt").write_text("x")
    code, err = _trax_main([a.format(tmp=tmp_path) for a in argv], capsys)
    assert code == 2 and len(err) == 1, (code, err)
    import re
    assert re.search(says, err[0]), err


def _trax_process(stdin, *extra, tmp_path=None):
    import subprocess
    import sys
    pytest.importorskip("trax")
    return subprocess.run([sys.executable, "-m", "jaxstaple.integrations.trax_server", "--set", "fixed_area=4096",
                           *extra], input=stdin, capture_output=True, timeout=120)


@pytest.mark.parametrize("stdin, says", [
    # before (e4c19d0): "jaxstaple-trax: error: Exception when waiting for command: Unknown"
    (b"garbage\n", r"the TraX protocol expected a message \(@@TRAX:initialize, frame or quit\) but read "
                   r"'garbage\\n', then stdin was closed$"),
    (b"", r"expected a message .* but stdin was closed \(the client went away\)$"),
    (b"@@TRAX:frame\n", r"but read '@@TRAX:frame\\n'.*\(Exception when waiting for command: Protocol error"),
])
def test_trax_garbage_or_closed_stdin_says_what_was_read(stdin, says):
    out = _trax_process(stdin)
    err = [line for line in out.stderr.decode().splitlines() if line.strip()]
    assert out.returncode == 1 and len(err) == 1, out
    import re
    assert err[0].startswith("jaxstaple-trax: error: the TraX protocol expected a message"), err
    assert re.search(says, err[0]), err
    assert b"@@TRAX:quit" in out.stdout                  # the client is told too


def test_trax_stdin_not_open_at_all():
    import subprocess
    import sys
    pytest.importorskip("trax")
    out = subprocess.run([sys.executable, "-c", "import os, sys; os.close(0)\n"
                          "from jaxstaple.integrations import trax_server\n"
                          "sys.exit(trax_server.main(['--set', 'fixed_area=4096']))"],
                         capture_output=True, timeout=120)
    err = [line for line in out.stderr.decode().splitlines() if line.strip()]
    assert out.returncode == 1 and len(err) == 1 and "but stdin is closed" in err[0], out


def test_trax_log_file_relative_path(tmp_path):
    import subprocess
    import sys
    pytest.importorskip("trax")
    # before (e4c19d0): a bare file name made the TraX library's os.makedirs('') fail (a traceback)
    out = subprocess.run([sys.executable, "-m", "jaxstaple.integrations.trax_server", "--log", "trax.log"],
                         input=b"", capture_output=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 1 and (tmp_path / "trax.log").is_file(), out
    assert b"Traceback" not in out.stderr


def test_trax_frames_use_the_frame_decoder(tmp_path, capfd):
    """A path image goes through io.frames (the checks `track` makes), not a bare cv2.imread."""
    trax = pytest.importorskip("trax")     # noqa: F841
    from trax.image import FileImage, ImageChannel

    from jaxstaple.integrations import trax_server
    good = tmp_path / "good.jpg"
    good.write_bytes(jpeg())
    flipped = tmp_path / "flipped.jpg"
    flipped.write_bytes(bit_flipped(jpeg()))
    late = tmp_path / "late.jpg"
    late.write_bytes(with_segments(jpeg(), comment(65000), comment(3000), exif_segment(3)))
    image = lambda p: {ImageChannel.COLOR: FileImage.create(str(p))}     # noqa: E731
    np.testing.assert_array_equal(trax_server._frame(image(good)), cv2_read(good)[..., ::-1])
    np.testing.assert_array_equal(trax_server._frame(image(late)), cv2_read(late)[..., ::-1])
    capfd.readouterr()
    # before (e4c19d0): cv2.imread tracked the corrupt frame, libjpeg's line on stderr
    with pytest.raises(ValueError, match=r"flipped\.jpg is damaged: the decoder reports corrupt data"):
        trax_server._frame(image(flipped))
    rgb = trax_server._frame(image(flipped), accept_damaged=True)
    assert rgb.shape == (48, 64, 3)
    with pytest.raises(ValueError, match=r"cannot read the frame \S*missing\.jpg: no such file"):
        trax_server._frame(image(tmp_path / "missing.jpg"))
    assert capfd.readouterr().err == ""


# ----------------------------------------------------------------------------- the got10k adapter


def test_got10k_track_reads_frames_with_the_frame_decoder(tmp_path, monkeypatch):
    # before (e4c19d0): the adapter's track opened frames with PIL: no damaged-frame check, and an Exif
    # orientation that track / eval apply (cv2) was ignored
    import jaxstaple.api
    from jaxstaple.integrations.got10k import Got10kTracker
    monkeypatch.setattr(jaxstaple.api, "make_tracker", lambda *a, **k: _FakeTracker())
    img = np.zeros((40, 60, 3), np.uint8)
    img[:, 5:8] = 255
    files = []
    for i in range(3):
        p = tmp_path / f"{i + 1:08d}.jpg"
        p.write_bytes(with_segments(jpeg(img), comment(65000), comment(100), exif_segment(3)))
        files.append(str(p))
    boxes, times = Got10kTracker("staple").track(files, [1, 1, 8, 8])
    assert boxes.shape == (3, 4) and times.shape == (3,)
    assert all(x > 40 for x in boxes[1:, 0])                  # the frames were turned as cv2 turns them
    pathlib.Path(files[1]).write_bytes(bit_flipped(jpeg(img)))
    with pytest.raises(frames.FrameError, match=r"00000002\.jpg is damaged: the decoder reports corrupt data"):
        Got10kTracker("staple").track(files, [1, 1, 8, 8])
    boxes, _ = Got10kTracker("staple", accept_damaged=True).track(files, [1, 1, 8, 8])
    assert boxes.shape == (3, 4)


def _trax_lines(out):
    return [line for line in out.stderr.decode().splitlines() if line.strip()]


def test_trax_log_refuses_a_file_jaxstaple_did_not_write(tmp_path):
    # before (abf1351, the hostile round's F-245): `--log mine/keep.txt` truncated the user's file and wrote
    # the TraX log over it, without the write guard's check
    import subprocess
    import sys
    pytest.importorskip("trax")
    (tmp_path / "mine").mkdir()
    keep = tmp_path / "mine" / "keep.txt"
    keep.write_bytes(b"the user's notes\n")
    out = subprocess.run([sys.executable, "-m", "jaxstaple.integrations.trax_server", "--log", "mine/keep.txt"],
                         input=b"", capture_output=True, timeout=120, cwd=tmp_path)
    err = _trax_lines(out)
    assert out.returncode == 2 and len(err) == 1, out
    assert err[0].startswith("jaxstaple-trax: error: --log mine/keep.txt exists and was not written by jaxstaple"), err
    assert b"@@TRAX:hello" not in out.stdout                     # refused before the session started
    assert keep.read_bytes() == b"the user's notes\n"
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["keep.txt"]     # no staging file left


def test_trax_log_is_recorded_and_a_rerun_replaces_it(tmp_path):
    # before (abf1351, the hostile round's F-245): the log was written without the record, so the guard
    # could not tell it from a user's file
    from jaxstaple.io.outputs import MANIFEST, is_ours
    log = tmp_path / "logs" / "trax.log"
    frame = tmp_path / "f.jpg"
    frame.write_bytes(jpeg())
    session = f'@@TRAX:initialize "10,10,20,20"\n@@TRAX:frame "file://{frame}"\n@@TRAX:quit\n'.encode()
    out = _trax_process(session, "--log", str(log))
    assert out.returncode == 0 and b"@@TRAX:state" in out.stdout, out
    first = log.read_text()
    assert first.startswith("@@TRAX:hello") and "@@TRAX:quit" in first and is_ours(log), first
    assert (tmp_path / "logs" / MANIFEST).is_file()
    out = _trax_process(b"", "--log", str(log))                  # a second session over its own log
    assert out.returncode == 1 and "but stdin was closed" in out.stderr.decode(), out
    second = log.read_text()
    assert second != first and second.startswith("@@TRAX:hello") and is_ours(log), second
    assert sorted(p.name for p in log.parent.iterdir()) == [MANIFEST, "trax.log"]


@pytest.mark.parametrize("stdin, read", [
    # before (abf1351, the hostile round's F-235): the server never exited (libtrax waits in a loop for the
    # rest of the message once stdin is closed)
    (b'@@TRAX:initialize "trax.image=path;', r"""read '@@TRAX:initialize "trax.image=path;'"""),
    (b'@@TRAX:initialize "10,10,20,20"\n', r"""read '@@TRAX:initialize "10,10,20,20"\\n'"""),   # no frame
])
def test_trax_message_cut_short_by_eof_ends_the_session(stdin, read, tmp_path):
    import re
    import subprocess
    import sys
    import time
    pytest.importorskip("trax")
    proc = subprocess.Popen([sys.executable, "-m", "jaxstaple.integrations.trax_server", "--set", "fixed_area=4096",
                             "--log", str(tmp_path / "trax.log")],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout.readline().startswith(b"@@TRAX:hello")     # the session has started
        proc.stdin.write(stdin)
        proc.stdin.close()
        closed = time.monotonic()
        proc.wait(timeout=30)                    # what it writes after the hello is a few lines
        took = time.monotonic() - closed
        stdout, stderr = proc.stdout.read(), proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = [line for line in stderr.decode().splitlines() if line.strip()]
    assert proc.returncode == 1 and len(err) == 1, (proc.returncode, err)
    assert took < 3, took
    assert re.search(rf"^jaxstaple-trax: error: the TraX protocol expected a message .* but {read}, then stdin "
                     rf"was closed before the request was complete$", err[0]), err
    assert stdout.startswith(b"@@TRAX:quit") and b"before the request was complete" in stdout   # the client is told
    log = (tmp_path / "trax.log").read_text()                    # the log is kept, without the wait loop's lines
    assert log.startswith("@@TRAX:hello") and log.endswith(";\n" if b"path;" in stdin else '"\n'), log[-200:]


@pytest.mark.parametrize("image, kind", [
    # before (abf1351, the hostile round's F-577): "the TraX protocol expected a message (@@TRAX:initialize,
    # frame or quit) but read '@@TRAX:initialize ...'" and the whole base64 payload
    ("data:image/jpeg;{b64}", "buffer"),
    # before (abf1351, the hostile round's F-578): the same message for a url image
    ("http://example.com/frames/{long}.jpg", "url"),
])
@pytest.mark.parametrize("version", ["v4", "v1"])
def test_trax_unsupported_image_type_says_so(image, kind, version):
    import base64
    import re
    b64 = base64.b64encode(jpeg(picture(96, 128))).decode()
    image = image.format(b64=b64, long="x" * 300)
    if version == "v4":      # an initialize with the region, then the frame with the image (vot-trax's Client)
        stdin = f'@@TRAX:initialize "10,10,20,20"\n@@TRAX:frame "{image}"\n@@TRAX:quit\n'
    else:                    # the image in the initialize (TraX before version 4)
        stdin = f'@@TRAX:initialize "{image}" "10,10,20,20"\n'
    out = _trax_process(stdin.encode())
    err = _trax_lines(out)
    assert out.returncode == 1 and len(err) == 1, out
    assert out.stdout.startswith(b"@@TRAX:hello") and b'"trax.image=path;memory;"' in out.stdout
    assert re.search(rf"^jaxstaple-trax: error: the TraX client sent a {kind} image \('.{{80}}\.\.\.'\) in its "
                     rf"(initialize|frame) message: jaxstaple-trax does not support {kind} images; its hello offers "
                     rf"path and memory images \(trax\.image=path;memory;\)$", err[0]), err
    assert image[:80] in err[0] and image[:81] not in err[0] and len(err[0]) < 400, err
    assert "expected a message" not in err[0]
    assert f"does not support {kind} images".encode() in out.stdout         # the client is told too
