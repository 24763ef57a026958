"""Named presets. Each returns a fresh `StapleConfig`; override fields with `dataclasses.replace`."""
from __future__ import annotations

from typing import Any

from .core.config import StapleConfig
from .core.features.channels import CN_GREY_HOG, HOG

__all__ = ["staple", "staple_mf", "ours", "ours_occlusion", "ours_plus", "PRESETS", "by_name"]


def staple(**overrides: Any) -> StapleConfig:
    """Staple (Bertinetto et al. 2016) with its params.txt defaults; fixed merge, no re-detection,
    models updated every frame as Staple does (its confidence R is still reported)."""
    return StapleConfig(**overrides)


# Acceptance of a re-detection (OPEN in method.md §4, settled as D14 there): a jump is taken only
# when the translation step re-run at the candidate is itself reliable and beats the current peak, after
# two unreliable frames in a row: most jumps that lost the target go, most that helped stay (the counts
# are in docs/results.md).
_VERIFIED_JUMPS = dict(redetect_verify=True, redetect_min_unreliable=2)


def staple_mf(**overrides: Any) -> StapleConfig:
    """Staple + plain MFO re-detection (method.md §6): confidence-gated, uniform initialisation over the
    search region, standard tau schedule, FHOG-only template, fixed merge factor."""
    base = dict(redetection=True, mfo_pheromone=False, mfo_gaussian_init=False, template_kind=HOG,
                **_VERIFIED_JUMPS)
    return StapleConfig(**{**base, **overrides})


# The paper's OPEN gate and update decisions, settled on half a of the 31 dev sequences (docs/results.md):
# the search follows the last reliable motion while the target is lost; the APCE / Fmax means run over
# reliable frames only (an occlusion cannot lower the reference and make the occluder look reliable);
# the models learn at a tenth of their rate while R = 0 (not frozen: appearance keeps changing).
_OURS_GATE = dict(redetect_motion_prior=True, history_reliable_only=True, unreliable_update="slow")


def ours(**overrides: Any) -> StapleConfig:
    """The paper's full tracker (method.md §6): adaptive fusion, APCE/Fmax confidence, MFO re-detection with
    trajectory-guided Gaussian initialisation and the pheromone-driven step, over the 42-dim
    CN + grey + FHOG template with its sparse update."""
    base = dict(adaptive_fusion=True, redetection=True, mfo_pheromone=True, mfo_gaussian_init=True,
                template_kind=CN_GREY_HOG, **_VERIFIED_JUMPS, **_OURS_GATE)
    return StapleConfig(**{**base, **overrides})


def ours_occlusion(**overrides: Any) -> StapleConfig:
    """`ours` with a gate tuned for full occlusions instead of the dev sequences: means over reliable
    frames only, lambda_apce 0.4 / lambda_f 0.5, and the CF, colour and scale models frozen while R = 0
    (LMCF-style). It recovers targets that vanish and reappear (tests/core/test_redetect.py) but loses
    precision on the dev sequences, where it calls many ordinary frames unreliable (docs/results.md)."""
    base = dict(history_reliable_only=True, lambda_apce=0.4, lambda_f=0.5, unreliable_update="freeze",
                freeze_scale_while_unreliable=True)
    return ours(**{**base, **overrides})


# Beyond the paper (method.md §9): `motion_search` (D17) and `redetect_motion_gate` (D18) are
# StapleConfig switches, off here and in every preset. Measured on half a of the 31 dev sequences they lose
# to `ours` (docs/results.md), so no preset adds them; set them with dataclasses.replace or an
# accuracy.py spec (`ours:motion_search=True`) to reproduce the measurement.


def ours_plus(**overrides: Any) -> StapleConfig:
    """Beyond the paper (method.md D20): `ours` with a gate that searches sooner (lambda_apce 0.4,
    lambda_f 0.5) and a jump taken only when MFO's best box beats the tracked position's template fitness by
    a clear margin (0.1; `ours` takes any improvement). The strict gate finds targets again after an
    occluder (a runner behind a pole) that `ours` follows with R = 1; the margin refuses the small gains of a
    look-alike next to a target that is still there (a neighbouring car). Chosen on half a of the 31 dev
    sequences, checked on half b (docs/results.md, "ours_plus")."""
    base = dict(lambda_apce=0.4, lambda_f=0.5, redetect_accept_margin=0.1, history_reset_after=40)
    return ours(**{**base, **overrides})


PRESETS = {"staple": staple, "staple_mf": staple_mf, "ours": ours, "ours_occlusion": ours_occlusion,
           "ours_plus": ours_plus}


def by_name(name: str, **overrides: Any) -> StapleConfig:
    """The preset called `name` (e.g. 'staple'); ValueError naming the known presets otherwise."""
    try:
        return PRESETS[name](**overrides)
    except KeyError:
        raise ValueError(f"unknown tracker {name!r}; known: {', '.join(sorted(PRESETS))}") from None
