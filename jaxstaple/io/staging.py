"""Output files that never damage what the user already has.

A `StagedFile` is written under a temporary name in the target's own folder and renamed over the
target only by `commit()` (os.replace: atomic on one file system), so a run that fails half way
leaves an existing file exactly as it was. `writable_folder` checks a folder before any work starts
and says in one line why it cannot be used. New files get the mode `open()` would give them
(0o666 less the umask), not mkstemp's 0o600.
"""
from __future__ import annotations

import os
import pathlib
import tempfile

from .errors import UserError

__all__ = ["StagedFile", "writable_folder", "check_output_file", "file_mode", "dangling_link"]


def file_mode() -> int:
    """0o666 less the process umask (read without changing it for longer than two calls)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def dangling_link(path) -> str | None:
    """'P is a symbolic link to T, which does not exist' for the first of `path` and its parents that is
    such a link (mkdir would only say "File exists"), else None."""
    path = pathlib.Path(path)
    for p in [path, *path.parents]:
        if p.is_symlink() and not p.exists():
            return f"{p} is a symbolic link to {os.readlink(p)}, which does not exist"
        if p.exists():
            return None
    return None


def writable_folder(folder, what: str = "output folder") -> pathlib.Path:
    """Create `folder` (and its parents) if needed and prove it takes new files; UserError naming
    the path and the reason otherwise (a file in the way, a dangling symbolic link, a read-only or
    full file system)."""
    folder = pathlib.Path(folder)
    dangling = dangling_link(folder)
    if dangling:
        raise UserError(f"{what} {folder}: {dangling}")
    for parent in [folder, *folder.parents]:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"{what} {folder}: {parent} is a file, not a folder")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".jaxstaple-probe.", dir=folder)
    except OSError as exc:
        raise UserError(f"{what} {folder}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
    return folder


def check_output_file(path, what: str = "output") -> pathlib.Path:
    """`path` when a file can be written there: not a folder, its folder writable (UserError otherwise)."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise UserError(f"{what} {path} is a folder; name a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError(f"{what} {path}: the file is read-only")
    writable_folder(path.parent if str(path.parent) else pathlib.Path("."), f"{what} folder")
    return path


class StagedFile:
    """A file written as `.<name>.<random><suffix>` next to `path` and renamed into place by commit().

    `.temp` is the temporary path (for writers that need a path, e.g. cv2.VideoWriter); `open()`
    gives a text handle on it. `discard()` removes it. Both are idempotent."""

    def __init__(self, path, what: str = "output"):
        self.path = check_output_file(path, what)
        try:
            fd, temp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=self.path.suffix or ".tmp",
                                        dir=self.path.parent if str(self.path.parent) else ".")
        except OSError as exc:      # name the file asked for, not the temporary one
            raise UserError(f"{what} {self.path}: cannot write there ({exc.strerror or exc})") from None
        os.fchmod(fd, file_mode())
        os.close(fd)
        self.temp = pathlib.Path(temp)
        self._handle = None
        self.done = False

    def open(self):
        """A text handle writing the temporary file (line buffered)."""
        if self._handle is None:
            self._handle = open(self.temp, "w", buffering=1)
        return self._handle

    def _close(self):
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def commit(self) -> pathlib.Path:
        """Flush, fsync and rename the temporary file over `path`."""
        if self.done:
            return self.path
        try:
            if self._handle is not None:
                self._handle.flush()
                os.fsync(self._handle.fileno())
            self._close()
            os.replace(self.temp, self.path)
        except OSError as exc:      # a full disk says ENOSPC without a name: give the target's
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None
        self.done = True
        return self.path

    def discard(self) -> None:
        """Remove the temporary file; `path` is left as it was."""
        if self.done:
            return
        try:
            self._close()
        except OSError:             # closing flushes: on a full disk that fails again, and it no longer matters
            self._handle = None
        finally:
            self.done = True
            try:
                os.unlink(self.temp)
            except FileNotFoundError:
                pass
