"""Lanes carry crops, not frames: the crop path's boxes equal the whole-frame path's
bit for bit, `crops.read_region` holds every pixel a step reads (poisoned frames), and a region that
outgrows the crop falls back to whole frames for that call, exactly and counted."""
from __future__ import annotations

import jax
import numpy as np
import pytest
from _fixtures import SMALL_64_FIXED as SMALL
from _fixtures import poisoned_outside, same_leaves

import jaxstaple as js
from jaxstaple import batch
from jaxstaple.core import crops, tracker
from jaxstaple.core.crops import Crop
from jaxstaple.core.features.color_names import color_table_for
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.core.subwindow import get_subwindow
from jaxstaple.io.synthetic import Occlusion, make_sequence

B = 2
CANVAS = (288, 384)
# the crop "auto" chooses for `cases` (the median first box's read, with slack, rounded up to a crop side):
# the fixed-crop tests take this size, so every crop test of staple shares one compiled crop program
CROP_HW = (128, 128)


def _near_border():
    """A target starting 8 px from the left border (frames cut from a wider sequence)."""
    seq = make_sequence(7, (288, 384), (24, 20), seed=5, speed=3.0)
    shift = int(seq.boxes_xywh[0, 0]) - 8
    return seq.frames[:, :, shift:].copy(), seq.boxes_xywh[0] - np.float32([shift, 0, 0, 0])


def _cases():
    """(frames, first box): canvas-sized frames, frames smaller than the canvas, a target near the border."""
    out = []
    for t, hw, target, seed in [(8, (288, 384), (20, 16), 0), (6, (120, 160), (14, 22), 1), (5, (288, 384), (26, 14), 2)]:
        s = make_sequence(t, hw, target, seed=seed, speed=3.0)
        out.append((s.frames, s.boxes_xywh[0]))
    out.append(_near_border())
    return out


@pytest.fixture(scope="module")
def cases():
    return _cases()


@pytest.fixture(scope="module")
def occlusion():
    # hidden for frames 12..19, back 1.2 target sizes away: the occlusion-tuned gate re-detects
    s = make_sequence(28, (288, 384), (22, 20), seed=4, speed=1.2, occlusion=Occlusion(12, 20, reappear_offset=(14, 26)))
    return s.frames, s.boxes_xywh[0]


def _jobs(sequences):
    return [batch.Job(str(i), iter(f), f.shape[1:3], b, len(f), payload=i) for i, (f, b) in enumerate(sequences)]


def _run(config, sequences, crop_hw, canvas_hw=CANVAS):
    sched = batch.LaneScheduler(config, batch_size=B, canvas_hw=canvas_hw, crop_hw=crop_hw)
    boxes = {r.job.payload: r.boxes_xywh for r in sched.run(_jobs(sequences))}
    assert all(v is not None for v in boxes.values())
    return sched, boxes


def _assert_same(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), f"sequence {k}: max diff {np.abs(a[k] - b[k]).max()}"


def test_staple_crops_equal_whole_frames(cases):
    config = js.configs.staple(**SMALL)
    full, boxes_full = _run(config, cases, None)
    cropped, boxes_crop = _run(config, cases, "auto")
    _assert_same(boxes_crop, boxes_full)          # bit-identical: same positions, same pixels gathered
    ch, cw = cropped.crop_hw
    assert ch < CANVAS[0] and cw < CANVAS[1]
    assert (ch, cw) == CROP_HW              # the size the other crop tests share (its program compiles once)
    per_slot = lambda s: s.stats.pixel_bytes / s.stats.lane_slots
    assert per_slot(full) == CANVAS[0] * CANVAS[1] * 3
    # calls whose lanes need more than crop_hw (the median first box's) take a larger size, never the canvas here
    assert ch * cw * 3 <= per_slot(cropped) < per_slot(full) / 2
    assert (cropped.stats.fallback_calls > 0) == (cropped.stats.crop_programs > 1)


def test_ours_crops_equal_whole_frames_with_redetection(occlusion, cases):
    config = js.configs.ours_occlusion(**SMALL)
    sequences = [occlusion, cases[3]]
    _, boxes_full = _run(config, sequences, None)
    cropped, boxes_crop = _run(config, sequences, "auto")
    _assert_same(boxes_crop, boxes_full)
    assert cropped.crop_hw[0] * cropped.crop_hw[1] < CANVAS[0] * CANVAS[1]


def test_too_small_a_crop_falls_back_exactly(cases):
    """A growing target outgrows a fixed crop: those calls run on whole frames, same boxes, counted."""
    config = js.configs.staple(**SMALL)
    grow = make_sequence(10, (288, 384), (30, 26), seed=3, zoom_per_frame=1.08)
    sequences = [(grow.frames, grow.boxes_xywh[0]), cases[0]]
    _, boxes_full = _run(config, sequences, None)
    # CROP_HW: the size "auto" chose above (its program is shared); the 30 x 26 target grows 2x and its reads
    # outgrow it after a few frames (measured: 4 of the 10 calls fall back)
    sched = batch.LaneScheduler(config, batch_size=B, canvas_hw=CANVAS, crop_hw=CROP_HW)
    boxes = {r.job.payload: r.boxes_xywh for r in sched.run(_jobs(sequences))}
    _assert_same(boxes, boxes_full)
    assert 0 < sched.stats.fallback_calls < sched.stats.calls
    assert sched.stats.fallback_lanes >= sched.stats.fallback_calls


@pytest.mark.parametrize("preset", ["staple", "ours_occlusion"])
def test_poisoned_frame_outside_read_region_changes_nothing(preset, occlusion):
    """Every state of a sequence (re-detection frames included for ours): step on the frame and on the frame
    poisoned outside read_region give identical states and outputs; init likewise with init_read_region;
    and a Crop of just the region gives the same too."""
    config = js.configs.by_name(preset, **SMALL)
    geometry = fixed_geometry(config)
    table = color_table_for(config.static())[0]
    frames, box = occlusion
    rng = np.random.default_rng(0)
    init = jax.jit(lambda f, hw: tracker.init(config, geometry, f, box, frame_hw=hw, color_table=table))
    step = jax.jit(lambda s, f: tracker.step(config, geometry, s, f, table))
    hw = np.asarray(frames.shape[1:3], np.float32)
    lo, hi = (np.asarray(v) for v in crops.init_read_region(config, geometry, box, hw))
    state = init(frames[0], hw)
    same = same_leaves
    assert same(init(poisoned_outside(frames[0], lo, hi, rng), hw), state)
    region = jax.jit(lambda s: crops.read_region(config, geometry, s))
    crop_step = jax.jit(lambda s, px, o: tracker.step(config, geometry, s, Crop(px, o), table))
    redetected, areas = 0, []
    for t in range(1, len(frames)):
        lo, hi = (np.asarray(v) for v in region(state))
        areas.append((hi - lo + 1).prod() / hw.prod())
        new, out = step(state, frames[t])
        assert same(step(state, poisoned_outside(frames[t], lo, hi, rng)), (new, out)), f"frame {t}"
        if t % 4 == 1 or out.redetected:      # the Crop itself (fewer compiles: one crop shape per frame)
            pixels = np.zeros((int(hw[0]), int(hw[1]), 3), np.uint8)      # one static shape, top-left
            pixels[:hi[0] - lo[0] + 1, :hi[1] - lo[1] + 1] = frames[t][lo[0]:hi[0] + 1, lo[1]:hi[1] + 1]
            assert same(crop_step(state, pixels, lo.astype(np.int32)), (new, out)), f"crop, frame {t}"
        redetected += bool(out.redetected)
        state = new
    if preset == "ours_occlusion":
        assert redetected >= 2          # the poisoning covered re-detection frames
    assert min(areas) < 0.5             # the region is a real part of the frame, not all of it


def test_crop_subwindow_is_bit_identical():
    """get_subwindow on a Crop holding the sampled pixels equals it on the frame (taps 1 and 2, a centre
    near the border: clamping happens in frame coordinates)."""
    rng = np.random.default_rng(1)
    frame = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    hw = np.float32([60, 80])
    for center, taps in [((30.3, 41.7), 1), ((2.2, 77.9), 2)]:
        center = np.float32(center)
        whole = get_subwindow(frame, center, np.float32([20.5, 17.0]), (16, 16), taps, hw)
        lo = np.clip(np.floor(center - 12), 0, hw - 1).astype(np.int32)
        crop = Crop(frame[lo[0]:lo[0] + 26, lo[1]:lo[1] + 26], lo)
        assert np.array_equal(np.asarray(get_subwindow(crop, center, np.float32([20.5, 17.0]), (16, 16), taps, hw)),
                              np.asarray(whole))


def test_bad_crop_hw_is_refused():
    config = js.configs.staple(**SMALL)
    for bad in ("tiny", (0, 10), 5):
        with pytest.raises(ValueError, match="crop_hw"):
            batch.LaneScheduler(config, batch_size=1, canvas_hw=CANVAS, crop_hw=bad)


def test_eval_with_crops_writes_the_same_files(tmp_path):
    """`evaluate` with `RunOptions(crop="auto")` (`jaxstaple eval --crop auto`) writes the box files the
    whole-frame run writes, byte for byte, through the run layer (Task -> compile_lanes -> GeometryScheduler)."""
    import cv2

    from jaxstaple.io.errors import UserError
    root = tmp_path / "data"
    # frames several times the targets: the crops are smaller than the frames. The largest frame is CANVAS
    # (the run's canvas) and both own crops are CROP_HW: the run reuses the programs of the tests above
    for name, t, hw, target, seed in [("a", 6, CANVAS, (20, 16), 0), ("b", 5, (200, 280), (14, 20), 1)]:
        seq = make_sequence(t, hw, target, seed=seed)
        (root / name / "img").mkdir(parents=True)
        for i, frame in enumerate(seq.frames):
            cv2.imwrite(str(root / name / "img" / f"{i + 1:04d}.png"), frame[..., ::-1])
        (root / name / "groundtruth.txt").write_text(
            "".join(f"{x:.2f},{y:.2f},{w:.2f},{h:.2f}\n" for x, y, w, h in seq.boxes_xywh.astype(np.float64)))
    common = dict(batch_size=B, config_overrides=SMALL, progress=False, report=False)
    full = js.evaluate(root, ("staple",), tmp_path / "full", js.RunOptions(crop="full", **common))
    auto = js.evaluate(root, ("staple",), tmp_path / "auto", js.RunOptions(crop="auto", **common))
    assert js.RunOptions(**common).crop == "auto"        # the default since eval/sweep default to --crop auto
    assert not full.failed and not auto.failed
    assert auto.trackers["staple"].stats.lanes.pixel_bytes < full.trackers["staple"].stats.lanes.pixel_bytes
    for name in ("a", "b"):
        assert (tmp_path / "auto" / "staple" / f"{name}.txt").read_bytes() == \
            (tmp_path / "full" / "staple" / f"{name}.txt").read_bytes()
    with pytest.raises(UserError, match="--crop must be one of full, auto"):     # refused when the options are made
        js.RunOptions(crop="half", **common)
