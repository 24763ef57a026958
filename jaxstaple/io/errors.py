"""The one user-error type of jaxstaple and the one formatter that turns any error into one line.

A `UserError` is something the user can fix (a bad argument, a damaged file, an unwritable folder).
The command line prints `one_line(exc)` and exits with code 2; library callers catch it as the
`ValueError` it is. A `WorkerError` is not the user's: a worker process or Ray actor of a run
died (the command line exits 1).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import TextIO

__all__ = ["UserError", "DatasetError", "WorkerError", "one_line", "message", "describe_os_error", "one_line_warnings"]


class UserError(ValueError):
    """A problem with the user's input or environment, described in one line that names it."""


class DatasetError(UserError):
    """Bad dataset input (missing or unparseable file, frame/box mismatch); the message names the file."""


class WorkerError(RuntimeError):
    """A worker process or Ray actor died or raised outside any one sequence; every worker was stopped
    and the finished sequences' result files are kept (a rerun resumes). Not a user's error: the
    command line exits 1."""


def describe_os_error(exc: OSError) -> str:
    """'PATH: reason' for an OSError (e.g. '/ro/out.txt: Permission denied'), without errno noise."""
    reason = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
    if exc.filename is not None:
        target = f" -> {exc.filename2}" if getattr(exc, "filename2", None) else ""
        return f"{exc.filename}{target}: {reason}"
    return reason


def one_line(exc: BaseException) -> str:
    """The message of `exc` on one line. OSErrors read 'PATH: reason'; errors that are not a
    user's (not a ValueError or OSError) keep their type name, so a bug still looks like one."""
    if isinstance(exc, OSError):
        return describe_os_error(exc)
    text = " ".join(str(exc).split())
    if isinstance(exc, (ValueError, KeyError)) and text:
        return text.strip("'\"") if isinstance(exc, KeyError) else text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def message(exc: BaseException) -> str:
    """The message of `exc` on one line as it stands (its type name when it has none): the text a failed
    sequence of a batch run records, whatever raised it."""
    return " ".join(str(exc).split()) or type(exc).__name__


def one_line_warnings(fresh_line: Callable[[], str] = lambda: "") -> None:
    """From now on in this process, warnings raised by jaxstaple itself (a format detection note, the Color
    Names fallback) print as one `jaxstaple: warning: ...` line on stderr instead of Python's two-line
    file:line format (the CLI and its worker processes call it); other libraries' warnings, and the warning
    filters (-W error), are left as they are. `fresh_line()`: a prefix, e.g. a newline after a half-drawn
    progress bar. Installing it twice is one hook."""
    import pathlib
    import sys
    import warnings
    package = str(pathlib.Path(__file__).resolve().parent.parent)
    previous = warnings.showwarning
    if getattr(previous, "_jaxstaple_one_line", False):
        return

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        name = str(filename)
        if name != "jaxstaple" and not name.startswith(package):
            return previous(message, category, filename, lineno, file, line)
        print(f"{fresh_line()}jaxstaple: warning: {' '.join(str(message).split())}",
              file=sys.stderr if file is None else file, flush=True)
    show._jaxstaple_one_line = True     # type: ignore[attr-defined]  # marks the hook (installed once)
    warnings.showwarning = show


def shown_name(name: str) -> str:
    """A file name as a message and report.md can hold it: bytes that are not UTF-8 (surrogate escapes of a
    Linux file name) and control characters (a newline) written as escapes, as repr() writes them."""
    name = name.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    return "".join(repr(c)[1:-1] if not c.isprintable() else c for c in name)


def is_utf8_text(text: str) -> bool:
    """Whether `text` can be written as UTF-8 (a Linux file name that is not holds surrogate escapes): what
    report.json, report.md and OpenCV's writers need of a name or a path."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def first_few(names: list[str], n: int = 3) -> str:
    """The first `n` of `names` for a one-line message, ', ...' after them when there are more."""
    return ", ".join(names[:n]) + (", ..." if len(names) > n else "")
