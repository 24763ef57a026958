"""What a run returns: `RunSummary` (`evaluate` and `sweep`), with one `TrackerRun` per tracker of an
evaluation and a `SweepRun` for a sweep's grid. Read by attribute; the CLI prints from it."""
from __future__ import annotations

import dataclasses

from ..datasets import Failure
from ..scoring.report_data import Report
from .tasks import EngineStats

__all__ = ["RunSummary", "TrackerRun", "SettingRun", "SweepRun"]


@dataclasses.dataclass
class TrackerRun:
    """One tracker of an `evaluate` run.

    done: sequences tracked by this run; skipped: already complete; failed: {sequence: message};
    damaged: {sequence: damaged frames tracked} (with accept_damaged); frames: of the sequences done;
    seconds: wall time of the tracking, after compile_s (the progress bar's clock, so frames / seconds is
    the bar's frames/s); stats: the engine's (the lane scheduler's, summed over workers with procs > 1).
    """

    done: list[str] = dataclasses.field(default_factory=list)
    skipped: list[str] = dataclasses.field(default_factory=list)
    failed: dict[str, str] = dataclasses.field(default_factory=dict)
    damaged: dict[str, int] = dataclasses.field(default_factory=dict)
    frames: int = 0
    seconds: float = 0.0
    compile_s: float = 0.0
    stats: EngineStats = dataclasses.field(default_factory=EngineStats)


@dataclasses.dataclass
class SettingRun:
    """One setting of a sweep: its result folder name, its {field: value}, and its sequences done (this
    run), skipped (already complete) and failed ({sequence: message})."""

    name: str
    values: dict
    done: list[str] = dataclasses.field(default_factory=list)
    skipped: list[str] = dataclasses.field(default_factory=list)
    failed: dict[str, str] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class SweepRun:
    """A sweep's grid: the preset, each setting, and the run's totals.

    frames: tracked this run; seconds: wall time without compile_s; programs: compiled programs (one per
    geometry met); traces: how often they were traced (once per program and tail width); decoders: frame
    readers opened; stats: the scheduler's. With worker processes or actors, programs and traces are
    each one's (the most of any) and decoders one per job.
    """

    tracker: str
    settings: list[SettingRun]
    frames: int = 0
    seconds: float = 0.0
    compile_s: float = 0.0
    programs: int = 0
    traces: int = 0
    decoders: int = 0
    stats: EngineStats = dataclasses.field(default_factory=EngineStats)


@dataclasses.dataclass
class RunSummary:
    """What `evaluate` and `sweep` return.

    root, out, format: the dataset, the results folder and the format asked for.
    load_failures: the sequences that could not be loaded; failed: one line per failure ('name: message',
      load failures first, then 'tracker/sequence: message' as they ended).
    trackers: {name: TrackerRun} of an evaluation (empty for a sweep); sweep: the grid of a sweep (None for
      an evaluation).
    report: the report of every tracker under OUT (None when not built); report_error: why it could not be
      built or written (one line); withheld: no report is due (a test split's ground truth is withheld).
    """

    root: str
    out: str
    format: str
    load_failures: list[Failure]
    failed: list[str]
    trackers: dict[str, TrackerRun] = dataclasses.field(default_factory=dict)
    sweep: SweepRun | None = None
    report: Report | None = None
    report_error: str | None = None
    withheld: bool = False
