"""The command line's shared console helpers: output, exit codes, the command record.

A leaf module: it imports nothing from pwb but :mod:`pwb.env`, so every command group
(``pwb/cli/*.py``) can use it and nothing below the command line needs it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pwb import env

#: Exit status for a PwbError (bad input, missing dependency); argparse also uses 2.
EXIT_ERROR = 2


def say(*parts: object, flush: bool = False) -> None:
    """Console output of the CLI itself (results, reports); progress goes to logging.

    ``flush``: at once, for a line another program waits for (a URL to open).
    """
    print(*parts, flush=flush)  # noqa: T201


def _number(kind, text: str, lo: float, what: str):
    import math

    try:
        v = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if not (math.isfinite(v) and v >= lo):
        raise argparse.ArgumentTypeError(f"{text!r}: give {what} >= {lo:g}")
    return v


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1 (frame counts)."""
    return _number(int, text, 1, "a whole number")


def nonneg_int(text: str) -> int:
    """argparse type: a whole number >= 0 (seeds)."""
    return _number(int, text, 0, "a whole number")


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (lengths, tolerances)."""
    v = _number(float, text, 0, "a number")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a number > 0")
    return v


def add_rig_arg(p: argparse.ArgumentParser) -> None:
    """``--rig PATH`` with the reference rig as default."""
    p.add_argument("--rig", type=Path, default=env.DEFAULT_RIG, metavar="PATH",
                   help="rig file (default: %(default)s)")


@dataclass(frozen=True)
class Command:
    """One subcommand: its name, one-line help, handler and (optional) argument setup."""

    name: str
    help: str
    func: Callable[[argparse.Namespace], int]
    add_args: Callable[[argparse.ArgumentParser], None] | None = None
