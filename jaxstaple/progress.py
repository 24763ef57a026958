"""A small progress bar on stderr (no dependency): items done, rate, elapsed."""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """`with Progress(total, "frames") as p: ... p.update(n)` prints `label 120/300 [=====>   ] 85.3 frames/s`.
    Redraws at most 10 times a second; silent when `enabled` is False."""

    def __init__(self, total: int | None, unit: str = "frames", label: str = "", enabled: bool = True, stream=None):
        self.total, self.unit, self.label, self.enabled = total, unit, label, enabled
        self.stream = stream or sys.stderr
        self.done = 0
        self._t0 = time.perf_counter()
        self._last = 0.0

    def update(self, n: int = 1, extra: str = "") -> None:
        self.done += n
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or (self.total and self.done >= self.total)):
            self._last = now
            self._draw(now, extra)

    def rate(self) -> float:
        return self.done / max(time.perf_counter() - self._t0, 1e-9)

    def _draw(self, now: float, extra: str) -> None:
        rate = self.done / max(now - self._t0, 1e-9)
        if self.total:
            width = 24
            filled = int(width * min(self.done, self.total) / self.total)
            bar = f"{self.done}/{self.total} [{'=' * filled}{'>' if filled < width else ''}{' ' * (width - filled - 1)}]"
        else:
            bar = f"{self.done}"
        self.stream.write(f"\r{self.label}{' ' if self.label else ''}{bar} {rate:.1f} {self.unit}/s {extra}".rstrip() + " ")
        self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.enabled:
            self._draw(time.perf_counter(), "")
            self.stream.write("\n")
            self.stream.flush()
