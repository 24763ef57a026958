"""The options every run shares (`RunOptions`) and the argument checks `evaluate` and `sweep` both make.

Contract: a `RunOptions` holds checked values only: it checks and resolves its fields when it is made
(`__post_init__`: B resolved, procs parsed, the selection split), raising `UserError`, one line, naming
the flag; `RunOptions.from_args` builds one from the CLI's argparse namespace. `evaluate` and `sweep`
take one and check only what is theirs (the root, the trackers or the grid); everything below them (the
engines of `jaxstaple.run.engines`, `procs`, `ray_engine`, the OpenCV baselines) reads these options
from it and takes no copy of them as parameters.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

import numpy as np

from ..datasets import format_names, load_dataset
from ..io import outputs
from ..io.errors import UserError
from ..io.outputs import writable_folder

if TYPE_CHECKING:
    from ..datasets.sequence import Sequence

__all__ = ["RunOptions", "parse_procs", "default_batch_size", "resolve_batch_size", "MAX_BATCH_SIZE",
           "check_root", "check_format", "check_workers", "check_engine", "check_shard", "check_crop", "CROP_MODES",
           "check_root_outside_result_folders",
           "load_selected"]

CROP_MODES = ("full", "auto")


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """What every run shares, checked when made (UserError, one line, naming the flag).

    format: the dataset format, 'auto' or a registered one (jaxstaple.datasets).
    sequences: the names to run (None: all); 'a,b,...' is split on commas.
    config_overrides: {field: value} applied to every jaxstaple preset (dataclasses.replace); not in the
      result folder names.
    batch_size: lanes B of one batched call (None: `default_batch_size()`; resolved when made).
    shard: split the lanes over all local devices (B a multiple of their count).
    workers: frame-decoding threads (None: min(4, cpu count) in this process, DEFAULT_DECODE_THREADS
      per worker process or actor; `decode_threads`).
    procs: processes (local engine) or actors (engine 'ray'; 1: as many as the cluster runs at once);
      an int or 'auto' (the usable cores), parsed when made.
    engine: 'local' or 'ray'; address: the Ray cluster (None: a local one; only with 'ray').
    accept_damaged: track frames whose file ends early (a truncated JPEG) instead of failing their sequence.
    progress: draw a progress bar on stderr; report: build the report at the end;
    protocol: the report's scoring rules (`scoring.protocols`; None: jaxstaple's);
    crop: what the lanes carry: 'auto' (the default: crops around what each step reads, the same boxes,
      fewer bytes per lane; `batch.LaneScheduler`, docs/batch.md) or 'full' (whole frames).
    """

    format: str = "auto"
    sequences: tuple[str, ...] | None = None
    config_overrides: dict | None = None
    batch_size: int | None = None
    shard: bool = False
    workers: int | None = None
    procs: int | str = 1
    engine: str = "local"
    address: str | None = None
    accept_damaged: bool = False
    progress: bool = True
    report: bool = True
    protocol: str | None = None
    crop: str = "auto"

    def __post_init__(self) -> None:
        # the checks, in this order: format, protocol, B, procs, workers, engine and address, shard, crop
        from ..scoring.protocols import check_protocol
        check_format(self.format)
        if self.protocol is not None:
            check_protocol(self.protocol)
        batch_size = resolve_batch_size(self.batch_size)
        procs = parse_procs(self.procs)
        check_workers(self.workers)
        check_engine(self.engine, self.address)
        check_shard(self.shard, batch_size)
        check_crop(self.crop)
        sequences = self.sequences
        if isinstance(sequences, str):
            sequences = [s for s in sequences.split(",") if s.strip()]
        object.__setattr__(self, "batch_size", batch_size)     # frozen: the resolved values replace the given
        object.__setattr__(self, "procs", procs)
        object.__setattr__(self, "sequences", None if sequences is None else tuple(sequences))

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RunOptions:
        """The options of an `eval` or `sweep` command line: every field the namespace has (the CLI's
        run flags use the field names as their dests), checked."""
        given = vars(args)
        return cls(**{f.name: given[f.name] for f in dataclasses.fields(cls) if f.name in given})

    def decode_threads(self) -> int:
        """Decoding threads of a run in this process: `workers`, default min(4, cpu count)."""
        return int(self.workers or min(4, os.cpu_count() or 1))


def parse_procs(value: int | str) -> int:
    """Worker processes from an int or 'auto' (the usable cores, os.sched_getaffinity). UserError
    for anything else or a number < 1."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text == "auto":
            from .tasks import usable_cores
            return len(usable_cores())
        try:
            value = int(text)
        except ValueError:
            raise UserError(f"--procs must be a positive integer or 'auto', got {value!r}") from None
    elif isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise UserError(f"--procs must be a positive integer or 'auto', got {value!r}")
    if int(value) < 1:
        raise UserError(f"--procs must be >= 1, got {value}")
    return int(value)


def default_batch_size() -> int:
    """Lanes per batched call when none is given: 1 on a CPU (measured in docs/batch.md: B = 4 is slower
    per frame than B = 1 there), 8 on an accelerator, where one call for B lanes costs about one lane."""
    import jax
    return 1 if jax.default_backend() == "cpu" else 8


def check_root(root: pathlib.Path) -> None:
    """UserError unless the dataset root `root` is a folder."""
    if not root.is_dir():
        raise UserError(f"dataset root {root} is not a folder")


def check_format(format: str) -> None:
    """UserError unless `format` is 'auto' or a registered format."""
    if format != "auto" and format not in format_names():
        raise UserError(f"unknown format {format!r}; known: auto, {', '.join(format_names())}")


def _positive(value: int | float | str | np.integer, what: str) -> int:
    """int(value) when it is an integer >= 1 (a bool or a float with a fraction is not); UserError
    naming `what` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, str)):
        if not (isinstance(value, float) and value.is_integer()):
            raise UserError(f"{what} must be a positive integer, got {value!r}")
    try:
        number = int(value)
    except ValueError:
        raise UserError(f"{what} must be a positive integer, got {value!r}") from None
    if number < 1:
        raise UserError(f"{what} must be a positive integer (>= 1), got {value!r}")
    return number


# lanes of one call at most: B frames of the canvas are allocated on the host for every call (B = 10**9
# was a MemoryError traceback); docs/batch.md measures up to B = 1,024 on a GPU
MAX_BATCH_SIZE = 65536


def resolve_batch_size(batch_size: int | None) -> int:
    """B as given, or `default_batch_size()` for None; UserError unless it is an integer in
    [1, MAX_BATCH_SIZE]."""
    if batch_size is None:
        batch_size = default_batch_size()
    batch_size = _positive(batch_size, "--batch-size")
    if batch_size > MAX_BATCH_SIZE:
        raise UserError(f"--batch-size must be at most {MAX_BATCH_SIZE} lanes, got {batch_size}")
    return batch_size


def check_workers(workers: int | None) -> None:
    """UserError unless `workers` (decoding threads) is None or an integer >= 1."""
    if workers is not None:
        _positive(workers, "--workers (frame-decoding threads)")


def check_engine(engine: str, address: str | None) -> None:
    """UserError unless engine is 'local' or 'ray', an address comes only with 'ray', and Ray imports."""
    if engine not in ("local", "ray"):
        raise UserError(f"engine must be 'local' or 'ray', got {engine!r}")
    if address is not None and engine != "ray":
        raise UserError("an address names a Ray cluster: it needs engine 'ray'")
    if engine == "ray":
        from .ray_engine import RAY_MISSING, ray_available
        if not ray_available():
            raise UserError(RAY_MISSING)


def check_shard(shard: bool, batch_size: int) -> None:
    """With shard, UserError unless B is a multiple of the local device count (imports jax only then)."""
    if shard:
        import jax
        n = len(jax.local_devices())
        if int(batch_size) % n:
            raise UserError(f"--shard needs the batch size to be a multiple of the {n} local devices, "
                             f"got {batch_size}")


def check_crop(crop: str) -> str:
    """The lanes' inputs: 'full' or 'auto' (UserError naming --crop otherwise)."""
    if crop not in CROP_MODES:
        raise UserError(f"--crop must be one of {', '.join(CROP_MODES)}, got {crop!r}")
    return crop


def check_root_outside_result_folders(root: pathlib.Path, out: pathlib.Path, names: Iterable[str]) -> None:
    """UserError when the dataset root is (or lies inside) OUT/<name>, a folder the run writes its results
    into (`eval p/opencv_mil --out p`): the results would land among the dataset's files. (OUT/plots, the
    report's: `check_report_writable`.)"""
    outputs.check_root_outside(("the dataset root", root),
                               [(out / name, f"the folder where this run writes {name}'s results") for name in names],
                               "choose another --out")


def load_selected(root: pathlib.Path, out: pathlib.Path, options: RunOptions,
                  check: Callable[[list[Sequence]], None] | None = None, *,
                  report: bool = True, result_names: Iterable[str] = ()) -> tuple[list, list]:
    """(seqs, load_failures) of `load_dataset` in `options.format` for `options.sequences` (None: all),
    after checking that OUT is not a file, does not lie inside ROOT and, with `report`, holds no report.*
    of the user's that the run's report would replace (`io.outputs`), and, once loaded, that no sequence's frames
    lie in OUT/<name> (`result_names`) or OUT/plots; UserError when the dataset as a
    whole cannot be read, or OUT cannot be written. check(seqs), when given, runs before OUT is created
    (a refusal then leaves no trace)."""
    sequences = None if options.sequences is None else list(options.sequences)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file; name a folder")
    outputs.check_outputs([("--out", str(out))], roots=[("the dataset root", str(root))])
    if report:
        from ..scoring.report_files import check_report_writable
        check_report_writable(out, root)
    seqs, load_failures = load_dataset(root, options.format, names=sequences)
    if not seqs and len(load_failures) == 1 and load_failures[0].name == str(root):
        raise UserError(load_failures[0].message)        # the dataset as a whole cannot be read
    if sequences and not seqs and load_failures and all("not found" in f.message for f in load_failures):
        # a selection of nothing is a typo, not a run with every sequence failed
        raise UserError(f"--sequences selects nothing: {load_failures[0].message}"
                         + (f" (and {len(load_failures) - 1} more)" if len(load_failures) > 1 else ""))
    from ..scoring.report_files import PLOTS_DIR
    outputs.check_sequences_clear(
        seqs, [("--out", out)], [(out / name, f"the folder where this run writes {name}'s results") for name in result_names]
        + ([(out / PLOTS_DIR, "the folder of the report's plots")] if report else []), "choose another --out")
    if check is not None:
        check(seqs)
    writable_folder(out, "--out")      # before the first frame is tracked, not after the first sequence
    return seqs, load_failures
