"""Compare two trees of experiments/tools/golden_outputs.sh: which files are byte-identical, which are equal once
wall-clock fields are masked, which differ.

    python experiments/tools/golden_compare.py OUT_BEFORE OUT_AFTER     # exit 1 when any file differs

Masked: the per-frame times files (times/, *_time.txt, *_time.value), lock files (a PID), `which.txt`;
in JSON, keys naming fps / time / seconds / elapsed / wall; in tables (Markdown, LaTeX, CSV, stdout), the
cells of a column headed fps or frames/s (and \\textbf, which moves with the fastest tracker); in text,
'N frames/s', 'N s', and a warning's source path; in .mat files, fields naming fps or time; each tree's
own path; in a write record (.jaxstaple-written.jsonl), the digest of a file that is itself equal once masked
(the record must name the same files, and the same digest for every byte-identical one). Everything else
must be equal.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import re
import sys
import zipfile

import numpy as np

TIMING_FILE = re.compile(r"(_time\.txt|_time\.value|\.lock)$")
TIMING_KEY = re.compile(r"fps|time|seconds|elapsed|wall")
TIMING_HEADER = re.compile(r"fps|frames/s", re.IGNORECASE)


def _mask_json(value):
    if isinstance(value, dict):
        return {k: ("<t>" if TIMING_KEY.search(k) else _mask_json(v)) for k, v in value.items()}
    if isinstance(value, list):
        return [_mask_json(v) for v in value]
    return value


def _mat_fields(value):
    if isinstance(value, np.ndarray) and value.dtype.names:
        return {n: _mat_fields(value[n]) for n in value.dtype.names if not TIMING_KEY.search(n.lower())}
    if isinstance(value, np.ndarray) and value.dtype == object:
        return [_mat_fields(v) for v in value.ravel()]
    return value.tobytes() if isinstance(value, np.ndarray) else repr(value)


def content(path: pathlib.Path, root: pathlib.Path):
    """The file's content with the wall-clock parts masked (see the module docstring)."""
    if path.suffix == ".mat":
        import scipy.io
        return {k: _mat_fields(v) for k, v in scipy.io.loadmat(path).items() if not k.startswith("__")}
    if path.suffix == ".zip":
        with zipfile.ZipFile(path) as z:
            return {n: z.read(n) for n in z.namelist() if not TIMING_FILE.search(n)}
    try:
        text = path.read_text().replace(str(root), "ROOT")
    except UnicodeDecodeError:
        return path.read_bytes()
    if path.suffix == ".json":
        try:
            return _mask_json(json.loads(text))
        except ValueError:
            pass
    text = re.sub(r"\d+(\.\d+)? (frames/s|s compiling|s)\b", r"<t> \2", text)
    return re.sub(r"/\S*/jaxstaple/\S+\.py:\d+:", "<source>:", text)


def _cell(text: str) -> str:
    return re.sub(r"\\textbf\{([^}]*)\}", r"\1", text).strip()


def tables_equal(a: str, b: str) -> bool:
    """Equal line by line, except cells of a column whose header (a line equal in both) names fps."""
    lines_a, lines_b = a.splitlines(), b.splitlines()
    if len(lines_a) != len(lines_b):
        return False
    timing_columns: dict[str, set[int]] = {}
    for x, y in zip(lines_a, lines_b):
        if x == y:
            for sep in "|&,":
                cells = x.split(sep)
                if len(cells) > 1 and any(TIMING_HEADER.search(c) for c in cells):
                    timing_columns[sep] = {i for i, c in enumerate(cells) if TIMING_HEADER.search(c)}
            continue
        for sep in "|&,":
            cx, cy = x.split(sep), y.split(sep)
            if len(cx) == len(cy) > 1:
                differing = {i for i in range(len(cx)) if _cell(cx[i]) != _cell(cy[i])}
                if differing <= timing_columns.get(sep, set()):
                    break
        else:
            return False
    return True


RECORD = ".jaxstaple-written.jsonl"


def records_equal(a: pathlib.Path, b: pathlib.Path, rel: pathlib.Path) -> bool:
    """The write records at `rel` name the same files, and the same sha256 wherever the named file is
    byte-identical in both trees (a times or report file differs with the wall clock, and so does its digest)."""
    def read(tree):
        return {r["path"]: r["sha256"] for r in map(json.loads, (tree / rel).read_text().splitlines())}
    ra, rb = read(a), read(b)
    if set(ra) != set(rb):
        return False
    folder_a, folder_b = (a / rel).parent, (b / rel).parent
    for path, digest in ra.items():
        fa, fb = folder_a / path, folder_b / path
        same_bytes = fa.is_file() and fb.is_file() and fa.read_bytes() == fb.read_bytes()
        if digest != rb[path] and same_bytes:
            return False
    return True


def compare(a: pathlib.Path, b: pathlib.Path) -> tuple[int, int, list[str]]:
    """(byte-identical files, files equal once masked, problems)."""
    files_a = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    problems = [f"only in {a}: {x}" for x in sorted(files_a - files_b)]
    problems += [f"only in {b}: {x}" for x in sorted(files_b - files_a)]
    same = masked = 0
    for rel in sorted(files_a & files_b):
        if rel.name == "which.txt" or TIMING_FILE.search(rel.name) or "times" in rel.parts:
            masked += 1
        elif (a / rel).read_bytes() == (b / rel).read_bytes():
            same += 1
        elif rel.name == RECORD:
            if records_equal(a, b, rel):
                masked += 1
            else:
                problems.append(f"differs: {rel}")
        else:
            ca, cb = content(a / rel, a), content(b / rel, b)
            if ca == cb or (isinstance(ca, str) and isinstance(cb, str) and tables_equal(ca, cb)):
                masked += 1
            else:
                problems.append(f"differs: {rel}")
    return same, masked, problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=pathlib.Path)
    parser.add_argument("after", type=pathlib.Path)
    args = parser.parse_args(argv)
    for tree in (args.before, args.after):
        if not (tree / "codes").is_file():
            parser.error(f"{tree} is not an output tree of experiments/tools/golden_outputs.sh (no {tree / 'codes'})")
    same, masked, problems = compare(args.before, args.after)
    print(f"{same} byte-identical, {masked} equal once wall-clock fields are masked, {len(problems)} differ")
    for line in problems:
        print(" ", line)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
