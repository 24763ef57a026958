"""The Color Names lookup table (van de Weijer et al., TIP 2009): loading it, or building our fallback.

Host-side NumPy with no JAX import, used by the JAX map (`jaxstaple.core.features.color_names`) and by
its NumPy twin alike. The w2c table must not ship with the project (shared/data/README.md), so
`load_color_names` finds it at run time (an explicit path, else the env var JAXSTAPLE_COLOR_NAMES,
else `fallback_table`, our own approximation) and the caller passes it INTO jitted code as an
ordinary float32[32768, 11] array.

Table layout (both sources): row = floor(R/8) + 32 floor(G/8) + 1024 floor(B/8) (0-based; MATLAB's
im2c adds 1), columns `COLOR_NAMES` = black, blue, brown, grey, green, orange, pink, purple, red,
white, yellow; every row is a probability vector (sums to 1).
"""
from __future__ import annotations

import os
import pathlib
import warnings
from typing import NamedTuple

import numpy as np

__all__ = ["COLOR_NAMES", "NUM_BINS", "ENV_VAR", "ColorNamesTable", "ColorNamesFallbackWarning", "load_color_names",
           "fallback_table"]

COLOR_NAMES = ("black", "blue", "brown", "grey", "green", "orange", "pink", "purple", "red",
               "white", "yellow")
NUM_BINS = 32 ** 3
ENV_VAR = "JAXSTAPLE_COLOR_NAMES"
_ROW_SUM_TOLERANCE = 1e-3   # a row of w2c sums to 1 within 6e-16; a table that is not a naming is an error


class ColorNamesTable(NamedTuple):
    """A Color Names lookup table and where it came from."""

    table: np.ndarray  # float32[32768, 11] host array, rows sum to 1, columns COLOR_NAMES
    source: str  # 'w2c:<path>' (the real table) or 'fallback' (our approximation)


_warned_fallback = False


class ColorNamesFallbackWarning(UserWarning):
    """No w2c table was configured: jaxstaple's own approximation is used (issued once per process)."""


def _warn_fallback(message: str) -> None:
    """Issue the fallback warning in one line: a real warning (filters, `-W error`, pytest.warns and
    catch_warnings see it as any other), attributed to 'jaxstaple' at line 0 so that Python's format has
    no source line to add below it ("jaxstaple:0: ColorNamesFallbackWarning: ..."). Nothing global is
    changed: other libraries' warnings keep their format."""
    warnings.warn_explicit(message, ColorNamesFallbackWarning, filename="jaxstaple", lineno=0,
                           module=__name__, registry=None)


def load_color_names(path=None, *, allow_fallback=True) -> ColorNamesTable:
    """Load the w2c table from `path`, else from $JAXSTAPLE_COLOR_NAMES, else build the fallback.

    A path (argument or env var) may name a `.npy` file or a MATLAB `.mat` file (v4 to v7, read with
    scipy.io.loadmat) holding a variable `w2c`. A path that is given but cannot be used is an error
    naming the file and the problem (missing, unreadable, not a table, wrong shape, not a probability
    table): a typo must not silently degrade the features. Only when no path is configured at all is the
    fallback used, with a one-line ColorNamesFallbackWarning (a UserWarning) issued once per process.

    Returns:
      ColorNamesTable(table float32[32768, 11], source 'w2c:<path>' or 'fallback').
    """
    global _warned_fallback
    from_env = path is None
    if path is None:
        path = os.environ.get(ENV_VAR) or None
    if path is not None:
        path = pathlib.Path(path)
        table = _read_table(path, from_env)
        return ColorNamesTable(table.astype(np.float32), f"w2c:{path}")
    if not allow_fallback:
        raise FileNotFoundError(f"no Color Names table given (argument or ${ENV_VAR}) and the fallback is not allowed")
    if not _warned_fallback:
        _warn_fallback(
            f"Color Names: no w2c table given (argument or ${ENV_VAR}); using jaxstaple's own "
            "fallback approximation (source='fallback'), not van de Weijer's learned table.")
        _warned_fallback = True
    return ColorNamesTable(fallback_table().astype(np.float32), "fallback")


def _read_table(path: pathlib.Path, from_env: bool) -> np.ndarray:
    """The checked table of a .npy / .mat file. Every error names the file and the problem (an OSError
    such as a permission error already names the file and passes through)."""
    where = f"Color Names table {path}" + (f" (from ${ENV_VAR})" if from_env else "")
    if not path.exists():
        raise FileNotFoundError(f"{where}: no such file")
    if not path.is_file():
        raise ValueError(f"{where}: not a file")
    table = (_read_mat if path.suffix.lower() == ".mat" else _read_npy)(path, where)
    if not isinstance(table, np.ndarray) or table.dtype.kind not in "biuf":
        raise ValueError(f"{where}: expected a real numeric array, got {getattr(table, 'dtype', type(table).__name__)}")
    if table.shape != (NUM_BINS, len(COLOR_NAMES)):
        raise ValueError(f"{where}: expected a {NUM_BINS} x {len(COLOR_NAMES)} table, got shape {table.shape}")
    table = table.astype(np.float64)
    if not np.all(np.isfinite(table)) or table.min() < 0.0:
        raise ValueError(f"{where}: entries must be finite and >= 0 (probabilities)")
    worst = float(np.abs(table.sum(axis=1) - 1.0).max())
    if worst > _ROW_SUM_TOLERANCE:
        raise ValueError(f"{where}: every row must sum to 1 (a probability per colour name); one is off by {worst:.3g}")
    return table


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _read_npy(path: pathlib.Path, where: str):
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, EOFError) as exc:   # not a .npy file, or a truncated one
        raise ValueError(f"{where}: not a NumPy .npy array ({_one_line(exc)})") from exc
    except OSError as exc:
        if exc.filename is not None:   # a real I/O error (permission, ...): it names the file itself
            raise
        raise ValueError(f"{where}: not a NumPy .npy array ({_one_line(exc)})") from exc


def _read_mat(path: pathlib.Path, where: str):
    # scipy comes with jax; imported only where a .mat is read
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        variables = loadmat(path)
    except NotImplementedError as exc:   # scipy's answer to a v7.3 (HDF5) file
        raise ValueError(f"{where}: MATLAB v7.3 (HDF5) files are not supported; save the table with "
                         "-v7 or as a .npy file") from exc
    except (MatReadError, ValueError, TypeError, EOFError) as exc:   # a damaged or foreign file
        raise ValueError(f"{where}: not a readable MATLAB .mat file ({_one_line(exc)})") from exc
    except OSError as exc:
        if exc.filename is not None:   # a real I/O error (permission, ...): it names the file itself
            raise
        raise ValueError(f"{where}: not a readable MATLAB .mat file ({_one_line(exc)})") from exc   # truncated
    if "w2c" not in variables:
        found = sorted(name for name in variables if not name.startswith("__"))
        raise ValueError(f"{where}: no variable 'w2c' (found {found})")
    return variables["w2c"]


# --------------------------------------------------------------------------------------------
# The fallback table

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
