"""Shared fixtures: the optional real-data tier and common helpers, and the session's persistent
compilation cache.

The cache: JAX's persistent compilation cache in a fresh temporary folder, for this process and (through
the environment) for every process the tests start (workers, CLI runs, `python -c` snippets): a program
compiled once in the session is read back instead of compiled again, wherever the same program is built
again. The folder is new each session and removed at its end, so nothing carries over between runs, and
a cache hit still emits jax's backend-compile event (the compile counts of tests/batch/test_scheduler.py are unchanged).
"""
import logging
import os
import pathlib
import re
import shutil
import tempfile

import pytest

_REPO = pathlib.Path(__file__).resolve().parents[1]

_CACHE = {}          # the session's cache folder ("folder") and whether it outlives the session ("keep")
_ENV_BEFORE = {}     # each environment variable this conftest set, with its value before (None: unset)


def _set_env(key: str, value: str) -> None:
    """os.environ[key] = value for the session (and the processes it starts); pytest_unconfigure puts back
    what was there first."""
    _ENV_BEFORE.setdefault(key, os.environ.get(key))
    os.environ[key] = value


def _reports_without_plots() -> None:
    """Reports draw their plots with OpenCV (JAXSTAPLE_PLOTS=opencv, inherited by the processes the tests
    start): matplotlib's PNG + PDF + SVG, PDF fonts above all, was most of every report test's time (a
    10-sequence report: 19.5 s with matplotlib, 2.6 s with OpenCV, 2.2 s with none). Every report still writes
    its plots; the tests of matplotlib's plots carry `@pytest.mark.plots` (the fixture below gives them
    'auto', matplotlib when installed) or set JAXSTAPLE_PLOTS themselves."""
    _set_env("JAXSTAPLE_PLOTS", "opencv")


@pytest.fixture(autouse=True)
def _plots_when_marked(request, monkeypatch):
    if request.node.get_closest_marker("plots") is not None:
        monkeypatch.setenv("JAXSTAPLE_PLOTS", "auto")


# XLA:CPU options of the tests' programs (this process and, through XLA_FLAGS, every process the tests start):
# the older loop emitters and LLVM at -O1 compile a tracker step in about 0.6x the time of the defaults (fusion
# emitters, -O2; docs/results.md "Test suite") and give the same boxes. The flags touch code generation only, not
# what the program computes: the lowered StableHLO is the same, and tests/project/test_test_flags.py runs tracking
# with the defaults in a fresh process and compares its boxes byte for byte. -O0 is not used: it changes boxes
# (a last-bit difference in one synthetic sequence's 40 frames). JAXSTAPLE_TEST_FAST_COMPILE=0 compiles as users do.
# JAXSTAPLE_TEST_XLA_FLAGS names the flags added (for that test; a conftest module is not importable by name).
TEST_XLA_FLAGS = ("--xla_cpu_use_fusion_emitters=false", "--xla_backend_optimization_level=1")


def _fast_compile() -> None:
    if os.environ.get("JAXSTAPLE_TEST_FAST_COMPILE", "1") == "0":
        return
    present = os.environ.get("XLA_FLAGS", "").split()
    missing = [f for f in TEST_XLA_FLAGS if f not in present]
    if missing:
        _set_env("XLA_FLAGS", " ".join(present + missing))
    _set_env("JAXSTAPLE_TEST_XLA_FLAGS", " ".join(TEST_XLA_FLAGS))


def pytest_configure(config):
    """Before any test module imports jax (the cache is fixed at a process's first compile).
    JAXSTAPLE_TEST_JAX_CACHE=0 leaves it off (to measure what it saves); JAXSTAPLE_TEST_JAX_CACHE=FOLDER
    uses (and keeps) that folder, so later sessions read what earlier ones compiled."""
    _reports_without_plots()
    _fast_compile()
    choice = os.environ.get("JAXSTAPLE_TEST_JAX_CACHE", "1")
    if choice == "0":
        return
    shared = os.environ.get("JAXSTAPLE_TEST_JAX_CACHE_SHARED")
    if os.environ.get("PYTEST_XDIST_WORKER") and shared:
        # a pytest-xdist worker: the controller's folder (inherited through the environment), so a program one
        # worker compiled is read back by the other; the controller removes it at the end
        folder, keep = shared, True
    elif choice == "1":
        folder, keep = tempfile.mkdtemp(prefix="jaxstaple-test-jax-cache-"), False
    else:
        folder, keep = os.path.abspath(choice), True
        os.makedirs(folder, exist_ok=True)
    _CACHE.update(folder=folder, keep=keep)
    for key, value in dict(JAXSTAPLE_TEST_JAX_CACHE_SHARED=folder, JAX_COMPILATION_CACHE_DIR=folder,
                           JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0",
                           JAXSTAPLE_CACHE_DIR=folder).items():
        _set_env(key, value)
    import jax
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def pytest_xdist_auto_num_workers(config):
    """`-n auto` (pyproject's addopts): one worker per usable core, at most 8: each worker holds its own JAX
    runtime and compiles what the shared cache does not have yet, so more than 8 buys little and costs memory.
    PYTEST_XDIST_AUTO_NUM_WORKERS overrides it (pytest-xdist reads it first)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, 8))


def pytest_unconfigure(config):
    for key, value in _ENV_BEFORE.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
    _ENV_BEFORE.clear()
    if _CACHE and not _CACHE["keep"]:
        shutil.rmtree(_CACHE["folder"], ignore_errors=True)
    _CACHE.clear()


def _data_root() -> pathlib.Path:
    return pathlib.Path(os.environ.get("JAXSTAPLE_DATA", _REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def data_root() -> pathlib.Path:
    """Root of the real data (sequences/, color_names/); skips the test with the reason when absent."""
    root = _data_root()
    if not (root / "sequences").is_dir():
        pytest.skip(f"real-data tier: {root / 'sequences'} not found (set JAXSTAPLE_DATA to the data folder)")
    return root


# ----------------------------------------------------------------------------- where the compile time goes
# JAXSTAPLE_TEST_COMPILE_LOG=FOLDER: one JSON line per test (per process: FOLDER/<worker>.jsonl) with the seconds
# the test spent tracing, lowering and compiling, its backend compiles and persistent-cache hits, so the cost of
# a test's distinct programs can be told from the rest of its time (used to pick which tests share a geometry),
# and "programs": [name, seconds, key] of each backend compile (the jitted function's name and its argument
# shapes, from jax's "Compiling ..." debug line; the end of its persistent-cache key from the cache-miss line,
# None for a hit), so a program two tests compile can be told from two distinct ones.
_COMPILE = {"test": None, "rows": {}, "lowered": None, "key": None}


class _CompiledNames(logging.Handler):
    """Keeps the name and argument shapes of the program jax lowers next (pxla's "Compiling %s with global
    shapes and types %s" line) and its cache key (the compiler's cache-miss line), for the backend-compile
    event that follows them."""

    def emit(self, record: logging.LogRecord) -> None:
        if record.msg.startswith("Compiling %s") and len(record.args) >= 2:
            shapes = re.sub(r"\s+", "", str(record.args[1]))
            _COMPILE["lowered"] = f"{record.args[0]} {shapes[:160]}"
        elif "COMPILATION CACHE MISS" in record.msg and len(record.args) >= 2:
            _COMPILE["key"] = str(record.args[1])[-16:]


def _compile_row(test: str) -> dict:
    return _COMPILE["rows"].setdefault(test, {"test": test, "trace_s": 0.0, "lower_s": 0.0, "compile_s": 0.0,
                                             "compiles": 0, "cache_hits": 0, "programs": []})


def _on_duration(event: str, duration: float, **_: object) -> None:
    key = {"/jax/core/compile/jaxpr_trace_duration": "trace_s",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
           "/jax/core/compile/backend_compile_duration": "compile_s"}.get(event)
    if key and _COMPILE["test"]:
        row = _compile_row(_COMPILE["test"])
        row[key] += duration
        if key == "compile_s":
            row["compiles"] += 1
            row["programs"].append([_COMPILE["lowered"] or "?", round(duration, 3), _COMPILE["key"]])
            _COMPILE["lowered"] = _COMPILE["key"] = None


def _on_event(event: str, **_: object) -> None:
    if event == "/jax/compilation_cache/cache_hits" and _COMPILE["test"]:
        _compile_row(_COMPILE["test"])["cache_hits"] += 1


def pytest_sessionstart(session):
    if os.environ.get("JAXSTAPLE_TEST_COMPILE_LOG"):
        import jax.monitoring
        jax.monitoring.register_event_duration_secs_listener(_on_duration)
        jax.monitoring.register_event_listener(_on_event)
        lowering = logging.getLogger("jax._src.interpreters.pxla")
        lowering.setLevel(logging.DEBUG)
        lowering.propagate = False          # its debug lines go to the handler only, not to pytest's captures
        lowering.addHandler(_CompiledNames(logging.DEBUG))
        compiler = logging.getLogger("jax._src.compiler")
        compiler.setLevel(logging.DEBUG)
        compiler.propagate = False
        compiler.addHandler(_CompiledNames(logging.DEBUG))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _COMPILE["test"] = item.nodeid
    yield
    _COMPILE["test"] = None


def pytest_sessionfinish(session, exitstatus):
    folder = os.environ.get("JAXSTAPLE_TEST_COMPILE_LOG")
    if folder and _COMPILE["rows"]:
        import json
        os.makedirs(folder, exist_ok=True)
        name = os.environ.get("PYTEST_XDIST_WORKER", "main")
        with open(os.path.join(folder, f"{name}.jsonl"), "w") as f:
            for row in _COMPILE["rows"].values():
                f.write(json.dumps(row) + "\n")
