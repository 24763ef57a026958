"""Shared pieces of the eval tests (test_ray, test_plots, test_report_outputs): the synthetic dataset
trees and result files they score, polling, and a Python snippet run in a fresh interpreter.

The tree builders themselves live beside the tests that introduced them and are re-exported here, so
a test takes every synthetic tree from this one module:
  make_tree(root, specs, bad=)   video sequences for the trackers to run on (GOOD, KILL: their specs;
                                 bad=True adds 'corrupt', 'nogt' and 'short')          (test_runner)
  make_dataset(root)             three tiny folder sequences for reports: 1-based OTB, UAV with NaN
                                 rows, 0-based VOT                              (test_results_report)
  make_results(out, seqs)        'perfect', 'noisy' and 'partial' results for them (test_results_report)
  write_folder_sequence(root, name, n, seed)   one 96x128 synthetic sequence         (test_reliability)
"""
from __future__ import annotations

import csv
import io
import pathlib
import subprocess
import sys
import time

import numpy as np
from test_reliability import write_folder_sequence
from test_results_report import make_dataset, make_results
from test_runner import GOOD, KILL, make_tree

from jaxstaple.datasets import load_dataset
from jaxstaple.scoring import results

__all__ = ["GOOD", "KILL", "make_tree", "make_dataset", "make_results", "write_folder_sequence", "report_tree",
           "write_gt_result", "report_csv_rows", "wait_until", "run_python"]


def report_tree(tmp_path_factory) -> tuple[pathlib.Path, pathlib.Path, list]:
    """(root, out, seqs): `make_dataset` in a fresh folder, its Sequences, and `make_results` for them
    in another fresh folder."""
    root = tmp_path_factory.mktemp("data")
    out = tmp_path_factory.mktemp("out")
    make_dataset(root)
    seqs, _ = load_dataset(root)
    make_results(out, seqs)
    return root, out, seqs


def write_gt_result(out, tracker: str, seq, seconds_per_frame: float = 0.01) -> pathlib.Path:
    """OUT/<tracker>/<seq>.txt with the sequence's own ground truth as boxes (a perfect tracker) and a
    times file of `seconds_per_frame` per frame."""
    return results.write_result(out, tracker, seq, seq.gt_xywh, np.full(seq.num_frames, seconds_per_frame))


def report_csv_rows(out) -> list[dict]:
    """The rows of OUT/report.csv, as csv.DictReader gives them (every value a string)."""
    return list(csv.DictReader(io.StringIO((pathlib.Path(out) / "report.csv").read_text())))


def wait_until(condition, timeout: float, interval: float):
    """Call `condition()` every `interval` seconds until it returns something truthy (returned) or
    `timeout` seconds have passed (then its last, falsy value; None if it was never called)."""
    deadline = time.monotonic() + timeout
    value = None
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(interval)
    return value


def run_python(code: str, env: dict, timeout: float = 120) -> subprocess.CompletedProcess:
    """`python -c code` in a fresh interpreter with environment `env`; stdout and stderr captured as text."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=timeout)
