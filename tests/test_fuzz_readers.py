"""Fuzz of the dataset and result readers with damaged text files (issue 9): random bytes, wrong
separators, missing and blank lines, huge and infinite numbers, broken JSON and MATLAB tables.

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

from jaxstaple.datasets import (
    _io,  # noqa: E402
    load_dataset,  # noqa: E402
)
from jaxstaple.datasets.sequence import Sequence  # noqa: E402
from jaxstaple.eval import results  # noqa: E402

EXAMPLES = int(os.environ.get("JAXSTAPLE_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# pieces of damaged text: good numbers, separators of every kind, words, huge numbers, NaN, inf
_TOKENS = st.sampled_from(["1", "2.5", "-3", "0", "10", "1e400", "-1e999", "1e308", "nan", "NaN", "inf",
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
