"""experiments/doc_tables.py: the docs' generated tables match their JSON, and the renderer
finds stale regions, rewrites them and names the file when a JSON file or an end marker is missing."""
import json
import os
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
EXPERIMENTS = REPO / "experiments"


@pytest.fixture
def dt(monkeypatch):
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    import doc_tables
    return doc_tables


def test_the_repository_docs_are_current():
    done = subprocess.run([sys.executable, str(EXPERIMENTS / "doc_tables.py"), "--check"], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr


TABLE = {"kind": "table", "source": "a test",
         "columns": [{"header": "tree"}, {"header": "wall s", "align": "r", "format": ".1f"},
                     {"header": "precision / AUC", "format": ".3f"}],
         "rows": [["a", 9.6, [0.7, 0.5]], ["b", None, [0.25, 0.125]]]}


def _doc(dt, name="t", body="| stale |", indent=""):
    lines = ["# Doc", "", "Intro:", "", indent + dt.marker(name), "", indent + body, "", indent + "<!-- /table -->", "", "End."]
    return "\n".join(lines) + "\n"


def test_stale_region_is_named_and_rewriting_makes_it_current(dt, tmp_path):
    (tmp_path / "t.json").write_text(json.dumps(TABLE))
    text = _doc(dt)
    new, stale = dt.update(text, tmp_path, "doc.md")
    assert stale == ["t"]
    assert "| tree | wall s | precision / AUC |\n|---|---:|---|\n| a | 9.6 | 0.700 / 0.500 |\n| b | - | 0.250 / 0.125 |" in new
    assert new.startswith("# Doc\n\nIntro:\n\n") and new.endswith("\n\nEnd.\n")   # the prose is left alone
    again, stale = dt.update(new, tmp_path, "doc.md")
    assert stale == [] and again == new


def test_check_and_rewrite_on_files(dt, tmp_path, capsys):
    (tmp_path / "docs" / "measurements").mkdir(parents=True)
    (tmp_path / "docs" / "measurements" / "t.json").write_text(json.dumps(TABLE))
    doc = tmp_path / "docs" / "x.md"
    doc.write_text(_doc(dt, indent="  "))              # a region inside a list item keeps its indentation
    assert dt.main(["--check", "--root", str(tmp_path)]) == 1
    assert "stale: docs/x.md: t" in capsys.readouterr().out
    assert dt.main(["--root", str(tmp_path)]) == 0
    assert "\n  | a | 9.6 | 0.700 / 0.500 |\n" in doc.read_text()
    assert dt.main(["--check", "--root", str(tmp_path)]) == 0
    # a JSON that changes makes the region stale again
    (tmp_path / "docs" / "measurements" / "t.json").write_text(json.dumps(dict(TABLE, rows=[["a", 1.0, None]])))
    assert dt.main(["--check", "--root", str(tmp_path)]) == 1


def test_missing_json_is_one_line_naming_the_file(dt, tmp_path, capsys):
    with pytest.raises(dt.TableError, match=r"doc\.md:5: .*nothere\.json: no such file") as err:
        dt.update(_doc(dt, "nothere"), tmp_path, "doc.md")
    assert "\n" not in str(err.value)
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "x.md").write_text(_doc(dt, "nothere/per_sequence"))
    assert dt.main(["--check", "--root", str(tmp_path)]) == 2
    message = capsys.readouterr().err
    assert message.count("\n") == 1 and "docs/measurements/nothere.json: no such file" in message


def test_marker_without_end_is_one_line_naming_the_file(dt, tmp_path):
    (tmp_path / "t.json").write_text(json.dumps(TABLE))
    text = _doc(dt).replace("<!-- /table -->", "")
    with pytest.raises(dt.TableError, match=r"^doc\.md:5: table t has no <!-- /table --> after it$"):
        dt.update(text, tmp_path, "doc.md")
    with pytest.raises(dt.TableError, match=r"^doc\.md:3: <!-- /table --> without its opening marker$"):
        dt.update("a\n\n<!-- /table -->\n", tmp_path, "doc.md")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(dt.TableError, match=r"bad\.json: not readable JSON"):
        dt.render("bad", tmp_path)
    with pytest.raises(dt.TableError, match=r"t\.json: no view 'nope' for kind 'table'"):
        dt.render("t/nope", tmp_path)


def test_cells_leave_out_parts_with_missing_figures(dt):
    assert dt.cell("{x:.2f}", {"x": 1.234}) == "1.23"
    assert dt.cell("{x:.2f}", {"x": None}) == "-"
    assert dt.cell("{x[y]}", {}) == "-"
    assert dt.cell(["{d:+.3f}", " [{lo:+.3f}, {hi:+.3f}]", ", {w} / {l} / {t}"],
                   {"d": 0.1, "lo": None, "hi": 0.2, "w": 1, "l": 2, "t": 3}) == "+0.100, 1 / 2 / 3"


def test_accuracy_json_renders_what_its_markdown_prints(dt, monkeypatch):
    """accuracy.json_record's layout and doc_tables' accuracy views agree with the script's own Markdown."""
    monkeypatch.setenv("JAXSTAPLE_COLOR_NAMES", os.environ.get("JAXSTAPLE_COLOR_NAMES", "unused"))  # import side effect
    import accuracy

    from jaxstaple.scoring import compare
    names = ["A", "B", "C", "D"]
    scores = {"staple": {"A": (0.9, 0.6), "B": (0.2, 0.1), "C": (0.5, 0.4), "D": (0.7, 0.5)},
              "ours": {"A": (0.95, 0.62), "B": (0.8, 0.5), "C": (0.5, 0.4), "D": (0.3, 0.2)},
              "port": {"A": (0.9, 0.6), "B": (0.25, 0.12), "C": (0.45, 0.41)}}
    specs = [("staple", "staple", {}), ("ours", "ours", {}), ("port", "port", {})]
    record = accuracy.json_record(
        specs, names, {"A": "s1", "B": "s1", "C": "s2", "D": "s2"}, {n: "ab"[i % 2] for i, n in enumerate(names)},
        scores, {"staple": 150.0, "ours": 120.0, "port": float("nan")},
        {"staple": [], "ours": [("B", 0.5, 0.1), ("C", 0.2, 0.4)], "port": []},
        {"staple": (0, 0, 0, 0), "ours": (7, 2, 1, 1), "port": (0, 0, 0, 0)}, [("ours", "staple"), ("staple", "port")],
        ["s1", "s2"])
    record = json.loads(json.dumps(record))        # what a file holds (strict JSON: no NaN)
    summary, = dt.VIEWS["accuracy", ""](record)
    assert "| ours (4) | 0.637 | 0.430 | 120.0 | 7 | 2 | 1 | 1 |" in summary
    assert "| port (3) | 0.533 | 0.377 | - | 0 | 0 | 0 | 0 |" in summary
    per_sequence, = dt.VIEWS["accuracy", "per_sequence"](record)
    assert per_sequence.split("\n")[-1] == "| D | 0.70 | 0.30 | - |"
    blocks = dt.VIEWS["accuracy", "comparisons"](record)
    assert blocks[0] == compare.format_comparison(compare.compare_scores("ours", scores["ours"], "staple", scores["staple"]))
    assert blocks[1].endswith("\nPer-sequence precision within 0.10: 3 of 3.")
    assert dt.VIEWS["accuracy", "jumps"](record) == [
        "ours: jumps that hurt (sequence, IoU of the CF box, IoU after): [('B', 0.5, 0.1)]"]
    subsets, = dt.VIEWS["accuracy", "subsets"](record)
    assert [r.split(" | ")[0] for r in subsets.split("\n")[2:]] == ["| `s1`", "| `s2`", "| half a (tuning half)",
                                                                     "| half b (held out)", "| all"]
