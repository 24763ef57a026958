"""Dataset loaders (host side, NumPy; never download anything).

`load_dataset(root, format="auto", names=None)` returns `(sequences, failures)`; a registry maps a
format name to its loader (`format_names()`): folder, uav123, uav123_10fps, uav20l, uavdt, dtb70,
otb, vot. Boxes come out 0-based (docs/conventions.md); `to_dataset_convention` converts back to a
dataset's own convention for result files. Layouts and limits: docs/evaluation.md.
"""
from .sequence import (DatasetError, Failure, Sequence, from_dataset_convention,  # noqa: F401
                       to_dataset_convention)
from .registry import (DatasetFormat, LoadOptions, detect_format, format_names, get_format,  # noqa: F401
                       load_dataset, register_format)

# Registration order is the auto-detection order: native layouts with unmistakable folder names
# first, then the per-sequence-folder layouts.
from . import uav123, uavdt, otb, vot, folder  # noqa: E402,F401

__all__ = [
    "Sequence",
    "Failure",
    "DatasetError",
    "DatasetFormat",
    "LoadOptions",
    "load_dataset",
    "detect_format",
    "format_names",
    "get_format",
    "register_format",
    "to_dataset_convention",
    "from_dataset_convention",
]
