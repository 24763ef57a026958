"""A target that moves while hidden: constant velocity behind a static occluder wider
than itself, 20 frames completely hidden. The paper's tracker must find it again within 10 frames of
its coming out; the search follows the last reliable motion (`redetect_motion_prior`) instead of staying
where the target vanished. Staple, which keeps learning the occluder, does not."""
from __future__ import annotations

import numpy as np
import pytest
from _fixtures import SMALL_64 as SMALL

import jaxstaple as js
from jaxstaple.io.synthetic import make_crossing
from jaxstaple.scoring import metrics


@pytest.fixture(scope="module")
def crossing():
    return make_crossing()


def _first_out(seq):
    hidden = np.isnan(seq.boxes_xywh[:, 0])
    last_hidden = int(np.nonzero(hidden)[0][-1])
    return last_hidden + 1


def test_the_crossing_hides_the_target_for_20_frames(crossing):
    hidden = np.isnan(crossing.boxes_xywh[:, 0])
    assert hidden.sum() == 21 and np.all(np.diff(np.nonzero(hidden)[0]) == 1)


def test_ours_finds_the_target_within_10_frames_of_coming_out(crossing):
    boxes, outs = js.track(js.configs.ours(**SMALL), crossing.frames, crossing.boxes_xywh[0], return_outputs=True)
    out_at = _first_out(crossing)
    iou = metrics.iou(boxes, crossing.boxes_xywh)
    found = np.nonzero(iou[out_at:out_at + 10] > 0.5)[0]
    assert found.size, f"not found within 10 frames of frame {out_at}: IoU {np.round(iou[out_at:out_at + 10], 2)}"
    # found means kept: from then on it stays on the target (0.5 IoU, the usual success line)
    start = out_at + int(found[0])
    assert np.all(iou[start:] > 0.5), np.round(iou[start:], 2)
    # it was a re-detection that did it, after the tracker had flagged the occlusion
    accepted = np.array([bool(o.redetect_accepted) for o in outs])
    assert accepted[out_at - 1:start].any()


def test_staple_stays_on_the_occluder(crossing):
    boxes = js.track(js.configs.staple(**SMALL), crossing.frames, crossing.boxes_xywh[0])
    iou = metrics.iou(boxes, crossing.boxes_xywh)
    out_at = _first_out(crossing)
    assert np.all(iou[out_at:] < 0.1)


def test_ours_plus_finds_the_target_too(crossing):
    """ours_plus (a stricter gate, a jump margin of 0.1 and a reference reset; numbers only, so the compiled
    step is ours') still takes the jump that finds the target: the margin refuses look-alikes, not this.
    It finds it later than ours (measured: 12 frames after it comes out, ours 7): the stricter gate flags
    frames sooner and learns slowly on them, so the running fitness of a true match stays higher (0.926
    against 0.891) and MFO needs the target further out before its box reaches 0.9 of it. 15 frames
    bound that, with the margin of 3 frames."""
    boxes, outs = js.track(js.configs.ours_plus(**SMALL), crossing.frames, crossing.boxes_xywh[0],
                           return_outputs=True)
    out_at = _first_out(crossing)
    iou = metrics.iou(boxes, crossing.boxes_xywh)
    found = np.nonzero(iou[out_at:out_at + 15] > 0.5)[0]
    assert found.size, f"not found within 15 frames of frame {out_at}: IoU {np.round(iou[out_at:out_at + 15], 2)}"
    assert np.all(iou[out_at + int(found[0]):] > 0.5)
    assert any(bool(o.redetect_accepted) for o in outs[out_at - 1:])


@pytest.mark.parametrize("reset_after", [0, 6])
def test_history_reset_after_a_long_unreliable_run(crossing, reset_after):
    """history_reset_after = K empties the APCE / Fmax reference on the K-th unreliable frame in a row (the
    next frame is then reliable by definition and starts a new reference); with 0 the reference only grows.
    The target is hidden for 20 frames, so the tracker runs unreliable for more than 6 in a row."""
    tracker = js.make_tracker(js.configs.ours_plus(history_reset_after=reset_after, **SMALL))
    state = tracker.init(crossing.frames[0], crossing.boxes_xywh[0])
    counts, runs = [], []
    for frame in crossing.frames[1:]:
        state, _ = tracker.step(state, frame)
        counts.append(int(state.history_count))
        runs.append(int(state.unreliable_run))
    counts, runs = np.array(counts), np.array(runs)
    assert runs.max() >= 6
    if reset_after:
        emptied = np.nonzero(counts == 0)[0]
        assert emptied.size and np.all(runs[emptied] == reset_after)     # emptied exactly at the K-th frame
        assert np.all(runs <= reset_after)                               # ... so no run grows past K
    else:
        assert counts.min() > 0 and np.all(np.diff(counts) >= 0)
