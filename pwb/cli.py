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


# --- render / run ------------------------------------------------------------------------

DEFAULT_SCENARIO = "scenes/scenarios/demo.toml"


def _args_render(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help="scenario TOML (default: %(default)s)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: out/<scenario name>)")
    p.add_argument("--bit-depth", type=int, choices=(8, 16), default=8)
    p.add_argument("--no-exr", action="store_true", help="skip the OpenEXR float copies")
    p.add_argument("--frames", type=int, default=None, help="at most this many per camera")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="under-desk camera resolution, e.g. 640x480")
    realism = p.add_mutually_exclusive_group()
    realism.add_argument("--realism", dest="realism", action="store_true", default=None)
    realism.add_argument("--no-realism", dest="realism", action="store_false")
    p.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _render(args: argparse.Namespace, *, overwrite: bool) -> Path:
    from pwb.backends import open_backend
    from pwb.record import record_backend
    from pwb.rig import parse_resolution

    opts = {}
    if args.seed is not None:
        opts["seed"] = args.seed
    if args.realism is not None:
        opts["realism"] = args.realism
    if args.resolution:
        opts["resolution"] = parse_resolution(args.resolution)
    scenario = Path(args.scenario)
    out = args.out or Path("out") / scenario.stem
    with open_backend(f"twin:{scenario}", **opts) as backend:
        total = None
        if backend.duration and backend.frame_period:
            total = len(backend.cameras) * (int(backend.duration / backend.frame_period) + 1)
        counts = record_backend(backend, out, max_frames=args.frames, bit_depth=args.bit_depth,
                                exr=not args.no_exr, overwrite=overwrite or args.overwrite,
                                progress=not args.quiet, total_hint=total)
    say(f"wrote {sum(counts.values())} frames ({', '.join(f'{k}: {v}' for k, v in counts.items())})"
        f" with ground truth to {out}/")
    say(f"play it back through the replay backend: replay:{out}")
    return out


def cmd_render(args: argparse.Namespace) -> int:
    _render(args, overwrite=False)
    return 0


def _args_run(p: argparse.ArgumentParser) -> None:
    from pwb.run import _args_run as args_run

    args_run(p)


def cmd_run(args: argparse.Namespace) -> int:
    """The main job: the live workbench on a backend (default: the twin's demo)."""
    from pwb.run import cmd_run as run

    return run(args)


# --- listen -----------------------------------------------------------------------------

def _args_listen(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=3333, help="UDP port (default: %(default)s)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default: "
                   "%(default)s; 0.0.0.0 for every interface)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="one JSON object per event and line")


def cmd_listen(args: argparse.Namespace) -> int:
    from pwb.output.listen import listen

    n = listen(args.host, args.port, duration=args.duration, as_json=args.json, out=say)
    log.info("%d TUIO events", n)
    return 0


# --- registry ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    """One subcommand: its name, one-line help, handler and (optional) argument setup."""

    name: str
    help: str
    func: Callable[[argparse.Namespace], int]
    add_args: Callable[[argparse.ArgumentParser], None] | None = None


from pwb import objects_cli as _objects_cli  # noqa: E402 (light: numpy only)
from pwb.pointing import cli as _pointing_cli  # noqa: E402 (light: numpy only)
from pwb.reconstruction import cli as _recon_cli  # noqa: E402 (light: no heavy imports)

COMMANDS: list[Command] = [
    Command("doctor", "check this machine can run the twin (LLVM 19, Mitsuba, OpenCV, ...)",
            cmd_doctor, _args_doctor),
    Command("plot-rig", "draw the rig from above and from the side into a PNG",
            cmd_plot_rig, _args_plot_rig),
    Command("render", "render a scenario on the twin to a folder (PNG, EXR, truth JSON)",
            cmd_render, _args_render),
    Command("run", "the main job: the live workbench, streaming TUIO (default: the twin's demo)",
            cmd_run, _args_run),
    Command("listen", "print TUIO add/update/remove events received on a UDP port",
            cmd_listen, _args_listen),
    Command("reconstruct", "capture shadows through a backend and build the visual hull",
            _recon_cli.cmd_reconstruct, _recon_cli._args_reconstruct),
    Command("calibrate-lights", "find the ceiling lights from a rod's shadows (writes 'lights')",
            _recon_cli.cmd_calibrate_lights, _recon_cli._args_calibrate_lights),
    Command("evaluate", "measure a mesh against a reference (Metro: max, mean, RMS)",
            _recon_cli.cmd_evaluate, _recon_cli._args_evaluate),
    Command("calibrate", "calibrate the under-desk view (background, white image, lens, desk)",
            _objects_cli.cmd_calibrate, _objects_cli._args_calibrate),
    Command("learn", "show an object to the under-desk camera and add it to the library",
            _objects_cli.cmd_learn, _objects_cli._args_learn),
    Command("calibrate-side", "calibrate the side camera from chessboards (writes 'side')",
            _pointing_cli.cmd_calibrate_side, _pointing_cli._args_calibrate_side),
    Command("point", "print the 3D pointing rays of a backend's frames",
            _pointing_cli.cmd_point, _pointing_cli._args_point),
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
