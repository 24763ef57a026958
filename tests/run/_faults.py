"""Fault injection for the engine tests: frame hooks a test hands to an engine's constructor
(`RayEngine(hook=...)`, `ProcsEngine(hook=...)`, `LocalEngine(..., hook=...)`; `jaxstaple.run.tasks`).

A hook is `hook(job, frames) -> frames`, called where a job's frames are opened (in a worker process or
Ray actor), so it must pickle: these are plain classes, and a test that ships them to Ray actors
registers this module to be pickled by value (`by_value`), since the actors cannot import tests/.
"""
from __future__ import annotations

import os
import time

__all__ = ["SlowFrames", "ExitOnce", "FailOn", "by_value"]


class _Wrapped:
    """A frame iterator that runs `before(n)` before frame n and passes `damaged` / `close` through."""

    def __init__(self, frames, before):
        self._frames, self._before, self._n = frames, before, 0

    @property
    def damaged(self):
        return self._frames.damaged

    def __iter__(self):
        return self

    def __next__(self):
        self._before(self._n)
        self._n += 1
        return next(self._frames)

    def close(self):
        self._frames.close()


class SlowFrames:
    """Every frame of every job `delay` seconds late (so that a stop lands mid-run)."""

    def __init__(self, delay: float):
        self.delay = float(delay)

    def __call__(self, job, frames):
        return _Wrapped(frames, lambda n: time.sleep(self.delay))


class ExitOnce:
    """The process exits (os._exit(1)) before frame `at` of sequence `name`, the first time only: the
    file `marker` is created first, and a process that finds it there goes on."""

    def __init__(self, name: str, marker, at: int = 2):
        self.name, self.marker, self.at = name, str(marker), int(at)

    def __call__(self, job, frames):
        if job.seq.name != self.name:
            return frames

        def before(n):
            if n != self.at:
                return
            try:
                with open(self.marker, "x"):
                    pass
            except FileExistsError:
                return
            os._exit(1)
        return _Wrapped(frames, before)


class FailOn:
    """Frame `at` of sequence `name` raises OSError(message): that job fails alone, with the message."""

    def __init__(self, name: str, at: int, message: str):
        self.name, self.at, self.message = name, int(at), message

    def __call__(self, job, frames):
        if job.seq.name != self.name:
            return frames

        def before(n):
            if n == self.at:
                raise OSError(self.message)
        return _Wrapped(frames, before)


def by_value():
    """Have Ray pickle this module's classes by value (its actors cannot import tests/)."""
    import sys

    import ray.cloudpickle
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
