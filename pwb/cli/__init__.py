"""The ``pwb`` command line: one module per command group, one registry.

Each group module (``pwb/cli/NAME.py``) defines, per subcommand, ``args_NAME(parser)`` (its
options) and ``cmd_NAME(args) -> int`` (the command), and lists them in its ``COMMANDS``;
:data:`COMMANDS` here is their concatenation in the order ``pwb --help`` shows. To add a
group, write its module and add it to :data:`GROUPS`. The group modules import only light
modules at the top (numpy, argparse); the stages they drive are imported inside the
commands, so ``pwb --help`` stays fast.

Errors deriving from :class:`pwb.errors.PwbError` are reported as ``pwb: error: <message>``
with exit status 2 and no traceback (``-v`` shows it); every other exception is a bug and
propagates. Console output goes through :func:`pwb.cli.console.say`; progress goes through
:mod:`logging`. Nothing outside ``pwb/cli/`` imports this package.
"""

from __future__ import annotations

import argparse
import logging
import sys

from pwb import __version__
from pwb.cli import lens, listen, objects, pointing, reconstruction, render, run, tools
from pwb.cli.console import EXIT_ERROR, Command, say
from pwb.errors import PwbError

__all__ = ["COMMANDS", "Command", "EXIT_ERROR", "build_parser", "main", "say"]

log = logging.getLogger("pwb")

#: The command groups, in the order their commands appear in ``pwb --help``.
GROUPS = (tools, render, run, listen, reconstruction, objects, lens, pointing)

COMMANDS: list[Command] = [c for g in GROUPS for c in g.COMMANDS]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pwb", description="The Perceptive Workbench digital twin and pipeline.")
    parser.add_argument("--version", action="version", version=f"pwb {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-v info, -vv debug); also shows tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for c in COMMANDS:
        p = sub.add_parser(c.name, help=c.help, description=c.help)
        if c.add_args is not None:
            c.add_args(p)
        p.set_defaults(func=c.func)
    return parser


def _setup_logging(verbosity: int) -> None:
    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s",
                        stream=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand, return its exit status."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "extra_ok", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    _setup_logging(args.verbose)
    try:
        return int(args.func(args))
    except PwbError as e:
        if args.verbose:
            log.exception("traceback")
        print(f"pwb: error: {e}", file=sys.stderr)  # noqa: T201
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("pwb: interrupted", file=sys.stderr)  # noqa: T201
        return 130


if __name__ == "__main__":
    sys.exit(main())
