"""Re-detection: the dense cosine fitness map, MFO on it, the template rule, and recovery after an
occlusion (staple loses the target, ours finds it again). Small geometries to keep compiles short."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import SMALL_64_CELLS6_FIXED as SMALL  # one program for both boxes

import jaxstaple as js
from jaxstaple.core import mfo, redetect
from jaxstaple.core.schedules import MFOStatic
from jaxstaple.core.tracker import template_ano_rate
from jaxstaple.io.synthetic import Occlusion, make_sequence
from jaxstaple.scoring import metrics


def _brute_cosine(fm, tp):
    th, tw, _ = tp.shape
    out = np.zeros((fm.shape[0] - th + 1, fm.shape[1] - tw + 1))
    t = tp.ravel()
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            w = fm[a:a + th, b:b + tw].ravel()
            out[a, b] = w @ t / (np.linalg.norm(w) * np.linalg.norm(t) + 1e-12)
    return out


def test_cosine_fitness_map_matches_brute_force():
    rng = np.random.default_rng(0)
    fm = rng.random((14, 17, 5)).astype(np.float32)
    tp = rng.random((4, 6, 5)).astype(np.float32)
    got = np.asarray(redetect.cosine_fitness_map(jnp.asarray(fm), jnp.asarray(tp)))
    # float32 FFT correlation vs float64 direct sums of 120 products: ~1e-6 relative
    np.testing.assert_allclose(got, _brute_cosine(fm, tp), atol=2e-5)


def test_mfo_on_fitness_map_finds_planted_template():
    rng = np.random.default_rng(1)
    fm = rng.random((40, 40, 8)).astype(np.float32)
    tp = fm[22:28, 9:15].copy()                      # window with top-left cell (22, 9)
    params = MFOStatic(pheromone=True)

    @jax.jit          # one program instead of ~80 op-by-op compiles
    def search(fm, tp, key):
        fmap = redetect.cosine_fitness_map(fm, tp)
        k1, k2 = jax.random.split(key)
        fit = lambda p: redetect.lookup(fmap, p)
        lower, upper = jnp.zeros(2), jnp.asarray([34.0, 34.0])
        return mfo.run(fit, mfo.gaussian_init(mfo.draw_init_normal(k1, params, 2), jnp.asarray([20.0, 12.0]),
                                              jnp.asarray([6.0, 6.0]), lower, upper),
                       mfo.draw_uniform(k2, params, 2), lower, upper, params)
    res = search(fm, tp, jax.random.PRNGKey(3))
    # the planted window is the only exact match (fitness 1); random windows score ~0.75
    assert float(res.best_fitness) > 0.99
    np.testing.assert_allclose(np.asarray(res.best_position), [22.0, 9.0], atol=0.5)


def test_region_window_mapping_round_trip():
    # a window centred on the region centre sits in the middle of the map
    a = redetect.region_to_window(jnp.asarray([50.0, 80.0]), jnp.asarray([50.0, 80.0]), jnp.asarray([60.0, 90.0]), 24, 4)
    np.testing.assert_allclose(np.asarray(a), [10.0, 10.0])


def test_template_ano_rate_follows_spec():
    g = (0.04, 0.1, -45.0, 0.75)
    assert float(template_ano_rate(jnp.float32(1.0), g)) == pytest.approx(0.04, rel=1e-3)   # good re-detection
    assert float(template_ano_rate(jnp.float32(0.3), g)) < 1e-8                             # poor: hardly at all
    assert float(template_ano_rate(jnp.float32(0.75), g)) == pytest.approx(0.04 / 1.1, rel=1e-5)


@pytest.fixture(scope="module")
def occlusion_sequence():
    # target hidden for frames 24..35, then back 1.2 target sizes away from where it was heading
    return make_sequence(64, (120, 160), (22, 20), seed=4, speed=1.2, occlusion=Occlusion(24, 36, reappear_offset=(14, 26)))


@pytest.fixture(scope="module")
def ours_config():
    # the occlusion-tuned gate (configs.ours_occlusion); the dev-tuned `ours` gate (lambda 0.2 / 0.3 over
    # all frames) does not flag this occlusion: APCE drops to a third of its mean, above 0.2
    return js.configs.ours_occlusion(**SMALL)


def test_ours_recovers_after_occlusion_staple_does_not(occlusion_sequence, ours_config):
    seq = occlusion_sequence
    after = slice(44, None)            # from 8 frames after the reappearance on
    staple = js.track(js.configs.staple(**SMALL), seq.frames, seq.boxes_xywh[0])
    ours, outs = js.track(ours_config, seq.frames, seq.boxes_xywh[0], return_outputs=True)
    iou_staple = metrics.iou(staple[after], seq.boxes_xywh[after]).mean()
    iou_ours = metrics.iou(ours[after], seq.boxes_xywh[after]).mean()
    # Staple keeps learning the occluder and stays where the target vanished (IoU ~0); re-detection
    # must lock on again (measured ~0.8). 0.5 is the usual "tracked" IoU; staple must stay below 0.2.
    assert iou_staple < 0.2
    assert iou_ours > 0.5
    redetected = np.array([bool(o.redetected) for o in outs])
    reliable = np.array([bool(o.reliable) for o in outs])
    assert redetected[23:36].any()                 # the occlusion was noticed (outs[i] is frame i + 1)
    assert np.array_equal(redetected, ~reliable)   # MFO runs exactly on the unreliable frames


def test_ours_step_compiles_once_and_vmaps(ours_config, occlusion_sequence):
    seq = occlusion_sequence
    trk = js.make_tracker(ours_config)
    assert trk.color_names_source in ("fallback",) or trk.color_names_source.startswith("w2c:")
    boxes = [seq.boxes_xywh[0], np.asarray([30.0, 40.0, 16.0, 26.0], np.float32)]
    states = [trk.init(seq.frames[0], b) for b in boxes]
    batched = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
    vstep = jax.jit(jax.vmap(trk.step))
    for t in range(1, 5):
        frames = np.stack([seq.frames[t]] * 2)
        batched, out = vstep(batched, frames)
        for b in range(2):
            states[b], o = trk.step(states[b], seq.frames[t])
            # vmap batches the same float32 ops; the cond becomes a select: same values to rounding
            np.testing.assert_allclose(np.asarray(out.box_xywh[b]), np.asarray(o.box_xywh), atol=1e-2)
    assert trk._step_jit._cache_size() == 1 and vstep._cache_size() == 1


@pytest.mark.e2e
def test_redetect_phase_jit_equals_eager(ours_config, occlusion_sequence):
    from jaxstaple.api import color_table_for
    from jaxstaple.core import tracker as core
    from jaxstaple.core.geometry import fixed_geometry
    seq = occlusion_sequence
    geo = fixed_geometry(ours_config)
    table, _ = color_table_for(ours_config)
    trk = js.make_tracker(ours_config)
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    frame = jnp.asarray(seq.frames[25])                       # occluded: the phase has work to do
    located = jax.jit(lambda s, f: core.locate(ours_config, geo, s, f))(state, frame)
    red = lambda s, f, l: core.redetect_phase(ours_config, geo, s, f, l, table)
    got = jax.jit(red)(state, frame, located)
    with jax.disable_jit():
        want = red(state, frame, located)
    # the same float32 ops fused or one by one: the MFO trajectory agrees to rounding (~1e-4 px)
    np.testing.assert_allclose(np.asarray(got.center_yx), np.asarray(want.center_yx), atol=1e-2)
    np.testing.assert_allclose(float(got.mfo_fitness), float(want.mfo_fitness), atol=1e-4)
    assert bool(got.redetected) and bool(got.redetect_accepted) == bool(want.redetect_accepted)
