"""NumPy twin of `jaxstaple.core.fusion` (float64, readable): adaptive CF / PWP fusion (method.md §3)."""
from __future__ import annotations

import numpy as np

__all__ = ["raw_pwp_weight", "update_pwp_weight", "fuse"]

# Same floor as the JAX side: both scores zero means no evidence either way, weight 1/2.
_SCORE_EPS = 1e-30


def raw_pwp_weight(fmax_pwp, apce_pwp, fmax_cf, apce_cf):
    """w_pwp_raw = s_pwp / (s_pwp + s_cf), s = max(Fmax, 0) * APCE; 1/2 when both are 0."""
    s_pwp = max(float(fmax_pwp), 0.0) * float(apce_pwp)
    s_cf = max(float(fmax_cf), 0.0) * float(apce_cf)
    total = s_pwp + s_cf
    if total > _SCORE_EPS:
        return s_pwp / total
    return 0.5


def update_pwp_weight(w_prev, w_raw, *, delta=0.045):
    """w_t = (1 - delta) w_{t-1} + delta w_raw."""
    return (1.0 - delta) * float(w_prev) + delta * float(w_raw)


def fuse(response_cf, response_pwp, w_pwp):
    """(1 - w_pwp) * response_cf + w_pwp * response_pwp, float64."""
    response_cf = np.asarray(response_cf, np.float64)
    response_pwp = np.asarray(response_pwp, np.float64)
    return (1.0 - float(w_pwp)) * response_cf + float(w_pwp) * response_pwp
