"""Frames without texture (a dropped frame on a drone link, an exposure glitch): black, white or constant
frames must change neither the box nor the models, in every preset.

Before the guard, one black frame inflated the box (the scale filter's response to all-zero features is
flat, its argmax the largest scale, 1.02^16 = 1.37x) and three lost the target."""
from __future__ import annotations

import numpy as np
import pytest
from _fixtures import SMALL_64_CELLS6_FIXED as SMALL  # test_redetect's: the guard does not depend on it

import jaxstaple as js
from jaxstaple.core import tracker as core_tracker
from jaxstaple.io.synthetic import blank_frames, make_sequence
from jaxstaple.scoring import metrics

PRESETS = ("staple", "staple_mf", "ours", "ours_occlusion", "ours_plus")
# the frame size of test_redetect's occlusion sequence: staple's and ours_occlusion's programs are the ones
# tests/core/test_redetect.py compiles (the session's JAX cache reads them back)
FRAME_HW = (120, 160)


@pytest.fixture(scope="module")
def sequence():
    return make_sequence(30, FRAME_HW, (20, 16), seed=21, speed=1.5)


@pytest.fixture(scope="module", params=PRESETS)
def tracker(request):
    return js.make_tracker(js.configs.by_name(request.param, **SMALL))


def _run(trk, frames, box):
    state = trk.init(frames[0], box)
    states, outs = [state], []
    for f in frames[1:]:
        state, out = trk.step(state, f)
        states.append(state)
        outs.append(out)
    return states, outs


@pytest.mark.parametrize("value, blank", [(0, (10,)), (0, (10, 11, 12)), (255, (10,)), (128, (15, 16))])
def test_blank_frames_change_neither_box_nor_models(tracker, sequence, value, blank):
    seq = blank_frames(sequence, blank, value)
    states, outs = _run(tracker, seq.frames, seq.boxes_xywh[0])
    first = blank[0]
    before = states[first - 1]
    for t in blank:
        after = states[t]
        for name in before._fields:
            if name in ("frame_index", "key"):
                continue
            # exact: the guard selects the old arrays, nothing is recomputed from them
            np.testing.assert_array_equal(np.asarray(getattr(after, name)), np.asarray(getattr(before, name)),
                                          err_msg=f"{name} changed on blank frame {t}")
        assert int(after.frame_index) == t
        out = outs[t - 1]
        assert not bool(out.usable) and not bool(out.reliable) and not bool(out.redetected)
        np.testing.assert_array_equal(np.asarray(out.box_xywh), np.asarray(outs[first - 2].box_xywh))


def test_tracking_goes_on_after_blank_frames(tracker, sequence):
    clean, _ = _run(tracker, sequence.frames, sequence.boxes_xywh[0])
    seq = blank_frames(sequence, (10, 11, 12), 0)
    states, outs = _run(tracker, seq.frames, seq.boxes_xywh[0])
    boxes = np.stack([np.asarray(o.box_xywh) for o in outs])[13:]
    iou = metrics.iou(boxes, sequence.boxes_xywh[14:])
    # the target moves ~1.5 px/frame, 4.5 px during the gap: well inside the search window, so the
    # tracker finds it again on the next frame; 0.5 IoU is the usual "tracked" line
    assert np.all(iou > 0.5), iou
    # and the box keeps its size (the defect grew the 16 px width to ~22 px for good)
    assert abs(float(boxes[-1, 2]) - float(sequence.boxes_xywh[-1, 2])) < 3.0


def test_textured_patch_is_usable():
    rng = np.random.default_rng(0)
    flat = np.full((32, 32, 3), 40.0, np.float32) + rng.normal(0, 0.5, (32, 32, 3)).astype(np.float32)
    textured = rng.uniform(0, 255, (32, 32, 3)).astype(np.float32)
    # sensor noise of std 0.5 on a constant frame is below the 2-grey-level floor; texture is far above
    assert not bool(core_tracker.patch_has_texture(flat, 2.0))
    assert bool(core_tracker.patch_has_texture(textured, 2.0))
