"""SIGTERM handled like Ctrl-C: `sigterm_as_interrupt()` around a command makes SIGTERM raise
`Terminated` (a KeyboardInterrupt) in the main thread, so every path that keeps finished results and
removes temporaries on Ctrl-C does the same on SIGTERM.

A signal handler's exception is lost when the signal lands while Python runs a garbage-collector or
weakref callback (it prints "Exception ignored in: <function _xla_gc_callback ...>" and the program
goes on: measured with `jaxstaple track` during a JAX compile). So the handler also records the
signal, and the long loops call `check()` (a frame, a lane step, a finished sequence, the wait for a
baseline or a worker), which raises `Terminated` again while a SIGTERM is pending; the swallowed one
is not printed (its "Exception ignored" traceback would break the one-line rule).
"""
from __future__ import annotations

import contextlib
import signal
import sys
import types
from collections.abc import Iterator

__all__ = ["Terminated", "sigterm_as_interrupt", "check"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C's KeyboardInterrupt."""


_pending = False


def check() -> None:
    """Raise Terminated when a SIGTERM arrived (under `sigterm_as_interrupt`) and was not handled yet."""
    if _pending:
        raise Terminated()


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM raises `Terminated` in the main thread (and `check()` raises it
    again until the block is left: a raise inside a GC callback is swallowed). The previous handler is
    restored after. Off the main thread signals cannot be caught: nothing changes there."""
    global _pending

    def on_term(signum: int, frame: types.FrameType | None) -> None:
        global _pending
        if _pending:          # a second SIGTERM while the first is handled: let the cleanup finish
            return
        _pending = True
        raise Terminated()
    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:        # not the main thread
        yield
        return
    previous_hook = sys.unraisablehook

    def quiet_hook(unraisable: sys.UnraisableHookArgs) -> None:
        if not isinstance(unraisable.exc_value, Terminated):    # check() delivers it again
            previous_hook(unraisable)
    _pending = False
    sys.unraisablehook = quiet_hook
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        sys.unraisablehook = previous_hook
        _pending = False
