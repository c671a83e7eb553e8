"""Parsers for command-line values in designer units (shared by the command modules)."""

from __future__ import annotations

import argparse


def parse_tension(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--tension {text!r}: expected NAME=NEWTONS, e.g. C1=5")
    try:
        return name.strip().upper(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--tension {text!r}: {value!r} is not a number of newtons") from None


def parse_vector(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        vec = tuple(float(p) for p in parts)
    except ValueError:
        vec = ()
    if len(vec) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers like 0,0.5,-0.2")
    return vec


def add_force(parser: argparse.ArgumentParser) -> None:
    """The ``--force`` flag of every command that writes files."""
    parser.add_argument(
        "--force", action="store_true", help="replace existing output files (default: refuse)"
    )


def comma_list(text: str | None, flag: str) -> tuple[str, ...] | None:
    """The names of a comma-separated flag value; None when the flag was not given. An empty
    value (``--cases ""``) is an error, never "all": leave the flag out for all."""
    if text is None:
        return None
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    if not names:
        raise ValueError(
            f"{flag} {text!r}: names nothing; give a comma-separated list, or leave {flag} "
            "out for the default"
        )
    return names
