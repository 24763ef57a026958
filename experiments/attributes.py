"""Where does each tracker of an `accuracy.py --json` record win or lose, by attribute? Mean precision@20 /
AUC of each tracker over the sequences that carry each attribute.

    python experiments/attributes.py RECORD.json [--roots ../shared/data/sequences,$JAXSTAPLE_EXTRA_DATA]
        [--trackers staple,ours,ours_plus,opencv_csrt] [--json OUT.json]

Attributes come from two places, and the table says which:
- the dataset's own labels where the loader finds them (OTB/UAV123/VOT attribute files, meta.json):
  occlusion (OCC, FOC/POC), similar objects / background clutter (SOB, BC), and the rest;
- three that the ground truth decides, derived the same way for every sequence with UAV123's definitions
  (Mueller et al., ECCV 2016): fast motion FM* (the box centre moves more than 20 px between two
  consecutive annotated frames), scale variation SV* (the box area leaves [0.5, 2] times the first
  frame's), low resolution LR* (fewer than 400 pixels in the box on some frame).
The derived ones carry a star so they are not mistaken for a dataset's labels.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from doc_tables import declared_table, run_info  # noqa: E402

# dataset codes grouped under the five headings of the UAV attribute table (a sequence counts once per heading)
HEADINGS = [
    ("fast motion (FM*)", {"FM*"}),
    ("scale variation (SV*)", {"SV*"}),
    ("low resolution (LR*)", {"LR*"}),
    ("occlusion (OCC, POC, FOC)", {"OCC", "POC", "FOC", "FOC/OV"}),
    ("similar objects / clutter (SOB, BC)", {"SOB", "BC"}),
]


def derived_attributes(gt_xywh) -> set[str]:
    """FM*, SV*, LR* of one sequence's ground truth (float[T, 4], NaN rows = not annotated)."""
    gt = np.asarray(gt_xywh, np.float64)
    ok = np.isfinite(gt).all(axis=1) & (gt[:, 2] > 0) & (gt[:, 3] > 0)
    tags = set()
    centres = gt[:, :2] + gt[:, 2:] / 2
    both = ok[1:] & ok[:-1]
    if both.any() and (np.linalg.norm(np.diff(centres, axis=0), axis=1)[both] > 20.0).any():
        tags.add("FM*")
    area = gt[:, 2] * gt[:, 3]
    first = area[np.argmax(ok)] if ok.any() else np.nan
    if ok.any() and ((area[ok] / first < 0.5) | (area[ok] / first > 2.0)).any():
        tags.add("SV*")
    if ok.any() and (area[ok] < 400.0).any():
        tags.add("LR*")
    return tags


def attribute_table(record: dict, attributes: dict[str, set[str]], labels: list[str]) -> dict:
    """A doc_tables "table" record: one row per heading (and "all"), columns n, then precision / AUC per label."""
    per = {t["label"]: t["per_sequence"] for t in record["trackers"] if t["label"] in labels}
    missing = [lb for lb in labels if lb not in per]
    if missing:
        raise SystemExit(f"error: the record has no tracker {', '.join(missing)} (it has "
                         f"{', '.join(t['label'] for t in record['trackers'])})")
    names = [s["name"] for s in record["sequences"] if all(s["name"] in per[lb] for lb in labels)]
    columns = [{"header": "attribute"}, {"header": "sequences", "align": "r", "format": "d"}]
    for lb in labels:
        columns.append({"header": f"{lb} prec.", "align": "r", "format": ".3f"})
        columns.append({"header": f"{lb} AUC", "align": "r", "format": ".3f"})
    rows = []
    for heading, codes in [("all", None)] + HEADINGS:
        part = [n for n in names if codes is None or attributes.get(n, set()) & codes]
        if not part:
            continue
        row = [heading, len(part)]
        for lb in labels:
            row.append(float(np.mean([per[lb][n]["precision"] for n in part])))
            row.append(float(np.mean([per[lb][n]["auc"] for n in part])))
        rows.append(row)
    return {"kind": "table", "source": "experiments/attributes.py", "columns": columns, "rows": rows,
            "sequences": {n: sorted(attributes.get(n, ())) for n in names}}


def main(argv=None) -> int:
    # imported here, not at the top: importing it points JAXSTAPLE_COLOR_NAMES at ../shared's table
    import accuracy
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("record", help="an accuracy.py --json file")
    ap.add_argument("--roots", default=",".join(accuracy.DEFAULT_ROOTS))
    ap.add_argument("--trackers", default="staple,ours,ours_plus,opencv_csrt")
    ap.add_argument("--json", help="also write the table as a doc_tables record here")
    args = ap.parse_args(argv)
    try:
        record = json.loads(pathlib.Path(args.record).read_text())
    except (OSError, ValueError) as e:
        print(f"error: cannot read {args.record}: {e}", file=sys.stderr)
        return 2
    if record.get("kind") != "accuracy":
        print(f"error: {args.record} is not an accuracy.py --json record (kind {record.get('kind')!r})", file=sys.stderr)
        return 2
    seqs = accuracy.load_sequences(args.roots.split(","))
    wanted = {s["name"] for s in record["sequences"]}
    absent = sorted(wanted - set(seqs))
    if absent:
        print(f"error: {len(absent)} sequences of the record are not under --roots: {', '.join(absent[:5])}", file=sys.stderr)
        return 2
    attributes = {n: set(seqs[n][0].attributes) | derived_attributes(seqs[n][0].gt_xywh) for n in wanted}
    table = attribute_table(record, attributes, args.trackers.split(","))
    table.update(run_info(argv, note=f"from {args.record}"))
    print("\n".join(declared_table(table)))
    for n in sorted(table["sequences"]):
        print(f"  {n}: {' '.join(table['sequences'][n]) or '-'}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(table, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
