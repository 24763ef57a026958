"""What a lane scheduler counts while it runs: `LaneStats`, one record that adds with `+`.

    total = sum((scheduler.stats for scheduler in schedulers), LaneStats())

It holds plain numbers only (no JAX, nothing device-side), so it pickles across process pipes and
Ray, and importing it loads no JAX.
"""
from __future__ import annotations

import dataclasses

__all__ = ["LaneStats"]


@dataclasses.dataclass
class LaneStats:
    """Counts and seconds of one lane scheduler (or the sum of several).

    calls: `advance` calls; lane_frames: frames tracked; lane_slots: the lanes of every call, busy or
    idle (1 - lane_frames / lane_slots is the idle fraction); device_s: time in `advance`, boxes back on
    the host; wait_s: time waiting for frames; pack_s: padding frames into the canvas, or cutting crops;
    warm_up_s: the empty calls that compile (the first, a tail width's, a crop fallback's);
    pixel_bytes: bytes of frame pixels handed to `advance`; shrinks: moves to fewer lanes in a run's
    tail; fallback_calls / fallback_lanes: crop calls run on a larger program because some lane's
    reads did not fit the crop (and the lanes that did not); crop_programs: crop sizes compiled."""

    calls: int = 0
    lane_frames: int = 0
    device_s: float = 0.0
    wait_s: float = 0.0
    pack_s: float = 0.0
    warm_up_s: float = 0.0
    pixel_bytes: int = 0
    lane_slots: int = 0
    shrinks: int = 0
    fallback_calls: int = 0
    fallback_lanes: int = 0
    crop_programs: int = 0

    def __add__(self, other: LaneStats) -> LaneStats:
        if not isinstance(other, LaneStats):
            return NotImplemented
        return LaneStats(*(getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self)))

    def count_call(self, width: int, num_active: int, pixel_bytes: int, seconds: float) -> None:
        """One `advance` call of `width` lanes, `num_active` of them tracking, that moved `pixel_bytes`
        of frame pixels and took `seconds`."""
        self.calls += 1
        self.lane_frames += num_active
        self.lane_slots += width
        self.pixel_bytes += int(pixel_bytes)
        self.device_s += seconds
