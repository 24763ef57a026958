"""jaxstaple: the Staple tracker, APCE confidence and MFO re-detection as pure, batched JAX functions.

    import jaxstaple as js
    tracker = js.make_tracker(js.configs.staple())
    state = tracker.init(frame, box_xywh)
    state, out = tracker.step(state, frame)
    for r in js.track_stream("ours", frames, box_xywh): ...   # lazily, frame by frame (a camera: live video)
    js.evaluate("ROOT", trackers=("staple", "ours"), out="OUT")     # a benchmark run (docs/batch.md)
    js.evaluate("ROOT", ("ours",), "OUT", js.RunOptions(batch_size=8, procs="auto"))   # -> js.RunSummary

The package imports lazily: `import jaxstaple` (and so `import jaxstaple.reference.<twin>`) imports no
JAX; each public name below is imported on first use, and so is any submodule read as an attribute
(`jaxstaple.core`, `jaxstaple.scoring`, ...). The NumPy twins in `jaxstaple.reference` therefore run where
JAX is not installed (tests/reference/test_jax_free_twins.py). The layers: docs/design.md.
"""
import importlib
import importlib.util
from typing import Any

__version__ = "0.1.0"

__all__ = ["configs", "make_tracker", "track", "track_stream", "FrameResult", "evaluate", "sweep", "RunOptions",
           "RunSummary", "Tracker", "CvTracker",
           "StapleConfig", "TrackerState", "StepOutput", "__version__"]

# public name -> (submodule, attribute of it; None: the submodule itself)
_LAZY: dict[str, tuple[str, str | None]] = {
    "configs": ("configs", None),
    "make_tracker": ("api", "make_tracker"),
    "track": ("api", "track"),
    "track_stream": ("api", "track_stream"),
    "FrameResult": ("io.live", "FrameResult"),
    "Tracker": ("api", "Tracker"),
    "CvTracker": ("api", "CvTracker"),
    "StapleConfig": ("core.config", "StapleConfig"),
    "TrackerState": ("core.tracker", "TrackerState"),
    "StepOutput": ("core.tracker", "StepOutput"),
    # the evaluation stack (datasets, decode pool, reports, plots) is not needed to track one sequence
    "evaluate": ("run.evaluation", "evaluate"),
    "sweep": ("run.sweep", "sweep"),
    "RunOptions": ("run.options", "RunOptions"),
    "RunSummary": ("run.summary", "RunSummary"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module_name, attribute = _LAZY[name]
        module = importlib.import_module(f"{__name__}.{module_name}")
        value = module if attribute is None else getattr(module, attribute)
    elif not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        value = importlib.import_module(f"{__name__}.{name}")   # a submodule read as an attribute
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value   # later reads skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
