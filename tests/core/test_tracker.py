"""Behaviour of the Staple core: DCF, colour model, scale filter, and the whole tracker on synthetic data.

Geometries are small (fixed_area 64^2 -> a 64x64 patch, 16x16 cells) so CI compiles stay short. The tracking
tests share one program: frames of FRAME_HW and first boxes in one aspect bucket (h / w in 2^(1/8)..2^(3/8)),
the program tests/api and test_degenerate's staple compile too (the session's JAX cache reads it back)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import SMALL_64 as SMALL
from _fixtures import SYNTHETIC_FRAME_HW as FRAME_HW  # 96 x 128

import jaxstaple as js
from jaxstaple.core import dcf, scale
from jaxstaple.core.features import histogram
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io.synthetic import make_sequence
from jaxstaple.scoring import metrics


@pytest.fixture(scope="module")
def small_tracker():
    return js.make_tracker(js.configs.staple(**SMALL))


def test_dcf_finds_known_circular_shift_exactly():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(16, 20, 5)).astype(np.float32)
    # jitted: one program each instead of ~50 op-by-op compiles; the shifts are made on the host
    train = jax.jit(lambda x: dcf.train(x, dcf.gaussian_labels_f((16, 20), jnp.float32(1.0))))
    detect = jax.jit(dcf.detect)
    num_f, den_f = train(x)
    for dy, dx in [(3, -4), (-7, 9), (0, 0), (5, 1)]:
        shifted = np.roll(x, (dy, dx), axis=(0, 1))
        r = np.asarray(detect(num_f, den_f, shifted, 1e-3))
        peak = np.unravel_index(np.argmax(r), r.shape)
        assert peak == (dy % 16, dx % 20)


def test_search_window_maps_cells_to_pixels():
    # a response peaked at +2 cells down, -1 cell right must peak at +8 px, -4 px in the pixel window
    r = np.zeros((16, 16), np.float32)
    r[2, 15] = 1.0
    w = np.asarray(dcf.search_window_response(jnp.asarray(r), (33, 33), 4))
    peak = np.unravel_index(np.argmax(w), w.shape)
    assert peak == (16 + 8, 16 - 4)


def test_histogram_likelihood_two_colours():
    img = np.zeros((64, 64, 3), np.float32)
    img[...] = (20, 40, 200)                    # blue background
    img[20:44, 16:48] = (230, 30, 30)           # red object, 24 x 32, centred

    @jax.jit      # one program instead of ~140 op-by-op compiles
    def maps(img):
        idx = histogram.bin_indices(img, 32, jnp.bool_(False))
        fg = histogram.compute_histogram(idx, histogram.box_mask((64, 64), jnp.asarray([20.0, 28.0])), 32**3)
        bg = histogram.compute_histogram(idx, 1 - histogram.box_mask((64, 64), jnp.asarray([24.0, 32.0])), 32**3)
        lik = histogram.likelihood_map(idx, fg, bg)
        return lik, histogram.center_likelihood(lik, jnp.asarray([24.0, 32.0]), (9, 9))
    lik, c = (np.asarray(v) for v in maps(img))
    assert lik[24:40, 20:44].min() > 0.99 and lik[:10].max() < 0.01
    assert np.unravel_index(np.argmax(c), c.shape) == (4, 4) and c[4, 4] > 0.99


def test_grey_bins_use_intensity_only():
    img = jnp.full((4, 4, 3), 100.0)
    idx = histogram.bin_indices(img, 32, jnp.bool_(True))
    assert int(idx[0, 0]) == 100 * 32 // 256


def test_scale_filter_picks_the_zoom():
    seq = make_sequence(2, (160, 160), (40, 40), seed=2, speed=0.0)
    frame0 = jnp.asarray(seq.frames[0])
    config = js.configs.staple(**SMALL, scale_subwindow_taps=1)
    geo = fixed_geometry(config)
    assert (config.num_scales, config.scale_step) == (33, 1.02)
    factors = scale.scale_factors(33, 1.02)
    labels_f = scale.scale_labels_f(33, 0.25)
    center = jnp.asarray([79.5, 79.5])
    base = jnp.asarray([40.0, 40.0])
    frame_hw = jnp.asarray([160.0, 160.0])
    # jitted: one compile for both calls instead of ~180 op-by-op ones (33 crops and FHOGs each)
    scale_samples = jax.jit(scale.scale_samples, static_argnames=("config", "geometry"))
    samples = scale_samples(config, geo, frame0, center, base, 1.0, frame_hw)
    num_f, den_f = scale.train(samples, labels_f)
    # the same frame seen with the filter believing the target is 1.02^4 smaller must choose +4 steps
    shrunk = scale_samples(config, geo, frame0, center, base, 1.02**-4, frame_hw)
    chosen = int(jnp.argmax(scale.detect(num_f, den_f, shrunk, 1e-3)))
    assert float(factors[chosen]) == pytest.approx(1.02**4, rel=1e-4)


def test_tracker_follows_textured_target(small_tracker):
    seq = make_sequence(50, FRAME_HW, (24, 20), seed=5, speed=2.0)
    boxes = js.track(small_tracker.config, seq.frames, seq.boxes_xywh[0])
    score = metrics.evaluate_sequence(boxes, seq.boxes_xywh)
    iou = metrics.iou(boxes, seq.boxes_xywh)
    # The target is distinct from the background, moves 2 px/frame and keeps its size: a working
    # Staple stays locked on (measured mean IoU 0.87, min 0.79); 0.6 fails a tracker that drifts or loses it.
    assert iou.mean() > 0.6 and iou.min() > 0.3
    assert score.precision == 1.0


def test_tracker_follows_zoom(small_tracker):
    seq = make_sequence(60, FRAME_HW, (30, 26), seed=6, speed=1.0, zoom_per_frame=1.01)   # grows 1.8x
    boxes = js.track(small_tracker.config, seq.frames, seq.boxes_xywh[0])
    ratio = boxes[-1, 2] * boxes[-1, 3] / (seq.boxes_xywh[-1, 2] * seq.boxes_xywh[-1, 3])
    # without scale adaptation the area ratio would be 1 / 1.8^2 = 0.3; DSST tracks most of the growth
    # (measured 0.93, IoU of the last 10 frames 0.87)
    assert 0.6 < ratio < 1.5
    assert metrics.iou(boxes[-10:], seq.boxes_xywh[-10:]).mean() > 0.5


def test_tiny_target_and_border_are_tracked(small_tracker):
    seq = make_sequence(20, FRAME_HW, (6, 5), seed=8, speed=0.5)
    boxes = js.track(small_tracker.config, seq.frames, seq.boxes_xywh[0])
    assert np.all(np.isfinite(boxes))
    # a 4x5 px box half outside the top-left corner is accepted and tracked without NaN (5 px high: the
    # aspect bucket of the other boxes, so the same program)
    out = js.track(small_tracker.config, seq.frames[:5], (-2.0, -2.0, 4.0, 5.0))
    assert np.all(np.isfinite(out))


def test_grey_sequence_tracks():
    seq = make_sequence(30, FRAME_HW, (24, 20), seed=9, speed=1.5)
    grey = np.repeat(seq.frames.mean(axis=-1, keepdims=True).astype(np.uint8), 3, axis=-1)
    trk = js.make_tracker(js.configs.staple(**SMALL))
    state = trk.init(grey[0], seq.boxes_xywh[0])
    assert bool(state.grey)
    boxes = js.track(trk.config, grey, seq.boxes_xywh[0])
    assert metrics.iou(boxes, seq.boxes_xywh).mean() > 0.5
