"""NumPy twin of `jaxstaple.core.confidence` (float64, readable): Fmax, APCE, reliability R (method.md §2)."""
from __future__ import annotations

import numpy as np

__all__ = ["fmax", "apce", "reliability", "update_history", "reset_history"]

# Same floor as the JAX side: only a flat map has a zero denominator, and it then has a zero
# numerator too; flooring gives APCE = 0 for it instead of 0/0.
_APCE_EPS = 1e-30


def fmax(response):
    """Peak value of a response map, Fmax = max F (method.md §2). float64 scalar."""
    return float(np.max(np.asarray(response, np.float64)))


def apce(response):
    """APCE = |Fmax - Fmin|^2 / mean((F - Fmin)^2) (method.md §2); 0 for a flat map. float64 scalar."""
    response = np.asarray(response, np.float64)
    peak = response.max()
    floor = response.min()
    energy = np.mean((response - floor) ** 2)
    return float((peak - floor) ** 2 / max(energy, _APCE_EPS))


def reliability(apce_t, fmax_t, apce_sum, fmax_sum, count, lambda_apce, lambda_f):
    """R = 1 (True) if APCE_t > lambda_apce * mean APCE and Fmax_t > lambda_f * mean Fmax (method.md §2).

    An empty history (count == 0) is reliable.
    """
    count = int(count)
    if count == 0:
        return True
    mean_apce = float(apce_sum) / count
    mean_fmax = float(fmax_sum) / count
    return bool(float(apce_t) > lambda_apce * mean_apce and float(fmax_t) > lambda_f * mean_fmax)


def update_history(apce_sum, fmax_sum, count, apce_t, fmax_t, reliable, *, reliable_only: bool):
    """Add the current frame to the history: always, or only when reliable (reliable_only=True).

    Returns (apce_sum, fmax_sum, count) as (float, float, int).
    """
    if reliable_only and not bool(reliable):
        return float(apce_sum), float(fmax_sum), int(count)
    return float(apce_sum) + float(apce_t), float(fmax_sum) + float(fmax_t), int(count) + 1


def reset_history(apce_sum, fmax_sum, count, unreliable_run, reset_after):
    """(0.0, 0.0, 0) once unreliable_run (this frame included) reaches reset_after > 0; else as given."""
    if int(reset_after) > 0 and int(unreliable_run) >= int(reset_after):
        return 0.0, 0.0, 0
    return float(apce_sum), float(fmax_sum), int(count)
