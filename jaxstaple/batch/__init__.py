"""Batched tracking: the jitted B-lane program (`program`, JAX) and the host scheduler that feeds it
(`scheduler`). The names below are re-exported so `jaxstaple.batch.<name>` is the one path to use."""
from .program import BATCH_AXIS, advance_fn, default_key, empty_state, lane_params, num_traces
from .scheduler import GeometryScheduler, Job, LaneResult, LaneScheduler, tail_widths, track_batch

__all__ = ["Job", "LaneResult", "LaneScheduler", "GeometryScheduler", "advance_fn", "empty_state", "default_key",
           "track_batch", "tail_widths", "num_traces", "lane_params", "BATCH_AXIS"]
