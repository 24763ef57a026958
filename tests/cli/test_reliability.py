"""Nothing a user owns is overwritten or written outside its folder, every failure is one
clear line (exit 2), damaged frames are caught, and two evals cannot share one OUT.

Each test here failed before the fix (at commit acdb746): the message or the damage it checks for is
named in its docstring."""
from __future__ import annotations

import json
import os
import pathlib
import stat

import cv2
import numpy as np
import pytest
from _fixtures import EVAL_BATCH_SIZE, write_folder_sequence, write_synthetic_frames
from _fixtures import SMALL_64 as SMALL  # 16x16 cells: the batched program compiles in seconds

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.io import frames, outputs
from jaxstaple.run import evaluation as runner
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")


def _one_error_line(capsys, *needles) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err            # one line, no traceback
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err


def truncate(path: pathlib.Path, keep: float = 0.5):
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])


def read_only_folder(tmp_path: pathlib.Path) -> pathlib.Path:
    """A folder this process cannot create files in: a chmod 555 folder, or (as root, who ignores
    permissions) the read-only /sys; skips with the reason where neither refuses a write."""
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP | stat.S_IROTH | stat.S_IXOTH)
    for candidate in (folder, pathlib.Path("/sys")):
        try:
            (candidate / ".probe").write_text("x")
        except OSError:
            return candidate
        (candidate / ".probe").unlink()
    pytest.skip("no read-only folder here: this process may write everywhere (root, /sys writable)")


# ----------------------------------------------------------------------------- 1. writes outside --out

def _vot_tree(root: pathlib.Path, listing: str) -> pathlib.Path:
    seq = write_synthetic_frames(root / "good" / "color", 4)
    (root / "good" / "groundtruth.txt").write_text(
        "".join(f"{x},{y},{w},{h}\n" for x, y, w, h in seq.boxes_xywh))
    (root / "list.txt").write_text(listing)
    return root


@pytest.mark.parametrize("bad", ["../../x/evil", "/ABSOLUTE/victim", "..", "a\\b"])
def test_list_file_name_that_is_a_path_stops_eval_before_anything_runs(bad, tmp_path, capsys):
    """Before: a VOT list.txt line '../../x/evil' wrote x/evil.txt two folders above --out."""
    if bad.startswith("/ABSOLUTE"):
        victim = tmp_path / "victim.txt"
        victim.write_text("precious\n")
        bad = str(victim.with_suffix(""))
    root = tmp_path / "in" / "side" / "data"     # deep enough that '../../x/evil' stays inside tmp_path
    # the named folder exists, as in the attack (a listing line is only used when it is a folder)
    evil = (root / bad) if not bad.startswith("/") else pathlib.Path(bad)
    if bad not in ("..",) and "\\" not in bad:
        write_synthetic_frames(evil, 4)
        (evil / "groundtruth.txt").write_text("10,10,20,16\n" * 4)
    _vot_tree(root, f"good\n{bad}\n")
    out = tmp_path / "deep" / "er" / "out"
    before = sorted(p for p in tmp_path.rglob("*") if p.is_file())
    rc = cli.main(["eval", str(root), "--out", str(out), "--format", "vot", "--no-progress"])
    assert rc == 2
    _one_error_line(capsys, "list.txt: line 2", "not a usable sequence name")
    assert sorted(p for p in tmp_path.rglob("*") if p.is_file()) == before     # nothing written anywhere
    if bad.startswith("/"):
        assert (tmp_path / "victim.txt").read_text() == "precious\n"


def test_load_dataset_refuses_unsafe_names_and_result_paths_stay_in_out(tmp_path):
    root = _vot_tree(tmp_path / "data", "good\n../up\n")
    (tmp_path / "up").mkdir()
    seqs, failures = load_dataset(root, "vot")
    assert seqs == [] and "list.txt: line 2" in failures[0].message
    seqs, failures = load_dataset(root / "..", "vot", names=["../x"])
    assert seqs == [] and "not a usable sequence name" in failures[0].message
    for name in ("../x", "/etc/passwd", "a/b", "", ".."):
        with pytest.raises(ValueError, match="cannot name a result file"):
            results.result_path(tmp_path, "staple", name)
        with pytest.raises(ValueError, match="cannot name a result file"):
            results.times_path(tmp_path, name, "seq")
    assert results.result_path(tmp_path, "staple", "car1_s") == tmp_path / "staple" / "car1_s.txt"


def test_range_table_with_a_path_as_name_is_refused(tmp_path):
    from jaxstaple.datasets._io import read_ranges
    from jaxstaple.datasets.sequence import DatasetError
    table = tmp_path / "sequence_ranges.csv"
    table.write_text("name,start,end\ncar1,1,10\n../../etc,1,5\n")
    with pytest.raises(DatasetError, match="line 3"):
        read_ranges(table)
    js = tmp_path / "r.json"
    js.write_text(json.dumps({"../x": {"start_frame": 1, "end_frame": 3}}))
    with pytest.raises(DatasetError, match="not a usable sequence name"):
        read_ranges(js)


# ----------------------------------------------------------------------------- 2. track keeps --out intact

@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clip")
    seq = write_synthetic_frames(folder, 12, seed=3)
    return folder, ",".join(f"{v:.2f}" for v in seq.boxes_xywh[0])


# an earlier box file of track's, written through the write guard (so its record names it): these tests check
# that a failed run keeps it intact and a run that succeeds replaces it (a file of the user's is refused:
# test_hostile_writes)
PRECIOUS = "".join(f"{i}.000,{i}.000,10.000,10.000\n" for i in range(140))


def earlier_output(path) -> None:
    outputs.write_text(path, PRECIOUS, "--out", kind=None)


def test_track_with_unwritable_render_leaves_existing_out_untouched(clip, tmp_path, capsys):
    """Before: the existing 140-line --out was cut to 1 line, then the command failed."""
    folder, box = clip
    out = tmp_path / "boxes.txt"
    earlier_output(out)
    render = read_only_folder(tmp_path) / "video.mp4"
    diag = tmp_path / "diag" / "d.csv"
    diag.parent.mkdir()
    rc = cli.main(["track", str(folder), "--box", box, "--out", str(out), "--diagnostics", str(diag),
                   "--render", str(render)])
    assert rc == 2
    _one_error_line(capsys, "--render")
    assert out.read_text() == PRECIOUS
    # the outputs staged before --render failed its check are discarded: no hidden temporary is left
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == [outputs.MANIFEST]
    assert list(diag.parent.iterdir()) == []


def test_track_with_a_bad_frame_in_the_middle_leaves_existing_out_untouched(clip, tmp_path, capsys):
    """Before: the existing --out was left with the boxes up to the bad frame."""
    folder, box = clip
    broken = tmp_path / "frames"
    broken.mkdir()
    for p in sorted(folder.iterdir()):
        (broken / p.name).write_bytes(p.read_bytes())
    truncate(sorted(broken.iterdir())[6])
    out = tmp_path / "boxes.txt"
    earlier_output(out)
    rc = cli.main(["track", str(broken), "--box", box, "--out", str(out)])
    assert rc == 2
    _one_error_line(capsys, "0007.jpg", "damaged")
    assert out.read_text() == PRECIOUS
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [outputs.MANIFEST]  # no temporary left


def test_track_success_replaces_out_and_files_follow_the_umask(clip, tmp_path, capsys):
    folder, box = clip
    out = tmp_path / "boxes.txt"
    earlier_output(out)
    old = os.umask(0o022)
    try:
        rc = cli.main(["track", str(folder), "--box", box, "--out", str(out), "--diagnostics",
                       str(tmp_path / "d.csv")])
    finally:
        os.umask(old)
    assert rc == 0
    assert len(out.read_text().splitlines()) == 12
    assert stat.S_IMODE(out.stat().st_mode) == 0o644           # before: 0o600 (mkstemp's)
    assert stat.S_IMODE((tmp_path / "d.csv").stat().st_mode) == 0o644


def test_track_interrupted_renames_what_it_has_into_place(clip, tmp_path, capsys, monkeypatch):
    folder, box = clip
    import jaxstaple.api as api
    real_step, calls = api.Tracker.step, []

    def step(self, state, frame):
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return real_step(self, state, frame)
    monkeypatch.setattr(api.Tracker, "step", step)
    out = tmp_path / "boxes.txt"
    earlier_output(out)
    rc = cli.main(["track", str(folder), "--box", box, "--out", str(out)])
    assert rc == 130
    assert "interrupted: 5 boxes written" in capsys.readouterr().err
    assert len(out.read_text().splitlines()) == 5


def test_track_on_a_full_disk_is_one_line_and_keeps_out(clip, tmp_path, capsys, monkeypatch):
    """A full disk (ENOSPC while writing) ends in one line naming the file; --out keeps its contents."""
    folder, box = clip
    from jaxstaple.io import staging

    class Full:
        def __init__(self, path):
            self.path, self.n = path, 0

        def write(self, text):
            self.n += 1
            if self.n > 3:
                raise OSError(28, "No space left on device", str(self.path))

        def flush(self):
            pass

        def close(self):
            pass

    monkeypatch.setattr(staging.StagedFile, "open", lambda self: Full(self.path))
    out = tmp_path / "boxes.txt"
    earlier_output(out)
    rc = cli.main(["track", str(folder), "--box", box, "--out", str(out)])
    assert rc == 2
    _one_error_line(capsys, str(out), "No space left on device")
    assert out.read_text() == PRECIOUS


# ----------------------------------------------------------------------------- 3. output errors: one line

@pytest.mark.parametrize("case", ["out_is_folder", "parent_is_file", "diagnostics_read_only"])
def test_track_output_errors_are_one_line_exit_2(case, clip, tmp_path, capsys):
    """Before: each of these ended in a Python traceback with exit 1."""
    folder, box = clip
    argv = ["track", str(folder), "--box", box]
    if case == "out_is_folder":
        argv += ["--out", str(tmp_path)]
        needle = "is a folder"
    elif case == "parent_is_file":
        (tmp_path / "afile").write_text("x")
        argv += ["--out", str(tmp_path / "afile" / "boxes.txt")]
        needle = "is a file, not a folder"
    else:
        argv += ["--out", str(tmp_path / "b.txt"), "--diagnostics", str(read_only_folder(tmp_path) / "d.csv")]
        needle = "cannot write there"
    assert cli.main(argv) == 2
    _one_error_line(capsys, needle)


@pytest.mark.parametrize("how", ["report_json_is_a_folder", "read_only_folder"])
def test_report_that_cannot_write_is_one_line(how, tmp_path, capsys):
    """Before: a traceback with exit 1."""
    root = tmp_path / "data"
    seq = write_folder_sequence(root, "alpha", 3, 0)
    results_dir = tmp_path / "res"
    (s,), _ = load_dataset(root)
    results.write_result(results_dir, "staple", s, seq.boxes_xywh, np.full(3, 0.01))
    if how == "report_json_is_a_folder":
        (results_dir / "report.json").mkdir()
        needle = "report.json"
    else:
        if read_only_folder(tmp_path) == pathlib.Path("/sys"):
            pytest.skip("root ignores a chmod 555 results folder (the other case covers the message)")
        results_dir.chmod(0o555)
        needle = "Permission denied"
    try:
        assert cli.main(["report", str(results_dir), "--root", str(root)]) == 2
        _one_error_line(capsys, str(results_dir), needle)
    finally:
        results_dir.chmod(0o755)


def test_eval_checks_out_before_tracking(tmp_path, capsys):
    """Before: eval tracked a whole sequence and then failed with a traceback."""
    root = tmp_path / "data"
    write_folder_sequence(root, "alpha", 3, 0)
    (tmp_path / "afile").write_text("x")
    for out, needle in ((tmp_path / "afile", "is a file"), (tmp_path / "afile" / "sub", "is a file, not a folder")):
        assert cli.main(["eval", str(root), "--out", str(out), "--no-progress"]) == 2
        _one_error_line(capsys, needle)


# ----------------------------------------------------------------------------- 4. damaged frames

def test_truncated_jpeg_is_detected(tmp_path):
    """Before: cv2 decoded a cut JPEG as a half-grey picture and nothing said so."""
    path = tmp_path / "f.jpg"
    write_synthetic_frames(tmp_path / "src", 1)
    data = (tmp_path / "src" / "0001.jpg").read_bytes()
    path.write_bytes(data)
    whole, damaged = frames.decode_frame(path)
    assert not damaged and frames.is_complete_image(data)
    # the pixels are cv2.imread's
    np.testing.assert_array_equal(whole, cv2.imread(str(path))[..., ::-1])
    path.write_bytes(data[:len(data) // 2])
    assert cv2.imread(str(path)) is not None          # what let damaged frames through: imread decodes it
    with pytest.raises(frames.FrameError, match=r"f\.jpg is damaged"):
        frames.decode_frame(path)
    partial, damaged = frames.decode_frame(path, accept_damaged=True)
    assert damaged and partial.shape == whole.shape
    png = tmp_path / "f.png"
    cv2.imwrite(str(png), whole)
    assert frames.is_complete_image(png.read_bytes())
    assert not frames.is_complete_image(png.read_bytes()[:-20])


def test_eval_fails_only_the_damaged_sequence_unless_accepted(tmp_path):
    root = tmp_path / "data"
    write_folder_sequence(root, "alpha", 6, 0)
    write_folder_sequence(root, "beta", 6, 1)
    truncate(root / "beta" / "img" / "0004.jpg")
    out = tmp_path / "out"
    # whole frames (crop="full", not the default crops) in B = EVAL_BATCH_SIZE lanes: a program the other eval
    # tests compile (bucket, frame size, B); a damaged frame is refused when it is read, before any crop is cut
    summary = runner.evaluate(root, out=out, options=RunOptions(progress=False, config_overrides=SMALL, report=False,
                                                                crop="full", batch_size=EVAL_BATCH_SIZE))
    entry = summary.trackers["staple"]
    assert entry.done == ["alpha"]
    assert "0004.jpg is damaged" in entry.failed["beta"]
    summary = runner.evaluate(root, out=out, options=RunOptions(progress=False, config_overrides=SMALL, report=False,
                                                                accept_damaged=True, crop="full",
                                                                batch_size=EVAL_BATCH_SIZE))
    entry = summary.trackers["staple"]
    assert entry.done == ["beta"] and entry.damaged == {"beta": 1}


# ----------------------------------------------------------------------------- 5. one eval per OUT

def test_second_eval_on_the_same_out_is_refused(tmp_path, capsys):
    """Before: both runs redid every sequence."""
    root = tmp_path / "data"
    write_folder_sequence(root, "alpha", 3, 0)
    out = tmp_path / "out"
    out.mkdir()
    with results.exclusive_out(out):
        assert cli.main(["eval", str(root), "--out", str(out), "--no-progress"]) == 2
        _one_error_line(capsys, "another jaxstaple eval", f"pid {os.getpid()}")
    assert not (out / "staple").exists()
    with results.exclusive_out(out):       # released: it can be taken again
        pass


# ----------------------------------------------------------------------------- 6. the smaller ones

@pytest.mark.parametrize("text, expected", [
    ("-5,-4,30,30", [-5, -4, 30, 30]), ("50 46 25 62", [50, 46, 25, 62]), ("1, 2 ,3,4", [1, 2, 3, 4]),
    ("1.5,2.25,3,4", [1.5, 2.25, 3, 4])])
def test_box_text_forms(text, expected):
    np.testing.assert_array_equal(cli.parse_box(text), np.float32(expected))


def test_negative_box_reaches_the_box_check(clip, tmp_path, capsys):
    """Before: '--box -100,-100,25,62' failed in argparse ('expected one argument')."""
    folder, _ = clip
    assert cli.main(["track", str(folder), "--box", "-100,-100,25,62", "--out", str(tmp_path / "b.txt")]) == 2
    err = _one_error_line(capsys, "box")
    assert "expected one argument" not in err


def test_demo_with_no_frames_is_one_line(tmp_path, capsys):
    """Before: `demo --frames 0` ended in an IndexError traceback."""
    assert cli.main(["demo", "--frames", "0", "--out", str(tmp_path / "d")]) == 2
    _one_error_line(capsys, "--frames: must be an integer (>= 2: the first frame only initialises)")
    assert cli.main(["demo", "--frames", "1", "--out", str(tmp_path / "d")]) == 2
    _one_error_line(capsys, "--frames: must be an integer (>= 2: the first frame only initialises)")


def test_argument_errors_are_one_line(capsys):
    assert cli.main(["track"]) == 2
    _one_error_line(capsys, "required", "-h")
    assert cli.main(["eval", "/x", "--batch-size", "two", "--out", "o"]) == 2
    _one_error_line(capsys, "jaxstaple eval: error", "argument --batch-size: must be a positive integer, got 'two'")


def test_eval_result_files_follow_the_umask(tmp_path):
    root = tmp_path / "data"
    write_folder_sequence(root, "alpha", 3, 0)
    (s,), _ = load_dataset(root)
    old = os.umask(0o027)
    try:
        path = results.write_result(tmp_path / "o", "staple", s, np.ones((3, 4)), np.ones(3))
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


# ----------------------------------------------------------------------------- the JPEG decoders

@pytest.mark.parametrize("params", [[], [cv2.IMWRITE_JPEG_PROGRESSIVE, 1],
                                    [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444],
                                    [cv2.IMWRITE_JPEG_RST_INTERVAL, 2]])
def test_fast_jpeg_decoder_gives_cv2s_pixels(params, tmp_path, monkeypatch):
    """simplejpeg (when installed) is used for plain JPEGs; it must give exactly cv2.imread's pixels."""
    pytest.importorskip("simplejpeg", reason="simplejpeg is not installed (the test extra has it)")
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.integers(0, 256, (97, 131, 3)).astype(np.uint8), (5, 5), 0)
    path = tmp_path / "f.jpg"
    ok, buf = cv2.imencode(".jpg", img, params)
    path.write_bytes(buf.tobytes())
    assert frames._decode_jpeg_fast(buf.tobytes(), True) is not None        # the fast path is taken
    fast, _ = frames.decode_frame(path)
    monkeypatch.setenv("JAXSTAPLE_JPEG_DECODER", "cv2")
    slow, _ = frames.decode_frame(path)
    np.testing.assert_array_equal(fast, slow)
    np.testing.assert_array_equal(fast, cv2.imread(str(path))[..., ::-1])
    bgr, _ = frames.decode_frame(path, rgb=False)
    np.testing.assert_array_equal(bgr, cv2.imread(str(path)))


def test_fast_jpeg_decoder_leaves_exif_to_cv2():
    """cv2 applies an EXIF orientation and simplejpeg does not: such files go to cv2."""
    ok, buf = cv2.imencode(".jpg", np.zeros((8, 8, 3), np.uint8))
    data = buf.tobytes()
    exif = b"\xff\xe1\x00\x10Exif\x00\x00" + b"\x00" * 8
    assert frames._decode_jpeg_fast(data[:2] + exif + data[2:], True) is None
