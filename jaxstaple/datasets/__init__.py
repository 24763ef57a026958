"""Dataset loaders (host side, NumPy; never download anything).

`load_dataset(root, format="auto", names=None)` returns `(sequences, failures)`; a registry maps a
format name to its loader (`format_names()`): folder, uav123, uav123_10fps, uav20l, uavtrack112,
uavdark135, uavdt, dtb70, otb, vot, got10k, lasot, lasot_test, lasot_ext, trackingnet, visdrone.
Auto-detection refuses a tree that several layouts match (`detect_candidates`, `AmbiguousFormat`). Boxes come out 0-based (docs/conventions.md); `to_dataset_convention` converts back to a
dataset's own convention for result files. Layouts and limits: docs/evaluation.md.
"""
from .sequence import DatasetError, Failure, Sequence, from_dataset_convention, to_dataset_convention  # noqa: F401
from .registry import (  # noqa: F401
    AmbiguousFormat, DatasetFormat, LoadOptions, detect_candidates, detect_format, format_names, get_format, load_dataset,
    register_format
)
from ._benchmarks import withheld_ground_truth  # noqa: F401

# Registration order is the auto-detection order: native layouts with unmistakable folder names
# first, then the per-sequence-folder layouts.
from . import uav123, uavdt, otb, vot, folder  # noqa: E402,F401
from . import got10k, lasot, trackingnet, visdrone  # noqa: E402,F401

__all__ = [
    "Sequence",
    "Failure",
    "DatasetError",
    "DatasetFormat",
    "LoadOptions",
    "load_dataset",
    "detect_format",
    "detect_candidates",
    "AmbiguousFormat",
    "withheld_ground_truth",
    "format_names",
    "get_format",
    "register_format",
    "to_dataset_convention",
    "from_dataset_convention",
]
