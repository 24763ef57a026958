"""SHA-256 of the lowered step (`jax.jit(tracker.step).lower(...).as_text()`) of presets on one small geometry.

Answers: is a change that should leave a preset alone (a new switch, off) byte-for-byte the same program?
Run it on the commit before and after, and compare the printed hashes:

    PYTHONPATH=OLD python experiments/tools/step_hash.py staple ours
    PYTHONPATH=NEW python experiments/tools/step_hash.py staple ours

The geometry is the default (bucketed) one of a 20 x 16 box in a 96 x 128 frame at fixed_area 64^2 (the tests'
SMALL_64); the Color Names table is the fallback's (no $JAXSTAPLE_COLOR_NAMES needed).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import os

os.environ.pop("JAXSTAPLE_COLOR_NAMES", None)

import jax  # noqa: E402
import numpy as np  # noqa: E402

from jaxstaple import configs  # noqa: E402
from jaxstaple.core import tracker  # noqa: E402
from jaxstaple.core.features.color_names import color_table_for  # noqa: E402
from jaxstaple.core.geometry import geometry_for  # noqa: E402


def step_text(name: str, box=(50.0, 40.0, 16.0, 20.0), frame_hw=(96, 128), **overrides) -> str:
    """The lowered StableHLO text of the preset's step (state from init on a zero frame)."""
    cfg = dataclasses.replace(configs.by_name(name), fixed_area=64.0**2, **overrides)
    static, params = cfg.static(), cfg.params()
    geometry = geometry_for(cfg, box, frame_hw)
    table, _ = color_table_for(static)
    frame = np.zeros(frame_hw + (3,), np.uint8)
    init = jax.jit(lambda f, b, p: tracker.init(static, geometry, f, b, color_table=table, params=p))
    state = init(frame, np.asarray(box, np.float32), params)
    step = jax.jit(lambda s, f, p: tracker.step(static, geometry, s, f, table, params=p))
    return step.lower(state, frame, params).as_text()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("presets", nargs="+", help="preset names (jaxstaple.configs.PRESETS)")
    args = parser.parse_args()
    for name in args.presets:
        text = step_text(name)
        print(f"{name}: sha256 {hashlib.sha256(text.encode()).hexdigest()} ({len(text)} characters)")


if __name__ == "__main__":
    main()
