"""Fixtures of the hostile tables (pytest finds them here, no import needed)."""
from __future__ import annotations

import types

import pytest
from _fixtures import StubTracker

import jaxstaple


@pytest.fixture
def stub_tracker(monkeypatch):
    """`jaxstaple track` builds a StubTracker instead of compiling (make_tracker is looked up on the
    package at run time); set `.on_step` on the returned namespace to act on a frame."""
    stub = types.SimpleNamespace(on_step=None, made=0)

    def make(cfg, geometry=None):
        stub.made += 1
        return StubTracker(on_step=lambda t: stub.on_step and stub.on_step(t))
    monkeypatch.setattr(jaxstaple, "make_tracker", make)
    return stub
