"""The lane scheduler (jaxstaple.batch): one compiled program, boxes equal to tracking alone, lanes
re-used as sequences end, bad jobs isolated, and the sharded path equal to the unsharded one."""
from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import pickle
import subprocess
import sys
import textwrap
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import SMALL_48_FIXED_BINS8

import jaxstaple as js
from jaxstaple import batch
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io.synthetic import Occlusion, make_sequence

B = 2
CANVAS = (96, 128)
# (num_frames, frame_hw, target_hw, seed): two frame sizes (the smaller padded into the canvas),
# lengths 3..9, several box shapes; 5 sequences on 2 lanes, so lanes re-init mid-run
CASES = [(6, (96, 128), (20, 16), 0), (9, (72, 96), (14, 22), 1), (3, (96, 128), (18, 18), 2),
         (7, (72, 96), (12, 10), 3), (4, (96, 128), (26, 14), 4)]
# vmap may reorder float32 reductions (FFT, channel sums) against the single-sequence program: boxes
# may then differ in their last bits (coordinates < 200 px: float32 spacing ~1.5e-5). 1e-3 px is far
# above that and far below any changed decision (one response cell is 4 px / scale), which fails.
BOX_ATOL = 1e-3


def small_config():
    # 12x12 cells: fast compiles. The config of tests/batch/test_lane_cost.py and test_tail.py, whose
    # single-sequence programs on these two frame sizes test_boxes_equal_tracking_alone reads back from the
    # session's JAX cache; the counts below count programs made, compiled or read back (CompileCounter)
    return js.configs.staple(**SMALL_48_FIXED_BINS8)


def make_cases(cases=CASES):
    return [make_sequence(t, hw, target, seed=seed) for t, hw, target, seed in cases]


def jobs_of(seqs, names=None):
    names = names or [str(i) for i in range(len(seqs))]
    return [batch.Job(n, iter(s.frames), s.frames.shape[1:3], s.boxes_xywh[0], len(s.frames), payload=i)
            for i, (n, s) in enumerate(zip(names, seqs))]


class CompileCounter:
    """Counts the programs XLA makes while active (jax.monitoring): backend compilations and programs read
    back from the session's persistent compilation cache alike, so a count does not depend on whether
    another test compiled the same program first."""

    COMPILED, READ_BACK = "/jax/core/compile/backend_compile_duration", "/jax/compilation_cache/cache_hits"

    def __init__(self):
        self.count = 0

    def _compiled(self, event, duration, **kwargs):
        self.count += event == self.COMPILED

    def _read_back(self, event, **kwargs):
        self.count += event == self.READ_BACK

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self._compiled)
        jax.monitoring.register_event_listener(self._read_back)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self._compiled)
        jax.monitoring.unregister_event_listener(self._read_back)


@pytest.fixture(scope="module")
def config():
    return small_config()


@pytest.fixture(scope="module")
def seqs():
    return make_cases()


@pytest.fixture(scope="module")
def sharded_run(tmp_path_factory):
    """The sharded run, started first in a subprocess (2 host devices) so it compiles while this
    process compiles the unsharded program; test_sharded_equals_unsharded collects it."""
    out = tmp_path_factory.mktemp("sharded") / "boxes.npz"
    here = pathlib.Path(__file__).parent
    script = SHARDED_SCRIPT.format(tests=str(here), fixtures=str(here.parent), out=str(out))
    # the session's own XLA flags (tests/conftest.py) kept, the device count added
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2".strip()
    env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    yield proc, out
    if proc.poll() is None:
        proc.kill()
        proc.communicate()


@pytest.fixture(scope="module")
def first_run(config, seqs, sharded_run):
    batch.forget_programs()       # trace counts from zero, whatever this process traced before
    scheduler = batch.LaneScheduler(config, batch_size=B, canvas_hw=CANVAS)
    with CompileCounter() as compiles:
        results = list(scheduler.run(jobs_of(seqs)))
    return scheduler, results, compiles.count


def boxes_by_index(results):
    return {r.job.payload: r.boxes_xywh for r in results}


def test_every_job_finishes_with_one_compilation(first_run, seqs, config):
    scheduler, results, compiles = first_run
    assert all(r.error is None for r in results)
    assert sorted(r.job.payload for r in results) == list(range(len(seqs)))
    for r in results:
        t = len(seqs[r.job.payload].frames)
        assert r.boxes_xywh.shape == (t, 4) and r.times_s.shape == (t,)
        assert np.all(r.times_s > 0)
        np.testing.assert_array_equal(r.boxes_xywh[0], seqs[r.job.payload].boxes_xywh[0])
    assert compiles == 1                     # one program for two frame sizes, five lengths and box shapes
    assert scheduler.num_traces == 1
    # a second benchmark on the same statics: other lengths, order and boxes, no new compilation
    other = make_cases([(5, (72, 96), (16, 16), 7), (2, (96, 128), (10, 30), 8), (8, (96, 120), (24, 20), 9)])
    with CompileCounter() as again:
        more = list(batch.LaneScheduler(config, batch_size=B, canvas_hw=CANVAS).run(jobs_of(other)))
    assert again.count == 0 and scheduler.num_traces == 1
    assert all(r.error is None for r in more) and len(more) == 3


def test_lanes_do_not_idle(first_run, seqs):
    """A lane takes the next sequence on the call after its sequence ends: the number of calls is the
    greedy list-scheduling makespan, and every call but the tail steps all B lanes."""
    scheduler, results, _ = first_run
    lengths = [len(s.frames) for s in seqs]
    free_at = [0] * B
    for t in lengths:                        # each job goes to the lane that frees first
        b = int(np.argmin(free_at))
        free_at[b] += t
    assert scheduler.stats.calls == max(free_at)
    assert scheduler.stats.lane_frames == sum(lengths)
    # finishing order follows the lanes' timelines
    assert [r.job.payload for r in results][:2] == [0, 2]


def test_boxes_equal_tracking_alone(first_run, seqs, config):
    """Each lane's boxes equal tracking its sequence alone (api, unpadded frames, same config/geometry)."""
    _, results, _ = first_run
    got = boxes_by_index(results)
    tracker = js.make_tracker(config, fixed_geometry(config))
    for i, seq in enumerate(seqs):
        state = tracker.init(seq.frames[0], seq.boxes_xywh[0])
        alone = [seq.boxes_xywh[0]]
        for frame in seq.frames[1:]:
            state, out = tracker.step(state, frame)
            alone.append(np.asarray(out.box_xywh))
        np.testing.assert_allclose(got[i], np.stack(alone), rtol=0, atol=BOX_ATOL, err_msg=f"sequence {i}")
        # and the tracker does track: within a few pixels of the synthetic ground truth
        gt = seq.boxes_xywh
        err = np.hypot(*(got[i][:, :2] + got[i][:, 2:] / 2 - gt[:, :2] - gt[:, 2:] / 2).T)
        assert err.max() < 8.0, (i, err)


def test_lanes_carry_their_own_numbers(first_run, seqs, config):
    """Configs that differ only in numbers share the program: each Job brings its TrackerParams and its
    lane tracks with them; a lane's boxes equal a run of that config alone, and nothing is traced again."""
    scheduler, _, _ = first_run
    other = dataclasses.replace(config, learning_rate_cf=0.2, merge_factor=0.6, lambda_apce=0.9,
                                template_interval=3)
    assert other.static() == config.static()
    pairs = [(s.frames, s.boxes_xywh[0]) for s in seqs[:3]]
    with CompileCounter() as compiles:
        mixed = batch.track_batch(config, pairs + pairs, batch_size=B, canvas_hw=CANVAS,
                                  params=[config.params()] * 3 + [other.params()] * 3)
        alone = batch.track_batch(other, pairs, batch_size=B, canvas_hw=CANVAS)
    assert compiles.count == 0 and scheduler.num_traces == 1
    assert batch.num_traces(other, fixed_geometry(other), CANVAS, B) == 1
    for i in range(3):
        np.testing.assert_array_equal(mixed[3 + i], alone[i])        # the same program, the same numbers
    first = boxes_by_index(first_run[1])
    for i in range(3):
        np.testing.assert_array_equal(mixed[i], first[i])
    assert any(not np.array_equal(mixed[i], mixed[3 + i]) for i in range(3))   # the numbers reach the lanes
    # a scheduler built from the static part alone needs every job's numbers
    static_run = list(batch.LaneScheduler(config.static(), batch_size=B, canvas_hw=CANVAS).run(
        [batch.Job("no-params", iter(seqs[0].frames), seqs[0].frames.shape[1:3], seqs[0].boxes_xywh[0],
                   len(seqs[0].frames)),
         batch.Job("with", iter(seqs[0].frames), seqs[0].frames.shape[1:3], seqs[0].boxes_xywh[0],
                   len(seqs[0].frames), params=other.params()),
         # a hand-built TrackerParams gets the field check StapleConfig and --set use (it ran as inf before)
         batch.Job("inf-params", iter(seqs[0].frames), seqs[0].frames.shape[1:3], seqs[0].boxes_xywh[0],
                   len(seqs[0].frames), params=other.params()._replace(lambda_apce=np.float32(np.inf)))]))
    by_name = {r.job.name: r for r in static_run}
    assert "needs Job.params" in by_name["no-params"].error
    assert "Job.params.lambda_apce" in by_name["inf-params"].error and by_name["inf-params"].boxes_xywh is None
    np.testing.assert_array_equal(by_name["with"].boxes_xywh, alone[0])


def test_bad_jobs_fail_alone(first_run, seqs, config):
    """A frame source that raises, a frame of the wrong size, a box outside the frame and frames that
    do not fit the canvas each end their own job with a message; the others match the first run."""
    _, results, _ = first_run
    expected = boxes_by_index(results)

    def broken(frames, at):
        for t, f in enumerate(frames):
            if t == at:
                raise OSError(f"cannot read frame {t:04d}.jpg")
            yield f

    s0, s1 = seqs[0], seqs[1]
    jobs = [
        batch.Job("raises", broken(s0.frames, 2), s0.frames.shape[1:3], s0.boxes_xywh[0], len(s0.frames)),
        batch.Job("good0", iter(s0.frames), s0.frames.shape[1:3], s0.boxes_xywh[0], len(s0.frames), payload=0),
        batch.Job("resized", iter([s0.frames[0], s0.frames[1][:50]]), s0.frames.shape[1:3], s0.boxes_xywh[0], 2),
        batch.Job("outside", iter(s0.frames), s0.frames.shape[1:3], [500.0, 10.0, 5.0, 5.0], len(s0.frames)),
        batch.Job("too_big", iter(s0.frames), (200, 128), s0.boxes_xywh[0], len(s0.frames)),
        batch.Job("good1", iter(s1.frames), s1.frames.shape[1:3], s1.boxes_xywh[0], len(s1.frames), payload=1),
    ]
    with CompileCounter() as compiles:
        out = {r.job.name: r for r in batch.LaneScheduler(config, batch_size=B, canvas_hw=CANVAS).run(jobs)}
    assert compiles.count == 0
    assert set(out) == {j.name for j in jobs}
    assert "0002.jpg" in out["raises"].error
    assert "frame 1" in out["resized"].error and "uint8[96, 128, 3]" in out["resized"].error
    assert "outside" in out["outside"].error and "initial box" in out["outside"].error
    assert "canvas" in out["too_big"].error
    for name, i in (("good0", 0), ("good1", 1)):
        assert out[name].error is None
        np.testing.assert_allclose(out[name].boxes_xywh, expected[i], rtol=0, atol=BOX_ATOL)


class ToyState(NamedTuple):
    value: jax.Array              # f32[]  last frame value
    redetections: jax.Array       # i32[]  re-detections so far


class ToyLocated(NamedTuple):
    value: jax.Array              # f32[]
    reliable: jax.Array           # bool[]
    redetected: jax.Array         # bool[]
    usable: jax.Array             # bool[] (tracker.wants_redetection reads it: always True here)


class ToyOut(NamedTuple):
    box_xywh: jax.Array           # f32[4] (value, redetections, redetected, 0)


@pytest.mark.parametrize("batch_size", [2, 1])   # B = 1 takes the unbatched path (batch._batched_step)
def test_redetection_gate_per_lane(monkeypatch, batch_size):
    """The MFO phase runs under one cond on "any stepping lane unreliable" and each lane takes its
    result only when it was unreliable itself, as `tracker.step`'s own cond does for one sequence.
    Toy phases stand in for locate/redetect/finish (a frame value of 255 means unreliable); a debug
    callback counts how often the re-detection branch actually executes."""
    from jaxstaple.core import tracker
    executed = []
    toy_init = lambda config, geometry, frame, box, key=None, frame_hw=None, color_table=None, params=None: ToyState(
        frame[0, 0, 0].astype(jnp.float32), jnp.int32(0))

    def toy_locate(config, geometry, state, frame, params=None):
        v = frame[0, 0, 0].astype(jnp.float32)
        return ToyLocated(v, v < 255, jnp.bool_(False), jnp.bool_(True))

    def toy_redetect(config, geometry, state, frame, located, color_table=None, draw_fn=None, params=None):
        jax.debug.callback(lambda: executed.append(1))
        return located._replace(redetected=jnp.bool_(True))

    def toy_finish(config, geometry, state, frame, located, color_table=None, params=None):
        n = state.redetections + located.redetected.astype(jnp.int32)
        box = jnp.stack([located.value, n.astype(jnp.float32), located.redetected.astype(jnp.float32), 0.0])
        return ToyState(located.value, n), ToyOut(box)

    for name, fn in (("init", toy_init), ("locate", toy_locate), ("redetect_phase", toy_redetect),
                     ("finish", toy_finish)):
        monkeypatch.setattr(tracker, name, fn)
    # a config no other test compiles: its own program. Without scale adaptation the batch's finish is the
    # plain vmap of `finish` (the toy's), not the scale search + update samples it splits out otherwise
    config = js.configs.staple_mf(fixed_area=40.0**2, geometry="fixed", scale_adaptation=False)
    assert config.redetection

    def job(name, values):
        frames = [np.full((16, 16, 3), v, np.uint8) for v in values]
        return batch.Job(name, iter(frames), (16, 16), [4.0, 4.0, 6.0, 6.0], len(frames))

    jobs = [job("a", [0, 255, 0, 255, 0]), job("b", [0, 0, 0, 0, 0]), job("c", [10, 20, 30])]
    out = {r.job.name: r.boxes_xywh
           for r in batch.LaneScheduler(config, batch_size=batch_size, canvas_hw=(16, 16)).run(jobs)}
    np.testing.assert_array_equal(out["a"][1:, 2], [1, 0, 1, 0])      # re-detected exactly when unreliable
    np.testing.assert_array_equal(out["a"][1:, 1], [1, 1, 2, 2])
    np.testing.assert_array_equal(out["b"][1:, 2], 0)                 # its neighbour's MFO result not taken
    np.testing.assert_array_equal(out["c"][1:, :2], [[20, 0], [30, 0]])
    jax.effects_barrier()
    assert len(executed) == 2      # only the two calls where lane a was unreliable ran the search


@pytest.mark.skipif(not os.environ.get("JAXSTAPLE_SLOW_TESTS"),
                    reason="compiles the full 'ours' tracker twice (~2 min on 2 cores): set JAXSTAPLE_SLOW_TESTS=1")
@pytest.mark.parametrize("batch_size", [2, 1])
@pytest.mark.parametrize("preset", ["ours", "ours_plus"])
def test_ours_with_redetection_equals_tracking_alone(batch_size, preset):
    # ours_plus with the reference restarting after 2 unreliable frames, so the reset fires in these short
    # occlusions; it is ours' compiled program with other numbers
    extra = {"history_reset_after": 2} if preset == "ours_plus" else {}
    config = js.configs.by_name(preset, fixed_area=64.0**2, geometry="fixed", **extra)
    seqs = [make_sequence(14, (96, 128), (20, 16), seed=0, occlusion=Occlusion(5, 8, reappear_offset=(10, -20))),
            make_sequence(9, (96, 128), (14, 22), seed=1),
            make_sequence(12, (96, 128), (18, 18), seed=2, occlusion=Occlusion(3, 6, reappear_offset=(-8, 15)))]
    got = batch.track_batch(config, [(s.frames, s.boxes_xywh[0]) for s in seqs], batch_size=batch_size)
    tracker = js.make_tracker(config, fixed_geometry(config))
    redetected = resets = 0
    for seq, boxes in zip(seqs, got):
        state = tracker.init(seq.frames[0], seq.boxes_xywh[0])
        alone = [seq.boxes_xywh[0]]
        for frame in seq.frames[1:]:
            state, out = tracker.step(state, frame)
            alone.append(np.asarray(out.box_xywh))
            redetected += int(out.redetected)
            resets += int(state.history_count == 0)
        np.testing.assert_allclose(boxes, np.stack(alone), rtol=0, atol=BOX_ATOL)
    assert redetected > 0          # the occlusions did trigger re-detection
    assert (resets > 0) == (preset == "ours_plus")    # ... and, in ours_plus, the reference's restart


def test_lane_stats_add_field_by_field_and_pickle():
    """LaneStats adds with `+` (and `sum`), field by field, and survives a pickle (it crosses process pipes)."""
    one = batch.LaneStats(calls=2, device_s=0.5, pixel_bytes=10)
    two = batch.LaneStats(calls=1, wait_s=0.25, crop_programs=1)
    total = batch.LaneStats(calls=3, device_s=0.5, wait_s=0.25, pixel_bytes=10, crop_programs=1)
    assert one + two == total and sum([one, two], batch.LaneStats()) == total
    assert pickle.loads(pickle.dumps(total)) == total
    with pytest.raises(TypeError):
        one + 1


def test_exact_geometry_needs_one_geometry():
    with pytest.raises(ValueError, match="geometry"):
        batch.LaneScheduler(js.configs.staple(geometry="exact"), batch_size=2, canvas_hw=CANVAS)


SHARDED_SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    sys.path[:0] = [{tests!r}, {fixtures!r}]
    from test_scheduler import B, CANVAS, jobs_of, make_cases, small_config
    from jaxstaple import batch
    assert len(jax.local_devices()) == 2, jax.local_devices()
    try:
        batch.LaneScheduler(small_config(), batch_size=3, canvas_hw=CANVAS, shard=True)
        odd = "no error"
    except ValueError as exc:
        odd = str(exc)
    scheduler = batch.LaneScheduler(small_config(), batch_size=B, canvas_hw=CANVAS, shard=True)
    results = list(scheduler.run(jobs_of(make_cases())))
    leaf = scheduler.state.cf_num_f
    np.savez({out!r}, **{{str(r.job.payload): r.boxes_xywh for r in results}})
    print(json.dumps({{"odd": odd, "devices": len(leaf.sharding.device_set),
                       "shard_shape": list(leaf.sharding.shard_shape(leaf.shape)), "traces": scheduler.num_traces}}))
""")


def test_sharded_equals_unsharded(first_run, sharded_run):
    """Lanes split over 2 host devices (a subprocess with --xla_force_host_platform_device_count=2)."""
    _, results, _ = first_run
    proc, out = sharded_run
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr[-3000:]
    info = json.loads(stdout.strip().splitlines()[-1])
    assert "multiple of 2" in info["odd"]
    assert info["devices"] == 2 and info["shard_shape"][0] == B // 2   # each device holds one lane
    assert info["traces"] == 1
    sharded = np.load(out)
    expected = boxes_by_index(results)
    assert sorted(sharded.files) == sorted(str(i) for i in expected)
    for i, boxes in expected.items():
        np.testing.assert_allclose(sharded[str(i)], boxes, rtol=0, atol=BOX_ATOL, err_msg=f"sequence {i}")
