"""Registry of dataset formats and `load_dataset`, the one entry point that never downloads.

A format is a `DatasetFormat` object registered under its name. `load_dataset` turns every bad
input into a `Failure` (naming the file) and keeps loading the other sequences.
"""
from __future__ import annotations

import collections
import dataclasses
import os
import pathlib
import warnings
from collections.abc import Iterable

from ..io.errors import describe_os_error, first_few
from ._io import attribute_spelling_problem, read_attribute_table, read_ranges
from .sequence import DatasetError, Failure, Sequence, check_sequence_name, dataset_is_one_based

__all__ = [
    "LoadOptions",
    "DatasetFormat",
    "register_format",
    "get_format",
    "format_names",
    "detect_format",
    "detect_candidates",
    "AmbiguousFormat",
    "load_dataset",
    "ATTRIBUTE_TABLE",
]

ATTRIBUTE_TABLE = "attributes.json"  # optional {sequence: [codes]} in a dataset root; overrides any format


@dataclasses.dataclass(frozen=True)
class LoadOptions:
    """Options shared by the loaders.

    ranges: a start/end frame table (JSON, configSeqs*.m or CSV) overriding what a loader finds or infers.
    one_based: force the box convention of the files (None: the format's own, or meta.json for `folder`).
    """

    ranges: pathlib.Path | None = None
    one_based: bool | None = None


class DatasetFormat:
    """One on-disk layout. Subclasses set `name` and `dataset` (a label, whose box convention
    `sequence.BOX_CONVENTIONS` gives: `one_based`).

    `supersedes`: names of formats whose detect() is a looser test of a tree this format also
    claims (GOT-10k's split folders also pass VOT's test, a flat LaSOT copy passes `folder`'s): when
    both match, auto-detection takes this one. Any other pair that matches is ambiguous (refused).
    """

    name: str = ""
    dataset: str = ""
    supersedes: tuple[str, ...] = ()
    takes_ranges: bool = False    # whether load_sequence follows LoadOptions.ranges (else a table is refused)

    def detect(self, root: pathlib.Path) -> bool:
        """Whether `root` looks like this layout (used by format='auto')."""
        raise NotImplementedError

    def list_sequences(self, root: pathlib.Path, options: LoadOptions) -> list[str]:
        """Sequence names found under `root`, sorted."""
        raise NotImplementedError

    def load_sequence(self, root: pathlib.Path, name: str, options: LoadOptions) -> Sequence:
        """One sequence; raises DatasetError (naming the file) on bad input."""
        raise NotImplementedError

    @property
    def one_based(self) -> bool:
        """The files' box convention: `sequence.BOX_CONVENTIONS` for this format's dataset label (the
        table a folder tree's meta.json is read by too)."""
        return dataset_is_one_based(self.dataset)

    def convention(self, options: LoadOptions) -> bool:
        return self.one_based if options.one_based is None else bool(options.one_based)

    def detection_note(self, root: pathlib.Path) -> str | None:
        """A warning for format='auto' when detect() matched `root` by default rather than by a sign
        of this layout (the caller shows it); None when the match is certain."""
        return None


_FORMATS: dict[str, DatasetFormat] = {}
# format='auto' asks every format in this order; exactly one must match (after `supersedes`).
_DETECT_ORDER: list[str] = []


def register_format(fmt: DatasetFormat, *, detect_priority: int | None = None) -> DatasetFormat:
    """Add a format to the registry (by fmt.name); detect_priority places it in the auto-detect order."""
    if not fmt.name:
        raise ValueError("a dataset format needs a name")
    _FORMATS[fmt.name] = fmt
    if fmt.name in _DETECT_ORDER:
        _DETECT_ORDER.remove(fmt.name)
    if detect_priority is None:
        _DETECT_ORDER.append(fmt.name)
    else:
        _DETECT_ORDER.insert(detect_priority, fmt.name)
    return fmt


def get_format(name: str) -> DatasetFormat:
    """The registered format called `name`; KeyError listing the known names otherwise."""
    try:
        return _FORMATS[name]
    except KeyError:
        raise KeyError(f"unknown dataset format {name!r}; known: auto, {', '.join(format_names())}") from None


def format_names() -> list[str]:
    """Registered format names (without 'auto')."""
    return sorted(_FORMATS)


class AmbiguousFormat(DatasetError):
    """A tree that more than one format's layout matches (auto-detection never guesses)."""

    def __init__(self, root: str | os.PathLike[str], candidates: Iterable[str]):
        self.root = pathlib.Path(root)
        self.candidates = tuple(candidates)
        choices = " or ".join(f"--format {c}" for c in self.candidates)
        super().__init__(f"{self.root} matches several dataset layouts ({', '.join(self.candidates)}); "
                         f"pass {choices}")


def detect_candidates(root: str | os.PathLike[str]) -> list[str]:
    """Names of the formats whose layout matches `root`, in registration order, after dropping the
    formats superseded by another match (`DatasetFormat.supersedes`). [] when none matches; more
    than one name means the tree is ambiguous."""
    return _detect(pathlib.Path(root))[0]


def _detect(root: pathlib.Path) -> tuple[list[str], OSError | None]:
    """(`detect_candidates`, the first OSError a format's detect() met: an unreadable folder, which
    explains a tree that no layout matches)."""
    if not root.is_dir():
        return [], None
    matched: list[str] = []
    error: OSError | None = None
    for name in _DETECT_ORDER:
        try:
            if _FORMATS[name].detect(root):
                matched.append(name)
        except OSError as exc:
            error = error or exc
    shadowed = {loser for name in matched for loser in _FORMATS[name].supersedes}
    return [n for n in matched if n not in shadowed], error


def detect_format(root: str | os.PathLike[str]) -> str | None:
    """The name of the one registered format whose layout matches `root`; None when none matches
    or when several do (see `detect_candidates`; `load_dataset` then names the candidates)."""
    found = detect_candidates(root)
    return found[0] if len(found) == 1 else None


def load_dataset(root: str | os.PathLike[str], format: str = "auto", names: Iterable[object] | None = None, *,
                 ranges: str | os.PathLike[str] | None = None,
                 one_based: bool | None = None) -> tuple[list[Sequence], list[Failure]]:
    """Load the sequences of a dataset tree; never downloads anything.

    Args:
      root: the dataset folder (layouts in docs/evaluation.md).
      format: a registered format name or 'auto' (detect from the tree).
      names: optional iterable of sequence names to load (default: all found); a name that is not
        found gives a Failure.
      ranges: optional start/end frame table (see `LoadOptions`).
      one_based: optional override of the files' box convention.

    Returns:
      (sequences, failures): the loaded `Sequence`s in name order, and one `Failure(name, message)`
      per sequence that could not be loaded (or a single failure named after the root or the format
      when the whole dataset cannot be read). Boxes are converted to 0-based pixels.
    """
    root = pathlib.Path(root)
    if not root.is_dir():
        return [], [Failure(str(root), f"dataset root {root} is not a folder")]
    try:
        with os.scandir(root) as entries:
            next(entries, None)
    except OSError as exc:
        return [], [Failure(str(root), f"cannot read dataset root {root}: {exc.strerror or exc}")]
    fmt = _resolve_format(root, format)
    if isinstance(fmt, Failure):
        return [], [fmt]
    options = LoadOptions(ranges=None if ranges is None else pathlib.Path(ranges), one_based=one_based)
    if options.ranges is not None:
        problem = _ranges_problem(fmt, options.ranges)
        if problem:
            return [], [Failure(str(root), problem)]
    try:
        available = fmt.list_sequences(root, options)
    except (DatasetError, OSError) as exc:
        return [], [Failure(str(root), f"{fmt.name}: {_message(exc)}")]
    requested = None if names is None else [str(n) for n in names]
    try:
        # names become result file names: one that is not a plain path component, or one given twice
        # (two sequences would share one results file), stops everything
        for n in available:
            check_sequence_name(n, f"{root} ({fmt.name})")
        twice = sorted(n for n, count in collections.Counter(available).items() if count > 1)
        if twice:
            raise DatasetError(f"{root} ({fmt.name}): two sequences named {twice[0]!r}; rename one (a sequence's "
                               f"results file is named after it)")
        for n in requested or ():
            check_sequence_name(n, "requested sequence")
    except DatasetError as exc:
        return [], [Failure(str(root), str(exc))]
    wanted, failures = _wanted(root, fmt, available, requested)
    try:
        overrides = _attribute_overrides(root)
    except DatasetError as exc:     # the user's table cannot be applied: not the files' attributes in silence
        return [], [Failure(str(root), str(exc))]
    sequences: list[Sequence] = []
    for n in wanted:
        try:
            seq = fmt.load_sequence(root, n, options)
        except (DatasetError, OSError, ValueError) as exc:
            failures.append(Failure(n, _message(exc)))
            continue
        if n in overrides:
            seq = dataclasses.replace(seq, attributes=overrides[n])
        sequences.append(seq)
    spelling = attribute_spelling_problem({s.name: s.attributes for s in sequences})
    if spelling:        # before any tracking or scoring: per-attribute rows would split one attribute in two
        return [], [Failure(str(root), f"{fmt.name} attributes: {spelling}")]
    listed = set(available)
    stray = sorted((k for k in overrides if k not in listed), key=str.lower)
    if stray:           # an entry that overrides nothing: a sequence misspelt (the table's keys are exact names)
        warnings.warn(f"{root / ATTRIBUTE_TABLE}: {len(stray)} entr{'ies' if len(stray) > 1 else 'y'} "
                      f"name{'' if len(stray) > 1 else 's'} no sequence of the dataset "
                      f"({first_few([repr(k) for k in stray], 4)}): not used", stacklevel=2)
    return sequences, failures


def _message(exc: Exception) -> str:
    """One line for a load error: 'PATH: reason' for an OSError (not '[Errno 13] ...'), else its text."""
    return describe_os_error(exc) if isinstance(exc, OSError) else " ".join(str(exc).split())


def _ranges_problem(fmt: DatasetFormat, table: pathlib.Path) -> str | None:
    """Why the frame-range table `table` cannot be used with `fmt` (it is checked before any sequence
    loads, so a missing, unreadable or malformed table is never ignored), or None."""
    if not fmt.takes_ranges:
        return (f"frame-range table {table}: the {fmt.name} format takes none (its frames are paired with "
                f"the ground truth by its own layout)")
    try:
        entries = read_ranges(table)
    except DatasetError as exc:
        return str(exc)
    if not entries:
        return f"frame-range table {table} holds no entries"
    return None


def _resolve_format(root: pathlib.Path, format: str) -> DatasetFormat | Failure:
    """The format to read `root` with: the named one, or for 'auto' the one format whose detect()
    matches (a Failure naming the candidates when several do, or the choices when none does). An
    auto match made by default is shown as a warning (`DatasetFormat.detection_note`)."""
    if format == "auto":
        found, error = _detect(root)
        if len(found) > 1:
            return Failure(str(root), str(AmbiguousFormat(root, found)))
        if not found and error is not None:
            return Failure(str(root), f"cannot detect the dataset format of {root}: cannot read "
                                      f"{describe_os_error(error)}")
        if not found:
            return Failure(str(root), f"cannot detect the dataset format of {root}; pass one of: "
                                      f"{', '.join(format_names())}")
        format = found[0]
        note = get_format(format).detection_note(root)
        if note:
            warnings.warn(note, stacklevel=3)
    try:
        return get_format(format)
    except KeyError as exc:
        return Failure(str(format), str(exc.args[0]))


def _wanted(root: pathlib.Path, fmt: DatasetFormat, available: list[str],
            names: list[str] | None) -> tuple[list[str], list[Failure]]:
    """(names to load, failures): every available name, or the requested ones in their order without
    repeats, each requested name that is not there a Failure."""
    if names is None:
        return list(available), []
    wanted = list(dict.fromkeys(names))
    failures = [Failure(n, f"sequence {n!r} not found in {root} (format {fmt.name})") for n in wanted
                if n not in available]
    return [n for n in wanted if n in available], failures


def _attribute_overrides(root: pathlib.Path) -> dict[str, tuple[str, ...]]:
    """ROOT/attributes table's per-sequence attributes ({} without one); DatasetError naming the table when it
    cannot be read."""
    table = root / ATTRIBUTE_TABLE
    if not table.is_file():
        if table.exists() or table.is_symlink():    # a folder, a dangling link: the user's table, unreadable
            raise DatasetError(f"{table} is not a readable file (a folder or a broken link?)")
        like = sorted(p.name for p in root.iterdir() if p.name.lower() == ATTRIBUTE_TABLE.lower())
        if like:
            raise DatasetError(f"{root / like[0]}: the attribute table is read as {ATTRIBUTE_TABLE} (lower case); "
                               f"rename it")
        return {}
    return read_attribute_table(table)
