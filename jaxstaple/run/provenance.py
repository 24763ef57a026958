"""What made a result folder's boxes, so a resumed run never mixes two runs in one folder.

Two checks, made by `eval` and `sweep` before anything is tracked (a refusal is one line and leaves OUT as it was):

- **The configuration** (`check_config`): OUT/<folder>/config.json (`RECORD`) records the tracker (its name)
  and its whole config (every field of its StapleConfig, overrides and swept values included), the Color Names
  table it tracks with (a digest of the table's values: the same table from another path is the same; 'fallback' is
  jaxstaple's own approximation) and the jaxstaple version (not compared). A run into a folder whose record
  differs is refused, naming the fields that differ. A folder without one (results of an older jaxstaple) gets
  this run's record, with a note saying so.
- **The data** (`stale_results`): a complete result whose first row is not the sequence's first ground-truth
  box (the box every run starts from) was tracked on other data (a re-annotated first frame, frames and ground
  truth extracted again at another resolution) and is not skipped as done: the run is refused, naming it.
  Frames replaced under the same ground truth are not seen (nothing records the frames).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..core.config import StapleConfig
from ..datasets import Sequence
from ..io import outputs
from ..io.errors import UserError, first_few
from ..scoring import results

__all__ = ["RECORD", "record_of", "check_config", "write_config", "stale_results", "check_resumable", "write_configs"]

RECORD = "config.json"
# a result's first row is the first ground-truth box written with 3 decimals (`results.write_boxes`): 0.5e-3 of
# rounding, and a box 1-based in its files moves by exactly 1 px, so 2e-3 px tells a rounded copy from another box
_FIRST_BOX_ATOL = 2e-3
# the config field that names where the table is read from: the table's own digest stands for it
_WHERE_THE_TABLE_IS = "color_names_path"


def _table_of(config: StapleConfig) -> str:
    """'unused', 'fallback' or 'w2c sha256:<16 hex>' of the table's float32 values."""
    if not config.needs_color_table:
        return "unused"
    from ..core.features.color_names_table import load_color_names
    loaded = load_color_names(config.color_names_path)
    if loaded.source == "fallback":
        return "fallback"
    return "w2c sha256:" + hashlib.sha256(np.ascontiguousarray(loaded.table, np.float32).tobytes()).hexdigest()[:16]


def record_of(tracker: str, config: StapleConfig | None) -> dict[str, Any]:
    """The record of a jaxstaple tracker's `config` (None: an OpenCV baseline, whose record is its name)."""
    from importlib import metadata
    try:
        version = metadata.version("jaxstaple")
    except metadata.PackageNotFoundError:      # run from a source tree that was never installed
        version = "unknown"
    if config is None:      # an OpenCV baseline: its name is its configuration (OpenCV's version recorded, not compared)
        import cv2
        return {"tracker": tracker, "config": None, "color_names": "unused", "jaxstaple": version,
                "opencv": cv2.__version__}
    fields = {k: v for k, v in dataclasses.asdict(config).items() if k != _WHERE_THE_TABLE_IS}
    # through JSON and back: tuples read back as lists, so a record compares equal to the config it came from
    return {"tracker": tracker, "config": json.loads(json.dumps(fields)), "color_names": _table_of(config),
            "jaxstaple": version}


def _read(path: pathlib.Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UserError(f"{path}: not a config record jaxstaple wrote ({exc}); move it away to resume") from None
    if not isinstance(record, dict) or "config" not in record or "color_names" not in record:
        raise UserError(f"{path}: not a config record jaxstaple wrote (no 'config' and 'color_names'); "
                        "move it away to resume")
    return record


def _differences(was: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """'field: A there, B now' for each compared entry that differs."""
    found = []
    if was.get("tracker") != now["tracker"]:        # a folder copied or renamed from another tracker's
        found.append(f"tracker: {json.dumps(was.get('tracker'))} there, {json.dumps(now['tracker'])} now")
    if was.get("color_names") != now["color_names"]:
        found.append(f"Color Names table: {was.get('color_names')} there, {now['color_names']} now")
    a, b = was.get("config"), now["config"]
    if not (isinstance(a, dict) and isinstance(b, dict)):
        if a != b:
            found.append(f"config: {json.dumps(a)[:60]} there, {json.dumps(b)[:60]} now")
        return found
    for key in sorted(set(a) | set(b)):
        if a.get(key, "(none)") != b.get(key, "(none)"):
            found.append(f"{key}: {json.dumps(a.get(key, '(none)'))} there, {json.dumps(b.get(key, '(none)'))} now")
    return found


def _holds_results(folder: pathlib.Path) -> bool:
    return any(p.is_file() for p in folder.glob("*.txt"))


def check_config(out: pathlib.Path, folder: str, record: dict[str, Any]) -> str | None:
    """UserError when OUT/<folder>/config.json records another configuration and the folder holds results;
    None when the record is this run's; otherwise '' (the record is to be written: a new folder, or one whose
    results are all gone) or, for a folder of results without a record, a note saying this run's is taken."""
    path = out / folder / RECORD
    if os.path.lexists(path):           # a folder or a link there is read, and refused, like a bad file
        differ = _differences(_read(path), record)
        if not differ:
            return None
        if _holds_results(out / folder):
            raise UserError(f"{out / folder} holds results of another configuration ({first_few(differ, 2)}): "
                            f"use another --out, or move {out / folder} away to track it again")
        return ""
    if _holds_results(out / folder):
        return (f"note: {out / folder} has results without a {RECORD} (an older jaxstaple): recorded this run's "
                "configuration for them")
    return ""


def write_config(out: pathlib.Path, folder: str, record: dict[str, Any]) -> None:
    """OUT/<folder>/config.json of `record` (through the write guard)."""
    outputs.write_text(out / folder / RECORD, json.dumps(record, indent=1, sort_keys=True) + "\n",
                       "config record", root=out, kind="config-json")


def stale_results(out: pathlib.Path, folder: str, seqs: Iterable[Sequence]) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, result's first box, first ground-truth box), 0-based, of each sequence whose complete result
    under OUT/<folder> does not start at the sequence's first ground-truth box (tracked on other data)."""
    stale = []
    for seq in seqs:
        try:            # what `results.is_done` reads (damaged-frame records aside), read once
            result = results.read_result(out, folder, seq)
        except (OSError, ValueError):
            continue
        if not result.written_by_eval:
            continue
        first, gt = result.boxes[0], np.asarray(seq.init_box_xywh, np.float64)
        if not np.allclose(first, gt, rtol=0, atol=_FIRST_BOX_ATOL):
            stale.append((seq.name, first, gt))
    return stale


def _box(box: np.ndarray) -> str:
    return ",".join(f"{v:g}" for v in np.round(box, 3))


def check_resumable(out: pathlib.Path, folders: dict[str, dict[str, Any]],
                    seqs: list[Sequence]) -> tuple[list[str], dict[str, dict[str, Any]]]:
    """Both checks for each result folder (folders: {folder: its record}), before a run writes anything:
    UserError naming the first folder of another configuration or the first results of other data. Returns
    the notes to show and the records to write (`write_configs`, once nothing can refuse the run)."""
    notes, to_write = [], {}
    for folder, record in folders.items():
        # (a link is the write guard's to judge, with its own words: `io.outputs`)
        if not (out / folder).is_symlink() and (out / folder).exists() and not (out / folder).is_dir():
            raise UserError(f"{out / folder} is not a folder, and the results of {folder} go there: move it away "
                            "or use another --out")
        note = check_config(out, folder, record)
        if note is not None:
            to_write[folder] = record
        if note:
            notes.append(note)
        stale = stale_results(out, folder, seqs)
        if stale:
            (name, was, gt), many = stale[0], len(stale) > 1
            shown = first_few([f"{s}.txt" for s, _, _ in stale], 3)
            raise UserError(f"{out / folder}: {shown} {'do' if many else 'does'} not start at the first "
                            f"ground-truth box ({name}: {_box(was)} there, {_box(gt)} in the ground truth, 0-based): "
                            f"tracked on other data; move {'them' if many else 'it'} away (or use another --out) "
                            "to track again")
    return notes, to_write


def write_configs(out: pathlib.Path, to_write: dict[str, dict[str, Any]]) -> None:
    """The config records `check_resumable` returned (folders without this run's)."""
    for folder, record in to_write.items():
        write_config(out, folder, record)
