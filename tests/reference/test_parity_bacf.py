"""BACF (core/bacf.py, float32) against its NumPy twin (reference/bacf.py, float64), then the tracker with
`bacf` on, end to end, against the twin tracker.

The twin solves the g-step's C x C normal equations with `np.linalg.solve` per frequency where the JAX side
uses Sherman-Morrison, so a parity failure is a wrong formula on one side, not a shared one. Inputs are
float32 (what the JAX side sees); the twin gets the same values in float64.
"""
from __future__ import annotations

import functools

import jax
import numpy as np
import pytest

from jaxstaple import configs
from jaxstaple.core import bacf, tracker
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io import synthetic
from jaxstaple.reference import bacf as rbacf
from jaxstaple.reference import dcf as rdcf
from jaxstaple.reference import tracker as rtracker

F32 = np.float32
T, C = 16, 6          # a small window, a few channels: the maths is per frequency and channel-summed
NUMBERS = dict(lambda_=F32(0.01), mu0=F32(1.0), beta=F32(10.0), mu_max=F32(1e4))   # BACF's own

# Support sizes in cells: inside, touching the border on one axis / both, an odd box in the even window
# (start floor((T - D) / 2)), a fraction rounded half up, and sizes outside [1, T] (clipped).
SUPPORTS = [(4.0, 6.0), (16.0, 5.0), (16.0, 16.0), (15.0, 3.0), (7.5, 2.49), (40.0, 0.2)]

_solve = jax.jit(bacf.solve, static_argnames="num_iters")
_train = jax.jit(bacf.train, static_argnames="num_iters")
_detect = jax.jit(bacf.detect)
_unit_peak = jax.jit(bacf.unit_peak)


def _features(rng, scale=1.0):
    return (scale * rng.normal(size=(T, T, C))).astype(F32)


def _labels_f(sigma=0.8):
    return rdcf.gaussian_labels_f((T, T), sigma).astype(np.complex64)


def _relative_error(got, want) -> float:
    """max |got - want| / max |want|: the filters' entries span orders of magnitude (a relative error per
    entry would be dominated by near-zero ones), so errors are measured against the array's scale."""
    want = np.asarray(want)
    return float(np.max(np.abs(np.asarray(got) - want)) / np.max(np.abs(want)))


@pytest.mark.parametrize("support_hw", SUPPORTS)
def test_support_mask(support_hw):
    """Exactly the same box (a mask of 0 / 1: no tolerance), inside the window and centred."""
    got = np.asarray(bacf.support_mask(T, np.asarray(support_hw, F32)))
    want = rbacf.support_mask(T, support_hw)
    np.testing.assert_array_equal(got, want)
    rows, cols = np.nonzero(want)
    d = [min(max(int(np.floor(s + 0.5)), 1), T) for s in support_hw]
    assert (rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) == tuple(d)
    assert rows.min() == (T - d[0]) // 2 and cols.min() == (T - d[1]) // 2


# float32 against float64: an ADMM step is 2 x C FFTs of 16 x 16 and a per-frequency division; measured
# 1.3e-7 .. 5.2e-7 of the filter's scale over these cases; 1e-5 leaves 20x for other seeds and XLA's fusion
# order, and is far below what a wrong term of the update gives (a sign or a missing mu: O(1))
_FILTER_RTOL = 1e-5


@pytest.mark.parametrize("num_iters", [1, 2])
@pytest.mark.parametrize("support_hw", SUPPORTS)
def test_solve_matches_twin(num_iters, support_hw):
    rng = np.random.default_rng(num_iters * 100 + int(10 * support_hw[0] + support_hw[1]))
    feats = _features(rng)
    model_xf = np.asarray(bacf.features_f(feats))
    support = rbacf.support_mask(T, support_hw).astype(F32)
    got = _solve(model_xf, _labels_f(), support, num_iters=num_iters, **NUMBERS)
    want = rbacf.solve(model_xf.astype(np.complex128), _labels_f(), support, num_iters=num_iters,
                       **{k: float(v) for k, v in NUMBERS.items()})
    assert got.dtype == np.complex64 and got.shape == (C, T, T // 2 + 1)
    assert _relative_error(got, want) < _FILTER_RTOL


def test_two_iterations_differ_from_one():
    """The loop runs its count (not a silent single step): 2 iterations change the filter by O(1)."""
    rng = np.random.default_rng(7)
    model_xf = np.asarray(bacf.features_f(_features(rng)))
    support = rbacf.support_mask(T, (4.0, 5.0)).astype(F32)
    one, two = (_solve(model_xf, _labels_f(), support, num_iters=n, **NUMBERS) for n in (1, 2))
    assert _relative_error(one, two) > 0.05


def test_full_support_converges_to_the_ridge_filter():
    """With the support the whole window BACF's objective is the ridge regression of a (one-channel)
    correlation filter, whose minimiser is closed-form: conj(Y) X / (|X|^2 + lambda). ADMM at a constant,
    small penalty (mu 1e-3, beta 1) converges to it: the twin to 1e-8 (measured 7e-11 after 300 steps), the
    float32 JAX side to float32 rounding of 300 steps (measured 2e-6; 1e-4 as the bound)."""
    rng = np.random.default_rng(3)
    feats = rng.normal(size=(T, T, 1)).astype(F32)
    x = rbacf.features_f(feats)
    labels = _labels_f()
    ridge = x * np.conj(labels)[None] / (np.abs(x) ** 2 + 0.01)
    numbers = dict(lambda_=0.01, mu0=1e-3, beta=1.0, mu_max=1e4)
    twin = rbacf.solve(x, labels, np.ones((T, T)), num_iters=300, **numbers)
    assert _relative_error(twin, ridge) < 1e-8
    got = _solve(np.asarray(x, np.complex64), labels, np.ones((T, T), F32), num_iters=300,
                 **{k: F32(v) for k, v in numbers.items()})
    assert _relative_error(got, ridge) < 1e-4


@pytest.mark.parametrize("num_iters", [1, 2])
def test_train_matches_twin(num_iters):
    """The model update (at BACF's rate) then the solve, with a support at the window's border."""
    rng = np.random.default_rng(11 + num_iters)
    model_xf = np.asarray(bacf.features_f(_features(rng)))
    feats = _features(rng)
    support = rbacf.support_mask(T, (16.0, 9.0)).astype(F32)
    got_model, got_filter = _train(model_xf, feats, _labels_f(), support, F32(0.013), num_iters=num_iters,
                                   **NUMBERS)
    want_model, want_filter = rbacf.train(model_xf, feats, _labels_f(), support, 0.013, num_iters=num_iters,
                                          **{k: float(v) for k, v in NUMBERS.items()})
    # the model: one float32 FFT of 16 x 16 values ~1 and a blend: ~1e-7 of its scale; 1e-6 as the bound
    assert _relative_error(got_model, want_model) < 1e-6
    assert _relative_error(got_filter, want_filter) < _FILTER_RTOL


def test_detect_matches_twin():
    """The response of a trained filter on a shifted sample; float32 FFTs: measured ~2e-7 of the response's
    scale, 1e-5 as the bound; the peak is the sample's shift (the filter finds it)."""
    rng = np.random.default_rng(5)
    feats = _features(rng)
    filter_f = rbacf.solve(rbacf.features_f(feats), _labels_f(), rbacf.support_mask(T, (6.0, 6.0)), num_iters=2,
                           **{k: float(v) for k, v in NUMBERS.items()})
    shifted = np.roll(feats, (3, -2), axis=(0, 1))
    got = _detect(filter_f.astype(np.complex64), shifted)
    want = rbacf.detect(filter_f, shifted)
    assert _relative_error(got, want) < 1e-5
    assert np.unravel_index(np.argmax(want), want.shape) == (3, T - 2)


def test_unit_peak_matches_twin_and_answers_its_model_with_one():
    """BACF's two ADMM steps leave a filter whose response to its own model peaks far below 1 (the fault this
    fixes: the colour map then decides the merged response); after `unit_peak` that response peaks at 1
    (float32 FFTs of a 16 x 16 window: measured ~1e-7, bound 1e-5), the shape is kept (the response is the
    same map divided by one positive number), and the twin agrees to the same bound."""
    rng = np.random.default_rng(7)
    model_xf = rbacf.features_f(_features(rng))
    filter_f = rbacf.solve(model_xf, _labels_f(), rbacf.support_mask(T, (6.0, 6.0)), num_iters=2,
                           **{k: float(v) for k, v in NUMBERS.items()})
    model_spatial = np.fft.irfft2(model_xf, s=(T, T), axes=(-2, -1))
    raw = rbacf.detect(filter_f, np.moveaxis(model_spatial, 0, -1))
    assert raw.max() < 0.5                                  # the premise: BACF alone answers far below 1
    want = rbacf.unit_peak(filter_f, model_xf)
    got = _unit_peak(filter_f.astype(np.complex64), model_xf.astype(np.complex64))
    assert _relative_error(got, want) < 1e-5
    scaled = _detect(got, np.moveaxis(model_spatial, 0, -1).astype(F32))
    assert abs(float(np.max(scaled)) - 1.0) < 1e-5
    np.testing.assert_allclose(np.asarray(scaled) * raw.max(), raw, atol=1e-5 * raw.max())
    # an all-zero model (a blank first frame): the filter is zero and stays finite, not 0 / 0
    zero = _unit_peak(np.zeros_like(filter_f, np.complex64), np.zeros_like(model_xf, np.complex64))
    assert np.all(np.asarray(zero) == 0)


# ----------------------------------------------------------------------------- the tracker, end to end

E2E_CONFIG = configs.staple(bacf=True, geometry="fixed", fixed_area=48.0**2, num_scales=5)
E2E_RELIABLE = configs.staple(bacf=True, bacf_reliability=True, geometry="fixed", fixed_area=48.0**2, num_scales=5)
E2E_FRAMES = 10


@pytest.fixture(scope="module", params=[pytest.param(E2E_CONFIG, id="box"),
                                        pytest.param(E2E_RELIABLE, id="reliable", marks=pytest.mark.e2e)])
def end_to_end(request):
    """A synthetic target moving ~6 px per frame (about a third of its size), through the jitted init / step
    and through the twin; the filter's support the target box, or its reliable cells (`bacf_reliability`:
    its own programs, ~12 s of compiles, so the e2e tier). Returns (config, seq, geometry, JAX (states,
    outputs), twin (states, outputs))."""
    config = request.param
    geometry = fixed_geometry(config)
    seq = synthetic.make_sequence(E2E_FRAMES, (120, 160), (18, 16), seed=2, speed=6.0, zoom_per_frame=1.004)
    init = jax.jit(functools.partial(tracker.init, config, geometry))
    step = jax.jit(functools.partial(tracker.step, config, geometry))
    state = init(seq.frames[0], seq.boxes_xywh[0])
    jax_states, jax_outs = [jax.device_get(state)], []
    twin = rtracker.init(config, geometry, seq.frames[0], seq.boxes_xywh[0])
    twin_states, twin_outs = [twin], []
    for frame in seq.frames[1:]:
        state, out = step(state, frame)
        jax_states.append(jax.device_get(state))
        jax_outs.append(jax.device_get(out))
        twin, twin_out = rtracker.step(config, geometry, twin, frame)
        twin_states.append(twin)
        twin_outs.append(twin_out)
    return config, seq, geometry, (jax_states, jax_outs), (twin_states, twin_outs)


def test_end_to_end_outputs(end_to_end):
    """Every frame's box within 0.5 px (the users' tolerance, as tests/reference/test_parity_core.py; measured
    1.1e-5 px), the same R and scale choice, APCE / Fmax / peak to float32 rounding of responses ~1 (1e-4
    relative, as there; measured 3e-6), and the track is a real one (both sides on the target, not two
    trackers agreeing on a lost one)."""
    _, seq, _, (_, jax_outs), (_, twin_outs) = end_to_end
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        np.testing.assert_allclose(got.box_xywh, want.box_xywh, atol=0.5, err_msg=f"frame {t}")
        assert bool(got.reliable) == bool(want.reliable) and int(got.scale_index) == int(want.scale_index), t
        for field in ("apce", "fmax", "response_peak"):
            np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=1e-4, err_msg=f"{t} {field}")
    centres = seq.boxes_xywh[1:, [1, 0]] + seq.boxes_xywh[1:, [3, 2]] / 2 - 0.5
    assert np.abs(np.stack([o.center_yx for o in jax_outs]) - centres).max() < 4.0


def test_end_to_end_states(end_to_end):
    """The BACF state (label, feature model) and the filter of every frame, field by field, against the
    array's scale. The label: a float32 Gaussian and its FFT (measured 1.1e-7; bound 1e-6). The feature
    model: FHOG of a float32 patch, whose bilinear weights differ from float64's in the last bit, then FFTs
    and blends (measured 9.5e-7 over the 10 frames; bound 2e-5, FHOG's orientation bins can move a feature
    by ~2e-5 where a gradient sits on a bin edge, see test_parity_core). The filter is solved from that
    model (measured 3.1e-6; bound 5e-5: the model's bound, amplified by the solve's divisions). With
    `bacf_reliability` the support (cf_den_f) is a 0 / 1 mask, equal exactly, and a real choice: on some frame
    fewer cells than the whole box, never none."""
    config, _, geometry, (jax_states, _), (twin_states, _) = end_to_end
    tb = geometry.bacf_cells
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        assert got.cf_num_f.shape == want.cf_num_f.shape == (28, tb, tb // 2 + 1)
        assert _relative_error(got.cf_labels_f, want.cf_labels_f) < 1e-6, t
        assert _relative_error(got.cf_num_f, want.cf_num_f) < 2e-5, t
        np.testing.assert_allclose(got.center_yx, want.center_yx, atol=0.5)
        sizes = rtracker.target_sizes(config, geometry, want.base_target_hw, want.scale_factor, want.frame_hw)
        got_filter = jax.jit(functools.partial(tracker._bacf_filter, config, geometry))(
            got, tracker.target_sizes(config, geometry, got.base_target_hw, got.scale_factor, got.frame_hw))
        assert _relative_error(got_filter, rtracker._bacf_filter(config, geometry, want, sizes)) < 5e-5, t
        if config.bacf_reliability:
            np.testing.assert_array_equal(got.cf_den_f, want.cf_den_f, err_msg=f"frame {t}")
    if config.bacf_reliability:
        box = rtracker._bacf_box(config, geometry, twin_states[0].base_target_hw)
        sums = [float(np.sum(s.cf_den_f)) for s in twin_states]
        assert min(sums) > 0 and min(sums) < box.sum(), (sums, box.sum())
