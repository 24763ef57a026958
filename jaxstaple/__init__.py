"""jaxstaple: the Staple tracker, APCE confidence and MFO re-detection as pure, batched JAX functions.

    import jaxstaple as js
    tracker = js.make_tracker(js.configs.staple())
    state = tracker.init(frame, box_xywh)
    state, out = tracker.step(state, frame)
"""
from . import configs
from .api import CvTracker, Tracker, make_tracker, track
from .config import StapleConfig
from .tracker import StepOutput, TrackerState

__version__ = "0.1.0"

__all__ = ["configs", "make_tracker", "track", "Tracker", "CvTracker", "StapleConfig", "TrackerState",
           "StepOutput", "__version__"]
