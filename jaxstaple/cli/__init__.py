"""The `jaxstaple` command: track, demo, eval, sweep, report, show, export. `cli.parser` parses every
command (`add_sweep_parser`, `add_show_parser` and `add_export_parser` build those three subcommands for a
caller's own argparse too), `cli.commands` calls the layer that does the work and prints what it did.

Bad input ends with a one-line message on stderr and exit code 2 (`errors.UserError`, an OSError
named by path, or an argument error); Ctrl-C keeps what was written and exits 130, SIGTERM does the
same with exit code 143 (128 + 15, what a shell reports for a process SIGTERM ended, so a script
sees one code whether or not the handler ran in time): a one-line message, temporaries removed,
finished results kept. Outputs are staged (`io.outputs.StagedFile`): an existing file is replaced only
when the run that writes it succeeds or is interrupted, never cut short by a failure.
"""
from __future__ import annotations

import os
import sys

from ..io.errors import UserError, one_line, one_line_warnings
from ..io.interrupts import held, sigterm_as_interrupt
from ..run.compilation_cache import enable_compilation_cache
from ..run.track import EXIT_INTERRUPTED, EXIT_STDOUT_CLOSED, EXIT_TERMINATED, interrupt_code
from .commands import cmd_export, cmd_show, cmd_sweep, interrupted_words
from .flags import parse_box
from .parser import add_export_parser, add_show_parser, add_sweep_parser, build_parser, join_negative_values
from .streams import PipeSafeStdout, cache_note, fresh_line

__all__ = ["main", "eval_main", "parse_box", "add_sweep_parser", "add_show_parser", "add_export_parser",
           "cmd_sweep", "cmd_show", "cmd_export", "UserError"]


def eval_main(argv: list[str] | None = None) -> int:
    """`jaxstaple eval ARGV...`: 0 when every sequence ran, 1 when some failed (the others have their
    results), 2 with a one-line message for unusable arguments."""
    return main(["eval", *(sys.argv[1:] if argv is None else argv)])


def main(argv: list[str] | None = None) -> int:
    """`jaxstaple ARGV...`: parse, run the command, return its exit code (2 for bad input, with one line
    on stderr; 130 for Ctrl-C and 143 for SIGTERM before the command's own handler took over).
    Run as the `jaxstaple` program (argv None), an interrupted command ends the process at once after its
    message (`os._exit`, streams flushed, every output already committed): an interrupt during a compile
    leaves XLA's threads running, and the interpreter's shutdown beside them ended in a segfault (exit 139)
    or an abort (134) instead of 130 / 143."""
    closed = [name for name in ("stdout", "stderr") if getattr(sys, name) is None]
    for name in closed:                     # started with the stream closed (`>&-`): nothing to print to
        setattr(sys, name, open(os.devnull, "w"))
    # SIGTERM and Ctrl-C recorded from the start (a Ctrl-C while the parser or the compilation cache's set-up
    # runs, swallowed by JAX's GC callback, stops the command at its first check)
    with sigterm_as_interrupt():
        try:
            code = _main(argv, stdout_closed="stdout" in closed)
        except KeyboardInterrupt as exc:      # before the command started
            print(f"{fresh_line()}jaxstaple: {interrupted_words(exc)}", file=sys.stderr)
            code = interrupt_code(exc)
    if argv is None and code in _INTERRUPT_CODES:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    return code


_INTERRUPT_CODES = (EXIT_INTERRUPTED, EXIT_STDOUT_CLOSED, EXIT_TERMINATED)


def _main(argv: list[str] | None, stdout_closed: bool = False) -> int:
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    prog = "jaxstaple eval" if argv[:1] == ["eval"] else "jaxstaple"
    try:
        args = build_parser().parse_args(argv)
    except UserError as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except SystemExit as exc:       # -h / --help
        return int(exc.code or 0)
    if stdout_closed and getattr(args, "jsonl", None) == "-":     # the stream asked for would go nowhere
        print(f"{prog}: error: --jsonl -: stdout is closed (the program was started with >&-): name a file for "
              f"--jsonl, or give it a stdout", file=sys.stderr)
        return 2
    with held():      # imports jax: a signal raised inside jaxlib's native imports aborted the process
        enable_compilation_cache(cache_note)
    one_line_warnings(fresh_line)
    stdout = sys.stdout
    sys.stdout = PipeSafeStdout(stdout)
    try:
        return args.func(args)
    except (UserError, ValueError, OSError) as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:      # before any output was started (a command's own handler says more)
        print(f"{fresh_line()}{prog}: {interrupted_words(exc)}", file=sys.stderr)
        return interrupt_code(exc)
    finally:
        sys.stdout = stdout
