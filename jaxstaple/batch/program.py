"""The batched program: B lanes advanced by ONE jitted `advance` call (the only code with a batch axis).

`advance_fn(config, geometry, canvas_hw, batch_size, shard)` returns the jitted function, called as
`advance(state, LaneInputs(...), color_table, params)`; the lane feeds (`jaxstaple.batch.feeds`) call it.
Everything below `jaxstaple.core` is written for one sequence; here `jax.vmap` adds the leading axis B:

  - lanes flagged `reset` start a new sequence on this frame: `jax.vmap(tracker.init)` runs inside
    `lax.cond(jnp.any(reset), ...)`, so the init is computed only on calls where some lane needs it,
    and its result is taken per lane with `jnp.where(reset, ...)`;
  - the other `active` lanes take the vmapped step (`tracker.locate`, `redetect_phase`, `finish`,
    with the re-detection's `lax.cond` lifted out of the vmap: it runs when any stepping lane is
    unreliable, and only those lanes take its result); inactive lanes (nothing left to run) keep
    their state (the step is computed for them too, on an empty frame, and thrown away).

Crops (`crop_hw`, docs/batch.md): the crop program takes each lane's crop of its frame (uint8[B, Hc, Wc, 3]
and the crops' origins, `LaneInputs.origins`) instead of the whole canvas, and returns where each lane's next call reads
(`crops.read_region`), so the host cuts the next crops without another transfer.

Its static arguments are (config.static(), geometry, canvas_hw, batch_size, sharding[, crop_hw]); the config's
numbers (`TrackerParams`) are a traced argument with a leading axis B, one row per lane, so configs
that differ only in numbers share one program.

Sharding (`shard=True`): the batch axis is split over all local devices with a `NamedSharding` over
a one-axis `Mesh(devices, ('batch',))`; B must be a multiple of the device count. Every leaf of the
state, the frames and the outputs is sharded on its leading axis (the Color Names table is
replicated); the `jnp.any(...)` predicates of the two conds are the only cross-device reductions.
"""
from __future__ import annotations

import collections
import functools
from typing import NamedTuple, cast

import jax
import jax.numpy as jnp
import numpy as np

from ..core import tracker as _tracker
from ..core.config import StapleConfig, StaticConfig, TrackerParams
from ..core.crops import Crop, read_region
from ..core.geometry import Geometry

__all__ = ["LaneInputs", "advance_fn", "empty_state", "default_key", "num_traces", "forget_programs", "lane_params",
           "default_params", "color_table", "static_config", "lane_sharding", "BATCH_AXIS", "Config"]

BATCH_AXIS = "batch"

_TRACES: collections.Counter = collections.Counter()


Config = StapleConfig | StaticConfig


class LaneInputs(NamedTuple):
    """The per-lane inputs of one `advance` call, B lanes (host or device arrays).

    frames: uint8[B, H, W, 3] each lane's frame padded into the canvas (H, W = canvas_hw), or with the crop
      program its crop uint8[B, Hc, Wc, 3]; frame_hw: f32[B, 2] real frame sizes; init_box_xywh: f32[B, 4];
    keys: u32[B, 2] raw PRNG keys; reset: bool[B] lanes starting a sequence on this frame; active: bool[B]
    lanes tracking; origins: i32[B, 2] where each crop sits in its frame (the crop program only; None)."""

    frames: np.ndarray
    frame_hw: np.ndarray
    init_box_xywh: np.ndarray
    keys: np.ndarray
    reset: np.ndarray
    active: np.ndarray
    origins: np.ndarray | None = None


def static_config(config: Config) -> StaticConfig:
    """The static part of a config (a StaticConfig as it is)."""
    return config.static() if isinstance(config, StapleConfig) else config


def num_traces(config: Config, geometry: Geometry, canvas_hw, batch_size: int, shard: bool = False,
               crop_hw=None) -> int:
    """How many times the `advance` program for these static arguments has been traced (= compiled).
    Configs that differ only in numbers (the same `config.static()`) share the count and the program."""
    return _TRACES[_static_key(static_config(config), geometry, canvas_hw, batch_size, shard, crop_hw)]


def forget_programs() -> None:
    """Drop every lane program of this process and its trace count: the next `advance_fn` traces anew (with
    JAX's persistent compilation cache on, its backend compile is read back). For code that counts traces
    from zero (tests) and for a long-lived process that wants the programs' memory back."""
    _program.cache_clear()
    _TRACES.clear()


def _hw(hw):
    return None if hw is None else (int(hw[0]), int(hw[1]))


def _static_key(config: StaticConfig, geometry, canvas_hw, batch_size, shard, crop_hw):
    return config, geometry, _hw(canvas_hw), int(batch_size), bool(shard), _hw(crop_hw)


def lane_params(params_per_lane) -> TrackerParams:
    """Stack B TrackerParams (host values) into one with leading axis B, as `advance` takes them."""
    return jax.tree.map(lambda *rows: np.stack([np.asarray(r) for r in rows]), *params_per_lane)


def default_params() -> TrackerParams:
    """Placeholder numbers (StapleConfig's defaults) for lanes that track nothing."""
    return StapleConfig().params()


def _lane_select(mask, new, old):
    """Per-lane choice between two batched pytrees: lane b takes `new` where mask[b] (bool[B])."""
    def pick(a, b):
        return jnp.where(mask.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)
    return jax.tree.map(pick, new, old)


def lane_sharding(batch_size: int) -> jax.sharding.NamedSharding:
    """The sharding of a lane-axis array of `batch_size` lanes over every local device (ValueError when
    they do not divide it)."""
    devices = jax.local_devices()
    if batch_size % len(devices):
        raise ValueError(f"shard=True splits the batch over {len(devices)} local devices: batch_size "
                         f"{batch_size} must be a multiple of {len(devices)}")
    mesh = jax.sharding.Mesh(np.array(devices), (BATCH_AXIS,))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BATCH_AXIS))


def _batched_step(config: StaticConfig, geometry: Geometry, state, frames, color_table, stepping, params):
    """`tracker.step` for B lanes: vmapped locate, re-detection, finish, with the re-detection gate
    lifted out of the vmap. Alone, `step` runs `redetect_phase` under `lax.cond(reliable, ...)`; under
    `vmap` that cond would become a select and run the (costly) MFO search on every frame. Here it runs
    under `lax.cond(any lane that steps is unreliable)` and each lane takes its result only when it
    was unreliable, so every lane gets exactly what `step` gives it. stepping: bool[B].
    B = 1 runs `tracker.step` itself, unbatched, so its conds (re-detection, the DSST sample reuse)
    stay real branches instead of selects (measured faster; how `--procs` workers run). A lane that
    is not stepping may then run MFO on its throw-away frame: a cost, never a result.
    params: TrackerParams with leading axis B (each lane's numbers)."""
    if jax.tree.leaves(frames)[0].shape[0] == 1:      # frames: uint8[B, H, W, 3] or a Crop of such
        lane, lane_f, lane_p = jax.tree.map(lambda x: x[0], (state, frames, params))
        return jax.tree.map(lambda x: x[None], _tracker.step(config, geometry, lane, lane_f, color_table,
                                                             params=lane_p))
    located = jax.vmap(lambda s, f, p: _tracker.locate(config, geometry, s, f, p))(state, frames, params)
    if config.redetection:
        need = stepping & _tracker.wants_redetection(located)

        def redetect(loc):
            found = jax.vmap(lambda s, f, l, p: _tracker.redetect_phase(config, geometry, s, f, l, color_table,
                                                                        params=p))(state, frames, loc, params)
            return _lane_select(need, found, loc)
        located = jax.lax.cond(jnp.any(need), redetect, lambda loc: loc, located)
    if not config.scale_adaptation:
        return jax.vmap(lambda s, f, l, p: _tracker.finish(config, geometry, s, f, l, color_table, p))(
            state, frames, located, params)
    # The scale update trains on samples at the new scale. Alone, `update_scale_filter` picks how under
    # `lax.cond` (the search's samples, the search's with the few new sizes, or all S extracted anew); under
    # vmap those conds would be selects and every lane would extract all S every frame. Here every lane
    # takes `scale_training_samples` (the search's columns, at most 2 sizes extracted) and the full
    # extraction runs under `lax.cond(any stepping lane needs it)`, taken by those lanes only: each lane's
    # samples are the ones its `update_scale_filter` would use, bit for bit.
    search = jax.vmap(lambda s, f, l, p: _tracker.scale_search(config, geometry, s, f, l, p))(
        state, frames, located, params)
    samples, complete = jax.vmap(
        lambda s, f, l, x, p: _tracker.scale_training_samples(config, geometry, s, f, l, x, p))(
        state, frames, located, search, params)
    need = stepping & ~complete

    def extract_all(current):
        every = jax.vmap(lambda s, f, l, x, p: _tracker.all_training_samples(config, geometry, s, f, l, x, p))(
            state, frames, located, search, params)
        return _lane_select(need, every, current)
    samples = jax.lax.cond(jnp.any(need), extract_all, lambda current: current, samples)
    return jax.vmap(lambda s, f, l, p, x, t: _tracker.finish(config, geometry, s, f, l, color_table, p, x, t))(
        state, frames, located, params, search, samples)


def _advance_lanes(config: StaticConfig, geometry: Geometry, state, inputs: LaneInputs, color_table, params,
                   marker_hw: tuple[int, int] | None = None):
    """One call of either program: the stepping lanes step, the reset lanes start their sequence (under
    `lax.cond(any reset)`). inputs.frames: canvas frames, or crops when inputs.origins is set (a `Crop` of
    each lane's frame); marker_hw (the crop program's canvas_hw): the started states record it as
    frame_hw_marker, not the crop's shape, so crop and canvas programs share states (canvas frames
    record their own shape, the canvas). Returns (state, StepOutput)."""
    # traced here: the fields are jax arrays (LaneInputs is typed as the host builds it)
    frames = inputs.frames if inputs.origins is None else Crop(cast(jax.Array, inputs.frames),
                                                               cast(jax.Array, inputs.origins))
    reset = inputs.reset
    stepping = inputs.active & ~reset
    stepped, out = _batched_step(config, geometry, state, frames, color_table, stepping, params)
    state = _lane_select(stepping, stepped, state)

    def start(s):
        fresh = jax.vmap(lambda f, b, k, hw, p: _tracker.init(config, geometry, f, b, k, hw, color_table, p))(
            frames, inputs.init_box_xywh, inputs.keys, inputs.frame_hw, params)
        if marker_hw is not None:
            fresh = fresh._replace(frame_hw_marker=jnp.zeros((reset.shape[0], 0) + tuple(marker_hw), jnp.float32))
        return _lane_select(reset, fresh, s)
    return jax.lax.cond(jnp.any(reset), start, lambda s: s, state), out


def _jit(advance, batch_size: int, shard: bool):
    """jax.jit of a program advance(state, inputs, color_table, params); with shard, the state, every
    input and the params are split over the devices on the lane axis, the Color Names table is replicated."""
    if not shard:
        return jax.jit(advance)
    lanes = lane_sharding(batch_size)
    replicated = jax.sharding.NamedSharding(lanes.mesh, jax.sharding.PartitionSpec())
    return jax.jit(advance, in_shardings=(lanes, lanes, replicated, lanes), out_shardings=lanes)


@functools.lru_cache(maxsize=32)
def _program(config: StaticConfig, geometry: Geometry, canvas_hw: tuple[int, int], batch_size: int, shard: bool,
             crop_hw: tuple[int, int] | None):
    """The jitted lane step of `advance_fn`, params required (cached: one program per static combination).
    With crop_hw each lane's frame is a `Crop(inputs.frames[b], inputs.origins[b])` of its canvas frame,
    and the lanes' next read regions come out with the state."""
    key = _static_key(config, geometry, canvas_hw, batch_size, shard, crop_hw)

    def advance(state, inputs: LaneInputs, color_table, params):
        _TRACES[key] += 1           # runs at trace time only: counts compilations
        if crop_hw is None:
            state, out = _advance_lanes(config, geometry, state, inputs, color_table, params)
            return state, out, None
        state, out = _advance_lanes(config, geometry, state, inputs, color_table, params, canvas_hw)
        lo, hi = jax.vmap(lambda s, p: read_region(config, geometry, s, p))(state, params)
        return state, out, jnp.stack([lo, hi], axis=1)
    return _jit(advance, batch_size, shard)


def advance_fn(config: Config, geometry: Geometry, canvas_hw: tuple[int, int], batch_size: int,
               shard: bool = False, crop_hw: tuple[int, int] | None = None):
    """The jitted lane step for these static arguments: one program per (config.static(), geometry,
    canvas_hw, batch_size, shard, crop_hw), shared by every config with the same static part.

    advance(state, inputs, color_table, params) -> (state, StepOutput, regions)
      state: TrackerState with leading axis B; inputs: a `LaneInputs` of B lanes;
      color_table: f32[32768, 11] Color Names table (not batched) or None when the config needs none;
      params: TrackerParams with leading axis B, every lane's numbers (`lane_params`). With a
        StapleConfig it may be left out: its own numbers in every lane; a StaticConfig needs it.
      regions: None without crop_hw.
    Only the reset lanes read frame_hw, init_box_xywh and keys. The StepOutput rows of reset and
    inactive lanes are meaningless.

    crop_hw=(Hc, Wc) gives the crop program, whose lanes carry crops of their frames instead:
      inputs.frames: uint8[B, Hc, Wc, 3], frames[b, i, j] = lane b's frame pixel origins[b] + (i, j);
      inputs.origins: i32[B, 2]; regions: i32[B, 2, 2], (lo_yx, hi_yx) inclusive frame-pixel bounds of
        what each lane's next call reads (`crops.read_region` of its new state): the host cuts the next
        crops from them.
      Exact when each crop holds its lane's reads (`crops.init_read_region` for a reset lane, the last call's
      region otherwise); crop_hw = canvas_hw with zero origins takes whole frames (the scheduler's fallback).
    The state is the canvas program's (frame_hw_marker records canvas_hw), so lanes move between the two.
    """
    program = _program(static_config(config), geometry, _hw(canvas_hw), int(batch_size), bool(shard), _hw(crop_hw))
    if not isinstance(config, StapleConfig):
        return program
    default = lane_params([config.params()] * int(batch_size))

    def advance(state, inputs: LaneInputs, color_table, params=None):
        return program(state, inputs, color_table, default if params is None else params)
    return advance


def empty_state(config: Config, geometry: Geometry, canvas_hw, batch_size: int) -> _tracker.TrackerState:
    """A TrackerState of zeros with leading axis B (host NumPy arrays: building it compiles nothing).
    Its values are never used: a lane is reset before it steps."""
    B, (H, W) = int(batch_size), canvas_hw
    config = static_config(config)
    table = color_table(config)
    table = None if table is None else jax.ShapeDtypeStruct(table.shape, table.dtype)
    params = jax.tree.map(lambda v: jax.ShapeDtypeStruct(v.shape, v.dtype), default_params())
    spec = jax.eval_shape(jax.vmap(lambda f, b, k, hw, t, p: _tracker.init(config, geometry, f, b, k, hw, t, p),
                                   in_axes=(0, 0, 0, 0, None, None)),
                          jax.ShapeDtypeStruct((B, H, W, 3), jnp.uint8), jax.ShapeDtypeStruct((B, 4), jnp.float32),
                          jax.ShapeDtypeStruct((B, 2), jnp.uint32), jax.ShapeDtypeStruct((B, 2), jnp.float32), table,
                          params)
    return jax.tree.map(lambda s: np.zeros(s.shape, s.dtype), spec)


def color_table(config: Config):
    """The Color Names table the config's template needs (as `api` loads it), or None."""
    from ..core.features.color_names import color_table_for
    return color_table_for(static_config(config))[0]


@functools.cache
def default_key(seed: int = 0) -> np.ndarray:
    """Raw PRNG key u32[2] of `jax.random.PRNGKey(seed)` (what `api.Tracker.init` uses by default)."""
    return np.asarray(jax.random.key_data(jax.random.PRNGKey(seed)), np.uint32)


