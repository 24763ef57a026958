"""The VOT toolkit setup of docs/evaluation.md, checked without the toolkit: the pinned
versions that run, a trackers.ini that the toolkit's reader (configparser) takes, and a command that
is jaxstaple's own console script with arguments it accepts."""
from __future__ import annotations

import configparser
import pathlib
import re
import shlex

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def setup_block() -> str:
    text = (ROOT / "docs" / "evaluation.md").read_text()
    m = re.search(r"<!-- vot-setup -->(.*?)<!-- /vot-setup -->", text, re.S)
    assert m, "docs/evaluation.md has no <!-- vot-setup --> block"
    return m.group(1)


def fenced(block: str, lang: str = "") -> str:
    m = re.search(rf"```{lang}\n(.*?)```", block, re.S)
    assert m, f"no ```{lang} block"
    return m.group(1)


def test_pins_the_versions_that_run():
    pip = [line for line in fenced(setup_block()).splitlines() if line.startswith("pip install")]
    assert len(pip) == 1
    reqs = shlex.split(pip[0])[2:]
    # the set `vot test` and the baseline experiment were run with (0.9.0 does not start, and its
    # supervised experiment refuses single-object TraX trackers)
    assert set(reqs) == {"jaxstaple[trax]", "vot-toolkit==0.7.4", "attributee==0.1.9", "matplotlib<3.9"}


def test_trackers_ini_is_read_by_configparser_and_runs_our_script():
    ini = configparser.ConfigParser()                 # what vot-toolkit 0.7.4 reads trackers.ini with
    ini.read_string(fenced(setup_block(), "ini"))
    assert ini.sections() == ["jaxstaple"]
    entry = ini["jaxstaple"]
    assert entry["protocol"] == "trax" and entry["label"] == "jaxstaple"
    argv = shlex.split(entry["command"])
    # the console script pyproject.toml installs (read by pattern: tomllib is Python 3.11+)
    scripts = re.search(r"^\[project\.scripts\]\n(.*?)(?:^\[|\Z)", (ROOT / "pyproject.toml").read_text(), re.S | re.M)
    assert f'{argv[0]} = "jaxstaple.integrations.trax_server:main"' in scripts.group(1)

    from jaxstaple.integrations import trax_server
    # argparse accepts the arguments and the preset exists: the run then stops at the one bad override
    # (return 2), before any TraX session; an unknown argument would raise SystemExit instead
    assert trax_server.main(argv[1:] + ["--set", "no_such_field=1"]) == 2
    with pytest.raises(SystemExit):
        trax_server.main(argv[1:] + ["--no-such-flag"])
