"""Batched tracking: the jitted B-lane program (`program`, JAX), the feeds that pack its frames (`feeds`),
the host scheduler that runs jobs through them (`scheduler`) and what it counts (`stats`). The names below
are re-exported so `jaxstaple.batch.<name>` is the one path to use; they are imported on first use, so
`jaxstaple.batch.stats` (plain numbers, crossing process pipes) loads no JAX."""
from __future__ import annotations

import importlib

_HOMES = {
    "BATCH_AXIS": "program", "LaneInputs": "program", "advance_fn": "program", "default_key": "program",
    "empty_state": "program", "lane_params": "program", "num_traces": "program",
    "forget_programs": "program",
    "FrameFeed": "feeds", "CanvasFeed": "feeds", "CropFeed": "feeds",
    "GeometryScheduler": "scheduler", "Job": "scheduler", "LaneResult": "scheduler", "LaneScheduler": "scheduler",
    "tail_widths": "scheduler", "track_batch": "scheduler", "crop_class": "scheduler",
    "LaneStats": "stats",
}

__all__ = list(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
