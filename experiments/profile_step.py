"""Where does one tracker step's time go? Every stage of `core.tracker.step`, jitted alone or traced.

    python experiments/profile_step.py [--trackers staple,ours] [--targets 40,100] [--batch 4,16]
                                       [--reps 60] [--frame-hw 720,1280] [--json OUT.json]
    python experiments/profile_step.py --trace [--trace-batch 1,4,16] [--steps 30] [--top N] ...

--trace (the profile recorded in docs/results.md): the whole jitted step (with --trace-batch B > 1 the
batch's own step over B lanes, `batch.program._batched_step`: vmapped phases, its conds on "any lane") run
under jax.profiler; every XLA:CPU kernel's time is read from the trace (median
duration x launches per step, / B), and attributed to the stage whose jax.named_scope it carries (the
stage functions are wrapped in scopes for this program only). Kernels run on XLA's two worker threads
and may overlap, so the stage sum can exceed the step's wall time; cond/while wrappers are left out
(their branches' kernels are counted). The sequence zooms 0.3%/frame so the scale changes on some frames.
Without --trace (below): each stage jitted on its own, which adds a dispatch and a materialised output
per stage.

On a synthetic 1280x720 sequence (frame 1, after init on frame 0) each stage below is jitted on its own
with the state, frame and stage inputs as arguments, and timed as the median of --reps calls (result
blocked on; rounds interleave the stages, so machine noise hits them alike). `step` is the whole jitted
step (what bench_speed.py runs), `sum` the sum of the stages; the gap is dispatch overhead of the
separate calls (~10-30 us each) and fusion across stage borders. With --batch B the same stages run
under `jax.vmap` over B lanes (B copies of the state and frame); the figure is the time per lane (/ B).

Stages (their order in a step; `dispatch` is a trivial jitted call with the same arguments: the
per-call overhead included in every other figure):
  locate:  trans_crop (get_subwindow of the background patch), trans_fhog (FHOG of it), trans_feats
           (the rest of translation_features: grey cell mean, concat, Hann window), cf_detect (rfft2 of
           28 channels, filter, irfft2, search-window resampling), colour (bin indices, likelihood gather,
           centre likelihood), fuse_peak (APCE/Fmax, fusion weights, argmax)
  finish:  scale_crops (the 33 scale-sample gathers), scale_fhog (vmapped FHOG of the 33 patches),
           scale_detect (rfft over scales, filter, irfft), trans_crop + trans_fhog again (the new
           patch), cf_train (rfft2 + update), hist_update (two scatter-add histograms),
           scale_train (rfft + update; the update's own samples are a second scale_crops + scale_fhog
           when the scale changed: `update_scale_filter`'s cond), template (ours: extract_template)
"""
from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import time

import jax
import jax.numpy as jnp

import jaxstaple as js
from jaxstaple.core import confidence, dcf, fusion, scale
from jaxstaple.core import tracker as T
from jaxstaple.core.features import histogram
from jaxstaple.core.features.fhog import fhog
from jaxstaple.core.features.translation import cell_mean, grey, scale_sample_features
from jaxstaple.core.subwindow import get_subwindow, get_subwindows
from jaxstaple.io.synthetic import make_sequence


def stages(config, geometry, table):
    """name -> f(state, frame, params, extras) for one lane; extras: dict of precomputed stage inputs."""
    cs = config.hog_cell_size

    def trans_crop(s, f, p, x):
        sizes = T.target_sizes(config, geometry, s.base_target_hw, s.scale_factor, s.frame_hw, p)
        return get_subwindow(f, s.center_yx, sizes.bg_area, geometry.norm_bg_hw, config.subwindow_taps, s.frame_hw)

    def trans_fhog(s, f, p, x):
        return fhog(x["patch"], cs)

    def trans_feats(s, f, p, x):
        g = cell_mean(grey(x["patch"]), cs) / 255.0 - 0.5
        feats = jnp.concatenate([g[..., None], x["hog"][..., :27]], axis=-1)
        return feats * dcf.hann_window(*geometry.cf_response_hw)[..., None]

    def cf_detect(s, f, p, x):
        r = dcf.detect(s.cf_num_f, s.cf_den_f, x["feats"], p.lambda_)
        return dcf.search_window_response(r, geometry.norm_delta_hw, cs)

    def colour(s, f, p, x):
        idx = histogram.bin_indices(x["patch"], config.n_bins, s.grey)
        lk = histogram.likelihood_map(idx, s.fg_hist, s.bg_hist)
        return histogram.center_likelihood(lk, s.norm_target_hw, geometry.norm_delta_hw)

    def fuse_peak(s, f, p, x):
        rc, rp = x["response_cf"], x["response_pwp"]
        a, fm = confidence.apce(rc), confidence.fmax(rc)
        w = fusion.raw_pwp_weight(confidence.fmax(rp), confidence.apce(rp), fm, a)
        r = fusion.fuse(rc, rp, s.w_pwp)
        return jnp.argmax(r.reshape(-1)), w, a

    def scale_crops(s, f, p, x):
        factors = scale.scale_factors(config.num_scales, p.scale_step)
        sizes = scale.scale_sample_sizes(s.base_target_hw, s.scale_factor, factors)
        return get_subwindows(f, s.center_yx, sizes, geometry.scale_model_hw, config.scale_taps, s.frame_hw)

    def scale_fhog(s, f, p, x):
        feats = jax.vmap(scale_sample_features, in_axes=(0, None), out_axes=1)(x["spatches"],
                                                                                config.hog_scale_cell_size)
        return feats * scale.scale_window(config.num_scales)[None]

    def scale_detect(s, f, p, x):
        return jnp.argmax(scale.detect(s.scale_num_f, s.scale_den_f, x["samples"], p.lambda_))

    def cf_train(s, f, p, x):
        n, d = dcf.train(x["feats"], s.cf_labels_f)
        return dcf.update(s.cf_num_f, s.cf_den_f, n, d, p.learning_rate_cf)

    def hist_update(s, f, p, x):
        sizes = T.target_sizes(config, geometry, s.base_target_hw, s.scale_factor, s.frame_hw, p)
        return T.update_histograms(config, geometry, s, x["patch"], sizes, 1.0, p)

    def scale_train(s, f, p, x):
        n, d = scale.train(x["samples"], scale.scale_labels_f(config.num_scales, p.scale_sigma_factor))
        return scale.update(s.scale_num_f, s.scale_den_f, n, d, p.learning_rate_scale)

    def template(s, f, p, x):
        sizes = T.target_sizes(config, geometry, s.base_target_hw, s.scale_factor, s.frame_hw, p)
        return T._template(config, f, s.frame_hw, s.center_yx, sizes.target_hw, table)

    def locate(s, f, p, x):
        return T.locate(config, geometry, s, f, p)

    def finish(s, f, p, x):
        return T.finish(config, geometry, s, f, x["located"], table, p)

    def step(s, f, p, x):
        return T.step(config, geometry, s, f, table, params=p)

    def dispatch(s, f, p, x):
        return s.scale_factor + 1.0

    out = dict(dispatch=dispatch, trans_crop=trans_crop, trans_fhog=trans_fhog, trans_feats=trans_feats, cf_detect=cf_detect,
               colour=colour, fuse_peak=fuse_peak, scale_crops=scale_crops, scale_fhog=scale_fhog,
               scale_detect=scale_detect, cf_train=cf_train, hist_update=hist_update, scale_train=scale_train)
    if config.redetection:
        out["template"] = template
    out.update(locate=locate, finish=finish, step=step)
    return out


def extras_for(st, s, f, p):
    x = {}
    x["patch"] = st["trans_crop"](s, f, p, x)
    x["hog"] = st["trans_fhog"](s, f, p, x)
    x["feats"] = st["trans_feats"](s, f, p, x)
    x["response_cf"] = st["cf_detect"](s, f, p, x)
    x["response_pwp"] = st["colour"](s, f, p, x)
    x["spatches"] = st["scale_crops"](s, f, p, x)
    x["samples"] = st["scale_fhog"](s, f, p, x)
    x["located"] = st["locate"](s, f, p, x)
    return x


def profile(name, target_px, batch_sizes, reps, frame_hw):
    config = js.configs.by_name(name)
    seq = make_sequence(3, frame_hw, (target_px, target_px), seed=3)
    trk = js.make_tracker(config)
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    geometry = trk.active_geometry
    table, _ = js.api.color_table_for(config)
    p = trk.params
    frame = jnp.asarray(seq.frames[1])
    st = stages(config, geometry, table)
    results = {}
    for b in [1] + list(batch_sizes):
        if b == 1:
            s, f, pp = state, frame, p
            x = jax.jit(lambda s, f, p: extras_for(st, s, f, p))(s, f, pp)
            fns = {k: jax.jit(fn) for k, fn in st.items()}
        else:
            lanes = lambda a: jnp.broadcast_to(a, (b,) + a.shape) + jnp.zeros((), a.dtype)  # noqa: E731
            s, f, pp = jax.tree.map(lanes, state), lanes(frame), jax.tree.map(lanes, p)
            x = jax.jit(jax.vmap(lambda s, f, p: extras_for(st, s, f, p)))(s, f, pp)
            fns = {k: jax.jit(jax.vmap(fn)) for k, fn in st.items()}
        for fn in fns.values():   # compile + warm up
            for _ in range(3):
                jax.block_until_ready(fn(s, f, pp, x))
        times = {k: [] for k in fns}
        for _ in range(reps):     # interleaved rounds
            for k, fn in fns.items():
                t0 = time.perf_counter()
                jax.block_until_ready(fn(s, f, pp, x))
                times[k].append(time.perf_counter() - t0)
        results[b] = {k: 1e3 * statistics.median(v) / b for k, v in times.items()}
    return results



# ---- trace mode: per-kernel times of the whole jitted step from the XLA:CPU profiler ----------------------

# Stage scopes: these functions are wrapped in jax.named_scope(stage) for the traced program only (the
# module attributes are swapped back afterwards); a kernel's stage is the first scope in its op_name.
_SCOPES = [("subwindow_T", "get_subwindow", "trans_crop"), ("T", "get_subwindow", "trans_crop"),
           ("T", "translation_features", "trans_fhog"), ("scale", "get_subwindows", "scale_crops"),
           ("scale", "scale_sample_features", "scale_fhog"), ("scale", "detect", "scale_detect"),
           ("scale", "train", "scale_train"), ("scale", "update", "scale_train"), ("dcf", "detect", "cf_detect"),
           ("dcf", "search_window_response", "cf_detect"), ("dcf", "train", "cf_train"), ("dcf", "update", "cf_train"),
           ("T", "_histograms", "hist_update"), ("histogram", "likelihood_map", "colour"),
           ("histogram", "center_likelihood", "colour"), ("histogram", "bin_indices", "colour"),
           ("T", "_template", "template"), ("T", "redetect_phase", "redetect"), ("T", "patch_has_texture", "texture"),
           ("confidence", "apce", "confidence"), ("confidence", "fmax", "confidence")]


def _scoped(fn, stage):
    def wrapped(*a, **k):
        with jax.named_scope(stage):
            return fn(*a, **k)
    return wrapped


def _patch_scopes():
    import jaxstaple.core.redetect as redetect
    mods = {"T": T, "scale": scale, "dcf": dcf, "histogram": histogram, "confidence": confidence,
            "subwindow_T": redetect}
    saved = []
    for mod, attr, stage in _SCOPES:
        m = mods[mod]
        if hasattr(m, attr):
            saved.append((m, attr, getattr(m, attr)))
            setattr(m, attr, _scoped(getattr(m, attr), stage))
    return saved


def _kernel_stages(text):
    """kernel (fusion) name -> stage, from the stage scope in each instruction's op_name."""
    import re
    stages = {s for _, _, s in _SCOPES}
    out = {}
    for line in text.splitlines():
        m = re.match(r'\s*(?:ROOT )?%([\w.-]+) = \S+ ([\w-]+)\((?:.*op_name="([^"]*)")?', line)
        if m:
            if m.group(2) in ("conditional", "while"):   # its duration includes the kernels inside it
                out[m.group(1)] = WRAPPER
                continue
            if m.group(3) is None:   # made by an XLA pass without metadata (e.g. the cumsum rewrite)
                out[m.group(1)] = "no metadata"
                continue
            found = re.findall(r"\b(" + "|".join(sorted(stages)) + r")\b", m.group(3))
            out[m.group(1)] = found[0] if found else "other"   # the outermost stage scope
    return out


WRAPPER = "(cond/while)"


def trace_profile(name, target_px, steps, frame_hw, batch=1):
    """Per-stage kernel time of the whole jitted step (Tracker.step), from jax.profiler's XLA:CPU thunk
    events: for each kernel the median duration over the traced steps times its count per step."""
    import glob
    import shutil
    import tempfile

    from jax._src.lib import _profile_data
    config = js.configs.by_name(name)
    seq = make_sequence(steps + 4, frame_hw, (target_px, target_px), seed=3, zoom_per_frame=1.003)
    trk = js.make_tracker(config)
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    frames = [jnp.asarray(f) for f in seq.frames]
    for f in frames[1:4]:
        state, out = trk.step(state, f)
    jax.block_until_ready(out)
    table, _ = js.api.color_table_for(config)
    geometry = trk.active_geometry
    params = trk.params
    if batch > 1:   # B lanes: B copies of the state, the frames and the numbers, one vmapped step
        lanes = lambda a: jnp.broadcast_to(a, (batch,) + a.shape) + jnp.zeros((), a.dtype)  # noqa: E731
        state, params = jax.tree.map(lanes, state), jax.tree.map(lanes, params)
        frames = [lanes(f) for f in frames]
    saved = _patch_scopes()
    try:
        one = lambda s, f, p: T.step(config, geometry, s, f, table, params=p)  # noqa: E731
        if batch == 1:
            step = jax.jit(one)
        else:   # the batch's own step (what `advance` runs): the conds lifted to "any lane", not vmap(step)
            from jaxstaple.batch import program
            stepping = jnp.ones(batch, bool)
            step = jax.jit(lambda s, f, p: program._batched_step(config.static(), geometry, s, f, table, stepping, p))
        jax.block_until_ready(step(state, frames[4], params))
        text = step.lower(state, frames[4], params).compile().as_text()
    finally:
        for m, attr, fn in saved:
            setattr(m, attr, fn)
    kernels = _kernel_stages(text)
    folder = tempfile.mkdtemp()
    try:
        with jax.profiler.trace(folder):
            for f in frames[4:]:
                state, out = step(state, f, params)
                jax.block_until_ready(out)
        data = _profile_data.ProfileData.from_file(glob.glob(folder + "/**/*.xplane.pb", recursive=True)[0])
        durations = {}
        for plane in data.planes:
            for line in plane.lines:
                if "XLA" not in line.name and "Eigen" not in line.name:
                    continue
                for ev in line.events:
                    if ev.name in kernels:
                        durations.setdefault(ev.name, []).append(ev.duration_ns / 1e6)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    per_stage, per_kernel = {}, []
    for kname, ds in durations.items():
        if kernels[kname] == WRAPPER:
            continue
        ms = statistics.median(ds) * len(ds) / steps / batch
        stage = kernels[kname]
        per_stage[stage] = per_stage.get(stage, 0.0) + ms
        per_kernel.append((ms, kname, stage))
    return per_stage, sorted(per_kernel, reverse=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trackers", default="staple,ours")
    ap.add_argument("--targets", default="40,100")
    ap.add_argument("--batch", default="4,16", help="vmapped batch sizes ('' for none)")
    ap.add_argument("--reps", type=int, default=60)
    ap.add_argument("--frame-hw", default="720,1280")
    ap.add_argument("--json")
    ap.add_argument("--trace", action="store_true",
                    help="instead: per-stage kernel times inside the whole jitted step (jax.profiler, B=1)")
    ap.add_argument("--steps", type=int, default=30, help="traced steps (--trace)")
    ap.add_argument("--top", type=int, default=0, help="also list the N costliest kernels (--trace)")
    ap.add_argument("--trace-batch", default="1", help="batch sizes of --trace (vmapped step; ms per lane)")
    args = ap.parse_args(argv)
    if args.trace:
        return main_trace(args)
    frame_hw = tuple(int(v) for v in args.frame_hw.split(","))
    batch_sizes = [int(v) for v in args.batch.split(",") if v.strip()]
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; frame {frame_hw[1]}x{frame_hw[0]}; "
          f"ms per step (per lane under vmap), median of {args.reps}")
    rows = []
    for name in args.trackers.split(","):
        for target in (int(v) for v in args.targets.split(",")):
            res = profile(name, target, batch_sizes, args.reps, frame_hw)
            bs = list(res)
            print(f"\n{name} {target}px  " + "  ".join(f"{'B=' + str(b):>15}" for b in bs))
            for k in res[1]:
                cells = []
                for b in bs:
                    whole = res[b]["step"]
                    cells.append(f"{res[b][k]:7.3f} {100 * res[b][k] / whole:5.1f}%")
                print(f"  {k:13s}" + "  ".join(f"{c:>15}" for c in cells))
            for b in bs:
                parts = sum(v * (2 if k in ("trans_crop", "trans_fhog", "trans_feats") else 1)
                            for k, v in res[b].items() if k not in ("dispatch", "locate", "finish", "step"))
                print(f"  B={b}: sum of stages (translation crop/FHOG/features x2) {parts:.3f} ms, "
                      f"step {res[b]['step']:.3f} ms")
            rows.append({"tracker": name, "target_px": target, "ms_per_lane": {str(b): r for b, r in res.items()}})
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"kind": "profile_step", "frame_hw": frame_hw,
                                                       "reps": args.reps, "rows": rows}, indent=1) + "\n")


def main_trace(args):
    frame_hw = tuple(int(v) for v in args.frame_hw.split(","))
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; frame {frame_hw[1]}x{frame_hw[0]}; kernel ms per "
          f"step inside the jitted step (median kernel time x kernels per step, {args.steps} steps)")
    rows = []
    for name in args.trackers.split(","):
        for target in (int(v) for v in args.targets.split(",")):
            res = {}
            for b in (int(v) for v in args.trace_batch.split(",")):
                per_stage, per_kernel = trace_profile(name, target, args.steps, frame_hw, b)
                res[b] = per_stage
                for ms, kname, stage in per_kernel[:args.top]:
                    print(f"    B={b} {ms:7.3f} ms  {kname:40s} {stage}")
            bs = list(res)
            print(f"\n{name} {target}px " + "".join(f"{'B=' + str(b) + ' ms/lane':>22}" for b in bs))
            order = sorted(res[bs[0]], key=lambda k: -res[bs[0]][k])
            order += sorted({k for r in res.values() for k in r} - set(order))
            for stage in order + ["TOTAL"]:
                cells = ""
                for b in bs:
                    total = sum(res[b].values())
                    ms = total if stage == "TOTAL" else res[b].get(stage, 0.0)
                    cells += f"{ms:13.3f} {100 * ms / total:6.1f}%"
                print(f"  {stage:13s}{cells}")
            rows.append({"tracker": name, "target_px": target,
                         "kernel_ms_per_lane": {str(b): r for b, r in res.items()}})
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"kind": "profile_step_trace", "frame_hw": frame_hw,
                                                       "steps": args.steps, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
