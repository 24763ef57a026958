"""Color Names features (van de Weijer et al., TIP 2009): the w2c lookup table and its per-pixel map.

Two halves:
  * host side (NumPy, no twin): `load_color_names` finds the table (explicit path, else the env
    var JAXSTAPLE_COLOR_NAMES, else a fallback of our own), `read_mat_v5` reads MATLAB v5
    numeric matrices (scipy is not a dependency), `fallback_table` builds the approximation.
    The w2c table must not ship with the project (shared/data/README.md), so it is loaded at run
    time and passed INTO jitted code as an ordinary float32[32768, 11] array.
  * jitted side (twinned in `jaxstaple.reference.features.color_names`): `color_names_map`.

Table layout (both sources): row = floor(R/8) + 32 floor(G/8) + 1024 floor(B/8) (0-based; MATLAB's
im2c adds 1), columns `COLOR_NAMES` = black, blue, brown, grey, green, orange, pink, purple, red,
white, yellow; every row is a probability vector (sums to 1).
"""
from __future__ import annotations

import os
import pathlib
import struct
import warnings
import zlib
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

# Only the jittable map is twinned; the host-side loaders below are public but, having no twin,
# are listed in HOST_API rather than __all__ (tests/test_twins.py walks __all__).
__all__ = ["color_names_map"]
HOST_API = ("COLOR_NAMES", "ColorNamesTable", "load_color_names", "read_mat_v5", "fallback_table",
            "ENV_VAR")

COLOR_NAMES = ("black", "blue", "brown", "grey", "green", "orange", "pink", "purple", "red",
               "white", "yellow")
NUM_BINS = 32 ** 3
ENV_VAR = "JAXSTAPLE_COLOR_NAMES"


class ColorNamesTable(NamedTuple):
    """A Color Names lookup table and where it came from."""

    table: np.ndarray  # float32[32768, 11] host array, rows sum to 1, columns COLOR_NAMES
    source: str  # 'w2c:<path>' (the real table) or 'fallback' (our approximation)


# --------------------------------------------------------------------------------------------
# Jitted side


def color_names_map(image, table, *, num_out=10, drop="grey"):
    """Per-pixel Color Names probabilities by table lookup (SPEC 4.2).

    Each pixel's RGB value (uint8, or float in [0, 255]; floats are clipped to it) selects row
    floor(R/8) + 32 floor(G/8) + 1024 floor(B/8) of `table`.

    The 11 -> 10 reduction is OPEN in SPEC 4.2; here it drops one column, `drop` (default 'grey').
    Because every row sums to 1, the dropped column is exactly 1 - (sum of the other ten): no
    information is lost whichever column goes, the choice only decides which name becomes the
    origin of the 10-d space (a pixel of that name maps to a near-zero vector, so in a cosine
    similarity it contributes only through the other features). 'grey' is the name of the
    commonest background in our footage (the argmax name of 42% of pixels of the first frames of
    the 10 development sequences: asphalt, concrete, roofs, sky haze), so dropping it makes the
    10-d colour block respond to what is *not* generic grey background, while the template's
    separate grey-intensity channel (SPEC 4.2, the 42nd) keeps the brightness of grey pixels.
    The alternative of SPEC 4.2, the 10-column normalised (projected) table, is not implemented.

    Args:
      image: uint8 or float [H, W, 3] RGB.
      table: float32[32768, 11] (from `load_color_names(...).table`).
      num_out: static, 10 (drop one column) or 11 (the full table, `drop` ignored).
      drop: static, the name in COLOR_NAMES of the column to drop when num_out == 10.
    Returns:
      float32[H, W, num_out], columns in COLOR_NAMES order without the dropped one.
    Static arguments when jitted on its own: `jax.jit(color_names_map, static_argnames=("num_out", "drop"))`.
    """
    columns = _kept_columns(num_out, drop)
    # Integers 0..255 divided by 8 are exact in float32, so uint8 and float inputs share this path.
    rgb = jnp.clip(jnp.asarray(image).astype(jnp.float32), 0.0, 255.0)
    bins = jnp.floor(rgb / 8.0).astype(jnp.int32)
    index = bins[..., 0] + 32 * bins[..., 1] + 1024 * bins[..., 2]
    rows = jnp.take(jnp.asarray(table, jnp.float32), index, axis=0)  # [H, W, 11]
    return _select_columns(rows, columns)


def _select_columns(x, columns):
    """x[..., columns] for static, increasing `columns`, as slices of contiguous runs: indexing with an
    index array compiles to a gather, which XLA:CPU ran far slower than these copies."""
    runs, start = [], None
    for i, c in enumerate(columns):
        if start is None:
            start = c
        if i + 1 == len(columns) or columns[i + 1] != c + 1:
            runs.append(x[..., start:c + 1])
            start = None
    return runs[0] if len(runs) == 1 else jnp.concatenate(runs, axis=-1)


def _kept_columns(num_out, drop):
    if num_out == len(COLOR_NAMES):
        return tuple(range(len(COLOR_NAMES)))
    if num_out != len(COLOR_NAMES) - 1:
        raise ValueError(f"color_names_map: num_out must be 10 or 11, got {num_out}")
    if drop not in COLOR_NAMES:
        raise ValueError(f"color_names_map: drop={drop!r} is not one of {COLOR_NAMES}")
    return tuple(i for i, name in enumerate(COLOR_NAMES) if name != drop)


# --------------------------------------------------------------------------------------------
# Host side: loading

_warned_fallback = False


def load_color_names(path=None, *, allow_fallback=True) -> ColorNamesTable:
    """Load the w2c table from `path`, else from $JAXSTAPLE_COLOR_NAMES, else build the fallback.

    A path (argument or env var) may name a `.npy` file or a MATLAB v5 `.mat` file holding a
    variable `w2c`. A path that is given but does not exist is an error (a typo must not silently
    degrade the features); only when no path is configured at all is the fallback used, with a
    warning issued once per process.

    Returns:
      ColorNamesTable(table float32[32768, 11], source 'w2c:<path>' or 'fallback').
    """
    global _warned_fallback
    if path is None:
        path = os.environ.get(ENV_VAR) or None
    if path is not None:
        path = pathlib.Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"Color Names table not found: {path}")
        if path.suffix.lower() == ".mat":
            variables = read_mat_v5(path)
            if "w2c" not in variables:
                raise ValueError(f"{path}: no numeric variable 'w2c' (found {sorted(variables)})")
            table = variables["w2c"]
        else:
            table = np.load(path, allow_pickle=False)
        table = np.asarray(table)
        if table.shape != (NUM_BINS, len(COLOR_NAMES)):
            raise ValueError(f"{path}: expected a {NUM_BINS} x 11 table, got {table.shape}")
        return ColorNamesTable(table.astype(np.float32), f"w2c:{path}")
    if not allow_fallback:
        raise FileNotFoundError(f"no Color Names table given and ${ENV_VAR} is not set")
    if not _warned_fallback:
        warnings.warn(
            f"Color Names: no w2c table given (argument or ${ENV_VAR}); using jaxstaple's own "
            "fallback approximation (source='fallback'), not van de Weijer's learned table.",
            stacklevel=2)
        _warned_fallback = True
    return ColorNamesTable(fallback_table().astype(np.float32), "fallback")


# MATLAB v5 data types (miXXX) that can hold numeric data, and the array classes (mxXXX) we read.
_MI_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 9: "f8", 12: "i8",
              13: "u8"}
_MI_MATRIX, _MI_COMPRESSED = 14, 15
_MX_DTYPES = {6: "f8", 7: "f4", 8: "i1", 9: "u1", 10: "i2", 11: "u2", 12: "i4", 13: "u4",
              14: "i8", 15: "u8"}
_MX_COMPLEX_FLAG = 0x0800


def read_mat_v5(path) -> dict:
    """Numeric matrices of a MATLAB v5 MAT-file (the `save -v6` / `-v7` formats), by name.

    Reads the 128-byte header (byte order from its 'IM'/'MI' mark), then each top-level data
    element: miCOMPRESSED elements are inflated with zlib, miMATRIX elements of a numeric class
    (double, single, (u)int8..64; real or complex; any number of dimensions) become NumPy arrays
    of that class in MATLAB's column-major layout (so shapes read as in MATLAB). Cells, structs,
    chars, sparse and objects are skipped. v7.3 files are HDF5 and are rejected with a message.
    """
    raw = pathlib.Path(path).read_bytes()
    if len(raw) < 128:
        raise ValueError(f"{path}: too short for a MAT-file")
    mark = raw[126:128]
    if mark == b"IM":
        endian = "<"
    elif mark == b"MI":
        endian = ">"
    else:
        raise ValueError(f"{path}: not a MATLAB v5 MAT-file (no endian mark)")
    version = struct.unpack_from(endian + "H", raw, 124)[0]
    if version != 0x0100:
        raise ValueError(f"{path}: MAT-file version {version:#06x} is not v5 (v7.3 files are HDF5)")
    out = {}
    pos = 128
    while pos + 8 <= len(raw):
        mtype, nbytes, start, next_pos = _read_tag(raw, pos, endian)
        if mtype == _MI_COMPRESSED:
            inner = zlib.decompress(raw[start:start + nbytes])
            itype, inbytes, istart, _ = _read_tag(inner, 0, endian)
            if itype == _MI_MATRIX:
                _store_matrix(inner[istart:istart + inbytes], endian, out)
            next_pos = start + nbytes  # compressed elements are not padded to 8 bytes
        elif mtype == _MI_MATRIX:
            _store_matrix(raw[start:start + nbytes], endian, out)
        pos = next_pos
    return out


def _read_tag(buf, pos, endian):
    """(type, nbytes, data start, next element start) of the data element at buf[pos:]."""
    first = struct.unpack_from(endian + "I", buf, pos)[0]
    if first >> 16:  # small data element: type and size share 4 bytes, data in the next 4
        return first & 0xFFFF, first >> 16, pos + 4, pos + 8
    mtype, nbytes = struct.unpack_from(endian + "II", buf, pos)
    return mtype, nbytes, pos + 8, pos + 8 + nbytes + (-nbytes % 8)


def _read_numeric(buf, pos, endian):
    mtype, nbytes, start, next_pos = _read_tag(buf, pos, endian)
    if mtype not in _MI_DTYPES:
        raise ValueError(f"MAT-file: unexpected data type {mtype} in a numeric sub-element")
    dtype = np.dtype(endian + _MI_DTYPES[mtype])
    return np.frombuffer(buf, dtype, nbytes // dtype.itemsize, start), next_pos


def _store_matrix(buf, endian, out):
    """Parse one miMATRIX body (flags, dims, name, real [, imag]) into out[name] if numeric."""
    flags, pos = _read_numeric(buf, 0, endian)
    mx_class, is_complex = int(flags[0]) & 0xFF, bool(int(flags[0]) & _MX_COMPLEX_FLAG)
    dims, pos = _read_numeric(buf, pos, endian)
    name, pos = _read_numeric(buf, pos, endian)
    if mx_class not in _MX_DTYPES:
        return
    target = np.dtype(_MX_DTYPES[mx_class])  # MATLAB may store doubles as smaller int types
    real, pos = _read_numeric(buf, pos, endian)
    values = real.astype(target)
    if is_complex:
        imag, pos = _read_numeric(buf, pos, endian)
        values = values + 1j * imag.astype(target)
    shape = tuple(int(d) for d in dims)
    out[bytes(name.astype(np.uint8)).decode("ascii")] = values.reshape(shape, order="F")


# --------------------------------------------------------------------------------------------
# Host side: the fallback table

# Prototype colours per name (sRGB 0..255), chosen by hand from common colour-name definitions
# (X11/CSS names and typical focal colours), NOT derived from the w2c table. Several prototypes
# per name cover names that span a range of lightness or hue; the desaturated blue, green and
# brown ones follow the observation that people name low-saturation colours by their hue more
# readily than "grey" (without them 76% of our development pixels came out grey, against 42%
# under w2c).
_PROTOTYPES = {
    "black": [(0, 0, 0), (35, 35, 35)],
    "blue": [(0, 0, 255), (30, 80, 200), (70, 130, 180), (0, 0, 128), (120, 140, 170)],
    "brown": [(139, 69, 19), (110, 70, 40), (160, 110, 60), (120, 100, 80)],
    "grey": [(128, 128, 128), (90, 90, 90), (170, 170, 170)],
    "green": [(0, 160, 0), (0, 100, 0), (60, 180, 75), (150, 200, 80), (85, 107, 47), (110, 130, 90)],
    "orange": [(255, 140, 0), (240, 110, 20)],
    "pink": [(255, 170, 200), (230, 90, 170)],
    "purple": [(128, 0, 128), (150, 80, 200), (90, 40, 110)],
    "red": [(220, 0, 0), (160, 20, 30)],
    "white": [(255, 255, 255), (225, 225, 225)],
    "yellow": [(255, 255, 0), (230, 210, 60)],
}
# Width of the soft assignment in CIELAB units (Delta E 1976), about the spacing of neighbouring
# prototypes: a bin between two names is shared, one near a prototype is named with confidence.
# Checked once against w2c (8..15 give the same argmax; 15 the closest probabilities). With these
# settings the fallback's argmax agrees with w2c's on 71% of the 32768 bins and 65% of the pixels
# of the first frames of the 10 development sequences: a usable stand-in, not a replacement.
_FALLBACK_SIGMA_LAB = 15.0


def _srgb_to_lab(rgb255):
    """CIELAB (D65) of sRGB values in 0..255, float64[..., 3] -> float64[..., 3]."""
    c = np.asarray(rgb255, np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    to_xyz = np.array([[0.4124564, 0.3575761, 0.1804375],
                       [0.2126729, 0.7151522, 0.0721750],
                       [0.0193339, 0.1191920, 0.9503041]])
    xyz = linear @ to_xyz.T / np.array([0.95047, 1.0, 1.08883])
    delta = 6.0 / 29.0
    f = np.where(xyz > delta ** 3, np.cbrt(xyz), xyz / (3 * delta ** 2) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]),
                     200.0 * (f[..., 1] - f[..., 2])], axis=-1)


def fallback_table() -> np.ndarray:
    """jaxstaple's own colour-naming approximation, float64[32768, 11] in the w2c layout.

    Each RGB bin centre (8 i + 3.5 per channel) is converted to CIELAB; its score for a name is
    exp(-d^2 / (2 sigma^2)) with d the Lab distance to that name's nearest prototype colour
    (`_PROTOTYPES`), sigma = 15; scores are normalised to sum to 1 per row (a softmax of
    -d^2 / (2 sigma^2), computed with the row minimum subtracted so nothing underflows).
    """
    centre = 8.0 * np.arange(32) + 3.5
    r, g, b = np.meshgrid(centre, centre, centre, indexing="ij")
    # Row index = r + 32 g + 1024 b: flatten with r fastest.
    rgb = np.stack([r, g, b], axis=-1).transpose(2, 1, 0, 3).reshape(-1, 3)
    lab = _srgb_to_lab(rgb)
    sq_dist = np.empty((NUM_BINS, len(COLOR_NAMES)))
    for k, name in enumerate(COLOR_NAMES):
        protos = _srgb_to_lab(np.array(_PROTOTYPES[name], np.float64))
        sq_dist[:, k] = ((lab[:, None, :] - protos[None, :, :]) ** 2).sum(-1).min(axis=1)
    logits = -(sq_dist - sq_dist.min(axis=1, keepdims=True)) / (2.0 * _FALLBACK_SIGMA_LAB ** 2)
    scores = np.exp(logits)
    return scores / scores.sum(axis=1, keepdims=True)
