"""The `jaxstaple` program's own entry (`cli.main` with no argv): started with stdout closed it still runs and
writes its files; an interrupted command ends the process at once with the interrupt's code (`os._exit`, after
the streams are flushed), so XLA's threads cannot crash the interpreter's shutdown into exit 139 / 134."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from _fixtures import report_tree

from jaxstaple import cli


@pytest.fixture(autouse=True)
def _tables_only(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_PLOTS", "none")
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")


def test_a_closed_stdout_is_not_a_traceback(tmp_path_factory):
    # a hostile round: `jaxstaple report ... >&-` ended in an AttributeError traceback, exit 1
    root, out, _ = report_tree(tmp_path_factory)
    program = shutil.which("jaxstaple") or pytest.fail("the jaxstaple program is not installed beside this python")
    done = subprocess.run(["bash", "-c", f'"{program}" report "{out}" --root "{root}" >&-'], capture_output=True,
                          text=True, timeout=300, env={**os.environ})
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert (out / "report.md").is_file()


def test_jsonl_to_a_closed_stdout_is_refused(tmp_path):
    # a second hostile round: `track --jsonl - >&-` exited 0, the stream it asked for dropped without a word
    program = shutil.which("jaxstaple") or pytest.fail("the jaxstaple program is not installed beside this python")
    done = subprocess.run(["bash", "-c", f'"{program}" track 0 --box 1,1,4,4 --jsonl - --out "{tmp_path}/b.txt" >&-'],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and done.stderr.strip().endswith("name a file for --jsonl, or give it a stdout"), \
        done.stderr
    assert not (tmp_path / "b.txt").exists()


@pytest.mark.parametrize("code", [130, 141, 143])
def test_an_interrupted_program_ends_at_once_with_its_code(code, monkeypatch):
    ended = []

    def fake_exit(status):
        ended.append(status)
        raise SystemExit(status)
    monkeypatch.setattr(cli, "_main", lambda argv, **_: code)
    monkeypatch.setattr(os, "_exit", fake_exit)
    monkeypatch.setattr(sys, "argv", ["jaxstaple", "report", "x"])
    with pytest.raises(SystemExit):
        cli.main()
    assert ended == [code]
    assert cli.main(["report", "x"]) == code and ended == [code]        # a caller's own argv: returned, no exit
    monkeypatch.setattr(cli, "_main", lambda argv, **_: 2)
    assert cli.main() == 2 and ended == [code]                           # other codes return as before
