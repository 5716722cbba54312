"""The ``pwb`` command line: one module per command group, one registry.

Each group module (``pwb/cli/NAME.py``) defines, per subcommand, ``args_NAME(parser)`` (its
options) and ``cmd_NAME(args) -> int`` (the command), and lists them in its ``COMMANDS``;
:data:`COMMANDS` here is their concatenation in the order ``pwb --help`` shows. To add a
group, write its module and add it to :data:`GROUPS`. The group modules import only light
modules at the top (numpy, argparse); the stages they drive are imported inside the
commands, so ``pwb --help`` stays fast.

Errors deriving from :class:`pwb.errors.PwbError` are reported as ``pwb: error: <message>``
with exit status 2 and no traceback (``-v`` shows it); an ``OSError`` (disk full, no
permission) the same way; Ctrl-C is exit 130, also inside a render; any other exception is
a bug, reported as ``pwb: error: internal error (...)`` with exit status 1 and the
traceback under ``-v``. Console output goes through :func:`pwb.cli.console.say`; progress
goes through :mod:`logging`. Nothing outside ``pwb/cli/`` imports this package.
"""

from __future__ import annotations

import argparse
import logging
import sys

from pwb import __version__
from pwb.cli import listen, objects, pointing, reconstruction, render, run, tools, view
from pwb.cli.console import EXIT_ERROR, Command, say
from pwb.errors import PwbError

__all__ = ["COMMANDS", "Command", "EXIT_ERROR", "build_parser", "main", "say"]

log = logging.getLogger("pwb")

#: The command groups, in the order their commands appear in ``pwb --help``.
GROUPS = (tools, render, run, listen, view, reconstruction, objects, pointing)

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


def _interrupt_flag():
    """A SIGINT handler that remembers it ran, then raises KeyboardInterrupt as usual.

    Mitsuba / drjit turn a KeyboardInterrupt raised inside a render into a ``RuntimeError``;
    the flag tells :func:`main` that such an error is the user's Ctrl-C, not a failure.
    """
    import signal
    import threading

    state = {"hit": False}

    def handler(signum, frame):
        state["hit"] = True
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        try:
            signal.signal(signal.SIGINT, handler)
        except ValueError:  # pragma: no cover - not the main interpreter
            pass
    return state


def _fail(msg: str, code: int = EXIT_ERROR) -> int:
    print(f"pwb: error: {msg}", file=sys.stderr)  # noqa: T201
    return code


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand, return its exit status.

    Exit status: 0 done, 2 a bad input or environment (``pwb: error: ...``, no
    traceback), 130 interrupted (Ctrl-C), 1 an internal error (a bug: the message says so;
    ``-v`` shows the traceback).
    """
    import signal

    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "extra_ok", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    _setup_logging(args.verbose)
    old_int = signal.getsignal(signal.SIGINT)
    interrupted = _interrupt_flag()
    try:
        return int(args.func(args))
    except PwbError as e:
        if args.verbose:
            log.exception("traceback")
        return _fail(str(e))
    except KeyboardInterrupt:
        print("pwb: interrupted", file=sys.stderr)  # noqa: T201
        return 130
    except RuntimeError as e:
        if interrupted["hit"]:  # Ctrl-C inside a render, wrapped by drjit
            print("pwb: interrupted", file=sys.stderr)  # noqa: T201
            return 130
        return _internal(e, args.verbose)
    except OSError as e:  # the environment: disk full, permission, missing device
        if args.verbose:
            log.exception("traceback")
        where = f"{e.filename}: " if e.filename else ""
        return _fail(f"{where}{e.strerror or e}. Fix: check the path, its permissions and "
                     "the free disk space, then run again")
    except MemoryError:
        return _fail("out of memory. Fix: use a smaller resolution, scenario or mesh")
    except Exception as e:  # noqa: BLE001 - the last line of defence: never a bare traceback
        return _internal(e, args.verbose)
    finally:
        try:
            if argv is None:  # the program itself: it exits now, its outcome is written
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
            else:  # called from Python: give the caller its handler back
                signal.signal(signal.SIGINT, old_int)
        except (ValueError, TypeError):  # pragma: no cover
            pass


def _internal(e: BaseException, verbose: int) -> int:
    if verbose:
        log.exception("traceback")
    return _fail(f"internal error ({type(e).__name__}: {e}); this is a bug in pwb. Run again "
                 "with -v for the traceback and report it", 1)


if __name__ == "__main__":
    sys.exit(main())
