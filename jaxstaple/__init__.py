"""jaxstaple: the Staple tracker, APCE confidence and MFO re-detection as pure, batched JAX functions.

    import jaxstaple as js
    tracker = js.make_tracker(js.configs.staple())
    state = tracker.init(frame, box_xywh)
    state, out = tracker.step(state, frame)
    js.evaluate("ROOT", trackers=("staple", "ours"), out="OUT")     # a benchmark run (docs/batch.md)
"""
from . import configs
from .api import CvTracker, Tracker, make_tracker, track
from .config import StapleConfig
from .tracker import StepOutput, TrackerState

__version__ = "0.1.0"

__all__ = ["configs", "make_tracker", "track", "evaluate", "Tracker", "CvTracker", "StapleConfig",
           "TrackerState", "StepOutput", "__version__"]


def __getattr__(name):
    # `evaluate` (jaxstaple.eval.runner.evaluate) is imported on first use: the evaluation stack
    # (datasets, decode pool, reports, plots) is not needed to track one sequence
    if name == "evaluate":
        from .eval.runner import evaluate
        return evaluate
    raise AttributeError(f"module 'jaxstaple' has no attribute {name!r}")
