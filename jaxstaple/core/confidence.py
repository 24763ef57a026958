"""Confidence of a response map: Fmax, APCE and the reliability test R (method.md §2).

Everything here is a pure function of arrays, jittable and vmappable; written for one response
map (any shape, reduced over all its axes) and one sequence's running history.

The history keeps running sums and a count rather than a list, so the state has a fixed shape:
mean(APCE_1..t-1) = apce_sum / count. Which frames enter the means is OPEN in method.md §2 and is the
keyword `reliable_only` of `update_history` (set it from the tracker config).
"""
from __future__ import annotations

import jax.numpy as jnp

__all__ = ["fmax", "apce", "reliability", "update_history", "reset_history"]

# APCE's denominator mean((F - Fmin)^2) is exactly 0 only for a flat map, where the numerator
# (Fmax - Fmin)^2 is 0 as well (0/0). Flooring it at a tiny positive float32 (normal, far above
# 1.2e-38) turns that case into APCE = 0, "no peak at all", below every non-flat map (whose APCE is
# >= 1 because the mean of the squares never exceeds their maximum). For real response maps
# (values ~1e-3..1) the mean is many orders above this floor, so it never biases them.
_APCE_EPS = 1e-30


def fmax(response):
    """Peak value of a response map, Fmax = max F(x, y) (method.md §2).

    Args:
      response: float[...] response map (usually float32[h, w]); reduced over all axes.
    Returns:
      float32[] scalar.
    """
    return jnp.max(jnp.asarray(response, jnp.float32))


def apce(response):
    """Average peak-to-correlation energy (Wang et al. 2017; method.md §2).

    APCE = |Fmax - Fmin|^2 / mean_{x,y}((F(x, y) - Fmin)^2). A single sharp peak on a flat floor of
    n pixels gives n; a flat map gives 0 (safe denominator, see `_APCE_EPS`); noisy maps give small
    values (a few). Invariant to adding a constant to, or scaling, the map.

    Args:
      response: float[...] response map (usually float32[h, w]); reduced over all axes.
    Returns:
      float32[] scalar, >= 1 for any non-flat map, 0 for a flat one.
    """
    response = jnp.asarray(response, jnp.float32)
    peak, floor = jnp.max(response), jnp.min(response)
    energy = jnp.mean(jnp.square(response - floor))
    return jnp.square(peak - floor) / jnp.maximum(energy, _APCE_EPS)


def reliability(apce_t, fmax_t, apce_sum, fmax_sum, count, lambda_apce, lambda_f):
    """Reliability R of the current CF result (method.md §2); True (R = 1) means reliable.

    R = APCE_t > lambda_apce * mean(APCE history) and Fmax_t > lambda_f * mean(Fmax history),
    both strict, with mean = sum / count. With an empty history (count == 0, the first tracked
    frame) there is nothing to compare with, so the result is reliable.

    Args:
      apce_t, fmax_t: float32[] APCE and Fmax of the current CF response.
      apce_sum, fmax_sum: float32[] running sums of the history (see `update_history`).
      count: int32[] number of frames in the history.
      lambda_apce, lambda_f: float32[] thresholds (OPEN in the paper; from the config).
    Returns:
      bool[] scalar.
    """
    count = jnp.asarray(count, jnp.int32)
    # count == 0 would divide by zero; the where below discards that branch, the max only keeps
    # the discarded value finite (and its gradient NaN-free).
    denom = jnp.maximum(count, 1).astype(jnp.float32)
    apce_ok = apce_t > lambda_apce * (apce_sum / denom)
    fmax_ok = fmax_t > lambda_f * (fmax_sum / denom)
    return jnp.where(count > 0, apce_ok & fmax_ok, True)


def update_history(apce_sum, fmax_sum, count, apce_t, fmax_t, reliable, *, reliable_only: bool):
    """Add the current frame to the APCE / Fmax history used by `reliability` (method.md §2).

    OPEN choice of method.md §2, made by the caller through `reliable_only` (a static Python bool, so it
    selects code, not a traced branch; no default on purpose: the choice must be visible in the
    tracker config):
      False: means over all past frames, the paper's literal mean(APCE_1..t-1).
      True: means over reliable frames only (LMCF style): an occlusion then cannot drag the
        reference down and make later poor frames look reliable; the price is a history frozen
        for as long as the tracker stays unreliable (`reset_history` bounds how long).

    Args:
      apce_sum, fmax_sum: float32[] running sums; count: int32[] frames summed so far.
      apce_t, fmax_t: float32[] the current frame's APCE and Fmax.
      reliable: bool[] R of the current frame (ignored when reliable_only is False).
    Returns:
      (apce_sum, fmax_sum, count): float32[], float32[], int32[].
    """
    apce_sum = jnp.asarray(apce_sum, jnp.float32)
    fmax_sum = jnp.asarray(fmax_sum, jnp.float32)
    count = jnp.asarray(count, jnp.int32)
    if reliable_only:
        take = jnp.asarray(reliable, jnp.bool_)
    else:
        take = jnp.ones((), jnp.bool_)
    return (
        jnp.where(take, apce_sum + apce_t, apce_sum),
        jnp.where(take, fmax_sum + fmax_t, fmax_sum),
        count + take.astype(jnp.int32),
    )


def reset_history(apce_sum, fmax_sum, count, unreliable_run, reset_after):
    """The history emptied once `unreliable_run` (int32[], this frame included) reaches `reset_after`
    (int32[], `history_reset_after`; 0 = never): the next frame is then reliable by definition
    (`reliability` with count 0) and the reference is rebuilt from it on. Returns the triple as given
    or (0, 0, 0)."""
    reset = (jnp.asarray(reset_after) > 0) & (jnp.asarray(unreliable_run) >= reset_after)
    return (jnp.where(reset, jnp.float32(0), jnp.asarray(apce_sum, jnp.float32)),
            jnp.where(reset, jnp.float32(0), jnp.asarray(fmax_sum, jnp.float32)),
            jnp.where(reset, jnp.int32(0), jnp.asarray(count, jnp.int32)))
