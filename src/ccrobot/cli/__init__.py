"""Command-line interface: each subcommand parses flags, calls one library function, prints or
writes. Units at this edge are designer units (mm, deg, N); inside everything is SI.

Run ``ccrobot --help`` for the list of subcommands. Exit codes (docs/files-and-errors.md):

====  ==================================================================================
0     done
1     done, but some cases did not converge (the results say which)
2     bad input or usage: a flag, a value, an input file (missing, unreadable content, not
      a regular file, too large), an output that exists (pass ``--force``) or is an input
3     I/O error while writing or reading: unwritable folder, full disk, output is a folder
4     ``run``: the run ended in a safe state (the watchdog tripped; the summary names why)
5     ``run``: the run produced no valid estimate
6     an optional extra the command needs is not installed (the message names it and the
      ``pip install 'ccrobot[...]'`` line)
70    internal error (a bug): one line and a hint; the traceback with ``--debug`` or
      ``CCROBOT_DEBUG=1``
130   interrupted (Ctrl-C); outputs are written atomically, so none is left half-written
143   ``run`` ended by SIGTERM (its log and statistics written, as for Ctrl-C)
====  ==================================================================================
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback

from ccrobot import __version__, _numba_cache, progress
from ccrobot.cli._streams import numpy_warnings_hidden, stdout_closed
from ccrobot.cli.bench import add_bench_parser
from ccrobot.cli.calibrate import add_calibrate_parser
from ccrobot.cli.compare import add_compare_parser
from ccrobot.cli.control import add_control_parser
from ccrobot.cli.estimate import add_estimate_parser
from ccrobot.cli.experiment import add_experiment_parser
from ccrobot.cli.identify import add_identify_parser
from ccrobot.cli.interop import add_interop_parsers
from ccrobot.cli.recover import add_recover_parser
from ccrobot.cli.run import add_run_parser
from ccrobot.cli.solve import add_solve_parsers
from ccrobot.cli.sweep import add_sweep_parser

__all__ = [
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_IO",
    "EXIT_MISSING_EXTRA",
    "EXIT_NO_ESTIMATE",
    "EXIT_SAFE_STATE",
    "EXIT_NOT_CONVERGED",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "build_parser",
    "exit_code_of",
    "main",
]

EXIT_OK = 0
EXIT_NOT_CONVERGED = 1
EXIT_USAGE = 2
EXIT_IO = 3
EXIT_SAFE_STATE = 4  # ``run``: ended in a safe state
EXIT_NO_ESTIMATE = 5  # ``run``: no valid estimate
EXIT_MISSING_EXTRA = 6  # an optional extra is not installed
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # ``run`` ended by SIGTERM (128 + 15)
#: The first-run notice's estimate of the compile [s]: `ccrobot demo` on a fresh clone of the
#: 2-core development machine spent 22 s of CPU compiling (108 s of wall time at a load of
#: 15-18 from other jobs); rounded up for an idle machine (docs/cli.md, "The first-run notice").
FIRST_COMPILE_S = 30
#: Longest error message printed (characters); longer ones are cut with a count.
MAX_MESSAGE = 1000


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ccrobot",
        description="Statics, sensing and perception for capstan-driven notched continuum robots.",
        epilog="exit codes: 0 done, 1 some cases did not converge, 2 bad input or usage, "
        "3 I/O error, 4 run ended in a safe state, 5 run made no valid estimate, "
        "6 an optional extra is not installed, 70 internal error (please report it), 130 interrupted (143 SIGTERM)",
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error (or CCROBOT_DEBUG=1)"
    )
    parser.add_argument("--version", action="version", version=f"ccrobot {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # one module per command group; each registers its own subcommands
    add_solve_parsers(sub)
    add_bench_parser(sub)
    add_calibrate_parser(sub)
    add_compare_parser(sub)
    add_estimate_parser(sub)
    add_experiment_parser(sub)
    add_run_parser(sub)
    add_control_parser(sub)
    add_recover_parser(sub)
    add_identify_parser(sub)
    add_sweep_parser(sub)
    add_interop_parsers(sub)
    _add_output_flags(parser)
    return parser


def _add_output_flags(parser: argparse.ArgumentParser) -> None:
    """``--quiet`` and ``--json`` on every command (docs/cli.md), unless it has its own."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _add_output_flags(child)
    if "func" not in parser._defaults:
        return
    flags = parser._option_string_actions
    if "--quiet" not in flags:
        parser.add_argument("--quiet", action="store_true", help="no progress or notices on stderr")
    if "--json" not in flags:
        parser.add_argument(
            "--json",
            action="store_true",
            help="progress and notices as one JSON object per line on stderr",
        )


def _kernels_cold() -> bool:
    """No compiled kernel is cached yet for this source (the next kernel call compiles)."""
    return _numba_cache.is_cold()


def _configure_output(args: argparse.Namespace) -> None:
    """Progress mode from ``--quiet`` / ``--json``, then the first-run notice if the compiled
    kernels are not cached yet."""
    if getattr(args, "quiet", False) is True:
        progress.configure("quiet")
    elif getattr(args, "json", False) is True:
        progress.configure("json")
    else:
        progress.configure("text")
    if _kernels_cold():
        progress.notice(
            f"compiling kernels, first run only, about {FIRST_COMPILE_S} s", kind="compile"
        )


def exit_code_of(exc: BaseException) -> int:
    """The exit code of an exception that ended a command (the one mapping of the CLI)."""
    from ccrobot.extras import MissingExtraError
    from ccrobot.files import WriteError

    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(exc, MissingExtraError):
        return EXIT_MISSING_EXTRA  # the message names the extra to install
    if isinstance(exc, WriteError):
        return EXIT_IO
    if isinstance(exc, FileExistsError | FileNotFoundError):
        return EXIT_USAGE  # an output that exists (use --force) or an input that does not
    if isinstance(exc, OSError):
        return EXIT_IO
    if isinstance(exc, ValueError | KeyError):
        return EXIT_USAGE
    return EXIT_INTERNAL


def _message(exc: BaseException) -> str:
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    else:
        text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and type(exc).__str__ is OSError.__str__:
        name = exc.filename
        if name is not None:
            text = f"{str(name)!r}: {exc.strerror or text}"
    text = " ".join(text.split()) if "\n" not in text.strip() else text.strip()
    if len(text) > MAX_MESSAGE:
        text = text[:MAX_MESSAGE] + f"... ({len(text) - MAX_MESSAGE} more characters)"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get("CCROBOT_DEBUG", "") not in ("", "0")
    _configure_output(args)
    try:
        with numpy_warnings_hidden():
            return int(args.func(args) or 0)
    except (Exception, KeyboardInterrupt) as exc:
        if stdout_closed(exc):
            return EXIT_OK  # the reader closed the pipe (| head): not an error
        code = exit_code_of(exc)
        prog = f"ccrobot {args.command}"
        if debug:
            traceback.print_exc()
        if code == EXIT_INTERRUPTED:
            print(f"{prog}: interrupted", file=sys.stderr)
        elif code == EXIT_INTERNAL:
            print(
                f"{prog}: internal error: {type(exc).__name__}: {_message(exc)}\n"
                f"{prog}: this is a bug; please report it with the output of "
                f"`ccrobot --debug {' '.join(argv if argv is not None else sys.argv[1:])}`",
                file=sys.stderr,
            )
        else:
            kind = "I/O error" if code == EXIT_IO else "error"
            if code == EXIT_MISSING_EXTRA:
                kind = "missing extra"
            print(f"{prog}: {kind}: {_message(exc)}", file=sys.stderr)
        return code


def entry() -> int:
    """The ``ccrobot`` console script and ``python -m ccrobot``: :func:`main`, then a quick
    interpreter exit.

    At exit CPython collects every reference cycle and tears down every module; with the
    compiled kernels loaded that was most of a Ctrl-C of ``ccrobot run``: the process spent
    0.66-0.98 s of CPU after the signal, 0.14 s without the collection, and ended 2.8-3.1 s
    after it at load 11-15 on the 2-core machine while the run itself had returned after
    0.1-0.2 s (tests/runtime/test_exit_codes.py). Freezing the garbage collector skips the cycle collection only:
    every command has closed its outputs when :func:`main` returns (atomic writes, the runtime
    log's close, figures closed), atexit handlers still run, non-daemon threads are still
    joined and stdout / stderr are flushed as usual; what only a cycle holds is left to the OS.
    Not done in :func:`main`, which tests call in their own process.
    """
    import gc

    code = main()
    gc.disable()
    gc.freeze()
    return code
