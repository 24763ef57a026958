"""Scoring protocols by name: the rules each toolkit scores a sequence with.

`metrics` holds jaxstaple's own definitions. The toolkits papers are scored with differ from them in
a few rules: what a NaN ground-truth row is, when a ground-truth box is invalid, whether frame 0
counts, what happens to boxes past the frame edge, and whether overall numbers are means over
sequences or pooled over frames. `PROTOCOLS` names each set of rules; `score_sequence`,
`summarize` and `per_attribute` apply one. docs/evaluation.md ("Scoring protocols") has the table.

- `jaxstaple` (default): `metrics` unchanged. NaN rows left out; frame 0 counts (GOT-10k: left out);
  no clipping; means over sequences.
- `pysot` (pysot-toolkit's OPEBenchmark): every frame is in the denominator. Success: a frame whose
  ground truth (in the dataset's own convention) has a coordinate <= 0 or a NaN scores IoU -1, a miss.
  Precision: a frame whose ground-truth centre x + (w-1)/2, y + (h-1)/2 is <= 0 (or NaN) on either
  axis has distance -1, a hit; normalized precision likewise with the centres divided by the
  ground-truth size (+1e-16). IoU thresholds `np.arange(0, 1.05, 0.05)`. LaSOT's absent frames (NaN
  rows here) are dropped before scoring but stay in the denominator: misses in every curve. Means
  over sequences. No AO / SR.
- `otb` (the OTB / UAV123 MATLAB toolkit, calcSeqErrRobust): frame 0's result is the ground truth; a
  result row that is NaN or has w <= 0 or h <= 0 (where the ground truth has no NaN) is replaced by
  the previous row; a frame whose ground truth has a coordinate <= 0 or a NaN is a miss in success
  and a hit in precision; every frame is in the denominator (len + eps); the MATLAB integer-pixel
  intersection (equal to the continuous one) without clipping to 1. Means over sequences. No
  normalized precision, AO or SR.
- `got10k` (got10k's ExperimentGOT10k): frame 0 left out; NaN rows left out; both boxes clipped to
  the image (x, y to [0, W] / [0, H], w, h to what is left inside) before the IoU, whose union gets
  + float eps; AO, SR and the curves pooled over the frames of all sequences; speed = mean(1/t) over
  every positive frame time.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..datasets.sequence import benchmark_of
from ..io.errors import UserError
from . import metrics

if TYPE_CHECKING:
    from ..datasets.sequence import Sequence

__all__ = ["PROTOCOLS", "DEFAULT_PROTOCOL", "Protocol", "check_protocol", "score_sequence", "evaluate_boxes", "summarize",
           "per_attribute", "image_size", "got10k_speed", "clip_to_image"]

DEFAULT_PROTOCOL = "jaxstaple"
PYSOT_SUCCESS_THRESHOLDS = np.arange(0, 1.05, 0.05)      # pysot's own spelling: float noise matters at ties
_EPS = np.finfo(np.float64).eps


@dataclasses.dataclass(frozen=True)
class Protocol:
    """One protocol's rules, in words (the rows of docs/evaluation.md's table)."""

    name: str
    source: str
    nan_rows: str
    invalid_boxes: str
    first_frame: str
    frame_edge: str
    averaging: str
    speed: str
    pooled: bool = False


PROTOCOLS: dict[str, Protocol] = {p.name: p for p in (
    Protocol("jaxstaple", "jaxstaple.scoring.metrics",
             "left out of every number", "w or h <= 0 counts as zero area (IoU 0)",
             "counts (GOT-10k: left out)", "as given (no clipping)", "mean over sequences",
             "frames / summed per-frame tracker time"),
    Protocol("pysot", "pysot-toolkit OPEBenchmark",
             "in the denominator: a miss in success, a hit in precision (LaSOT absent frames: a miss in both)",
             "success: a ground-truth coordinate <= 0 is a miss; precision: a centre x+(w-1)/2 or y+(h-1)/2 <= 0 "
             "is a hit", "counts", "as given (no clipping)", "mean over sequences",
             "frames / summed per-frame tracker time (pysot reports none)"),
    Protocol("otb", "OTB / UAV123 MATLAB toolkit (calcSeqErrRobust)",
             "in the denominator: a miss in success, a hit in precision",
             "ground truth: a coordinate <= 0 as a NaN row; result: NaN or w, h <= 0 takes the previous box",
             "the result is replaced by the ground truth", "as given (no clipping)", "mean over sequences",
             "frames / summed per-frame tracker time"),
    Protocol("got10k", "got10k ExperimentGOT10k",
             "left out (GOT-10k: cover 0)", "w or h <= 0 counts as zero area (IoU 0)", "left out",
             "both boxes clipped to the image", "pooled over all frames", "mean(1/t) over all frames", pooled=True),
)}


def check_protocol(name: str | None) -> str:
    """`name` if it is a protocol, else UserError (one line) listing them."""
    if name is None:
        return DEFAULT_PROTOCOL
    if name not in PROTOCOLS:
        raise UserError(f"unknown scoring protocol {name!r} (protocols: {', '.join(PROTOCOLS)})")
    return name


def image_size(seq: Sequence) -> tuple[float, float] | None:
    """(W, H) of a sequence's first frame from its header, or None when it cannot be read."""
    if not seq.frame_paths:
        return None
    try:
        from PIL import Image
        with Image.open(seq.frame_paths[0]) as im:
            return float(im.size[0]), float(im.size[1])
    except Exception:        # a missing PIL or a frame it cannot open: fall back on OpenCV
        import cv2
        img = cv2.imread(str(seq.frame_paths[0]), cv2.IMREAD_UNCHANGED)
        return None if img is None else (float(img.shape[1]), float(img.shape[0]))


def clip_to_image(boxes: ArrayLike, size: tuple[float, float]) -> np.ndarray:
    """0-based (x, y, w, h) boxes clipped to a W x H image as got10k's rect_iou(bound=(W, H)) does:
    x to [0, W], y to [0, H], then w to [0, W - x], h to [0, H - y]. NaN stays NaN."""
    b = np.array(boxes, dtype=np.float64)
    bw, bh = size
    b[:, 0] = np.clip(b[:, 0], 0.0, bw)
    b[:, 1] = np.clip(b[:, 1], 0.0, bh)
    b[:, 2] = np.clip(b[:, 2], 0.0, bw - b[:, 0])
    b[:, 3] = np.clip(b[:, 3], 0.0, bh - b[:, 1])
    return b


def _native(seq: Sequence, boxes: ArrayLike) -> np.ndarray:
    """Boxes in the dataset's own convention (the toolkits' masks compare those coordinates with 0)."""
    return np.asarray(seq.to_dataset_convention(np.asarray(boxes, dtype=np.float64)), dtype=np.float64)


def _raw_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU with the areas as given (no clamping of negative sizes), clipped to [0, 1]; NaN stays NaN."""
    with np.errstate(invalid="ignore", divide="ignore"):
        iw = np.maximum(0.0, np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0]))
        ih = np.maximum(0.0, np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1]))
        inter = iw * ih
        out = inter / (a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter)
    return np.maximum(np.minimum(1.0, out), 0.0)


def _centres_minus_half(box: np.ndarray) -> np.ndarray:
    """The MATLAB-era centre x + (w-1)/2, y + (h-1)/2 both toolkits use (its offset cancels in distances)."""
    return box[:, :2] + (box[:, 2:] - 1.0) / 2.0


def _counted(values: np.ndarray, thresholds: Iterable[float], op: np.ufunc, n: float) -> np.ndarray:
    """The fraction op(values, t) of n frames per threshold t (NaN values compare False)."""
    with np.errstate(invalid="ignore"):
        return np.array([np.sum(op(values, t)) for t in thresholds], dtype=np.float64) / n


def _pysot_sequence(pred: np.ndarray, seq: Sequence) -> metrics.SequenceScore:
    gt, pr = _native(seq, seq.gt_xywh), _native(seq, pred)
    n = float(gt.shape[0])
    if benchmark_of(seq.dataset) == "LaSOT":
        # pysot keeps only the present frames of LaSOT (and of LaSOT_ext, read by the same loader) but
        # divides by the full length
        keep = ~np.isnan(gt).any(axis=1)
        gt, pr = gt[keep], pr[keep]
    with np.errstate(invalid="ignore"):
        ok_box = (gt > 0).sum(axis=1) == 4
        iou = np.full(gt.shape[0], -1.0)
        iou[ok_box] = _raw_iou(gt[ok_box], pr[ok_box])
        success = _counted(iou, PYSOT_SUCCESS_THRESHOLDS, np.greater, n)

        def curve(c_gt: np.ndarray, c_pr: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
            dist = np.full(c_gt.shape[0], -1.0)        # frames without a valid centre: a hit at every threshold
            ok = (c_gt > 0).sum(axis=1) == 2
            dist[ok] = np.sqrt(np.sum((c_gt[ok] - c_pr[ok]) ** 2, axis=1))
            return _counted(dist, thresholds, np.less_equal, n)

        prec = curve(_centres_minus_half(gt), _centres_minus_half(pr), metrics.PRECISION_THRESHOLDS)
        size = gt[:, 2:] + 1e-16
        norm = curve(_centres_minus_half(gt) / size, _centres_minus_half(pr) / size,
                     metrics.NORM_PRECISION_THRESHOLDS)
    return metrics.SequenceScore(name=seq.name, num_frames=int(n), num_valid=int(n), precision_curve=prec,
                                 success_curve=success, norm_precision_curve=norm)


def _otb_sequence(pred: np.ndarray, seq: Sequence) -> metrics.SequenceScore:
    gt, res = _native(seq, seq.gt_xywh), _native(seq, pred).copy()
    n = gt.shape[0]
    with np.errstate(invalid="ignore"):
        for i in range(1, n):
            # MATLAB's `if` on a vector holds when every element does
            bad = (np.isnan(res[i]) | (res[i, 2] <= 0) | (res[i, 3] <= 0)) & ~np.isnan(gt[i])
            if bad.all():
                res[i] = res[i - 1]
        res[0] = gt[0]
        err = np.sqrt(np.sum((_centres_minus_half(res) - _centres_minus_half(gt)) ** 2, axis=1))
        ok = (gt > 0).sum(axis=1) == 4
        a, b = res[ok], gt[ok]
        # calcRectInt: integer-pixel corners (right = x + w - 1), the same area as the continuous box
        iw = np.maximum(0.0, np.minimum(a[:, 0] + a[:, 2] - 1, b[:, 0] + b[:, 2] - 1) - np.maximum(a[:, 0], b[:, 0]) + 1)
        ih = np.maximum(0.0, np.minimum(a[:, 1] + a[:, 3] - 1, b[:, 1] + b[:, 3] - 1) - np.maximum(a[:, 1], b[:, 1]) + 1)
        inter = iw * ih
        cover = np.full(n, -1.0)
        cover[ok] = inter / (a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter)
        err[~ok] = -1.0
        denom = n + _EPS                             # the toolkit's lenALL + eps
        success = np.array([np.sum(cover > t) for t in metrics.SUCCESS_THRESHOLDS]) / denom
        prec = np.array([np.sum(err <= t) for t in metrics.PRECISION_THRESHOLDS]) / denom
    return metrics.SequenceScore(name=seq.name, num_frames=n, num_valid=n, precision_curve=prec,
                                 success_curve=success, norm_precision_curve=None)


def _got10k_iou(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """got10k's rect_iou on clipped boxes: union + eps, clipped to [0, 1]; a NaN prediction scores 0."""
    pw, ph = np.maximum(pred[:, 2], 0.0), np.maximum(pred[:, 3], 0.0)
    iw = np.maximum(np.minimum(pred[:, 0] + pw, gt[:, 0] + gt[:, 2]) - np.maximum(pred[:, 0], gt[:, 0]), 0.0)
    ih = np.maximum(np.minimum(pred[:, 1] + ph, gt[:, 1] + gt[:, 3]) - np.maximum(pred[:, 1], gt[:, 1]), 0.0)
    inter = iw * ih
    out = np.clip(inter / (pw * ph + gt[:, 2] * gt[:, 3] - inter + _EPS), 0.0, 1.0)
    return np.where(np.isnan(pred).any(axis=1), 0.0, out)


def _got10k_sequence(pred: ArrayLike, seq: Sequence, size: tuple[float, float] | None) -> metrics.SequenceScore:
    pred, gt = np.asarray(pred, dtype=np.float64)[1:], np.asarray(seq.gt_xywh, dtype=np.float64)[1:]
    keep = ~np.isnan(gt).any(axis=1)
    pred, gt = pred[keep], gt[keep]
    if size is not None:
        pred, gt = clip_to_image(pred, size), clip_to_image(gt, size)
    n = int(gt.shape[0])
    if n == 0:
        nan = metrics.summarize([])
        return metrics.SequenceScore(seq.name, int(seq.num_frames), 0, nan.precision_curve, nan.success_curve,
                                     nan.norm_precision_curve)
    ov = _got10k_iou(pred, gt)
    return metrics.SequenceScore(
        name=seq.name, num_frames=int(seq.num_frames), num_valid=n,
        precision_curve=metrics.precision_curve(pred, gt), success_curve=(ov[:, None] > metrics.SUCCESS_THRESHOLDS).mean(0),
        norm_precision_curve=metrics.norm_precision_curve(pred, gt),
        ao=float(ov.mean()), sr50=float((ov > metrics.SR_THRESHOLDS[0]).mean()),
        sr75=float((ov > metrics.SR_THRESHOLDS[1]).mean()))


def score_sequence(pred_xywh: ArrayLike, seq: Sequence, protocol: str = DEFAULT_PROTOCOL, *,
                   size: tuple[float, float] | None = None,
                   clip: bool = True) -> metrics.SequenceScore:
    """The scores of one sequence's 0-based predictions [T, 4] under `protocol`.

    seq: a `datasets.Sequence` (its ground truth, convention and dataset label decide the masks);
    size: (W, H) of its frames for got10k's clipping (default: read from the first frame; a frame
    that cannot be read means no clipping); clip=False: got10k's rules without the clipping.
    """
    protocol = check_protocol(protocol)
    pred, _ = metrics._pair(pred_xywh, seq.gt_xywh)
    if protocol == "jaxstaple":
        # GOT-10k's toolkit leaves the initial frame out of AO / SR; the OTB family counts it
        return metrics.evaluate_sequence(pred, seq.gt_xywh, seq.name, exclude_first_frame=benchmark_of(seq.dataset) == "GOT-10k")
    if protocol == "pysot":
        return _pysot_sequence(pred, seq)
    if protocol == "otb":
        return _otb_sequence(pred, seq)
    if not clip:
        return _got10k_sequence(pred, seq, None)
    return _got10k_sequence(pred, seq, image_size(seq) if size is None else size)


def evaluate_boxes(pred_xywh: ArrayLike, gt_xywh: ArrayLike, protocol: str = DEFAULT_PROTOCOL, *, name: str = "",
                   one_based: bool = False, dataset: str = "", size: tuple[float, float] | None = None) -> metrics.SequenceScore:
    """`score_sequence` on bare arrays: 0-based predictions and ground truth [T, 4]; one_based: the
    dataset's own convention (the pysot / otb masks look at it); dataset: its label ('GOT-10k', 'LaSOT'
    change rules); size: (W, H) for got10k's clipping (None: no clipping)."""
    from ..datasets.sequence import Sequence
    gt = np.asarray(gt_xywh, dtype=np.float64)
    seq = Sequence(name, ("",) * gt.shape[0], gt, (), bool(one_based), dataset)
    return score_sequence(pred_xywh, seq, protocol, size=size, clip=size is not None)


def summarize(scores: Iterable[metrics.SequenceScore], protocol: str = DEFAULT_PROTOCOL) -> metrics.Summary:
    """Overall scores under `protocol`: means over sequences, or (got10k) pooled over their frames."""
    protocol = check_protocol(protocol)
    scores = list(scores)
    summary = metrics.summarize(scores)
    if not PROTOCOLS[protocol].pooled or summary.num_sequences == 0:
        return summary
    kept = [s for s in scores if s.num_valid > 0]
    w = np.array([s.num_valid for s in kept], dtype=np.float64)

    def pooled(field: str) -> np.ndarray:
        # each curve is a fraction of its valid frames: weighting by them gives the curve of all frames
        return np.tensordot(w, np.array([getattr(s, field) for s in kept]), axes=1) / w.sum()

    return dataclasses.replace(
        summary, precision_curve=pooled("precision_curve"), success_curve=pooled("success_curve"),
        norm_precision_curve=pooled("norm_precision_curve"),
        ao=summary.ao_pooled, sr50=summary.sr50_pooled, sr75=summary.sr75_pooled)


def per_attribute(scores: Iterable[metrics.SequenceScore], attributes: Mapping[str, Iterable[str]],
                  protocol: str = DEFAULT_PROTOCOL) -> dict[str, metrics.Summary]:
    """{attribute: `summarize` under `protocol` over the sequences having it}, sorted by attribute."""
    scores = list(scores)
    by_attr: dict[str, list[metrics.SequenceScore]] = {}
    for s in scores:
        for a in dict.fromkeys(attributes.get(s.name, ())):
            by_attr.setdefault(a, []).append(s)
    return {a: summarize(by_attr[a], protocol) for a in sorted(by_attr)}


def got10k_speed(times_per_sequence: Iterable[ArrayLike | None]) -> float | None:
    """got10k's speed: mean(1/t) over every finite positive frame time of every sequence (None if none)."""
    per_sequence = [np.asarray(t, dtype=np.float64) for t in times_per_sequence if t is not None]
    ts = np.concatenate(per_sequence) if per_sequence else np.zeros(0)
    ts = ts[np.isfinite(ts) & (ts > 0)]
    return float(np.mean(1.0 / ts)) if ts.size else None
