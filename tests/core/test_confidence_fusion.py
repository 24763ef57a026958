"""Confidence (APCE, Fmax, R; method.md §2) and adaptive fusion (method.md §3) against their NumPy twins."""
import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxstaple.core import confidence, fusion
from jaxstaple.reference import confidence as rconfidence
from jaxstaple.reference import fusion as rfusion

# float32 reductions over a few hundred values against float64: relative error a few 1e-7
# (pairwise summation); 1e-5 leaves an order of magnitude of margin.
RTOL = 1e-5
HW = (17, 23)  # small, odd, non-square response grid


@pytest.fixture(scope="module")
def jitted():
    """One jit per function for the whole module (compiles once)."""
    return {
        "fmax": jax.jit(confidence.fmax),
        "apce": jax.jit(confidence.apce),
        "reliability": jax.jit(confidence.reliability),
        "update_all": jax.jit(lambda *a: confidence.update_history(*a, reliable_only=False)),
        "update_rel": jax.jit(lambda *a: confidence.update_history(*a, reliable_only=True)),
        "reset": jax.jit(confidence.reset_history),
        "raw_pwp_weight": jax.jit(fusion.raw_pwp_weight),
        "update_pwp_weight": jax.jit(fusion.update_pwp_weight),
        "fuse": jax.jit(fusion.fuse),
        "apce_batch": jax.jit(jax.vmap(confidence.apce)),
        "fmax_batch": jax.jit(jax.vmap(confidence.fmax)),
        "fuse_batch": jax.jit(jax.vmap(fusion.fuse)),
        "reliability_batch": jax.jit(jax.vmap(confidence.reliability)),
    }


def _maps(seed, batch=4):
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(batch, *HW))
    yy, xx = np.mgrid[: HW[0], : HW[1]]
    peaks = np.stack([np.exp(-((yy - rng.uniform(0, HW[0])) ** 2 + (xx - rng.uniform(0, HW[1])) ** 2) / 8.0)
                      for _ in range(batch)])
    return (peaks + 0.1 * noise).astype(np.float32)


@pytest.mark.parametrize("module, twin", [(confidence, rconfidence), (fusion, rfusion)])
def test_twin_names_and_signatures(module, twin):
    assert module.__all__ == twin.__all__
    for name in module.__all__:
        assert inspect.signature(getattr(module, name)) == inspect.signature(getattr(twin, name)), name


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fmax_apce_match_twin(jitted, seed):
    for response in _maps(seed):
        np.testing.assert_allclose(jitted["fmax"](response), rconfidence.fmax(response), rtol=RTOL)
        np.testing.assert_allclose(jitted["apce"](response), rconfidence.apce(response), rtol=RTOL)
        # jit equals eager: same float32 ops, only XLA fusion may reorder the mean's sum.
        np.testing.assert_allclose(jitted["apce"](response), confidence.apce(response), rtol=1e-6)


def test_apce_sharp_peak_large_flat_and_noise_small(jitted):
    n = HW[0] * HW[1]
    spike = np.zeros(HW, np.float32)
    spike[5, 7] = 1.0
    # One peak on a flat floor: numerator 1, denominator 1/n, so APCE = n exactly (up to float32).
    np.testing.assert_allclose(jitted["apce"](spike), n, rtol=RTOL)
    # Flat map: 0 (safe denominator), not NaN.
    assert float(jitted["apce"](np.full(HW, 0.3, np.float32))) == 0.0
    assert float(jitted["apce"](np.zeros(HW, np.float32))) == 0.0
    # Uniform noise on [0, 1]: (max-min)^2 ~ 1 over mean((F-min)^2) ~ 1/3, so about 3.
    noise = np.random.default_rng(0).uniform(size=HW).astype(np.float32)
    assert 1.0 <= float(jitted["apce"](noise)) < 5.0
    # A smooth single peak sits in between and far above noise.
    yy, xx = np.mgrid[: HW[0], : HW[1]]
    bump = np.exp(-((yy - 8) ** 2 + (xx - 11) ** 2) / 4.0).astype(np.float32)
    assert float(jitted["apce"](bump)) > 10 * float(jitted["apce"](noise))
    # Invariant to offset and positive scale.
    np.testing.assert_allclose(jitted["apce"](3.0 * bump - 1.0), jitted["apce"](bump), rtol=1e-4)


def test_apce_fmax_vmap_equals_loop(jitted):
    maps = _maps(7, batch=5)
    np.testing.assert_allclose(jitted["apce_batch"](maps), [jitted["apce"](m) for m in maps], rtol=1e-6)
    np.testing.assert_array_equal(jitted["fmax_batch"](maps), [jitted["fmax"](m) for m in maps])


# (apce_t, fmax_t, apce_sum, fmax_sum, count, lambda_apce, lambda_f) -> R
RELIABILITY_CASES = [
    ((5.0, 0.5, 0.0, 0.0, 0, 0.5, 0.5), True),  # empty history: reliable
    ((0.0, 0.0, 0.0, 0.0, 0, 0.5, 0.5), True),  # empty history, even a flat map
    ((6.0, 0.6, 40.0, 4.0, 4, 0.5, 0.5), True),  # both above lambda * mean (5, 0.5)
    ((4.0, 0.6, 40.0, 4.0, 4, 0.5, 0.5), False),  # APCE 4 < 0.5 * 10
    ((6.0, 0.4, 40.0, 4.0, 4, 0.5, 0.5), False),  # Fmax 0.4 < 0.5 * 1
    ((4.0, 0.4, 40.0, 4.0, 4, 0.5, 0.5), False),  # both below
    ((5.0, 0.6, 40.0, 4.0, 4, 0.5, 0.5), False),  # APCE exactly at the threshold: strict >
    ((6.0, 0.5, 40.0, 4.0, 4, 0.5, 0.5), False),  # Fmax exactly at the threshold: strict >
]


@pytest.mark.parametrize("args, expected", RELIABILITY_CASES)
def test_reliability_truth_table(jitted, args, expected):
    apce_t, fmax_t, apce_sum, fmax_sum, count, lam_a, lam_f = args
    jargs = (jnp.float32(apce_t), jnp.float32(fmax_t), jnp.float32(apce_sum), jnp.float32(fmax_sum),
             jnp.int32(count), jnp.float32(lam_a), jnp.float32(lam_f))
    got = jitted["reliability"](*jargs)
    assert got.dtype == jnp.bool_ and got.shape == ()
    assert bool(got) is expected
    assert bool(confidence.reliability(*jargs)) is expected
    assert rconfidence.reliability(*args) is expected


def test_reliability_vmap_equals_loop(jitted):
    cols = [np.array(c, dtype) for c, dtype in zip(zip(*[a for a, _ in RELIABILITY_CASES]),
                                                    [np.float32] * 4 + [np.int32] + [np.float32] * 2)]
    batched = jitted["reliability_batch"](*cols)
    np.testing.assert_array_equal(batched, [e for _, e in RELIABILITY_CASES])


def test_update_history_both_flavours(jitted):
    frames = [(10.0, 0.8, True), (2.0, 0.2, False), (8.0, 0.6, True)]
    state_j = {"all": (jnp.float32(0), jnp.float32(0), jnp.int32(0))}
    state_j["rel"] = state_j["all"]
    state_n = {"all": (0.0, 0.0, 0), "rel": (0.0, 0.0, 0)}
    for a, f, r in frames:
        state_j["all"] = jitted["update_all"](*state_j["all"], a, f, r)
        state_j["rel"] = jitted["update_rel"](*state_j["rel"], a, f, r)
        state_n["all"] = rconfidence.update_history(*state_n["all"], a, f, r, reliable_only=False)
        state_n["rel"] = rconfidence.update_history(*state_n["rel"], a, f, r, reliable_only=True)
    for key, expected in [("all", (20.0, 1.6, 3)), ("rel", (18.0, 1.4, 2))]:
        np.testing.assert_allclose([float(v) for v in state_j[key]], expected, rtol=1e-6)
        np.testing.assert_allclose(state_n[key], expected, rtol=1e-12)
        assert state_j[key][2].dtype == jnp.int32


@pytest.mark.parametrize("run, reset_after, emptied", [(0, 0, False), (5, 0, False), (4, 5, False), (5, 5, True),
                                                       (9, 5, True), (1, 1, True), (0, 1, False)])
def test_reset_history_after_a_run_of_unreliable_frames(jitted, run, reset_after, emptied):
    """history_reset_after = K empties the reference once K unreliable frames are in a row, never with 0; an
    emptied history makes the next frame reliable (count 0), whatever its APCE."""
    got = jitted["reset"](jnp.float32(120.0), jnp.float32(3.0), jnp.int32(7), jnp.int32(run), jnp.int32(reset_after))
    twin = rconfidence.reset_history(120.0, 3.0, 7, run, reset_after)
    expected = (0.0, 0.0, 0) if emptied else (120.0, 3.0, 7)
    assert [float(v) for v in got] == list(expected) and twin == expected
    assert got[2].dtype == jnp.int32
    if emptied:
        assert bool(jitted["reliability"](jnp.float32(0.1), jnp.float32(0.01), *got, jnp.float32(0.4), jnp.float32(0.5)))


def test_raw_pwp_weight_in_unit_interval_and_matches_twin(jitted):
    rng = np.random.default_rng(3)
    # Fmax may be negative for a failed CF; APCE is >= 0 by construction.
    fm = rng.uniform(-0.5, 1.5, size=(200, 2)).astype(np.float32)
    ap = rng.uniform(0.0, 80.0, size=(200, 2)).astype(np.float32)
    for (fp, fc), (a_p, a_c) in zip(fm, ap):
        w = float(jitted["raw_pwp_weight"](fp, a_p, fc, a_c))
        assert 0.0 <= w <= 1.0
        np.testing.assert_allclose(w, rfusion.raw_pwp_weight(fp, a_p, fc, a_c), rtol=RTOL, atol=1e-7)
    assert float(jitted["raw_pwp_weight"](0.0, 0.0, 0.0, 0.0)) == 0.5  # no evidence: split
    assert rfusion.raw_pwp_weight(0.0, 0.0, 0.0, 0.0) == 0.5
    assert float(jitted["raw_pwp_weight"](1.0, 10.0, 1.0, 30.0)) == pytest.approx(0.25, rel=1e-6)


def test_pwp_weight_recursion(jitted):
    delta, w0, raw = 0.045, 0.3, 0.9
    w_j, w_n = jnp.float32(w0), w0
    for _ in range(50):
        w_j = jitted["update_pwp_weight"](w_j, jnp.float32(raw))
        w_n = rfusion.update_pwp_weight(w_n, raw)
        assert 0.0 <= float(w_j) <= 1.0
    closed_form = raw + (w0 - raw) * (1 - delta) ** 50  # geometric approach to the raw weight
    np.testing.assert_allclose(w_n, closed_form, rtol=1e-12)
    np.testing.assert_allclose(float(w_j), closed_form, rtol=1e-5)  # 50 float32 steps
    # The rate is a keyword: delta = 1 jumps to the raw weight.
    assert float(fusion.update_pwp_weight(0.3, 0.8, delta=1.0)) == pytest.approx(0.8)


def test_fuse_matches_twin_endpoints_and_vmap(jitted):
    cf, pwp = _maps(11, batch=2)
    for w in (0.0, 0.3, 1.0):
        np.testing.assert_allclose(jitted["fuse"](cf, pwp, w), rfusion.fuse(cf, pwp, w), rtol=RTOL, atol=1e-6)
    np.testing.assert_array_equal(jitted["fuse"](cf, pwp, 0.0), cf)
    np.testing.assert_array_equal(jitted["fuse"](cf, pwp, 1.0), pwp)
    cfs, pwps = _maps(12, batch=3), _maps(13, batch=3)
    ws = np.array([0.1, 0.5, 0.7], np.float32)
    np.testing.assert_allclose(jitted["fuse_batch"](cfs, pwps, ws),
                               [jitted["fuse"](c, p, w) for c, p, w in zip(cfs, pwps, ws)], rtol=1e-6)
