"""Host-side evaluation (NumPy + OpenCV, no JAX): OPE metrics, result files, reports, plots (matplotlib
when installed, OpenCV otherwise) and the viewer.

- `metrics`: centre error, IoU, precision/success curves, per-sequence/overall/per-attribute scores.
- `results`: OUT/<tracker>/<seq>.txt and OUT/<tracker>/times/<seq>_time.txt, written atomically.
- `report`: `build_report(out_dir, root, ReportOptions(...))` scores every tracker into a `report_data.Report`;
  `render` writes it as report.json/.md/.csv/.tex text, `report_files` puts those and plots/*.png (+ .pdf/.svg) in OUT.
- `plots`: precision/success plots (matplotlib, or OpenCV).
- `protocols`: the scoring rules by name (jaxstaple, pysot, otb, got10k): `score_sequence`, `evaluate_boxes`, `summarize`.
Definitions and layouts: docs/evaluation.md.
"""
from . import protocols  # noqa: F401
from .metrics import (  # noqa: F401
    NORM_PRECISION_AT,
    NORM_PRECISION_THRESHOLDS,
    PRECISION_AT_PX,
    PRECISION_THRESHOLDS,
    SUCCESS_THRESHOLDS,
    SequenceScore,
    Summary,
    auc,
    average_overlap,
    center_error,
    evaluate_sequence,
    iou,
    norm_precision_auc,
    norm_precision_curve,
    normalized_center_error,
    per_attribute,
    precision_at,
    precision_curve,
    success_curve,
    success_rate,
    summarize,
    valid_frames,
)
from .protocols import PROTOCOLS, evaluate_boxes, score_sequence  # noqa: F401
from .render import format_table  # noqa: F401
from .report import ReportOptions, build_report  # noqa: F401
from .report_data import Report  # noqa: F401
from .results import is_done, read_boxes, read_times, write_boxes, write_result, write_times  # noqa: F401

__all__ = [
    "PRECISION_THRESHOLDS", "SUCCESS_THRESHOLDS", "PRECISION_AT_PX", "NORM_PRECISION_THRESHOLDS",
    "NORM_PRECISION_AT", "center_error", "iou", "valid_frames", "precision_curve", "success_curve",
    "precision_at", "auc", "normalized_center_error", "norm_precision_curve", "norm_precision_auc",
    "average_overlap", "success_rate",
    "SequenceScore", "Summary", "evaluate_sequence", "summarize", "per_attribute",
    "write_boxes", "write_times", "write_result", "is_done", "read_boxes", "read_times",
    "build_report", "ReportOptions", "Report", "format_table", "protocols", "PROTOCOLS", "score_sequence", "evaluate_boxes",
]
