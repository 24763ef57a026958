"""SIGTERM handled like Ctrl-C, and neither lost: `sigterm_as_interrupt()` around a command makes SIGTERM
raise `Terminated` (a KeyboardInterrupt) in the main thread, so every path that keeps finished results and
removes temporaries on Ctrl-C does the same on SIGTERM.

A signal handler's exception is lost when the signal lands while Python runs a garbage-collector or
weakref callback (it prints "Exception ignored in: <function _xla_gc_callback ...>" and the program
goes on: measured with `jaxstaple track` during a JAX compile, for SIGTERM and for Ctrl-C alike). So both
handlers also record the signal, and the long loops call `check()` (a frame, a lane step, a finished
sequence, the wait for a baseline or a worker), which raises the interrupt again while one is pending
(`Terminated` for SIGTERM, KeyboardInterrupt for Ctrl-C); the swallowed one is not printed (its "Exception
ignored" traceback would break the one-line rule).
"""
from __future__ import annotations

import contextlib
import signal
import sys
import types
from collections.abc import Iterator

__all__ = ["Terminated", "sigterm_as_interrupt", "check", "held"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C's KeyboardInterrupt."""


_pending = False             # a SIGTERM arrived under sigterm_as_interrupt
_pending_ctrl_c = False      # a Ctrl-C (SIGINT) arrived under sigterm_as_interrupt


def check() -> None:
    """Raise Terminated when a SIGTERM arrived (under `sigterm_as_interrupt`), KeyboardInterrupt when a
    Ctrl-C did: the exception of either may have been swallowed by a callback."""
    if _pending:
        raise Terminated()
    if _pending_ctrl_c:
        raise KeyboardInterrupt()


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM raises `Terminated` in the main thread (and `check()` raises it
    again until the block is left: a raise inside a GC callback is swallowed). The previous handler is
    restored after; so is Ctrl-C's, which raises KeyboardInterrupt as Python's own does and is recorded for
    `check()` the same way. Off the main thread signals cannot be caught: nothing changes there."""
    global _pending, _pending_ctrl_c

    def on_term(signum: int, frame: types.FrameType | None) -> None:
        global _pending
        if _pending:          # a second SIGTERM while the first is handled: let the cleanup finish
            return
        _pending = True
        raise Terminated()

    def on_ctrl_c(signum: int, frame: types.FrameType | None) -> None:
        global _pending_ctrl_c
        _pending_ctrl_c = True
        raise KeyboardInterrupt()       # every Ctrl-C, as Python's default handler (a second one ends a cleanup)
    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:        # not the main thread
        yield
        return
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:      # not a handler of the caller's own (or SIG_IGN)
        signal.signal(signal.SIGINT, on_ctrl_c)
    previous_hook = sys.unraisablehook

    def quiet_hook(unraisable: sys.UnraisableHookArgs) -> None:
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):    # check() delivers it again
            previous_hook(unraisable)
    _pending = _pending_ctrl_c = False
    sys.unraisablehook = quiet_hook
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_int)
        sys.unraisablehook = previous_hook
        _pending = _pending_ctrl_c = False


@contextlib.contextmanager
def held() -> Iterator[None]:
    """While the block runs, Ctrl-C and SIGTERM are only recorded; after it, the first one that arrived is
    raised (KeyboardInterrupt, `Terminated`). For blocks an exception must not land in: a raise inside a
    native module's import (jaxlib's) aborted the process or crashed it (measured: SIGABRT, SIGSEGV, or a
    half-imported jax and exit 1 for a Ctrl-C in the first half second of `jaxstaple eval`). Off the main
    thread nothing changes."""
    arrived: list[int] = []

    def record(signum: int, frame: types.FrameType | None) -> None:
        arrived.append(signum)
    try:
        # a signal the process ignores (SIG_IGN: a shell's background job) stays ignored
        previous = {sig: signal.signal(sig, record) for sig in (signal.SIGINT, signal.SIGTERM)
                    if signal.getsignal(sig) is not signal.SIG_IGN}
    except ValueError:        # not the main thread
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if arrived:
        raise Terminated() if arrived[0] == signal.SIGTERM else KeyboardInterrupt()
