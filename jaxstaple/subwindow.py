"""Sub-window extraction: a region of traced size around a float centre, resampled to a static size.

Like Staple's getSubwindow, pixels outside the frame replicate the border. Unlike it, sampling is
continuous (the centre is not rounded) and a shrunk region is anti-aliased by averaging `taps` x `taps`
bilinear samples per output pixel, in place of OpenCV's INTER_AREA.
"""
from __future__ import annotations

import jax.numpy as jnp

__all__ = ["sample_positions", "get_subwindow"]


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


def _bilinear_taps(pos, n: int):
    """Bilinear neighbours along one axis with border replication: (i0, i1, w1), each [len(pos)]."""
    p = jnp.clip(pos, 0.0, n - 1.0)
    i0f = jnp.floor(p)
    i0 = i0f.astype(jnp.int32)
    return i0, jnp.minimum(i0 + 1, n - 1), p - i0f


def get_subwindow(frame, center_yx, source_hw, out_hw: tuple[int, int], taps: int = 2):
    """Crop `source_hw` pixels around `center_yx` and resample them to `out_hw`.

    frame: uint8[H, W, C] (or float32); center_yx: float32[2]; source_hw: float32[2] (> 0).
    Returns float32[out_h, out_w, C] in the frame's value range (0..255 for uint8).
    Cost: 4 * taps^2 gathers of out_h x out_w pixels, independent of the frame size (one 2-D gather per
    sub-sample was measured ~20x faster on CPU than one gather of all sub-samples at once).
    """
    H, W = frame.shape[0], frame.shape[1]
    oh, ow = out_hw
    acc = jnp.zeros((oh, ow, frame.shape[2]), jnp.float32)
    for ty in range(taps):
        y0, y1, wy = _bilinear_taps(sample_positions(center_yx[0], source_hw[0], oh, taps, ty), H)
        wy = wy[:, None, None]
        for tx in range(taps):
            x0, x1, wx = _bilinear_taps(sample_positions(center_yx[1], source_hw[1], ow, taps, tx), W)
            wx = wx[None, :, None]
            px = lambda yi, xi: frame[yi[:, None], xi[None, :]].astype(jnp.float32)
            top = px(y0, x0) * (1 - wx) + px(y0, x1) * wx
            bottom = px(y1, x0) * (1 - wx) + px(y1, x1) * wx
            acc = acc + top * (1 - wy) + bottom * wy
    return acc / (taps * taps)
