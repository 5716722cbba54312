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
