"""Precision and success plots drawn with OpenCV (no matplotlib), in the style of the OTB/UAV123 toolkits.

Every tracker is one curve; the legend entry carries its score, 'name [0.681]' (precision at 20 px on
precision plots, AUC on success plots), and the legend is sorted by score, best first.
"""
from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence as Seq

import cv2
import numpy as np

from .metrics import PRECISION_AT_PX, PRECISION_THRESHOLDS, SUCCESS_THRESHOLDS
from .results import atomic_write_bytes

__all__ = ["Curve", "draw_plot", "save_plot", "precision_plot", "success_plot", "PALETTE_BGR"]

# Distinct colours (BGR), in the order trackers are drawn (best first).
PALETTE_BGR = (
    (40, 39, 214), (180, 119, 31), (44, 160, 44), (14, 127, 255), (189, 103, 148),
    (75, 86, 140), (194, 119, 227), (127, 127, 127), (34, 189, 188), (207, 190, 23),
)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_WIDTH, _HEIGHT = 960, 720
_MARGIN_L, _MARGIN_R, _MARGIN_T, _MARGIN_B = 96, 36, 64, 84


class Curve:
    """One tracker's curve: label, x values, y values in [0, 1], and the score shown in the legend."""

    def __init__(self, label: str, x, y, score: float):
        self.label = str(label)
        self.x = np.asarray(x, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.score = float(score)

    @property
    def legend(self) -> str:
        return f"{self.label} [{self.score:.3f}]"


def _text(img, text, org, scale=0.55, color=(0, 0, 0), thickness=1):
    cv2.putText(img, text, (int(org[0]), int(org[1])), _FONT, scale, color, thickness, cv2.LINE_AA)


def _text_size(text, scale=0.55, thickness=1):
    (w, h), base = cv2.getTextSize(text, _FONT, scale, thickness)
    return w, h, base


def _dashed_polyline(img, pts, color, thickness, dash=10, gap=6):
    """Polyline drawn as dashes of `dash` px separated by `gap` px, measured along the curve."""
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


def draw_plot(curves: Seq[Curve], *, title: str, xlabel: str, ylabel: str, xlim: tuple[float, float],
              xticks, ylim: tuple[float, float] = (0.0, 1.0), yticks=None, legend_loc: str = "lower right",
              tick_format: str = "{:g}") -> np.ndarray:
    """Draw the curves, sorted by score (best first), on a white uint8[H, W, 3] BGR canvas."""
    img = np.full((_HEIGHT, _WIDTH, 3), 255, dtype=np.uint8)
    x0, y0 = _MARGIN_L, _MARGIN_T
    x1, y1 = _WIDTH - _MARGIN_R, _HEIGHT - _MARGIN_B
    yticks = np.linspace(ylim[0], ylim[1], 11) if yticks is None else yticks

    def px(xv, yv):
        u = x0 + (np.asarray(xv, dtype=np.float64) - xlim[0]) / (xlim[1] - xlim[0]) * (x1 - x0)
        v = y1 - (np.asarray(yv, dtype=np.float64) - ylim[0]) / (ylim[1] - ylim[0]) * (y1 - y0)
        return u, v

    # grid and ticks
    for t in xticks:
        u, _ = px(t, ylim[0])
        cv2.line(img, (int(round(u)), y0), (int(round(u)), y1), (225, 225, 225), 1, cv2.LINE_AA)
        cv2.line(img, (int(round(u)), y1), (int(round(u)), y1 + 6), (0, 0, 0), 1, cv2.LINE_AA)
        label = tick_format.format(t)
        w, h, _ = _text_size(label, 0.5)
        _text(img, label, (u - w / 2, y1 + 10 + h + 2), 0.5)
    for t in yticks:
        _, v = px(xlim[0], t)
        cv2.line(img, (x0, int(round(v))), (x1, int(round(v))), (225, 225, 225), 1, cv2.LINE_AA)
        cv2.line(img, (x0 - 6, int(round(v))), (x0, int(round(v))), (0, 0, 0), 1, cv2.LINE_AA)
        label = f"{t:.1f}"
        w, h, _ = _text_size(label, 0.5)
        _text(img, label, (x0 - 10 - w, v + h / 2), 0.5)
    cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1, cv2.LINE_AA)

    # title and axis labels
    w, h, _ = _text_size(title, 0.7, 2)
    _text(img, title, ((_WIDTH - w) / 2, y0 - 22), 0.7, thickness=2)
    w, h, _ = _text_size(xlabel, 0.6)
    _text(img, xlabel, (x0 + (x1 - x0 - w) / 2, _HEIGHT - 24), 0.6)
    w, h, base = _text_size(ylabel, 0.6)
    strip = np.full((h + base + 6, w + 6, 3), 255, dtype=np.uint8)
    _text(strip, ylabel, (3, h + 3), 0.6)
    strip = cv2.rotate(strip, cv2.ROTATE_90_COUNTERCLOCKWISE)
    top = max(0, y0 + (y1 - y0 - strip.shape[0]) // 2)
    img[top:top + strip.shape[0], 16:16 + strip.shape[1]] = strip

    # curves, best first (drawn last so it stays on top)
    ordered = sorted(curves, key=lambda c: (-np.nan_to_num(c.score, nan=-1.0), c.label))
    styles = [(PALETTE_BGR[i % len(PALETTE_BGR)], i >= len(PALETTE_BGR)) for i in range(len(ordered))]
    for curve, (color, dashed) in reversed(list(zip(ordered, styles))):
        keep = ~np.isnan(curve.y)
        if keep.sum() < 2:
            continue
        u, v = px(curve.x[keep], np.clip(curve.y[keep], ylim[0], ylim[1]))
        pts = np.stack([u, v], axis=1)
        if dashed:
            _dashed_polyline(img, pts, color, 2)
        else:
            cv2.polylines(img, [np.round(pts).astype(np.int32)], False, color, 2, cv2.LINE_AA)

    # legend
    if ordered:
        scale, row = 0.52, 24
        widths = [_text_size(c.legend, scale)[0] for c in ordered]
        box_w = max(widths) + 62
        box_h = row * len(ordered) + 12
        lx = x1 - box_w - 10 if legend_loc.endswith("right") else x0 + 10
        ly = y1 - box_h - 10 if legend_loc.startswith("lower") else y0 + 10
        cv2.rectangle(img, (lx, ly), (lx + box_w, ly + box_h), (255, 255, 255), -1)
        cv2.rectangle(img, (lx, ly), (lx + box_w, ly + box_h), (0, 0, 0), 1, cv2.LINE_AA)
        for i, (curve, (color, dashed)) in enumerate(zip(ordered, styles)):
            cy = ly + 6 + row * i + row // 2
            pts = np.array([[lx + 10, cy], [lx + 46, cy]], dtype=np.float64)
            if dashed:
                _dashed_polyline(img, pts, color, 2, dash=8, gap=5)
            else:
                cv2.line(img, (lx + 10, cy), (lx + 46, cy), color, 2, cv2.LINE_AA)
            _, h, _ = _text_size(curve.legend, scale)
            _text(img, curve.legend, (lx + 54, cy + h / 2), scale)
    return img


def save_plot(path, img: np.ndarray) -> pathlib.Path:
    """Write a BGR image as PNG, atomically."""
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"could not encode {path} as PNG")
    return atomic_write_bytes(path, buf.tobytes())


def precision_plot(path, named_curves: Seq[tuple[str, np.ndarray]], title: str = "Precision plots of OPE"):
    """Save a precision plot: named_curves are (tracker, float64[51] curve over 0..50 px)."""
    curves = [Curve(n, PRECISION_THRESHOLDS, c, float(np.asarray(c)[PRECISION_AT_PX])) for n, c in named_curves]
    img = draw_plot(curves, title=title, xlabel="Location error threshold (px)", ylabel="Precision",
                    xlim=(0.0, 50.0), xticks=range(0, 51, 5), legend_loc="lower right")
    return save_plot(path, img)


def success_plot(path, named_curves: Seq[tuple[str, np.ndarray]], title: str = "Success plots of OPE"):
    """Save a success plot: named_curves are (tracker, float64[21] curve over IoU 0..1); legend shows AUC."""
    curves = [Curve(n, SUCCESS_THRESHOLDS, c, float(np.mean(c))) for n, c in named_curves]
    img = draw_plot(curves, title=title, xlabel="Overlap threshold", ylabel="Success rate",
                    xlim=(0.0, 1.0), xticks=np.linspace(0, 1, 11), legend_loc="lower left",
                    tick_format="{:.1f}")
    return save_plot(path, img)
