"""Adaptive fusion of the CF and colour-histogram (PWP) responses (method.md §3).

Replaces Staple's fixed merge_factor = 0.3: the PWP weight follows the relative confidence
(Fmax * APCE) of the two responses, smoothed over time with rate delta = 0.045. The start value
w_pwp_0 = 0.3 (Staple's merge_factor) belongs to the tracker config / state initialiser.
"""
from __future__ import annotations

import jax.numpy as jnp
import optax

__all__ = ["raw_pwp_weight", "update_pwp_weight", "fuse"]

# Both confidence scores are zero only when both maps are flat (APCE = 0) or have no positive peak;
# below this floor there is no evidence for either learner and the raw weight is set to 1/2.
_SCORE_EPS = 1e-30


def raw_pwp_weight(fmax_pwp, apce_pwp, fmax_cf, apce_cf):
    """Instantaneous PWP weight from the two confidences (method.md §3).

    w_pwp_raw = s_pwp / (s_pwp + s_cf) with s = max(Fmax, 0) * APCE. The clamp at 0 is a guard
    the paper does not need for well-formed maps (PWP likelihoods are >= 0 and a CF peak is
    positive whenever the filter responds at all): a negative peak means no confidence, and the
    clamp keeps the weight inside [0, 1]. When both scores are 0 (both maps flat), 1/2.

    Args: float32[] scalars (APCE >= 0 by construction).
    Returns: float32[] in [0, 1].
    """
    s_pwp = jnp.maximum(jnp.asarray(fmax_pwp, jnp.float32), 0.0) * apce_pwp
    s_cf = jnp.maximum(jnp.asarray(fmax_cf, jnp.float32), 0.0) * apce_cf
    total = s_pwp + s_cf
    return jnp.where(total > _SCORE_EPS, s_pwp / jnp.maximum(total, _SCORE_EPS), 0.5)


def update_pwp_weight(w_prev, w_raw, *, delta=0.045):
    """Smoothed PWP weight w_t = (1 - delta) w_{t-1} + delta w_raw (method.md §3); w_cf = 1 - w_t.

    Args: w_prev, w_raw float32[] in [0, 1]; delta the learning rate (the paper: 0.045).
    Returns: float32[] in [0, 1] (a convex combination of the two; `optax.incremental_update`).
    """
    return optax.incremental_update(jnp.asarray(w_raw, jnp.float32), jnp.asarray(w_prev, jnp.float32), delta)


def fuse(response_cf, response_pwp, w_pwp):
    """Fused response (1 - w_pwp) * response_cf + w_pwp * response_pwp (method.md §3).

    Args:
      response_cf, response_pwp: float32[h, w] (any equal shapes) on the same grid.
      w_pwp: float32[] the current PWP weight.
    Returns: float32[h, w].
    """
    w_pwp = jnp.asarray(w_pwp, jnp.float32)
    response_cf = jnp.asarray(response_cf, jnp.float32)
    response_pwp = jnp.asarray(response_pwp, jnp.float32)
    return (1.0 - w_pwp) * response_cf + w_pwp * response_pwp
