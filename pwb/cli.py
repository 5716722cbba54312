"""The ``pwb`` command line: one small ``cmd_NAME(args) -> int`` per subcommand.

To add a command, write ``cmd_NAME`` (and, if it takes options, ``_args_NAME(parser)``) and
add one :class:`Command` line to :data:`COMMANDS`. Errors deriving from
:class:`pwb.errors.PwbError` are reported as ``pwb: error: <message>`` with exit status 2 and
no traceback (``-v`` shows it); every other exception is a bug and propagates.
Console output goes through :func:`say`; progress goes through :mod:`logging`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pwb import __version__, env
from pwb.errors import PwbError

log = logging.getLogger("pwb")

#: Exit status for a PwbError (bad input, missing dependency); argparse also uses 2.
EXIT_ERROR = 2
DEFAULT_RIG_PLOT = env.REPO_ROOT / "docs" / "rig.png"


def say(*parts: object) -> None:
    """Console output of the CLI itself (results, reports); progress goes to logging."""
    print(*parts)  # noqa: T201


def _add_rig_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rig", type=Path, default=env.DEFAULT_RIG, metavar="PATH",
                   help="rig file (default: %(default)s)")


# --- doctor -----------------------------------------------------------------------------

def _args_doctor(p: argparse.ArgumentParser) -> None:
    _add_rig_arg(p)


def cmd_doctor(args: argparse.Namespace) -> int:
    from pwb import doctor

    return doctor.main(args.rig, out=sys.stdout)


# --- plot-rig ---------------------------------------------------------------------------

def _args_plot_rig(p: argparse.ArgumentParser) -> None:
    _add_rig_arg(p)
    p.add_argument("--out", type=Path, default=DEFAULT_RIG_PLOT, metavar="PNG",
                   help="output PNG (default: %(default)s)")


def cmd_plot_rig(args: argparse.Namespace) -> int:
    from pwb.rig import load_rig
    from pwb.rigplot import FIG_SIZE_PX, plot_rig

    rig = load_rig(args.rig)
    out = plot_rig(rig, args.out)
    say(f"wrote {out} ({FIG_SIZE_PX[0]}x{FIG_SIZE_PX[1]} px, {out.stat().st_size // 1024} kB)")
    return 0


# --- placeholders the pipeline will fill -----------------------------------------------

def _args_passthrough(p: argparse.ArgumentParser) -> None:
    p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def _not_implemented(args: argparse.Namespace) -> int:
    raise SystemExit(f"pwb {args.command}: not implemented yet")


cmd_render = _not_implemented
cmd_run = _not_implemented


# --- registry ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    """One subcommand: its name, one-line help, handler and (optional) argument setup."""

    name: str
    help: str
    func: Callable[[argparse.Namespace], int]
    add_args: Callable[[argparse.ArgumentParser], None] | None = None


COMMANDS: list[Command] = [
    Command("doctor", "check this machine can run the twin (LLVM 19, Mitsuba, OpenCV, ...)",
            cmd_doctor, _args_doctor),
    Command("plot-rig", "draw the rig from above and from the side into a PNG",
            cmd_plot_rig, _args_plot_rig),
    Command("render", "render frames from the twin (not implemented yet)", cmd_render,
            _args_passthrough),
    Command("run", "run the pipeline on a backend (not implemented yet)", cmd_run,
            _args_passthrough),
]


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
    args = build_parser().parse_args(argv)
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
