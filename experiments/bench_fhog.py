"""How long does the jitted FHOG take on the tracker's shapes (CPU): translation patch and 33 scale patches?

Run: python experiments/bench_fhog.py
"""
from __future__ import annotations

import time

import jax
import numpy as np

from jaxstaple.core.features.fhog import fhog


def _time(fn, x, reps: int = 200) -> float:
    """(median, min) wall time in ms of fn(x) over reps calls (after compile + warm-up)."""
    jax.block_until_ready(fn(x))
    for _ in range(10):
        jax.block_until_ready(fn(x))
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(x))
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times))


def main() -> None:
    rng = np.random.default_rng(0)
    single = jax.jit(fhog)
    batched = jax.jit(jax.vmap(fhog))
    cases = [
        ("fhog float32[152,152,3]", single, rng.uniform(0, 255, (152, 152, 3))),
        ("fhog float32[152,152]", single, rng.uniform(0, 255, (152, 152))),
        ("vmap fhog float32[33,32,32,3]", batched, rng.uniform(0, 255, (33, 32, 32, 3))),
        ("vmap fhog float32[33,32,64,3]", batched, rng.uniform(0, 255, (33, 32, 64, 3))),
    ]
    for name, fn, x in cases:
        x = jax.device_put(x.astype(np.float32))
        med, best = _time(fn, x)
        print(f"{name:34s} median {med:7.3f} ms   min {best:7.3f} ms")


if __name__ == "__main__":
    main()
