"""Progress bars on stderr (no dependency): `Progress` counts items of one job (the frames of
`jaxstaple track`), `SequenceProgress` the sequences of a benchmark run (`jaxstaple eval`), with
messages printed between redraws."""
from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress", "SequenceProgress"]


class Progress:
    """`with Progress(total, "frames") as p: ... p.update(n)` prints `label 120/300 [=====>   ] 85.3 frames/s`.
    Redraws at most 10 times a second; silent when `enabled` is False."""

    def __init__(self, total: int | None, unit: str = "frames", label: str = "", enabled: bool = True,
                 stream: TextIO | None = None):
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

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self._draw(time.perf_counter(), "")
            self.stream.write("\n")
            self.stream.flush()


class SequenceProgress:
    """The benchmark bar of `jaxstaple eval` (`run.evaluation.Progress`): sequences done out of the total,
    frames tracked, wall-clock frames/s, the elapsed time and an ETA, on a stream (stderr).

    Wall-clock frames/s has one definition, the one `eval`'s summary line prints too: frames tracked /
    seconds since the clock started (`restart()`: after compiling), decoding waits included (the
    report's FPS is the tracker's own time per frame). The ETA scales the elapsed time by the frames
    (`total_frames` given) or else the sequences still to go.
    On a terminal the line is redrawn at most every 0.2 s; elsewhere (a log file, CI) a line is
    written when a sequence ends, at most one every `interval` seconds, and the last one at `close()`."""

    def __init__(self, label: str, total: int, *, enabled: bool = True, stream: TextIO | None = None,
                 total_frames: int | None = None, interval: float = 10.0):
        self.label, self.total, self.enabled = label, int(total), bool(enabled)
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.total_frames = None if total_frames is None else int(total_frames)
        self.interval = float(interval)
        self.done = self.failed = self.frames = 0
        self.start = time.perf_counter()
        self.end: float | None = None
        self._last = 0.0
        self._unwritten = False

    def restart(self) -> None:
        """Restart the frames/s clock (after a compilation)."""
        self.start = time.perf_counter()

    def elapsed(self) -> float:
        """Seconds since the clock started, up to `close()` once closed."""
        return max((self.end if self.end is not None else time.perf_counter()) - self.start, 1e-9)

    def eta(self) -> float | None:
        """Seconds still to go at the rate so far (None before anything finished, 0 when all did)."""
        if self.total_frames:
            done, total = self.frames, self.total_frames
        else:
            done, total = self.done + self.failed, self.total
        if done >= total:
            return 0.0
        return None if done <= 0 else self.elapsed() * (total - done) / done

    def line(self) -> str:
        elapsed = self.elapsed()
        width = 20
        filled = int(width * (self.done + self.failed) / self.total) if self.total else width
        bar = "#" * filled + "." * (width - filled)
        failed = f", {self.failed} failed" if self.failed else ""
        eta = self.eta()
        return (f"{self.label} [{bar}] {self.done + self.failed}/{self.total} sequences{failed}, "
                f"{self.frames} frames, {self.frames / elapsed:.1f} frames/s wall clock, "
                f"elapsed {_clock(elapsed)}, ETA {'?' if eta is None else _clock(eta)}")

    def update(self, *, frames: int = 0, done: int = 0, failed: int = 0, force: bool = False) -> None:
        self.frames += frames
        self.done += done
        self.failed += failed
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.tty:
            if force or done or failed or now - self._last >= 0.2:
                self.stream.write("\r" + self.line() + "\033[K")
                self.stream.flush()
                self._last = now
        elif done or failed:
            self._unwritten = True
            # a log gets a line now and then, not one per sequence of a long benchmark
            if force or now - self._last >= self.interval:
                self._write_line(now)

    def _write_line(self, now: float) -> None:
        self.stream.write(self.line() + "\n")
        self.stream.flush()
        self._last, self._unwritten = now, False

    def note(self, message: str) -> None:
        """A message on its own line (the bar is redrawn after it)."""
        if not self.enabled:
            return
        self.stream.write(("\r\033[K" if self.tty else "") + message + "\n")
        self.stream.flush()
        if self.tty:
            self.update(force=True)

    def close(self) -> None:
        """Stop the clock and write the last line (on a non-terminal only if it says something new)."""
        if self.end is None:
            self.end = time.perf_counter()
        if self.enabled and self.tty:
            self.stream.write("\r" + self.line() + "\033[K\n")
            self.stream.flush()
        elif self.enabled and self._unwritten:
            self._write_line(time.perf_counter())


def _clock(seconds: float) -> str:
    """'m:ss' (or 'h:mm:ss') of a duration."""
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    return f"{h}:{rem // 60:02d}:{rem % 60:02d}" if h else f"{rem // 60}:{rem % 60:02d}"
