"""The tail of a batched run: when no job is left to start, the busy lanes move to a
smaller compiled batch, so the last sequences do not pay for idle lanes; boxes stay those of tracking
each sequence alone."""
from __future__ import annotations

import numpy as np
import pytest
from _fixtures import SMALL_48_FIXED_BINS8

import jaxstaple as js
from jaxstaple import batch
from jaxstaple.io.synthetic import make_sequence

B = 4
CANVAS = (72, 96)
# lengths 10, 4, 3, 3, 2: after the first call four lanes are busy and one job waits; the short jobs end
# early, so the long one runs its last frames alone (its tail)
CASES = [(10, (72, 96), (16, 14), 0), (4, (64, 80), (14, 18), 1), (3, (72, 96), (18, 16), 2),
         (3, (72, 96), (12, 12), 3), (2, (64, 80), (14, 14), 4)]
# vmap may reorder float32 reductions between programs of different widths (tests/batch/test_scheduler.py):
# boxes may differ in their last bits; 1e-3 px is far above that, far below one response cell (4 px)
BOX_ATOL = 1e-3


def small_config():
    # tests/run/test_sweep.py's config, canvas and B: its whole-frame programs (B = 4 and the tail widths 2, 1)
    # are these, compiled once in the session (the JAX cache reads them back in the other module)
    return js.configs.staple(**SMALL_48_FIXED_BINS8)


def jobs(seqs):
    return [batch.Job(str(i), iter(s.frames), s.frames.shape[1:3], s.boxes_xywh[0], len(s.frames), payload=i)
            for i, s in enumerate(seqs)]


@pytest.fixture(scope="module")
def seqs():
    return [make_sequence(t, hw, target, seed=seed) for t, hw, target, seed in CASES]


@pytest.fixture(scope="module")
def runs(seqs):
    """The same jobs with tail shrinking (the default) and without; {tail: (scheduler, results)}."""
    batch.forget_programs()       # trace counts from zero, whatever this process traced before
    out = {}
    for tail in ("auto", ()):
        sched = batch.LaneScheduler(small_config(), batch_size=B, canvas_hw=CANVAS, tail=tail)
        out[tail] = sched, {r.job.payload: r for r in sched.run(jobs(seqs))}
    return out


def test_tail_widths():
    assert batch.tail_widths(16) == (8, 4, 2, 1)
    assert batch.tail_widths(12) == (6, 3, 1)
    assert batch.tail_widths(4) == (2, 1)
    assert batch.tail_widths(2) == ()                 # one idle lane is not worth a compile
    assert batch.tail_widths(16, num_devices=2) == (8, 4, 2)   # a sharded width splits over the devices


def test_tail_moves_lanes_and_keeps_boxes(runs, seqs):
    shrunk, plain = runs["auto"], runs[()]
    assert shrunk[0].stats.shrinks >= 1 and plain[0].stats.shrinks == 0
    for i in range(len(seqs)):
        assert shrunk[1][i].error is None and plain[1][i].error is None
        np.testing.assert_allclose(shrunk[1][i].boxes_xywh, plain[1][i].boxes_xywh, atol=BOX_ATOL)
    # same frames tracked, fewer idle slots: the long sequence's last frames ran on a 1-lane program
    frames = sum(len(s.frames) for s in seqs)
    assert shrunk[0].stats.lane_frames == plain[0].stats.lane_frames == frames
    assert plain[0].stats.lane_slots == B * plain[0].stats.calls
    assert shrunk[0].stats.lane_slots < plain[0].stats.lane_slots
    assert shrunk[0].width == 1


def test_tail_boxes_equal_tracking_alone(runs, seqs):
    """The canvas-sized sequences, the long one among them (its last frames ran on the 1-lane program), against
    the Tracker alone: one frame size, one init and one step program. The smaller frames' boxes equal the
    run without a tail (test_tail_moves_lanes_and_keeps_boxes), whose padded lanes equal tracking alone in
    tests/batch/test_scheduler.py."""
    tracker = js.make_tracker(small_config())
    alone_ids = [i for i, seq in enumerate(seqs) if seq.frames.shape[1:3] == CANVAS]
    assert alone_ids == [0, 2, 3] and len(seqs[0].frames) == max(len(s.frames) for s in seqs)
    for i in alone_ids:
        seq = seqs[i]
        state = tracker.init(seq.frames[0], seq.boxes_xywh[0])
        alone = [seq.boxes_xywh[0]]
        for frame in seq.frames[1:]:
            state, out = tracker.step(state, frame)
            alone.append(np.asarray(out.box_xywh))
        np.testing.assert_allclose(runs["auto"][1][i].boxes_xywh, alone, atol=BOX_ATOL)


def test_each_width_compiles_once_and_a_second_run_starts_full(runs, seqs):
    sched, first = runs["auto"]
    # B = 4 and the tail widths 2 and 1, once each (lengths 10, 4, 3, 3, 2: 4 busy, then 2, then 1)
    assert sched.num_traces == 3 and sched.stats.shrinks == 2
    again = {r.job.payload: r for r in sched.run(jobs(seqs))}
    assert sched.num_traces == 3 and sched.stats.shrinks == 4
    for i in first:
        np.testing.assert_array_equal(again[i].boxes_xywh, first[i].boxes_xywh)


def test_bad_tail_widths_are_refused():
    with pytest.raises(ValueError, match=r"tail widths \[4\]"):
        batch.LaneScheduler(small_config(), batch_size=B, canvas_hw=CANVAS, tail=(4,))
    with pytest.raises(ValueError, match=r"tail widths \[0\]"):
        batch.LaneScheduler(small_config(), batch_size=B, canvas_hw=CANVAS, tail=(2, 0))
    with pytest.raises(ValueError, match=r"tail widths \[0\]"):
        batch.LaneScheduler(small_config(), batch_size=B, canvas_hw=CANVAS, tail=(0,))


def test_tail_with_crops_gathers_each_lanes_read_region(runs, seqs):
    """Crops and the tail together: a lane moved to a smaller width keeps its next read region, so its
    crops still hold what it reads and its boxes stay those of the whole-frame run."""
    # tail=(1,): the long lane's tail moves from 4 lanes to 1 (one tail crop program, not two: the width-2
    # move is the whole-frame runs' check above; which width a lane moves to does not change its region)
    sched = batch.LaneScheduler(small_config(), batch_size=B, canvas_hw=CANVAS, crop_hw="auto", tail=(1,))
    got = {r.job.payload: r for r in sched.run(jobs(seqs))}
    assert sched.stats.shrinks >= 1 and sched.width == 1
    assert sched.stats.pixel_bytes < runs[()][0].stats.pixel_bytes     # crops, not whole frames
    for i in range(len(seqs)):
        assert got[i].error is None
        np.testing.assert_allclose(got[i].boxes_xywh, runs[()][1][i].boxes_xywh, atol=BOX_ATOL)
