"""MFO re-detection in JAX (float32) against its NumPy twins (float64): template features, the dense
cosine fitness map, the moth lookup, the region geometry, template extraction, one whole MFO search
with injected draws, and the paper's tracker (`configs.ours`) end to end with the twin fed the very
draws JAX makes (the twin's `draw_fn` argument returning `jaxstaple.core.tracker.mfo_draws`): once as configured,
once with the stricter
acceptance rules (verification at the candidate, a minimum unreliable run, the reliable-motion prior)
and two constant frames.

As in tests/reference/test_parity_core.py, inputs are float32 and both sides get the same values, so a
difference is float32 rounding (or a bug). Patches that reach FHOG or the Color Names lookup are
integer-valued wherever the tolerance is tight: crops are chosen at unit pitch with pixel-centred
sample positions, so the bilinear weights are exactly 0 and the crop is the frame's own uint8 values;
then neither FHOG's strongest-channel argmax nor Color Names' floor(v / 8) can flip on rounding.

Runtime: the end-to-end twin (~35 s CPU for 39 frames, mostly Staple's scale-sample FHOGs in the
NumPy FHOG twin) runs in the main thread while the JAX tracker compiles and runs in a worker thread
(XLA compiles without the GIL; ~25 s CPU, nearly all compile), so on two free cores the compile hides
behind the twin. The second end-to-end run costs as much again (its own compile, its own twin run).
The case table costs ~15 s, mostly compiles of `search` and `extract_template`.

The end-to-end run compares in two regimes, split at the first accepted re-detection (see _STATE_TOL).
Before it both trackers stand on the same positions and every field agrees to float32 rounding; MFO's
best position is continuous, so from then on the two centres differ by ~1e-4 px and the models drift
apart by what a sub-pixel shift of every crop does. Were float32 rounding ever to make an MFO run pick a
different flame (near-equal fitness), `mfo_fitness` (bound 1e-4) would still hold but the box check
(0.5 px) would fail loudly: that is a real divergence to look at, not a tolerance to widen.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import importlib
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxstaple import configs
from jaxstaple.core import mfo, redetect, tracker
from jaxstaple.core.features.color_names_table import fallback_table
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.core.schedules import MFOStatic
from jaxstaple.io import synthetic
from jaxstaple.reference import redetect as rredetect
from jaxstaple.reference import tracker as rtracker
from jaxstaple.reference.features import template as rtemplate

F32 = np.float32
CELL = 4


def _frame(rng, h, w):
    return rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)


def _integer_patch(rng, h, w):
    return rng.integers(0, 256, size=(h, w, 3)).astype(F32)


def _table(rng):
    """A random Color Names table (rows sum to 1, float32): every column matters, unlike a real table."""
    t = rng.random((32768, 11))
    return (t / t.sum(axis=1, keepdims=True)).astype(F32)


def _draws(rng, params: MFOStatic):
    n, k = params.num_moths, params.num_iters
    return (rng.random((n, 2)).astype(F32), rng.normal(size=(n, 2)).astype(F32),
            rng.random((k, n, 2)).astype(F32))


_TRUE_OFFSET = np.asarray([4.0, -8.0], F32)   # template position relative to the region centre, px


def _search_case(rng, *, frame_hw, template_cells, search_factor, target_hw, region_center, kind, static,
                 gaussian_init, valid_hw=None):
    """Arguments of `redetect.search`: the config's static part with these MFO sizes and switches, a random
    frame, a template cut from the twin's features of the frame near the region centre (plus noise, so the
    map has a clear but inexact peak), the plan, moth draws, and the config's numbers."""
    config = configs.ours(template_kind=kind, redetect_search_factor=search_factor, hog_cell_size=CELL,
                          mfo_num_moths=static.num_moths, mfo_num_iters=static.num_iters,
                          mfo_pheromone=static.pheromone, mfo_gaussian_init=gaussian_init)
    frame = _frame(rng, *frame_hw)
    table = _table(rng) if kind == "cn_grey_hog" else None
    target_hw = np.asarray(target_hw, F32)
    region_center = np.asarray(region_center, F32)
    valid = np.asarray(frame_hw if valid_hw is None else valid_hw, F32)
    true_center = region_center + _TRUE_OFFSET
    template = rredetect.extract_template(frame, true_center, target_hw, template_cells, CELL, table, kind, valid)
    template = (template + 0.05 * rng.random(template.shape)).astype(F32)
    plan = rredetect.SearchPlan(region_center_yx=region_center, target_hw=target_hw,
                                candidate_yx=(region_center - np.asarray([0.2, 0.1], F32) * target_hw).astype(F32),
                                init_mean_yx=(true_center + 3.0).astype(F32), init_std_yx=(0.5 * target_hw).astype(F32))
    args = (config.static(), frame, template, plan, _draws(rng, static), table, valid, config.params())
    return args, {}


@dataclasses.dataclass(frozen=True)
class Case:
    """One parity case: `module.name(*args, **kwargs)` on both sides (as in tests/reference/test_parity_core.py).

    make: rng -> (args, kwargs); atol: one tolerance for every output, or a tuple with one per output
    (comment at the case says why); static: argument names static under jit; host: called as is."""

    module: str
    name: str
    make: Callable
    atol: float | tuple
    static: tuple = ()
    host: bool = False
    tag: str = ""

    @property
    def id(self):
        return f"{self.module}.{self.name}" + (f"[{self.tag}]" if self.tag else "")


CASES = [
    # --- template features (their channel counts are one host-side table, features.channels)
    # Integer patch: FHOG channels (<= ~0.5) carry ~1e-6 float32 error (tests/core/test_fhog.py bound 1e-5);
    # the Color Names cell means average 16 float32 table entries <= 1 (~1e-7), grey / 255 ~1e-7.
    Case("features.template", "template_features", lambda r: ((_integer_patch(r, 24, 28), CELL, _table(r)), {}),
         atol=1e-5, static=("cell_size", "kind")),
    Case("features.template", "template_features",
         lambda r: ((_integer_patch(r, 20, 24), CELL, None, "hog"), {}), atol=1e-5, static=("cell_size", "kind"),
         tag="hog"),
    # --- the fitness map. Features >= 0 as FHOG / CN are: windows of 4 x 6 x 5 = 120 products, sums ~30;
    # the float32 FFT correlation is accurate to ~1e-6 of sum |terms| and the integral image (totals up
    # to ~400) cancels to ~400 x 6e-8 = 2.4e-5 in a window energy of ~40: cosine error ~1e-6; 2e-5 bound.
    Case("redetect", "cosine_fitness_map",
         lambda r: ((r.random((14, 17, 5)).astype(F32), r.random((4, 6, 5)).astype(F32)), {}), atol=2e-5),
    Case("redetect", "cosine_fitness_map",  # mixed signs: cosines over [-1, 1], same error budget
         lambda r: ((r.normal(size=(12, 11, 7)).astype(F32), r.normal(size=(5, 3, 7)).astype(F32)), {}),
         atol=2e-5, tag="signed"),
    # --- lookup: bilinear weights of an index <= 20 (float32 ulp ~2e-6) on values in [0, 1)
    Case("redetect", "lookup", lambda r: ((r.random((9, 12)).astype(F32), np.array([3.3, 7.71], F32)), {}),
         atol=1e-5),
    Case("redetect", "lookup", lambda r: ((r.random((9, 12)).astype(F32), np.array([-2.5, 40.0], F32)), {}),
         atol=1e-6, tag="clamped"),          # corner value itself, exact up to the 1-weight product
    Case("redetect", "lookup", lambda r: ((r.random((9, 12)).astype(F32), np.array([8.0, 5.0], F32)), {}),
         atol=1e-6, tag="last-row"),
    # --- region_to_window: a few float32 operations on coordinates <= 150 (ulp ~1e-5), result <= 40
    Case("redetect", "region_to_window",
         lambda r: ((np.array([57.3, 81.9], F32), np.array([50.2, 77.6], F32), np.array([132.0, 120.0], F32),
                     36, 6), {}), atol=1e-4, static=("map_cells", "template_cells")),
    # --- extract_template. Unit pitch (box 24 px -> 6 cells of 4 px) with a pixel-centred box: the crop is
    # exact (see the module docstring), so the template_features budget applies: 1e-5.
    Case("redetect", "extract_template",
         lambda r: ((_frame(r, 50, 60), np.array([20.5, 31.5], F32), np.array([24.0, 24.0], F32), 6, CELL,
                     _table(r), "cn_grey_hog", np.array([50.0, 60.0], F32)), {}),
         atol=1e-5, static=("template_cells", "cell_size", "kind")),
    # Resampled crop of a box leaving a padded canvas (FHOG-only: no floor(v / 8)). The bilinear crop
    # differs by ~1e-3 grey levels (test_parity_core's subwindow budget), which FHOG's normalised
    # gradients turn into ~1e-5 on features <= 0.5: test_parity_core's 1e-4 scale-sample bound.
    Case("redetect", "extract_template",
         lambda r: ((_frame(r, 50, 60), np.array([6.3, 44.8], F32), np.array([27.0, 19.0], F32), 5, CELL,
                     None, "hog", np.array([44.0, 52.0], F32)), {}),
         atol=1e-4, static=("template_cells", "cell_size", "kind"), tag="hog-resampled-border"),
    # --- search with injected draws: outputs (center_yx, best_fitness, mean_fitness, candidate_fitness).
    # Unit-pitch region (target 16 px, T = 4, search_factor 3 -> 12 cells of 4 px, centre on a half
    # pixel): exact crops, fitness map ~1e-6 (above). Moth positions (<= 70 px, float32 ulp 8e-6) follow
    # the same flames on both sides (same draws, same sorted order: no near-tie in these maps), each of
    # the 25 spiral steps adding a few ulps times the spiral factor (<= e): measured 6e-6 px, bound 1e-4 px.
    # Fitness values: the map's 2e-5 budget (the lookup adds interpolation of values <= 1, negligible;
    # measured 3e-7). A near-tie between two flames could reorder them and send the moths elsewhere (see
    # the module docstring); these seeded cases have none, so positions are compared, not just fitness.
    Case("redetect", "search",
         lambda r: _search_case(r, frame_hw=(64, 72), template_cells=4, search_factor=3, target_hw=(16.0, 16.0),
                                region_center=(30.5, 35.5), kind="cn_grey_hog", static=MFOStatic(pheromone=True),
                                gaussian_init=True),
         atol=(1e-4, 2e-5, 2e-5, 2e-5), static=("config",), tag="gaussian-pheromone"),
    # Uniform init, standard tau, region leaving a padded canvas (moths clipped to the frame), resampled
    # FHOG-only crops (the 1e-4 budget of the resampled extract_template case enters the fitness as ~1e-5;
    # measured 7.5e-7 px and 5e-7).
    Case("redetect", "search",
         lambda r: _search_case(r, frame_hw=(60, 70), template_cells=5, search_factor=4, target_hw=(13.0, 17.0),
                                region_center=(9.2, 48.7), kind="hog", static=MFOStatic(num_moths=12, num_iters=9),
                                gaussian_init=False, valid_hw=(52.0, 63.0)),
         atol=(1e-4, 1e-4, 1e-4, 1e-4), static=("config",), tag="uniform-border"),
]
_CASE_IDS = [c.id for c in CASES]


def _pair(case: Case):
    return (getattr(importlib.import_module(f"jaxstaple.core.{case.module}"), case.name),
            getattr(importlib.import_module(f"jaxstaple.reference.{case.module}"), case.name))


def _to_jax(value):
    return jnp.asarray(value) if isinstance(value, (np.ndarray, np.generic)) else value


@pytest.mark.parametrize("case", CASES, ids=_CASE_IDS)
def test_matches_twin(case):
    jax_fn, ref_fn = _pair(case)
    args, kwargs = case.make(np.random.default_rng(0))
    fn = jax_fn if case.host else jax.jit(jax_fn, static_argnames=case.static)
    got = fn(*map(_to_jax, args), **{k: _to_jax(v) for k, v in kwargs.items()})
    want = ref_fn(*args, **kwargs)
    if isinstance(want, tuple):
        assert type(got)._fields == type(want)._fields
    got, want = (list(got), list(want)) if isinstance(want, tuple) else ([got], [want])
    atols = case.atol if isinstance(case.atol, tuple) else (case.atol,) * len(want)
    for k, (g, w, atol) in enumerate(zip(got, want, atols)):
        g, w = np.asarray(g), np.asarray(w)
        assert g.shape == w.shape, f"{case.id} output {k}: shape {g.shape} vs {w.shape}"
        np.testing.assert_allclose(g, w, atol=atol, rtol=0, err_msg=f"{case.id} output {k}")


def test_case_table_covers_every_public_function():
    covered = {(c.module, c.name) for c in CASES}
    for module in ("features.template", "redetect"):
        mod = importlib.import_module(f"jaxstaple.core.{module}")
        for name in mod.__all__:
            if isinstance(getattr(mod, name), type):   # SearchPlan / SearchResult: inputs and outputs of search
                continue
            assert (module, name) in covered, f"no parity case for {module}.{name}"

def test_template_channel_counts():
    """The paper's 31 FHOG + 10 Color Names + 1 grey, the FHOG-only 31, and both twins' maps that wide."""
    from jaxstaple.core.features import channels
    assert channels.num_template_channels("cn_grey_hog") == 42
    assert channels.num_template_channels("hog") == 31
    with pytest.raises(ValueError, match="template kind"):
        channels.num_template_channels("cn")
    rng = np.random.default_rng(0)
    patch = _integer_patch(rng, 20, 24)
    for kind, table in (("cn_grey_hog", _table(rng)), ("hog", None)):
        assert rtemplate.template_features(patch, CELL, table, kind).shape[-1] == channels.num_template_channels(kind)


def test_search_finds_the_planted_window():
    """The twin's search is a real search, not two implementations agreeing on noise: a template cut
    from the frame at a window of the map's lattice is found there. (Its fitness stays below 1: FHOG
    of the template's own crop sees no gradients or blocks past its border, the region's FHOG does.)"""
    rng = np.random.default_rng(5)
    (config, frame, _, plan, draws, table, frame_hw, params), _ = _search_case(
        rng, frame_hw=(64, 72), template_cells=4, search_factor=3, target_hw=(16.0, 16.0), region_center=(30.5, 35.5),
        kind="cn_grey_hog", static=MFOStatic(pheromone=True), gaussian_init=True)
    true_center = plan.region_center_yx + _TRUE_OFFSET   # a window centre of the map's cell lattice
    exact = rredetect.extract_template(frame, true_center, plan.target_hw, 4, CELL, table, "cn_grey_hog", frame_hw)
    result = rredetect.search(config, frame, exact, plan, draws, table, frame_hw, params)
    assert result.best_fitness > 0.95 and result.best_fitness > result.candidate_fitness + 0.05
    np.testing.assert_allclose(result.center_yx, true_center, atol=0.5)


def test_flat_window_has_zero_fitness():
    rng = np.random.default_rng(0)
    feature_map = (0.3 * rng.random((36, 36, 31))).astype(F32)
    feature_map[10:22, 5:20] = 0.0            # flat region: FHOG is exactly 0 there
    template = (0.3 * rng.random((6, 6, 31))).astype(F32)
    want = rredetect.cosine_fitness_map(feature_map, template)
    assert np.all(want[10:17, 5:15] == 0.0)
    got = np.asarray(jax.jit(redetect.cosine_fitness_map)(jnp.asarray(feature_map), jnp.asarray(template)))
    np.testing.assert_allclose(got, want, atol=2e-5)


# ------------------------------------------------------------------------------------------------
# Keys and draws of the twin tracker.

@pytest.mark.parametrize("seed", [0, 1, 7, 2**31 + 5])
def test_twin_split_is_jax_split(seed):
    key = jax.random.PRNGKey(seed)
    for num in (2, 3):
        np.testing.assert_array_equal(rtracker._split(np.asarray(key), num), np.asarray(jax.random.split(key, num)))


def test_mfo_draws_both_sides():
    """Each side's default draws: the same shapes and ranges from the same frame key, reproducible from it;
    the JAX ones are jax.random's from the key split in three (what the twin is fed end to end below)."""
    params = MFOStatic(num_moths=5, num_iters=3)
    key = np.array([3, 4], np.uint32)
    twin = rtracker.mfo_draws(key, params)
    mine = jax.jit(tracker.mfo_draws, static_argnames="static")(jnp.asarray(key), params)
    for draws in (twin, mine):
        u0, z0, u = (np.asarray(d) for d in draws)
        assert u0.shape == z0.shape == (5, 2) and u.shape == (3, 5, 2)
        assert 0.0 <= u0.min() and u0.max() < 1.0 and 0.0 <= u.min() and u.max() < 1.0
    for got, want in zip(rtracker.mfo_draws(key, params), twin):   # reproducible from the key
        np.testing.assert_array_equal(got, want)
    k_init, k_normal, k_iter = jax.random.split(jnp.asarray(key), 3)
    np.testing.assert_array_equal(mine[0], mfo.draw_init_uniform(k_init, params, 2))
    np.testing.assert_array_equal(mine[1], mfo.draw_init_normal(k_normal, params, 2))
    np.testing.assert_array_equal(mine[2], mfo.draw_uniform(k_iter, params, 2))


# ------------------------------------------------------------------------------------------------
# End to end: the paper's tracker on a small fixed geometry (64 x 64 patch, 6-cell template), target
# occluded for frames 16..25 and back 14 / 26 px away. The twin gets JAX's draws for every frame key.
# The preset is `ours_occlusion` (= `ours` with the occlusion-tuned gate: means over reliable frames,
# models and scale frozen while R = 0) with lambda_f = 0.6, i.e. `ours` as it was before the dev-tuned
# gate (lambda 0.2 / 0.3 over all frames), which does not flag this occlusion (tests/core/test_redetect.py):
# MFO would never run. With lambda_f = 0.5 it runs on 7 frames but never wins; with 0.6 it runs on
# frames 16..27 and its box is taken at frame 27, so the MFO box reaches the output and the states.
E2E_CONFIG = configs.ours_occlusion(fixed_area=64.0**2, template_cells=6, lambda_f=0.6)


def _e2e_sequence():
    return synthetic.make_sequence(40, (120, 160), (22, 20), seed=4, speed=1.2,
                                   occlusion=synthetic.Occlusion(16, 26, reappear_offset=(14, 26)))


_jax_draws = jax.jit(tracker.mfo_draws, static_argnames="static")   # the JAX side's draws for one frame key


def _run_jax(seq, table, config=E2E_CONFIG):
    geometry = fixed_geometry(config)
    init = jax.jit(functools.partial(tracker.init, config, geometry))
    step = jax.jit(functools.partial(tracker.step, config, geometry))
    state = init(seq.frames[0], seq.boxes_xywh[0], color_table=table)
    states, outs = [jax.device_get(state)], []
    for frame in seq.frames[1:]:
        state, out = step(state, frame, color_table=table)
        states.append(jax.device_get(state))
        outs.append(jax.device_get(out))
    return states, outs


def _run_twin(seq, table, config=E2E_CONFIG, draw_fn=None):
    geometry = fixed_geometry(config)
    state = rtracker.init(config, geometry, seq.frames[0], seq.boxes_xywh[0], color_table=table)
    states, outs = [state], []
    for frame in seq.frames[1:]:
        state, out = rtracker.step(config, geometry, state, frame, color_table=table, draw_fn=draw_fn)
        states.append(state)
        outs.append(out)
    return states, outs


def _jax_draw_fn(asked):
    """A twin draw_fn giving JAX's draws, recording each frame key asked for in `asked`."""
    def draw_fn(frame_key, params):
        asked.append(np.array(frame_key))
        return tuple(np.asarray(d, np.float64) for d in _jax_draws(jnp.asarray(frame_key, jnp.uint32), params))
    return draw_fn


def _run_both(seq, table, config):
    """(JAX run, twin run, frame keys the twin asked draws for): the JAX tracker in a worker thread
    while the twin runs here, fed JAX's draws."""
    asked = []   # the frame key of every twin re-detection, in order
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        jax_future = pool.submit(_run_jax, seq, table, config)
        twin = _run_twin(seq, table, config, draw_fn=_jax_draw_fn(asked))
        jax_run = jax_future.result()
    return jax_run, twin, asked


@pytest.fixture(scope="module")
def end_to_end():
    seq = _e2e_sequence()
    table = fallback_table().astype(F32)
    jax_run, twin, asked = _run_both(seq, table, E2E_CONFIG)
    return seq, table, jax_run, twin, asked


@pytest.mark.e2e
@pytest.mark.slow
def test_end_to_end_boxes_and_flags(end_to_end):
    seq, _, (_, jax_outs), (_, twin_outs), _ = end_to_end
    assert len(jax_outs) == len(twin_outs) == 39
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        # the box is what users see: within 0.5 px (measured 2.2e-3 px, after the accepted re-detection)
        np.testing.assert_allclose(got.box_xywh, want.box_xywh, atol=0.5, rtol=0, err_msg=f"frame {t} box")
        for flag in ("reliable", "redetected", "redetect_accepted", "scale_index"):
            assert np.asarray(getattr(got, flag)) == np.asarray(getattr(want, flag)), f"frame {t}: {flag}"
    # non-vacuous: the occlusion is noticed, MFO runs on exactly the unreliable frames, it re-detects the
    # target after its reappearance, and the track ends on the target
    redetected = np.array([bool(o.redetected) for o in twin_outs])
    accepted = np.array([bool(o.redetect_accepted) for o in twin_outs])
    reliable = np.array([bool(o.reliable) for o in twin_outs])
    assert np.array_equal(redetected, ~reliable) and redetected[15:25].all()
    assert accepted.any() and accepted.nonzero()[0].min() >= 25   # outs[i] is frame i + 1; back at frame 26
    truth = seq.boxes_xywh[-1]
    assert np.abs(np.asarray(jax_outs[-1].center_yx) - (truth[[1, 0]] + truth[[3, 2]] / 2 - 0.5)).max() < 4.0


@pytest.mark.e2e
@pytest.mark.slow
def test_end_to_end_draws_are_the_jax_frame_keys(end_to_end):
    """The twin asked for draws on exactly the re-detection frames, with the key JAX split for that frame."""
    _, _, (jax_states, jax_outs), _, asked = end_to_end
    frames = [t for t, o in enumerate(jax_outs, start=1) if bool(o.redetected)]
    assert len(asked) == len(frames)
    for t, key in zip(frames, asked):
        np.testing.assert_array_equal(key, np.asarray(jax.random.split(jax_states[t - 1].key)[1]))


# Tolerances, (atol, rtol), in two regimes. "synced": up to the first accepted re-detection both sides
# stand on the same positions (CF peaks land on the same lattice), so test_parity_core's float32 budgets
# apply (measured: centre 0, cf_num_f 6e-8, scale_num_f 1e-4, histograms 1e-8, w_pwp 7e-8, apce_sum
# 7e-7 rel). "after": MFO's best position is continuous and differs by float32 rounding of 25 spiral
# steps (measured 3.5e-4 px with a 6-size region, 2.2e-3 px with the default 5: the rounding depends on
# the trajectory; it is a one-off offset at the accepted frame that stays constant afterwards, not a
# drift), so every later crop is shifted by that much; pixels on a histogram-bin or
# FHOG-orientation edge then flip and the running models drift apart slightly (measured maxima with the
# default 5-size region in brackets, about 6x those of the 6-size region, in proportion to the offset;
# bounds ~3x). MFO and match fitness: cosines of float32 feature maps, ~1e-6 relative per
# map plus the positions above (measured 2.5e-5 / 6e-6).
_COMMON = {
    "base_target_hw": (0, 0), "min_scale_factor": (0, 2e-5), "max_scale_factor": (0, 2e-5),
    "scale_factor": (0, 2e-5),                 # powers of 1.02 in float32 (test_parity_core)
    "norm_target_hw": (1e-4, 0), "cf_labels_f": (1e-5, 0), "grey": (0, 0), "history_count": (0, 0),
    "frame_index": (0, 0), "key": (0, 0),      # the twin splits the key bit-exactly
    "frame_hw": (0, 0), "frame_hw_marker": (0, 0), "match_fitness": (1e-4, 0),   # [3.7e-5]
    "unreliable_run": (0, 0),                  # follows R and the acceptance, compared exactly
}
_STATE_TOL = {
    # the reliable-frame anchor: a centre and a running average of centre steps, so it takes the
    # centre's tolerance in both regimes
    "synced": {**_COMMON, "center_yx": (1e-3, 0), "prev_center_yx": (1e-3, 0), "cf_num_f": (1e-6, 0),
               "anchor_center_yx": (1e-3, 0), "anchor_velocity_yx": (1e-3, 0),
               "cf_den_f": (1e-5, 1e-5), "fg_hist": (1e-6, 0), "bg_hist": (1e-6, 0), "scale_num_f": (5e-3, 0),
               "scale_den_f": (0, 1e-4), "w_pwp": (1e-6, 0), "apce_sum": (0, 1e-5), "fmax_sum": (0, 1e-5)},
    "after": {**_COMMON, "center_yx": (1e-2, 0), "prev_center_yx": (1e-2, 0),   # [2.2e-3 px]
              "anchor_center_yx": (1e-2, 0), "anchor_velocity_yx": (1e-2, 0),
              "cf_num_f": (5e-5, 0),          # entries <= 0.1 [1.1e-5]
              "cf_den_f": (5e-4, 0),          # entries <= 7.3 [1.5e-4]
              # one fg pixel of ~700 moving to the next bin shifts 1/700 x lr 0.04 = 6e-5 [1.1e-4]
              "fg_hist": (1e-3, 0), "bg_hist": (1e-3, 0),   # [2.9e-4, 4.7e-5]
              "scale_num_f": (6e-2, 0),       # entries <= 21 [2.0e-2]
              "scale_den_f": (0, 1.5e-3),     # [4.4e-4 relative]
              "w_pwp": (1.5e-3, 0),           # adaptive weight from APCE / Fmax of shifted responses [3.7e-4]
              "apce_sum": (0, 3e-3), "fmax_sum": (0, 1.2e-3)},   # [9.8e-4, 4.0e-4 relative]
}
_OUTPUT_TOL = {
    "synced": {"box_xywh": (1e-3, 0), "center_yx": (1e-3, 0), "candidate_center_yx": (1e-3, 0), "apce": (0, 1e-4),
               "fmax": (1e-5, 0),
               "w_pwp": (1e-6, 0), "response_peak": (1e-5, 0)},
    "after": {"box_xywh": (1e-2, 0), "center_yx": (1e-2, 0), "candidate_center_yx": (1e-2, 0),   # [2.2e-3 px]
              "apce": (0, 6e-2),              # a ratio with the response minimum: sensitive [2.3e-2 relative]
              "fmax": (5e-3, 0), "response_peak": (4e-3, 0), "w_pwp": (1.5e-3, 0)},   # [1.6e-3, 1.2e-3, 3.7e-4]
}
for _regime in _OUTPUT_TOL.values():
    _regime.update({"reliable": (0, 0), "redetected": (0, 0), "redetect_accepted": (0, 0), "scale_index": (0, 0),
                    "usable": (0, 0),
                    "mfo_fitness": (1e-4, 0), "match_fitness": (1e-4, 0)})   # [2.0e-5, 3.7e-5]


def _template_tol(table, regime):
    """(FHOG, Color Names, grey) atol of the template. A crop pixel of a flat neighbourhood interpolates
    to exactly its integer value; when that is a multiple of 8, float rounding of the bilinear weights
    puts it a hair above or below, and floor(v / 8) picks one of two neighbouring table rows. That moves
    one of 16 pixels of a Color Names cell mean by up to the largest neighbouring-row step of the table
    (0.35 for the fallback): bound two such pixels per cell (measured 0.0076, frame 0). FHOG as the
    scale filter: synced 1e-4 [1.8e-5], after 6e-3 [2.2e-3]. Grey cell means / 255: a crop coordinate near
    100 px is rounded to float32 (7.6e-6 px) on both axes, and at an edge (up to 255 grey levels per px)
    that moves a pixel by 2 x 7.6e-6 x 255 / 255 = 1.5e-5: bound 3e-5 [1.4e-5]."""
    rows = np.asarray(table, np.float64).reshape(32, 32, 32, 11)
    step = max(float(np.abs(np.diff(rows, axis=axis)).max()) for axis in range(3))
    return (1e-4 if regime == "synced" else 6e-3), 2 * step / CELL**2, 3e-5


def _compare(got, want, tolerances, what, template_tol=None):
    assert got._fields == want._fields
    for field in got._fields:
        g, w = np.asarray(getattr(got, field)), np.asarray(getattr(want, field))
        assert g.shape == w.shape, f"{what}: {field} shape {g.shape} vs {w.shape}"
        if field == "template":
            for block, atol in zip((slice(0, 31), slice(31, 41), slice(41, 42)), template_tol):
                np.testing.assert_allclose(g[..., block], w[..., block], atol=atol, rtol=0,
                                           err_msg=f"{what}: template channels {block}")
            continue
        atol, rtol = tolerances[field]
        np.testing.assert_allclose(g, w, atol=atol, rtol=rtol, equal_nan=True, err_msg=f"{what}: {field}")


def _first_accepted(twin_outs):
    return next(t for t, o in enumerate(twin_outs, start=1) if bool(o.redetect_accepted))


@pytest.mark.e2e
@pytest.mark.slow
def test_end_to_end_outputs(end_to_end):
    _, _, (_, jax_outs), (_, twin_outs), _ = end_to_end
    split = _first_accepted(twin_outs)
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        regime = "synced" if t < split else "after"
        _compare(got, want, _OUTPUT_TOL[regime], f"frame {t} output ({regime})")


@pytest.mark.e2e
@pytest.mark.slow
def test_end_to_end_states(end_to_end):
    _, table, (jax_states, _), (twin_states, twin_outs), _ = end_to_end
    split = _first_accepted(twin_outs)
    assert twin_states[0].template.shape == (6, 6, 42)
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        regime = "synced" if t < split else "after"
        _compare(got, want, _STATE_TOL[regime], f"state after frame {t} ({regime})", _template_tol(table, regime))


# ------------------------------------------------------------------------------------------------
# End to end with the stricter acceptance rules (a second, separately compiled tracker on the same
# occlusion sequence): `redetect_verify` (the translation step re-run at the MFO candidate must pass the
# R test and beat the current merged peak; its peak is then the position), `redetect_min_unreliable` = 2
# and `redetect_motion_prior` (search centred on the last reliable centre moved on by the reliable-frame
# velocity, sigma widening per frame lost), with `redetect_min_ratio` lowered to 0.8 so that the MFO
# candidate passes the fitness rules on every occluded frame (its fitness there is ~0.75-0.76 of a true
# match's ~0.92) and the new gates are what rejects it: on frame 16 (the first unreliable one) the
# minimum run, on frames 17-25 the verification; on frame 26 (the target back) it is accepted. Two
# constant frames: a black one at 8 (a reliable stretch: everything frozen, template and anchor included)
# and one at 20, inside the occlusion (no re-detection on it, the unreliable run does not grow).
# Tolerances: the two regimes above, split at the first accepted re-detection (measured maxima after it:
# centre, candidate centre and anchor 3.4e-3 px, the verified position being the translation peak
# around MFO's continuous one; anchor velocity 6e-8 px/frame, the offset cancelling in the steps).
VERIFY_CONFIG = dataclasses.replace(E2E_CONFIG, redetect_verify=True, redetect_min_unreliable=2,
                                    redetect_motion_prior=True, redetect_min_ratio=0.8)
VERIFY_BLANK = (8, 20)


@pytest.fixture(scope="module")
def verify_end_to_end():
    seq = synthetic.blank_frames(_e2e_sequence(), VERIFY_BLANK, 0)
    table = fallback_table().astype(F32)
    jax_run, twin, asked = _run_both(seq, table, VERIFY_CONFIG)
    return seq, table, jax_run, twin, asked


@pytest.mark.e2e
@pytest.mark.slow
def test_verify_end_to_end_matches_twin(verify_end_to_end):
    _, table, (jax_states, jax_outs), (twin_states, twin_outs), asked = verify_end_to_end
    assert len(jax_outs) == len(twin_outs) == 39
    split = _first_accepted(twin_outs)
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        regime = "synced" if t < split else "after"
        _compare(got, want, _OUTPUT_TOL[regime], f"frame {t} output ({regime})")
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        regime = "synced" if t < split else "after"
        _compare(got, want, _STATE_TOL[regime], f"state after frame {t} ({regime})", _template_tol(table, regime))
    frames = [t for t, o in enumerate(jax_outs, start=1) if bool(o.redetected)]
    assert len(asked) == len(frames)
    for t, key in zip(frames, asked):
        np.testing.assert_array_equal(key, np.asarray(jax.random.split(jax_states[t - 1].key)[1]))


@pytest.mark.e2e
@pytest.mark.slow
def test_verify_end_to_end_gates(verify_end_to_end):
    """Non-vacuous: the constant frames are skipped, MFO runs on exactly the unreliable usable frames, the
    minimum run and the verification each reject a candidate the fitness rules alone would take, and the
    verified re-detection finds the target when it is back."""
    seq, table, _, (twin_states, twin_outs), _ = verify_end_to_end
    usable = np.array([bool(o.usable) for o in twin_outs])
    reliable = np.array([bool(o.reliable) for o in twin_outs])
    redetected = np.array([bool(o.redetected) for o in twin_outs])
    accepted = np.array([bool(o.redetect_accepted) for o in twin_outs])
    assert list(np.flatnonzero(~usable) + 1) == list(VERIFY_BLANK)
    assert np.array_equal(redetected, ~reliable & usable) and redetected[15:25].sum() == 9   # frames 16..25 but 20
    for t in VERIFY_BLANK:   # frozen: the unreliable run and the anchor too
        for field in ("unreliable_run", "anchor_center_yx", "anchor_velocity_yx", "template", "match_fitness"):
            np.testing.assert_array_equal(getattr(twin_states[t], field), getattr(twin_states[t - 1], field))
    runs = [int(s.unreliable_run) for s in twin_states]
    assert runs[15:26] == [0, 1, 2, 3, 4, 4, 5, 6, 7, 8, 9] and runs[26] == 0   # state after frame t = runs[t]
    assert list(np.flatnonzero(accepted) + 1) == [26]
    truth = seq.boxes_xywh[26]
    assert np.abs(np.asarray(twin_outs[25].center_yx) - (truth[[1, 0]] + truth[[3, 2]] / 2 - 0.5)).max() < 2.0
    # each new gate rejects a candidate on its own (same state, same draws): with both off the twin would
    # have jumped on frames 16 and 17; on 16 (run 0 + 1 < 2) the minimum run alone stops it, on 17 (run
    # 1 + 1 = 2: the run gate lets it through) the verification alone does
    geometry = fixed_geometry(VERIFY_CONFIG)
    loose = dataclasses.replace(VERIFY_CONFIG, redetect_verify=False, redetect_min_unreliable=1)
    only_run_gate = dataclasses.replace(VERIFY_CONFIG, redetect_verify=False)
    only_verify = dataclasses.replace(VERIFY_CONFIG, redetect_min_unreliable=1)
    expected = {16: {loose: True, only_run_gate: False}, 17: {loose: True, only_run_gate: True, only_verify: False}}
    draw_fn = _jax_draw_fn([])
    for t, outcomes in expected.items():
        state, frame = twin_states[t - 1], seq.frames[t]
        located = rtracker.locate(VERIFY_CONFIG, geometry, state, frame)
        assert bool(rtracker.wants_redetection(located))
        for config, accept in outcomes.items():
            found = rtracker.redetect_phase(config, geometry, state, frame, located, table, draw_fn)
            assert bool(found.redetect_accepted) == accept, (t, config.redetect_verify,
                                                             config.redetect_min_unreliable)


# ------------------------------------------------------------------------------------------------
# End to end with the switches beyond the paper on top of VERIFY_CONFIG (a third, separately compiled tracker on
# the same sequence): `motion_search` (every search patch cropped at the constant-velocity prediction)
# and `redetect_motion_gate` (a jump must land within redetect_motion_radius target sizes of the motion
# prior's prediction). Same tolerances and regimes as the verify run: the crop centre is the centre plus
# a velocity of float32 steps (<= 1e-3 px apart before the first jump), and the gate compares a distance
# with a radius that the candidates of this sequence miss or clear by pixels, not by float32 rounding.
# Tolerances: the "after" regime of the verify run on every frame. The crop centre is now the centre
# plus a float32 velocity from frame 2 on (1e-5 px from the twin's float64 one), so a crop pixel near a
# bin edge of the 32^3 histogram can fall into the neighbouring bin long before the first jump (measured:
# frame 10, bg_hist 1.3e-5, the one-pixel shift the "after" regime bounds); and MFO's best fitness on the
# occluded frames differs by up to 2.3e-4 (measured): 25 iterations of spiral steps carry that offset into
# a best moth on a steeper part of the fitness map. Bound 5e-4 there.
PLUS_CONFIG = dataclasses.replace(VERIFY_CONFIG, motion_search=True, redetect_motion_gate=True)
_PLUS_OUTPUT_TOL = {**_OUTPUT_TOL["after"], "mfo_fitness": (5e-4, 0)}


@pytest.fixture(scope="module")
def plus_end_to_end():
    seq = synthetic.blank_frames(_e2e_sequence(), VERIFY_BLANK, 0)
    table = fallback_table().astype(F32)
    jax_run, twin, asked = _run_both(seq, table, PLUS_CONFIG)
    return seq, table, jax_run, twin, asked


@pytest.mark.e2e
@pytest.mark.slow
def test_plus_end_to_end_matches_twin(plus_end_to_end):
    _, table, (jax_states, jax_outs), (twin_states, twin_outs), asked = plus_end_to_end
    assert len(jax_outs) == len(twin_outs) == 39
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        _compare(got, want, _PLUS_OUTPUT_TOL, f"frame {t} output")
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        _compare(got, want, _STATE_TOL["after"], f"state after frame {t}", _template_tol(table, "after"))
    assert len(asked) == sum(bool(o.redetected) for o in jax_outs)


@pytest.mark.e2e
@pytest.mark.slow
def test_plus_end_to_end_switches_act(plus_end_to_end):
    """Non-vacuous: the search is cropped off the last centre (the velocity is not zero), the target found
    again after the occlusion is accepted by the motion gate, and the same jump is refused with a radius
    of a twentieth of the target size."""
    seq, table, _, (twin_states, twin_outs), _ = plus_end_to_end
    shifts = [np.abs(rtracker.search_center(PLUS_CONFIG, s) - np.asarray(s.center_yx)).max() for s in twin_states[1:16]]
    assert max(shifts) > 0.5                  # the target moves ~1.2 px/frame before the occlusion
    t = _first_accepted(twin_outs)
    assert 26 <= t <= 28                      # the target is back at frame 26
    truth = seq.boxes_xywh[t]
    # within one 4-px cell of the truth (measured 2.1 px: the verified jump is the re-run's peak)
    assert np.abs(np.asarray(twin_outs[t - 1].center_yx) - (truth[[1, 0]] + truth[[3, 2]] / 2 - 0.5)).max() < 4.0
    geometry = fixed_geometry(PLUS_CONFIG)
    state, frame = twin_states[t - 1], seq.frames[t]
    located = rtracker.locate(PLUS_CONFIG, geometry, state, frame)
    draw_fn = _jax_draw_fn([])
    for radius, accept in ((PLUS_CONFIG.redetect_motion_radius, True), (0.05, False)):
        config = dataclasses.replace(PLUS_CONFIG, redetect_motion_radius=radius)
        found = rtracker.redetect_phase(config, geometry, state, frame, located, table, draw_fn)
        assert bool(found.redetect_accepted) == accept, radius
