"""OPE metrics against independent brute-force implementations, and their edge cases."""
from __future__ import annotations

import math

import numpy as np
import pytest

from jaxstaple.scoring import metrics

# ----------------------------------------------------------------------------- brute force


def iou_by_pixels(a, b, grid=80) -> float:
    """IoU of integer boxes by counting the pixels each covers on a grid (pixel i spans [i, i+1))."""
    ma = np.zeros((grid, grid), dtype=bool)
    mb = np.zeros((grid, grid), dtype=bool)
    x, y, w, h = (int(v) for v in a)
    ma[y:y + h, x:x + w] = True
    x, y, w, h = (int(v) for v in b)
    mb[y:y + h, x:x + w] = True
    union = int((ma | mb).sum())
    return 0.0 if union == 0 else int((ma & mb).sum()) / union


def center_error_by_loop(pred, gt) -> list[float]:
    out = []
    for p, g in zip(pred, gt):
        px, py = p[0] + p[2] / 2.0, p[1] + p[3] / 2.0
        gx, gy = g[0] + g[2] / 2.0, g[1] + g[3] / 2.0
        out.append(math.hypot(px - gx, py - gy))
    return out


def precision_by_loop(errors, thresholds) -> list[float]:
    return [sum(1 for e in errors if e <= t) / len(errors) for t in thresholds]


def success_by_loop(ious, thresholds) -> list[float]:
    return [sum(1 for o in ious if o > t) / len(ious) for t in thresholds]


def random_int_boxes(rng, n, lo=0, hi=40, max_size=30, min_size=0):
    xy = rng.integers(lo, hi, size=(n, 2))
    wh = rng.integers(min_size, max_size + 1, size=(n, 2))
    return np.concatenate([xy, wh], axis=1).astype(np.float64)


# ----------------------------------------------------------------------------- IoU and centre error


def test_thresholds():
    assert metrics.PRECISION_THRESHOLDS.shape == (51,)
    np.testing.assert_array_equal(metrics.PRECISION_THRESHOLDS, np.arange(51))
    np.testing.assert_array_equal(metrics.SUCCESS_THRESHOLDS, np.linspace(0, 1, 21))


def test_iou_matches_pixel_counting():
    rng = np.random.default_rng(1)
    pred = random_int_boxes(rng, 400)
    gt = random_int_boxes(rng, 400, min_size=1)
    got = metrics.iou(pred, gt)
    want = [iou_by_pixels(p, g) for p, g in zip(pred, gt)]
    # integer boxes: both sides are ratios of the same integers, equal up to one rounding of the division
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert (np.asarray(want) > 0).sum() > 100  # the case table really exercises overlaps


def test_iou_continuous_half_pixel_boxes_scale_invariant():
    rng = np.random.default_rng(2)
    pred = random_int_boxes(rng, 200, hi=30, max_size=24)
    gt = random_int_boxes(rng, 200, hi=30, max_size=24, min_size=1)
    # boxes on a half-pixel lattice have the IoU of their doubled integer twins (IoU is scale invariant)
    got = metrics.iou(pred / 2.0, gt / 2.0)
    want = [iou_by_pixels(p, g) for p, g in zip(pred, gt)]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)  # halving is exact in binary floating point


def test_center_error_matches_loop():
    rng = np.random.default_rng(3)
    pred = rng.uniform(-20, 300, size=(300, 4))
    gt = rng.uniform(0, 300, size=(300, 4))
    # same formula evaluated in a different order: a few ulps of a number up to ~500
    np.testing.assert_allclose(metrics.center_error(pred, gt), center_error_by_loop(pred, gt), rtol=1e-12, atol=1e-9)


def test_iou_edge_cases():
    gt = np.array([[10.0, 10.0, 20.0, 10.0]] * 6)
    pred = np.array([
        [40.0, 40.0, 5.0, 5.0],     # no overlap
        [10.0, 10.0, 20.0, 10.0],   # identical
        [15.0, 12.0, 0.0, 0.0],     # zero-area prediction inside the target
        [30.0, 10.0, 20.0, 10.0],   # touching edge: no area in common
        [10.0, 10.0, 10.0, 10.0],   # half of the target
        [np.nan] * 4,               # tracker gave no box
    ])
    np.testing.assert_array_equal(metrics.iou(pred, gt), [0.0, 1.0, 0.0, 0.0, 0.5, 0.0])
    both_empty = metrics.iou([[1.0, 1.0, 0.0, 0.0]], [[1.0, 1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(both_empty, [0.0])
    err = metrics.center_error(pred, gt)
    assert err[1] == 0.0 and err[5] == np.inf
    np.testing.assert_allclose(err[4], 5.0, rtol=0, atol=1e-12)  # centres (15, 15) and (20, 15)


def test_nan_ground_truth_is_left_out():
    gt = np.array([[0.0, 0.0, 10.0, 10.0], [np.nan] * 4, [0.0, 0.0, 10.0, 10.0]])
    pred = np.array([[0.0, 0.0, 10.0, 10.0], [500.0, 500.0, 1.0, 1.0], [100.0, 100.0, 10.0, 10.0]])
    assert np.isnan(metrics.iou(pred, gt)[1]) and np.isnan(metrics.center_error(pred, gt)[1])
    np.testing.assert_array_equal(metrics.valid_frames(gt), [True, False, True])
    prec = metrics.precision_curve(pred, gt)
    succ = metrics.success_curve(pred, gt)
    np.testing.assert_array_equal(prec, np.full(51, 0.5))  # one hit, one miss among the 2 valid frames
    np.testing.assert_array_equal(succ, [0.5] * 20 + [0.0])  # IoU 1 passes every threshold except "> 1"
    score = metrics.evaluate_sequence(pred, gt, "s")
    assert (score.num_frames, score.num_valid) == (3, 2)
    assert score.precision == 0.5 and score.auc == pytest.approx(10 / 21, abs=1e-15)  # mean of 21 values


def test_all_nan_ground_truth():
    gt = np.full((4, 4), np.nan)
    pred = np.zeros((4, 4))
    score = metrics.evaluate_sequence(pred, gt, "gone")
    assert score.num_valid == 0
    assert np.isnan(score.precision_curve).all() and np.isnan(score.success_curve).all()
    good = metrics.evaluate_sequence(np.ones((2, 4)), np.ones((2, 4)), "ok")
    summary = metrics.summarize([score, good])
    assert summary.num_sequences == 1  # the all-NaN sequence is left out of the mean
    np.testing.assert_array_equal(summary.success_curve, good.success_curve)
    assert metrics.summarize([score]).num_sequences == 0 and np.isnan(metrics.summarize([score]).auc)


# ----------------------------------------------------------------------------- curves


def test_curves_match_brute_force():
    rng = np.random.default_rng(4)
    gt = random_int_boxes(rng, 150, min_size=4)
    pred = gt + rng.integers(-25, 26, size=gt.shape)
    pred[:, 2:] = np.maximum(pred[:, 2:], 0)
    gt[::17] = np.nan
    valid = ~np.isnan(gt).any(axis=1)
    errors = center_error_by_loop(pred[valid], gt[valid])
    shift = np.array([30.0, 30.0, 0.0, 0.0])  # predictions reach x = -25: move both onto the grid
    ious = [iou_by_pixels(p + shift, g + shift, grid=120) for p, g in zip(pred[valid], gt[valid])]
    want_prec = precision_by_loop(errors, range(51))
    want_succ = success_by_loop(ious, np.linspace(0, 1, 21))
    # fractions k/n of the same counts: exact unless an error or IoU sits within rounding of a threshold
    np.testing.assert_allclose(metrics.precision_curve(pred, gt), want_prec, rtol=0, atol=1e-12)
    np.testing.assert_allclose(metrics.success_curve(pred, gt), want_succ, rtol=0, atol=1e-12)
    score = metrics.evaluate_sequence(pred, gt)
    assert score.precision == pytest.approx(want_prec[20], abs=1e-12)  # same count / same n
    assert score.auc == pytest.approx(sum(want_succ) / 21, abs=1e-12)  # mean of 21 fractions


def test_precision_counts_threshold_inclusively():
    gt = np.array([[0.0, 0.0, 2.0, 2.0]] * 3)
    pred = gt + np.array([[20.0, 0, 0, 0], [20.5, 0, 0, 0], [0, 0, 0, 0]])
    curve = metrics.precision_curve(pred, gt)
    assert curve[20] == pytest.approx(2 / 3, abs=1e-15)  # error exactly 20 px counts (<= 20)
    assert curve[19] == pytest.approx(1 / 3, abs=1e-15)  # a count over 3: exact up to the one division


def test_summary_and_attributes_are_means_over_sequences():
    rng = np.random.default_rng(5)
    scores = []
    for i, n in enumerate((5, 40, 13)):
        gt = random_int_boxes(rng, n, min_size=3)
        pred = gt + rng.normal(0, 6, size=gt.shape)
        scores.append(metrics.evaluate_sequence(pred, gt, f"s{i}"))
    overall = metrics.summarize(scores)
    # each sequence weighs the same whatever its length: the plain mean of per-sequence numbers
    assert overall.precision == pytest.approx(np.mean([s.precision for s in scores]), abs=1e-12)
    assert overall.auc == pytest.approx(np.mean([s.auc for s in scores]), abs=1e-12)
    attrs = {"s0": ("SV", "FM"), "s1": ("FM",), "s2": ()}
    per = metrics.per_attribute(scores, attrs)
    assert list(per) == ["FM", "SV"]
    assert per["FM"].num_sequences == 2 and per["SV"].num_sequences == 1
    assert per["FM"].auc == pytest.approx((scores[0].auc + scores[1].auc) / 2, abs=1e-12)  # mean of two
    np.testing.assert_array_equal(per["SV"].precision_curve, scores[0].precision_curve)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="differ in shape"):
        metrics.iou(np.zeros((3, 4)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="4 values"):
        metrics.center_error(np.zeros((3, 3)), np.zeros((3, 3)))


@pytest.mark.realdata
def test_static_box_reference_point(data_root):
    """method.md §7: a box that never moves scores 0.101 / 0.083 on the 10 real sequences."""
    from jaxstaple.datasets import load_dataset

    seqs, fails = load_dataset(data_root / "sequences")
    assert not fails
    scores = [metrics.evaluate_sequence(np.repeat(s.gt_xywh[:1], s.num_frames, axis=0), s.gt_xywh, s.name)
              for s in seqs]
    overall = metrics.summarize(scores)
    assert overall.num_sequences == 10
    assert round(overall.precision, 3) == 0.101  # method.md §7 quotes three decimals
    assert round(overall.auc, 3) == 0.083


# ----------------------------------------------------------------------------- benchmark metrics


def _hand_case():
    """gt 10 x 20 at the origin (centre (5, 10)); frame 4's ground truth is NaN (left out)."""
    gt = np.array([[0.0, 0.0, 10.0, 20.0]] * 4 + [[np.nan] * 4])
    pred = np.array([[0.0, 0.0, 10.0, 20.0],      # error 0, IoU 1
                     [2.0, 0.0, 10.0, 20.0],      # dx 2 = 0.2 widths; IoU 160 / 240 = 2/3
                     [0.0, 10.0, 10.0, 20.0],     # dy 10 = 0.5 heights; IoU 100 / 300 = 1/3
                     [np.nan] * 4,                # no box: a miss (infinite error, IoU 0)
                     [0.0, 0.0, 10.0, 20.0]])
    return pred, gt


def test_normalized_precision_hand_computed():
    pred, gt = _hand_case()
    err = metrics.normalized_center_error(pred, gt)
    np.testing.assert_array_equal(err[:4], [0.0, 0.2, 0.5, np.inf])
    assert np.isnan(err[4])
    np.testing.assert_array_equal(metrics.NORM_PRECISION_THRESHOLDS, np.arange(51) / 100)
    curve = metrics.norm_precision_curve(pred, gt)
    # <= t counts: 1 of 4 below 0.2, 2 of 4 from 0.2 (inclusive) on, 3 of 4 at 0.5
    np.testing.assert_array_equal(curve, [0.25] * 20 + [0.5] * 30 + [0.75])
    assert metrics.norm_precision_at(curve) == 0.5
    assert metrics.norm_precision_at(curve, 0.5) == 0.75
    assert metrics.norm_precision_auc(curve) == pytest.approx((20 * 0.25 + 30 * 0.5 + 0.75) / 51, abs=1e-15)
    with pytest.raises(ValueError, match="0, 0.01"):
        metrics.norm_precision_at(curve, 0.205)
    score = metrics.evaluate_sequence(pred, gt, "hand")
    assert score.norm_precision == 0.5
    assert score.norm_precision_auc == pytest.approx(20.75 / 51, abs=1e-15)


def test_ao_and_success_rates_hand_computed():
    pred, gt = _hand_case()
    # IoUs of the 4 valid frames: 1, 2/3, 1/3, 0
    assert metrics.average_overlap(pred, gt) == pytest.approx(0.5, abs=1e-15)
    assert metrics.success_rate(pred, gt, 0.5) == 0.5       # 1 and 2/3 exceed 0.5
    assert metrics.success_rate(pred, gt, 0.75) == 0.25     # only 1 exceeds 0.75
    score = metrics.evaluate_sequence(pred, gt, "hand")
    assert (score.ao, score.sr50, score.sr75) == (pytest.approx(0.5, abs=1e-15), 0.5, 0.25)
    # SR@0.5 is the success curve at 0.5 (both count IoU > t)
    assert score.sr50 == score.success_curve[10]
    # got10k leaves the initial frame out: IoUs 2/3, 1/3, 0
    first_out = metrics.evaluate_sequence(pred, gt, "hand", exclude_first_frame=True)
    assert first_out.num_frames == 5 and first_out.num_valid == 3
    assert first_out.ao == pytest.approx(1 / 3, abs=1e-15)
    assert first_out.sr50 == pytest.approx(1 / 3, abs=1e-15) and first_out.sr75 == 0.0


def test_summary_means_and_pooled_values():
    pred, gt = _hand_case()
    a = metrics.evaluate_sequence(pred, gt, "a")                          # 4 valid frames, AO 0.5
    b = metrics.evaluate_sequence(np.ones((1, 4)), np.ones((1, 4)), "b")  # 1 frame, IoU 1
    gone = metrics.evaluate_sequence(np.zeros((2, 4)), np.full((2, 4), np.nan), "gone")
    assert np.isnan(gone.ao) and np.isnan(gone.norm_precision)
    s = metrics.summarize([a, b, gone])
    assert s.num_sequences == 2 and s.num_valid_frames == 5
    assert s.ao == pytest.approx(0.75, abs=1e-15)                     # (0.5 + 1) / 2: sequences weigh the same
    assert s.ao_pooled == pytest.approx((4 * 0.5 + 1.0) / 5, abs=1e-15)   # frames weigh the same
    assert s.sr50 == pytest.approx(0.75) and s.sr50_pooled == pytest.approx(3 / 5)
    assert s.sr75 == pytest.approx((0.25 + 1) / 2) and s.sr75_pooled == pytest.approx(2 / 5)
    np.testing.assert_allclose(s.norm_precision_curve, (a.norm_precision_curve + b.norm_precision_curve) / 2)
    assert s.norm_precision == pytest.approx((0.5 + 1.0) / 2)
    empty = metrics.summarize([gone])
    assert np.isnan(empty.ao) and np.isnan(empty.norm_precision) and empty.num_valid_frames == 0
    # a score built by hand without the new fields still summarises (the old fields only)
    old = metrics.SequenceScore("old", 3, 3, a.precision_curve, a.success_curve)
    assert np.isnan(old.norm_precision) and metrics.summarize([old]).norm_precision_curve is None


def test_normalized_error_definition_brute_force_and_scale_invariance():
    rng = np.random.default_rng(11)
    gt = random_int_boxes(rng, 200, min_size=1).astype(float)
    pred = gt + rng.normal(0, 5, size=gt.shape)
    want = []
    for p, g in zip(pred, gt):
        pcx, pcy = p[0] + p[2] / 2, p[1] + p[3] / 2
        gcx, gcy = g[0] + g[2] / 2, g[1] + g[3] / 2
        want.append(math.hypot((pcx - gcx) / g[2], (pcy - gcy) / g[3]))
    np.testing.assert_allclose(metrics.normalized_center_error(pred, gt), want, rtol=1e-12)
    thr = np.arange(51) / 100
    np.testing.assert_allclose(metrics.norm_precision_curve(pred, gt),
                               [sum(e <= t for e in want) / len(want) for t in thr], atol=1e-12)
    # the point of the normalisation: the error does not change when the whole frame is scaled
    k = np.array([3.0, 0.5, 3.0, 0.5])
    np.testing.assert_allclose(metrics.normalized_center_error(pred * k, gt * k), want, rtol=1e-9)
    # a zero-size ground truth has nothing to normalise by: a miss, not a NaN
    assert metrics.normalized_center_error(np.ones((1, 4)), np.array([[1.0, 1.0, 0.0, 4.0]]))[0] == np.inf


def test_ao_sr_agree_with_the_got10k_toolkit():
    """got10k's own rect_iou and ExperimentGOT10k._evaluate (pip install got10k) on random boxes."""
    g10 = pytest.importorskip("got10k.utils.metrics")
    from got10k.experiments.got10k import ExperimentGOT10k

    rng = np.random.default_rng(12)
    gt = random_int_boxes(rng, 300, min_size=2).astype(float)
    pred = gt + rng.normal(0, 6, size=gt.shape)
    pred[:, 2:] = np.abs(pred[:, 2:])
    ious = g10.rect_iou(pred.copy(), gt.copy())
    np.testing.assert_allclose(metrics.iou(pred, gt), ious, atol=1e-12)
    ao, sr, _, curve = ExperimentGOT10k._evaluate(None, ious, np.ones(3))
    assert metrics.average_overlap(pred, gt) == pytest.approx(ao, abs=1e-12)
    assert metrics.success_rate(pred, gt, 0.5) == pytest.approx(sr, abs=1e-12)
    assert metrics.success_rate(pred, gt, 0.75) == pytest.approx(float(np.mean(ious > 0.75)), abs=1e-12)
    # its 101-threshold success curve's mean tends to the AO; ours (21 thresholds) is the OTB AUC
    assert float(np.mean(curve)) == pytest.approx(ao, abs=0.011)
