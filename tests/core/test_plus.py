"""The switches beyond the paper (`motion_search`, `redetect_motion_gate`): what each one does on
its own, and that the presets leave them off. Twin parity of the
two functions is in tests/reference/test_parity_core.py, end to end in tests/reference/test_parity_redetect.py."""

import dataclasses
import functools

import jax
import numpy as np
import pytest

from jaxstaple import configs
from jaxstaple.core import tracker
from jaxstaple.core.features.color_names_table import fallback_table
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io import synthetic

F32 = np.float32


def _state(unreliable_run=0, velocity=(1.37, -2.21)):
    """What search_center / motion_consistent read (a 120 x 160 frame, the other fields unused)."""
    base = {f: F32(0.0) for f in tracker.TrackerState._fields}
    return tracker.TrackerState(**{**base, "center_yx": np.array([58.6, 74.2], F32),
                                   "prev_center_yx": np.array([57.1, 76.9], F32),
                                   "unreliable_run": np.int32(unreliable_run),
                                   "anchor_center_yx": np.array([60.3, 71.8], F32),
                                   "anchor_velocity_yx": np.array(velocity, F32),
                                   "frame_hw": np.array([120.0, 160.0], F32)})


def test_no_preset_turns_the_switches_on():
    """Measured on half a they lose to ours (docs/results.md): every preset keeps both off, so
    staple and ours are the programs they were."""
    for name, preset in configs.PRESETS.items():
        cfg = preset()
        assert not cfg.motion_search and not cfg.redetect_motion_gate, name
    static_on = configs.ours(motion_search=True, redetect_motion_gate=True).static()
    assert static_on != configs.ours().static()   # a switch selects code: another compiled program


def test_search_center_follows_the_velocity():
    off = np.asarray(tracker.search_center(configs.ours(), _state()))
    np.testing.assert_array_equal(off, np.array([58.6, 74.2], F32))   # the centre itself
    cfg = configs.ours(motion_search=True, search_velocity_gain=0.5)
    on = np.asarray(tracker.search_center(cfg, _state()))
    np.testing.assert_allclose(on, [58.6 + 0.685, 74.2 - 1.105], atol=1e-5)   # float32 positions < 160 px
    far = np.asarray(tracker.search_center(configs.ours(motion_search=True), _state(velocity=(-90.0, 120.0))))
    np.testing.assert_array_equal(far, [0.0, 159.0])                       # clipped to the frame


@pytest.mark.parametrize("center, radius, inside", [((70.0, 60.0), 1.0, True), ((100.0, 70.0), 1.0, False),
                                                    ((100.0, 70.0), 1.5, True)])
def test_motion_gate_radius(center, radius, inside):
    """Prediction (65.78, 62.96) after 4 frames lost, growth 1.2: radius 1.2 r sqrt(20 x 30) = 29.4 r px; the
    centres lie 5.2 and 34.9 px from the prediction."""
    cfg = configs.ours(redetect_motion_gate=True, redetect_motion_radius=radius)
    got = tracker.motion_consistent(cfg, _state(3), np.array(center, F32), np.array([20.0, 30.0], F32))
    assert bool(got) == inside
    assert bool(tracker.motion_consistent(configs.ours(), _state(3), np.array([500.0, 0.0], F32),
                                          np.array([20.0, 30.0], F32)))   # off: always consistent


def _center_errors(config, seq):
    geometry = fixed_geometry(config)
    state = jax.jit(functools.partial(tracker.init, config, geometry))(seq.frames[0], seq.boxes_xywh[0])
    step = jax.jit(functools.partial(tracker.step, config, geometry))
    errors = []
    for frame, box in zip(seq.frames[1:], seq.boxes_xywh[1:]):
        state, out = step(state, frame)
        truth = np.array([box[1] + box[3] / 2 - 0.5, box[0] + box[2] / 2 - 0.5])
        errors.append(float(np.linalg.norm(np.asarray(out.center_yx) - truth)))
    return np.array(errors)


@pytest.mark.slow
def test_motion_search_keeps_a_fast_target():
    """A 16 x 16 target at ~11 px/frame (two thirds of its size; Staple's search reaches about half of it):
    the search at the last centre loses it within 10 frames (errors above 20 px), the search at the
    constant-velocity prediction keeps it to a few pixels on every frame (measured: 89 px at most
    against 3.1 px)."""
    seq = synthetic.make_sequence(40, (120, 160), (16, 16), seed=4, speed=11.0)
    base = configs.ours(fixed_area=64.0**2, redetection=False, adaptive_fusion=False)
    plain = _center_errors(base, seq)
    moving = _center_errors(dataclasses.replace(base, motion_search=True), seq)
    assert plain.max() > 20.0
    assert moving.max() < 6.0


@pytest.mark.e2e
def test_lowered_step_with_both_switches_is_float32_without_callbacks():
    """The step with both switches on lowers to float32 StableHLO with no host callback (the text is read,
    not compiled)."""
    cfg = configs.ours(fixed_area=64.0**2, template_cells=6, motion_search=True, redetect_motion_gate=True)
    geometry = fixed_geometry(cfg)
    seq = synthetic.make_sequence(2, (120, 160), (16, 16), seed=4)
    table = fallback_table().astype(F32)
    state = tracker.init(cfg, geometry, seq.frames[0], seq.boxes_xywh[0], color_table=table)
    text = jax.jit(functools.partial(tracker.step, cfg, geometry)).lower(state, seq.frames[1],
                                                                          color_table=table).as_text()
    assert "tensor<2xf32>" in text                        # the centres: the text is the step's
    assert "f64" not in text
    assert "callback" not in text.lower()
