"""What does one MFO re-detection (method.md §4) cost against the Staple step, measured side by side?

    python experiments/bench_redetect.py [--repeats 50]

Times, on a 1280x720 synthetic frame with a 40 px and a 100 px target: the jitted `locate` + `finish`
(a reliable frame of `ours`), the jitted `redetect_phase` alone (dense 42-channel fitness map of the
search region + 25 moths x 26 evaluations in a 25-step scan), and the same MFO run when every fitness
evaluation re-extracts its 10x10-cell 42-channel feature from pixels (the naive form) for comparison.
"""
from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxstaple as js
from jaxstaple.api import color_table_for
from jaxstaple.core import mfo, redetect, tracker
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.io.synthetic import make_sequence


def _median_ms(fn, repeats):
    jax.block_until_ready(fn())
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--search-factor", type=int, default=None, help="redetect_search_factor (default: the preset's)")
    args = ap.parse_args(argv)
    cfg = js.configs.ours()
    if args.search_factor:
        cfg = js.configs.ours(redetect_search_factor=args.search_factor)
    print(f"search region: {cfg.redetect_search_factor} target sizes, template {cfg.template_cells} cells")
    geo = fixed_geometry(cfg)
    table, source = color_table_for(cfg)
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; colour names: {source}")
    print(f"{'target':>7} {'locate+finish':>14} {'redetect (map)':>15} {'redetect (naive)':>17} {'ratio':>7}")
    for side in (40, 100):
        seq = make_sequence(3, (720, 1280), (side, side), seed=3)
        frame = jnp.asarray(seq.frames[1])
        state = jax.jit(lambda f, b: tracker.init(cfg, geo, f, b, color_table=table))(jnp.asarray(seq.frames[0]),
                                                                                      seq.boxes_xywh[0])
        loc = jax.jit(lambda s, f: tracker.locate(cfg, geo, s, f))
        fin = jax.jit(lambda s, f, l: tracker.finish(cfg, geo, s, f, l, table))
        red = jax.jit(lambda s, f, l: tracker.redetect_phase(cfg, geo, s, f, l, table))
        located = loc(state, frame)
        t_plain = _median_ms(lambda: fin(state, frame, loc(state, frame))[1].box_xywh, args.repeats)
        t_red = _median_ms(lambda: red(state, frame, located).center_yx, args.repeats)

        # naive: crop and featurise a target-sized patch at every moth position, every evaluation
        params = tracker.mfo_static(cfg)
        target_hw = state.base_target_hw

        @jax.jit
        def naive(key):
            k1, k2 = jax.random.split(key)
            fit = lambda p: jnp.sum(redetect.extract_template(frame, p, target_hw, cfg.template_cells, 4, table,
                                                              cfg.template_kind, state.frame_hw) * state.template)
            lower, upper = state.center_yx - 3 * target_hw, state.center_yx + 3 * target_hw
            init = mfo.gaussian_init(mfo.draw_init_normal(k1, params, 2), state.center_yx, target_hw / 2, lower, upper)
            return mfo.run(fit, init, mfo.draw_uniform(k2, params, 2), lower, upper, params).best_position
        t_naive = _median_ms(lambda: naive(jax.random.PRNGKey(0)), max(3, args.repeats // 10))
        print(f"{side:>5}px {t_plain:12.2f}ms {t_red:13.2f}ms {t_naive:15.2f}ms {t_naive / t_red:6.1f}x", flush=True)


if __name__ == "__main__":
    main()
