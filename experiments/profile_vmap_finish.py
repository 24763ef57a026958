"""What vmap adds to a step's `finish` (issue 22 item 3): the vmapped finish at B lanes, per lane, beside
the same with one suspect removed at a time (monkeypatched here only, to measure; not a change).

    python experiments/profile_vmap_finish.py [--batch 1,4,16] [--reps 20] [--tracker staple]

Variants: `as is`; `no scale re-crop` (update_scale_filter's lax.cond, a select under vmap that runs the
second 33-sample extraction on every lane, replaced by the search's samples: what a cond lifted to "any
lane changed scale" would cost when no lane changed); `no re-crop, no hist scatter` (additionally the two
histogram scatters replaced by zeros).
"""
from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp

import jaxstaple as js
from jaxstaple.core import scale
from jaxstaple.core import tracker as T
from jaxstaple.io.synthetic import make_sequence


def _update_scale_reuse(config, geometry, state, frame, located, search, lr_mult, params=None):
    p = T._params(config, params)
    new_num_f, new_den_f = scale.train(search.samples, scale.scale_labels_f(config.num_scales, p.scale_sigma_factor))
    return scale.update(state.scale_num_f, state.scale_den_f, new_num_f, new_den_f, p.learning_rate_scale * lr_mult)


def _update_hist_none(config, geometry, state, patch, sizes, lr_mult, params=None):
    return state.fg_hist * 0.5, state.bg_hist * 0.5


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", default="1,4,16")
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--tracker", default="staple")
    args = ap.parse_args(argv)
    config = js.configs.by_name(args.tracker)
    seq = make_sequence(3, (720, 1280), (100, 100), seed=3)
    trk = js.make_tracker(config)
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    geometry, p = trk.active_geometry, trk.params
    table, _ = js.api.color_table_for(config)
    frame = jnp.asarray(seq.frames[1])
    located = jax.jit(lambda s, f, p: T.locate(config, geometry, s, f, p))(state, frame, p)
    orig_scale, orig_hist = T.update_scale_filter, T.update_histograms
    variants = {"as is": (orig_scale, orig_hist), "no scale re-crop": (_update_scale_reuse, orig_hist),
                "no re-crop, no hist scatter": (_update_scale_reuse, _update_hist_none)}
    for b in (int(v) for v in args.batch.split(",")):
        lanes = (lambda a: a) if b == 1 else (lambda a: jnp.broadcast_to(a, (b,) + a.shape) + jnp.zeros((), a.dtype))
        args_b = jax.tree.map(lanes, (state, frame, located, p))
        fns = {}
        for name, (us, uh) in variants.items():
            T.update_scale_filter, T.update_histograms = us, uh
            fn = lambda s, f, l, p: T.finish(config, geometry, s, f, l, table, p)  # noqa: E731
            fn = jax.jit(fn if b == 1 else jax.vmap(fn))
            jax.block_until_ready(fn(*args_b))   # trace with this variant patched in
            fns[name] = fn
        T.update_scale_filter, T.update_histograms = orig_scale, orig_hist
        times = {k: [] for k in fns}
        for _ in range(args.reps):
            for k, fn in fns.items():
                t0 = time.perf_counter()
                jax.block_until_ready(fn(*args_b))
                times[k].append(time.perf_counter() - t0)
        print(f"B={b:3d} " + "  ".join(f"{k}: {1e3 * statistics.median(v) / b:6.3f} ms/lane" for k, v in times.items()),
              flush=True)


if __name__ == "__main__":
    main()
