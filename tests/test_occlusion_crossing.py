"""A target that moves while hidden (issue 8, point 3): constant velocity behind a static occluder wider
than itself, 20 frames completely hidden. The paper's tracker must find it again within 10 frames of
its coming out; the search follows the last reliable motion (`redetect_motion_prior`) instead of staying
where the target vanished. Staple, which keeps learning the occluder, does not."""
from __future__ import annotations

import numpy as np
import pytest

import jaxstaple as js
from jaxstaple.io.synthetic import make_crossing
from jaxstaple.scoring import metrics

SMALL = dict(fixed_area=64.0**2)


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
