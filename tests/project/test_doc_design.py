"""docs/design.md against the code: the layer table names every top-level module of the package, the
static / traced field tables hold exactly `STATIC_FIELDS` / `TRACED_FIELDS` (with their counts), the state
table holds `TrackerState`'s fields with the dtype and shape its comments give, and the numbers the page
quotes from the default config are the config's. Also: every reference such as `docs/results.md, "Speed"`
in the repository names a heading of that page. JAX-free: the state is read from core/tracker.py's source."""
from __future__ import annotations

import ast
import math
import pathlib
import re

import numpy as np
import pytest

from jaxstaple.core import config as cfg
from jaxstaple.core.features import channels
from jaxstaple.core.geometry import fixed_geometry

REPO = pathlib.Path(__file__).resolve().parents[2]
DESIGN = (REPO / "docs" / "design.md").read_text()
PACKAGE = REPO / "jaxstaple"


def table(first_header: str) -> tuple[str, list[list[str]]]:
    """The Markdown table whose first header cell starts with `first_header`: (that cell, body rows as cells)."""
    lines = DESIGN.split("\n")
    starts = [i for i, ln in enumerate(lines) if ln.startswith(f"| {first_header}")]
    assert len(starts) == 1, f"docs/design.md: {len(starts)} tables headed {first_header!r}"
    i = starts[0]
    head = lines[i].split("|")[1].strip()
    rows = []
    for ln in lines[i + 2:]:
        if not ln.startswith("|"):
            break
        rows.append([c.strip() for c in ln.strip().strip("|").split("|")])
    return head, rows


def names(cell: str) -> list[str]:
    return re.findall(r"`(\w+)`", cell)


def count(head: str) -> int:
    m = re.search(r"\((\d+)\)", head)
    assert m, f"docs/design.md: table header {head!r} gives no count"
    return int(m.group(1))


@pytest.mark.parametrize("kind, fields", [("static", cfg.STATIC_FIELDS), ("traced", cfg.TRACED_FIELDS)])
def test_field_tables_hold_every_config_field_once(kind: str, fields: tuple[str, ...]) -> None:
    head, rows = table(kind)
    listed = [n for row in rows for n in names(row[0])]
    assert sorted(listed) == sorted(set(listed)), f"listed twice: {sorted({n for n in listed if listed.count(n) > 1})}"
    assert set(listed) == set(fields), (f"{kind}: missing from docs/design.md {sorted(set(fields) - set(listed))}, "
                                        f"not {kind} in core/config.py {sorted(set(listed) - set(fields))}")
    assert count(head) == len(fields)


def test_traced_table_marks_the_leaves_that_are_not_f32_scalars() -> None:
    _, rows = table("traced")
    for name, leaf in cfg.PARAM_LEAVES.items():
        mark = "int32" if leaf.dtype == np.int32 else f"f32[{', '.join(map(str, leaf.shape))}]" if leaf.shape else None
        if mark:
            row = next(r for r in rows if name in names(r[0]))
            assert mark in row[0], f"docs/design.md, traced: the row of {name} does not say {mark}"


def state_fields() -> list[tuple[str, str]]:
    """(field, dtype[shape]) of `TrackerState`, in order, from its annotations and their comments."""
    source = (PACKAGE / "core" / "tracker.py").read_text()
    lines = source.split("\n")
    cls = next(n for n in ast.parse(source).body if isinstance(n, ast.ClassDef) and n.name == "TrackerState")
    fields = []
    for node in cls.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            m = re.search(r"#\s*(\w+\[[^\]]*\])", lines[node.lineno - 1])
            assert m, f"core/tracker.py:{node.lineno}: TrackerState.{node.target.id} has no dtype[shape] comment"
            fields.append((node.target.id, m.group(1)))
    return fields


def test_state_table_is_the_state_with_its_dtypes_and_shapes() -> None:
    head, rows = table("state")
    doc = [(names(r[0])[0], r[1]) for r in rows]
    assert doc == state_fields()
    assert count(head) == len(doc)


def test_layer_table_names_every_top_level_module() -> None:
    _, rows = table("layer")
    listed = {re.findall(r"^`([\w.]+/?)", r[0])[0] for r in rows}
    assert all((PACKAGE / n).exists() for n in listed), sorted(n for n in listed if not (PACKAGE / n).exists())
    top = {p.name + "/" if p.is_dir() else p.name for p in PACKAGE.iterdir()
           if not p.name.startswith("_") and (p.is_dir() or p.suffix == ".py")}
    assert {n for n in listed if "/" not in n.rstrip("/")} == top


DEFAULT = cfg.StapleConfig()
FIXED = fixed_geometry(DEFAULT)
QUOTED = [   # (a phrase of design.md with one number, the code's number)
    (r"The (\d+) scale samples", DEFAULT.num_scales),
    (r"each of the (\d+) x \d+ moth evaluations", DEFAULT.mfo_num_moths),
    (r"each of the \d+ x (\d+) moth evaluations", DEFAULT.mfo_num_iters),
    (r"onto one (\d+) x \d+ patch", FIXED.norm_bg_hw[0]),
    (r"onto one \d+ x (\d+) patch", FIXED.norm_bg_hw[1]),
    (r"Staple's\s+(\d+) px\^2 patch", DEFAULT.scale_model_max_area),
    (r"sampled with (\d+) bilinear taps per output pixel", DEFAULT.scale_subwindow_taps),
    (r"`subwindow_taps = (\d+)`", DEFAULT.subwindow_taps),
    (r"k = round\(log\(h / w\) / log\(2\^\(1/(\d+)\)\)\)", round(math.log(2) / math.log(DEFAULT.aspect_bucket_ratio))),
    (r"(\d+) or \d+ channels", channels.num_template_channels(channels.CN_GREY_HOG)),
    (r"\d+ or (\d+) channels", channels.num_template_channels(channels.HOG)),
    (r"CT = (\d+) \(`cn_grey_hog`\)", channels.num_template_channels(channels.CN_GREY_HOG)),
    (r"or (\d+) \(`hog`\)", channels.num_template_channels(channels.HOG)),
    (r"C = (\d+) translation channels", channels.TRANSLATION_CHANNELS),
]


@pytest.mark.parametrize("pattern, value", QUOTED, ids=[p for p, _ in QUOTED])
def test_numbers_quoted_from_the_default_config(pattern: str, value: float) -> None:
    found = re.findall(pattern, DESIGN)
    assert found, f"docs/design.md no longer says {pattern!r}: update the page and this test together"
    assert {float(f) for f in found} == {float(value)}, f"docs/design.md: {pattern!r} says {found}, the code {value}"



REFERENCE = re.compile(r'(docs/[\w-]+\.md),? \(?"([^"]+)"')     # docs/results.md, "Speed"


def _sources() -> list[pathlib.Path]:
    files = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    for folder in ("jaxstaple", "experiments", "tests"):
        files += sorted(p for p in (REPO / folder).rglob("*") if p.suffix in (".py", ".sh", ".md"))
    return files


def test_section_references_name_a_heading() -> None:
    """A reference such as `docs/results.md, "Speed"` names (the start of) a heading of that page."""
    headings: dict[str, list[str]] = {}
    missing: list[str] = []
    for path in _sources():
        for doc, title in REFERENCE.findall(path.read_text()):
            title = " ".join(re.sub(r"\n\s*#?", " ", title).split())     # a title wrapped over lines (or comment lines)
            if doc not in headings:
                text = (REPO / doc).read_text() if (REPO / doc).is_file() else ""
                headings[doc] = [h.lower() for h in re.findall(r"^#+ (.*)$", text, re.M)]
            if not any(title.lower() in h for h in headings[doc]):
                missing.append(f"{path.relative_to(REPO)}: {doc}, {title!r}")
    assert not missing, "no such heading: " + "; ".join(missing)
