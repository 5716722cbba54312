"""``pwb doctor`` and ``pwb plot-rig``: is this machine ready, and what does the rig look like."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pwb import env
from pwb.cli.console import Command, add_rig_arg, say

DEFAULT_RIG_PLOT = env.REPO_ROOT / "docs" / "rig.png"


def args_doctor(p: argparse.ArgumentParser) -> None:
    add_rig_arg(p)
    p.add_argument("--backend", metavar="URL", default=None,
                   help="bring up a rig instead of checking this machine: cameras (size, "
                   "rate), each lamp alone (no light? wired to the wrong channel?), the "
                   "lights' latency and settle time measured from the frames, exposure. "
                   "e.g. cv:under=0,side=1,lights=/dev/ttyACM0 or "
                   "twin:scenes/scenarios/bringup.toml")
    p.add_argument("--calibration", type=Path, default=Path("calibration"), metavar="DIR",
                   help="with --backend: where the measured settle time is saved for the "
                   "capture (section light_timing; default: %(default)s)")
    p.add_argument("--no-save", action="store_true",
                   help="with --backend: measure, but do not save the timing")


def cmd_doctor(args: argparse.Namespace) -> int:
    from pwb import doctor

    if args.backend:
        return doctor.bring_up_main(args.backend, None if args.no_save else args.calibration,
                                    out=sys.stdout)
    return doctor.main(args.rig, out=sys.stdout)


def args_plot_rig(p: argparse.ArgumentParser) -> None:
    add_rig_arg(p)
    p.add_argument("--out", type=Path, default=DEFAULT_RIG_PLOT, metavar="PNG",
                   help="output PNG (default: %(default)s)")


def cmd_plot_rig(args: argparse.Namespace) -> int:
    from pwb.rig import load_rig
    from pwb.rigplot import FIG_SIZE_PX, plot_rig

    rig = load_rig(args.rig)
    out = plot_rig(rig, args.out)
    say(f"wrote {out} ({FIG_SIZE_PX[0]}x{FIG_SIZE_PX[1]} px, {out.stat().st_size // 1024} kB)")
    return 0


COMMANDS = [
    Command("doctor", "check this machine can run the twin (LLVM 19, Mitsuba, OpenCV, ...), "
            "or with --backend URL bring up a rig (cameras, lamps, wiring, light timing)",
            cmd_doctor, args_doctor),
    Command("plot-rig", "draw the rig from above and from the side into a PNG",
            cmd_plot_rig, args_plot_rig),
]
