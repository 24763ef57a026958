"""Sub-window extraction: a region of traced size around a float centre, resampled to a static size.

Like Staple's getSubwindow, pixels outside the frame replicate the border. Unlike it, sampling is
continuous (the centre is not rounded) and a shrunk region is anti-aliased by averaging `taps` x `taps`
bilinear samples per output pixel, in place of OpenCV's INTER_AREA.

`frame` may be a `core.crops.Crop` (a window of the frame and where it sits): positions are computed and
clamped in frame coordinates exactly as for the whole frame, and only the integer gather indices are
shifted by the crop's origin, so a crop that holds every pixel read gives bit-identical patches (batch
crops, docs/batch.md). The NumPy twins (reference/) take whole frames only.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["sample_positions", "get_subwindow", "get_subwindows"]


def sample_positions(center, size, num_out: int, taps: int, tap: int):
    """Source coordinates, along one axis, of sub-sample `tap` of each of `num_out` output pixels.

    center: float32[] centre in pixel-index coordinates (pixel r spans [r - 0.5, r + 0.5]);
    size: float32[] source extent in pixels. Output pixel j covers
    [center - size/2 + j*f, center - size/2 + (j+1)*f), f = size/num_out, split into `taps` equal parts;
    the sample sits at the centre of part `tap`. Returns float32[num_out].
    """
    f = size / num_out
    j = jnp.arange(num_out, dtype=jnp.float32)
    return center - size / 2 + (j + (tap + 0.5) / taps) * f


def _is_crop(frame) -> bool:
    """Whether `frame` is a `core.crops.Crop` (pixels + origin_yx). Duck-typed: crops.py sits above this
    module (its read_region uses the tracker). A Python test on the pytree's type: static under jit/vmap."""
    return hasattr(frame, "origin_yx") and hasattr(frame, "pixels")


def _pixels_and_shift(frame, valid_hw):
    """(pixel array, per-axis index shift or None, valid extent (H, W)) of a frame or a `Crop`."""
    if _is_crop(frame):
        if valid_hw is None:
            raise ValueError("a crops.Crop needs valid_hw: the real frame size it was cut from")
        return frame.pixels, jnp.asarray(frame.origin_yx, jnp.int32), (valid_hw[0], valid_hw[1])
    hw = (frame.shape[0], frame.shape[1]) if valid_hw is None else (valid_hw[0], valid_hw[1])
    return frame, None, hw


def _shifted(indices, shift, axis: int):
    """Frame indices -> indices into the crop (unchanged for a whole frame)."""
    return indices if shift is None else indices - shift[axis]


def _materialised(x):
    """x, bit-exact, computed once into its own buffer. XLA:CPU drops `optimization_barrier` before
    fusion and duplicates cheap producers (here: the gathers) into every consumer; a divide counts as
    expensive and is not duplicated, so divide by a runtime 1 (as features/fhog.py does)."""
    return x / (x == x).astype(x.dtype)


def _bilinear_taps(pos, n):
    """Bilinear neighbours along one axis with border replication at the valid extent `n` (int or
    traced float32[]): (i0, i1, w1), each [len(pos)]."""
    last = jnp.asarray(n, jnp.float32) - 1.0
    p = jnp.clip(pos, 0.0, last)
    i0f = jnp.floor(p)
    i1f = jnp.minimum(i0f + 1.0, last)
    return i0f.astype(jnp.int32), i1f.astype(jnp.int32), p - i0f


def get_subwindow(frame, center_yx, source_hw, out_hw: tuple[int, int], taps: int = 1, valid_hw=None):
    """Crop `source_hw` pixels around `center_yx` and resample them to `out_hw`.

    frame: uint8[H, W, C] (or float32), or a `crops.Crop` of it; center_yx: float32[2]; source_hw: float32[2] (> 0);
    valid_hw: float32[2], the frame's real size when it is padded into a larger canvas (batched runs over
    frames of several sizes); borders replicate at that size. Default: the frame's shape.
    Returns float32[out_h, out_w, C] in the frame's value range (0..255 for uint8).
    Cost: 4 * taps^2 gathers of out_h x out_w pixels, independent of the frame size (one 2-D gather per
    sub-sample, not one gather of all sub-samples at once: much faster on CPU; docs/results.md, "Implementation measurements").
    """
    frame, shift, (H, W) = _pixels_and_shift(frame, valid_hw)
    oh, ow = out_hw
    acc = jnp.zeros((oh, ow, frame.shape[2]), jnp.float32)
    for ty in range(taps):
        y0, y1, wy = _bilinear_taps(sample_positions(center_yx[0], source_hw[0], oh, taps, ty), H)
        y0, y1 = _shifted(y0, shift, 0), _shifted(y1, shift, 0)
        wy = wy[:, None, None]
        for tx in range(taps):
            x0, x1, wx = _bilinear_taps(sample_positions(center_yx[1], source_hw[1], ow, taps, tx), W)
            x0, x1 = _shifted(x0, shift, 1), _shifted(x1, shift, 1)
            wx = wx[None, :, None]
            px = lambda yi, xi: frame[yi[:, None], xi[None, :]].astype(jnp.float32)
            top = px(y0, x0) * (1 - wx) + px(y0, x1) * wx
            bottom = px(y1, x0) * (1 - wx) + px(y1, x1) * wx
            acc = acc + top * (1 - wy) + bottom * wy
    # Materialise the patch: otherwise XLA fuses the gathers into every consumer (FHOG reads each pixel
    # several times, the colour features again) and recomputes them. The barrier alone does not stop
    # that (XLA drops it before fusion); `_materialised` does (docs/results.md, "Implementation measurements").
    return _materialised(jax.lax.optimization_barrier(acc / (taps * taps)))


def get_subwindows(frame, center_yx, source_hw, out_hw: tuple[int, int], taps: int = 1, valid_hw=None):
    """`get_subwindow` for S regions sharing one centre (the scale samples), as explicit batched gathers.

    frame: as `get_subwindow` (a frame or a `crops.Crop`); source_hw: float32[S, 2].
    Returns float32[S, out_h, out_w, C]. (Explicit gathers, not a vmap of `get_subwindow`, which is
    slower inside the jitted step on CPU.)"""
    frame, shift, (H, W) = _pixels_and_shift(frame, valid_hw)
    oh, ow = out_hw
    pos = jax.vmap(sample_positions, in_axes=(None, 0, None, None, None))
    acc = jnp.zeros((source_hw.shape[0], oh, ow, frame.shape[2]), jnp.float32)
    for ty in range(taps):
        y0, y1, wy = _bilinear_taps(pos(center_yx[0], source_hw[:, 0], oh, taps, ty), H)   # [S, oh]
        y0, y1 = _shifted(y0, shift, 0), _shifted(y1, shift, 0)
        wy = wy[:, :, None, None]
        for tx in range(taps):
            x0, x1, wx = _bilinear_taps(pos(center_yx[1], source_hw[:, 1], ow, taps, tx), W)  # [S, ow]
            x0, x1 = _shifted(x0, shift, 1), _shifted(x1, shift, 1)
            wx = wx[:, None, :, None]
            px = lambda yi, xi: frame[yi[:, :, None], xi[:, None, :]].astype(jnp.float32)
            top = px(y0, x0) * (1 - wx) + px(y0, x1) * wx
            bottom = px(y1, x0) * (1 - wx) + px(y1, x1) * wx
            acc = acc + top * (1 - wy) + bottom * wy
    # Materialise the patch: otherwise XLA fuses the gathers into every consumer (FHOG reads each pixel
    # several times, the colour features again) and recomputes them. The barrier alone does not stop
    # that (XLA drops it before fusion); `_materialised` does (docs/results.md, "Implementation measurements").
    return _materialised(jax.lax.optimization_barrier(acc / (taps * taps)))
