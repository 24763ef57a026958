"""Fuzz of the dataset and result readers with damaged text files: random bytes, wrong
separators, missing and blank lines, huge and infinite numbers, broken JSON and MATLAB tables; and
ground-truth rows of every length, separator and decimal style, gaps and duplicates in
frame numbering, and folder names with glob characters.

Invariant: a reader either returns well-formed data or raises a ValueError (DatasetError) whose
message is one line and names the file; `load_dataset` never raises and every failure message names
the file; nothing else (no UnicodeDecodeError, IndexError, OverflowError, traceback) gets out.

Budget: JAXSTAPLE_FUZZ_EXAMPLES (default 60 per test: these never compile anything and take about a
second each on 2 cores); derandomized, so CI sees the same examples every run.
"""
from __future__ import annotations

import json
import os
import pathlib
import tempfile

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis", reason="the fuzzers need hypothesis (pip install -e '.[test]')")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st

from jaxstaple.datasets import _io, load_dataset
from jaxstaple.datasets.sequence import Sequence  # noqa: E402
from jaxstaple.io import frames as frames_mod  # noqa: E402
from jaxstaple.io import listing  # noqa: E402
from jaxstaple.scoring import results  # noqa: E402

EXAMPLES = int(os.environ.get("JAXSTAPLE_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# pieces of damaged text: good numbers, separators of every kind, words, huge numbers, NaN, inf
_TOKENS = st.sampled_from(["1", "2.5", "-3", "0", "10", "1e400", "-1e999", "1e308", "nan", "NaN", "inf",
                           "51,5", "47,0;", "1_0", "\u0661", "0x1f", "1,1,10,10,20,20", "1,2,3,4,",
                           "x", "m", ",", ";", " ", "\t", ",,", "\n", "\n\n", "\r\n", "12,34,56,78",
                           "1 2 3 4", "1\t2\t3\t4", "#", "'", "(", ")", "{", "}", "[", "]", "\"", ":",
                           "struct(", "'name'", "'startFrame'", "\x00", "é", "\ufeff"])
TEXT = st.lists(_TOKENS, max_size=40).map("".join)
BYTES = st.one_of(st.binary(max_size=200), TEXT.map(lambda t: t.encode("utf-8")),
                  st.tuples(TEXT, st.binary(min_size=1, max_size=8)).map(lambda p: p[0].encode() + p[1]))


def _check_error(exc: BaseException, path) -> None:
    assert isinstance(exc, ValueError), f"{type(exc).__name__}: {exc}"
    message = str(exc)
    assert "\n" not in message, message
    assert str(path) in message, message


def _write(folder: pathlib.Path, name: str, data: bytes) -> pathlib.Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


@FUZZ
@given(data=BYTES, polygons=st.booleans())
def test_ground_truth_reader(data, polygons):
    with tempfile.TemporaryDirectory() as d:
        path = _write(pathlib.Path(d), "groundtruth.txt", data)
        try:
            boxes = _io.read_boxes_xywh(path, allow_polygons=polygons)
        except Exception as exc:
            _check_error(exc, path)
            return
        assert boxes.ndim == 2 and boxes.shape[1] == 4 and len(boxes) >= 1
        assert not np.isinf(boxes).any()      # finite, or NaN rows (occluded frames)


@FUZZ
@given(data=BYTES, suffix=st.sampled_from([".json", ".m", ".csv", ".txt"]))
def test_range_table_reader(data, suffix):
    with tempfile.TemporaryDirectory() as d:
        path = _write(pathlib.Path(d), f"sequence_ranges{suffix}" if suffix != ".m" else "configSeqs.m", data)
        try:
            ranges = _io.read_ranges(path)
        except Exception as exc:
            _check_error(exc, path)
            return
        for r in ranges:
            assert isinstance(r.start, int) and "/" not in r.name and r.name not in ("", ".", "..")


@FUZZ
@given(data=st.one_of(BYTES, st.dictionaries(st.text(max_size=5), st.one_of(
    st.integers(), st.text(max_size=4), st.dictionaries(st.text(max_size=12), st.one_of(st.integers(), st.text(max_size=4)),
                                                          max_size=3)), max_size=3).map(lambda v: json.dumps(v).encode())))
def test_json_tables(data):
    with tempfile.TemporaryDirectory() as d:
        for reader, name in ((_io.read_ranges, "sequence_ranges.json"), (_io.read_attribute_table, "attributes.json")):
            path = _write(pathlib.Path(d), name, data)
            try:
                reader(path)
            except Exception as exc:
                _check_error(exc, path)


@FUZZ
@given(data=BYTES)
def test_attribute_file_reader(data):
    with tempfile.TemporaryDirectory() as d:
        path = _write(pathlib.Path(d), "att.txt", data)
        try:
            codes = _io.read_attribute_file(path, ("SV", "ARC", "OV"))
        except Exception as exc:
            _check_error(exc, path)
            return
        assert all(isinstance(c, str) and c for c in codes)


@FUZZ
@given(data=BYTES, frames=st.integers(1, 4))
def test_result_file_reader(data, frames):
    seq = Sequence("s", tuple(f"{i}.jpg" for i in range(frames)), np.zeros((frames, 4)))
    with tempfile.TemporaryDirectory() as d:
        path = _write(pathlib.Path(d), "t/s.txt", data)
        _write(pathlib.Path(d), "t/times/s_time.txt", data)
        try:
            boxes = results.read_boxes(d, "t", seq)
        except Exception as exc:
            _check_error(exc, path)
            boxes = None
        else:
            assert boxes.shape == (frames, 4) and not np.isinf(boxes).any()
        times = results.read_times(d, "t", seq)         # None when unusable, never an exception
        assert times is None or times.shape == (frames,)
        # done: eval's two files, the boxes and the times, both well-formed
        assert results.is_done(d, "t", seq) == (boxes is not None and times is not None)


@FUZZ
@given(gt=BYTES, listing=st.one_of(st.none(), BYTES), meta=st.one_of(st.none(), BYTES),
       fmt=st.sampled_from(["auto", "folder", "vot", "otb"]))
def test_load_dataset_never_raises(gt, listing, meta, fmt):
    """A whole tree with damaged files: load_dataset reports failures (each naming a file or the
    root) and never raises."""
    with tempfile.TemporaryDirectory() as d:
        root = pathlib.Path(d) / "root"
        for name in ("alpha", "beta"):
            folder = root / name
            (folder / "img").mkdir(parents=True)
            (folder / "color").mkdir()
            for i in range(3):
                (folder / "img" / f"{i + 1:04d}.jpg").write_bytes(b"\xff\xd8")
                (folder / "color" / f"{i + 1:08d}.jpg").write_bytes(b"\xff\xd8")
            _write(folder, "groundtruth.txt" if fmt != "otb" else "groundtruth_rect.txt",
                   gt if name == "alpha" else b"1,2,3,4\n1,2,3,4\n1,2,3,4\n")
            if meta is not None:
                _write(folder, "meta.json", meta)
        if listing is not None:
            _write(root, "list.txt", listing)
        seqs, failures = load_dataset(root, fmt)
        for f in failures:
            assert "\n" not in f.message, f.message
            assert str(root) in f.message or f.name in f.message or "list.txt" in f.message, f.message
        for s in seqs:
            assert s.gt_xywh.shape == (3, 4) or s.num_frames >= 1


# ----------------------------------------------------------------------------- row shapes, gaps, names

_SEPARATOR = st.sampled_from([",", ";", " ", "\t", ", ", " ,", "\t,"])
_ROW = st.tuples(st.lists(st.integers(0, 999), min_size=1, max_size=11), _SEPARATOR, st.booleans(), st.booleans())


def _row_text(values, sep, trailing, comma_decimals) -> str:
    """A row of `values` joined by `sep`; with comma_decimals every value is written '12,5' (a comma
    as the decimal mark, as a European spreadsheet exports it, then with ';', a space or a tab between
    values: a comma-based separator is replaced by ';')."""
    if comma_decimals and "," in sep:
        sep = ";"
    tokens = [f"{v},5" if comma_decimals else str(v) for v in values]
    return sep.join(tokens) + (sep.strip() if trailing else "")


def _readable(index, values, sep, comma_decimals, polygons) -> bool:
    """The oracle: whether row `index` must be read (else refused). Comma decimals never are, except
    two values between spaces ('51,5 47,0' is also four integers: the one ambiguity, documented in
    _io.split_row); the first row must have an area."""
    if comma_decimals:
        return len(values) == 2 and "," not in sep and ";" not in sep and (index > 0 or values[1] > 0)
    if len(values) == 4:
        return index > 0 or (values[2] > 0 and values[3] > 0)
    if polygons and len(values) == 8:
        pts = np.asarray(values, float).reshape(4, 2)
        extent = pts.max(0) - pts.min(0)
        return index > 0 or bool((extent > 0).all())
    return False


@FUZZ
@given(rows=st.lists(_ROW, min_size=1, max_size=5), polygons=st.booleans())
def test_ground_truth_row_shapes(rows, polygons):
    """A row is read only when it is exactly 4 numbers (or 8, a polygon, where polygons are allowed),
    each as written; everything else (MOT-style 6/10 values, comma decimals, ...) is refused naming
    the file and a bad line. Oracle: the values as generated (`_readable`)."""
    lines = [_row_text(*r) for r in rows]
    text = "\n".join(lines) + "\n"
    readable = [_readable(i, v, sep, comma, polygons) for i, (v, sep, _, comma) in enumerate(rows)]
    with tempfile.TemporaryDirectory() as d:
        path = _write(pathlib.Path(d), "groundtruth.txt", text.encode())
        try:
            boxes = _io.read_boxes_xywh(path, allow_polygons=polygons)
        except Exception as exc:
            _check_error(exc, path)
            assert not all(readable), (str(exc), lines)
            assert any(f"line {i + 1}" in str(exc) for i, ok in enumerate(readable) if not ok), (str(exc), lines)
            return
        assert all(readable), lines
        for (values, _, _, comma), box in zip(rows, boxes):
            if comma:
                continue                             # the documented two-value ambiguity
            if len(values) == 4:
                np.testing.assert_array_equal(box, values)
            else:
                pts = np.asarray(values, float).reshape(4, 2)
                np.testing.assert_array_equal(box, [*pts.min(0), *(pts.max(0) - pts.min(0))])


@FUZZ
@given(last=st.integers(2, 14), removed=st.sets(st.integers(1, 14), max_size=3), dup=st.one_of(
    st.none(), st.integers(1, 14)), rows=st.integers(1, 14), digits=st.integers(1, 6),
    prefix=st.sampled_from(["", "img", "frame_"]), start=st.sampled_from([0, 1, 300]))
def test_frame_gaps_never_shift_the_ground_truth(last, removed, dup, rows, digits, prefix, start):
    """Frames start..start+last-1 minus `removed`, perhaps one number twice (.jpg and .png), and
    `rows` ground-truth rows: the sequence loads exactly when the first `rows` frames are numbered
    at one constant step with no number twice, and then row i pairs with the i-th of them; otherwise
    the failure names a frame file of the folder."""
    numbers = [start + i for i in range(last) if i + 1 not in removed]
    names = [f"{prefix}{n:0{digits}d}.jpg" for n in numbers]
    if dup is not None and start + dup - 1 in numbers:
        names.append(f"{prefix}{start + dup - 1:0{digits}d}.png")
    with tempfile.TemporaryDirectory() as d:
        root = pathlib.Path(d) / "root"
        (root / "s" / "img").mkdir(parents=True)
        for name in names:
            (root / "s" / "img" / name).write_bytes(b"\xff\xd8")
        (root / "s" / "groundtruth.txt").write_text("".join(f"{i + 1},2,3,4\n" for i in range(rows)))
        seqs, failures = load_dataset(root, "folder")
        ordered = sorted(names, key=listing.natural_key)
        chosen = [_io.frame_number(pathlib.Path(n)) for n in ordered[:rows]]
        steps = {b - a for a, b in zip(chosen, chosen[1:])}
        # one row beside several frames is a ground truth cut short (only a test split publishes one box)
        expected_ok = (len(ordered) >= rows and (len(steps) <= 1 and 0 not in steps)
                       and not (rows == 1 and len(ordered) > 1))
        assert bool(seqs) == expected_ok, (ordered, rows, failures)
        if seqs:
            assert [pathlib.Path(p).name for p in seqs[0].frame_paths] == ordered[:rows]
            np.testing.assert_array_equal(seqs[0].gt_xywh[:, 0], np.arange(1, rows + 1))
        else:
            message = failures[0].message
            assert "\n" not in message and "groundtruth.txt" in message, message


_NAME_CHARS = st.sampled_from(list("ab1_- ") + ["[", "]", "*", "?", "[1]", "é", "{", "}"])


@FUZZ
@given(root_name=st.lists(_NAME_CHARS, min_size=1, max_size=6).map("".join),
       seq_name=st.lists(_NAME_CHARS, min_size=1, max_size=6).map("".join))
def test_names_with_glob_characters(root_name, seq_name):
    """Root and sequence folders named with '[', '*', '?' and spaces load, and `track` (open_source)
    lists the same frames in the same order as the loader: no name is ever read as a glob."""
    root_name, seq_name = root_name.strip() or "r", seq_name.strip() or "s"
    with tempfile.TemporaryDirectory() as d:
        root = pathlib.Path(d) / root_name
        img = root / seq_name / "img"
        img.mkdir(parents=True)
        for i in (8, 9, 10):                 # natural order: 8, 9, 10 (not '10' < '8')
            (img / f"{i}.jpg").write_bytes(b"\xff\xd8")
        (root / seq_name / "groundtruth.txt").write_text("1,2,3,4\n" * 3)
        seqs, failures = load_dataset(root, "folder")
        assert not failures and [s.name for s in seqs] == [seq_name], failures
        listed = frames_mod.open_source(str(root / seq_name)).paths
        assert list(seqs[0].frame_paths) == listed
        assert [pathlib.Path(p).name for p in listed] == ["8.jpg", "9.jpg", "10.jpg"]
