"""`jaxstaple eval --procs N` (jaxstaple.run.procs): worker processes pinned to their own cores give
the same result files as one process, resume and isolate bad sequences the same way, and a killed
worker, a failing worker or Ctrl-C stops every worker with one line, keeping what was finished.

Worker processes compile the program themselves; the session's persistent compilation cache (tests/conftest.py,
handed to the workers as the CLI hands its own) makes every run after the first load it, and lets the workers
read what the session's other tests compiled."""
from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import pathlib
import pickle
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
import types

import numpy as np
import pytest
from _fixtures import EVAL_BATCH_SIZE as B
from _fixtures import GOOD, KILL, make_tree, run_eval_main, session_cache_folder
from _fixtures import SMALL_64 as SMALL

from jaxstaple.batch.stats import LaneStats
from jaxstaple.datasets import load_dataset
from jaxstaple.io.errors import UserError, WorkerError, one_line
from jaxstaple.run import evaluation as runner
from jaxstaple.run import tasks
from jaxstaple.run.options import RunOptions
from jaxstaple.scoring import results

# Each sequence runs alone in a lane of the same compiled program (same config, geometry, canvas and
# B) in either mode, so the boxes are expected to be bit-identical (they are, here and on the dev
# data). A process pinned to one core runs XLA with fewer threads, which may split loops differently;
# should that ever reorder a float32 reduction, boxes move in their last bits (~1e-5 px): 1e-3 px
# (as tests/batch/test_scheduler.py) is far above that and far below any changed decision. Plus half a 1e-3
# step: files hold %.3f.
BOX_ATOL = 1e-3 + 5e-4
TWO_CORES = hasattr(os, "sched_setaffinity") and len(tasks.usable_cores()) >= 2
CACHE_SETTINGS = tasks.cache_settings        # the real one (the jax_cache fixture replaces it)


@pytest.fixture(scope="module")
def jax_cache(tmp_path_factory):
    folder = session_cache_folder(tmp_path_factory)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tasks, "cache_settings", lambda: (str(folder), 0.0))
        yield folder


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return make_tree(tmp_path_factory.mktemp("data"), GOOD, bad=True)


def evaluate(root, out, **kwargs):
    options = RunOptions(**{"batch_size": B, "config_overrides": SMALL, **kwargs})
    return runner.evaluate(root, ("staple",), out, options)


@pytest.fixture(scope="module")
def two_runs(tree, tmp_path_factory, jax_cache):
    base = tmp_path_factory.mktemp("out")
    # one process first: it compiles each geometry's programs once, into the cache the two workers then read
    # (run the other way round, both workers compile the same programs at once, each on its one core)
    summary1 = evaluate(tree, base / "procs1", procs=1, progress=False, report=False)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        summary2 = evaluate(tree, base / "procs2", procs=2)
    return base, summary1, summary2, err.getvalue()


def test_engine_stats_sum_the_workers_lanes_and_pickle():
    """A worker's stats cross a pipe (pickled); the engine's hold the workers' lanes summed."""
    workers = [tasks.WorkerStats(LaneStats(calls=2, lane_frames=3), 1, 3, end_s=1.5), None,
               tasks.WorkerStats(LaneStats(calls=1, lane_frames=4), 1, 3)]
    stats = tasks.EngineStats(tasks.summed_lanes(workers), 2.0, procs=3, workers=workers)
    assert stats.lanes == LaneStats(calls=3, lane_frames=7)
    assert pickle.loads(pickle.dumps(stats)) == stats


@pytest.mark.e2e
def test_two_processes_write_what_one_writes(tree, two_runs):
    base, summary1, summary2, _ = two_runs
    one, two = summary1.trackers["staple"], summary2.trackers["staple"]
    assert sorted(two.done) == sorted(one.done) == sorted(s[0] for s in GOOD)
    assert two.stats.procs == 2 and one.stats.procs == 1 and not one.stats.workers
    if TWO_CORES:
        a, b = (set(c) for c in two.stats.cores)
        assert a and b and not a & b                        # disjoint core groups
    assert two.stats.lanes.lane_frames == one.stats.lanes.lane_frames
    seqs, _ = load_dataset(tree, names=[s[0] for s in GOOD])
    for seq in seqs:
        assert results.is_done(base / "procs2", "staple", seq)
        np.testing.assert_allclose(results.read_boxes(base / "procs2", "staple", seq),
                                   results.read_boxes(base / "procs1", "staple", seq), rtol=0, atol=BOX_ATOL)
        times = results.read_times(base / "procs2", "staple", seq)
        assert times is not None and times.shape == (seq.num_frames,) and np.all(times > 0)


@pytest.mark.e2e
def test_bad_sequences_fail_alone_and_are_listed(tree, two_runs):
    _, _, summary, stderr = two_runs
    failed = summary.trackers["staple"].failed
    assert set(failed) == {"corrupt"} and str(tree / "corrupt" / "img" / "0004.jpg") in failed["corrupt"]
    assert {f.name for f in summary.load_failures} == {"nogt", "short"}
    assert len(summary.failed) == 3 and any("0004.jpg" in line for line in summary.failed)
    assert "error: staple/corrupt" in stderr and f"{len(GOOD) + 1}/{len(GOOD) + 1} sequences" in stderr
    assert "2 worker processes" in stderr
    assert summary.report.trackers["staple"].num_sequences == len(GOOD)


@pytest.mark.e2e
def test_resume_with_two_processes(tree, two_runs):
    base, _, _, _ = two_runs
    out = base / "procs2"
    redo = ["alpha", "beta"]
    kept = sorted(set(s[0] for s in GOOD) - set(redo))
    before = {n: results.result_path(out, "staple", n).read_bytes() for n in redo}
    for n in redo:
        results.result_path(out, "staple", n).unlink()
    stamps = {n: results.result_path(out, "staple", n).stat().st_mtime_ns for n in kept}
    summary = evaluate(tree, out, procs=2, progress=False, report=False)
    staple = summary.trackers["staple"]
    assert sorted(staple.done) == redo and sorted(staple.skipped) == kept
    assert list(staple.failed) == ["corrupt"]            # still bad, tried again
    assert staple.stats.procs == 2                     # 3 to run: on two workers
    for n in kept:
        assert results.result_path(out, "staple", n).stat().st_mtime_ns == stamps[n]
    seqs, _ = load_dataset(tree, names=redo)
    for seq in seqs:
        assert results.is_done(out, "staple", seq)
        again = results.read_boxes(out, "staple", seq)
        first = np.loadtxt(io.StringIO(before[seq.name].decode()), delimiter=",")
        np.testing.assert_allclose(again, first, rtol=0, atol=BOX_ATOL)


@pytest.mark.e2e
def test_a_hook_given_to_the_engine_fails_its_job_alone(tree, tmp_path, jax_cache):
    """Fault injection comes from the test: a frame hook handed to ProcsEngine runs in the worker
    processes (the library reads no environment variable for it)."""
    import concurrent.futures
    import dataclasses

    from _faults import FailOn

    from jaxstaple import configs
    from jaxstaple.io.frames import canvas_for, first_frame_sizes
    from jaxstaple.io.progress import SequenceProgress
    from jaxstaple.run.procs import ProcsEngine
    from jaxstaple.run.tasks import Jobs, RunJob

    seqs, _ = load_dataset(tree, names=[s[0] for s in GOOD])
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        sizes, errors = first_frame_sizes(pool, seqs)
    assert not errors
    config = dataclasses.replace(configs.by_name("staple"), **SMALL)
    out = tmp_path / "out"
    jobs = Jobs("staple", config, tuple(RunJob(s, "staple") for s in seqs), sizes, canvas_for(sizes), str(out))
    ended = {}
    stats = ProcsEngine(hook=FailOn("alpha", 2, "injected")).run(
        jobs, RunOptions(batch_size=B, procs=2), lambda job, error, damaged: ended.setdefault(job.seq.name, error),
        SequenceProgress("staple", len(seqs), enabled=False))
    assert stats.procs == 2 and sorted(ended) == sorted(s.name for s in seqs)
    assert ended.pop("alpha") == "injected" and set(ended.values()) == {None}
    assert not results.result_path(out, "staple", "alpha").exists()
    assert all(results.is_done(out, "staple", s) for s in seqs if s.name != "alpha")


# ----------------------------------------------------------------------------- stops

def _wait_for_file(folder: pathlib.Path, timeout: float = 240.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        done = sorted(folder.glob("[!.]*.txt")) if folder.is_dir() else []
        if done:
            return done
        time.sleep(0.005)
    return []


@pytest.mark.e2e
def test_killed_worker_stops_the_run_and_keeps_finished(tmp_path, jax_cache):
    root, out = make_tree(tmp_path / "data", KILL), tmp_path / "out"
    outcome = {}

    def run():
        try:
            outcome["summary"] = evaluate(root, out, procs=2, progress=False, report=False)
        except BaseException as exc:    # noqa: BLE001 (handed to the test thread)
            outcome["error"] = exc
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    first = _wait_for_file(out / "staple")
    victims = multiprocessing.active_children()
    assert first and victims, "no result file appeared"
    os.kill(victims[0].pid, signal.SIGKILL)
    thread.join(120)
    assert not thread.is_alive(), "the parent hung after a worker was killed"
    assert multiprocessing.active_children() == []          # the other worker was stopped too
    error = outcome.get("error")
    assert isinstance(error, WorkerError), outcome
    message = str(error)
    assert "\n" not in message and "died with exit code -9" in message and "rerun to resume" in message
    seqs, _ = load_dataset(root)
    finished = [s for s in seqs if results.is_done(out, "staple", s)]
    assert 1 <= len(finished) < len(seqs)
    assert all(results.is_done(out, "staple", s) for s in seqs
               if results.result_path(out, "staple", s.name).exists())     # atomic writes
    stamps = {s.name: results.result_path(out, "staple", s.name).stat().st_mtime_ns for s in finished}
    summary = evaluate(root, out, procs=1, progress=False, report=False)
    staple = summary.trackers["staple"]
    assert sorted(staple.skipped) == sorted(stamps) and not staple.failed
    assert all(results.is_done(out, "staple", s) for s in seqs)
    assert all(results.result_path(out, "staple", n).stat().st_mtime_ns == t for n, t in stamps.items())


@pytest.mark.e2e
def test_worker_failing_outside_a_sequence_stops_the_run(tree, tmp_path, jax_cache):
    out = tmp_path / "out"
    out.mkdir()
    (out / "staple").write_text("in the way")   # OUT/staple/ cannot be made
    # the user's error (exit 2), said before any worker starts (run.provenance: the folder's config record is
    # written first), not a dead worker; one process gives the same words
    with pytest.raises(UserError) as info:
        evaluate(tree, out, procs=2, progress=False, report=False)
    message = str(info.value)
    assert not isinstance(info.value, WorkerError)
    assert "\n" not in message and "staple is not a folder" in message
    with pytest.raises(UserError) as alone:
        evaluate(tree, tmp_path / "out", procs=1, progress=False, report=False)
    assert one_line(alone.value) == message
    # the workers' own write error (OUT/staple/times/ cannot be made): the user's too, the words of one process
    out2 = tmp_path / "out2"
    (out2 / "staple").mkdir(parents=True)
    (out2 / "staple" / "times").write_text("in the way")
    with pytest.raises(UserError) as info:
        evaluate(tree, out2, procs=2, progress=False, report=False)
    assert not isinstance(info.value, WorkerError) and "\n" not in str(info.value) and "times" in str(info.value)
    with pytest.raises(OSError) as alone:
        evaluate(tree, out2, procs=1, progress=False, report=False)
    # the same words; which sequence's file is named depends on which of the two workers failed first
    def any_sequence(text):
        return re.sub(r"staple/times/[^/:]+_time\.txt", "staple/times/SEQ_time.txt", text)
    assert any_sequence(one_line(alone.value)) == any_sequence(str(info.value))
    assert multiprocessing.active_children() == []


CTRL_C_SCRIPT = textwrap.dedent("""
    import dataclasses, signal, sys
    import jax
    from jaxstaple import cli
    from jaxstaple.run import evaluation as runner
    if __name__ == "__main__":
        # as on a terminal: a shell's background job (pytest ... &) starts with SIGINT ignored
        signal.signal(signal.SIGINT, signal.default_int_handler)
        jax.config.update("jax_compilation_cache_dir", {cache!r})
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        orig = runner.evaluate
        runner.evaluate = lambda root, trackers, out, options: orig(
            root, trackers, out, dataclasses.replace(options, config_overrides={small!r}))
        sys.exit(cli.eval_main([{root!r}, "--out", {out!r}, "--procs", "2", "--batch-size", "{b}",
                                   "--no-progress"]))
""")


def _session_members(sid: int) -> list[int]:
    pids = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(stat.parent.name))
    return pids


@pytest.mark.e2e
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process sessions read from /proc")
def test_ctrl_c_stops_every_worker(tmp_path, jax_cache):
    root, out = make_tree(tmp_path / "data", KILL), tmp_path / "out"
    script = CTRL_C_SCRIPT.format(cache=str(jax_cache), small=SMALL, root=str(root), out=str(out), b=B)
    (tmp_path / "run.py").write_text(script)
    proc = subprocess.Popen([sys.executable, str(tmp_path / "run.py")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert _wait_for_file(out / "staple"), "no result file appeared"
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert stderr.strip().splitlines()[-1].startswith("jaxstaple eval: interrupted; finished sequences are kept")
    deadline = time.monotonic() + 10
    while _session_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _session_members(proc.pid) == []                  # no worker left behind
    seqs, _ = load_dataset(root)
    assert all(results.is_done(out, "staple", s) for s in seqs
               if results.result_path(out, "staple", s.name).exists())


# ----------------------------------------------------------------------------- arguments

@pytest.mark.parametrize("value, words", [("0", "--procs: must be a positive integer"),
                                          ("-2", "--procs: must be a positive integer"),
                                          ("two", "positive integer or 'auto'"),
                                          ("1.5", "positive integer or 'auto'")])
def test_bad_procs_exit_2_with_one_line(tree, tmp_path, value, words):
    code, _, err = run_eval_main([str(tree), "--out", str(tmp_path / "o"), "--procs", value])
    assert code == 2 and err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "o").exists()                     # nothing was run


def test_parse_procs():
    assert runner.parse_procs(1) == 1 and runner.parse_procs("3") == 3
    assert runner.parse_procs("auto") == runner.parse_procs(" AUTO ") == len(tasks.usable_cores()) >= 1
    for bad in (0, True, 2.0, None, "", "auto2"):
        with pytest.raises(UserError):
            runner.parse_procs(bad)


def test_core_groups(monkeypatch):
    if not hasattr(os, "sched_setaffinity"):
        assert tasks.core_groups(2) == [None, None]
        return
    assert tasks.core_groups(2, [1, 0]) == [{0}, {1}]
    assert tasks.core_groups(2, range(4)) == [{0, 1}, {2, 3}]
    assert tasks.core_groups(3, range(4)) == [{0, 1}, {2}, {3}]
    assert tasks.core_groups(3, [0, 1]) == [{0}, {1}, {0}]   # more workers than cores: shared, round-robin
    assert tasks.core_groups(1, [0, 1]) == [{0, 1}]
    monkeypatch.delattr(os, "sched_setaffinity")
    assert tasks.core_groups(2, [0, 1]) == [None, None]     # no pinning where the platform cannot
    with tasks.pinned({0}):
        pass
    assert tasks.pin({0}) is None


def test_cache_settings_follow_the_parent(monkeypatch):
    fake = types.SimpleNamespace(config=types.SimpleNamespace(jax_compilation_cache_dir="/c",
                                                              jax_persistent_cache_min_compile_time_secs=0.5))
    monkeypatch.setitem(sys.modules, "jax", fake)
    assert CACHE_SETTINGS() == ("/c", 0.5)
    fake.config.jax_compilation_cache_dir = None
    assert CACHE_SETTINGS() is None
