"""Command-line interface: each subcommand parses flags, calls one library function, prints or
writes. Units at this edge are designer units (mm, deg, N); inside everything is SI.

Run ``ccrobot --help`` for the list of subcommands.
"""

from __future__ import annotations

import argparse
import sys

from ccrobot.cli.bench import add_bench_parser
from ccrobot.cli.calibrate import add_calibrate_parser
from ccrobot.cli.compare import add_compare_parser
from ccrobot.cli.experiment import add_experiment_parser
from ccrobot.cli.solve import add_solve_parsers

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ccrobot",
        description="Statics, sensing and perception for capstan-driven notched continuum robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # one module per command group; each registers its own subcommands
    add_solve_parsers(sub)
    add_bench_parser(sub)
    add_calibrate_parser(sub)
    add_compare_parser(sub)
    add_experiment_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"ccrobot {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
