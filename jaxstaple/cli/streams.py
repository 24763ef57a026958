"""What the CLI writes through: stdout that survives a reader going away (`PipeSafeStdout`),
`fresh_line` for messages after a progress bar, and `cache_note` for the compilation cache's one line."""
from __future__ import annotations

import os
import sys
from typing import TextIO

__all__ = ["PipeSafeStdout", "fresh_line", "cache_note"]


def fresh_line() -> str:
    """A newline when a progress bar may be half drawn on a terminal stderr."""
    return "\n" if getattr(sys.stderr, "isatty", lambda: False)() else ""


def cache_note(line: str) -> None:
    """The compilation cache's one line (`run.compilation_cache.enable_compilation_cache`), on stderr."""
    print(f"{fresh_line()}jaxstaple: note: {line}", file=sys.stderr, flush=True)


class PipeSafeStdout:
    """sys.stdout for the length of one command: a reader that goes away (`jaxstaple eval ... | head -1`)
    makes the rest of the command's output vanish instead of aborting it half way with "Broken pipe"
    (its files are written all the same, and the exit code is the command's own)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream, self.broken = stream, False

    def _gone(self) -> None:
        self.broken = True
        try:        # fd 1 onto /dev/null, so that the interpreter's last flush cannot fail either
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)
        except (OSError, ValueError, AttributeError):
            pass

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._gone()

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)
