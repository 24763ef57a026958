"""The report as a tree of frozen dataclasses: `Report` -> `TrackerReport` -> `SequenceReport`, with the
dataset, thresholds, coverage and comparisons beside them. `scoring.report.build_report` fills it,
`scoring.render` reads it by attribute, and `Report.to_dict()` is report.json's content.

The fields are declared in report.json's key order and hold the numbers already rounded (scores to 6
decimals, thresholds to 4, FPS to 2; NaN as None), so `to_dict()` only changes containers: a field
made with `_omitted_when_none()` leaves its key out when it is None (the keys that appear only when
they say something: protocol, unscored, external, errors, damaged).
"""
from __future__ import annotations

import dataclasses
from typing import Any

from .compare import BootstrapSettings, Comparison
from .protocols import Protocol

__all__ = ["Report", "TrackerReport", "SequenceReport", "ScoreSummary", "DatasetInfo", "LoadFailure", "Thresholds",
           "Coverage", "DamagedFrame", "DamagedRecord", "ReportComparison", "plain"]

Curve = list  # list[float | None], one value per threshold


def _omitted_when_none() -> Any:
    return dataclasses.field(default=None, metadata={"omit_when_none": True})


def plain(value: Any) -> Any:
    """JSON-ready containers of `value`: dataclasses as dicts in field order (a `to_dict()` wins),
    mappings as dicts, tuples and lists as lists; scalars unchanged."""
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _fields_dict(value)
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def _fields_dict(obj: Any) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None and f.metadata.get("omit_when_none"):
            continue
        out[f.name] = plain(value)
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class ScoreSummary:
    """Means over sequences (a tracker's overall numbers, or one attribute's): curves over
    `Thresholds`; the *_pooled numbers over all valid frames (got10k's way)."""

    num_sequences: int
    precision_20: float | None
    auc: float | None
    precision_curve: Curve
    success_curve: Curve
    norm_precision: float | None
    norm_precision_auc: float | None
    ao: float | None
    sr50: float | None
    sr75: float | None
    norm_precision_curve: Curve | None
    ao_pooled: float | None
    sr50_pooled: float | None
    sr75_pooled: float | None
    num_valid_frames: int


@dataclasses.dataclass(frozen=True, kw_only=True)
class SequenceReport:
    """One tracker on one sequence; the scores are None when no frame has valid ground truth."""

    num_frames: int
    num_valid: int
    precision_20: float | None
    auc: float | None
    fps: float | None
    precision_curve: Curve
    success_curve: Curve
    norm_precision: float | None
    norm_precision_auc: float | None
    ao: float | None
    sr50: float | None
    sr75: float | None
    norm_precision_curve: Curve | None


@dataclasses.dataclass(frozen=True, kw_only=True)
class DamagedFrame:
    index: int | None
    why: str | None


@dataclasses.dataclass(frozen=True, kw_only=True)
class DamagedRecord:
    """A result tracked through damaged frames (OUT/<tracker>/damaged/<seq>.json)."""

    count: int | None
    frames: list[DamagedFrame]


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrackerReport(ScoreSummary):
    """One tracker: its overall numbers (over the sequences it has a complete result for), FPS, per
    sequence and per attribute scores, the sequences missing or incomplete. `external`: the --include
    folder it was read from (then `errors`: {sequence: read error}); `damaged`: {sequence: record}
    when some result was tracked through damaged frames; `complete`: it scored every evaluated sequence."""

    fps: float | None
    sequences: dict[str, SequenceReport]
    attributes: dict[str, ScoreSummary]
    missing: list[str]
    incomplete: list[str]
    external: str | None = _omitted_when_none()
    errors: dict[str, str] | None = _omitted_when_none()
    damaged: dict[str, DamagedRecord] | None = _omitted_when_none()
    complete: bool = True


@dataclasses.dataclass(frozen=True, kw_only=True)
class LoadFailure:
    name: str
    message: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class DatasetInfo:
    """What was loaded (every sequence, its attributes, the load failures, the withheld ones) and what
    is scored (num_sequences, num_frames: the scored sequences only). `name`: the plots' 'on <name>',
    '' unless every sequence comes from one dataset. `format`: the layout read (None: 'auto' matched none, or
    several)."""

    name: str
    labels: dict[str, int]
    root: str
    format: str | None
    num_sequences: int
    num_frames: int
    sequences: list[str]
    attributes: dict[str, list[str]]
    load_failures: list[LoadFailure]
    withheld: list[str]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Thresholds:
    """The x axes of the precision (px), success (IoU) and normalized precision curves."""

    precision_px: Curve
    success_iou: Curve
    norm_precision: Curve


@dataclasses.dataclass(frozen=True, kw_only=True)
class Coverage:
    """The evaluated sequences (those any tracker scored) and the trackers that scored fewer."""

    num_evaluated: int
    evaluated: list[str]
    incomplete_trackers: list[str]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ReportComparison:
    """One paired comparison A - B and the settings it was made with; `markdown`: its report.md block."""

    result: Comparison
    tie_tolerance: float
    flip_threshold: float
    bootstrap: BootstrapSettings
    markdown: str

    def to_dict(self) -> dict:
        return {**self.result.as_dict(), "sequences": list(self.result.sequences), "tie_tolerance": self.tie_tolerance,
                "flip_threshold": self.flip_threshold, "bootstrap": plain(self.bootstrap), "markdown": self.markdown}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Report:
    """Every tracker under OUT scored on one dataset. `protocol`: the scoring rules when not the default;
    `skipped_trackers`: tracker folders without any complete result (`unscored`: why, when any)."""

    dataset: DatasetInfo
    thresholds: Thresholds
    trackers: dict[str, TrackerReport]
    protocol: Protocol | None = _omitted_when_none()
    skipped_trackers: list[str]
    unscored: dict[str, str] | None = _omitted_when_none()
    coverage: Coverage
    include_incomplete: bool
    highlight: str | None
    comparisons: list[ReportComparison]
    warnings: list[str] | None = _omitted_when_none()   # what the report's one-line warnings said, in order

    def to_dict(self) -> dict:
        """report.json's content: the same keys in the same order as the fields."""
        return _fields_dict(self)
