"""The one fixtures module: every builder, constant and small tracker config that more than one test
module uses (a test module never imports another test module; tests/project/test_test_layout.py checks).

Importable as `_fixtures` from every test folder: pytest's default (prepend) import mode puts tests/, the
folder of conftest.py, on sys.path.

Small tracker configs (config overrides, 16x16 cells or fewer, so each compiles in seconds). Each distinct
dict is a distinct compiled program; a module keeps the one it was written with, so a program that one
module compiles is read back by the others that use the same dict (the session's JAX cache). A module that
counts traces starts from zero (`batch.forget_programs()`) and one that counts compilations counts programs
read back too, so neither needs a program no other module compiles:
  SMALL_64                      default geometry, 64x64 area       (api, tracker, occlusion crossing, export,
                                                                     evaluation, reliability)
  SMALL_64_FIXED                the fixed 64x64 patch               (crops, ray engine)
  SMALL_64_BUCKETED             bucketed geometry                   (geometry)
  SMALL_64_CELLS6_FIXED         6-cell template, fixed patch        (redetect: one program for both boxes;
                                                                     degenerate frames, on redetect's frames)
  SMALL_48_FIXED_BINS8          48x48 fixed patch, 8 histogram bins (sweep, tail, lane cost, scheduler,
                                                                     hostile runs)
  SMALL_48_FIXED_SCALES5_CELLS4 48x48 fixed, 5 scales, 4 cells      (color names)
  SMALL_32_FIXED                32x32 fixed patch                   (fuzz of the API)

session_cache_folder(tmp_path_factory)   the session's JAX cache folder (worker processes, actors)

Trees on disk:
  make_tree(root, specs, bad=)   video sequences for the trackers to run on (GOOD, KILL: their specs;
                                 bad=True adds 'corrupt', 'nogt' and 'short')
  write_synthetic_frames(folder, n, seed, ext)   n frames of a 96x128 synthetic sequence
  write_folder_sequence(root, name, n, seed)     one 96x128 synthetic sequence in the `folder` layout
  make_dataset(root)             three tiny folder sequences for reports: 1-based OTB, UAV with NaN
                                 rows, 0-based VOT
  make_results(out, seqs)        'perfect', 'noisy' and 'partial' results for them
  report_tree(tmp_path_factory)  both of them in fresh folders
  write_gt_tree(root, seqs)      a `folder` tree of given ground truth (HAND_GT: the hand-computed clip)
  write_native_results(out, root, preds)         result files of boxes in the dataset's convention

Live video:
  StubTracker(step_s, on_step)   init/step without a compile (lost/found flags that vary; a slow step)
  paced_frames(n, fps, after=)   a generator source at a camera's pace (then a stall, when asked)
  write_video(path, frames, fps) an MJPG .avi of RGB frames
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import pathlib
import subprocess
import sys
import time
from collections.abc import Callable
from typing import NamedTuple, TypeVar

import cv2
import numpy as np
import pytest

from jaxstaple.datasets import Sequence, load_dataset
from jaxstaple.io.synthetic import SyntheticSequence, make_sequence
from jaxstaple.scoring import results

# ----------------------------------------------------------------------------- small tracker configs

SMALL_64 = {"fixed_area": 64.0**2}
SMALL_64_FIXED = {"fixed_area": 64.0**2, "geometry": "fixed"}
SMALL_64_BUCKETED = {"fixed_area": 64.0**2, "geometry": "bucketed"}
SMALL_64_CELLS6_FIXED = {"fixed_area": 64.0**2, "template_cells": 6, "geometry": "fixed"}
SMALL_48_FIXED_BINS8 = {"fixed_area": 48.0**2, "geometry": "fixed", "n_bins": 8}
SMALL_48_FIXED_SCALES5_CELLS4 = {"fixed_area": 48.0**2, "geometry": "fixed", "num_scales": 5, "template_cells": 4}
SMALL_32_FIXED = {"geometry": "fixed", "fixed_area": 32.0**2}

def session_cache_folder(tmp_path_factory):
    """The session's JAX compilation-cache folder (tests/conftest.py), for worker processes and actors to read
    what the session's tests compiled; a new folder of the caller's own where the session has none
    (JAXSTAPLE_TEST_JAX_CACHE=0)."""
    return os.environ.get("JAXSTAPLE_TEST_JAX_CACHE_SHARED") or tmp_path_factory.mktemp("jax_cache")


# ----------------------------------------------------------------------------- the eval tree

EVAL_BATCH_SIZE = 2       # lanes of the evaluation tests' batched program (with SMALL_64: one program for them all)
# (name, num_frames, frame_hw, target_hw, seed, dataset label): 'synthetic' is 0-based, 'OTB100' 1-based
GOOD = [("alpha", 8, (96, 128), (20, 16), 0, "synthetic"), ("beta", 12, (72, 96), (14, 20), 1, "synthetic"),
        ("gamma", 5, (96, 128), (18, 18), 2, "synthetic"), ("otbseq", 7, (96, 128), (16, 24), 3, "OTB100")]
KILL = [("k1", 4, (96, 128), (20, 16), 5, "synthetic"), ("k2", 40, (72, 96), (14, 20), 6, "synthetic"),
        ("k3", 50, (96, 128), (18, 18), 7, "synthetic"), ("k4", 30, (96, 128), (16, 24), 8, "synthetic")]


def _write_sequence(root: pathlib.Path, name: str, num_frames: int, frame_hw: tuple[int, int],
                    target_hw: tuple[int, int], seed: int, label: str) -> pathlib.Path:
    seq = make_sequence(num_frames, frame_hw, target_hw, seed=seed)
    folder = root / name
    (folder / "img").mkdir(parents=True)
    for t, frame in enumerate(seq.frames):
        cv2.imwrite(str(folder / "img" / f"{t + 1:04d}.jpg"), frame[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    boxes = seq.boxes_xywh.astype(np.float64) + ([1, 1, 0, 0] if label.startswith("OTB") else 0)
    (folder / "groundtruth.txt").write_text("".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n" for x, y, w, h in boxes))
    (folder / "meta.json").write_text(json.dumps({"dataset": label}))
    return folder


def make_tree(root: pathlib.Path, specs: list[tuple], *, bad: bool = False) -> pathlib.Path:
    """Video sequences of `specs` (GOOD, KILL) under root in the `folder` layout; `bad` adds 'corrupt'
    (an unreadable frame), 'nogt' (no ground truth) and 'short' (fewer frames than boxes)."""
    for spec in specs:
        _write_sequence(root, *spec)
    if bad:
        _write_sequence(root, "corrupt", 6, (96, 128), (20, 16), 10, "synthetic")
        (root / "corrupt" / "img" / "0004.jpg").write_bytes(b"not a jpeg")     # an unreadable frame
        _write_sequence(root, "nogt", 4, (96, 128), (20, 16), 11, "synthetic")
        (root / "nogt" / "groundtruth.txt").unlink()                              # missing ground truth
        _write_sequence(root, "short", 5, (96, 128), (20, 16), 12, "synthetic")
        for p in sorted((root / "short" / "img").iterdir())[3:]:
            p.unlink()                                                            # fewer frames than boxes
    return root


def run_eval_main(argv: list[str]) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `jaxstaple eval ARGV` run in this process."""
    from jaxstaple import cli  # here: a module that only takes a config from here does not import the CLI
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.eval_main(argv)
    return code, out.getvalue(), err.getvalue()


# ----------------------------------------------------------------------------- one synthetic sequence

SYNTHETIC_FRAME_HW, SYNTHETIC_TARGET_HW = (96, 128), (20, 16)


def write_synthetic_frames(folder: pathlib.Path, num_frames: int, seed: int = 0, ext: str = ".jpg") -> SyntheticSequence:
    """Frames 0001<ext>... of a synthetic sequence (SYNTHETIC_FRAME_HW) in folder; returns the sequence."""
    seq = make_sequence(num_frames, SYNTHETIC_FRAME_HW, SYNTHETIC_TARGET_HW, seed=seed)
    folder.mkdir(parents=True, exist_ok=True)
    for t, frame in enumerate(seq.frames):
        cv2.imwrite(str(folder / f"{t + 1:04d}{ext}"), frame[..., ::-1])
    return seq


def write_folder_sequence(root: pathlib.Path, name: str, num_frames: int, seed: int) -> SyntheticSequence:
    """ROOT/NAME as a `folder`-layout sequence (img/, groundtruth.txt, meta.json); returns the sequence."""
    seq = write_synthetic_frames(root / name / "img", num_frames, seed)
    (root / name / "groundtruth.txt").write_text(
        "".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n" for x, y, w, h in seq.boxes_xywh))
    (root / name / "meta.json").write_text(json.dumps({"dataset": "synthetic"}))
    return seq


# ----------------------------------------------------------------------------- the report tree

def make_dataset(root: pathlib.Path) -> None:
    """Three folder-format sequences (1-based OTB, 1-based UAV with NaN rows, 0-based VOT)."""
    rng = np.random.default_rng(7)
    specs = {
        "alpha": ("OTB100", "SV, FM  (official)", 12),
        "beta": ("UAV123_10fps", None, 15),
        "gamma": ("VOT", None, 9),
    }
    for name, (dataset, official, n) in specs.items():
        img = root / name / "img"
        img.mkdir(parents=True)
        for i in range(n):
            cv2.imwrite(str(img / f"{i + 1:05d}.jpg"), np.zeros((4, 4, 3), np.uint8))
        xy = np.cumsum(rng.normal(0, 4, size=(n, 2)), axis=0) + 100
        wh = rng.uniform(10, 40, size=(n, 2))
        gt = np.round(np.concatenate([xy, wh], axis=1), 2)
        rows = [",".join(f"{v:.2f}" for v in r) for r in gt]
        if name == "beta":
            rows[4] = rows[5] = "NaN,NaN,NaN,NaN"
        (root / name / "groundtruth.txt").write_text("\n".join(rows) + "\n")
        derived = {"derived_tags": ["FM", "FOC/OV(NaN rows)"] if name == "beta" else ["LR"]}
        (root / name / "meta.json").write_text(json.dumps(
            {"dataset": dataset, "official_attributes": official, "derived": derived}))


def make_results(out: pathlib.Path, seqs: list[Sequence]) -> None:
    """'perfect' (the ground truth), 'noisy' and 'partial' (no alpha, an incomplete beta) results."""
    rng = np.random.default_rng(8)
    for s in seqs:
        gt = np.nan_to_num(s.gt_xywh, nan=50.0)
        results.write_result(out, "perfect", s, gt, np.full(s.num_frames, 0.01))
        noisy = gt + rng.normal(0, 8, size=gt.shape)
        results.write_result(out, "noisy", s, noisy, np.full(s.num_frames, 0.04))
        if s.name != "alpha":  # 'partial' lacks alpha and has an incomplete beta
            results.write_boxes(out, "partial", s, np.repeat(gt[:1], s.num_frames, axis=0))
    (out / "partial" / "beta.txt").write_text("1,2,3,4\n")


def report_tree(tmp_path_factory: pytest.TempPathFactory) -> tuple[pathlib.Path, pathlib.Path, list[Sequence]]:
    """(root, out, seqs): `make_dataset` in a fresh folder, its Sequences, and `make_results` for them
    in another fresh folder."""
    root = tmp_path_factory.mktemp("data")
    out = tmp_path_factory.mktemp("out")
    make_dataset(root)
    seqs, _ = load_dataset(root)
    make_results(out, seqs)
    return root, out, seqs


def write_gt_result(out: pathlib.Path, tracker: str, seq: Sequence, seconds_per_frame: float = 0.01) -> pathlib.Path:
    """OUT/<tracker>/<seq>.txt with the sequence's own ground truth as boxes (a perfect tracker) and a
    times file of `seconds_per_frame` per frame."""
    return results.write_result(out, tracker, seq, seq.gt_xywh, np.full(seq.num_frames, seconds_per_frame))


def report_csv_rows(out: pathlib.Path) -> list[dict[str, str]]:
    """The rows of OUT/report.csv, as csv.DictReader gives them (every value a string)."""
    return list(csv.DictReader(io.StringIO((pathlib.Path(out) / "report.csv").read_text())))


# ----------------------------------------------------------------------------- trees of given ground truth

GT_TREE_FRAME_WH = (64, 48)     # (W, H) of write_gt_tree's frames


def write_gt_tree(root: pathlib.Path, seqs: dict[str, list], label: str = "UAV123",
                  attributes: dict[str, list[str]] | None = None) -> pathlib.Path:
    """A `folder` tree: {name: ground truth in the dataset's own convention} (1-based for UAV123)."""
    w, h = GT_TREE_FRAME_WH
    for name, gt in seqs.items():
        img = root / name / "img"
        img.mkdir(parents=True)
        for t in range(len(gt)):
            cv2.imwrite(str(img / f"{t + 1:04d}.png"), np.full((h, w, 3), 40 + t, np.uint8))
        (root / name / "groundtruth.txt").write_text(
            "".join(",".join("NaN" if math.isnan(v) else f"{v:g}" for v in row) + "\n" for row in gt))
        meta = {"dataset": label}
        if attributes and name in attributes:
            meta["official_attributes"] = ", ".join(attributes[name])
        (root / name / "meta.json").write_text(json.dumps(meta))
    return root


def spy_success_plots(monkeypatch) -> dict[str, tuple]:
    """{plot file name: (title, scores)} of every success plot a report draws from now on (report_files'
    success_plot spied on with monkeypatch; the plot is still drawn)."""
    from jaxstaple.scoring import report_files
    seen: dict[str, tuple] = {}
    real = report_files.success_plot

    def spy(path, curves, *args, **kw):
        seen[pathlib.Path(path).name] = (kw.get("title"), kw.get("scores"))
        return real(path, curves, *args, **kw)

    monkeypatch.setattr(report_files, "success_plot", spy)
    return seen


def write_native_results(out: pathlib.Path, root: pathlib.Path, preds_native: dict[str, list], tracker: str = "trk",
                         seconds: dict[str, np.ndarray] | None = None) -> dict[str, Sequence]:
    """Result files of `preds_native` (boxes in the dataset's convention), as `eval` writes them;
    returns {name: Sequence}."""
    seqs, fails = load_dataset(root)
    assert fails == []
    for s in seqs:
        pred = s.from_dataset_convention(np.asarray(preds_native[s.name], dtype=np.float64))
        times = None if seconds is None else seconds[s.name]
        results.write_result(out, tracker, s, pred, times)
    return {s.name: s for s in seqs}


NAN = [math.nan] * 4
# the hand-computed case (1-based boxes): a NaN row, a box on the left edge (x = 0), one past it
# (x = -6, centre -1.5), a NaN prediction; frame 0's prediction is one pixel off the ground truth
HAND_GT = [[1, 1, 10, 10], NAN, [0, 5, 10, 10], [-6, 5, 10, 10], [20, 20, 10, 10], [40, 40, 10, 10],
           [70, 40, 10, 10]]
HAND_PRED = [[2, 1, 10, 10], [50, 50, 10, 10], [40, 5, 10, 10], [30, 30, 10, 10], [25, 20, 10, 10],
             [70, 40, 10, 10], NAN]


# ----------------------------------------------------------------------------- processes

T = TypeVar("T")


def wait_until(condition: Callable[[], T], timeout: float, interval: float) -> T | None:
    """Call `condition()` every `interval` seconds until it returns something truthy (returned) or
    `timeout` seconds have passed (then its last, falsy value; None if it was never called)."""
    deadline = time.monotonic() + timeout
    value = None
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(interval)
    return value


def run_python(code: str, env: dict, timeout: float = 120) -> subprocess.CompletedProcess:
    """`python -c code` in a fresh interpreter with environment `env`; stdout and stderr captured as text."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=timeout)


# ----------------------------------------------------------------------------- live video (io.live, track --realtime)

class StubOut(NamedTuple):
    """The StepOutput fields the live path reads."""

    box_xywh: np.ndarray
    reliable: np.ndarray
    redetected: np.ndarray
    redetect_accepted: np.ndarray


class StubTracker:
    """init/step as jaxstaple.Tracker without a compile: the box moves one pixel right per frame; frame t is
    unreliable when t % 5 == 4, re-detected when t % 5 == 0 and found again when t % 10 == 0 (so the
    lost/found flags vary); each step
    sleeps `step_s` (a deliberately slow step) after `on_step(t)`."""

    def __init__(self, step_s: float = 0.0, on_step: Callable[[int], None] | None = None) -> None:
        self.step_s, self.on_step, self.steps = step_s, on_step, 0

    def init(self, frame, box):
        return (0, np.asarray(box, np.float32))

    def step(self, state, frame):
        t, box = state
        if self.on_step is not None:
            self.on_step(t + 1)
        if self.step_s:
            time.sleep(self.step_s)
        self.steps += 1
        box = box + np.float32([1, 0, 0, 0])
        n = t + 1
        return (n, box), StubOut(box, np.asarray(n % 5 != 4), np.asarray(n % 5 == 0), np.asarray(n % 10 == 0))


def paced_frames(n: int, fps: float, hw: tuple[int, int] = (48, 64), after: Callable[[], None] | None = None):
    """A generator of n grey-ramp uint8[h, w, 3] frames, one every 1 / fps seconds (a camera's pace); then
    `after()` (a test's stall: wait on an event)."""
    h, w = hw
    start = time.perf_counter()
    for i in range(n):
        delay = start + i / fps - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        frame = np.zeros((h, w, 3), np.uint8)
        frame[..., 0] = i % 256
        yield frame
    if after is not None:
        after()


def write_video(path: pathlib.Path, frames, fps: float = 30.0) -> pathlib.Path:
    """An MJPG .avi of RGB uint8[h, w, 3] frames (cv2.VideoWriter), for the live path."""
    frames = list(frames)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert writer.isOpened()
    for f in frames:
        writer.write(np.ascontiguousarray(f[..., ::-1]))
    writer.release()
    return path


# ----------------------------------------------------------------------------- the crops' read region

def poisoned_outside(frame: np.ndarray, lo, hi, rng: np.random.Generator) -> np.ndarray:
    """`frame` with every pixel outside the inclusive box [lo, hi] (y, x) replaced by random values."""
    out = rng.integers(0, 256, frame.shape, dtype=np.uint8)
    out[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1] = frame[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1]
    return out


def same_leaves(a, b) -> bool:
    """Whether two pytrees (states, outputs) hold bit-identical arrays, NaNs included."""
    import jax
    return all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def assert_reads_inside_region(config, geometry, init, step, frames: np.ndarray, box) -> list[float]:
    """init(frame, box) and step(state, frame) (jitted, full frames) give bit-identical states and outputs on
    every frame when everything outside `crops.init_read_region` / `crops.read_region` is poisoned; returns each
    step's region as a fraction of the frame."""
    import jax

    from jaxstaple.core import crops
    hw = np.asarray(frames.shape[1:3], np.float32)
    rng = np.random.default_rng(0)
    lo, hi = (np.asarray(v) for v in crops.init_read_region(config, geometry, box, hw))
    state = init(frames[0], box)
    assert same_leaves(init(poisoned_outside(frames[0], lo, hi, rng), box), state)
    region = jax.jit(lambda s: crops.read_region(config, geometry, s))
    areas = []
    for t in range(1, len(frames)):
        lo, hi = (np.asarray(v) for v in region(state))
        areas.append(float((hi - lo + 1).prod() / hw.prod()))
        new = step(state, frames[t])
        assert same_leaves(step(state, poisoned_outside(frames[t], lo, hi, rng)), new), f"frame {t}"
        state = new[0]
    return areas
