"""The layout of tests/ mirrors the package: a folder per layer, one fixtures module.

Every test module lives in a folder named for a layer of jaxstaple (a subpackage, or a top-level module
such as api.py) or in one of the folders of the cross-cutting checks (PROJECT_FOLDERS); basenames are
unique (pytest's default import mode imports each test module by its basename, from its folder); and no
module under tests/ imports a test module: what more than one module uses lives in tests/_fixtures.py
(tests/hostile/_hostile.py for the hostile tables, tests/run/_faults.py for injected faults).
When a rule fails, the message also lists the package modules that have no test module of their name
in their layer's folder (docs/conventions.md asks for one per module with behaviour).
"""
from __future__ import annotations

import ast
import pathlib

TESTS = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = TESTS.parent / "jaxstaple"
PROJECT_FOLDERS = ("project", "hostile")      # lint, layers, docs, experiments | hostile inputs, fuzz


def layer_folders(package: pathlib.Path = PACKAGE) -> set[str]:
    """The folder names a test module may live in: the package's subpackages and top-level modules."""
    subpackages = {p.parent.name for p in package.glob("*/__init__.py")}
    modules = {p.stem for p in package.glob("*.py") if not p.stem.startswith("__")}
    return subpackages | modules


def find_test_modules(tests: pathlib.Path = TESTS) -> list[pathlib.Path]:
    return sorted(tests.rglob("test_*.py"))


def misplaced(tests: pathlib.Path = TESTS, package: pathlib.Path = PACKAGE) -> list[str]:
    """Test modules outside tests/<layer>/ and tests/<project folder>/ (one level, no deeper)."""
    allowed = layer_folders(package) | set(PROJECT_FOLDERS)
    out = []
    for path in find_test_modules(tests):
        parts = path.relative_to(tests).parts
        if len(parts) != 2 or parts[0] not in allowed:
            out.append(str(path.relative_to(tests)))
    return out


def duplicate_basenames(tests: pathlib.Path = TESTS) -> list[str]:
    seen: dict[str, list[str]] = {}
    for path in find_test_modules(tests):
        seen.setdefault(path.stem, []).append(str(path.relative_to(tests)))
    return [" and ".join(paths) for paths in seen.values() if len(paths) > 1]


def imports_of_test_modules(tests: pathlib.Path = TESTS) -> list[str]:
    """'file:line imports test_x' for every import of a test module by any module under tests/."""
    names = {p.stem for p in find_test_modules(tests)}
    out = []
    for path in sorted(tests.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                imported = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                imported = [node.module or ""]
            else:
                continue
            for name in imported:
                if name.split(".")[0] in names:
                    out.append(f"{path.relative_to(tests)}:{node.lineno} imports {name}")
    return out


def untested_modules(tests: pathlib.Path = TESTS, package: pathlib.Path = PACKAGE) -> list[str]:
    """Package modules (layer/module) with no tests/<layer>/test_<module>.py."""
    out = []
    for path in sorted(package.rglob("*.py")):
        if path.stem.startswith("__"):
            continue
        relative = path.relative_to(package)
        layer = relative.parts[0] if len(relative.parts) > 1 else path.stem
        if not (tests / layer / f"test_{path.stem.lstrip('_')}.py").is_file():
            out.append(str(relative.with_suffix("")))
    return out


def _failure(rule: str, problems: list[str]) -> str:
    untested = untested_modules()
    return (f"{rule}: {'; '.join(problems)}\n(package modules without a test module of their name, "
            f"{len(untested)}: {', '.join(untested)})")


def test_every_test_module_lives_in_a_layer_folder() -> None:
    wrong = misplaced()
    assert not wrong, _failure(f"test modules outside tests/<layer>/ or tests/{{{','.join(PROJECT_FOLDERS)}}}/", wrong)
    twice = duplicate_basenames()
    assert not twice, _failure("test modules of the same name (pytest imports them by basename)", twice)


def test_no_test_module_imports_another() -> None:
    found = imports_of_test_modules()
    assert not found, _failure("imports of test modules (shared pieces go to tests/_fixtures.py)", found)


def test_the_rules_see_their_violations(tmp_path: pathlib.Path) -> None:
    """On a fake package and tests tree built to break each rule, each check finds its violation."""
    package = tmp_path / "pkg"
    (package / "core").mkdir(parents=True)
    (package / "core" / "__init__.py").write_text("")
    (package / "core" / "dcf.py").write_text("")
    (package / "core" / "scale.py").write_text("")
    (package / "api.py").write_text("")
    tests = tmp_path / "tests"
    for folder in ("core", "api", "project", "misc", "core/deeper"):
        (tests / folder).mkdir(parents=True)
    (tests / "core" / "test_dcf.py").write_text("from test_scale_of_api import x\n")
    (tests / "api" / "test_scale_of_api.py").write_text("x = 1\n")
    (tests / "project" / "test_dcf.py").write_text("")
    (tests / "misc" / "test_misc.py").write_text("")
    (tests / "core" / "deeper" / "test_deep.py").write_text("")
    (tests / "test_top.py").write_text("import test_misc\n")
    (tests / "_fixtures.py").write_text("")
    assert layer_folders(package) == {"core", "api"}
    assert misplaced(tests, package) == ["core/deeper/test_deep.py", "misc/test_misc.py", "test_top.py"]
    assert duplicate_basenames(tests) == ["core/test_dcf.py and project/test_dcf.py"]
    assert imports_of_test_modules(tests) == ["core/test_dcf.py:1 imports test_scale_of_api", "test_top.py:1 imports test_misc"]
    assert untested_modules(tests, package) == ["api", "core/scale"]
