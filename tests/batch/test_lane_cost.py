"""What a lane costs: the scale update's samples come from the search's instead of a second
extraction, exactly; the batch takes the full extraction only for the lanes that need it."""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import SMALL_48_FIXED_BINS8

import jaxstaple as js
from jaxstaple import batch
from jaxstaple.batch import program
from jaxstaple.core import scale
from jaxstaple.core import tracker as T
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io.synthetic import make_sequence

CANVAS = (96, 128)


def small_config():
    return js.configs.staple(**SMALL_48_FIXED_BINS8)


@pytest.fixture(scope="module")
def config():
    return small_config()


@pytest.fixture(scope="module")
def frame_state(config):
    """A state after init and one located frame of a synthetic sequence."""
    geometry = fixed_geometry(config)
    seq = make_sequence(3, CANVAS, (22, 18), seed=5)
    # jitted: two programs instead of ~540 op-by-op compiles (every check below compares values computed from
    # this one state, so whether it was made jitted or eagerly changes none of them)
    state = jax.jit(lambda f, b: T.init(config, geometry, f, b))(seq.frames[0], seq.boxes_xywh[0])
    frame = jnp.asarray(seq.frames[1])
    return geometry, frame, state, jax.jit(lambda s, f: T.locate(config, geometry, s, f))(state, frame)


@pytest.fixture(scope="module")
def update_samples(config, frame_state):
    """jitted (search at the state's scale, then the new factor = state's x step ** steps) -> (the search,
    the reused samples, complete, all S extracted at the new factor), in one program as in `finish`
    (eager and jitted float32 differ in rounding: XLA contracts a*b+c to fma under jit)."""
    geometry, frame, state, located = frame_state

    @jax.jit
    def run(steps):
        search = T.scale_search(config, geometry, state, frame, located)
        search = search._replace(scale_factor=state.scale_factor * jnp.float32(config.scale_step) ** steps)
        reused, complete = T.scale_training_samples(config, geometry, state, frame, located, search)
        every = T.all_training_samples(config, geometry, state, frame, located, search, config.params())
        return search, reused, complete, every
    return run


def test_sample_columns_do_not_depend_on_the_batch(config, frame_state):
    """`scale.sample_features` of a size is the same column bit for bit whichever sizes are extracted with it
    (the reuse below rests on this): all S sizes at once against two of them, in another order."""
    geometry, frame, state, located = frame_state
    factors = scale.scale_factors(config.num_scales, config.scale_step)
    sizes = scale.scale_sample_sizes(state.base_target_hw, jnp.float32(1.1), factors)

    @jax.jit
    def both(s):
        feats = lambda z: scale.sample_features(config, geometry, frame, located.center_yx, z, state.frame_hw)
        return feats(s), feats(s[jnp.array([7, 0])])
    every, some = both(sizes)
    np.testing.assert_array_equal(some, every[:, [7, 0]])   # exact: the same float ops on the same pixels


@pytest.mark.parametrize("steps", [-4, -3, -2, -1, 0, 1, 2, 3, 4])
def test_training_samples_equal_a_second_extraction(update_samples, steps):
    """A scale change of `steps` scale steps: the update's samples reused from the search (at most 2 sizes
    extracted) equal all S extracted at the new scale bit for bit whenever they say they are complete, which
    they are for |steps| <= 3 (the new sizes are the search's shifted by `steps`, plus |steps| new ones, one of
    them an end sample, which the window over scales zeroes)."""
    search, reused, complete, every = update_samples(jnp.float32(steps))
    assert bool(complete) == (abs(steps) <= 3)
    if complete:
        np.testing.assert_array_equal(reused, every)         # exact: the same crops, the same FHOG
    else:                                                     # the columns it could not fill are wrong
        assert not np.array_equal(reused, every)
    if steps == 0:
        np.testing.assert_array_equal(reused, search.samples)


@pytest.mark.parametrize("steps", [0.5, -1.5, 2.5, 7.3])
def test_a_scale_between_the_search_sizes(update_samples, steps):
    """A new factor that is no whole step of the old one (as one clipped to its bounds): the sizes that round to
    a search size are reused, the rest extracted; whenever the result says it is complete it equals all S
    extracted (exact), and a large change is incomplete (then `update_scale_filter` extracts all S)."""
    _, reused, complete, every = update_samples(jnp.float32(steps))
    if complete:
        np.testing.assert_array_equal(reused, every)
    if steps == 7.3:
        assert not bool(complete)


def _alone(config, seq):
    """Boxes and scale indices of tracking `seq` alone."""
    tracker = js.make_tracker(config, fixed_geometry(config))
    state = tracker.init(seq.frames[0], seq.boxes_xywh[0])
    boxes, scales = [seq.boxes_xywh[0]], []
    for frame in seq.frames[1:]:
        state, out = tracker.step(state, frame)
        boxes.append(np.asarray(out.box_xywh))
        scales.append(int(out.scale_index))
    return np.stack(boxes), np.asarray(scales)


@pytest.fixture(scope="module")
def zooming():
    # a target that grows fast (lanes change scale, some frames by more than 2 steps), one that shrinks
    # slowly, one that keeps its size: on most calls some lanes change scale and others do not
    return [make_sequence(9, CANVAS, (20, 18), seed=11, zoom_per_frame=1.08),
            make_sequence(9, CANVAS, (24, 20), seed=12, zoom_per_frame=0.985),
            make_sequence(9, CANVAS, (18, 22), seed=13)]


def _batched(config, seqs, batch_size):
    jobs = [batch.Job(str(i), iter(s.frames), s.frames.shape[1:3], s.boxes_xywh[0], len(s.frames), payload=i)
            for i, s in enumerate(seqs)]
    sched = batch.LaneScheduler(config, batch_size=batch_size, canvas_hw=CANVAS, tail=())
    return {r.job.payload: r.boxes_xywh for r in sched.run(jobs)}


@pytest.mark.parametrize("reuse", [True, False])
def test_batched_scale_update_equals_each_lane_alone(monkeypatch, config, zooming, reuse):
    """Lanes with and without a scale change in the same calls get exactly the boxes of tracking alone. With
    reuse=False no size is extracted anew (_NEW_SCALE_SAMPLES = 0), so every changed lane needs the batch's
    full-extraction branch: that branch, taken per lane, gives the same boxes too."""
    alone = [_alone(config, s) for s in zooming]
    steps = np.stack([sc - config.num_scales // 2 for _, sc in alone])     # [lane, frame]
    changed = steps != 0
    assert np.any(changed.any(axis=0) & ~changed.all(axis=0)), steps       # calls where lanes differ
    assert np.abs(steps).max() >= 2, steps     # changes that extract new sizes (a 1-step change needs none)
    if not reuse:
        monkeypatch.setattr(T, "_NEW_SCALE_SAMPLES", 0)
        program.forget_programs()           # a new program traced with the patched count
    try:
        got = _batched(config, zooming, batch_size=3)
    finally:
        program.forget_programs()           # no later test gets the patched program
    for i, (boxes, _) in enumerate(alone):
        # exact: the batched finish takes the same samples; vmap has given the single-sequence program's
        # bits on these sequences (tests/batch/test_scheduler.py allows 1e-3 px for float reordering in
        # general, so keep that slack rather than bet on bit-equality of the FFT reductions)
        np.testing.assert_allclose(got[i], boxes, rtol=0, atol=1e-3, err_msg=f"lane {i}")


def test_no_scale_adaptation_keeps_the_filter(config):
    """Without scale adaptation the search has no samples and the update keeps the scale filter."""
    off = dataclasses.replace(config, scale_adaptation=False)
    seq = make_sequence(3, CANVAS, (20, 20), seed=2)
    got = _batched(off, [seq, seq], batch_size=2)
    np.testing.assert_allclose(got[0], _alone(off, seq)[0], rtol=0, atol=1e-3)


def test_crop_class():
    assert batch.crop_class((96, 96)) == 128
    assert batch.crop_class((128, 96)) == 128
    assert batch.crop_class((384, 192)) == 512
    assert batch.crop_class((720, 1024)) == 1024


GROUP_CANVAS = (240, 320)


GROUP_SEQS = [(5, (8, 8), 21), (4, (40, 36), 22), (6, (8, 8), 23)]     # (frames, target size, seed)


def group_jobs():
    seqs = [make_sequence(n, GROUP_CANVAS, hw, seed=seed) for n, hw, seed in GROUP_SEQS]
    return [batch.Job(str(i), iter(s.frames), GROUP_CANVAS, s.boxes_xywh[0], len(s.frames), payload=i)
            for i, s in enumerate(seqs)]


def grouped_run(config):
    grouped = batch.GeometryScheduler(config, batch_size=4, canvas_hw=GROUP_CANVAS, crop_hw="auto")
    return grouped, {r.job.payload: r.boxes_xywh for r in grouped.run(group_jobs())}


def test_lanes_grouped_by_crop_size(config):
    """With crop_hw="auto" the lanes are grouped by crop class: the two small targets run together on crops of
    their own size (never a larger one), the large one alone on a larger crop; each group starts on
    the smallest width that holds it (2 and 1 of B = 4). (Their boxes against whole frames and against one crop
    size for all: the e2e test below, which compiles six more lane programs.)"""
    grouped, _ = grouped_run(config)
    by_size = {sch.crop_hw: sch for sch in grouped._schedulers.values()}
    assert grouped.num_programs == 2 and len(by_size) == 2
    small, large = sorted(by_size, key=lambda hw: hw[0] * hw[1])
    assert max(small) <= 128 < min(large)
    assert by_size[small].stats.lane_frames == 5 + 6 and by_size[large].stats.lane_frames == 4
    # width 2 (not 4) from the first call, 1 for the last frame of the longer one
    assert by_size[small].stats.fallback_calls == 0 and by_size[small].stats.lane_slots == 2 * 5 + 1
    assert by_size[large].stats.lane_slots == 4                                                     # width 1


@pytest.mark.e2e
def test_grouped_crops_give_the_boxes_of_whole_frames_and_of_one_crop_size(config):
    """The grouped run's boxes equal the whole-frame run's and those of one crop size for every lane (no
    grouping), where the large target sets a larger crop on every call it is in."""
    _, got = grouped_run(config)
    single = batch.GeometryScheduler(config, batch_size=4, canvas_hw=GROUP_CANVAS, crop_hw="auto", group_crops=False)
    plain = {r.job.payload: r.boxes_xywh for r in single.run(group_jobs())}
    assert single.num_programs == 1 and single.stats.fallback_calls == 4
    full = batch.LaneScheduler(config, batch_size=4, canvas_hw=GROUP_CANVAS)
    for r in full.run(group_jobs()):
        # vmap over another width may reorder float32 reductions (tests/batch/test_scheduler.py): 1e-3 px
        np.testing.assert_allclose(got[r.job.payload], r.boxes_xywh, rtol=0, atol=1e-3)
        np.testing.assert_allclose(plain[r.job.payload], r.boxes_xywh, rtol=0, atol=1e-3)
