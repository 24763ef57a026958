"""Old import paths of 0.1.0, kept for ONE release (remove in 0.2): `jaxstaple.eval.metrics` and the like.

The modules moved into layers (docs/design.md): `jaxstaple.tracker` is now `jaxstaple.core.tracker`,
`jaxstaple.eval.report` is `jaxstaple.scoring.report`, and so on (`MOVED`). Importing an old path
gives the new module itself (the same object, so monkeypatching either name patches both) and a
DeprecationWarning naming the new path. Nothing inside jaxstaple imports an old path
(tests/test_layers.py).
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings

__all__ = ["MOVED", "install"]

# old path -> new path, both relative to `jaxstaple.`
MOVED = {
    "config": "core.config",
    "tracker": "core.tracker",
    "geometry": "core.geometry",
    "subwindow": "core.subwindow",
    "dcf": "core.dcf",
    "scale": "core.scale",
    "confidence": "core.confidence",
    "fusion": "core.fusion",
    "redetect": "core.redetect",
    "mfo": "core.mfo",
    "schedules": "core.schedules",
    "features": "core.features",
    "features.channels": "core.features.channels",
    "features.color_names": "core.features.color_names",
    "features.color_names_table": "core.features.color_names_table",
    "features.fhog": "core.features.fhog",
    "features.histogram": "core.features.histogram",
    "features.template": "core.features.template",
    "features.translation": "core.features.translation",
    "color_table": "core.features.color_names",
    "errors": "io.errors",
    "frames": "io.frames",
    "render": "io.render",
    "staging": "io.staging",
    "progress": "io.progress",
    "validation": "io.validation",
    "synthetic": "io.synthetic",
    "interrupts": "io.interrupts",
    "eval": "scoring",
    "eval.metrics": "scoring.metrics",
    "eval.results": "scoring.results",
    "eval.compare": "scoring.compare",
    "eval.report": "scoring.report",
    "eval.plots": "scoring.plots",
    "eval.export": "scoring.export",
    "eval.viewer": "scoring.viewer",
    "eval.protocols": "scoring.protocols",
    "eval.runner": "run.evaluation",
    "eval.sweep": "run.sweep",
    "eval.baselines": "run.baselines",
    "eval.procs": "run.procs",
    "eval.ray_engine": "run.ray_engine",
}


class _MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds `jaxstaple.<old path>` and loads it as the module at its new path."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, rest = fullname.partition(".")
        if package != "jaxstaple" or rest not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        return None   # a plain placeholder: exec_module swaps the real module in

    def exec_module(self, module):
        old = module.__name__
        new = "jaxstaple." + MOVED[old.partition(".")[2]]
        warnings.warn(f"{old} moved to {new}; the old path goes in jaxstaple 0.2", DeprecationWarning, stacklevel=2)
        # the import system returns what sys.modules holds under the name once exec_module is done
        sys.modules[old] = importlib.import_module(new)


def install() -> None:
    """Put the finder first on sys.meta_path (once): old paths must win over a parent's __path__."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())
