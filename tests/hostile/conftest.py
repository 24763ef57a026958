"""Fixtures of the hostile tables (pytest finds them here, no import needed)."""
from __future__ import annotations

import types
from typing import NamedTuple

import numpy as np
import pytest

import jaxstaple


class StubOut(NamedTuple):
    box_xywh: np.ndarray
    reliable: np.ndarray


class StubTracker:
    """init/step as api.Tracker, moving the box one pixel right per frame; `on_step(t)` runs first."""

    def __init__(self, on_step=None):
        self.on_step = on_step

    def init(self, frame, box):
        return (0, np.asarray(box, np.float32))

    def step(self, state, frame):
        t, box = state
        if self.on_step is not None:
            self.on_step(t + 1)
        box = box + np.float32([1, 0, 0, 0])
        return (t + 1, box), StubOut(box, np.asarray(True))


@pytest.fixture
def stub_tracker(monkeypatch):
    """`jaxstaple track` builds a StubTracker instead of compiling (make_tracker is looked up on the
    package at run time); set `.on_step` on the returned namespace to act on a frame."""
    stub = types.SimpleNamespace(on_step=None, made=0)

    def make(cfg, geometry=None):
        stub.made += 1
        return StubTracker(lambda t: stub.on_step and stub.on_step(t))
    monkeypatch.setattr(jaxstaple, "make_tracker", make)
    return stub
