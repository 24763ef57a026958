"""MFO re-detection optimiser (method.md §4.1): schedules, twin parity, search quality, jit/vmap/compile."""
import inspect

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxstaple.core import mfo, schedules
from jaxstaple.reference import mfo as rmfo

LOWER = np.zeros(2, np.float32)
UPPER = np.full(2, 100.0, np.float32)
SIGMA = 10.0  # main bump width (px)
STANDARD = mfo.MFOStatic()
PHEROMONE = mfo.MFOStatic(pheromone=True)


# The same fitness twice: a Gaussian bump of height 1 at `centre` plus a smaller, narrower decoy.
def bump_jnp(position, centre, decoy):
    main = jnp.exp(-jnp.sum((position - centre) ** 2) / (2 * SIGMA ** 2))
    return main + 0.6 * jnp.exp(-jnp.sum((position - decoy) ** 2) / (2 * 5.0 ** 2))


def bump_np(position, centre, decoy):
    position = np.asarray(position, np.float64)
    main = np.exp(-np.sum((position - centre) ** 2) / (2 * SIGMA ** 2))
    return float(main + 0.6 * np.exp(-np.sum((position - decoy) ** 2) / (2 * 5.0 ** 2)))


def _problem(seed, params=STANDARD, gaussian=False):
    """Target, far decoy, initial moths and step draws for one seeded search (all float32)."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(15, 85, 2)
    while True:  # a decoy at least 35 px away cannot shift the main peak (its tail is ~e^-24 there)
        decoy = rng.uniform(5, 95, 2)
        if np.linalg.norm(decoy - centre) > 35:
            break
    n, k = params.num_moths, params.num_iters
    if gaussian:  # trajectory-guided init: predicted centre 8 px off, spread 15 px
        mean = (centre + rng.normal(size=2) * 8).astype(np.float32)
        init = mfo.gaussian_init(rng.standard_normal((n, 2)).astype(np.float32), mean,
                                 np.full(2, 15, np.float32), LOWER, UPPER)
    else:
        init = mfo.uniform_init(rng.random((n, 2)).astype(np.float32), LOWER, UPPER)
    draws = rng.random((k, n, 2)).astype(np.float32)
    return centre.astype(np.float32), decoy.astype(np.float32), np.asarray(init), draws


def _search(params):
    """run() for a bump whose location is data: fitness built inside, so it can be jitted/vmapped."""
    def search(centre, decoy, init, draws):
        return mfo.run(lambda p: bump_jnp(p, centre, decoy), init, draws, LOWER, UPPER, params)
    return search


@pytest.fixture(scope="module")
def runs():
    """Module-scoped jitted searches (one compile each)."""
    short = mfo.MFOStatic(num_iters=8)
    return {
        STANDARD: jax.jit(chex.assert_max_traces(_search(STANDARD), n=1)),
        PHEROMONE: jax.jit(_search(PHEROMONE)),
        "short": (short, jax.jit(_search(short))),
        "batch": jax.jit(jax.vmap(_search(STANDARD))),
        "ask": jax.jit(mfo.ask, static_argnums=4),
        "tell": jax.jit(mfo.tell, static_argnums=3),
    }


def _to_np(state):
    return rmfo.MFOState(*(np.asarray(v, np.float64) if np.ndim(v) else v.item() for v in state))


# ----------------------------------------------------------------------------------------------
# API and schedules


def test_twin_names_and_signatures():
    assert mfo.__all__ == rmfo.__all__
    for name in mfo.__all__:
        assert inspect.signature(getattr(mfo, name)) == inspect.signature(getattr(rmfo, name)), name
    assert mfo.MFOState._fields == rmfo.MFOState._fields
    assert mfo.MFOStatic is rmfo.MFOStatic is schedules.MFOStatic  # one static config for both
    assert hash(STANDARD) != hash(PHEROMONE) and STANDARD == mfo.MFOStatic()


def test_flame_counts_match_spec():
    nf = schedules.flame_counts(25, 25)
    assert nf.dtype == np.int32 and nf.shape == (25,)
    assert nf[0] == 24 and nf[-1] == 1  # nf(1) = round(25 - 24/25) = 24, nf(K) = 1
    assert np.all(np.diff(nf) <= 0)
    for n, k in [(25, 25), (10, 7), (5, 20), (30, 12), (1, 3)]:
        kk = np.arange(1, k + 1)
        expected = np.floor(n - kk * (n - 1) / k + 0.5)  # round half up, method.md §4.1
        np.testing.assert_array_equal(schedules.flame_counts(n, k), expected)
    # Exact .5 cases round up (N = 3, K = 4: 3 - k/2 -> 2.5, 2, 1.5, 1).
    np.testing.assert_array_equal(schedules.flame_counts(3, 4), [3, 2, 2, 1])


def test_standard_tau_lower_goes_from_minus_one_to_minus_two():
    r = schedules.standard_tau_lower(25)
    assert r.dtype == np.float32 and r.shape == (25,)
    np.testing.assert_allclose(r, -1.0 - np.arange(1, 26) / 25.0, rtol=1e-7)
    assert r[0] == pytest.approx(-1.04) and r[-1] == -2.0


def test_pheromone_tau_lower_limits():
    ones, zeros = np.ones(25, np.float32), np.zeros(25, np.float32)
    # sigmoid(-5) = 0.0067: fitness 1 -> a1 = -1.9933, fitness 0 -> a1 = -1.0067.
    assert float(mfo.pheromone_tau_lower(ones)) == pytest.approx(-2.0, abs=0.01)
    assert float(mfo.pheromone_tau_lower(zeros)) == pytest.approx(-1.0, abs=0.01)
    fit = np.random.default_rng(0).uniform(size=25).astype(np.float32)
    np.testing.assert_allclose(mfo.pheromone_tau_lower(fit), rmfo.pheromone_tau_lower(fit), rtol=1e-6)
    assert -2.0 < float(mfo.pheromone_tau_lower(fit)) < -1.0


def test_initialisers_match_twin_and_respect_bounds():
    rng = np.random.default_rng(1)
    u = rng.random((25, 2)).astype(np.float32)
    z = (3 * rng.standard_normal((25, 2))).astype(np.float32)  # wide: some land outside
    np.testing.assert_allclose(mfo.uniform_init(u, LOWER, UPPER), rmfo.uniform_init(u, LOWER, UPPER), rtol=1e-6)
    mean, std = np.array([90.0, 10.0], np.float32), np.array([20.0, 5.0], np.float32)
    g = np.asarray(mfo.gaussian_init(z, mean, std, LOWER, UPPER))
    np.testing.assert_allclose(g, rmfo.gaussian_init(z, mean, std, LOWER, UPPER), rtol=1e-6, atol=1e-5)
    assert g.min() >= 0.0 and g.max() <= 100.0 and (g == 100.0).any()  # clipped onto the border


def test_draw_wrappers_take_key_first():
    for fn, shape in [(mfo.draw_uniform, (25, 25, 2)), (mfo.draw_init_uniform, (25, 2)),
                      (mfo.draw_init_normal, (25, 2))]:
        assert list(inspect.signature(fn).parameters)[0] == "key"
        x = fn(jax.random.key(0), STANDARD, 2)
        assert x.shape == shape and x.dtype == jnp.float32
        assert getattr(rmfo, fn.__name__)(np.random.default_rng(0), STANDARD, 2).shape == shape
    u = mfo.draw_uniform(jax.random.key(1), STANDARD, 2)
    assert float(u.min()) >= 0.0 and float(u.max()) < 1.0


# ----------------------------------------------------------------------------------------------
# Parity with the NumPy twin


@pytest.mark.parametrize("params", [STANDARD, PHEROMONE], ids=["standard", "pheromone"])
def test_each_step_matches_twin(runs, params):
    """From the SAME state, ask agrees step by step over a whole search (init exactly).

    Positions within 1e-4 px: a spiral step is ~10 float32 ops on coordinates <= 100
    (ulp 7.6e-6) with factors <= e, so ~1e-5 error; 1e-4 leaves margin.
    """
    centre, decoy, init, draws = _problem(5, params)
    evaluate = jax.jit(jax.vmap(lambda p: bump_jnp(p, centre, decoy)))
    state = mfo.init(init, evaluate(init), params)
    ref = rmfo.init(init, np.asarray(evaluate(init), np.float64), params)
    np.testing.assert_array_equal(np.asarray(state.flames), ref.flames)
    for k in range(params.num_iters):
        pos = runs["ask"](state, draws[k], LOWER, UPPER, params)
        np.testing.assert_allclose(pos, rmfo.ask(_to_np(state), draws[k], LOWER, UPPER, params), atol=1e-4)
        state = runs["tell"](state, pos, evaluate(pos), params)
    assert int(state.iteration) == params.num_iters


@pytest.mark.parametrize("params", [STANDARD, PHEROMONE], ids=["standard", "pheromone"])
def test_tell_matches_twin_exactly(runs, params):
    """tell merges identically (same fitness in): flames, order, best; ties go to older flames."""
    centre, decoy, init, draws = _problem(6, params)
    evaluate = jax.jit(jax.vmap(lambda p: bump_jnp(p, centre, decoy)))
    state = mfo.init(init, evaluate(init), params)
    for k in range(params.num_iters):
        pos = runs["ask"](state, draws[k], LOWER, UPPER, params)
        fit = evaluate(pos)
        new = runs["tell"](state, pos, fit, params)
        ref = rmfo.tell(_to_np(state), np.asarray(pos), np.asarray(fit), params)
        np.testing.assert_array_equal(np.asarray(new.flames), ref.flames.astype(np.float32))
        np.testing.assert_array_equal(np.asarray(new.flame_fitness), ref.flame_fitness.astype(np.float32))
        state = new
    # Ties go to the older solution: equal fitness does not displace a flame, higher fitness does.
    flat = mfo.init(init, np.full(25, 0.5, np.float32), params)
    moved = init + 1.0
    same = runs["tell"](flat, moved, np.full(25, 0.5, np.float32), params)
    np.testing.assert_array_equal(same.flames, flat.flames)
    np.testing.assert_array_equal(same.flames, init)  # stable: equal fitness keeps index order
    better = runs["tell"](flat, moved, np.full(25, 0.5 + 1e-6, np.float32), params)
    np.testing.assert_array_equal(better.flames, moved)
    ref = rmfo.tell(_to_np(flat), moved, np.full(25, 0.5), params)
    np.testing.assert_array_equal(ref.flames, init)


def test_short_run_matches_twin(runs):
    """Whole run, K = 8: moths, flames and fitness agree while the search is still resolving.

    While the flames are > ~0.1 px from the peak their fitness differs by far more than float32
    resolution, so both twins rank them the same and only rounding separates them: measured
    ~1e-4 px after 8 steps; 1e-3 px (and 1e-5 in fitness, bump slope <= 0.06 / px) has margin.
    """
    params, search = runs["short"]
    for seed in range(3):
        centre, decoy, init, draws = _problem(seed, params)
        got = search(centre, decoy, init, draws)
        ref = rmfo.run(lambda p: bump_np(p, centre, decoy), init, draws, LOWER, UPPER, params)
        np.testing.assert_allclose(got.state.moths, ref.state.moths, atol=1e-3)
        np.testing.assert_allclose(got.state.flames, ref.state.flames, atol=1e-3)
        np.testing.assert_allclose(got.state.flame_fitness, ref.state.flame_fitness, atol=1e-5)
        np.testing.assert_allclose(got.best_fitness_trace, ref.best_fitness_trace, atol=1e-5)
        np.testing.assert_allclose(got.mean_fitness, ref.mean_fitness, atol=1e-5)


@pytest.mark.parametrize("params", [STANDARD, PHEROMONE], ids=["standard", "pheromone"])
def test_full_run_matches_twin(runs, params):
    """Whole run, K = 25: best position within 0.1 px, best fitness within 2e-5.

    The twins agree to rounding until the flames crowd the peak so closely that float32 can no
    longer rank them: the bump 1 - d^2 / (2 sigma^2) changes by one ulp(1) = 6e-8 over
    d ~ sigma sqrt(1.2e-7) = 3.5e-3 px, and with evaluation error of a few ulp the rankings part
    once the flames are within ~0.05 px (measured: iteration ~17 of 25). From there each twin
    refines on its own, so both best positions lie within ~0.05 px of the peak (checked) and of
    each other within 2 x 0.05 = 0.1 px; fitness there is within 0.05^2 / (2 sigma^2) = 1.3e-5
    of 1, so 2e-5. (Measured over 20 seeds: <= 0.02 px and <= 7e-7.)
    """
    for seed in range(3):
        centre, decoy, init, draws = _problem(seed, params)
        got = runs[params](centre, decoy, init, draws)
        ref = rmfo.run(lambda p: bump_np(p, centre, decoy), init, draws, LOWER, UPPER, params)
        np.testing.assert_allclose(got.best_fitness, ref.best_fitness, atol=2e-5)
        np.testing.assert_allclose(got.best_position, ref.best_position, atol=0.1)
        assert np.linalg.norm(ref.best_position - centre) < 0.05


# ----------------------------------------------------------------------------------------------
# Behaviour


@pytest.mark.parametrize("params, gaussian", [(STANDARD, False), (PHEROMONE, True), (PHEROMONE, False)],
                         ids=["standard-uniform", "pheromone-gaussian", "pheromone-uniform"])
def test_finds_the_peak_not_the_decoy(runs, params, gaussian):
    """Within K = 25 the best moth is within 0.5 px of the main peak, for 8 seeds.

    0.5 px: re-detection output is used at pixel (and HOG-cell, 4 px) resolution; the measured
    error is ~0.01 px (20 seeds, worst 0.025), a decoy capture would be >= 35 px off.
    """
    for seed in range(8):
        centre, decoy, init, draws = _problem(100 + seed, params, gaussian)
        got = runs[params](centre, decoy, init, draws)
        assert np.linalg.norm(np.asarray(got.best_position) - centre) < 0.5, seed
        assert float(got.best_fitness) > 0.99
        trace = np.asarray(got.best_fitness_trace)
        assert np.all(np.diff(trace) >= 0)  # flames keep the best so far
        assert np.all(np.diff(np.asarray(got.state.flame_fitness)) <= 0)
        moths = np.asarray(got.state.moths)
        assert moths.min() >= 0.0 and moths.max() <= 100.0


def test_nan_fitness_never_wins(runs):
    state = mfo.init(np.zeros((25, 2), np.float32), np.zeros(25, np.float32), STANDARD)
    pos = np.ones((25, 2), np.float32)
    new = runs["tell"](state, pos, np.full(25, np.nan, np.float32), STANDARD)
    assert float(new.best_fitness) == 0.0 and np.all(np.asarray(new.flames) == 0.0)
    ref = rmfo.tell(_to_np(state), pos, np.full(25, np.nan), STANDARD)
    assert ref.best_fitness == 0.0


# ----------------------------------------------------------------------------------------------
# jit / eager, vmap / loop, compile once


def test_jit_equals_eager(runs):
    params, search = runs["short"]
    centre, decoy, init, draws = _problem(9, params)
    eager = _search(params)(centre, decoy, init, draws)
    jitted = search(centre, decoy, init, draws)
    # Same float32 ops; XLA may fuse differently, so allow a few ulp of 100 px.
    chex.assert_trees_all_close(jitted, eager, atol=1e-4, rtol=1e-5)


def test_vmap_over_runs_equals_loop(runs):
    problems = [_problem(20 + s) for s in range(4)]
    stacked = [np.stack(parts) for parts in zip(*problems)]
    batched = runs["batch"](*stacked)
    for b, problem in enumerate(problems):
        single = runs[STANDARD](*problem)
        # Same per-run computation batched; allow float32 re-association in the batched kernels.
        np.testing.assert_allclose(batched.best_position[b], single.best_position, atol=1e-3)
        np.testing.assert_allclose(batched.best_fitness[b], single.best_fitness, atol=1e-6)
        np.testing.assert_allclose(batched.mean_fitness[b], single.mean_fitness, atol=1e-4)


def test_run_compiles_once(runs):
    """The standard search is wrapped in chex.assert_max_traces(n=1): a retrace would raise."""
    for seed in (40, 41):
        runs[STANDARD](*_problem(seed))
    # The same through the public entry point: run itself jitted with fitness_fn and params static.
    def run_quadratic(init_positions, uniform_draws, lower, upper, params):
        return mfo.run(lambda p: -jnp.sum(p ** 2), init_positions, uniform_draws, lower, upper, params)

    run_again = jax.jit(chex.assert_max_traces(run_quadratic, n=1), static_argnames="params")
    x0, draws = np.ones((25, 2), np.float32), np.zeros((25, 25, 2), np.float32)
    first = run_again(x0, draws, LOWER, UPPER, params=STANDARD)
    second = run_again(x0 + 1, draws, LOWER, UPPER, params=STANDARD)  # new values, no retrace
    assert float(first.best_fitness) != float(second.best_fitness)
