"""`jaxstaple show` (scoring/viewer.py) and the demo/track drawing (render.py).

A tiny folder-layout dataset of plain grey frames (so that every colour found in an output was drawn
by the viewer) and fake result files; nothing is tracked, nothing is compiled."""
from __future__ import annotations

import argparse
import json
import pathlib

import cv2
import numpy as np
import pytest

from jaxstaple import cli
from jaxstaple.datasets import load_dataset
from jaxstaple.io import outputs
from jaxstaple.io.errors import UserError
from jaxstaple.io.outputs import MANIFEST
from jaxstaple.io.render import GT_RGB, TRACKER_RGB, Renderer, draw_box, draw_gt_box
from jaxstaple.scoring import results, viewer
from jaxstaple.scoring.plots import assign_colours, tracker_colour

FRAME_HW = (180, 240)
NUM_FRAMES = 12
TRACKERS = ("ours", "staple", "opencv_kcf")


def gt_boxes(n: int = NUM_FRAMES) -> np.ndarray:
    return np.array([[40.0 + 8 * t, 50.0 + 3 * t, 40.0, 50.0] for t in range(n)])


def write_sequence(root: pathlib.Path, name: str = "alpha", n: int = NUM_FRAMES) -> None:
    """<root>/<name>/img/0001.png ... plain grey frames with a darker target, groundtruth.txt, meta.json."""
    folder = root / name / "img"
    folder.mkdir(parents=True)
    ramp = np.linspace(120, 170, FRAME_HW[1]).astype(np.uint8)
    for t, (x, y, w, h) in enumerate(gt_boxes(n)):
        img = np.repeat(np.repeat(ramp[None, :, None], FRAME_HW[0], axis=0), 3, axis=2).copy()
        img[int(y):int(y + h), int(x):int(x + w)] = 70
        cv2.imwrite(str(folder / f"{t + 1:04d}.png"), img)
    (root / name / "groundtruth.txt").write_text("".join(f"{x},{y},{w},{h}\n" for x, y, w, h in gt_boxes(n)))
    (root / name / "meta.json").write_text(json.dumps({"dataset": "synthetic"}))


@pytest.fixture
def tree(tmp_path):
    """(root, out, seq): sequence 'alpha' and results of three trackers ('ours' exactly on the truth)."""
    root, out = tmp_path / "data", tmp_path / "out"
    write_sequence(root, "alpha")
    write_sequence(root, "beta", n=5)
    (seq,), fails = load_dataset(root, "folder", names=["alpha"])
    assert not fails
    gt = seq.gt_xywh
    results.write_result(out, "ours", seq, gt)
    results.write_result(out, "staple", seq, gt + [9.0, 6.0, 0.0, 0.0])
    results.write_result(out, "opencv_kcf", seq, gt + [-12.0, 10.0, 6.0, -4.0])
    return root, out, seq


def count(img_bgr: np.ndarray, rgb, tol: int = 40) -> int:
    return int((np.abs(img_bgr.astype(int) - np.array(rgb[::-1])).sum(axis=2) < tol).sum())


def read_png(path: pathlib.Path) -> np.ndarray:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img


def no_temp_files(folder: pathlib.Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.startswith(".") and p.name != MANIFEST]


# ----------------------------------------------------------------------------- montage

def test_montage_shows_every_tracker_and_the_truth(tree):
    root, out, seq = tree
    path = viewer.show(out, root, "alpha")
    assert path == out / "show_alpha.png" and no_temp_files(out)
    img = read_png(path)
    # 8 tiles of 320x240 (frames enlarged from 240x180) in rows of 4, under a header strip
    assert img.shape[1] == 4 * 320 + 5 * 4 and img.shape[0] > 2 * 240
    colours = assign_colours(TRACKERS, first="ours")
    assert colours == {n: tracker_colour(n) for n in TRACKERS}
    for name in TRACKERS:
        assert count(img, colours[name]) > 500, name
    # 'ours' sits exactly on the ground truth and is drawn on top: the green band still shows
    assert count(img, GT_RGB) > 1500


def test_ground_truth_stays_visible_under_an_identical_box(tree):
    root, out, seq = tree
    both = read_png(viewer.show(out, root, "alpha", viewer.ShowOptions(trackers=["ours"], render=out / "ours.png")))
    assert count(both, tracker_colour("ours")) > 500
    assert count(both, GT_RGB) > 1500            # green on both sides of the red line
    assert count(both, (255, 255, 255), tol=10) > 500   # the white rim


def test_trackers_option_limits_what_is_drawn(tree):
    root, out, _ = tree
    img = read_png(viewer.show(out, root, "alpha", viewer.ShowOptions(trackers=["staple"])))
    assert count(img, tracker_colour("staple")) > 500
    assert count(img, tracker_colour("ours")) == 0
    assert count(img, tracker_colour("opencv_kcf")) == 0


def test_default_trackers_are_those_with_this_sequence(tree):
    root, out, _ = tree
    (beta,), _ = load_dataset(root, "folder", names=["beta"])
    results.write_result(out, "other", beta, beta.gt_xywh)       # results for beta only
    img = read_png(viewer.show(out, root, "alpha", viewer.ShowOptions(render=out / "a.png")))
    assert count(img, tracker_colour("ours")) > 500
    with pytest.raises(UserError, match="has no results for alpha"):
        viewer.show(out, root, "alpha", viewer.ShowOptions(trackers=["other"]))


def test_montage_tiles_and_jpg(tree):
    root, out, _ = tree
    path = viewer.show(out, root, "alpha", viewer.ShowOptions(tiles=3, render=out / "three.jpg"))
    img = cv2.imread(str(path))
    assert img is not None and img.shape[1] == 3 * 320 + 4 * 4


# ----------------------------------------------------------------------------- diagnostics

def write_diagnostics(path: pathlib.Path, n: int = NUM_FRAMES) -> pathlib.Path:
    fields = ["reliable", "apce", "fmax", "w_pwp", "redetected", "redetect_accepted", "mfo_fitness", "usable"]
    rows = []
    for t in range(1, n):
        unreliable = t in (4, 5, 6)
        rows.append([t, 0 if unreliable else 1, 3.5 if unreliable else 25.0, 0.8, 0.3, int(unreliable),
                     int(t == 5), 0.9 if unreliable else float("nan"), 1])
    path.write_text("frame," + ",".join(fields) + "\n"
                    + "".join(",".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in r) + "\n"
                              for r in rows))
    return path


def test_read_diagnostics(tmp_path):
    rows = viewer.read_diagnostics(write_diagnostics(tmp_path / "d.csv"), NUM_FRAMES)
    assert sorted(rows) == list(range(1, NUM_FRAMES))            # frame 0 initialises: no row
    assert rows[5]["reliable"] == 0 and rows[5]["redetect_accepted"] == 1 and rows[1]["apce"] == 25.0
    text = [t for t, _ in viewer.diagnostics_lines(rows[5], "ours")]
    assert text[0] == "ours:" and "R=0 UNRELIABLE" in text and "re-detection: ACCEPTED" in text
    text = [t for t, _ in viewer.diagnostics_lines(rows[4], "ours")]
    assert "re-detection: ran, rejected" in text
    text = [t for t, _ in viewer.diagnostics_lines(rows[1], "ours")]
    assert "R=1 reliable" in text and "re-detection: -" in text and "APCE 25  w_pwp 0.3" in text
    assert viewer.diagnostics_lines(None, "ours") == []


@pytest.mark.parametrize("content, message", [
    ("", "empty"),
    ("t,reliable\n1,1\n", "header 'frame,<field>"),
    ("frame,reliable\n1,1,3\n", "line 2 has 3 values"),
    ("frame,reliable\n1,yes\n", "line 2: cannot parse"),
    ("frame,reliable\n1.5,1\n", "not a frame index"),
    ("frame,reliable\n99,1\n", "line 2: frame 99, but the sequence has 12 frames"),
])
def test_bad_diagnostics_name_file_and_line(tmp_path, content, message):
    path = tmp_path / "d.csv"
    path.write_text(content)
    with pytest.raises(UserError, match=message) as info:
        viewer.read_diagnostics(path, NUM_FRAMES)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(UserError, match="no such file"):
        viewer.read_diagnostics(tmp_path / "missing.csv", NUM_FRAMES)


def test_montage_with_diagnostics(tree, tmp_path):
    root, out, _ = tree
    plain = read_png(viewer.show(out, root, "alpha", viewer.ShowOptions(render=out / "plain.png")))
    diag = read_png(viewer.show(out, root, "alpha", viewer.ShowOptions(
        render=out / "diag.png", diagnostics=write_diagnostics(tmp_path / "d.csv"))))
    assert plain.shape == diag.shape
    changed = (np.abs(plain.astype(int) - diag.astype(int)).sum(axis=2) > 60)
    assert changed.sum() > 2000                     # text drawn on the tiles
    assert count(diag, (255, 110, 90), tol=30) > 20  # 'R=0 UNRELIABLE' in its warning colour (frame 5)


# ----------------------------------------------------------------------------- video

def test_video_has_every_frame(tree):
    root, out, _ = tree
    target = out / "alpha.mp4"
    path = viewer.show(out, root, "alpha", viewer.ShowOptions(render=target))
    assert path == target and target.stat().st_size > 0 and no_temp_files(out)
    cap = cv2.VideoCapture(str(target))
    if not cap.isOpened():
        pytest.skip("this OpenCV build cannot read mp4v back")
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    assert len(frames) == NUM_FRAMES
    assert frames[0].shape[:2] == FRAME_HW
    # lossy codec: look for the colours loosely, on the frame with the boxes furthest apart
    assert count(frames[-1], GT_RGB, tol=90) > 50
    assert count(frames[-1], tracker_colour("staple"), tol=90) > 30


# ----------------------------------------------------------------------------- bad input

def test_bad_input_is_one_user_error(tree, tmp_path):
    root, out, _ = tree
    cases = [
        (dict(out=tmp_path / "nowhere", root=root, seq_name="alpha"), "results folder .* does not exist"),
        (dict(out=out, root=root, seq_name="gamma"), "--seq gamma"),
        (dict(out=out, root=tmp_path / "nodata", seq_name="alpha"), "--seq alpha: .*not a folder"),
        (dict(out=out, root=root, seq_name="alpha", trackers=["ghost"]), "tracker ghost: no results folder"),
        (dict(out=out, root=root, seq_name="alpha", trackers=["../x"]), "--trackers"),
        (dict(out=out, root=root, seq_name="alpha", render=out / "x.gif"), "use a .mp4"),
        (dict(out=out, root=root, seq_name="alpha", tiles=0), "--tiles"),
        (dict(out=out, root=root, seq_name="beta"), "no tracker under .* has results for beta"),
    ]
    for kwargs, message in cases:
        with pytest.raises(UserError, match=message):
            options = {k: kwargs.pop(k) for k in ("trackers", "render", "tiles") if k in kwargs}
            viewer.show(**kwargs, options=viewer.ShowOptions(**options))
    # a result file with the wrong number of lines
    (out / "ours" / "alpha.txt").write_text("1,2,3,4\n")
    with pytest.raises(UserError, match=r"tracker ours: .*alpha.txt: 1 lines, expected 12"):
        viewer.show(out, root, "alpha")


def test_failure_leaves_an_existing_montage_alone(tree):
    root, out, seq = tree
    target = out / "show_alpha.png"
    outputs.write_bytes(target, b"old montage", kind=None)    # an earlier show's (the guard replaces only those)
    pathlib.Path(seq.frame_paths[-1]).write_bytes(b"")       # the last frame (always shown) is unreadable
    with pytest.raises(UserError, match="0012.png"):
        viewer.show(out, root, "alpha")
    assert target.read_bytes() == b"old montage" and no_temp_files(out)


# ----------------------------------------------------------------------------- command line

def test_add_show_parser_and_cmd(tree, capsys, tmp_path):
    root, out, _ = tree
    parser = argparse.ArgumentParser(prog="jaxstaple")
    sub = parser.add_subparsers(dest="command", required=True)
    cli.add_show_parser(sub)
    diag = write_diagnostics(tmp_path / "d.csv")
    args = parser.parse_args(["show", str(out), "--root", str(root), "--seq", "alpha",
                              "--trackers", "ours,staple", "--render", str(tmp_path / "m.png"),
                              "--diagnostics", str(diag), "--format", "folder"])
    assert args.func is cli.cmd_show and args.diagnostics_of == "ours" and args.tiles == viewer.DEFAULT_TILES
    assert args.func(args) == 0
    assert f"wrote {tmp_path / 'm.png'}" in capsys.readouterr().out
    img = read_png(tmp_path / "m.png")
    assert count(img, tracker_colour("opencv_kcf")) == 0 and count(img, tracker_colour("staple")) > 500
    with pytest.raises(SystemExit):
        parser.parse_args(["show", str(out), "--seq", "alpha"])       # --root is required


# ----------------------------------------------------------------------------- render.py (demo, track)

def grey_frames(n: int = 10) -> list[np.ndarray]:
    return [np.full((240, 320, 3), 128, np.uint8) for _ in range(n)]


def test_renderer_montage_keeps_the_truth_visible_and_labels_frames(tmp_path):
    target = tmp_path / "demo.png"
    r = Renderer(target)
    box = np.array([100.0, 80.0, 40.0, 50.0])
    for f in grey_frames():
        r.add(f, box, box)                       # the tracker exactly on the truth
    r.close()
    img = cv2.imread(str(target))
    assert img.shape == (2 * 240 + 3 * 4, 3 * 320 + 4 * 4, 3)
    assert count(img, TRACKER_RGB) > 600                       # 6 boxes + legend swatches
    assert count(img, GT_RGB) > 1500                           # the green band around each
    tile = img[4:4 + 240, 4:4 + 320]
    assert (tile[:30, :120] > 200).all(axis=2).sum() > 30      # white 'frame 0' label top-left
    legend = tile[:60, 180:]
    assert count(legend, TRACKER_RGB) > 20 and count(legend, GT_RGB) > 20   # both colours explained


def test_renderer_labels_keyword_and_no_gt(tmp_path):
    with_gt, without = tmp_path / "a.png", tmp_path / "b.png"
    for path, gt in ((with_gt, np.array([10.0, 10.0, 30.0, 30.0])), (without, None)):
        r = Renderer(path, labels=("staple", "truth"))
        for f in grey_frames(3):
            r.add(f, np.array([10.0, 10.0, 30.0, 30.0]), gt, text="frame X")
        r.close()
    a, b = cv2.imread(str(with_gt)), cv2.imread(str(without))
    assert count(a, GT_RGB) > 100 and count(b, GT_RGB) == 0     # no truth: no green, no legend row for it
    assert a.shape == b.shape == (240 + 2 * 4, 3 * 320 + 4 * 4, 3)


def test_renderer_video_and_bad_suffix(tmp_path):
    target = tmp_path / "v.mp4"
    r = Renderer(target)
    for f in grey_frames(4):
        r.add(f, np.array([10.0, 10.0, 30.0, 30.0]), np.array([12.0, 10.0, 30.0, 30.0]))
    r.close()
    assert target.stat().st_size > 0
    with pytest.raises(UserError, match="--render"):
        Renderer(tmp_path / "x.gif")


def test_draw_helpers_skip_nan_boxes():
    img = np.zeros((50, 50, 3), np.uint8)
    draw_box(img, [np.nan, 1, 2, 3], (255, 255, 255))
    draw_gt_box(img, None)
    assert not img.any()
