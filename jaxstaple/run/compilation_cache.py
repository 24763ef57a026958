"""JAX's persistent compilation cache for the runs of a command: `enable_compilation_cache(note)`.

The cache keeps compiled programs between runs, so a second run skips most of the compile. Its problems
(a folder that cannot be written, an entry JAX fails to read or write) are one line each, once per
command, handed to `note` (the CLI prints it on stderr).
"""
from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from types import ModuleType
    from typing import TextIO

__all__ = ["enable_compilation_cache", "CACHE_ENV"]

CACHE_ENV = "JAXSTAPLE_CACHE_DIR"
_ADVICE = f"set {CACHE_ENV} to a writable folder, or to '' to turn the cache off"

# the process's cache state: the folder in use, why it cannot be used, whether this command's one line was
# said, whether the listener and the warning hook are installed (once per process), and who says the line
_NOTE: dict = {"folder": None, "problem": None, "said": False, "installed": False, "note": None}


def enable_compilation_cache(note: Callable[[str], None]) -> None:
    """Persist compiled programs in JAXSTAPLE_CACHE_DIR (default ~/.cache/jaxstaple/jax; an empty string
    disables it). The folder is tried first (created, a probe file written): one that cannot be written (an
    unwritable or full HOME) leaves the cache off, said in one line at the first compile (so a refused
    command still prints only its error); a cache entry JAX fails to read or write later (the disk fills) is
    one line, once, instead of JAX's two-line warning per entry. `note(line)` says each line
    ('compiled programs are not cached (PATH: reason); set JAXSTAPLE_CACHE_DIR ...')."""
    _NOTE.update(folder=None, problem=None, said=False, note=note)
    folder = os.environ.get(CACHE_ENV, os.path.join(os.path.expanduser("~"), ".cache", "jaxstaple", "jax"))
    if not folder:
        return
    problem = _cache_folder_problem(folder)
    try:
        import jax
        if problem is None:
            jax.config.update("jax_compilation_cache_dir", folder)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        _NOTE.update(folder=folder, problem=problem)
        _install_cache_notes(jax)
    except Exception:   # an unwritable home must never stop tracking
        pass


def _cache_folder_problem(folder: str) -> str | None:
    """'PATH: reason' when the cache folder cannot be created or written (a probe file), else None."""
    import tempfile

    from ..io.errors import describe_os_error
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=folder)
        try:
            os.write(fd, b"\0" * 4096)      # a full disk refuses the bytes, not always the file
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        return describe_os_error(exc)
    return None


def _say_cache_note(what: str) -> None:
    """The one line about the compilation cache (`what` happened), at most once per command."""
    if _NOTE["said"] or _NOTE["note"] is None:
        return
    _NOTE["said"] = True
    _NOTE["note"](f"{what}; {_ADVICE}")


def _install_cache_notes(jax: ModuleType) -> None:
    """Once per process: a compile listener that says why the cache is off (at the first compile), and a
    showwarning hook that turns JAX's cache-entry warnings into that one line (others pass on unchanged)."""
    if _NOTE["installed"]:
        return
    _NOTE["installed"] = True
    import warnings

    def on_compile(event: str, *args: object, **kwargs: object) -> None:
        if "compile" in event and _NOTE["problem"] is not None:
            _say_cache_note(f"compiled programs are not cached ({_NOTE['problem']})")
    jax.monitoring.register_event_duration_secs_listener(on_compile)
    previous = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int, file: TextIO | None = None,
             line: str | None = None) -> None:
        text = str(message)
        if "persistent compilation cache" not in text:
            return previous(message, category, filename, lineno, file, line)
        if _NOTE["folder"] is not None:     # e.g. "OSError: [Errno 28] No space left on device: ..."
            reason = " ".join(text.split(": ", 1)[-1].split())
            _say_cache_note(f"the compilation cache in {_NOTE['folder']} failed ({reason}): what it misses "
                            f"compiles again")
    warnings.showwarning = show
