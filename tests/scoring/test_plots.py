"""Precision and success plots: both backends, fixed colours per tracker name,
dataset in the title, highlighted and marked trackers, PNG / PDF / SVG files that are what they say."""
from __future__ import annotations

import json
import os
import pathlib
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from _fixtures import run_python

from jaxstaple.io.errors import UserError
from jaxstaple.io.outputs import MANIFEST
from jaxstaple.scoring import plots
from jaxstaple.scoring.metrics import PRECISION_THRESHOLDS, SUCCESS_THRESHOLDS

TRACKERS = ("ours", "staple", "opencv_csrt", "opencv_kcf")


def _precision_curves():
    out = []
    for i, name in enumerate(TRACKERS):
        scale = 5.0 + 3.0 * i
        out.append((name, 1.0 - np.exp(-PRECISION_THRESHOLDS / scale)))
    return out


def _success_curves():
    return [(name, np.clip(1.0 - SUCCESS_THRESHOLDS ** (2.4 - 0.4 * i), 0.0, 1.0))
            for i, name in enumerate(TRACKERS)]


def _plot_of(kind: str):
    """(the plot function, its synthetic curves) of `kind`, 'precision' or 'success'."""
    if kind == "precision":
        return plots.precision_plot, _precision_curves()
    return plots.success_plot, _success_curves()


def _png(path: pathlib.Path) -> np.ndarray:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.shape == (720, 960, 3), path
    return img


def _pixels_of(img_bgr: np.ndarray, rgb) -> int:
    return int((np.abs(img_bgr.astype(int) - np.array(rgb[::-1])).sum(axis=2) < 40).sum())


def _assert_pdf(path: pathlib.Path):
    data = path.read_bytes()
    assert data.startswith(b"%PDF-"), path
    assert data.rstrip().endswith(b"%%EOF"), path
    assert b"/Type /Page" in data or b"/Type/Page" in data, path


def _svg_text(path: pathlib.Path) -> str:
    root = ET.fromstring(path.read_bytes())            # well-formed XML
    assert root.tag.endswith("svg"), root.tag
    return "".join(root.itertext())


@pytest.fixture
def opencv(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "opencv")


@pytest.fixture
def mpl(monkeypatch):
    pytest.importorskip("matplotlib", reason="matplotlib not installed (the optional extra jaxstaple[plots]); "
                                             "only the OpenCV fallback is tested here")
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "matplotlib")


# ----------------------------------------------------------------------------- colours and titles

def test_tracker_colour_is_fixed_per_name():
    assert plots.tracker_colour("ours") == plots.PALETTE_RGB[0]
    assert plots.tracker_colour("staple") == plots.PALETTE_RGB[1]
    for name in ("ours", "my_tracker", "SiamFC", "x"):
        c = plots.tracker_colour(name)
        assert c == plots.tracker_colour(name) and c in plots.PALETTE_RGB
        assert all(isinstance(v, int) and 0 <= v <= 255 for v in c)
    pinned = [plots.tracker_colour(n) for n in plots.PINNED]
    assert len(set(pinned)) == len(pinned)               # the project's own trackers never collide


def test_tracker_colour_is_the_same_in_another_process(tmp_path):
    """hash() is salted per process; the colour is not. The child also draws a matplotlib plot (when
    available) and reports whether pyplot got imported (it must not: no global figure state)."""
    names = ["ours", "my_tracker", "SiamFC", "x"]
    code = ("import json, sys\n"
            "from jaxstaple.scoring import plots\n"
            f"names = {names!r}\n"
            "print(json.dumps([plots.tracker_colour(n) for n in names]))\n"
            f"plots.success_plot({str(tmp_path / 's.png')!r}, [('ours', [1.0] * 11 + [0.0] * 10)])\n"
            "print(json.dumps('matplotlib.pyplot' in sys.modules))\n")
    done = run_python(code, dict(os.environ, PYTHONHASHSEED="12345", JAXSTAPLE_PLOTS="auto"))
    assert done.returncode == 0, done.stderr
    colours, pyplot_loaded = (json.loads(line) for line in done.stdout.splitlines()[-2:])
    assert [tuple(c) for c in colours] == [plots.tracker_colour(n) for n in names]
    assert pyplot_loaded is False


def test_assign_colours_never_repeats_and_depends_only_on_the_set():
    names = [f"tracker{i}" for i in range(40)] + list(TRACKERS)
    colours = plots.assign_colours(names)
    assert len(set(colours.values())) == len(names)      # more names than palette entries: still distinct
    assert plots.assign_colours(reversed(names)) == colours
    for n in TRACKERS:                                    # pinned names keep their own colour
        assert colours[n] == plots.tracker_colour(n)
    # two names whose fixed colours collide: the highlighted one keeps its own
    by_colour: dict = {}
    for n in names:
        by_colour.setdefault(plots.tracker_colour(n), []).append(n)
    a, b = next(v for v in by_colour.values() if len(v) >= 2)[:2]
    assert plots.assign_colours([a, b], first=b)[b] == plots.tracker_colour(b)
    assert plots.assign_colours([a, b], first=a)[a] == plots.tracker_colour(a)
    assert len(set(plots.assign_colours([a, b]).values())) == 2


def test_title_names_the_dataset():
    assert plots._title("Success plots of OPE", "UAV123") == "Success plots of OPE on UAV123"
    assert plots._title("Precision plots of OPE - SV (12)", "UAV123") == "Precision plots of OPE on UAV123 - SV (12)"
    assert plots._title("Success plots of OPE", None) == "Success plots of OPE"
    assert plots._title("Success plots of OPE on UAV123", "UAV123") == "Success plots of OPE on UAV123"


def test_legend_marks_incomplete_trackers():
    assert plots.Curve("ours", [0, 1], [1, 0], 0.6814).legend == "ours [0.681]"
    assert plots.Curve("kcf", [0, 1], [1, 0], 0.5, marked=True).legend == "kcf* [0.500]"


# ----------------------------------------------------------------------------- backend choice

def test_backend_choice(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "opencv")
    assert plots.plot_backend() == "opencv"
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "nonsense")
    with pytest.raises(UserError, match="JAXSTAPLE_PLOTS"):
        plots.plot_backend()
    monkeypatch.delenv("JAXSTAPLE_PLOTS")
    monkeypatch.setattr(plots, "BACKEND", "opencv")         # the module-level switch
    assert plots.plot_backend() == "opencv"
    monkeypatch.setattr(plots, "BACKEND", "auto")
    monkeypatch.setattr(plots, "_matplotlib_available", lambda: False)
    assert plots.plot_backend() == "opencv"                  # absent matplotlib: the fallback
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "matplotlib")
    with pytest.raises(UserError, match=r"jaxstaple\[plots\]"):
        plots.plot_backend()


def test_auto_without_matplotlib_writes_png_only(monkeypatch, tmp_path):
    monkeypatch.delenv("JAXSTAPLE_PLOTS", raising=False)
    monkeypatch.setattr(plots, "_matplotlib_available", lambda: False)
    written = plots.success_plot(tmp_path / "success.png", _success_curves(), style=plots.PlotStyle(dataset="UAV123"))
    assert written == [tmp_path / "success.png"]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST) == ["success.png"]
    _png(tmp_path / "success.png")


def test_bad_format_is_refused(tmp_path, opencv):
    with pytest.raises(ValueError, match="plot formats"):
        plots.precision_plot(tmp_path / "p.png", _precision_curves(), style=plots.PlotStyle(formats=("png", "jpg")))


# ----------------------------------------------------------------------------- both backends draw

def _check_png_curves(img, highlight=None):
    for name in TRACKERS:
        assert _pixels_of(img, plots.tracker_colour(name)) > 150, name   # curve + legend swatch
    non_white = (img < 250).any(axis=2).mean()
    assert 0.02 < non_white < 0.5, non_white


@pytest.mark.parametrize("kind", ["precision", "success"])
def test_opencv_backend(kind, tmp_path, opencv):
    fn, curves = _plot_of(kind)
    target = tmp_path / f"{kind}.png"
    written = fn(target, curves, style=plots.PlotStyle(dataset="UAV123", highlight="ours", marked={"opencv_kcf"}))
    assert written == [target]                            # PNG only: no vector output without matplotlib
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST) == [target.name]   # no temporary file left
    _check_png_curves(_png(target))


def test_opencv_highlight_is_thicker_and_marked_is_dashed(tmp_path, opencv):
    curves = _success_curves()
    plain = _png(plots.success_plot(tmp_path / "plain.png", curves)[0])
    high = _png(plots.success_plot(tmp_path / "high.png", curves, style=plots.PlotStyle(highlight="opencv_kcf"))[0])
    dashed = _png(plots.success_plot(tmp_path / "dashed.png", curves, style=plots.PlotStyle(marked=["opencv_kcf"]))[0])
    kcf = plots.tracker_colour("opencv_kcf")
    assert _pixels_of(high, kcf) > 1.5 * _pixels_of(plain, kcf)
    assert _pixels_of(dashed, kcf) < 0.85 * _pixels_of(plain, kcf)


@pytest.mark.parametrize("kind", ["precision", "success"])
def test_matplotlib_backend(kind, tmp_path, mpl):
    fn, curves = _plot_of(kind)
    target = tmp_path / f"{kind}.png"
    written = fn(target, curves, style=plots.PlotStyle(dataset="UAV123", highlight="ours", marked={"opencv_kcf"}))
    assert written == [target, target.with_suffix(".pdf"), target.with_suffix(".svg")]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST) == sorted(p.name for p in written)  # no temp files
    _check_png_curves(_png(target))
    _assert_pdf(target.with_suffix(".pdf"))
    text = _svg_text(target.with_suffix(".svg"))
    title = "Precision plots of OPE on UAV123" if kind == "precision" else "Success plots of OPE on UAV123"
    assert title in text
    for name in TRACKERS:
        assert f"{name}{'*' if name == 'opencv_kcf' else ''} [" in text, name
    assert "* incomplete results" in text
    weights = {"".join(el.itertext()): el.get("style", "")
               for el in ET.fromstring(target.with_suffix(".svg").read_bytes()).iter()
               if el.tag.endswith("text")}
    bold = {t for t, style in weights.items() if "font-weight: 700" in style or "bold" in style}
    assert any(t.startswith("ours [") for t in bold), bold      # the highlighted legend entry ...
    assert not any(t.startswith("staple [") for t in bold), bold  # ... and no other
    svg = target.with_suffix(".svg").read_text()
    for name in TRACKERS:                                  # every curve in its fixed colour
        assert "#%02x%02x%02x" % plots.tracker_colour(name) in svg, name


def test_matplotlib_highlight_is_thicker(tmp_path, mpl):
    curves = _success_curves()
    plain = _png(plots.success_plot(tmp_path / "plain.png", curves, style=plots.PlotStyle(formats=("png",)))[0])
    high = _png(plots.success_plot(tmp_path / "high.png", curves,
                                   style=plots.PlotStyle(highlight="opencv_kcf", formats=("png",)))[0])
    kcf = plots.tracker_colour("opencv_kcf")
    assert _pixels_of(high, kcf) > 1.3 * _pixels_of(plain, kcf)


def test_matplotlib_formats_and_repeatable_bytes(tmp_path, mpl):
    curves = _precision_curves()
    assert plots.precision_plot(tmp_path / "a.png", curves, style=plots.PlotStyle(formats=("svg",))) == [tmp_path / "a.svg"]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST) == ["a.svg"]
    first = plots.precision_plot(tmp_path / "b.png", curves)
    blobs = [p.read_bytes() for p in first]
    again = plots.precision_plot(tmp_path / "b.png", curves)        # replaces the files in place
    assert again == first and [p.read_bytes() for p in again] == blobs   # same plot, same bytes


@pytest.mark.parametrize("backend", ["opencv", "matplotlib"])
def test_empty_and_nan_curves_do_not_crash(backend, tmp_path, monkeypatch):
    if backend == "matplotlib":
        pytest.importorskip("matplotlib", reason="matplotlib not installed (jaxstaple[plots])")
    monkeypatch.setenv("JAXSTAPLE_PLOTS", backend)
    nan = np.full(SUCCESS_THRESHOLDS.shape, np.nan)
    assert plots.success_plot(tmp_path / "nan.png", [("ours", nan), *_success_curves()[1:]])
    assert plots.success_plot(tmp_path / "none.png", [])
    _png(tmp_path / "nan.png")
    _png(tmp_path / "none.png")


def test_without_matplotlib_installed_the_fallback_draws(tmp_path):
    """matplotlib made unimportable in a fresh process (as in an install without the [plots] extra):
    the default backend is OpenCV and the PNG is still written."""
    code = ("import sys\n"
            "sys.modules['matplotlib'] = None   # import matplotlib -> ImportError\n"
            "from jaxstaple.scoring import plots\n"
            "assert plots.plot_backend() == 'opencv'\n"
            f"print(plots.success_plot({str(tmp_path / 's.png')!r}, [('ours', [1.0] * 11 + [0.0] * 10)], "
            "style=plots.PlotStyle(dataset='UAV123')))\n")
    done = run_python(code, {k: v for k, v in os.environ.items() if k != "JAXSTAPLE_PLOTS"})
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST) == ["s.png"]
    _check = _png(tmp_path / "s.png")
    assert _pixels_of(_check, plots.tracker_colour("ours")) > 150
