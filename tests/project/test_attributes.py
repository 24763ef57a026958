"""experiments/attributes.py: the attributes derived from ground truth (UAV123's definitions) and the
per-attribute table of an accuracy record; bad records are refused with a one-line error."""
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

EXPERIMENTS = pathlib.Path(__file__).resolve().parents[2] / "experiments"


@pytest.fixture
def attributes(monkeypatch):
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    import attributes
    return attributes


def _still(n=10, box=(10.0, 10.0, 30.0, 30.0)):
    return np.tile(np.array(box), (n, 1))


def test_derived_attributes_follow_uav123s_definitions(attributes):
    assert attributes.derived_attributes(_still()) == set()               # 900 px, still, constant size
    fast = _still()
    fast[5:, 0] += 21.0                                                   # one jump of 21 px > 20
    assert attributes.derived_attributes(fast) == {"FM*"}
    slow = _still()
    slow[5:, 0] += 20.0                                                   # exactly 20: not fast
    assert attributes.derived_attributes(slow) == set()
    grown = _still()
    grown[7:, 2:] = 43.0                                                  # area 1849 / 900 = 2.05 > 2
    assert attributes.derived_attributes(grown) == {"SV*"}
    small = _still(box=(0.0, 0.0, 19.0, 21.0))                            # 399 px < 400
    assert attributes.derived_attributes(small) == {"LR*"}
    hidden = fast.copy()
    hidden[5] = np.nan                                                    # the jump straddles a NaN row:
    assert attributes.derived_attributes(hidden) == set()                 # no consecutive pair shows it


def _record():
    per = {"a": (1.0, 0.8), "b": (0.0, 0.1), "c": (0.5, 0.4)}
    trackers = [{"label": lb, "per_sequence": {n: {"precision": p * k, "auc": a * k} for n, (p, a) in per.items()}}
                for lb, k in (("x", 1.0), ("y", 0.5))]
    return {"kind": "accuracy", "sequences": [{"name": n} for n in per], "trackers": trackers}


def test_table_means_over_the_sequences_with_each_attribute(attributes):
    table = attributes.attribute_table(_record(), {"a": {"FM*"}, "b": {"FM*", "OCC"}, "c": set()}, ["x", "y"])
    rows = {r[0]: r[1:] for r in table["rows"]}
    assert rows["all"] == [3, pytest.approx(0.5), pytest.approx(1.3 / 3), pytest.approx(0.25), pytest.approx(1.3 / 6)]
    assert rows["fast motion (FM*)"] == [2, 0.5, pytest.approx(0.45), 0.25, pytest.approx(0.225)]
    assert rows["occlusion (OCC, POC, FOC)"][0] == 1
    assert "low resolution (LR*)" not in rows                             # no sequence: no row
    with pytest.raises(SystemExit, match="no tracker z"):
        attributes.attribute_table(_record(), {}, ["x", "z"])


def test_a_record_of_another_kind_is_refused(tmp_path):
    path = tmp_path / "speed.json"
    path.write_text(json.dumps({"kind": "bench_speed"}))
    done = subprocess.run([sys.executable, str(EXPERIMENTS / "attributes.py"), str(path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2 and "not an accuracy.py --json record" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
