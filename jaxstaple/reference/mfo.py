"""NumPy twin of `jaxstaple.core.mfo`: moth-flame optimisation, float64, plain loops (method.md §4.1).

Same algorithm, names and signatures as the JAX module (whose docstring holds the contract):
iteration k = 1..K moves moth i around flame j = min(i, nf(k) - 1) with D = |F_j - M_i|,
M_i <- D exp(b tau) cos(2 pi tau) + F_j, tau = (lo_k - 1) u + 1, clips, evaluates, and merges
into the flames (previous flames first, stable descending sort, keep N). Only the flame-count
and standard-tau schedules (and MFOStatic) are shared, from `jaxstaple.core.schedules`.

`fitness_fn` is a plain Python callable float64[D] -> float, applied moth by moth. The `draw_*`
wrappers take a `numpy.random.Generator` (or a seed) as `key`; they do not reproduce JAX's
numbers, so parity tests inject the same arrays instead.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..core.schedules import MFOStatic, flame_counts, standard_tau_lower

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


# Field annotations use the same alias names on both sides so the twins' NamedTuple signatures
# match by name (tests/core/test_mfo.py); the dtypes are in the trailing comments.
Array = np.ndarray
Scalar = float   # a Python float (float32[] on the JAX side)
Count = int      # a Python int (int32[] on the JAX side)


class MFOState(NamedTuple):
    """State of one MFO search (N moths in D dimensions): float64 arrays and two Python scalars."""

    moths: Array  # float64[N, D] current moth positions
    moth_fitness: Array  # float64[N] fitness of `moths` (NaN mapped to -inf)
    flames: Array  # float64[N, D] best N positions so far, best first
    flame_fitness: Array  # float64[N] their fitness, non-increasing
    best_position: Array  # float64[D] flames[0]
    best_fitness: Scalar  # flame_fitness[0]
    iteration: Count  # completed ask/tell steps: 0 after init, K after run


class MFOResult(NamedTuple):
    """What `run` returns."""

    best_position: Array  # float64[D] best position found
    best_fitness: Scalar  # its fitness
    mean_fitness: Scalar  # mean fitness of the final moths
    best_fitness_trace: Array  # float64[K] best fitness after each iteration k = 1..K
    state: MFOState  # the final state


def _clean_fitness(fitness):
    fitness = np.array(fitness, np.float64)
    fitness[np.isnan(fitness)] = -np.inf
    return fitness


def _sort_desc(positions, fitness, num_keep):
    """The num_keep fittest rows, best first; ties keep the earlier row (stable sort)."""
    order = np.argsort(-fitness, kind="stable")[:num_keep]
    return positions[order].copy(), fitness[order].copy()


def pheromone_tau_lower(fitness):
    """a1 = -2 + (1/N) sum_i 1 / (1 + exp(-10 (1 - Fit_i) + 5))."""
    total = 0.0
    for fit in np.asarray(fitness, np.float64):
        total += 1.0 / (1.0 + math.exp(-10.0 * (1.0 - fit) + 5.0))
    return -2.0 + total / len(fitness)


def uniform_init(uniform01, lower, upper):
    """lower + (upper - lower) u, float64[N, D]."""
    lower = np.asarray(lower, np.float64)
    upper = np.asarray(upper, np.float64)
    return lower + (upper - lower) * np.asarray(uniform01, np.float64)


def gaussian_init(normal, mean, std, lower, upper):
    """clip(mean + std z, lower, upper), float64[N, D]."""
    positions = np.asarray(mean, np.float64) + np.asarray(std, np.float64) * np.asarray(normal, np.float64)
    return np.clip(positions, np.asarray(lower, np.float64), np.asarray(upper, np.float64))


def init(positions, fitness, static: MFOStatic) -> MFOState:
    """State from an evaluated initial population; flames = population sorted by fitness."""
    positions = np.array(positions, np.float64)
    fitness = _clean_fitness(fitness)
    flames, flame_fitness = _sort_desc(positions, fitness, static.num_moths)
    return MFOState(positions, fitness, flames, flame_fitness, flames[0].copy(),
                    float(flame_fitness[0]), 0)


def ask(state: MFOState, uniform01, lower, upper, static: MFOStatic, spiral_b=1.0):
    """Positions of iteration k = state.iteration + 1 (spiral around the flames, clipped)."""
    n = static.num_moths
    step = min(state.iteration, static.num_iters - 1)
    num_flames = int(flame_counts(n, static.num_iters)[step])
    if static.pheromone:
        tau_lower = pheromone_tau_lower(state.moth_fitness)
    else:
        tau_lower = float(standard_tau_lower(static.num_iters)[step])
    uniform01 = np.asarray(uniform01, np.float64)
    lower = np.broadcast_to(np.asarray(lower, np.float64), state.moths.shape[1:])
    upper = np.broadcast_to(np.asarray(upper, np.float64), state.moths.shape[1:])
    moved = np.empty_like(state.moths)
    for i in range(n):
        j = min(i, num_flames - 1)
        for d in range(state.moths.shape[1]):
            tau = (tau_lower - 1.0) * uniform01[i, d] + 1.0
            distance = abs(state.flames[j, d] - state.moths[i, d])
            spiral = math.exp(float(spiral_b) * tau) * math.cos(2.0 * math.pi * tau)
            position = distance * spiral + state.flames[j, d]
            moved[i, d] = min(max(position, lower[d]), upper[d])
    return moved


def tell(state: MFOState, positions, fitness, static: MFOStatic) -> MFOState:
    """Best N of (previous flames, new moths), in that order for ties."""
    positions = np.array(positions, np.float64)
    fitness = _clean_fitness(fitness)
    flames, flame_fitness = _sort_desc(np.concatenate([state.flames, positions]),
                                       np.concatenate([state.flame_fitness, fitness]),
                                       static.num_moths)
    return MFOState(positions, fitness, flames, flame_fitness, flames[0].copy(),
                    float(flame_fitness[0]), state.iteration + 1)


def run(fitness_fn: Callable, init_positions, uniform_draws, lower, upper,
        static: MFOStatic, spiral_b=1.0) -> MFOResult:
    """Initial evaluation, then K ask / evaluate / tell steps; fitness_fn applied per moth."""
    uniform_draws = np.asarray(uniform_draws, np.float64)
    lower = np.asarray(lower, np.float64)
    upper = np.asarray(upper, np.float64)
    expected = (static.num_iters, static.num_moths)
    if len(init_positions) != static.num_moths or uniform_draws.shape[:2] != expected:
        raise ValueError("run: init_positions / uniform_draws do not match MFOStatic")

    def evaluate(positions):
        return np.array([float(fitness_fn(p)) for p in positions], np.float64)

    positions = np.clip(np.asarray(init_positions, np.float64), lower, upper)
    state = init(positions, evaluate(positions), static)
    trace = []
    for k in range(static.num_iters):
        positions = ask(state, uniform_draws[k], lower, upper, static, spiral_b)
        state = tell(state, positions, evaluate(positions), static)
        trace.append(state.best_fitness)
    return MFOResult(state.best_position, state.best_fitness, float(np.mean(state.moth_fitness)),
                     np.array(trace, np.float64), state)


def _generator(key):
    return key if isinstance(key, np.random.Generator) else np.random.default_rng(key)


def draw_uniform(key, static: MFOStatic, dim: int):
    """Uniform draws for the K updates: float64[K, N, dim] in [0, 1)."""
    return _generator(key).random((static.num_iters, static.num_moths, dim))


def draw_init_uniform(key, static: MFOStatic, dim: int):
    """Uniform draws for `uniform_init`: float64[N, dim] in [0, 1)."""
    return _generator(key).random((static.num_moths, dim))


def draw_init_normal(key, static: MFOStatic, dim: int):
    """Standard-normal draws for `gaussian_init`: float64[N, dim]."""
    return _generator(key).standard_normal((static.num_moths, dim))
