"""``pwb calibrate`` and ``pwb learn``: the object pipeline's commands.

- ``pwb calibrate [--backend URL] [--out DIR] [--resolution WxH]`` plays the calibration
  sequence (default ``twin:scenes/scenarios/calibrate.toml``: empty desk, white card
  sweep, chessboards on the glass; :func:`pwb.calibration.sessions.calibrate_under_session`)
  and writes the ``under`` section of the calibration folder.
- ``pwb learn NAME [--backend URL] [--calibration DIR] [--library FILE]`` shows one object
  to the camera and adds it to the object library (default ``DIR/objects.json``;
  :func:`pwb.tracking.learning.learn_object`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pwb.cli.console import Command, nonneg_int, say
from pwb.rig import parse_resolution

DEFAULT_CALIBRATION = Path("calibration")
DEFAULT_CALIBRATE_SCENARIO = "scenes/scenarios/calibrate.toml"
LIBRARY_FILE = "objects.json"


def args_calibrate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", default=f"twin:{DEFAULT_CALIBRATE_SCENARIO}", metavar="URL",
                   help="what plays the calibration sequence (default: %(default)s)")
    p.add_argument("--out", type=Path, default=DEFAULT_CALIBRATION, metavar="DIR",
                   help="calibration folder (default: %(default)s)")
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="under-desk camera resolution, e.g. 640x480")
    p.add_argument("--seed", type=nonneg_int, default=0)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from pwb.calibration.sessions import calibrate_under_session

    done = calibrate_under_session(args.backend, args.out,
                                   resolution=parse_resolution(args.resolution), seed=args.seed)
    cal, counts = done.calibration, done.counts
    say(f"under-desk calibration: {counts['boards']} boards, reprojection rms "
        f"{cal.rms_px:.3f} px, k1 {cal.model.dist[0]:+.4f} k2 {cal.model.dist[1]:+.4f}, "
        f"{counts['white']} white frames, {counts['empty']} empty frames")
    say(f"wrote {done.path}")
    return 0


def args_learn(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="object name (on the twin: a library mesh, e.g. box)")
    p.add_argument("--backend", default=None, metavar="URL",
                   help="a source showing the object alone on the desk (default: the twin "
                        "placing the library mesh NAME)")
    p.add_argument("--calibration", type=Path, default=DEFAULT_CALIBRATION, metavar="DIR")
    p.add_argument("--library", type=Path, default=None, metavar="FILE",
                   help=f"object library (default: DIR/{LIBRARY_FILE})")
    p.add_argument("--seed", type=nonneg_int, default=0)


def cmd_learn(args: argparse.Namespace) -> int:
    from pwb.tracking.learning import learn_object

    done = learn_object(args.name, url=args.backend, calibration=args.calibration,
                        library_path=args.library, seed=args.seed)
    m = done.model
    say(f"learned {args.name}: {done.views} views, area {m.area * 1e6:.0f} mm^2, "
        f"symmetry {'round' if m.fold == 0 else f'{m.fold}-fold'}; "
        f"library {done.library_path} holds {done.library_size} objects")
    return 0


COMMANDS = [
    Command("calibrate", "calibrate the under-desk view (background, white image, lens, desk)",
            cmd_calibrate, args_calibrate),
    Command("learn", "show an object to the under-desk camera and add it to the library",
            cmd_learn, args_learn),
]
