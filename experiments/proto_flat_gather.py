"""Prototype (issue 22 item 3, not used by the tracker): the frame gathers of a crop under vmap with one
flat index per pixel (lane * H * W + y * W + x into the B frames flattened to [B*H*W, C]) instead of the
(lane, y, x) index triples that vmap makes of `frame[y[:, None], x[None, :]]`.

    python experiments/proto_flat_gather.py [--batch 1,4,16] [--reps 40]

Times jaxstaple.core.subwindow.get_subwindow (translation crop, 148x148, 1 tap) and get_subwindows
(33 scale samples, 20x20, 2 taps) vmapped over B different frames, beside the same arithmetic with the
flat gather (`jax.custom_batching.custom_vmap`), checks the outputs are identical, prints ms per lane.
"""
from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax import custom_batching

from jaxstaple.core.subwindow import _bilinear_taps, _materialised, get_subwindow, get_subwindows, sample_positions


@custom_batching.custom_vmap
def _pixels(frame, yi, xi):
    """frame[yi[..., :, None], xi[..., None, :]] as float32 for index vectors yi [..., oh], xi [..., ow]."""
    return frame[yi[..., :, None], xi[..., None, :]].astype(jnp.float32)


@_pixels.def_vmap
def _pixels_vmap(axis_size, in_batched, frame, yi, xi):
    frame, yi, xi = (x if b else jnp.broadcast_to(x, (axis_size,) + x.shape) for x, b in zip((frame, yi, xi), in_batched))
    _, h, w, c = frame.shape
    lane = (jnp.arange(axis_size, dtype=jnp.int32) * (h * w)).reshape((axis_size,) + (1,) * (yi.ndim - 1))
    flat = (lane + yi * w)[..., :, None] + xi[..., None, :]
    return frame.reshape(-1, c)[flat].astype(jnp.float32), True


def get_subwindows_flat(frame, center_yx, source_hw, out_hw, taps=1, valid_hw=None):
    """get_subwindows with `_pixels` for the gathers (same arithmetic, same order)."""
    H, W = (frame.shape[0], frame.shape[1]) if valid_hw is None else (valid_hw[0], valid_hw[1])
    oh, ow = out_hw
    pos = jax.vmap(sample_positions, in_axes=(None, 0, None, None, None))
    acc = jnp.zeros((source_hw.shape[0], oh, ow, frame.shape[2]), jnp.float32)
    for ty in range(taps):
        y0, y1, wy = _bilinear_taps(pos(center_yx[0], source_hw[:, 0], oh, taps, ty), H)
        wy = wy[:, :, None, None]
        for tx in range(taps):
            x0, x1, wx = _bilinear_taps(pos(center_yx[1], source_hw[:, 1], ow, taps, tx), W)
            wx = wx[:, None, :, None]
            top = _pixels(frame, y0, x0) * (1 - wx) + _pixels(frame, y0, x1) * wx
            bottom = _pixels(frame, y1, x0) * (1 - wx) + _pixels(frame, y1, x1) * wx
            acc = acc + top * (1 - wy) + bottom * wy
    return _materialised(jax.lax.optimization_barrier(acc / (taps * taps)))


def get_subwindow_flat(frame, center_yx, source_hw, out_hw, taps=1, valid_hw=None):
    return get_subwindows_flat(frame, center_yx, source_hw[None], out_hw, taps, valid_hw)[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", default="1,4,16")
    ap.add_argument("--reps", type=int, default=40)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    hw = jnp.asarray([720.0, 1280.0], jnp.float32)
    factors = jnp.asarray(1.02, jnp.float32) ** (16 - jnp.arange(33.0))
    for b in (int(v) for v in args.batch.split(",")):
        frames = jnp.asarray(rng.integers(0, 256, (b, 720, 1280, 3), dtype=np.uint8))
        centers = jnp.asarray(rng.uniform([200, 200], [520, 1080], (b, 2)).astype(np.float32))
        t_src = jnp.full((b, 2), 200.0, jnp.float32)
        s_src = 100.0 * jnp.broadcast_to(factors[None, :, None], (b, 33, 2))
        hws = jnp.broadcast_to(hw, (b, 2))
        cases = {
            "trans old": (lambda f, c, s, v: get_subwindow(f, c, s, (148, 148), 1, v), t_src),
            "trans flat": (lambda f, c, s, v: get_subwindow_flat(f, c, s, (148, 148), 1, v), t_src),
            "scale old": (lambda f, c, s, v: get_subwindows(f, c, s, (20, 20), 2, v), s_src),
            "scale flat": (lambda f, c, s, v: get_subwindows_flat(f, c, s, (20, 20), 2, v), s_src),
        }
        fns = {k: (jax.jit(jax.vmap(fn)), src) for k, (fn, src) in cases.items()}
        outs = {k: np.asarray(fn(frames, centers, src, hws)) for k, (fn, src) in fns.items()}
        same = {k: bool(np.array_equal(outs[k + " old"], outs[k + " flat"])) for k in ("trans", "scale")}
        times = {k: [] for k in fns}
        for _ in range(args.reps):
            for k, (fn, src) in fns.items():
                t0 = time.perf_counter()
                jax.block_until_ready(fn(frames, centers, src, hws))
                times[k].append(time.perf_counter() - t0)
        print(f"B={b:3d} " + "  ".join(f"{k}: {1e3 * statistics.median(v) / b:6.3f}" for k, v in times.items())
              + f"  ms/lane; identical: {same}", flush=True)


if __name__ == "__main__":
    main()
