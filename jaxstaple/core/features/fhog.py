"""Felzenszwalb HOG (FHOG) features, as computed by Piotr Dollar's toolbox ``fhog``, in pure JAX.

Pipeline (one image ``float32[H, W]`` or ``float32[H, W, C]``, values 0..255):

1. Gradients per colour channel: central differences in the interior, one-sided at the borders
   (Dollar's ``gradientMag``). Per pixel the channel with the largest squared magnitude wins
   (first channel on ties).
2. Signed orientation ``atan2(gy, gx)`` in ``[0, 2*pi)`` (rows point down), linearly interpolated
   between the two nearest of ``2 * num_orients`` orientation bins whose centres are at
   ``k * pi / num_orients``; votes weighted by the magnitude divided by ``cell_size**2``
   (Dollar's normalisation, which fixes the scale the epsilon below is relative to).
3. Spatial bilinear binning of each vote into the 4 nearest cell centres, cell ``i`` centred at
   ``(i + 0.5) * cell_size - 0.5`` in pixel-index coordinates; votes beyond the outer cell centres
   lose their outside share; pixels beyond ``floor(H / cell_size) * cell_size`` rows (or columns)
   are ignored, but still serve as neighbours in the central differences of step 1.
4. Block normalisation (Felzenszwalb et al. 2010): cell energy ``sum_o (h_o + h_{o+n})**2``,
   block norm ``1 / sqrt(sum of the 2x2 cell energies + eps)`` for every 2x2 block of cells,
   the block-norm grid edge-replicated by one cell (as Dollar's ``hogNormMatrix``: a border cell
   reuses its nearest complete block), so every cell sees 4 blocks, in Dollar's order
   (block whose top-left cell is (y, x), (y-1, x), (y, x-1), (y-1, x-1)). Outputs:
   contrast-sensitive ``0.5 * sum_blocks min(h * n, clip)`` (2n channels), contrast-insensitive
   the same on ``h_o + h_{o+n}`` (n channels), texture ``0.2357 * sum_orients min(h * n, clip)``
   over the 2n sensitive bins, one per block (4 channels).

Output ``float32[H // cell_size, W // cell_size, 3 * num_orients + 4]``, Dollar's channel order
without his all-zero 32nd channel.

Implementation notes (performance on CPU; experiments/bench_fhog.py, figures in docs/results.md):
no scatter and no ``jnp.sum`` reductions. The dense per-pixel votes ``[H, W, 2n]`` are a circular
tent over the bins; the spatial binning along each axis is ``cell_size`` strided slices of the
padded votes with static weights, O(pixels * bins) work instead of the O(pixels * bins * cells) of
a dense interpolation matmul (slower); XLA:CPU's reductions are slower than unrolled adds on these
small shapes, so channel sums are unrolled. ``atan2`` is an
octant reduction plus a polynomial (XLA:CPU's atan2 is not vectorised), and the per-pixel
gradient and orientation are forced into their own buffers (see ``_materialised``) so that they
are not recomputed for each of the 2n bins. All sizes are static (shapes), so ``jax.jit`` and
``jax.vmap`` apply directly.

Known difference from Dollar's ``fhog``: his wrapper calls ``gradientHist`` with ``softBin=-1``,
i.e. nearest-bin (hard) orientation voting; here orientations are interpolated linearly between
the two nearest bins (smoother in the orientation, continuous, hence robust float32/float64
parity). Spatial binning, normalisation and channel order follow his code.
"""
from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = ["fhog"]

# Felzenszwalb's texture-feature weight (about 1/sqrt(18)), as in Dollar's hogChannels.
_TEXTURE_WEIGHT = 0.2357


@functools.cache
def _segment_weights(cell_size: int) -> tuple[np.ndarray, np.ndarray]:
    """Static bilinear weights of the ``cell_size`` pixels of one segment.

    Segment ``k`` holds the pixels whose position in cell units, ``(p + 0.5) / cell_size - 0.5``,
    lies in ``[k - 1, k)``; pixel ``t`` of a segment sits at fraction ``frac[t]`` past centre
    ``k - 1``, so it gives weight ``1 - frac[t]`` to cell ``k - 1`` and ``frac[t]`` to cell ``k``.
    Returns ``(to_lower, to_upper)``, each ``float32[cell_size]``.
    """
    t = np.arange(cell_size, dtype=np.float64)
    frac = (t + cell_size // 2 + 0.5) / cell_size - 0.5
    return (1.0 - frac).astype(np.float32), frac.astype(np.float32)


def _bin_axis(values, axis: int, num_cells: int, cell_size: int):
    """Bilinear binning of ``values`` (length ``num_cells * cell_size`` along ``axis``) into cells.

    After padding, the pixels between the centres of cells ``k - 1`` and ``k`` are the ``k``-th run
    of ``cell_size`` consecutive entries; pixel ``t`` of every run is one strided slice, weighted by
    the static share it gives to cell ``k - 1`` (``to_lower[t]``) or cell ``k`` (``to_upper[t]``).
    Shares falling outside the grid land on the virtual cells -1 and ``num_cells`` and are dropped.
    Strided slices + adds fuse into one XLA loop, which beats both the reshape-and-reduce form
    (XLA:CPU reductions) and a dense interpolation matmul (O(cells) more work) on CPU.
    """
    start = cell_size // 2  # first pixel at or past the centre of cell 0
    pad = [(0, 0)] * values.ndim
    pad[axis] = (cell_size - start, start)
    padded = jnp.pad(values, pad)  # length (num_cells + 1) * cell_size along axis
    to_lower, to_upper = _segment_weights(cell_size)
    span = (num_cells - 1) * cell_size + 1  # slice extent that yields num_cells strided entries
    out = None
    for t in range(cell_size):
        # run k = cell (upper share) for k = 0..num_cells-1; run k + 1 gives cell k its lower share
        upper = lax.slice_in_dim(padded, t, t + span, stride=cell_size, axis=axis)
        lower = lax.slice_in_dim(padded, cell_size + t, cell_size + t + span, stride=cell_size, axis=axis)
        term = float(to_upper[t]) * upper + float(to_lower[t]) * lower
        out = term if out is None else out + term
    return out


def _derivative(image, axis: int):
    """d/d(axis) of float32[H, W, C]: central differences inside, one-sided at both borders."""
    n = image.shape[axis]

    def rows(start, stop):
        return lax.slice_in_dim(image, start, stop, axis=axis)

    return jnp.concatenate(
        [rows(1, 2) - rows(0, 1), 0.5 * (rows(2, n) - rows(0, n - 2)), rows(n - 1, n) - rows(n - 2, n - 1)],
        axis=axis)


def _channel_sum(x, start: int, stop: int):
    """x[..., start:stop].sum(-1) as unrolled adds of slices.

    XLA's CPU reductions (YNNPACK fusions) are slower than plain fused adds for these small grids.
    """
    total = x[..., start]
    for k in range(start + 1, stop):
        total = total + x[..., k]
    return total


@functools.cache
def _atan_coeffs(degree: int = 7) -> tuple[float, ...]:
    """Coefficients c of atan(a) ~= a * sum_k c_k * a**(2k) on a in [0, 1] (least squares, NumPy).

    Degree 7 in a**2 has a maximum error of about 4e-8 rad, below float32 resolution of an angle
    near 2*pi (about 5e-7); XLA's CPU atan2 is not vectorised.
    """
    s = (1.0 - np.cos(np.linspace(0.0, np.pi, 2000))) / 2.0  # a**2 nodes, dense near the ends
    a = np.sqrt(s)
    ratio = np.where(a > 0, np.arctan(a) / np.where(a > 0, a, 1.0), 1.0)
    return tuple(float(c) for c in np.polynomial.polynomial.polyfit(s, ratio, degree, w=a + 1e-3))


def _angle(gy, gx):
    """atan2(gy, gx) mapped to [0, 2*pi] (2*pi only by rounding), by octant reduction + polynomial."""
    ax, ay = jnp.abs(gx), jnp.abs(gy)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    # big == 0 only for a zero gradient: any angle will do (its vote weight is 0), use 0
    a = small / jnp.where(big > 0, big, 1.0)
    s = a * a
    coeffs = _atan_coeffs()
    poly: jax.Array | float = coeffs[-1]
    for c in coeffs[-2::-1]:
        poly = poly * s + c
    r = a * poly  # angle of the reduced vector, [0, pi/4]
    r = jnp.where(ay > ax, 0.5 * math.pi - r, r)  # first quadrant
    r = jnp.where(gx < 0, math.pi - r, r)  # upper half plane
    return jnp.where(gy < 0, 2.0 * math.pi - r, r)


def _materialised(x):
    """x, bit-exact, but computed once into its own buffer by XLA:CPU.

    XLA:CPU fuses cheap elementwise producers into every consumer; the orientation (gradients,
    colour-channel selection, polynomial, quadrant selects) was recomputed for each of the 2n bins
    of the vote tensor. ``lax.optimization_barrier`` is dropped before
    fusion, but a float divide counts as expensive and is not duplicated, so divide by a runtime 1
    (``x == x`` is true for every non-NaN value; a NaN stays NaN).
    """
    return x / (x == x).astype(x.dtype)


# Jitted (inlined by XLA into whatever program calls it, so the result is the same program): a tracker step
# calls fhog 6-8 times, mostly on patches of one shape, and a jitted function's trace and lowering are
# cached per shape, so each shape is traced and lowered once per process instead of at every call site
# (ours' step at 64^2: trace 0.90 -> 0.65 s, lower 0.70 -> 0.56 s; docs/results.md "Test suite").
@functools.partial(jax.jit, static_argnames=("cell_size", "num_orients"))
def fhog(image, cell_size: int = 4, num_orients: int = 9, clip: float = 0.2):
    """FHOG features of one image (Dollar's ``fhog``; see the module docstring).

    Args:
      image: float32[H, W] or float32[H, W, C] (C = 3 for RGB), values in 0..255, H, W >= 2 * cell_size.
      cell_size: static cell size in pixels.
      num_orients: static number of contrast-insensitive orientations n.
      clip: clipping value of the normalised histogram entries.

    Returns:
      float32[H // cell_size, W // cell_size, 3 * n + 4]: channels 0..2n-1 contrast-sensitive
      orientations (bin k at angle k * pi / n, angle = atan2(d/drow, d/dcol)), 2n..3n-1
      contrast-insensitive, 3n..3n+3 texture (one per normalising block).
    """
    image = jnp.asarray(image, jnp.float32)
    if image.ndim == 2:
        image = image[:, :, None]
    height, width = image.shape[0], image.shape[1]
    num_rows, num_cols = height // cell_size, width // cell_size  # h, w of the cell grid
    if num_rows < 2 or num_cols < 2:
        raise ValueError(f"fhog needs H, W >= 2 * cell_size, got {image.shape} with cell_size {cell_size}")
    num_bins = 2 * num_orients

    # channel-last differences measured faster than channel-first planes (no transpose copy)
    gy_all, gx_all = _derivative(image, 0), _derivative(image, 1)  # [H, W, C]
    mag2_all = gy_all * gy_all + gx_all * gx_all
    # strongest channel per pixel; strict '>' keeps the first channel on ties (argmax rule)
    gy, gx, mag2 = gy_all[..., 0], gx_all[..., 0], mag2_all[..., 0]
    for c in range(1, image.shape[2]):
        better = mag2_all[..., c] > mag2
        gy = jnp.where(better, gy_all[..., c], gy)
        gx = jnp.where(better, gx_all[..., c], gx)
        mag2 = jnp.where(better, mag2_all[..., c], mag2)
    # only whole cells are binned (the dropped border pixels still served the differences above)
    used_h, used_w = num_rows * cell_size, num_cols * cell_size
    # computed once (not re-derived from the image by each consumer below)
    gy, gx = _materialised(gy[:used_h, :used_w]), _materialised(gx[:used_h, :used_w])
    mag2 = gy * gy + gx * gx

    mag = jnp.sqrt(mag2) * (1.0 / (cell_size * cell_size))
    pos = _angle(gy, gx) * (num_bins / (2.0 * math.pi))  # orientation in bin units, [0, num_bins]
    pos = _materialised(pos)
    # linear interpolation between the two nearest bins = circular tent of width 1 around each
    # bin centre; pos == num_bins (angle 2*pi after rounding) gives bin 0 weight 1
    dist = jnp.abs(pos[..., None] - jnp.arange(num_bins, dtype=jnp.float32))
    dist = jnp.minimum(dist, num_bins - dist)
    votes = mag[..., None] * jnp.maximum(0.0, 1.0 - dist)  # [Hc, Wc, 2n]

    hist = _bin_axis(votes, 0, num_rows, cell_size)
    hist = _bin_axis(hist, 1, num_cols, cell_size)  # [h, w, 2n] contrast-sensitive
    hist_insens = hist[..., :num_orients] + hist[..., num_orients:]  # [h, w, n]

    energy = _channel_sum(hist_insens * hist_insens, 0, num_orients)  # [h, w]
    block = energy[:-1, :-1] + energy[1:, :-1] + energy[:-1, 1:] + energy[1:, 1:]  # [h-1, w-1]
    # eps keeps textureless blocks (block == 0) at 0 * finite instead of 0 / 0; its value is
    # Dollar's (1e-4 / 4 relative to magnitudes before the 1 / cell_size**2 vote scaling).
    eps = 1e-4 / 4.0 / float(cell_size) ** 4
    inv_norm = lax.rsqrt(block + eps)
    inv_norm = jnp.pad(inv_norm, 1, mode="edge")  # [h+1, w+1]; padded row/col r = block r - 1
    # the 4 blocks of cell (y, x), Dollar's order: top-left cell (y,x), (y-1,x), (y,x-1), (y-1,x-1)
    norms = [inv_norm[1:, 1:, None], inv_norm[:-1, 1:, None], inv_norm[1:, :-1, None],
             inv_norm[:-1, :-1, None]]  # 4 x [h, w, 1]

    sens = [jnp.minimum(hist * n, clip) for n in norms]  # 4 x [h, w, 2n]
    insens = [jnp.minimum(hist_insens * n, clip) for n in norms]  # 4 x [h, w, n]
    texture = [_TEXTURE_WEIGHT * _channel_sum(s, 0, num_bins) for s in sens]  # 4 x [h, w]
    out = jnp.concatenate(
        [0.5 * (sens[0] + sens[1] + sens[2] + sens[3]),
         0.5 * (insens[0] + insens[1] + insens[2] + insens[3]),
         jnp.stack(texture, axis=-1)],
        axis=-1)
    return out.astype(jnp.float32)
