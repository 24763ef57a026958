"""The `jaxstaple` program (pyproject's [project.scripts]): `jaxstaple.cli.main`, its modules imported with
Ctrl-C and SIGTERM held (`io.interrupts.held`), so a signal in the first half second (the command's imports
take ~0.6 s: OpenCV, NumPy, JAX) ends in the one line and exit code of any interrupt (130, 143) instead of a
traceback, or a crash inside a native module's import."""
from __future__ import annotations

import sys


def main() -> int:
    from .io.interrupts import held
    try:
        with held():
            from . import cli
    except KeyboardInterrupt as exc:
        from .io.interrupts import Terminated
        print("jaxstaple: " + ("terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"),
              file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    return cli.main()
