"""The background-aware large-search translation filter (`StapleConfig.bacf`, method.md §11) in the tracker:
a target that starts at about 0.9 of its sizes per frame leaves Staple's search window (its response reaches
half a target size) and stays inside BACF's, with and without the colour map merged; BACF's response is on
the colour map's scale where the two are merged; the step with the switch on is
float32 without host callbacks; batched lanes step like single runs; the crops' read region holds every
pixel the step reads; the switch and its numbers are checked like every field.
"""
from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import assert_reads_inside_region

from jaxstaple import configs
from jaxstaple.core import tracker
from jaxstaple.core.config import parse_field
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.reference import tracker as rtracker

F32 = np.float32
SMALL = dict(geometry="fixed", fixed_area=48.0**2)      # a 16 x 16-cell BACF window (64 px), 12 x 12 for Staple
STAPLE = configs.staple(**SMALL)
BACF = configs.staple(bacf=True, **SMALL)
TARGET = 16.0                                           # px a side
SPEED = 13.0          # make_sequence's speed: steps of 14.4 px (0.9 target sizes) slowing to ~6 px by frame 8


def _compiled(config):
    """(geometry, init, step): the numbers (TrackerParams) are arguments, so another merge factor, say, runs
    the same compiled programs: init(frame, box, params=None), step(state, frame, params=None)."""
    geometry = fixed_geometry(config)
    init = jax.jit(functools.partial(tracker.init, config.static(), geometry))
    step = jax.jit(functools.partial(tracker.step, config.static(), geometry))
    default = config.params()
    return (geometry, lambda frame, box, params=None: init(frame, box, params=params or default),
            lambda state, frame, params=None: step(state, frame, params=params or default))


@pytest.fixture(scope="module")
def bacf_tracker():
    return _compiled(BACF)


@pytest.fixture(scope="module")
def fast_sequence():
    return make_sequence(16, (120, 240), (TARGET, TARGET), seed=0, speed=SPEED)


def _centres(boxes):
    boxes = np.asarray(boxes)
    return boxes[:, [1, 0]] + boxes[:, [3, 2]] / 2 - 0.5


def _track(compiled, seq, outputs=None, params=None):
    """Boxes f32[T, 4] (row 0 the given one); each frame's StepOutput appended to `outputs` if given."""
    _, init, step = compiled
    state = init(seq.frames[0], seq.boxes_xywh[0], params)
    boxes = [seq.boxes_xywh[0]]
    for frame in seq.frames[1:]:
        state, out = step(state, frame, params)
        boxes.append(np.asarray(out.box_xywh))
        if outputs is not None:
            outputs.append(jax.device_get(out))
    return np.asarray(boxes)


@pytest.fixture(scope="module")
def bacf_run(bacf_tracker, fast_sequence):
    """BACF's track of the fast sequence: (boxes, StepOutputs of frames 1..T-1)."""
    outputs = []
    return _track(bacf_tracker, fast_sequence, outputs), outputs


@pytest.mark.e2e       # the BACF step's compiles take ~85 s on 2 cores: the e2e tier (pyproject)
def test_fast_target_staple_loses_it_bacf_keeps_it(bacf_tracker, bacf_run, fast_sequence):
    """The premise first: the target's first three steps are >= 0.75 of its size. Staple's merged response
    covers +- half a target size (its search window, under its Hann window), so it falls behind on frame 2
    and never catches up (measured: 24 px off on frame 2, up to ~100 px); BACF's window is five target sizes
    and it stays within a few px on every frame (measured <= 2.6 px; the bound 4 px is a quarter of the
    target). The filter itself keeps it, not the colour map read over its large window: with merge_factor 0
    (the same compiled step) within 6 px (measured 4.1 px; 6 is under half the target, a track kept).
    Faster paths (steps of 1.5 target sizes) are kept only with the colour map: BACF's Hann window weighs a
    target 30% of the window off centre at ~0.35, so the filter alone answers the background there."""
    seq = fast_sequence
    truth = _centres(seq.boxes_xywh)
    steps = np.linalg.norm(np.diff(truth, axis=0), axis=1)
    assert np.all(steps[:3] >= 0.75 * TARGET), steps
    staple_error = np.linalg.norm(_centres(_track(_compiled(STAPLE), seq)) - truth, axis=1)
    bacf_error = np.linalg.norm(_centres(bacf_run[0]) - truth, axis=1)
    no_colour = BACF.params()._replace(merge_factor=np.float32(0.0))
    filter_error = np.linalg.norm(_centres(_track(bacf_tracker, seq, params=no_colour)) - truth, axis=1)
    assert staple_error[2] > TARGET and np.mean(staple_error[1:] > 20.0) > 0.5, staple_error.round()
    assert bacf_error.max() < TARGET / 4, bacf_error.round(1)
    assert filter_error.max() < 6.0, filter_error.round(1)


@pytest.mark.e2e       # the BACF step's compiles take ~85 s on 2 cores: the e2e tier (pyproject)
def test_response_is_on_the_colour_maps_scale(bacf_run):
    """The BACF response that fusion merges with the colour map (0..1) peaks near 1 on a tracked frame, as
    Staple's DCF does (~0.85 on Dog1): the filter is scaled to answer its own model with 1 (`bacf.unit_peak`).
    Unscaled, two ADMM steps answer ~0.03 (Dog1) and the colour map alone decides the merged response. A
    tracked frame answers a fraction of the model's 1 (the target's appearance and the background moved);
    0.3 would still let the colour map (weight 0.3) dominate, so that is the lower bound; above ~1.5 the
    colour map would vanish instead."""
    _, outputs = bacf_run
    fmax = np.array([float(o.fmax) for o in outputs])
    assert np.all(np.isfinite(fmax)) and 0.3 < np.median(fmax) < 1.5, fmax.round(3)


@pytest.mark.e2e       # the BACF step's compiles take ~85 s on 2 cores: the e2e tier (pyproject)
def test_lowered_step_is_float32_without_host_callbacks(bacf_tracker, fast_sequence):
    """The step with bacf on, alone and vmapped over lanes, lowers to a program with no float64 value and no
    host callback (GPU-portable), and it holds the ADMM loop (a while of bacf_admm_iters steps) and FFTs."""
    geometry, init, _ = bacf_tracker
    seq = fast_sequence
    state = init(seq.frames[0], seq.boxes_xywh[0])
    step = functools.partial(tracker.step, BACF.static(), geometry, params=BACF.params())
    single = jax.jit(step).lower(state, seq.frames[1]).as_text()
    lanes = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    batched = jax.jit(jax.vmap(step)).lower(lanes, np.stack([seq.frames[1]] * 2)).as_text()
    for text in (single, batched):
        assert "f64" not in text and "complex<f64>" not in text
        assert "callback" not in text.lower()
        assert "stablehlo.while" in text and "stablehlo.fft" in text


@pytest.mark.e2e       # the BACF step's compiles take ~85 s on 2 cores: the e2e tier (pyproject)
def test_vmapped_lanes_equal_single_runs(bacf_tracker):
    """Two sequences of other boxes and content stacked on a lane axis step like each alone: batching may only
    reorder XLA's reductions, so every field agrees to float32 rounding of its scale (1e-5, as
    tests/reference/test_parity_core.py's vmap test) and every discrete choice is the same."""
    geometry, init, step = bacf_tracker
    seqs = [make_sequence(4, (120, 160), (18, 16), seed=1, speed=8.0),
            make_sequence(4, (120, 160), (14, 20), seed=2, speed=12.0)]
    batched = jax.jit(jax.vmap(lambda s, f, p: tracker.step(BACF.static(), geometry, s, f, params=p),
                               in_axes=(0, 0, None)))
    singles = []
    for s in seqs:
        state, outs = init(s.frames[0], s.boxes_xywh[0]), []
        for frame in s.frames[1:]:
            state, out = step(state, frame)
            outs.append(jax.device_get((state, out)))
        singles.append(outs)
    state = jax.tree.map(lambda *xs: jnp.stack(xs), *[init(s.frames[0], s.boxes_xywh[0]) for s in seqs])
    for t in range(1, 4):
        state, out = batched(state, jnp.stack([s.frames[t] for s in seqs]), BACF.params())
        for b, outs in enumerate(singles):
            got = jax.tree.leaves(jax.tree.map(lambda x: np.asarray(x)[b], (state, out)))
            for g, w in zip(got, jax.tree.leaves(outs[t - 1])):
                w = np.asarray(w)
                scale = max(float(np.max(np.abs(w))), 1.0) if w.size and w.dtype.kind in "fc" else 1.0
                np.testing.assert_allclose(g, w, atol=1e-5 * scale, rtol=0, equal_nan=True,
                                           err_msg=f"frame {t} lane {b}")


@pytest.mark.e2e       # the BACF step's compiles take ~85 s on 2 cores: the e2e tier (pyproject)
def test_read_region_holds_the_bacf_window(bacf_tracker, fast_sequence):
    """Batch crops cut each lane's frame to `crops.read_region`: with bacf that region must hold the large
    window (five target sizes a side) and the finish around a peak two target sizes away. The frame poisoned
    outside the region gives bit-identical states and outputs on every frame of the fast sequence, and the
    region is a real part of the frame (not all of it)."""
    geometry, init, step = bacf_tracker
    areas = assert_reads_inside_region(BACF, geometry, init, step, fast_sequence.frames, fast_sequence.boxes_xywh[0])
    assert min(areas) < 0.8, areas


RELIABLE = configs.staple(bacf=True, bacf_reliability=True, **SMALL)


def _support(config, patch, fg_hist, bg_hist, target_hw):
    """(JAX support, twin support) of `_bacf_reliable_support` on one window."""
    geometry = fixed_geometry(config)
    got = jax.jit(functools.partial(tracker._bacf_reliable_support, config, geometry))(
        patch, jnp.bool_(False), fg_hist, bg_hist, jnp.asarray(target_hw, jnp.float32))
    want = rtracker._bacf_reliable_support(config, geometry, patch.astype(np.float64), False,
                                           fg_hist.astype(np.float64), bg_hist.astype(np.float64),
                                           np.asarray(target_hw, np.float64))
    return np.asarray(got), want


def test_reliable_support_keeps_the_cells_that_look_like_the_target():
    """A 16 px target in the 16-cell window is a 3 x 3-cell box (cells 6..8; 5 target sizes = 64 patch px,
    4 px cells). Red is object, grey surrounding (one-hot histograms: likelihood 1 on red, 0 on grey). With
    the box's left two cell columns red, the support is those 6 cells; with no red cell at all (fewer than
    min_fill of the box) it falls back to the whole box; the twin gives the same 0 / 1 masks exactly."""
    n = RELIABLE.n_bins
    red, grey = np.array([250.0, 10.0, 10.0], F32), np.array([128.0, 128.0, 128.0], F32)
    index = lambda c: int(c[0] * n // 256) + n * int(c[1] * n // 256) + n * n * int(c[2] * n // 256)
    fg_hist, bg_hist = np.zeros(n ** 3, F32), np.zeros(n ** 3, F32)
    fg_hist[index(red)], bg_hist[index(grey)] = 1.0, 1.0
    patch = np.broadcast_to(grey, (64, 64, 3)).copy()
    patch[24:36, 24:32] = red                                  # cells 6..8 down, 6..7 across
    got, want = _support(RELIABLE, patch, fg_hist, bg_hist, (TARGET, TARGET))
    expected = np.zeros((16, 16), F32)
    expected[6:9, 6:8] = 1.0
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(want, expected)
    blank = np.broadcast_to(grey, (64, 64, 3)).copy()
    got, want = _support(RELIABLE, blank, fg_hist, bg_hist, (TARGET, TARGET))
    expected[6:9, 6:9] = 1.0
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(want, expected)


def test_off_in_every_preset_and_checked_like_every_field():
    """Off in every preset (their geometry has no BACF window); its sizes and numbers refused outside their
    ranges with the field's name, as `check_field` does for every field; `--set` text parses."""
    for name, make in configs.PRESETS.items():
        cfg = make()
        assert cfg.bacf is False, name
        assert fixed_geometry(cfg).bacf_cells == 0, name
    geometry = fixed_geometry(configs.staple(bacf=True))
    assert (geometry.bacf_cells, geometry.bacf_patch_hw) == (50, (200, 200))     # BACF's 200 px sample
    assert geometry.bacf_delta_hw == (161, 161)         # +- 80 px: the 40 px target box stays inside
    for field, value in [("bacf_admm_iters", 0), ("bacf_beta", 0.5), ("bacf_lambda", 0.0), ("bacf_mu0", -1.0),
                         ("bacf_learning_rate", 1.5), ("bacf_search_factor", 1.0), ("bacf", 1),
                         ("bacf_reliability", 1), ("bacf_reliability_threshold", 1.5),
                         ("bacf_reliability_min_fill", -0.1)]:
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(BACF, **{field: value})
    for name, make in configs.PRESETS.items():
        assert make().bacf_reliability is False, name
    with pytest.raises(ValueError, match="bacf_reliability=True needs bacf=True"):
        configs.staple(bacf_reliability=True)      # without the BACF filter it would do nothing
    assert parse_field("bacf", "true") is True and parse_field("bacf_admm_iters", "3") == 3
    assert "bacf_lambda" in BACF.params()._fields and BACF.static().bacf is True
