"""geometry="bucketed": Staple's own patch shapes for the box's aspect bucket, one compiled program per
bucket, through js.track and through the batched scheduler of `jaxstaple eval`."""
from __future__ import annotations

import math

import numpy as np
import pytest
from _fixtures import EVAL_BATCH_SIZE
from _fixtures import SMALL_64_BUCKETED as SMALL

import jaxstaple as js
from jaxstaple import batch
from jaxstaple.core.geometry import aspect_bucket, bucketed_geometry, exact_geometry, geometry_for
from jaxstaple.io.synthetic import make_sequence


def test_bucket_index_follows_log_aspect():
    cfg = js.configs.staple(**SMALL)
    r = cfg.aspect_bucket_ratio
    assert aspect_bucket(cfg, (0, 0, 40, 40)) == 0
    assert aspect_bucket(cfg, (0, 0, 40, 40 * r)) == 1
    assert aspect_bucket(cfg, (0, 0, 40 * r * r, 40)) == -2
    # half a step either side rounds to the nearest bucket
    assert aspect_bucket(cfg, (0, 0, 40, 40 * r ** 0.49)) == 0
    assert aspect_bucket(cfg, (0, 0, 40, 40 * r ** 0.51)) == 1


def test_same_bucket_same_geometry_and_staple_shapes():
    cfg = js.configs.staple(**SMALL)
    a = bucketed_geometry(cfg, (5, 5, 30, 61))         # h/w 2.03
    b = bucketed_geometry(cfg, (90, 12, 20, 42))       # h/w 2.10, another size and place
    assert a == b
    # the bucket's shapes are Staple's for a box of the bucket's aspect (2^(4/4) = 2)
    assert a == exact_geometry(cfg, (0, 0, 100 / math.sqrt(2), 100 * math.sqrt(2)), (10_000, 10_000))
    assert a.norm_bg_hw[0] > a.norm_bg_hw[1]          # a tall target keeps a tall patch
    assert bucketed_geometry(cfg, (0, 0, 40, 40)) != a
    assert geometry_for(cfg, (5, 5, 30, 61), (120, 160)) == a


@pytest.mark.parametrize("make", ["exact", "fixed"])
def test_search_padding_sets_the_search_radius(make):
    """search_padding p: bg = t + p * avg_dim around the target, so the normalised target is what is left of the
    patch, and the search radius (half the patch minus the target) grows with p. The radius is checked against
    the target measured in the patch (t times the patch's own pixels-per-px factor, 1 px for the rounding of
    the patch to whole cells), not against the geometry's inverted formula."""
    box = (0.0, 0.0, 40.0, 30.0)                              # w 40, h 30
    radii = []
    for pad in (0.5, 1.0, 2.0, 3.0):
        cfg = js.configs.staple(search_padding=pad, geometry=make)
        g = exact_geometry(cfg, box, (10_000, 10_000)) if make == "exact" else geometry_for(cfg)
        if make == "exact":
            t = np.array([30.0, 40.0])
            bg = np.floor(t + pad * t.mean() + 0.5)
            bg -= (bg - t) % 2
            norm_t = t * np.asarray(g.norm_bg_hw) / bg
        else:                                                 # a square target filling 1 / (1 + p) of the side
            norm_t = np.asarray(g.norm_bg_hw) / (1.0 + pad)
        radius = (g.norm_delta_hw[0] - 1) // 2
        assert g.norm_delta_hw[0] == g.norm_delta_hw[1] and g.norm_delta_hw[0] % 2 == 1
        assert abs(radius - np.min((np.asarray(g.norm_bg_hw) - norm_t) / 2)) <= 1.0, (pad, g, norm_t)
        radii.append(radius / np.sqrt(np.prod(norm_t)))       # in target sizes
    assert all(a < b for a, b in zip(radii, radii[1:])), radii
    # Staple's padding of 1 searches about 0.6 target sizes each way (the patch is 2x the target), 3 about 1.5
    assert 0.45 < radii[1] < 0.65 and radii[3] > 1.4, radii


def test_search_padding_is_checked():
    with pytest.raises(ValueError, match="search_padding must be > 0"):
        js.configs.staple(search_padding=0.0)
    assert js.configs.staple().search_padding == 1.0          # Staple's own background area


@pytest.fixture(scope="module")
def sequences():
    # two boxes in the square bucket, one taller box (h/w 1.25, bucket 1): two buckets, two programs. Buckets
    # 0 and 1 on 96 x 128 frames in EVAL_BATCH_SIZE lanes: the lane programs of the eval tests
    # (tests/run/test_evaluation.py, tests/scoring/test_export.py) and the tracker tests' bucket-1 programs
    # (tests/api, tests/core/test_tracker.py), read back from the JAX cache
    return [make_sequence(10, (96, 128), (20, 20), seed=31, speed=1.5),
            make_sequence(8, (96, 128), (18, 19), seed=32, speed=1.0),
            make_sequence(9, (96, 128), (20, 16), seed=33, speed=1.5)]


def test_scheduler_runs_one_program_per_bucket_and_matches_track(sequences):
    cfg = js.configs.staple(**SMALL)
    sch = batch.GeometryScheduler(cfg, batch_size=EVAL_BATCH_SIZE, canvas_hw=(96, 128))
    jobs = [batch.Job(f"s{i}", iter(s.frames), (96, 128), s.boxes_xywh[0], len(s.frames))
            for i, s in enumerate(sequences)]
    results = {r.job.name: r for r in sch.run(jobs)}
    assert sorted({aspect_bucket(cfg, s.boxes_xywh[0]) for s in sequences}) == [0, 1]
    assert sch.num_programs == 2
    assert sch.stats.calls < sum(len(s.frames) for s in sequences)     # the two square boxes shared calls
    for i, s in enumerate(sequences):
        assert results[f"s{i}"].error is None
        alone = js.track(cfg, s.frames, s.boxes_xywh[0])
        # the same program on the same frames; only the canvas padding differs (none here), so the boxes
        # agree to float32 rounding of a few steps (1e-3 px)
        np.testing.assert_allclose(results[f"s{i}"].boxes_xywh, alone, atol=1e-3)


def test_scheduler_reports_a_bad_box_as_that_jobs_error(sequences):
    cfg = js.configs.staple(**SMALL)
    sch = batch.GeometryScheduler(cfg, batch_size=2, canvas_hw=(96, 128))
    s = sequences[0]
    jobs = [batch.Job("bad", iter(s.frames), (96, 128), (10, 10, 0, 5), len(s.frames)),
            batch.Job("good", iter(s.frames), (96, 128), s.boxes_xywh[0], len(s.frames))]
    results = {r.job.name: r for r in sch.run(jobs)}
    assert results["bad"].error and "initial box" in results["bad"].error
    assert results["good"].error is None


def test_warm_up_compiles_every_bucket_of_the_run(sequences):
    cfg = js.configs.staple(**SMALL)
    sch = batch.GeometryScheduler(cfg, batch_size=1, canvas_hw=(96, 128))
    sch.warm_up([(s.boxes_xywh[0], (96, 128)) for s in sequences] + [((10, 10, 0, 5), (96, 128))])
    assert sch.num_programs == 2                       # the bad box is left to fail with its job
    jobs = [batch.Job(f"s{i}", iter(s.frames), (96, 128), s.boxes_xywh[0], len(s.frames))
            for i, s in enumerate(sequences)]
    assert all(r.error is None for r in sch.run(jobs))
    assert sch.num_programs == 2                       # nothing new compiled during the run
