"""Real-data tier: Staple on three short dev sequences must stay above a precision floor a little under
what was measured (skipped, with the reason, when ../shared/data/sequences is absent)."""
import cv2
import numpy as np
import pytest

import jaxstaple as js
from jaxstaple.datasets import load_dataset
from jaxstaple.scoring import metrics

# measured precision@20 with configs.staple() (docs/results.md): ball1 1.00, building5 0.99,
# DragonBaby 0.86. Floors leave room for float/XLA differences across machines (a few frames), but a
# tracker that drifts off any of them falls far below (they are all lost by a box that never moves).
FLOORS = {"ball1": 0.9, "building5": 0.9, "DragonBaby": 0.75}


@pytest.mark.e2e
@pytest.mark.realdata
def test_staple_precision_floor_on_dev_sequences(data_root):
    seqs, failures = load_dataset(data_root / "sequences", "folder", list(FLOORS))
    assert not failures, failures
    assert sorted(s.name for s in seqs) == sorted(FLOORS)
    for s in seqs:
        frames = [np.ascontiguousarray(cv2.imread(p)[..., ::-1]) for p in s.frame_paths]
        boxes = js.track(js.configs.staple(), frames, s.gt_xywh[0])
        score = metrics.evaluate_sequence(boxes, s.gt_xywh, s.name)
        assert score.precision >= FLOORS[s.name], f"{s.name}: precision {score.precision:.3f} < {FLOORS[s.name]}"
