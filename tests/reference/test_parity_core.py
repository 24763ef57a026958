"""The Staple core in JAX (float32) against its NumPy twin (float64, `jaxstaple.reference`).

One case table (CASES) drives the per-function checks, after jax's lax_reference tests: every public
function matches its twin fetched BY NAME (and the table must cover every one); selected ones give the
same result under `jax.jit` as eagerly. Then the whole tracker: synthetic sequences through the jitted
`init`/`step` and through the twin's, frame by frame, comparing every output and state field; and
`vmap(step)` over two stacked sequences equals stepping each alone.

Inputs are float32 (what the JAX side sees); the twin gets the very same values and computes in
float64, so a difference is float32 rounding (or a bug), never different inputs. Patches fed to FHOG
directly are integer-valued (as uint8 frames are) so the strongest-channel argmax inside FHOG cannot
flip on rounding (see tests/core/test_fhog.py).
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import SMALL_64_FIXED, SYNTHETIC_FRAME_HW

import jaxstaple as js
from jaxstaple import configs
from jaxstaple.core import tracker
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io import synthetic
from jaxstaple.reference import dcf as rdcf
from jaxstaple.reference import scale as rscale
from jaxstaple.reference import tracker as rtracker

F32 = np.float32


def _frame(rng, h, w):
    return rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)


def _integer_patch(rng, h, w):
    return rng.integers(0, 256, size=(h, w, 3)).astype(F32)


def _complex(rng, *shape):
    return (rng.normal(size=shape) + 1j * rng.normal(size=shape)).astype(np.complex64)


def _labels_f(hw, sigma):
    return rdcf.gaussian_labels_f(hw, sigma).astype(np.complex64)


def _trained_cf(rng, h, w, c):
    """A filter trained on one random sample, and a second sample to detect on."""
    x = rng.normal(size=(h, w, c)).astype(F32)
    num_f, den_f = rdcf.train(x, _labels_f((h, w), 1.2))
    z = (x + 0.3 * rng.normal(size=x.shape)).astype(F32)
    return num_f.astype(np.complex64), den_f.astype(F32), z


def _dummy(cls, **fields):
    """A twin NamedTuple (TrackerState / Located) with the given float32 / int32 / bool fields and every
    other field a float32 zero: for the tracker functions that read a few fields only (both sides get
    the same tuple; jit traces it as a pytree)."""
    return cls(**{**{f: F32(0.0) for f in cls._fields}, **fields})


def _prior_state(rng, unreliable_run, anchor_center_yx=(60.3, 71.8), anchor_velocity_yx=(1.37, -2.21)):
    """What `search_prior` reads: centre, previous centre, the reliable-frame anchor, the run, the frame."""
    return _dummy(rtracker.TrackerState, center_yx=np.array([58.6, 74.2], F32),
                  prev_center_yx=np.array([57.1, 76.9], F32), unreliable_run=np.int32(unreliable_run),
                  anchor_center_yx=np.array(anchor_center_yx, F32),
                  anchor_velocity_yx=np.array(anchor_velocity_yx, F32), frame_hw=np.array([120.0, 160.0], F32))


def _cf_state(rng):
    """A state whose CF was trained on one sample, and a second sample to learn (what `update_cf` reads)."""
    num_f, den_f, z = _trained_cf(rng, 16, 12, 5)
    return _dummy(rtracker.TrackerState, cf_num_f=num_f, cf_den_f=den_f, cf_labels_f=_labels_f((16, 12), 1.3)), z


_SIZES_CONFIG = configs.staple(fixed_area=64.0**2)   # a 64 x 64 normalised patch
_PADDED_CONFIG = configs.staple(fixed_area=64.0**2, search_padding=2.0)


def _histogram_state(rng):
    """Histograms, a 64 x 64 integer-valued patch and the sizes that place the fg / target boxes in it
    (normalised target 33.7 x 30.1, fg 28.1 x 23.8: box edges >= 0.1 px from the pixel lattice)."""
    hists = rng.random((2, 32**3)).astype(F32)
    state = _dummy(rtracker.TrackerState, fg_hist=hists[0] / hists[0].sum(), bg_hist=hists[1] / hists[1].sum(),
                   grey=np.bool_(False))
    sizes = rtracker.TargetSizes(target_hw=np.array([30.0, 24.0], F32), bg_area=np.array([57.0, 51.0], F32),
                                 fg_area=np.array([25.0, 19.0], F32), factor_yx=np.array([64 / 57, 64 / 51], F32))
    return state, _integer_patch(rng, 64, 64), sizes


def _motion_case(reliable, accepted):
    state = _dummy(rtracker.TrackerState, center_yx=np.array([58.6, 74.2], F32), unreliable_run=np.int32(3),
                   anchor_center_yx=np.array([60.3, 71.8], F32), anchor_velocity_yx=np.array([1.37, -2.21], F32))
    located = _dummy(rtracker.Located, center_yx=np.array([60.1, 72.9], F32), reliable=np.bool_(reliable),
                     redetect_accepted=np.bool_(accepted))
    return (configs.ours(), state, located), {}


def _learning_case(reliable, apce, accepted=False, usable=True, switch=True):
    """What `learns_normally` reads: a reference of mean APCE 30 and mean Fmax 0.4 over 40 frames; this frame
    Fmax 0.25. ours_plus's gate (0.4 / 0.5: 12 and 0.2) fails at APCE 9; the learning ratios (0.2 / 0.3: 6
    and 0.12) pass at 9 and fail at 4. Values sit >= 25% from every threshold: no float32 rounding flips them."""
    state = _dummy(rtracker.TrackerState, apce_sum=F32(1200.0), fmax_sum=F32(16.0), history_count=np.int32(40))
    located = _dummy(rtracker.Located, reliable=np.bool_(reliable), apce=F32(apce), fmax=F32(0.25),
                     usable=np.bool_(usable), redetect_accepted=np.bool_(accepted))
    return (configs.ours_plus(consistent_learning=switch), state, located), {}


def _flat_patch(rng, h, w, level, noise):
    return (np.full((h, w, 3), level, F32) + rng.normal(0.0, noise, (h, w, 3)).astype(F32)).clip(0, 255)


def _scale_setup(taps: int, model_hw: tuple[int, int]):
    """(config, geometry) of 5 scales of step 1.05, scale cells of 4 px, `taps` taps, a `model_hw` scale model."""
    config = configs.staple(num_scales=5, scale_step=1.05, hog_scale_cell_size=4, scale_subwindow_taps=taps)
    return config, dataclasses.replace(fixed_geometry(config), scale_model_hw=model_hw)


def _trained_scale(rng, d, s):
    x = rng.normal(size=(d, s)).astype(F32)
    num_f, den_f = rscale.train(x, rscale.scale_labels_f(s, 0.25).astype(np.complex64))
    z = (x + 0.3 * rng.normal(size=x.shape)).astype(F32)
    return num_f.astype(np.complex64), den_f.astype(F32), z


@dataclasses.dataclass(frozen=True)
class Case:
    """One parity case: `module.name(*args, **kwargs)` on both sides.

    make: rng -> (args, kwargs) of float32 / int32 / complex64 NumPy values and static Python values.
    atol, rtol: tolerance on every output (comment at the case says why that size).
    static: argument names that are static under jit; jit: also check jit == eager for this case;
    host: a host-side function of static values (called as is, not jitted).
    """

    module: str
    name: str
    make: Callable
    atol: float
    rtol: float = 0.0
    static: tuple = ()
    jit: bool = False
    host: bool = False
    tag: str = ""

    @property
    def id(self):
        return f"{self.module}.{self.name}" + (f"[{self.tag}]" if self.tag else "")


CASES = [
    # --- subwindow: bilinear crops, values 0..255. A sample position carries a few float32 ulps of
    # error (~4e-6 px at coordinates < 64) and a random uint8 frame changes by up to 255 per px, so
    # values differ by up to ~1e-3 (measured 4.6e-4 vs the twin, 7.9e-4 jit vs eager); 5e-3 bounds
    # that, while a wrong pixel, weight or border rule moves values by whole grey levels.
    Case("subwindow", "sample_positions", lambda r: ((F32(37.3), F32(51.7), 16, 2, 1), {}), atol=1e-4,
         static=("num_out", "taps", "tap")),  # positions <= 70 px, float32 ulp there ~8e-6
    Case("subwindow", "get_subwindow",
         lambda r: ((_frame(r, 30, 40), np.array([12.3, 25.7], F32), np.array([18.5, 22.2], F32), (16, 16)), {}),
         atol=5e-3, static=("out_hw", "taps"), jit=True, tag="taps1"),
    Case("subwindow", "get_subwindow",  # region leaving the frame: border replication
         lambda r: ((_frame(r, 30, 40), np.array([2.6, 37.1], F32), np.array([29.3, 17.9], F32), (12, 20), 2), {}),
         atol=5e-3, static=("out_hw", "taps"), tag="taps2-border"),
    Case("subwindow", "get_subwindow",  # padded canvas: replicate at the valid 25 x 33, not at 30 x 40
         lambda r: ((_frame(r, 30, 40), np.array([22.4, 30.8], F32), np.array([14.2, 16.6], F32), (10, 10)),
                    {"valid_hw": np.array([25.0, 33.0], F32)}), atol=5e-3, static=("out_hw", "taps"), tag="valid_hw"),
    Case("subwindow", "get_subwindows",
         lambda r: ((_frame(r, 30, 40), np.array([14.2, 19.9], F32),
                     np.array([[9.5, 12.2], [21.3, 7.7], [40.1, 50.6]], F32), (8, 12), 2),
                    {"valid_hw": np.array([28.0, 37.0], F32)}), atol=5e-3, static=("out_hw", "taps")),
    # --- dcf. Cosine window and labels: values <= 1 (labels' spectrum <= 2 pi sigma^2 ~ 9), float32
    # cos/exp/FFT error ~1e-6 relative.
    Case("dcf", "hann_window", lambda r: ((16, 12), {}), atol=1e-6, static=("h", "w")),
    Case("dcf", "gaussian_labels_f", lambda r: (((16, 12), F32(1.3)), {}), atol=1e-5, static=("response_hw",)),
    # train: |X|^2 / (h w) of unit normals is ~1 per bin (up to ~10); FFT of 192 terms in float32
    # gives ~1e-6 relative error; atol 1e-5 + rtol 1e-5 is 10x above what float32 reaches.
    Case("dcf", "train",
         lambda r: ((r.normal(size=(16, 12, 5)).astype(F32), _labels_f((16, 12), 1.3)), {}), atol=1e-5, rtol=1e-5),
    Case("dcf", "update",  # one multiply-add per element of O(1) values: float32 ulp
         lambda r: ((_complex(r, 3, 8, 5), r.random((8, 5)).astype(F32), _complex(r, 3, 8, 5),
                     r.random((8, 5)).astype(F32), 0.01), {}), atol=1e-6),
    # detect: response values O(1); num / (den + lambda) with den ~1 (from the training sample)
    # and two FFTs in float32: ~1e-6; 1e-5 for margin.
    Case("dcf", "detect", lambda r: (_trained_cf(r, 16, 12, 5) + (1e-3,), {}), atol=1e-5, jit=True),
    Case("dcf", "search_window_response",  # 4-tap convex combinations of O(1) values
         lambda r: ((r.normal(size=(16, 12)).astype(F32), (21, 17), 4), {}), atol=1e-5,
         static=("delta_hw", "cell_size")),
    # --- histogram: bins are exact (v * 32 / 256 is a power-of-two scaling, exact in float32 too)
    Case("features.histogram", "bin_indices", lambda r: ((r.uniform(0, 256, (12, 10, 3)).astype(F32), 32, False), {}),
         atol=0, static=("n_bins",), tag="rgb"),
    Case("features.histogram", "bin_indices", lambda r: ((r.uniform(0, 256, (12, 10, 3)).astype(F32), 16, True), {}),
         atol=0, static=("n_bins",), tag="grey"),
    Case("features.histogram", "box_mask", lambda r: (((20, 16), np.array([9.3, 7.1], F32)), {}), atol=0,
         static=("patch_hw",)),
    # histogram entries are k / n with n <= 120 counted pixels: float32 division error ~6e-8
    Case("features.histogram", "compute_histogram",
         lambda r: ((r.integers(0, 64, (12, 10)).astype(np.int32), (r.random((12, 10)) < 0.6).astype(F32), 64), {}),
         atol=1e-6, static=("num_bins_total",)),
    Case("features.histogram", "compute_histogram",  # empty mask: all zeros, not NaN
         lambda r: ((r.integers(0, 64, (12, 10)).astype(np.int32), np.zeros((12, 10), F32), 64), {}),
         atol=0, static=("num_bins_total",), tag="empty"),
    Case("features.histogram", "likelihood_map",  # one division per pixel of values in [0, 1]
         lambda r: ((r.integers(0, 40, (12, 10)).astype(np.int32),
                     (r.random(40) * (r.random(40) < 0.7)).astype(F32),
                     (r.random(40) * (r.random(40) < 0.7)).astype(F32)), {}), atol=1e-6),
    # centre likelihood: the JAX side differences an integral image whose entries reach ~400 (780
    # values <= 1), so float32 cancellation costs ~400 * 6e-8 = 2.4e-5 before the division by the
    # box area (>= 30 px); 1e-5 covers the quotient.
    Case("features.histogram", "center_likelihood",
         lambda r: ((r.random((30, 26)).astype(F32), np.array([9.3, 6.6], F32), (11, 9)), {}), atol=1e-5,
         static=("delta_hw",)),
    Case("features.histogram", "center_likelihood",  # box larger than the patch: clipped boxes
         lambda r: ((r.random((14, 12)).astype(F32), np.array([17.2, 12.5], F32), (9, 7)), {}), atol=1e-5,
         static=("delta_hw",), tag="clipped"),
    # --- translation features. grey: 3-term dot product of values <= 255 (float32 ulp 1.5e-5 there).
    Case("features.translation", "grey", lambda r: ((_integer_patch(r, 10, 12),), {}), atol=1e-4),
    Case("features.translation", "cell_mean", lambda r: ((r.uniform(0, 255, (18, 14)).astype(F32), 4), {}),
         atol=1e-4, static=("cell_size",)),  # means of 16 values <= 255
    # FHOG channels (<= ~0.5): tests/core/test_fhog.py measured ~7e-7 float32 error, bound 1e-5;
    # the grey channel is a mean / 255, error ~1e-7.
    Case("features.translation", "translation_features", lambda r: ((_integer_patch(r, 32, 24), 4), {}),
         atol=1e-5, static=("cell_size",)),
    Case("features.translation", "scale_sample_features", lambda r: ((_integer_patch(r, 16, 16), 4), {}),
         atol=1e-5, static=("cell_size",)),
    # --- scale filter
    Case("scale", "scale_exponents", lambda r: ((33,), {}), atol=0, static=("num_scales",)),
    Case("scale", "scale_factors", lambda r: ((33, 1.02), {}), atol=0, rtol=1e-6,  # float32 pow, ~1 ulp
         static=("num_scales", "scale_step")),
    Case("scale", "scale_window", lambda r: ((33,), {}), atol=1e-6, static=("num_scales",)),
    Case("scale", "scale_labels_f", lambda r: ((33, 0.25), {}), atol=1e-5,  # |Y| <= sum y ~ 3.6
         static=("num_scales", "scale_sigma_factor")),
    # scale_sample_sizes: floor(17 * 1.013 * 1.05^k) etc. stay >= 0.01 px from an integer, so the floor is the
    # same on both sides (at an integer it is not: see test_scale_sample_sizes_on_the_scale_lattice)
    Case("scale", "scale_sample_sizes",
         lambda r: ((np.array([17.0, 13.0], F32), F32(1.013), rscale.scale_factors(5, 1.05).astype(F32)), {}), atol=0),
    # scale_samples: the patches are bilinear (not integer-valued); their float32 error (~3e-5
    # grey levels) passes through FHOG's normalised gradients as ~1e-6 on features <= 0.5. The sizes are
    # those of the scale_sample_sizes case (and 17 * 0.93 * 1.05^k, 13 * 0.93 * 1.05^k: >= 0.03 px off).
    Case("scale", "scale_samples",
         lambda r: ((*_scale_setup(taps=1, model_hw=(12, 12)), _frame(r, 40, 50), np.array([19.3, 24.6], F32),
                     np.array([17.0, 13.0], F32), F32(1.013), np.array([40.0, 50.0], F32)), {}),
         atol=1e-4, static=("config", "geometry")),
    Case("scale", "scale_samples",  # taps 2, region leaving a padded canvas
         lambda r: ((*_scale_setup(taps=2, model_hw=(12, 16)), _frame(r, 40, 50), np.array([3.3, 30.6], F32),
                     np.array([17.0, 13.0], F32), F32(0.93), np.array([36.0, 45.0], F32)), {}),
         atol=1e-4, static=("config", "geometry"), tag="taps2-valid_hw"),
    # scale train: |X|^2 summed over 40 rows of unit normals ~ 40 * 33: rtol 1e-5 (float32 sums)
    Case("scale", "train",
         lambda r: ((r.normal(size=(40, 33)).astype(F32), rscale.scale_labels_f(33, 0.25).astype(np.complex64)), {}),
         atol=1e-4, rtol=1e-5),
    Case("scale", "update", lambda r: ((_complex(r, 6, 17), r.random(17).astype(F32), _complex(r, 6, 17),
                                        r.random(17).astype(F32), 0.025), {}), atol=1e-6),
    Case("scale", "detect", lambda r: (_trained_scale(r, 40, 33) + (1e-3,), {}), atol=1e-5, jit=True),  # O(1)
    # --- tracker helpers: sums of a few integers and halves, exact in float32
    Case("tracker", "box_to_center", lambda r: ((np.array([10.3, 20.6, 31.0, 17.0], F32),), {}), atol=1e-5),
    Case("tracker", "center_to_box", lambda r: ((np.array([29.1, 25.8], F32), np.array([17.0, 31.0], F32)), {}),
         atol=1e-5),
    Case("tracker", "areas", lambda r: ((np.array([30.0, 24.0], F32), np.array([120.0, 160.0], F32), 0.2), {}),
         atol=0, static=("inner_padding",)),
    Case("tracker", "template_ano_rate",  # float32 exp of an argument <= 34: relative error ~1e-6
         lambda r: ((F32(0.62), (0.04, 0.1, -45.0, 0.75)), {}), atol=0, rtol=1e-5, static=("gammas",)),
    Case("tracker", "mfo_static",  # host-side: the same static MFOStatic
         lambda r: ((configs.staple(mfo_num_moths=7, mfo_num_iters=5, mfo_pheromone=True),), {}), atol=0,
         host=True),
    Case("tracker", "areas",  # background clamped by a narrow frame
         lambda r: ((np.array([41.0, 24.0], F32), np.array([60.0, 160.0], F32), 0.2), {}), atol=0,
         static=("inner_padding",), tag="clamped"),
    Case("tracker", "areas",  # search_padding 2.5: bg = round(t + 2.5 avg_dim) = (98, 92) px, made t's parity
         lambda r: ((np.array([30.0, 24.0], F32), np.array([120.0, 160.0], F32), 0.2, 2.5), {}), atol=0,
         static=("inner_padding", "search_padding"), tag="padding"),
    # --- the degenerate-frame test: a bool, exact. The grey-level std is far from the 2.0 floor in
    # every case (float32 vs float64 std differ by ~1e-5 grey levels): ~74 (uniform noise), ~0.3
    # (constant 40 + sensor noise of std 0.5, averaged over 3 channels), 0 (black), 3.5 (a faint texture)
    Case("tracker", "patch_has_texture", lambda r: ((_integer_patch(r, 20, 24), 2.0), {}), atol=0, tag="textured"),
    Case("tracker", "patch_has_texture", lambda r: ((_flat_patch(r, 20, 24, 40.0, 0.5), 2.0), {}), atol=0,
         tag="flat-noisy"),
    Case("tracker", "patch_has_texture", lambda r: ((np.zeros((20, 24, 3), F32), 2.0), {}), atol=0, tag="black"),
    Case("tracker", "patch_has_texture", lambda r: ((_flat_patch(r, 20, 24, 128.0, 6.0), 2.0), {}), atol=0,
         tag="faint"),
    # the re-detection gate: all four (reliable, usable) pairs at once (the JAX side is elementwise, as
    # jaxstaple.batch uses it on a batch of Located)
    Case("tracker", "wants_redetection",
         lambda r: ((_dummy(rtracker.Located, reliable=np.array([True, True, False, False]),
                            usable=np.array([True, False, True, False])),), {}), atol=0),
    # the search prior: a few float32 operations on positions <= 160 px (ulp 1.5e-5); growth 1 + 0.05 k
    Case("tracker", "search_prior",   # the paper's P_{t-1} + v (P_{t-1} - P_{t-2})
         lambda r: ((configs.ours(mfo_velocity_factor=0.8), _prior_state(r, 3)), {}), atol=1e-4,
         static=("config",), tag="velocity"),
    Case("tracker", "search_prior",   # anchor + velocity * 4 frames lost, sigma x 1.2
         lambda r: ((configs.ours(redetect_motion_prior=True), _prior_state(r, 3)), {}), atol=1e-4,
         static=("config",), tag="motion-prior"),
    Case("tracker", "search_prior",   # 51 frames lost: coasting capped at 30, growth at 2, clipped to the frame
         lambda r: ((configs.ours(redetect_motion_prior=True), _prior_state(r, 50, anchor_center_yx=(100.2, 20.6),
                                                                             anchor_velocity_yx=(1.37, -2.21))), {}),
         atol=1e-4, static=("config",), tag="motion-prior-capped"),
    # the motion search centre (`motion_search`): the same few float32 operations on positions <= 160 px as the prior
    Case("tracker", "search_center",   # off: the last centre, as Staple
         lambda r: ((configs.ours(), _prior_state(r, 0)), {}), atol=0, static=("config",), tag="off"),
    Case("tracker", "search_center",   # centre + 0.7 * velocity
         lambda r: ((configs.ours(motion_search=True, search_velocity_gain=0.7), _prior_state(r, 0)), {}),
         atol=1e-4, static=("config",), tag="gain"),
    Case("tracker", "search_center",   # a velocity that leaves the frame is clipped to its edge
         lambda r: ((configs.ours(motion_search=True), _prior_state(r, 0, anchor_velocity_yx=(70.0, -90.0))), {}),
         atol=1e-4, static=("config",), tag="clipped"),
    # the motion-consistent acceptance: prediction (60.3, 71.8) + 4 * (1.37, -2.21) = (65.78, 62.96),
    # growth 1.2, radius r * 1.2 * sqrt(20 * 30) = 29.4 r px; the centres lie 5.2 and 34.9 px from it (>= 5 px off
    # every circle tried), far
    # beyond float32 rounding (a comparison: exact)
    *(Case("tracker", "motion_consistent",
           lambda r, c=c, rad=rad: ((configs.ours(redetect_motion_gate=True, redetect_motion_radius=rad),
                                     _prior_state(r, 3), np.array(c, F32), np.array([20.0, 30.0], F32)), {}),
           atol=0, static=("config",), tag=tag)
      for c, rad, tag in (((70.0, 60.0), 1.0, "near"), ((100.0, 70.0), 1.0, "far"), ((100.0, 70.0), 1.5, "wide"))),
    Case("tracker", "motion_consistent",   # off: every jump is consistent
         lambda r: ((configs.ours(), _prior_state(r, 3), np.array([500.0, 0.0], F32), np.array([20.0, 30.0], F32)),
                    {}), atol=0, static=("config",), tag="off"),
    # --- the per-model updates of `finish` (scale_search, update_scale_filter, update_template: end to end)
    # target_sizes: areas are integers (exact); the factor is one float32 division
    Case("tracker", "target_sizes",
         lambda r: ((_SIZES_CONFIG, fixed_geometry(_SIZES_CONFIG), np.array([30.0, 24.0], F32), F32(1.0404),
                     np.array([120.0, 160.0], F32)), {}), atol=1e-6, static=("config", "geometry")),
    Case("tracker", "target_sizes",   # the config's search_padding reaches the areas
         lambda r: ((_PADDED_CONFIG, fixed_geometry(_PADDED_CONFIG), np.array([30.0, 24.0], F32), F32(1.0404),
                     np.array([120.0, 160.0], F32)), {}), atol=1e-6, static=("config", "geometry"), tag="padding"),
    Case("tracker", "update_cf",   # dcf.train + dcf.update: their tolerances
         lambda r: ((configs.staple(), *_cf_state(r), F32(0.1)), {}), atol=1e-5, rtol=1e-5, static=("config",)),
    Case("tracker", "update_histograms",   # bins of k / n blended at lr 0.02: float32 ulp of values <= 0.04
         lambda r: ((_SIZES_CONFIG, fixed_geometry(_SIZES_CONFIG), *_histogram_state(r), F32(0.5)), {}), atol=1e-7,
         static=("config", "geometry")),
    # the motion prior: a few float32 operations on positions <= 160 px; the run is an integer
    Case("tracker", "update_motion_prior", lambda r: _motion_case(True, False), atol=1e-4, static=("config",),
         tag="reliable"),
    Case("tracker", "update_motion_prior", lambda r: _motion_case(False, False), atol=1e-4, static=("config",),
         tag="lost"),
    Case("tracker", "update_motion_prior", lambda r: _motion_case(False, True), atol=1e-4, static=("config",),
         tag="redetected"),
    # consistent_learning: booleans, exact
    Case("tracker", "learns_normally", lambda r: _learning_case(True, 40.0), atol=0, static=("config",),
         tag="reliable"),
    Case("tracker", "learns_normally", lambda r: _learning_case(False, 9.0), atol=0, static=("config",),
         tag="steady"),
    Case("tracker", "learns_normally", lambda r: _learning_case(False, 4.0), atol=0, static=("config",),
         tag="not_steady"),
    Case("tracker", "learns_normally", lambda r: _learning_case(False, 9.0, accepted=True), atol=0,
         static=("config",), tag="jumped"),
    Case("tracker", "learns_normally", lambda r: _learning_case(False, 9.0, usable=False), atol=0,
         static=("config",), tag="unusable"),
    Case("tracker", "learns_normally", lambda r: _learning_case(False, 9.0, switch=False), atol=0,
         static=("config",), tag="off"),
]
_CASE_IDS = [c.id for c in CASES]


def _pair(case: Case):
    return (getattr(importlib.import_module(f"jaxstaple.core.{case.module}"), case.name),
            getattr(importlib.import_module(f"jaxstaple.reference.{case.module}"), case.name))


def _jit(fn, static):
    return jax.jit(fn, static_argnames=static)


def _to_jax(value):
    return jnp.asarray(value) if isinstance(value, (np.ndarray, np.generic)) else value


def _leaves(out):
    return list(out) if isinstance(out, tuple) else [out]


def _assert_close(got, want, case: Case, what: str):
    got, want = _leaves(got), _leaves(want)
    assert len(got) == len(want), f"{case.id}: {len(got)} outputs vs {len(want)}"
    for k, (g, w) in enumerate(zip(got, want)):
        if dataclasses.is_dataclass(w):   # static host-side values (MFOStatic) compare exactly
            assert g == w, f"{case.id} output {k}: {g} vs {w}"
            continue
        g, w = np.asarray(g), np.asarray(w)
        assert g.shape == w.shape, f"{case.id} output {k}: shape {g.shape} vs {w.shape} ({what})"
        assert np.iscomplexobj(g) == np.iscomplexobj(w), f"{case.id} output {k}: real vs complex ({what})"
        np.testing.assert_allclose(g, w, atol=case.atol, rtol=case.rtol, err_msg=f"{case.id} output {k} ({what})")


@pytest.mark.parametrize("case", CASES, ids=_CASE_IDS)
def test_matches_twin(case):
    jax_fn, ref_fn = _pair(case)
    args, kwargs = case.make(np.random.default_rng(0))
    # jitted: one compile per case is cheaper than op-by-op dispatch of FHOG's many small ops
    fn = jax_fn if case.host else _jit(jax_fn, case.static)
    got = fn(*map(_to_jax, args), **{k: _to_jax(v) for k, v in kwargs.items()})
    want = ref_fn(*args, **kwargs)
    _assert_close(got, want, case, "JAX vs twin")


@pytest.mark.parametrize("case", [c for c in CASES if c.jit], ids=[c.id for c in CASES if c.jit])
def test_jit_equals_eager(case):
    jax_fn, _ = _pair(case)
    args, kwargs = case.make(np.random.default_rng(1))
    args, kwargs = list(map(_to_jax, args)), {k: _to_jax(v) for k, v in kwargs.items()}
    eager = jax_fn(*args, **kwargs)
    jitted = _jit(jax_fn, case.static)(*args, **kwargs)
    # Same float32 maths, but XLA fuses and contracts (a*b+c -> fma) differently under jit, so the
    # results differ by float32 rounding like the twin's do: the case's own tolerance applies.
    _assert_close(jitted, eager, case, "jit vs eager")


def test_case_table_covers_every_public_function():
    """Every array function of the twinned core modules has a parity case (init/step: end to end below)."""
    covered = {(c.module, c.name) for c in CASES}
    # step = locate + finish (no re-detection here); redetect_phase: tests/reference/test_parity_redetect.py;
    # mfo_draws: jax.random on one side, NumPy generators on the other by design (the twin is fed JAX's
    # draws end to end; both checked in tests/reference/test_parity_redetect.py::test_mfo_draws_both_sides)
    # the finish updates that read frames and filters (scale_search, update_scale_filter) or the template
    # (update_template, tests/reference/test_parity_redetect.py) run end to end, field by field of the state
    end_to_end = {("tracker", "init"), ("tracker", "step"), ("tracker", "locate"), ("tracker", "finish"),
                  ("tracker", "redetect_phase"), ("tracker", "mfo_draws"), ("tracker", "scale_search"),
                  ("tracker", "update_scale_filter"), ("tracker", "update_template"),
                  # the scale update's samples (finish, end to end; bit-identical columns: tests/batch/test_lane_cost.py)
                  ("tracker", "scale_training_samples"), ("tracker", "all_training_samples"),
                  ("scale", "sample_features")}
    for module in ("subwindow", "dcf", "scale", "tracker", "features.histogram", "features.translation"):
        mod = importlib.import_module(f"jaxstaple.core.{module}")
        for name in mod.__all__:
            if isinstance(getattr(mod, name), type):   # state NamedTuples: compared field by field below
                continue
            assert (module, name) in covered | end_to_end, f"no parity case for {module}.{name}"


@pytest.mark.parametrize("impl", ["jax", "twin"])
def test_scale_sample_sizes_on_the_scale_lattice(impl):
    """The scale sample whose relative factor cancels the current scale factor has the current target size,
    at every scale factor the tracker can reach (scale_step ** integer)."""
    module = importlib.import_module("jaxstaple.core.scale" if impl == "jax" else "jaxstaple.reference.scale")
    sizes = jax.jit(module.scale_sample_sizes) if impl == "jax" else module.scale_sample_sizes
    base = np.array([30.0, 24.0], F32)
    factors = module.scale_factors(33, 1.02)
    for k in range(33):
        np.testing.assert_array_equal(np.asarray(sizes(base, factors[k], factors))[32 - k], base,
                                      err_msg=f"scale_factor index {k}")


# ------------------------------------------------------------------------------------------------
# End to end: the jitted JAX tracker against the twin tracker on a synthetic sequence.
#
# Staple's config on a small fixed geometry (64 x 64 patch: cheap compiles and a cheap twin), Staple's
# own 33 scales of step 1.02. The scale-sample sizes are floored with a 1e-3 guard on both sides (see
# test_scale_sample_sizes_on_the_scale_lattice), so the two precisions crop the same integer sizes. The
# translation path (CF, histograms, centre likelihood, merge, peak), the scale
# filter, the confidence history and every update are exercised as in Staple.
E2E_CONFIG = configs.staple(fixed_area=64.0**2)
E2E_FRAMES = 41   # 40 tracked frames
_IGNORED_FIELDS = ("key",)   # the twin's key split is compared bit-exactly in tests/reference/test_parity_redetect.py

# Per-field tolerances of the state after every frame, as (atol, rtol). Measured over 44 tracked frames:
# centre identical (both land on the same multiples of 1/factor); filters ~1e-6 relative to their
# largest entry, histograms ~2e-8: float32 rounding through FFTs, accumulated by the running averages.
# The bounds keep >= 10x headroom; a wrong bin, mask, window or learning rate moves them by >= 1e-3.
_STATE_TOL = {
    "center_yx": (1e-3, 0), "prev_center_yx": (1e-3, 0),      # px; float32 ulp at 160 px is 1.5e-5
    # scale factors are products/powers of 1.02 with exponents up to ~120: float32 pow and repeated
    # products carry ~exponent * 6e-8 relative error, so 2e-5 relative
    "base_target_hw": (0, 0), "scale_factor": (0, 2e-5),
    "min_scale_factor": (0, 2e-5), "max_scale_factor": (0, 2e-5),
    "norm_target_hw": (1e-4, 0),                               # target * 64 / bg in float32
    "cf_labels_f": (1e-5, 0),                                  # |Y| <= 2 pi sigma^2 ~ 2
    "cf_num_f": (1e-6, 0),                                     # entries <= 0.1, measured 1e-7
    "cf_den_f": (1e-5, 1e-5),                                  # entries <= 8, measured 3e-7
    "fg_hist": (1e-6, 0), "bg_hist": (1e-6, 0),                # bins <= 0.04, measured 2e-8
    "grey": (0, 0), "history_count": (0, 0), "frame_index": (0, 0),
    # entries <= 1.2. Bilinear crops of a noisy frame differ by up to ~1e-3 grey levels (position
    # rounding x 255/px steps), which FHOG's normalised gradients turn into up to ~2e-5 on features
    # <= 0.5 (measured 1e-6 on the main run, 1.7e-5 on the adaptive-fusion run, already at frame 0)
    # With Staple's 1.02 scale step the scale crops are many small non-integer resamplings; a feature on a
    # gradient-orientation bin edge then moves by up to ~2.7e-3 (measured, frame 20) on entries ~3, 0.1%.
    "scale_num_f": (5e-3, 0),
    "scale_den_f": (0, 1e-4),       # entries <= 160; with 1.02 scales measured 2.6e-5 relative (frame 20)
    "w_pwp": (1e-7, 0), "apce_sum": (0, 1e-5), "fmax_sum": (0, 1e-5),  # float32 sums of 45 terms
    "template": (0, 0), "match_fitness": (0, 0),               # re-detection off: constants
    "frame_hw": (0, 0), "frame_hw_marker": (0, 0),
    # the reliable-frame anchor: a centre (as center_yx) and a running average of centre steps (px per
    # frame; float32 rounding of positions, ~1e-5); the unreliable-run counter follows R exactly
    "unreliable_run": (0, 0), "anchor_center_yx": (1e-3, 0), "anchor_velocity_yx": (1e-3, 0),
}
# StepOutput: the box is what users see (the brief: within 0.5 px); APCE / Fmax are maxima and
# ratios of float32 responses (relative error ~1e-6).
_OUTPUT_TOL = {
    "box_xywh": (0.5, 0), "center_yx": (0.5, 0), "reliable": (0, 0), "apce": (0, 1e-4), "fmax": (1e-5, 0),
    "w_pwp": (1e-7, 0), "redetected": (0, 0), "redetect_accepted": (0, 0), "mfo_fitness": (0, 0),
    "match_fitness": (0, 0), "scale_index": (0, 0), "response_peak": (1e-5, 0),
    "candidate_center_yx": (1e-3, 0), "usable": (0, 0),     # the translation step's centre, as the state's
}


def _sequence(seed, target_hw, num_frames):
    return synthetic.make_sequence(num_frames, (120, 160), target_hw, seed=seed, zoom_per_frame=1.004)


def _jitted(config):
    """(init, step, vmapped step), each jitted; compiles happen on first call."""
    geometry = fixed_geometry(config)
    return (jax.jit(functools.partial(tracker.init, config, geometry)),
            jax.jit(functools.partial(tracker.step, config, geometry)),
            jax.jit(jax.vmap(functools.partial(tracker.step, config, geometry))))


@pytest.fixture(scope="module")
def jax_tracker():
    """The E2E_CONFIG tracker, compiled once for the module."""
    return _jitted(E2E_CONFIG)


def _run_jax(init, step, seq):
    state = init(seq.frames[0], seq.boxes_xywh[0])
    states, outs = [jax.device_get(state)], []
    for frame in seq.frames[1:]:
        state, out = step(state, frame)
        states.append(jax.device_get(state))
        outs.append(jax.device_get(out))
    return states, outs


def _run_twin(seq, config=E2E_CONFIG):
    geometry = fixed_geometry(config)
    state = rtracker.init(config, geometry, seq.frames[0], seq.boxes_xywh[0])
    states, outs = [state], []
    for frame in seq.frames[1:]:
        state, out = rtracker.step(config, geometry, state, frame)
        states.append(state)
        outs.append(out)
    return states, outs


@pytest.fixture(scope="module")
def end_to_end(jax_tracker):
    seq = _sequence(1, (30, 24), E2E_FRAMES)
    return seq, _run_jax(*jax_tracker[:2], seq), _run_twin(seq)


def _compare(got, want, tolerances, what):
    assert got._fields == want._fields
    for field in got._fields:
        if field in _IGNORED_FIELDS:
            continue
        g, w = np.asarray(getattr(got, field)), np.asarray(getattr(want, field))
        assert g.shape == w.shape, f"{what}: {field} shape {g.shape} vs {w.shape}"
        atol, rtol = tolerances[field]
        np.testing.assert_allclose(g, w, atol=atol, rtol=rtol, equal_nan=True, err_msg=f"{what}: {field}")


@pytest.mark.e2e
def test_end_to_end_boxes_and_outputs(end_to_end):
    seq, (_, jax_outs), (_, twin_outs) = end_to_end
    assert len(jax_outs) == len(twin_outs) == E2E_FRAMES - 1
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        _compare(got, want, _OUTPUT_TOL, f"frame {t} output")
    # the run must be a real track, not two trackers agreeing on a lost target
    errors = [np.abs(np.asarray(o.center_yx) - (b[[1, 0]] + b[[3, 2]] / 2 - 0.5)).max()
              for o, b in zip(jax_outs, seq.boxes_xywh[1:])]
    assert max(errors) < 8.0, max(errors)


@pytest.mark.e2e
def test_end_to_end_states(end_to_end):
    _, (jax_states, _), (twin_states, _) = end_to_end
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        _compare(got, want, _STATE_TOL, f"state after frame {t}")


# Frames without texture (skip_degenerate_frames, on in every preset): a black frame, then two white ones,
# in a short sequence through the same compiled E2E_CONFIG tracker. On them `locate` reports usable =
# R = False and `finish` keeps the whole state but frame_index and key, and shows the old box; tracking
# then goes on from the old position. Same tolerances as the main run (nothing else differs).
DEGENERATE_FRAMES = {6: 0, 11: 255, 12: 255}   # frame index -> constant grey value


@pytest.fixture(scope="module")
def degenerate_end_to_end(jax_tracker):
    seq = _sequence(5, (28, 26), 16)
    for t, value in DEGENERATE_FRAMES.items():
        seq = synthetic.blank_frames(seq, (t,), value)
    return seq, _run_jax(*jax_tracker[:2], seq), _run_twin(seq)


@pytest.mark.e2e
def test_end_to_end_degenerate_frames(degenerate_end_to_end):
    seq, (jax_states, jax_outs), (twin_states, twin_outs) = degenerate_end_to_end
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        _compare(got, want, _OUTPUT_TOL, f"frame {t} output")
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        _compare(got, want, _STATE_TOL, f"state after frame {t}")
    # non-vacuous: exactly the constant frames are unusable, and on them the twin froze its state and box
    usable = [bool(o.usable) for o in twin_outs]
    assert usable == [t not in DEGENERATE_FRAMES for t in range(1, len(seq.frames))], usable
    for t in DEGENERATE_FRAMES:
        out, before, after = twin_outs[t - 1], twin_states[t - 1], twin_states[t]
        assert not bool(out.reliable) and int(out.scale_index) == E2E_CONFIG.num_scales // 2
        for field in before._fields:
            if field not in ("frame_index", "key"):
                np.testing.assert_array_equal(getattr(after, field), getattr(before, field),
                                              err_msg=f"twin {field} changed on constant frame {t}")
        assert int(after.frame_index) == t
        last_seen = max(k for k in range(t) if k not in DEGENERATE_FRAMES)
        np.testing.assert_array_equal(out.box_xywh, twin_outs[last_seen - 1].box_xywh)
    # and the track goes on after them (the target moves ~2 px per frame, within the search window)
    errors = [np.abs(np.asarray(o.center_yx) - (b[[1, 0]] + b[[3, 2]] / 2 - 0.5)).max()
              for t, (o, b) in enumerate(zip(jax_outs, seq.boxes_xywh[1:]), start=1) if t not in DEGENERATE_FRAMES]
    assert max(errors) < 8.0, max(errors)


@pytest.mark.e2e
def test_end_to_end_adaptive_fusion_and_slow_updates():
    """The paper's branches that the twin covers: adaptive fusion weights (method.md §3) and slowed learning
    while R = 0. Thresholds of 1 make R = 0 whenever APCE or Fmax falls below its running mean, so
    both R values occur; tolerances as above (the weight is a float32 running average, ~1e-7).
    `fusion_weight_bounds` caps the weight at 0.312: unclipped it climbs from 0.3 to ~0.35 over these
    frames (0.309, 0.306, then 0.315 on frame 3: >= 3e-3 from the cap), so the first updates pass
    through and the later ones are clipped."""
    cap = 0.312
    config = dataclasses.replace(E2E_CONFIG, adaptive_fusion=True, unreliable_update="slow",
                                 lambda_apce=1.0, lambda_f=1.0, fusion_weight_bounds=(0.1, cap))
    seq = _sequence(3, (26, 28), 10)
    init, step, _ = _jitted(config)
    (jax_states, jax_outs), (twin_states, twin_outs) = _run_jax(init, step, seq), _run_twin(seq, config)
    reliable = [bool(o.reliable) for o in twin_outs]
    assert any(reliable) and not all(reliable), reliable
    weights = [float(s.w_pwp) for s in twin_states[1:]]
    assert max(weights[:2]) < cap and weights[-1] == cap, weights
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        _compare(got, want, {**_OUTPUT_TOL, "w_pwp": (1e-6, 0)}, f"frame {t} output")
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        _compare(got, want, {**_STATE_TOL, "w_pwp": (1e-6, 0)}, f"state after frame {t}")


@pytest.mark.e2e
def test_end_to_end_consistent_learning():
    """consistent_learning end to end on the slow-update run's sequence: R at thresholds of 1, the
    learning ratios 0.65 / 0.65. The twin's frames (measured, APCE / Fmax over their means): R = 0 at
    0.57 / 0.75 learns slowly, R = 0 at 0.91 / 0.91, 0.73 / 0.81 and 0.70 / 0.74 at the full rate, each ratio
    >= 0.05 from 0.65; the JAX run must take the same decision on every frame (its outputs and states agree
    to the tolerances above), and differ from the switch off (the learning changed the filters)."""
    config = dataclasses.replace(E2E_CONFIG, adaptive_fusion=True, unreliable_update="slow", lambda_apce=1.0,
                                 lambda_f=1.0, consistent_learning=True, learn_lambda_apce=0.65, learn_lambda_f=0.65)
    seq = _sequence(3, (26, 28), 10)
    init, step, _ = _jitted(config)
    (jax_states, jax_outs), (twin_states, twin_outs) = _run_jax(init, step, seq), _run_twin(seq, config)
    geometry = fixed_geometry(config)
    kinds = []
    for t in range(1, len(seq.frames)):
        located = rtracker.locate(config, geometry, twin_states[t - 1], seq.frames[t])
        kinds.append("R" if located.reliable else "L" if rtracker.learns_normally(config, twin_states[t - 1], located)
                     else "s")
    assert "L" in kinds and "s" in kinds, kinds
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        _compare(got, want, {**_OUTPUT_TOL, "w_pwp": (1e-6, 0)}, f"frame {t} output")
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        _compare(got, want, {**_STATE_TOL, "w_pwp": (1e-6, 0)}, f"state after frame {t}")
    off_states, _ = _run_twin(seq, dataclasses.replace(config, consistent_learning=False))
    assert not np.allclose(off_states[-1].cf_den_f, twin_states[-1].cf_den_f, rtol=1e-4)


@pytest.mark.e2e
def test_end_to_end_search_padding():
    """search_padding 2 (a background area 3x the target) end to end against the twin: the padded areas reach
    the crops, the histograms' masks and the scale update alike (the tolerances above), and the areas really
    are the padded ones (bg - t = 2 avg_dim per axis, to Staple's rounding and parity)."""
    config = dataclasses.replace(E2E_CONFIG, search_padding=2.0)
    seq = _sequence(3, (26, 28), 10)
    init, step, _ = _jitted(config)
    (jax_states, jax_outs), (twin_states, twin_outs) = _run_jax(init, step, seq), _run_twin(seq, config)
    for t, (got, want) in enumerate(zip(jax_outs, twin_outs), start=1):
        _compare(got, want, _OUTPUT_TOL, f"frame {t} output")
    for t, (got, want) in enumerate(zip(jax_states, twin_states)):
        _compare(got, want, _STATE_TOL, f"state after frame {t}")
    target = np.asarray(twin_states[0].base_target_hw)
    bg, _ = rtracker.areas(target, np.array([120.0, 160.0]), config.inner_padding, config.search_padding)
    assert np.all(np.abs(bg - target - 2.0 * target.mean()) <= 1.5), (bg, target)


def test_end_to_end_static_config_and_traced_params():
    """The split form on both sides: the JAX tracker jitted on the StaticConfig with the numbers as a traced
    TrackerParams argument, the twin given (StaticConfig, TrackerParams) as well (it then computes with the
    float32 numbers as Python floats); the adaptive-fusion run above, same tolerances."""
    config = dataclasses.replace(E2E_CONFIG, adaptive_fusion=True, unreliable_update="slow",
                                 lambda_apce=1.0, lambda_f=1.0, fusion_weight_bounds=(0.1, 0.312))
    static, params, geometry = config.static(), config.params(), fixed_geometry(config)
    seq = _sequence(3, (26, 28), 6)
    init = jax.jit(lambda f, b, p: tracker.init(static, geometry, f, b, params=p))
    step = jax.jit(lambda s, f, p: tracker.step(static, geometry, s, f, params=p))
    state, twin = init(seq.frames[0], seq.boxes_xywh[0], params), rtracker.init(
        static, geometry, seq.frames[0], seq.boxes_xywh[0], params=params)
    _compare(jax.device_get(state), twin, {**_STATE_TOL, "w_pwp": (1e-6, 0)}, "state after frame 0")
    for t, frame in enumerate(seq.frames[1:], start=1):
        state, out = step(state, frame, params)
        twin, twin_out = rtracker.step(static, geometry, twin, frame, params=params)
        _compare(jax.device_get(out), twin_out, {**_OUTPUT_TOL, "w_pwp": (1e-6, 0)}, f"frame {t} output")
        _compare(jax.device_get(state), twin, {**_STATE_TOL, "w_pwp": (1e-6, 0)}, f"state after frame {t}")
    with pytest.raises(TypeError, match="pass params="):
        rtracker.init(static, geometry, seq.frames[0], seq.boxes_xywh[0])


def test_vmap_step_equals_loop():
    """Two different sequences (boxes, content) stacked on a batch axis step like each one alone. Batching
    does not depend on the frame size or the numbers: the API's Tracker of the small fixed geometry on
    tests/api's frame size, whose init, step and vmapped step tests/api/test_api.py compiles too (the
    session's JAX cache reads them back), instead of programs of their own."""
    trk = js.make_tracker(configs.staple(**SMALL_64_FIXED))
    init, step, batched_step = trk.init, trk.step, jax.jit(jax.vmap(trk.step))
    seqs = [synthetic.make_sequence(4, SYNTHETIC_FRAME_HW, target_hw, seed=seed, zoom_per_frame=1.004)
            for seed, target_hw in ((1, (30, 24)), (2, (22, 34)))]
    singles = [_run_jax(init, step, s) for s in seqs]
    state = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[init(s.frames[0], s.boxes_xywh[0]) for s in seqs])
    for t in range(1, 4):
        state, out = batched_step(state, jnp.stack([s.frames[t] for s in seqs]))
        for b, (states, outs) in enumerate(singles):
            lane = jax.tree_util.tree_map(lambda x: np.asarray(x)[b], (state, out))
            # Same float32 maths; batching may only reorder XLA's reductions, so states agree to
            # float32 rounding (filters ~1e-7 of their scale) and every discrete choice is the same.
            for got, want in zip(lane, (states[t], outs[t - 1])):
                for field in got._fields:
                    g, w = np.asarray(getattr(got, field)), np.asarray(getattr(want, field))
                    scale_ = max(float(np.max(np.abs(w))), 1.0) if w.size and w.dtype.kind in "fc" else 1.0
                    np.testing.assert_allclose(g, w, atol=1e-5 * scale_, rtol=0, equal_nan=True,
                                               err_msg=f"frame {t} lane {b}: {field}")
