"""One-pass evaluation (OPE) metrics of the OTB / UAV123 toolkits, in NumPy (method.md §7).

Box format everywhere: `box_xywh` = (x, y, w, h), 0-based continuous pixel coordinates (pixel column
i spans [i, i+1)); arrays are float64[T, 4], one row per frame. A ground-truth row holding a NaN
marks a frame whose target is fully occluded or out of view: such frames are left out of every
metric, as got-10k does for UAV123. Frame 0 (the initial box) counts like any other frame.
A prediction row holding a NaN (a tracker that reports no box) on a frame with valid ground truth
counts as a miss: infinite centre error and IoU 0.

- centre error: Euclidean distance between box centres (x + w/2, y + h/2), in pixels.
- IoU: area of intersection / area of union of the two rectangles; 0 when the union is empty.
- precision curve: for t = 0, 1, ..., 50 px, the fraction of valid frames with centre error <= t;
  "precision" is its value at 20 px.
- success curve: for the 21 thresholds t = np.linspace(0, 1, 21), the fraction of valid frames with
  IoU > t; "AUC" is the mean of the curve.
- overall / per-attribute: the mean of per-sequence curves over the sequences (having the attribute),
  each sequence weighted equally; sequences without any valid frame are left out.

Benchmark metrics (docs/evaluation.md cites the definitions):
- normalized precision (TrackingNet, Müller et al. ECCV 2018; LaSOT, Fan et al. CVPR 2019): the
  centre error with each axis divided by the ground-truth box's size, ||((cx_p - cx_g) / w_g,
  (cy_p - cy_g) / h_g)||; the curve is the fraction of valid frames with that error <= t for the 51
  thresholds t = 0, 0.01, ..., 0.5; `norm_precision` is its value at 0.2 (what pysot-toolkit,
  pytracking and the TrackingNet server report as "normalized precision") and `norm_precision_auc`
  the mean of the curve (the area under it over [0, 0.5] divided by 0.5: the AUC the LaSOT paper
  ranks by). A ground-truth box of zero width or height has no normalised error: such a frame counts
  as a miss.
- AO (GOT-10k, Huang et al. TPAMI 2021): the mean IoU over the valid frames; SR@0.5 and SR@0.75:
  the fraction of valid frames with IoU > 0.5 / > 0.75 (strict, as the got10k toolkit's `ious > 0.5`).
  Per sequence and, in `Summary`, both as means over sequences (`ao`, `sr50`, `sr75`, like every
  other overall number here) and pooled over all valid frames of all sequences (`ao_pooled`, ...:
  the got10k toolkit's ExperimentGOT10k.report concatenates the IoUs of every frame).
  `evaluate_sequence(..., exclude_first_frame=True)` also leaves frame 0 out, as got10k does.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "PRECISION_THRESHOLDS",
    "SUCCESS_THRESHOLDS",
    "PRECISION_AT_PX",
    "NORM_PRECISION_THRESHOLDS",
    "NORM_PRECISION_AT",
    "SR_THRESHOLDS",
    "normalized_center_error",
    "norm_precision_curve",
    "norm_precision_at",
    "norm_precision_auc",
    "average_overlap",
    "success_rate",
    "centers_xy",
    "center_error",
    "iou",
    "valid_frames",
    "precision_curve",
    "success_curve",
    "precision_at",
    "auc",
    "SequenceScore",
    "Summary",
    "evaluate_sequence",
    "summarize",
    "per_attribute",
]

PRECISION_THRESHOLDS = np.arange(51, dtype=np.float64)  # centre-error thresholds 0..50 px
SUCCESS_THRESHOLDS = np.linspace(0.0, 1.0, 21)  # IoU thresholds 0, 0.05, ..., 1
PRECISION_AT_PX = 20
NORM_PRECISION_THRESHOLDS = np.arange(51, dtype=np.float64) / 100.0  # 0, 0.01, ..., 0.5 (box sizes)
NORM_PRECISION_AT = 0.2
SR_THRESHOLDS = (0.5, 0.75)  # GOT-10k's SR@0.5 and SR@0.75


def _boxes(box_xywh: ArrayLike) -> np.ndarray:
    box = np.asarray(box_xywh, dtype=np.float64)
    if box.shape[-1] != 4:
        raise ValueError(f"boxes must end in 4 values (x, y, w, h), got shape {box.shape}")
    return box


def _pair(pred_xywh: ArrayLike, gt_xywh: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    pred, gt = _boxes(pred_xywh), _boxes(gt_xywh)
    if pred.shape != gt.shape:
        raise ValueError(f"predicted boxes {pred.shape} and ground truth {gt.shape} differ in shape")
    return pred, gt


def centers_xy(box_xywh: ArrayLike) -> np.ndarray:
    """Box centres (x + w/2, y + h/2), float64[..., 2], of 0-based (x, y, w, h) boxes [..., 4]."""
    box = _boxes(box_xywh)
    return box[..., :2] + 0.5 * box[..., 2:]


def center_error(pred_xywh: ArrayLike, gt_xywh: ArrayLike) -> np.ndarray:
    """Centre distance in px, float64[T], of 0-based (x, y, w, h) boxes [T, 4].

    NaN where the ground truth is NaN; +inf where only the prediction is NaN (a miss).
    """
    pred, gt = _pair(pred_xywh, gt_xywh)
    err = np.linalg.norm(centers_xy(pred) - centers_xy(gt), axis=-1)
    pred_bad = np.isnan(pred).any(axis=-1)
    gt_bad = np.isnan(gt).any(axis=-1)
    err = np.where(pred_bad, np.inf, err)
    return np.where(gt_bad, np.nan, err)


def iou(pred_xywh: ArrayLike, gt_xywh: ArrayLike) -> np.ndarray:
    """Intersection over union, float64[T] in [0, 1], of 0-based continuous (x, y, w, h) boxes [T, 4].

    Negative widths/heights count as 0. NaN where the ground truth is NaN; 0 where only the
    prediction is NaN; 0 where both boxes have zero area.
    """
    pred, gt = _pair(pred_xywh, gt_xywh)
    pw, ph = np.maximum(pred[..., 2], 0.0), np.maximum(pred[..., 3], 0.0)
    gw, gh = np.maximum(gt[..., 2], 0.0), np.maximum(gt[..., 3], 0.0)
    ix = np.minimum(pred[..., 0] + pw, gt[..., 0] + gw) - np.maximum(pred[..., 0], gt[..., 0])
    iy = np.minimum(pred[..., 1] + ph, gt[..., 1] + gh) - np.maximum(pred[..., 1], gt[..., 1])
    inter = np.maximum(ix, 0.0) * np.maximum(iy, 0.0)
    union = pw * ph + gw * gh - inter
    # union is 0 only when both boxes are empty; the max() keeps the division finite and the result 0
    out = np.where(union > 0.0, inter / np.maximum(union, np.finfo(np.float64).tiny), 0.0)
    # rounding can push inter/union of (nearly) identical boxes a hair above 1; IoU > 1.0 must never count
    out = np.clip(out, 0.0, 1.0)
    out = np.where(np.isnan(pred).any(axis=-1), 0.0, out)
    return np.where(np.isnan(gt).any(axis=-1), np.nan, out)


def normalized_center_error(pred_xywh: ArrayLike, gt_xywh: ArrayLike) -> np.ndarray:
    """Centre error normalised by the ground-truth size, float64[T]: ||(dx / w_gt, dy / h_gt)||.

    NaN where the ground truth is NaN; +inf where only the prediction is NaN, and where the ground
    truth has zero (or negative) width or height (no size to normalise by: a miss).
    """
    pred, gt = _pair(pred_xywh, gt_xywh)
    size = gt[..., 2:]
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (centers_xy(pred) - centers_xy(gt)) / size
        err = np.linalg.norm(d, axis=-1)
    err = np.where((size <= 0.0).any(axis=-1), np.inf, err)
    err = np.where(np.isnan(pred).any(axis=-1), np.inf, err)
    return np.where(np.isnan(gt).any(axis=-1), np.nan, err)


def valid_frames(gt_xywh: ArrayLike) -> np.ndarray:
    """bool[T]: frames whose ground-truth row has no NaN (the frames the metrics count)."""
    return ~np.isnan(_boxes(gt_xywh)).any(axis=-1)


def precision_curve(pred_xywh: ArrayLike, gt_xywh: ArrayLike, thresholds: ArrayLike = PRECISION_THRESHOLDS) -> np.ndarray:
    """Fraction of valid frames with centre error <= t, float64[len(thresholds)]; NaN if no valid frame."""
    err = center_error(pred_xywh, gt_xywh)
    err = err[~np.isnan(err)]
    thr = np.asarray(thresholds, dtype=np.float64)
    if err.size == 0:
        return np.full(thr.shape, np.nan)
    return (err[:, None] <= thr[None, :]).mean(axis=0)


def success_curve(pred_xywh: ArrayLike, gt_xywh: ArrayLike, thresholds: ArrayLike = SUCCESS_THRESHOLDS) -> np.ndarray:
    """Fraction of valid frames with IoU > t, float64[len(thresholds)]; NaN if no valid frame."""
    ov = iou(pred_xywh, gt_xywh)
    ov = ov[~np.isnan(ov)]
    thr = np.asarray(thresholds, dtype=np.float64)
    if ov.size == 0:
        return np.full(thr.shape, np.nan)
    return (ov[:, None] > thr[None, :]).mean(axis=0)


def norm_precision_curve(pred_xywh: ArrayLike, gt_xywh: ArrayLike,
                         thresholds: ArrayLike = NORM_PRECISION_THRESHOLDS) -> np.ndarray:
    """Fraction of valid frames with normalised centre error <= t, float64[len(thresholds)]; NaN if
    no valid frame."""
    err = normalized_center_error(pred_xywh, gt_xywh)
    err = err[~np.isnan(err)]
    thr = np.asarray(thresholds, dtype=np.float64)
    if err.size == 0:
        return np.full(thr.shape, np.nan)
    return (err[:, None] <= thr[None, :]).mean(axis=0)


def norm_precision_at(curve: ArrayLike, t: float = NORM_PRECISION_AT) -> float:
    """Value of a normalized-precision curve over NORM_PRECISION_THRESHOLDS at `t` (default 0.2)."""
    curve = np.asarray(curve, dtype=np.float64)
    if curve.shape != NORM_PRECISION_THRESHOLDS.shape:
        raise ValueError(f"normalized precision curve must have {NORM_PRECISION_THRESHOLDS.size} values, "
                         f"got {curve.shape}")
    index = int(round(float(t) * 100))
    if not 0 <= index < curve.size or abs(index / 100.0 - float(t)) > 1e-9:
        raise ValueError(f"threshold {t} is not one of 0, 0.01, ..., 0.5")
    return float(curve[index])


def norm_precision_auc(curve: ArrayLike) -> float:
    """Area under a normalized-precision curve over [0, 0.5], divided by 0.5: the mean of its values
    (the rectangle rule of the OTB success AUC, which the LaSOT toolkit also applies here)."""
    return float(np.mean(np.asarray(curve, dtype=np.float64)))


def _valid_ious(pred_xywh: ArrayLike, gt_xywh: ArrayLike) -> np.ndarray:
    ov = iou(pred_xywh, gt_xywh)
    return ov[~np.isnan(ov)]


def average_overlap(pred_xywh: ArrayLike, gt_xywh: ArrayLike) -> float:
    """GOT-10k's AO of one sequence: the mean IoU over the valid frames (NaN if there is none)."""
    ov = _valid_ious(pred_xywh, gt_xywh)
    return float(ov.mean()) if ov.size else float("nan")


def success_rate(pred_xywh: ArrayLike, gt_xywh: ArrayLike, threshold: float = 0.5) -> float:
    """GOT-10k's SR@threshold of one sequence: the fraction of valid frames with IoU > threshold."""
    ov = _valid_ious(pred_xywh, gt_xywh)
    return float((ov > float(threshold)).mean()) if ov.size else float("nan")


def precision_at(curve: ArrayLike, px: int = PRECISION_AT_PX) -> float:
    """Value of a precision curve over PRECISION_THRESHOLDS at `px` pixels (default 20)."""
    curve = np.asarray(curve, dtype=np.float64)
    if curve.shape != PRECISION_THRESHOLDS.shape:
        raise ValueError(f"precision curve must have {PRECISION_THRESHOLDS.size} values, got {curve.shape}")
    return float(curve[int(px)])


def auc(curve: ArrayLike) -> float:
    """Area under a success curve over SUCCESS_THRESHOLDS: the mean of its values."""
    return float(np.mean(np.asarray(curve, dtype=np.float64)))


class _CurveScores:
    """`precision` (at 20 px) and `auc` read off `precision_curve` / `success_curve`; for a Summary
    these are the mean curves, so the values equal the means of the per-sequence values."""

    # the fields of the dataclasses below (a plain class's annotations are not dataclass fields)
    precision_curve: np.ndarray
    success_curve: np.ndarray
    norm_precision_curve: np.ndarray | None

    @property
    def precision(self) -> float:
        return precision_at(self.precision_curve)

    @property
    def auc(self) -> float:
        return auc(self.success_curve)

    @property
    def norm_precision(self) -> float:
        """Normalized precision at 0.2 (NaN when no curve was computed)."""
        if self.norm_precision_curve is None:
            return float("nan")
        return norm_precision_at(self.norm_precision_curve)

    @property
    def norm_precision_auc(self) -> float:
        """Mean of the normalized-precision curve over 0..0.5 (LaSOT's ranking AUC)."""
        if self.norm_precision_curve is None:
            return float("nan")
        return norm_precision_auc(self.norm_precision_curve)


@dataclasses.dataclass(frozen=True, eq=False)
class SequenceScore(_CurveScores):
    """Scores of one sequence.

    name: sequence name; num_frames: T; num_valid: frames with valid ground truth;
    precision_curve: float64[51] over PRECISION_THRESHOLDS; success_curve: float64[21] over
    SUCCESS_THRESHOLDS (both NaN when num_valid == 0);
    norm_precision_curve: float64[51] over NORM_PRECISION_THRESHOLDS (None when built by hand
    without it); ao, sr50, sr75: GOT-10k's AO, SR@0.5, SR@0.75 (NaN when num_valid == 0).
    Properties: precision (@20 px), auc, norm_precision (@0.2), norm_precision_auc.
    """

    name: str
    num_frames: int
    num_valid: int
    precision_curve: np.ndarray
    success_curve: np.ndarray
    norm_precision_curve: np.ndarray | None = None
    ao: float = float("nan")
    sr50: float = float("nan")
    sr75: float = float("nan")


@dataclasses.dataclass(frozen=True, eq=False)
class Summary(_CurveScores):
    """Mean scores over sequences: num_sequences counted, curves float64[51] / float64[21].

    norm_precision_curve: mean float64[51] (None when a score lacks it); ao, sr50, sr75: means of the
    per-sequence values; ao_pooled, sr50_pooled, sr75_pooled: over all valid frames of all sequences
    (each frame weighted equally, as the got10k toolkit reports GOT-10k val); num_valid_frames: the
    frames pooled.
    """

    num_sequences: int
    precision_curve: np.ndarray
    success_curve: np.ndarray
    norm_precision_curve: np.ndarray | None = None
    ao: float = float("nan")
    sr50: float = float("nan")
    sr75: float = float("nan")
    ao_pooled: float = float("nan")
    sr50_pooled: float = float("nan")
    sr75_pooled: float = float("nan")
    num_valid_frames: int = 0


def evaluate_sequence(pred_xywh: ArrayLike, gt_xywh: ArrayLike, name: str = "", *,
                      exclude_first_frame: bool = False) -> SequenceScore:
    """Scores of one sequence from predicted and ground-truth 0-based (x, y, w, h) boxes [T, 4].

    exclude_first_frame: leave frame 0 (the initial box) out of every number, as the got10k toolkit
    does for GOT-10k; num_frames stays T.
    """
    pred, gt = _pair(pred_xywh, gt_xywh)
    num_frames = int(gt.shape[0])
    if exclude_first_frame:
        gt = gt.copy()
        gt[:1] = np.nan
    return SequenceScore(
        name=name,
        num_frames=num_frames,
        num_valid=int(valid_frames(gt).sum()),
        precision_curve=precision_curve(pred, gt),
        success_curve=success_curve(pred, gt),
        norm_precision_curve=norm_precision_curve(pred, gt),
        ao=average_overlap(pred, gt),
        sr50=success_rate(pred, gt, SR_THRESHOLDS[0]),
        sr75=success_rate(pred, gt, SR_THRESHOLDS[1]),
    )


def summarize(scores: Iterable[SequenceScore]) -> Summary:
    """Mean curves over the sequences with at least one valid frame (NaN curves when there are none)."""
    kept = [s for s in scores if s.num_valid > 0]
    if not kept:
        return Summary(0, np.full(PRECISION_THRESHOLDS.shape, np.nan), np.full(SUCCESS_THRESHOLDS.shape, np.nan),
                       np.full(NORM_PRECISION_THRESHOLDS.shape, np.nan))
    norm = None
    norm_curves = [s.norm_precision_curve for s in kept if s.norm_precision_curve is not None]
    if len(norm_curves) == len(kept):
        norm = np.mean(norm_curves, axis=0)
    frames = np.array([s.num_valid for s in kept], dtype=np.float64)

    def mean(field: str) -> float:
        return float(np.mean([getattr(s, field) for s in kept]))

    def pooled(field: str) -> float:
        # a sequence's AO times its valid frames is its IoU sum: the pooled mean needs nothing more
        return float(np.dot([getattr(s, field) for s in kept], frames) / frames.sum())

    return Summary(
        num_sequences=len(kept),
        precision_curve=np.mean([s.precision_curve for s in kept], axis=0),
        success_curve=np.mean([s.success_curve for s in kept], axis=0),
        norm_precision_curve=norm,
        ao=mean("ao"), sr50=mean("sr50"), sr75=mean("sr75"),
        ao_pooled=pooled("ao"), sr50_pooled=pooled("sr50"), sr75_pooled=pooled("sr75"),
        num_valid_frames=int(frames.sum()),
    )


def per_attribute(scores: Iterable[SequenceScore],
                  attributes: Mapping[str, Iterable[str]]) -> dict[str, Summary]:
    """{attribute: Summary over the sequences having it}, attributes sorted by name.

    attributes maps a sequence name to its attribute codes; sequences missing from it have none.
    """
    scores = list(scores)
    by_attr: dict[str, list[SequenceScore]] = {}
    for s in scores:
        for a in dict.fromkeys(attributes.get(s.name, ())):
            by_attr.setdefault(a, []).append(s)
    return {a: summarize(by_attr[a]) for a in sorted(by_attr)}
