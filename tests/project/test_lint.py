"""The linter and the type checker are part of the test command: `ruff check` over the repository and `mypy`
over the package must pass (rules in pyproject.toml, [tool.ruff] and [tool.mypy]). Both are in the `test`
extra; without one, its test skips with the reason, except under CI (CI=true), where a missing tool fails."""
import importlib.util
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def _tool_command(module: str) -> list[str]:
    """How to run `module`: through this interpreter when it is importable here, else its script on PATH."""
    if importlib.util.find_spec(module) is not None:
        return [sys.executable, "-m", module]
    if shutil.which(module) is not None:
        return [module]
    reason = f"{module} is not installed (pip install -e '.[test]' installs it)"
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"{reason}; CI installs the test extra, so the check must run there")
    pytest.skip(reason)


def test_ruff_is_clean():
    command = _tool_command("ruff")
    done = subprocess.run([*command, "check", "--output-format", "concise", "jaxstaple", "tests", "experiments"],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


def test_mypy_is_clean():
    # the files to check and the settings come from pyproject.toml; the cache keeps reruns to a few seconds
    command = _tool_command("mypy")
    done = subprocess.run(command,
                          cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-6000:] + done.stderr[-2000:]
