"""The NumPy twins run where JAX is not installed.

A fresh interpreter with an import hook that makes `import jax` / `import jaxlib` fail (as they would
without JAX) imports the package, every `jaxstaple.reference` module and the Color Names table loader,
then runs the twin tracker (init, steps, and one MFO re-detection with its own default draws) on a small
synthetic sequence. It must finish with no JAX module loaded.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap

_SCRIPT = textwrap.dedent('''
    import importlib, importlib.abc, pkgutil, sys

    class NoJax(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("jax", "jaxlib"):
                raise ModuleNotFoundError(f"No module named {name!r} (JAX is hidden by this test)", name=name)
            return None

    sys.meta_path.insert(0, NoJax())

    import jaxstaple
    import jaxstaple.reference
    names = sorted(m.name for m in pkgutil.walk_packages(jaxstaple.reference.__path__, "jaxstaple.reference."))
    for name in names:
        importlib.import_module(name)
    print("imported", len(names), "twin modules")

    try:   # the hook works: the JAX side cannot be imported
        importlib.import_module("jaxstaple.core.tracker")
    except ModuleNotFoundError:
        pass
    else:
        raise SystemExit("jaxstaple.core.tracker imported although jax is hidden")

    import numpy as np
    from jaxstaple import configs
    from jaxstaple.io import synthetic
    from jaxstaple.core.features.color_names_table import fallback_table
    from jaxstaple.core.geometry import fixed_geometry
    from jaxstaple.reference import dcf, tracker

    # a tiny twin computation: a correlation filter finds the shift it was trained for
    rng = np.random.default_rng(0)
    x = rng.normal(size=(16, 12, 3))
    num_f, den_f = dcf.train(x, dcf.gaussian_labels_f((16, 12), 1.0))
    response = dcf.detect(num_f, den_f, np.roll(x, (2, 3), axis=(0, 1)), 1e-3)
    assert np.unravel_index(np.argmax(response), response.shape) == (2, 3)

    # the twin tracker with re-detection and the 42-dim template, on a small fixed geometry
    config = configs.ours(fixed_area=48.0 ** 2, geometry="fixed", num_scales=5, template_cells=4,
                          mfo_num_moths=5, mfo_num_iters=3)   # jaxstaple.configs is jax-free too
    geometry = fixed_geometry(config)
    table = fallback_table().astype(np.float32)
    seq = synthetic.make_sequence(4, (64, 80), (16, 14), seed=0)
    state = tracker.init(config, geometry, seq.frames[0], seq.boxes_xywh[0], color_table=table)
    for frame in seq.frames[1:3]:
        state, out = tracker.step(config, geometry, state, frame, color_table=table)
        assert np.all(np.isfinite(out.box_xywh))
    located = tracker.locate(config, geometry, state, seq.frames[3])
    found = tracker.redetect_phase(config, geometry, state, seq.frames[3], located, table)
    assert bool(found.redetected) and np.isfinite(found.mfo_fitness)
    state, out = tracker.finish(config, geometry, state, seq.frames[3], found, table)

    loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("jax", "jaxlib"))
    assert not loaded, loaded
    print("jax-free OK")
''')


def test_twins_import_and_run_without_jax(tmp_path):
    result = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, cwd=tmp_path,
                            timeout=300, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "jax-free OK" in result.stdout
