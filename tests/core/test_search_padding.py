"""`search_padding`: Staple's background area reaches this many mean sides around the target (Staple: 1, a
window twice a square target). A target that moves about 0.9 of its size per frame leaves Staple's search
window and stays inside the window of padding 2; the batch crops' read region follows the larger window.
(The geometry's shapes: tests/core/test_geometry.py; the twin: tests/reference/test_parity_core.py.)
"""
from __future__ import annotations

import functools

import jax
import numpy as np
import pytest
from _fixtures import SMALL_64_FIXED, assert_reads_inside_region

from jaxstaple import configs
from jaxstaple.core import tracker
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io.synthetic import make_sequence

TARGET = 16.0         # px a side: a 32 px window (64 normalised px) at Staple's padding, 48 px at padding 2
SPEED = 13.0          # make_sequence's speed: steps of 14.4 px (0.9 target sizes) slowing to ~6 px by frame 8
STAPLE = configs.staple(**SMALL_64_FIXED)
PADDED = configs.staple(search_padding=2.0, **SMALL_64_FIXED)


def _compiled(config):
    geometry = fixed_geometry(config)
    return (geometry, jax.jit(functools.partial(tracker.init, config, geometry)),
            jax.jit(functools.partial(tracker.step, config, geometry)))


@pytest.fixture(scope="module")
def padded_tracker():
    return _compiled(PADDED)


@pytest.fixture(scope="module")
def fast_sequence():
    return make_sequence(16, (120, 240), (TARGET, TARGET), seed=0, speed=SPEED)


def _centre_errors(compiled, seq):
    _, init, step = compiled
    state = init(seq.frames[0], seq.boxes_xywh[0])
    boxes = [seq.boxes_xywh[0]]
    for frame in seq.frames[1:]:
        state, out = step(state, frame)
        boxes.append(np.asarray(out.box_xywh))
    centre = lambda b: np.asarray(b)[:, [1, 0]] + np.asarray(b)[:, [3, 2]] / 2
    return np.linalg.norm(centre(boxes) - centre(seq.boxes_xywh), axis=1)


def test_fast_target_staple_loses_it_padding_two_keeps_it(padded_tracker, fast_sequence):
    """The premise: the first three steps are >= 0.75 of the target's size. Staple's window (2 x the target)
    searches +- 8 px here, so it falls behind on frame 2 and never catches up (measured: 20 px off on frame 2,
    up to ~95 px); at padding 2 (3 x the target, +- 16 px) it stays within ~1 px (measured <= 1.3 px; the
    bound, a quarter of the target, is a track kept at every frame)."""
    seq = fast_sequence
    truth = seq.boxes_xywh[:, :2]
    assert np.all(np.linalg.norm(np.diff(truth, axis=0), axis=1)[:3] >= 0.75 * TARGET)
    staple_error = _centre_errors(_compiled(STAPLE), seq)
    padded_error = _centre_errors(padded_tracker, seq)
    assert staple_error[2] > TARGET and np.mean(staple_error[1:] > 20.0) > 0.5, staple_error.round()
    assert padded_error.max() < TARGET / 4, padded_error.round(1)


def test_read_region_holds_the_padded_window(padded_tracker, fast_sequence):
    """Batch crops cut each lane's frame to `crops.read_region`: with padding 2 it must hold the larger window.
    The frame poisoned outside the region gives bit-identical states and outputs on every frame, and the
    region is a real part of the frame (not all of it)."""
    geometry, init, step = padded_tracker
    areas = assert_reads_inside_region(PADDED, geometry, init, step, fast_sequence.frames, fast_sequence.boxes_xywh[0])
    assert min(areas) < 0.8, areas
