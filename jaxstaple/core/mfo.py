"""Moth-flame optimisation (Mirjalili 2015) with the paper's two changes, as pure JAX (method.md §4.1).

Contract (written once, here). A search maximises a fitness over positions float32[D] (for
re-detection D = 2, a candidate centre (y, x) in pixel-index coordinates) inside a box
[lower, upper] (float32[D] each). Three things are kept apart:
  * numbers: the spiral constant b (`spiral_b`, default 1 as in Mirjalili 2015 and the paper), an
    argument of `ask` / `run` that may be traced;
  * static sizes and switches: `MFOStatic` (hashable; from `jaxstaple.core.schedules`, shared with the
    NumPy twin), which also fixes the flame-count and tau schedules;
  * randomness: injected arrays only, uniform draws float32[K, N, D] in [0, 1) for the K spiral
    updates and float32[N, D] uniform or standard-normal draws for the initial population; the
    `draw_*(key, ...)` wrappers produce them from a PRNG key;
  * state: `MFOState`, a NamedTuple of arrays.

The optimiser is `init` / `ask` / `tell`:
  state = init(positions0, fitness0, static)             # flames = sorted initial population
  for k in 1..K:  positions = ask(state, draws[k-1], lower, upper, static)
                  state = tell(state, positions, fitness_fn(positions), static)
and `run` is that loop as a `lax.scan` of exactly K steps with fitness_fn vmapped over moths.

Iteration order. Iteration k (1-based, as in the paper) moves every moth with nf(k) and tau's
lower bound for k, then evaluates the moved moths and merges them into the flames. The initial
population is evaluated once before iteration 1, so a run costs (K + 1) N fitness evaluations
(650 for N = K = 25). Mirjalili's loop evaluates first and moves last, so its K-th move is never
evaluated; here the K-th move (nf(K) = 1: all moths around the best flame) is evaluated, and the
final moths' fitness (needed for a_ano, method.md §4.2) is defined.

Moth i spirals around flame j = min(i, nf(k) - 1) (0-based), with the distance taken to that
same flame: D_i = |F_j - M_i| per dimension, M_i <- D_i exp(b tau) cos(2 pi tau) + F_j, one tau
per moth and dimension, tau = (lo_k - 1) u + 1 for u ~ U[0, 1) (Mirjalili's t = (a - 1) rand + 1),
so tau lies in (lo_k, 1]. (Mirjalili's code measures D for the moths i >= nf(k) to flame i but
spirals around flame nf(k) - 1; method.md §4.1 defines D to the followed flame, which we follow.)
lo_k = r(k) = -1 - k / K (standard) or a1 = -2 + mean_i sigmoid(10 (1 - Fit_i) - 5) over the
current moth fitness (pheromone). Moths are clipped to [lower, upper] after every update.

Flames are the best N solutions found so far: previous flames and new moths are concatenated in
that order, sorted by fitness descending with a stable sort, and the first N kept, so ties go to
the older solution (an incumbent is not displaced by an equally good point). A NaN fitness is
treated as -inf so a degenerate evaluation can never become the best.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .schedules import MFOStatic, flame_counts, standard_tau_lower

__all__ = [
    "MFOStatic",
    "MFOState",
    "MFOResult",
    "pheromone_tau_lower",
    "uniform_init",
    "gaussian_init",
    "init",
    "ask",
    "tell",
    "run",
    "draw_uniform",
    "draw_init_uniform",
    "draw_init_normal",
]

# Fixed constants of the paper's pheromone term, a1 = -2 + mean 1 / (1 + exp(-10 (1 - Fit) + 5)).
_PHEROMONE_GAIN = 10.0
_PHEROMONE_SHIFT = 5.0


# Field annotations use the same alias names on both sides so the twins' NamedTuple signatures
# match by name (tests/core/test_mfo.py); the dtypes are in the trailing comments. The twin holds its
# scalars as Python numbers, so they have aliases of their own.
Array = jax.Array
Scalar = jax.Array   # float32[]; the twin's is a Python float
Count = jax.Array    # int32[]; the twin's is a Python int


class MFOState(NamedTuple):
    """State of one MFO search (N moths in D dimensions)."""

    moths: Array  # float32[N, D] current moth positions
    moth_fitness: Array  # float32[N] fitness of `moths` (NaN mapped to -inf)
    flames: Array  # float32[N, D] best N positions so far, best first
    flame_fitness: Array  # float32[N] their fitness, non-increasing
    best_position: Array  # float32[D] flames[0]
    best_fitness: Scalar  # float32[] flame_fitness[0]
    iteration: Count  # int32[] completed ask/tell steps: 0 after init, K after run


class MFOResult(NamedTuple):
    """What `run` returns."""

    best_position: Array  # float32[D] best position found (state.flames[0])
    best_fitness: Scalar  # float32[] its fitness
    mean_fitness: Scalar  # float32[] mean fitness of the final moths (a_ano, method.md §4.2)
    best_fitness_trace: Array  # float32[K] best fitness after each iteration k = 1..K
    state: MFOState  # the final state


def _clean_fitness(fitness):
    fitness = jnp.asarray(fitness, jnp.float32)
    return jnp.where(jnp.isnan(fitness), -jnp.inf, fitness)


def _sort_desc(positions, fitness, num_keep):
    """The num_keep fittest rows, best first; stable, so equal fitness keeps the earlier row."""
    # jnp's sort comparator canonicalises -0.0 to +0.0 (as NumPy compares them), so negating a
    # fitness of exactly 0 cannot break ties differently from the twin.
    order = jnp.argsort(-fitness, stable=True)[:num_keep]
    return positions[order], fitness[order]


def _merged_state(moths, moth_fitness, candidates, candidate_fitness, iteration, static: MFOStatic) -> MFOState:
    """State whose flames are the best N of `candidates` (shared by `init` and `tell`)."""
    flames, flame_fitness = _sort_desc(candidates, candidate_fitness, static.num_moths)
    return MFOState(moths=moths, moth_fitness=moth_fitness, flames=flames, flame_fitness=flame_fitness,
                    best_position=flames[0], best_fitness=flame_fitness[0], iteration=iteration)


def pheromone_tau_lower(fitness):
    """The paper's pheromone-driven lower bound of tau (method.md §4.1, change 1).

    a1 = -2 + (1/N) sum_i 1 / (1 + exp(-10 (1 - Fit_i) + 5)); fitness 1 gives about -1.993
    (moths close in on their flames), fitness 0 about -1.007 (wider search). Fitness is expected
    in about [0, 1] (cosine similarity); outside it the sigmoid saturates, a1 stays in (-2, -1).

    Args: fitness float32[N]. Returns: float32[].
    """
    fitness = jnp.asarray(fitness, jnp.float32)
    return -2.0 + jnp.mean(jax.nn.sigmoid(_PHEROMONE_GAIN * (1.0 - fitness) - _PHEROMONE_SHIFT))


def uniform_init(uniform01, lower, upper):
    """Standard MFO initial population, lower + (upper - lower) u (method.md §4.1).

    Args: uniform01 float32[N, D] in [0, 1); lower, upper float32[D]. Returns float32[N, D].
    """
    lower = jnp.asarray(lower, jnp.float32)
    upper = jnp.asarray(upper, jnp.float32)
    return lower + (upper - lower) * jnp.asarray(uniform01, jnp.float32)


def gaussian_init(normal, mean, std, lower, upper):
    """The paper's trajectory-guided initial population, clip(mean + std z, lower, upper).

    mean is mu_t = P_{t-1} + v_t (method.md §4.1, change 2; computed by the caller), std the per-
    dimension standard deviation (a diagonal Sigma_t, OPEN: the caller scales it with the target
    size). Moths that would land outside the search box are clipped onto its border.

    Args: normal float32[N, D] standard-normal draws; mean, std, lower, upper float32[D].
    Returns float32[N, D].
    """
    mean = jnp.asarray(mean, jnp.float32)
    std = jnp.asarray(std, jnp.float32)
    positions = mean + std * jnp.asarray(normal, jnp.float32)
    return jnp.clip(positions, jnp.asarray(lower, jnp.float32), jnp.asarray(upper, jnp.float32))


def init(positions, fitness, static: MFOStatic) -> MFOState:
    """State from an evaluated initial population: flames = the population sorted by fitness.

    Args: positions float32[N, D]; fitness float32[N] of those positions; static static.
    """
    positions = jnp.asarray(positions, jnp.float32)
    fitness = _clean_fitness(fitness)
    return _merged_state(positions, fitness, positions, fitness, jnp.zeros((), jnp.int32), static)


def _move_moth(moth, flame, uniform01, tau_lower, spiral_b):
    """Logarithmic-spiral flight of ONE moth around its flame (method.md §4.1).

    moth, flame, uniform01: float32[D]; tau_lower, spiral_b: float32[] scalars.
    tau = (lo - 1) u + 1 in (lo, 1]; D = |F - M|; M' = D exp(b tau) cos(2 pi tau) + F.
    """
    tau = (tau_lower - 1.0) * uniform01 + 1.0
    distance = jnp.abs(flame - moth)
    return distance * jnp.exp(spiral_b * tau) * jnp.cos(2.0 * jnp.pi * tau) + flame


def ask(state: MFOState, uniform01, lower, upper, static: MFOStatic, spiral_b=1.0):
    """Positions of iteration k = state.iteration + 1: every moth spirals around its flame.

    Args:
      state: the current state (its flames already include the current moths).
      uniform01: float32[N, D] draws in [0, 1) for this iteration.
      lower, upper: float32[D] search box; moved moths are clipped into it.
      static: static sizes and the tau flavour.
      spiral_b: b, the logarithmic-spiral shape constant (float32[] or a Python float; may be traced).
    Returns:
      float32[N, D] positions to evaluate. Past iteration K the schedules stay at their last entry.
    """
    n = static.num_moths
    step = jnp.minimum(state.iteration, static.num_iters - 1)
    num_flames = jnp.asarray(flame_counts(n, static.num_iters))[step]
    if static.pheromone:
        tau_lower = pheromone_tau_lower(state.moth_fitness)
    else:
        tau_lower = jnp.asarray(standard_tau_lower(static.num_iters))[step]
    flame_index = jnp.minimum(jnp.arange(n, dtype=jnp.int32), num_flames - 1)
    followed = state.flames[flame_index]
    moved = jax.vmap(_move_moth, in_axes=(0, 0, 0, None, None))(
        state.moths, followed, jnp.asarray(uniform01, jnp.float32), tau_lower,
        jnp.asarray(spiral_b, jnp.float32))
    return jnp.clip(moved, jnp.asarray(lower, jnp.float32), jnp.asarray(upper, jnp.float32))


def tell(state: MFOState, positions, fitness, static: MFOStatic) -> MFOState:
    """Merge evaluated moths into the flames (best N of previous flames + new moths).

    Args: positions float32[N, D] from `ask`; fitness float32[N] of them; static static.
    """
    positions = jnp.asarray(positions, jnp.float32)
    fitness = _clean_fitness(fitness)
    merged_positions = jnp.concatenate([state.flames, positions], axis=0)
    merged_fitness = jnp.concatenate([state.flame_fitness, fitness], axis=0)
    return _merged_state(positions, fitness, merged_positions, merged_fitness, state.iteration + 1, static)


def run(fitness_fn: Callable, init_positions, uniform_draws, lower, upper,
        static: MFOStatic, spiral_b=1.0) -> MFOResult:
    """A whole MFO search: evaluate the initial population, then K ask/evaluate/tell steps.

    Args:
      fitness_fn: position float32[D] -> float32[] scalar, traceable and vmappable (it is
        vmapped over the moths). Close over per-frame data (features, template) by building the
        closure inside the caller's jitted function. To jit `run` itself, make fitness_fn and
        static static (e.g. `jax.jit(functools.partial(run, f), static_argnames="static")`).
      init_positions: float32[N, D] initial moths (`uniform_init` / `gaussian_init`); clipped to
        the box before the first evaluation.
      uniform_draws: float32[K, N, D] in [0, 1), row k - 1 drives iteration k.
      lower, upper: float32[D] search box.
      static: static MFOStatic (N, K, tau flavour).
      spiral_b: the spiral constant b (may be traced).
    Returns:
      MFOResult (best position and fitness, mean final moth fitness, trace, final state).
    """
    n, big_k = static.num_moths, static.num_iters
    uniform_draws = jnp.asarray(uniform_draws, jnp.float32)
    init_positions = jnp.asarray(init_positions, jnp.float32)
    if init_positions.shape[0] != n or uniform_draws.shape[:2] != (big_k, n):
        raise ValueError(
            f"run: init_positions {init_positions.shape} / uniform_draws {uniform_draws.shape} do "
            f"not match N={n}, K={big_k}")
    lower = jnp.asarray(lower, jnp.float32)
    upper = jnp.asarray(upper, jnp.float32)
    evaluate = jax.vmap(fitness_fn)

    positions = jnp.clip(init_positions, lower, upper)
    state = init(positions, evaluate(positions), static)

    def step(state, uniform01):
        positions = ask(state, uniform01, lower, upper, static, spiral_b)
        state = tell(state, positions, evaluate(positions), static)
        return state, state.best_fitness

    state, trace = jax.lax.scan(step, state, uniform_draws, length=big_k)
    return MFOResult(
        best_position=state.best_position,
        best_fitness=state.best_fitness,
        mean_fitness=jnp.mean(state.moth_fitness),
        best_fitness_trace=trace,
        state=state,
    )


def draw_uniform(key, static: MFOStatic, dim: int):
    """Uniform draws for the K spiral updates: float32[K, N, dim] in [0, 1)."""
    return jax.random.uniform(key, (static.num_iters, static.num_moths, dim), jnp.float32)


def draw_init_uniform(key, static: MFOStatic, dim: int):
    """Uniform draws for `uniform_init`: float32[N, dim] in [0, 1)."""
    return jax.random.uniform(key, (static.num_moths, dim), jnp.float32)


def draw_init_normal(key, static: MFOStatic, dim: int):
    """Standard-normal draws for `gaussian_init`: float32[N, dim]."""
    return jax.random.normal(key, (static.num_moths, dim), jnp.float32)
