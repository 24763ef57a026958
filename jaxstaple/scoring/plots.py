"""Precision and success plots in the style of the OTB/UAV123 toolkits: PNG, PDF and SVG.

Every tracker is one curve; the legend entry carries its score, 'name [0.681]' (precision at 20 px on
precision plots, AUC on success plots), and the legend is sorted by score, best first.

Two backends draw the same plot:

- matplotlib (the optional extra `jaxstaple[plots]`), used whenever it can be imported: PNG plus
  vector PDF and SVG beside it (same stem). Agg canvas on a `matplotlib.figure.Figure` of its own per
  plot, so nothing of pyplot's global state is touched; PDF fonts are embedded as TrueType (Type 42).
- OpenCV, the fallback when matplotlib is absent: PNG only.

`JAXSTAPLE_PLOTS=opencv` (or `matplotlib`) in the environment, or the module attribute `BACKEND`,
forces one backend; the default 'auto' takes matplotlib when it imports. `JAXSTAPLE_PLOTS=none`: reports
draw no plots (the tables only: drawing, above all the PDFs' embedded fonts, is most of a report's time).

Colours: `tracker_colour(name)` is a fixed colour per tracker name (a palette indexed by the name's
CRC-32, the same in every report and process), and `assign_colours(names)` resolves collisions within
one plot so that no two trackers share a colour. `PlotStyle(highlight=NAME)` draws that tracker thicker, on top
and bold in the legend; trackers in `marked` (e.g. incomplete coverage) get a dashed line and a '*'
after their name, explained under the legend.
"""
from __future__ import annotations

import colorsys
import copy
import io
import math
import os
import pathlib
import zlib
from collections.abc import Callable, Iterable, Mapping
from collections.abc import Sequence as Seq
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ..io.errors import UserError
from ..io.outputs import StrPath
from .metrics import NORM_PRECISION_THRESHOLDS, PRECISION_AT_PX, PRECISION_THRESHOLDS, SUCCESS_THRESHOLDS
from .results import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.typing import RcKeyType

__all__ = ["Curve", "PlotLayout", "PlotStyle", "draw_plot", "save_plot", "precision_plot", "success_plot",
           "norm_precision_plot", "tracker_colour",
           "assign_colours", "plot_backend", "PALETTE_RGB", "PINNED", "PALETTE_BGR", "BACKEND", "FORMATS"]

# Distinct colours (RGB). Pure green is left out: the viewer draws the ground truth in green.
PALETTE_RGB = (
    (214, 39, 40),    # 0 red
    (31, 119, 180),   # 1 blue
    (255, 127, 14),   # 2 orange
    (148, 103, 189),  # 3 purple
    (140, 86, 75),    # 4 brown
    (227, 119, 194),  # 5 pink
    (127, 127, 127),  # 6 grey
    (188, 189, 34),   # 7 olive
    (23, 190, 207),   # 8 cyan
    (44, 50, 140),    # 9 navy
    (230, 171, 2),    # 10 gold
    (190, 0, 140),    # 11 magenta
    (0, 110, 110),    # 12 teal
    (128, 0, 0),      # 13 maroon
    (120, 170, 230),  # 14 light blue
    (250, 128, 114),  # 15 salmon
    (100, 100, 0),    # 16 dark olive
    (100, 40, 180),   # 17 violet
)
# The project's own trackers and the OpenCV baselines keep one colour each, whatever else is plotted;
# any other name takes the palette entry its CRC-32 picks.
PINNED = {
    "ours": 0, "staple": 1, "opencv_csrt": 2, "opencv_kcf": 3, "opencv_mosse": 4, "opencv_tld": 5,
    "opencv_medianflow": 6, "opencv_mil": 7, "staple_mf": 8, "opencv_boosting": 9, "opencv_nano": 10,
    "ours_occlusion": 11, "opencv_goturn": 12, "opencv_vit": 13, "opencv_dasiamrpn": 14,
}
PALETTE_BGR = tuple((b, g, r) for r, g, b in PALETTE_RGB)

BACKEND = "auto"          # 'auto' | 'matplotlib' | 'opencv'; the JAXSTAPLE_PLOTS variable wins when set
FORMATS = ("png", "pdf", "svg")
MARKED_NOTE = "* incomplete results"

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_WIDTH, _HEIGHT = 960, 720
_MARGIN_L, _MARGIN_R, _MARGIN_T, _MARGIN_B = 96, 36, 64, 84
_LINE_PX, _HIGHLIGHT_PX = 2, 4


# ----------------------------------------------------------------------------- colours

def _crc(text: str) -> int:
    return zlib.crc32(str(text).encode("utf-8"))


def _palette_index(name: str) -> int:
    name = str(name)
    return PINNED[name] if name in PINNED else _crc(name) % len(PALETTE_RGB)


def tracker_colour(name: str) -> tuple[int, int, int]:
    """The fixed (r, g, b) colour of a tracker name: the same in every plot, report and process
    (`PINNED` for the project's trackers and baselines, else the palette entry of its CRC-32)."""
    return PALETTE_RGB[_palette_index(name)]


def _extra_colour(name: str, attempt: int) -> tuple[int, int, int]:
    """A deterministic colour off the palette (more trackers than palette entries)."""
    h = _crc(f"{name}#{attempt}")
    hue = (h & 0xFFFF) / 0x10000
    sat = 0.55 + 0.4 * ((h >> 16) & 0xFF) / 255
    val = 0.45 + 0.4 * ((h >> 24) & 0xFF) / 255
    r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
    return int(round(r * 255)), int(round(g * 255)), int(round(b * 255))


def assign_colours(names: Iterable[str], first: str | None = None) -> dict[str, tuple[int, int, int]]:
    """(r, g, b) per name, no two alike: each name takes `tracker_colour(name)` unless an earlier name
    took it, then the next free palette entry (off-palette colours once the palette is used up).
    Names are served `first` (the highlighted tracker), then the `PINNED` names, then the others in
    sorted order, so the result depends only on the set of names."""
    first = None if first is None else str(first)
    unique = sorted(dict.fromkeys(str(n) for n in names),
                    key=lambda n: (n != first, n not in PINNED, n))
    taken: set[tuple[int, int, int]] = set()
    out: dict[str, tuple[int, int, int]] = {}
    for name in unique:
        start = _palette_index(name)
        colour = None
        for k in range(len(PALETTE_RGB)):
            candidate = PALETTE_RGB[(start + k) % len(PALETTE_RGB)]
            if candidate not in taken:
                colour = candidate
                break
        attempt = 0
        while colour is None or colour in taken:
            colour = _extra_colour(name, attempt)
            attempt += 1
        taken.add(colour)
        out[name] = colour
    return out


# ----------------------------------------------------------------------------- curves and titles

class Curve:
    """One tracker's curve: label, x values, y values in [0, 1], and the score shown in the legend.

    `colour` is (r, g, b) (None: assigned by name when drawn); `highlight` draws it thicker and on top
    with a bold legend entry; `marked` draws it dashed with a '*' after the name."""

    def __init__(self, label: str, x: ArrayLike, y: ArrayLike, score: float, *, colour: Iterable[int] | None = None,
                 highlight: bool = False, marked: bool = False) -> None:
        self.label = str(label)
        self.x = np.asarray(x, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.score = float(score)
        self.colour: tuple[int, ...] | None = None if colour is None else tuple(int(c) for c in colour)
        self.highlight = bool(highlight)
        self.marked = bool(marked)

    @property
    def legend(self) -> str:
        return f"{self.label}{'*' if self.marked else ''} [{self.score:.3f}]"


def _drawn_rgb(c: Curve) -> tuple[int, int, int]:
    """The (r, g, b) of a curve being drawn: `_with_colours` gave every such curve one."""
    return cast("tuple[int, int, int]", c.colour)


def _mpl_rgb(c: Curve) -> tuple[float, float, float]:
    """`_drawn_rgb` as matplotlib's fractions of 1."""
    return cast("tuple[float, float, float]", tuple(v / 255 for v in _drawn_rgb(c)))


def _ordered(curves: Seq[Curve]) -> list[Curve]:
    """Best score first (NaN last), ties by name."""
    return sorted(curves, key=lambda c: (-np.nan_to_num(c.score, nan=-1.0), c.label))


def _with_colours(curves: Seq[Curve]) -> list[Curve]:
    """The curves, those without a colour given one by name (no two alike in the plot)."""
    curves = [copy.copy(c) for c in curves]           # the caller's curves are left as they are
    if any(c.colour is None for c in curves):
        first = next((c.label for c in curves if c.highlight), None)
        colours = assign_colours([c.label for c in curves], first=first)
        for c in curves:
            if c.colour is None:
                c.colour = colours[c.label]
    return curves


class PlotLayout(NamedTuple):
    """The axes of one plot: title, axis labels, data ranges and ticks (`yticks` None: 0.0, 0.1, ..., 1.0
    over ylim; the matplotlib backend always draws those), the legend's corner ('lower right',
    'upper left', ...), the x tick labels' format, and the note under the legend when a curve is marked."""

    title: str
    xlabel: str
    ylabel: str
    xlim: tuple[float, float]
    xticks: Seq[float] | np.ndarray
    ylim: tuple[float, float] = (0.0, 1.0)
    yticks: Seq[float] | np.ndarray | None = None
    legend_loc: str = "lower right"
    tick_format: str = "{:g}"
    marked_note: str = MARKED_NOTE


class PlotStyle(NamedTuple):
    """How the trackers of a saved plot are shown: `dataset` goes into the title, `highlight` names the
    tracker drawn thicker and on top (bold in the legend), `marked` the trackers drawn dashed with a '*'
    (explained by `marked_note` under the legend); `formats`: the files written (PDF / SVG with
    matplotlib only)."""

    dataset: str | None = None
    highlight: str | None = None
    marked: Iterable[str] = ()
    formats: Iterable[str] = FORMATS
    marked_note: str = MARKED_NOTE


def _draw_order(ordered: list[Curve]) -> list[Curve]:
    """Paint order: worst first, best last, the highlighted tracker after everything."""
    return sorted(reversed(ordered), key=lambda c: c.highlight)


def _title(title: str, dataset: str | None) -> str:
    """'Success plots of OPE' + dataset 'UAV123' -> 'Success plots of OPE on UAV123'; a title with a
    ' - ' part keeps it after the dataset ('... of OPE on UAV123 - SV (12)')."""
    if not dataset or str(dataset) in title:
        return title
    head, sep, tail = title.partition(" - ")
    return f"{head} on {dataset}{sep}{tail}"


# ----------------------------------------------------------------------------- backend choice

def _matplotlib_available() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def _plots_choice() -> str:
    """JAXSTAPLE_PLOTS (or BACKEND): 'auto', 'matplotlib', 'opencv' or 'none'; UserError for anything else."""
    choice = (os.environ.get("JAXSTAPLE_PLOTS") or BACKEND or "auto").strip().lower()
    if choice not in ("auto", "matplotlib", "opencv", "none"):
        raise UserError(f"JAXSTAPLE_PLOTS={choice!r}: use auto, matplotlib, opencv or none")
    return choice


def plots_wanted() -> bool:
    """Whether a report draws its plots (JAXSTAPLE_PLOTS is not 'none'); UserError for a bad value."""
    return _plots_choice() != "none"


def plot_backend() -> str:
    """'matplotlib' or 'opencv': JAXSTAPLE_PLOTS (or BACKEND) when set to one, else matplotlib when it
    imports ('none' only stops reports drawing: a plot asked for directly is drawn as with 'auto').
    UserError when matplotlib is asked for and missing."""
    choice = _plots_choice()
    if choice == "opencv":
        return "opencv"
    if _matplotlib_available():
        return "matplotlib"
    if choice == "matplotlib":
        raise UserError("plots: matplotlib is not installed (pip install 'jaxstaple[plots]'), "
                        "or set JAXSTAPLE_PLOTS=opencv")
    return "opencv"


# ----------------------------------------------------------------------------- OpenCV drawing

def _text(img: np.ndarray, text: str, org: tuple[float, float], scale: float = 0.55,
          color: tuple[int, int, int] = (0, 0, 0), thickness: int = 1) -> None:
    cv2.putText(img, text, (int(org[0]), int(org[1])), _FONT, scale, color, thickness, cv2.LINE_AA)


def _text_size(text: str, scale: float = 0.55, thickness: int = 1) -> tuple[int, int, int]:
    (w, h), base = cv2.getTextSize(text, _FONT, scale, thickness)
    return w, h, base


def _dashed_polyline(img: np.ndarray, pts: np.ndarray, color: tuple[int, int, int], thickness: int,
                     dash: float = 10, gap: float = 6) -> None:
    """Polyline through `pts` (float64[N, 2] pixels) drawn as dashes of `dash` px separated by `gap` px,
    measured along the curve."""
    on, left = True, float(dash)
    for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:]):
        seg = math.hypot(x1 - x0, y1 - y0)
        pos = 0.0
        while pos < seg:
            step = min(left, seg - pos)
            if on:
                a, b = pos / seg, (pos + step) / seg
                p = (int(round(x0 + (x1 - x0) * a)), int(round(y0 + (y1 - y0) * a)))
                q = (int(round(x0 + (x1 - x0) * b)), int(round(y0 + (y1 - y0) * b)))
                cv2.line(img, p, q, color, thickness, cv2.LINE_AA)
            pos += step
            left -= step
            if left <= 1e-9:
                on = not on
                left = float(dash if on else gap)


class _Axes(NamedTuple):
    """The plot area of the OpenCV canvas: pixel corners (x0, y0) top-left and (x1, y1) bottom-right,
    and the data ranges xlim, ylim they show."""

    x0: int
    y0: int
    x1: int
    y1: int
    xlim: tuple[float, float]
    ylim: tuple[float, float]

    def px(self, xv: ArrayLike, yv: ArrayLike) -> tuple[Any, Any]:
        """Data coordinates (scalars or arrays) -> float64 pixel coordinates (u, v); v grows downwards."""
        # Any: 0-d arrays for scalars, which the grid passes to round() (numpy's stubs see only ndarray)
        u = self.x0 + (np.asarray(xv, dtype=np.float64) - self.xlim[0]) / (self.xlim[1] - self.xlim[0]) * (self.x1 - self.x0)
        v = self.y1 - (np.asarray(yv, dtype=np.float64) - self.ylim[0]) / (self.ylim[1] - self.ylim[0]) * (self.y1 - self.y0)
        return u, v


def draw_plot(curves: Seq[Curve], layout: PlotLayout) -> np.ndarray:
    """Draw the curves, sorted by score (best first), on a white uint8[H, W, 3] BGR canvas (OpenCV)."""
    img = np.full((_HEIGHT, _WIDTH, 3), 255, dtype=np.uint8)
    ylim = layout.ylim
    axes = _Axes(_MARGIN_L, _MARGIN_T, _WIDTH - _MARGIN_R, _HEIGHT - _MARGIN_B, layout.xlim, ylim)
    yticks = np.linspace(ylim[0], ylim[1], 11) if layout.yticks is None else layout.yticks
    _cv_grid(img, axes, layout.xticks, yticks, layout.tick_format)
    _cv_labels(img, axes, layout.title, layout.xlabel, layout.ylabel)
    ordered = _ordered(_with_colours(curves))
    _cv_curves(img, axes, ordered)
    if ordered:
        _cv_legend(img, axes, ordered, layout.legend_loc, layout.marked_note)
    return img


def _bgr(c: Curve) -> tuple[int, int, int]:
    r, g, b = _drawn_rgb(c)
    return (b, g, r)


def _cv_grid(img: np.ndarray, axes: _Axes, xticks: Iterable[float], yticks: Iterable[float], tick_format: str) -> None:
    """Light grid lines, tick marks and tick labels (x: `tick_format`, y: one decimal), then the frame."""
    x0, y0, x1, y1 = axes.x0, axes.y0, axes.x1, axes.y1
    for t in xticks:
        u, _ = axes.px(t, axes.ylim[0])
        cv2.line(img, (int(round(u)), y0), (int(round(u)), y1), (225, 225, 225), 1, cv2.LINE_AA)
        cv2.line(img, (int(round(u)), y1), (int(round(u)), y1 + 6), (0, 0, 0), 1, cv2.LINE_AA)
        label = tick_format.format(t)
        w, h, _ = _text_size(label, 0.5)
        _text(img, label, (u - w / 2, y1 + 10 + h + 2), 0.5)
    for t in yticks:
        _, v = axes.px(axes.xlim[0], t)
        cv2.line(img, (x0, int(round(v))), (x1, int(round(v))), (225, 225, 225), 1, cv2.LINE_AA)
        cv2.line(img, (x0 - 6, int(round(v))), (x0, int(round(v))), (0, 0, 0), 1, cv2.LINE_AA)
        label = f"{t:.1f}"
        w, h, _ = _text_size(label, 0.5)
        _text(img, label, (x0 - 10 - w, v + h / 2), 0.5)
    cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1, cv2.LINE_AA)


def _cv_labels(img: np.ndarray, axes: _Axes, title: str, xlabel: str, ylabel: str) -> None:
    """The bold title centred over the canvas, the x label under the axis, the y label beside it
    (putText draws only horizontal text: the label is drawn on a strip that is then rotated)."""
    x0, y0, x1, y1 = axes.x0, axes.y0, axes.x1, axes.y1
    w, h, _ = _text_size(title, 0.7, 2)
    _text(img, title, ((_WIDTH - w) / 2, y0 - 22), 0.7, thickness=2)
    w, h, _ = _text_size(xlabel, 0.6)
    _text(img, xlabel, (x0 + (x1 - x0 - w) / 2, _HEIGHT - 24), 0.6)
    w, h, base = _text_size(ylabel, 0.6)
    strip: np.ndarray = np.full((h + base + 6, w + 6, 3), 255, dtype=np.uint8)
    _text(strip, ylabel, (3, h + 3), 0.6)
    strip = cv2.rotate(strip, cv2.ROTATE_90_COUNTERCLOCKWISE)
    top = max(0, y0 + (y1 - y0 - strip.shape[0]) // 2)
    img[top:top + strip.shape[0], 16:16 + strip.shape[1]] = strip


def _cv_curves(img: np.ndarray, axes: _Axes, ordered: list[Curve]) -> None:
    """Every curve with two or more non-NaN points, y clipped to ylim, solid or dashed (`marked`);
    painted in `_draw_order` so the best stays on top and the highlighted one above all."""
    for curve in _draw_order(ordered):
        keep = ~np.isnan(curve.y)
        if keep.sum() < 2:
            continue
        u, v = axes.px(curve.x[keep], np.clip(curve.y[keep], axes.ylim[0], axes.ylim[1]))
        pts = np.stack([u, v], axis=1)
        width = _HIGHLIGHT_PX if curve.highlight else _LINE_PX
        if curve.marked:
            _dashed_polyline(img, pts, _bgr(curve), width)
        else:
            cv2.polylines(img, [np.round(pts).astype(np.int32)], False, _bgr(curve), width, cv2.LINE_AA)


def _cv_legend(img: np.ndarray, axes: _Axes, ordered: list[Curve], legend_loc: str, marked_note: str) -> None:
    """The legend box in the `legend_loc` corner of the axes ('lower right', 'upper left', ...): one
    row per curve in `ordered` (a line sample and 'name [score]', bold when highlighted), then
    `marked_note` in grey when some curve is marked and the note is not empty."""
    scale, row = 0.52, 24
    note = marked_note if any(c.marked for c in ordered) and marked_note else ""
    widths = [_text_size(c.legend, scale, 2 if c.highlight else 1)[0] for c in ordered]
    if note:
        widths.append(_text_size(note, 0.45)[0] - 44)    # the note starts at the line sample, 44 px left of the names
    box_w = max(widths) + 62
    box_h = row * (len(ordered) + (1 if note else 0)) + 12
    lx = axes.x1 - box_w - 10 if legend_loc.endswith("right") else axes.x0 + 10
    ly = axes.y1 - box_h - 10 if legend_loc.startswith("lower") else axes.y0 + 10
    cv2.rectangle(img, (lx, ly), (lx + box_w, ly + box_h), (255, 255, 255), -1)
    cv2.rectangle(img, (lx, ly), (lx + box_w, ly + box_h), (0, 0, 0), 1, cv2.LINE_AA)
    for i, curve in enumerate(ordered):
        cy = ly + 6 + row * i + row // 2
        width = _HIGHLIGHT_PX if curve.highlight else _LINE_PX
        pts = np.array([[lx + 10, cy], [lx + 46, cy]], dtype=np.float64)
        if curve.marked:
            _dashed_polyline(img, pts, _bgr(curve), width, dash=8, gap=5)
        else:
            cv2.line(img, (lx + 10, cy), (lx + 46, cy), _bgr(curve), width, cv2.LINE_AA)
        _, h, _ = _text_size(curve.legend, scale)
        _text(img, curve.legend, (lx + 54, cy + h / 2), scale, thickness=2 if curve.highlight else 1)
    if note:
        cy = ly + 6 + row * len(ordered) + row // 2
        _, h, _ = _text_size(note, 0.45)
        _text(img, note, (lx + 10, cy + h / 2), 0.45, color=(80, 80, 80))


def save_plot(path: StrPath, img: np.ndarray) -> pathlib.Path:
    """Write a BGR image as PNG, atomically."""
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"could not encode {path} as PNG")
    return atomic_write_bytes(path, buf.tobytes())


# ----------------------------------------------------------------------------- matplotlib drawing

_MPL_RC: dict[RcKeyType, Any] = {
    "pdf.fonttype": 42,        # TrueType in the PDF (conference checkers refuse Type 3 fonts)
    "svg.fonttype": "none",    # text stays text in the SVG (editable, searchable)
    "svg.hashsalt": "jaxstaple",  # stable element ids: the same plot gives the same SVG
}


def _mpl_figure(curves: Seq[Curve], layout: PlotLayout) -> Figure:
    """A matplotlib Figure (not registered with pyplot) holding the plot, 960x720 px at 100 dpi."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(_WIDTH / 100, _HEIGHT / 100), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    ordered = _ordered(_with_colours(curves))
    rank = {id(c): i for i, c in enumerate(ordered)}
    ylim = layout.ylim
    for curve in _draw_order(ordered):
        keep = ~np.isnan(curve.y)
        z = 3 + (len(ordered) - rank[id(curve)]) + (len(ordered) + 1 if curve.highlight else 0)
        ax.plot(curve.x[keep], np.clip(curve.y[keep], ylim[0], ylim[1]),
                color=_mpl_rgb(curve), linewidth=3.2 if curve.highlight else 1.8,
                linestyle=(0, (5, 3)) if curve.marked else "-", zorder=z, solid_capstyle="round",
                clip_on=False)   # a curve along 1.0 stays whole on the frame
    ax.set_xlim(*layout.xlim)
    ax.set_ylim(*ylim)
    ax.set_xticks(list(layout.xticks))
    ax.set_xticklabels([layout.tick_format.format(t) for t in layout.xticks])
    ax.set_yticks(np.linspace(ylim[0], ylim[1], 11))
    ax.set_yticklabels([f"{t:.1f}" for t in np.linspace(ylim[0], ylim[1], 11)])
    ax.grid(True, color="#dddddd", linewidth=0.8, zorder=0)
    ax.set_axisbelow(True)
    ax.set_title(layout.title, fontsize=14, fontweight="bold")
    ax.set_xlabel(layout.xlabel, fontsize=12)
    ax.set_ylabel(layout.ylabel, fontsize=12)
    ax.tick_params(labelsize=10)
    if ordered:
        _mpl_legend(ax, ordered, layout)
    fig.subplots_adjust(left=0.09, right=0.97, top=0.93, bottom=0.09)
    return fig


def _mpl_legend(ax: Axes, ordered: list[Curve], layout: PlotLayout) -> None:
    """The legend in `layout.legend_loc`: one entry per curve of `ordered` (bold when highlighted),
    then the marked note in grey when some curve is marked."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=_mpl_rgb(c), linewidth=3.2 if c.highlight else 1.8,
                      linestyle=(0, (5, 3)) if c.marked else "-") for c in ordered]
    labels = [c.legend for c in ordered]
    note = layout.marked_note if any(c.marked for c in ordered) and layout.marked_note else ""
    if note:
        handles.append(Line2D([], [], linestyle="none"))
        labels.append(note)
    # legend_loc is a plain str ('lower right', ...); matplotlib's stubs take only their Literal of corners
    legend = ax.legend(handles, labels, loc=layout.legend_loc, fontsize=10, framealpha=0.95,  # type: ignore[call-overload]
                       edgecolor="black", fancybox=False, handlelength=2.6)
    legend.set_zorder(100)
    texts = legend.get_texts()
    for c, text in zip(ordered, texts):
        if c.highlight:
            text.set_fontweight("bold")
    if note:
        texts[-1].set_color("#505050")
        texts[-1].set_fontsize(9)


def _mpl_bytes(fig: Figure, fmt: str) -> bytes:
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    buf = io.BytesIO()
    # metadata without dates: the same plot writes the same bytes
    metadata = {"png": {"Software": None}, "pdf": {"CreationDate": None, "ModDate": None},
                "svg": {"Date": None}}[fmt]
    with matplotlib.rc_context(_MPL_RC):
        fig.savefig(buf, format=fmt, dpi=100, metadata=metadata, facecolor="white")
    return buf.getvalue()


# ----------------------------------------------------------------------------- public plots

def _check_formats(formats: Iterable[str] | str) -> tuple[str, ...]:
    formats = tuple(str(f).lower().lstrip(".") for f in ([formats] if isinstance(formats, str) else formats))
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ValueError(f"plot formats {bad}: use some of {', '.join(FORMATS)}")
    return tuple(dict.fromkeys(formats))


def _save(path: StrPath, curves: list[Curve], formats: Iterable[str] | str, layout: PlotLayout) -> list[pathlib.Path]:
    """Draw with the chosen backend and write each format atomically; the written paths, PNG first."""
    path = pathlib.Path(path)
    formats = _check_formats(formats)
    written: list[pathlib.Path] = []
    if plot_backend() == "opencv":
        if "png" in formats:   # the fallback draws rasters only
            written.append(save_plot(path, draw_plot(curves, layout)))
        return written
    fig = _mpl_figure(curves, layout)
    for fmt in FORMATS:
        if fmt in formats:
            target = path if fmt == "png" else path.with_suffix(f".{fmt}")
            written.append(atomic_write_bytes(target, _mpl_bytes(fig, fmt)))
    return written


def _curves(named_curves: Iterable[tuple[str, ArrayLike]], x: np.ndarray, score_fn: Callable[[np.ndarray], float],
            style: PlotStyle) -> list[Curve]:
    """The curves of `named_curves` over `x`, scored by `score_fn`, highlighted and marked as `style` says."""
    marked = style.marked
    marked = {str(m) for m in ([marked] if isinstance(marked, str) else (marked or ()))}
    highlight = style.highlight
    return [Curve(n, x, c, score_fn(np.asarray(c, dtype=np.float64)), highlight=(highlight is not None
                  and str(n) == str(highlight)), marked=str(n) in marked) for n, c in named_curves]


def precision_plot(path: StrPath, named_curves: Seq[tuple[str, np.ndarray]], title: str = "Precision plots of OPE", *,
                   style: PlotStyle | None = None) -> list[pathlib.Path]:
    """Save a precision plot: named_curves are (tracker, float64[51] curve over 0..50 px); the legend
    shows precision at 20 px. `path` names the PNG; PDF/SVG go beside it (matplotlib only), as
    `style.formats` asks; `style` also names the dataset (in the title), the highlighted and the marked
    trackers (`PlotStyle`). Returns the paths written."""
    style = style if style is not None else PlotStyle()
    curves = _curves(named_curves, PRECISION_THRESHOLDS, lambda c: float(c[PRECISION_AT_PX]), style)
    return _save(path, curves, style.formats, PlotLayout(
        title=_title(title, style.dataset), xlabel="Location error threshold (px)", ylabel="Precision",
        xlim=(0.0, 50.0), xticks=range(0, 51, 5), legend_loc="lower right", marked_note=style.marked_note))


def success_plot(path: StrPath, named_curves: Seq[tuple[str, np.ndarray]], title: str = "Success plots of OPE", *,
                 style: PlotStyle | None = None, scores: Mapping[str, float] | None = None) -> list[pathlib.Path]:
    """Save a success plot: named_curves are (tracker, float64[21] curve over IoU 0..1); the legend
    shows the AUC, or `scores[tracker]` when given (GOT-10k's AO: the title should say so).
    Otherwise as `precision_plot`. Returns the paths written."""
    style = style if style is not None else PlotStyle()
    curves = _curves(named_curves, SUCCESS_THRESHOLDS, lambda c: float(np.mean(c)), style)
    if scores is not None:
        for c in curves:
            c.score = float(scores[c.label])
    return _save(path, curves, style.formats, PlotLayout(
        title=_title(title, style.dataset), xlabel="Overlap threshold", ylabel="Success rate", xlim=(0.0, 1.0),
        xticks=np.linspace(0, 1, 11), legend_loc="lower left", tick_format="{:.1f}", marked_note=style.marked_note))


def norm_precision_plot(path: StrPath, named_curves: Seq[tuple[str, np.ndarray]],
                        title: str = "Normalized precision plots of OPE", *,
                        style: PlotStyle | None = None) -> list[pathlib.Path]:
    """Save a normalized precision plot (LaSOT / TrackingNet): named_curves are (tracker, float64[51]
    curve over normalized centre errors 0, 0.01, ..., 0.5); the legend shows the AUC of the curve, as
    LaSOT's toolkit ranks by it. Otherwise as `precision_plot`. Returns the paths written."""
    style = style if style is not None else PlotStyle()
    curves = _curves(named_curves, NORM_PRECISION_THRESHOLDS, lambda c: float(np.mean(c)), style)
    return _save(path, curves, style.formats, PlotLayout(
        title=_title(title, style.dataset), xlabel="Normalized location error threshold",
        ylabel="Normalized precision", xlim=(0.0, 0.5), xticks=np.linspace(0, 0.5, 11), legend_loc="lower right",
        tick_format="{:.2f}", marked_note=style.marked_note))
