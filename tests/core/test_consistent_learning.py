"""consistent_learning (method.md D21): which frames learn at the full rate, on the host (the twin
and the JAX function on hand-made states, no tracker compile). Parity with the twin: tests/reference/test_parity_core.py
(the learns_normally cases and test_end_to_end_consistent_learning)."""
import numpy as np
import pytest

from jaxstaple import configs
from jaxstaple.core import tracker
from jaxstaple.reference import tracker as rtracker

F32 = np.float32


def _inputs(reliable, apce, accepted=False, usable=True, **config):
    # reference: mean APCE 30, mean Fmax 0.4 over 40 frames; this frame Fmax 0.25 (ours_plus's gate 0.4 / 0.5
    # asks APCE > 12, Fmax > 0.2; the learning ratios 0.2 / 0.3 ask APCE > 6, Fmax > 0.12)
    fields = lambda cls, **f: cls(**{**{k: F32(0.0) for k in cls._fields}, **f})
    state = fields(rtracker.TrackerState, apce_sum=F32(1200.0), fmax_sum=F32(16.0), history_count=np.int32(40))
    located = fields(rtracker.Located, reliable=np.bool_(reliable), apce=F32(apce), fmax=F32(0.25),
                     usable=np.bool_(usable), redetect_accepted=np.bool_(accepted))
    return configs.ours_plus(**config), state, located


@pytest.mark.parametrize("impl", [tracker.learns_normally, rtracker.learns_normally], ids=["jax", "twin"])
@pytest.mark.parametrize("case, expected", [
    (dict(reliable=True, apce=40.0), True),                    # R = 1: always the full rate
    (dict(reliable=False, apce=9.0), True),                    # the search gate fails, the learning test passes
    (dict(reliable=False, apce=4.0), False),                   # both fail: slow, as ours_plus
    (dict(reliable=False, apce=9.0, accepted=True), False),    # a jump was taken: the new place is not learned fast
    (dict(reliable=False, apce=9.0, usable=False), False),     # a frame without texture
    (dict(reliable=False, apce=9.0, consistent_learning=False), False),   # the switch off: R, as before
    (dict(reliable=False, apce=9.0, learn_lambda_apce=0.4, learn_lambda_f=0.5), False),   # ratios = the gate's
], ids=["reliable", "steady", "not-steady", "jumped", "unusable", "off", "ratios-as-gate"])
def test_which_frames_learn_at_the_full_rate(impl, case, expected):
    case = dict(case)
    config = {"consistent_learning": case.pop("consistent_learning", True)}
    config.update({k: case.pop(k) for k in ("learn_lambda_apce", "learn_lambda_f") if k in case})
    assert bool(impl(*_inputs(**case, **config))) is expected


def test_no_preset_turns_it_on():
    for name in configs.PRESETS:
        assert configs.by_name(name).consistent_learning is False, name
