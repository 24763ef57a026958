"""Static schedules and sizes shared by the JAX code and its NumPy twin (no jax import here).

Only discrete rules and host-side constants live here (docs/conventions.md): the MFO flame-count
schedule, the standard MFO tau lower bound and the hashable `MFOStatic` that fixes their sizes.
Both `jaxstaple.core.mfo` and `jaxstaple.reference.mfo` read them, so the two twins cannot disagree
on which flame a moth follows; all array maths stays in each twin.

Iteration numbering: the paper (and Mirjalili 2015) counts iterations k = 1..K. Every schedule
here is an array of length K whose element [k - 1] belongs to iteration k, i.e. index 0 is the
paper's k = 1 (the first moth update after the initial population has been evaluated).
"""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["MFOStatic", "flame_counts", "standard_tau_lower"]


@dataclasses.dataclass(frozen=True)
class MFOStatic:
    """Static sizes and switches of the MFO re-detection search (method.md §4.1).

    Frozen and hashable, so it can be a static `jax.jit` argument; every field fixes an array
    shape or selects a code path, none is ever traced.

    Attributes:
      num_moths: N, population size (the paper: 25). Also the number of flames kept.
      num_iters: K, number of moth updates (the paper: 25); `run` is a `lax.scan` of exactly K
        steps, each one ask (spiral update) + one evaluation of the N moths + one tell.
      pheromone: False -> standard MFO, tau ~ U[r(k), 1] with r(k) = -1 - k / K;
        True -> the paper's pheromone-driven step, tau ~ U[a1, 1] with a1 computed from the
        current moth fitness (method.md §4.1, change 1).

    The logarithmic-spiral constant b is a number, not a size: `ask` and `run` take it as their
    `spiral_b` argument (traced in the tracker: `TrackerParams.mfo_spiral_b`).
    """

    num_moths: int = 25
    num_iters: int = 25
    pheromone: bool = False

    @classmethod
    def from_config(cls, config) -> MFOStatic:
        """The MFO sizes and tau flavour of a tracker config (a StapleConfig or StaticConfig)."""
        return cls(num_moths=config.mfo_num_moths, num_iters=config.mfo_num_iters, pheromone=config.mfo_pheromone)

    def __post_init__(self):
        if self.num_moths < 1 or self.num_iters < 1:
            raise ValueError(f"MFOStatic needs num_moths >= 1 and num_iters >= 1, got {self}")


def flame_counts(num_moths: int, num_iters: int) -> np.ndarray:
    """Number of flames nf(k) for k = 1..K (method.md §4.1; Mirjalili 2015, eq. 3.14).

    nf(k) = round_half_up(N - k (N - 1) / K), rounding half away from zero as MATLAB does
    (docs/conventions.md); computed in exact integer arithmetic so no k lands on the wrong side
    of a .5 through float error: floor(x + 1/2) = floor((2 (N K - k (N - 1)) + K) / (2 K)).

    k is 1-based as in the paper: element [k - 1] is nf(k). nf(1) = N - 1 for K = N (it is
    N - (N - 1)/K rounded), nf(K) = 1: in the last update every moth spirals around the best flame.

    Returns:
      int32[K], non-increasing, values in [1, N].
    """
    n, big_k = int(num_moths), int(num_iters)
    k = np.arange(1, big_k + 1, dtype=np.int64)
    numerator = 2 * (n * big_k - k * (n - 1)) + big_k
    return (numerator // (2 * big_k)).astype(np.int32)


def standard_tau_lower(num_iters: int) -> np.ndarray:
    """Standard MFO lower bound of tau, r(k) = -1 - k / K for k = 1..K (method.md §4.1).

    k is 1-based as in the paper: element [k - 1] is r(k); r goes from -1 - 1/K down to -2, so
    the spiral tightens (tau near -2 lands a moth close to its flame) as the search proceeds.

    Returns:
      float32[K].
    """
    big_k = int(num_iters)
    k = np.arange(1, big_k + 1, dtype=np.float64)
    return (-1.0 - k / big_k).astype(np.float32)
