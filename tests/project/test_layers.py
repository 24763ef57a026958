"""The layers of docs/design.md, enforced from the import graph (read with `ast`: nothing is imported).

Every `import` and `from ... import` counts, at module level or inside a function, and so does
`importlib.import_module("jaxstaple...")` with a literal name. Each module belongs to one layer
(`layer_of`); an edge is allowed only when `ALLOWED[layer]` lists the layer it points to. On top:
no cycles among modules, no import of a path that is not a module file, and the layers meant to run
without JAX (io, datasets, scoring, reference) reach no JAX, optax or chex through anything they import,
parent packages' `__init__` included.
The checker is run on the real package and on small fake packages built to break each rule, so a
rule that stopped seeing its violation fails here too.
"""
from __future__ import annotations

import ast
import pathlib
import textwrap

import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[2] / "jaxstaple"

# the layers, bottom up (docs/design.md has the picture)
ALLOWED = {
    "core": {"core"},                                   # pure JAX, one sequence
    "reference": {"reference", "core"},                 # the NumPy twins (core's JAX-free modules only: JAX_FREE)
    "io": {"io"},                                       # host I/O, errors
    "datasets": {"datasets", "io"},
    "scoring": {"scoring", "datasets", "io"},           # metrics, result files, reports: no JAX
    "batch.program": {"batch.program", "core"},         # the jitted B-lane program
    "batch": {"batch", "batch.program", "core", "io"},  # the host scheduler that feeds it
    "presets": {"core"},                                # jaxstaple.configs
    "api": {"api", "core", "io", "presets"},            # Tracker, track, CvTracker
    "run": {"run", "batch", "batch.program", "scoring", "datasets", "io", "core", "presets"},
    "integrations": {"integrations", "api", "presets", "core", "io"},
    "cli": {"cli", "package", "run", "integrations", "api", "batch", "batch.program", "scoring", "datasets",
            "io", "core", "presets"},
    "package": {"package"},                             # jaxstaple/__init__: public names imported lazily
}
JAX_FREE_LAYERS = ("io", "datasets", "scoring", "reference")
JAX_MODULES = ("jax", "jaxlib", "optax", "chex")


def layer_of(module: str) -> str:
    """The layer of a dotted module name inside the package (the package's own name first)."""
    parts = module.split(".")[1:]
    if not parts:
        return "package"
    head = parts[0]
    if head == "batch":
        return "batch.program" if parts[1:2] == ["program"] else "batch"
    return {"configs": "presets", "entry": "cli"}.get(head, head)      # jaxstaple.entry: the program of cli


def _modules(package_dir: pathlib.Path) -> dict[str, tuple[pathlib.Path, bool]]:
    """dotted name -> (file, is_package) of every module under package_dir."""
    name = package_dir.name
    found = {}
    for path in package_dir.rglob("*.py"):
        parts = [name, *path.relative_to(package_dir).with_suffix("").parts]
        is_package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def _imports(module: str, path: pathlib.Path, is_package: bool, package: str) -> list[tuple[str, int]]:
    """(imported dotted name, line) of every import in the file, relative ones resolved."""
    here = module.split(".") if is_package else module.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(here[:len(here) - node.level + 1] + ([node.module] if node.module else []))
            out += [(f"{base}.{alias.name}", node.lineno) for alias in node.names]   # `from pkg import submodule`
            out.append((base, -node.lineno))   # the base itself: an edge unless every name is a submodule
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            out.append((node.args[0].value, node.lineno))
    return out


def import_graph(package_dir: pathlib.Path) -> tuple[dict[str, set[str]], dict[str, set[str]], list[str]]:
    """(edges between the package's modules, third-party top-level names each module imports,
    problems: imports of package paths that are no module file)."""
    modules = _modules(package_dir)
    package = package_dir.name
    edges = {m: set() for m in modules}
    external = {m: set() for m in modules}
    problems = []
    for module, (path, is_package) in modules.items():
        found = _imports(module, path, is_package, package)
        submodules = {line for target, line in found if target in modules}
        for target, line in found:
            if line < 0:            # `from BASE import a, b`: BASE counts when some name is not a module
                names = [t for t, n in found if n == -line and t.startswith(target + ".")]
                if all(t in modules for t in names) and -line in submodules:
                    continue
                line = -line
            if target.split(".")[0] != package:
                external[module].add(target.split(".")[0])
                continue
            if target in modules:
                if target != module:
                    edges[module].add(target)
                continue
            parent = target.rsplit(".", 1)[0]
            if parent not in modules:   # neither a module nor a name in one (`from pkg.mod import name`)
                problems.append(f"{path.relative_to(package_dir.parent)}:{line} imports {target}, which is no module")
    return edges, external, problems


def _with_parents(module: str) -> list[str]:
    """The module and every package above it (importing a.b.c runs a/__init__ and a/b/__init__)."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def layer_violations(package_dir: pathlib.Path) -> list[str]:
    """Every broken rule of the module docstring, one line each (empty: the layers hold)."""
    edges, external, problems = import_graph(package_dir)
    out = list(problems)
    for module, targets in sorted(edges.items()):
        for target in sorted(targets):
            if layer_of(target) not in ALLOWED[layer_of(module)]:
                out.append(f"{module} ({layer_of(module)}) imports {target} ({layer_of(target)})")
    # JAX-free layers: nothing they reach (parents' __init__ included) imports JAX
    for module in sorted(edges):
        if layer_of(module) not in JAX_FREE_LAYERS:
            continue
        seen, todo = set(), [module]
        while todo:
            current = todo.pop()
            for m in _with_parents(current):
                if m in edges and m not in seen:
                    seen.add(m)
                    todo += edges[m]
        reached = sorted(m for m in seen if external[m] & set(JAX_MODULES))
        if reached:
            out.append(f"{module} ({layer_of(module)}) must run without JAX but reaches it through {', '.join(reached)}")
    # cycles (function-level imports included)
    state = {}
    def visit(m, stack):
        state[m] = "open"
        stack.append(m)
        for t in sorted(edges[m]):
            if state.get(t) == "open":
                out.append("import cycle: " + " -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack)
        stack.pop()
        state[m] = "done"
    for m in sorted(edges):
        if m not in state:
            visit(m, [])
    return out


# ----------------------------------------------------------------------------- the real package

def test_every_module_has_a_layer():
    unknown = sorted(m for m in _modules(PACKAGE_DIR) if layer_of(m) not in ALLOWED)
    assert not unknown, f"modules outside every layer (add them to ALLOWED and docs/design.md): {unknown}"


def test_the_layers_hold():
    assert layer_violations(PACKAGE_DIR) == []


def test_the_graph_is_read():
    """The checker sees the edges it must judge: a few known ones, function-level imports included."""
    edges, external, _ = import_graph(PACKAGE_DIR)
    assert "jaxstaple.core.dcf" in edges["jaxstaple.core.tracker"]
    assert "jaxstaple.batch.program" in edges["jaxstaple.batch.scheduler"]
    assert "jaxstaple.run.evaluation" in edges["jaxstaple.cli.commands"]  # imported inside cmd_eval
    assert "jax" in external["jaxstaple.core.tracker"] and "jax" not in external["jaxstaple.scoring.metrics"]
    assert sum(len(t) for t in edges.values()) > 150


# ----------------------------------------------------------------------------- fake packages that break a rule

def _fake_package(tmp_path, files: dict[str, str]) -> pathlib.Path:
    root = tmp_path / "jaxstaple"
    for rel in ["__init__.py", "core/__init__.py", "scoring/__init__.py", "run/__init__.py", "io/__init__.py",
                *files]:
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(files.get(rel, "")))
    return root


@pytest.mark.parametrize("files, expected", [
    ({"core/dcf.py": "from ..scoring import metrics\n", "scoring/metrics.py": ""},
     "jaxstaple.core.dcf (core) imports jaxstaple.scoring.metrics (scoring)"),
    ({"core/dcf.py": "def f():\n    from ..run.sweep import sweep\n", "run/sweep.py": "def sweep(): pass\n"},
     "jaxstaple.core.dcf (core) imports jaxstaple.run.sweep (run)"),
    ({"core/dcf.py": "import importlib\nimportlib.import_module('jaxstaple.cli')\n", "cli/__init__.py": ""},
     "jaxstaple.core.dcf (core) imports jaxstaple.cli (cli)"),
    ({"scoring/metrics.py": "from ..io import frames\n", "io/frames.py": "def f():\n    import jax\n"},
     "jaxstaple.scoring.metrics (scoring) must run without JAX but reaches it through jaxstaple.io.frames"),
    ({"scoring/metrics.py": "", "scoring/__init__.py": "import optax\n"},
     "jaxstaple.scoring.metrics (scoring) must run without JAX but reaches it through jaxstaple.scoring"),
    ({"run/a.py": "from . import b\n", "run/b.py": "def f():\n    from .a import x\n"},
     "import cycle: jaxstaple.run.a -> jaxstaple.run.b -> jaxstaple.run.a"),
    ({"run/a.py": "from ..eval.runner import evaluate\n"},
     "jaxstaple/run/a.py:1 imports jaxstaple.eval.runner, which is no module"),
])
def test_each_rule_reports_its_violation(tmp_path, files, expected):
    assert expected in layer_violations(_fake_package(tmp_path, files))


def test_a_fake_package_that_keeps_the_rules_is_clean(tmp_path):
    root = _fake_package(tmp_path, {"core/dcf.py": "import jax\n", "scoring/metrics.py": "import numpy\n",
                                    "run/a.py": "from ..core import dcf\nfrom ..scoring import metrics\n"})
    assert layer_violations(root) == []


# ----------------------------------------------------------------------------- no old paths

@pytest.mark.parametrize("old", ["jaxstaple.eval.metrics", "jaxstaple.tracker", "jaxstaple.report"])
def test_the_flat_layouts_paths_are_gone(old):
    """The layers are the only paths (CHANGELOG lists where each old module went)."""
    import importlib
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(old)


def test_every_public_name_of_the_package_resolves_to_its_layer():
    import jaxstaple as js
    from jaxstaple.run import evaluation, sweep
    for name in js.__all__:
        assert getattr(js, name) is not None, name
    assert js.evaluate is evaluation.evaluate and js.sweep is sweep.sweep
    assert js.StapleConfig.__module__ == "jaxstaple.core.config" and js.TrackerState.__module__ == "jaxstaple.core.tracker"
