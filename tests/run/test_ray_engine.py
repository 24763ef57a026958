"""`jaxstaple eval --engine ray` (jaxstaple.run.ray_engine) on a local Ray cluster started here (2 CPUs):
the result files equal a local run's (and a `sweep` on Ray writes a local sweep's), a worker killed
mid-sequence has its sequence redone, a driver killed with SIGKILL takes its actors with it and a
rerun resumes, Ctrl-C kills the actors and keeps what was finished, and unusable engine arguments
are one line. The two stopped drivers are
`jaxstaple eval ... --engine ray --address ADDR` in a subprocess, joining this file's cluster.

One compiled program serves every run (geometry "fixed", 16x16 cells, B = 2, one canvas), loaded
from a persistent compilation cache in a temporary folder after the first compile (the driver hands
its cache settings to the actors, as the CLI's are). Box files are compared byte for byte: each
sequence runs in a lane of the same program in either engine (the times files hold wall times and
differ; their shape is checked)."""
from __future__ import annotations

import contextlib
import io
import logging
import os
import pathlib
import signal
import subprocess
import sys
import textwrap

import pytest
from _faults import ExitOnce, by_value
from _fixtures import GOOD, KILL, make_tree, session_cache_folder, wait_until
from _fixtures import SMALL_64_FIXED as SMALL  # one small program for every run of this file

import jaxstaple
from jaxstaple.datasets import load_dataset
from jaxstaple.io.errors import UserError
from jaxstaple.run import evaluation as runner
from jaxstaple.run import ray_engine
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results

try:
    import ray
except ImportError:        # the optional extra: the argument tests below still run
    ray = None

needs_ray = pytest.mark.skipif(ray is None, reason="ray is not installed (the optional extra: "
                                                   "pip install 'jaxstaple[ray]')")
B = 2
GOOD_NAMES = sorted(s[0] for s in GOOD + KILL)


@pytest.fixture(scope="module")
def cluster():
    if ray is None:
        pytest.skip("ray is not installed (the optional extra: pip install 'jaxstaple[ray]')")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def jax_cache(tmp_path_factory):
    import jax
    folder = session_cache_folder(tmp_path_factory)
    before = (jax.config.jax_compilation_cache_dir, jax.config.jax_persistent_cache_min_compile_time_secs)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    try:
        yield folder
    finally:
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", before[1])


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return make_tree(tmp_path_factory.mktemp("data"), GOOD + KILL, bad=True)


def evaluate(root, out, **kwargs):
    options = RunOptions(**{"batch_size": B, "config_overrides": SMALL, "progress": False, "report": False,
                            **kwargs})
    return runner.evaluate(root, ("staple",), out, options)


@pytest.fixture(scope="module")
def local(tree, tmp_path_factory, jax_cache):
    """The reference: engine 'local', in this process (it also fills the compilation cache)."""
    out = tmp_path_factory.mktemp("local")
    summary = evaluate(tree, out, engine="local")
    assert sorted(summary.trackers["staple"].done) == GOOD_NAMES
    return out


def good_seqs(tree):
    """The Sequences every run tracks (GOOD + KILL), in name order."""
    seqs, _ = load_dataset(tree, names=GOOD_NAMES)
    return seqs


def box_bytes(out, names=GOOD_NAMES):
    return {n: results.result_path(out, "staple", n).read_bytes() for n in names}


def assert_same_as_local(out, local_out, tree):
    assert box_bytes(out) == box_bytes(local_out)
    for seq in good_seqs(tree):
        times = results.read_times(out, "staple", seq)
        assert times is not None and times.shape == (seq.num_frames,) and (times > 0).all()


def free_cpus():
    return ray.available_resources().get("CPU", 0.0)


def wait_for_free_cpus(n=2.0, timeout=60.0):
    """Until the cluster has n CPUs free again (every actor of the runs so far is gone)."""
    return bool(wait_until(lambda: free_cpus() >= n, timeout, 0.1))


def wait_for_result(folder: pathlib.Path, timeout: float = 240.0):
    """The result files in `folder`, as soon as there is one ([] after `timeout`)."""
    return wait_until(lambda: sorted(folder.glob("[!.]*.txt")) if folder.is_dir() else [], timeout, 0.005) or []


def after_the_stop(out, tree):
    """(every tracked Sequence, the finished ones, the ones with a result file) of a stopped run."""
    seqs = good_seqs(tree)
    finished = [s for s in seqs if results.is_done(out, "staple", s)]
    written = [s for s in seqs if results.result_path(out, "staple", s.name).exists()]
    return seqs, finished, written


# ----------------------------------------------------------------------------- the same files

@pytest.mark.e2e
@needs_ray
def test_ray_writes_what_local_writes(cluster, tree, local, tmp_path):
    out = tmp_path / "ray"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        summary = evaluate(tree, out, engine="ray", address=cluster, progress=True)
    staple = summary.trackers["staple"]
    assert sorted(staple.done) == GOOD_NAMES
    assert set(staple.failed) == {"corrupt"} and "0004.jpg" in staple.failed["corrupt"]
    assert {f.name for f in summary.load_failures} == {"nogt", "short"}
    stats = staple.stats
    assert stats.engine == "ray" and stats.procs == 2 and stats.lost == 0 and stats.nodes == 1
    assert stats.lanes.lane_frames == sum(s[1] for s in GOOD + KILL) + 3      # + corrupt's 3 good frames
    assert staple.compile_s == stats.warm_up_s > 0
    assert_same_as_local(out, local, tree)
    text = err.getvalue()
    assert "2 Ray workers on 1 node(s)" in text and "error: staple/corrupt" in text, text
    assert wait_for_free_cpus(), "the run's actors were left running"


@pytest.mark.e2e
@needs_ray
def test_a_sweep_on_ray_writes_what_a_local_sweep_writes(cluster, tree, jax_cache, tmp_path):
    from jaxstaple.run import sweep as sw
    settings, names = {"learning_rate_cf": [0.01, 0.05]}, sorted(s[0] for s in GOOD)

    def run(engine, **kwargs):
        out = tmp_path / engine
        summary = sw.sweep(tree, "staple", settings, out,
                           RunOptions(sequences=names, batch_size=B, config_overrides=SMALL, progress=False,
                                      report=False, engine=engine, **kwargs))
        assert not summary.failed, summary.failed
        assert [sorted(s.done) for s in summary.sweep.settings] == [names, names]
        folders = [s.name for s in summary.sweep.settings]
        return out, summary, {(f, n): results.result_path(out, f, n).read_bytes() for f in folders for n in names}

    _, local_summary, local_boxes = run("local")
    assert wait_for_free_cpus()
    out, summary, boxes = run("ray", address=cluster)
    assert boxes == local_boxes and len(boxes) == 2 * len(names)
    grid = summary.sweep
    stats = grid.stats
    assert stats.engine == "ray" and stats.procs == 2 and stats.lost == 0
    assert stats.lanes.lane_frames == 2 * sum(s[1] for s in GOOD)
    assert grid.programs == 1 and grid.traces == 1     # one program for both settings
    assert grid.compile_s == stats.warm_up_s > 0 and grid.decoders == 2 * len(names)
    assert local_summary.sweep.stats.engine is None
    assert wait_for_free_cpus(), "the sweep's actors were left running"


# ----------------------------------------------------------------------------- a lost worker

@pytest.mark.e2e
@needs_ray
def test_a_killed_workers_sequence_is_redone(cluster, tree, local, tmp_path):
    import concurrent.futures
    import dataclasses

    from jaxstaple import configs
    from jaxstaple.io.frames import canvas_for, first_frame_sizes
    from jaxstaple.io.progress import SequenceProgress
    from jaxstaple.run.tasks import Jobs, RunJob

    marker = tmp_path / "k3-killed"
    by_value()                                    # the actors cannot import tests/run/_faults.py
    engine = ray_engine.RayEngine(hook=ExitOnce("k3", marker))     # os._exit on k3's 3rd frame, once
    seqs = good_seqs(tree)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        sizes, errors = first_frame_sizes(pool, seqs)
    assert not errors
    config = dataclasses.replace(configs.by_name("staple"), **SMALL)
    out = tmp_path / "ray"
    jobs = Jobs("staple", config, tuple(RunJob(s, "staple") for s in seqs), sizes, canvas_for(sizes), str(out))
    calls = []

    def on_end(job, error, damaged):
        calls.append((job.seq.name, error, damaged))
    err = io.StringIO()
    # whole frames: an actor then holds at most B sequences at a time, so the bound on `retried` below holds
    # (with the default crops, the lost actor's scheduler also held a job waiting beside its B = 2 lanes:
    # three were handed out again, each once)
    stats = engine.run(jobs, RunOptions(batch_size=B, crop="full"), on_end,
                       SequenceProgress("staple", len(seqs), stream=err))
    assert marker.exists(), "the hook did not fire"
    # the lost actor's lanes (k3 and whatever ran beside it) were handed out again, once each
    assert stats.lost == 1 and stats.restarts == 1, stats
    assert "k3" in stats.retried and len(stats.retried) <= B and set(stats.retried.values()) == {1}
    assert sorted(c[0] for c in calls) == GOOD_NAMES                    # every sequence once
    assert all(c[1:] == (None, 0) for c in calls)                       # the driver wrote them
    assert "was lost while tracking" in err.getvalue() and "handed out again" in err.getvalue()
    assert_same_as_local(out, local, tree)
    assert wait_for_free_cpus(), "the run's actors were left running"


# ----------------------------------------------------------------------------- the driver stopped

DRIVER_SCRIPT = textwrap.dedent("""
    import dataclasses, functools, signal, sys
    sys.path[:0] = [{repo!r}, {tests!r}]      # this checkout's jaxstaple, and tests/run/_faults.py
    import _faults
    from jaxstaple import cli
    from jaxstaple.run import evaluation as runner, ray_engine
    if __name__ == "__main__":
        signal.signal(signal.SIGINT, signal.default_int_handler)     # as on a terminal
        orig = runner.evaluate
        runner.evaluate = lambda root, trackers, out, options: orig(
            root, trackers, out, dataclasses.replace(options, config_overrides={small!r}))
        _faults.by_value()
        # slow frames on the actors: the stop lands mid-run
        ray_engine.RayEngine = functools.partial(ray_engine.RayEngine, hook=_faults.SlowFrames({delay!r}))
        sys.exit(cli.eval_main([{root!r}, "--out", {out!r}, "--batch-size", "{b}", "--no-progress",
                                   "--engine", "ray", "--address", {address!r}]))
""")


def start_driver(tmp_path, cache, address, root, out, delay):
    script = DRIVER_SCRIPT.format(cache=str(cache), address=address, root=str(root), out=str(out), b=B,
                                  small=SMALL, tests=str(pathlib.Path(__file__).parent), delay=float(delay),
                                  repo=str(pathlib.Path(jaxstaple.__file__).parents[1]))
    (tmp_path / "driver.py").write_text(script)
    env = dict(os.environ, JAXSTAPLE_CACHE_DIR=str(cache))       # the CLI's compilation cache: this file's
    return subprocess.Popen([sys.executable, str(tmp_path / "driver.py")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)


def stop_driver(proc, sig, out):
    try:
        assert wait_for_result(out / "staple"), "no result file appeared: " + (
            proc.stderr.read()[-2000:] if proc.poll() is not None else "")
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return stderr


@pytest.mark.e2e
@needs_ray
def test_resume_after_the_driver_is_killed(cluster, tree, local, jax_cache, tmp_path):
    assert wait_for_free_cpus()
    out = tmp_path / "ray"
    proc = start_driver(tmp_path, jax_cache, cluster, tree, out, delay=0.05)
    stderr = stop_driver(proc, signal.SIGKILL, out)
    assert proc.returncode == -signal.SIGKILL, (proc.returncode, stderr[-2000:])
    assert wait_for_free_cpus(), "the killed driver's actors were left running"
    seqs, done, written = after_the_stop(out, tree)
    finished = [s.name for s in done]
    assert 1 <= len(finished) < len(seqs)
    assert all(results.is_done(out, "staple", s) for s in written)      # atomic writes
    stamps = {n: results.result_path(out, "staple", n).stat().st_mtime_ns for n in finished}

    summary = evaluate(tree, out, engine="ray", address=cluster)
    staple = summary.trackers["staple"]
    assert sorted(staple.skipped) == sorted(finished)
    assert sorted(staple.done) == sorted(set(GOOD_NAMES) - set(finished))
    assert all(results.result_path(out, "staple", n).stat().st_mtime_ns == t for n, t in stamps.items())
    assert_same_as_local(out, local, tree)


@pytest.mark.e2e
@needs_ray
def test_ctrl_c_kills_the_actors_and_keeps_what_was_finished(cluster, tree, local, jax_cache, tmp_path):
    assert wait_for_free_cpus()
    out = tmp_path / "ray"
    proc = start_driver(tmp_path, jax_cache, cluster, tree, out, delay=0.05)
    stderr = stop_driver(proc, signal.SIGINT, out)
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert stderr.strip().splitlines()[-1].startswith("jaxstaple eval: interrupted; finished sequences are kept")
    assert wait_for_free_cpus(timeout=10), "Ctrl-C left actors running"
    seqs, finished, written = after_the_stop(out, tree)
    assert 1 <= len(finished) < len(seqs)
    assert all(results.is_done(out, "staple", s) for s in written)
    assert box_bytes(out, [s.name for s in finished]) == box_bytes(local, [s.name for s in finished])


# ----------------------------------------------------------------------------- arguments

def test_unusable_engine_arguments_are_one_line(tree, tmp_path, monkeypatch):
    with pytest.raises(UserError, match="engine must be 'local' or 'ray', got 'spark'"):
        evaluate(tree, tmp_path / "o", engine="spark")
    with pytest.raises(UserError, match="needs engine 'ray'"):
        evaluate(tree, tmp_path / "o", address="head:6379")
    monkeypatch.setattr(ray_engine, "ray_available", lambda: False)
    with pytest.raises(UserError) as info:
        evaluate(tree, tmp_path / "o", engine="ray")
    assert str(info.value) == "engine 'ray' needs the ray extra: pip install 'jaxstaple[ray]'"
    assert not (tmp_path / "o").exists()                     # refused before any work


def test_ray_available_says_whether_ray_imports(monkeypatch):
    assert ray_engine.ray_available() is (ray is not None)
    monkeypatch.setitem(sys.modules, "ray", None)            # `import ray` then raises ImportError
    assert ray_engine.ray_available() is False
