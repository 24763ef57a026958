"""The linter is part of the test command: `ruff check` over the repository must pass (rules in
pyproject.toml, [tool.ruff]). ruff is in the `test` extra; without it this test skips with the reason."""
import pathlib
import shutil
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_ruff_is_clean():
    try:
        import ruff  # noqa: F401
        command = [sys.executable, "-m", "ruff"]
    except ImportError:
        if shutil.which("ruff") is None:
            pytest.skip("ruff is not installed (pip install -e '.[test]' installs it)")
        command = ["ruff"]
    done = subprocess.run([*command, "check", "--output-format", "concise", "jaxstaple", "tests", "experiments"],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
