"""``pwb calibrate-side`` and ``pwb point``: the pointing stage's commands.

``calibrate-side`` plays a calibration session from a backend (on the twin:
``scenes/scenarios/calibrate_side.toml``; :func:`pwb.calibration.sessions.
calibrate_side_session`) and writes the ``side`` section of the calibration folder.
``point`` prints the pointing rays of a backend's frames.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pwb.cli.console import Command, positive_float, positive_int, say

DEFAULT_CAL_SCENARIO = "scenes/scenarios/calibrate_side.toml"
DEFAULT_POINT_SCENARIO = "scenes/scenarios/pointing.toml"


def args_calibrate_side(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="?", default=f"twin:{DEFAULT_CAL_SCENARIO}",
                   help="backend URL of the calibration session (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder (default: %(default)s)")
    p.add_argument("--squares", default="7x5", help="chessboard squares COLSxROWS (7x5)")
    p.add_argument("--square", type=positive_float, default=0.06,
                   help="square side in metres (0.06)")


def cmd_calibrate_side(args: argparse.Namespace) -> int:
    from pwb.calibration.sessions import calibrate_side_session, parse_squares

    done = calibrate_side_session(args.source, args.out, squares=parse_squares(args.squares),
                                  square=args.square)
    result = done.result
    c = result.model.center_world
    say(f"side camera calibrated from {result.views['intrinsic']} views (intrinsics, rms "
        f"{result.intrinsic_rms_px:.2f} px) and {result.views['extrinsic']} boards on the glass "
        f"(pose, rms {result.extrinsic_rms_px:.2f} px; under model: {done.under_source})")
    say(f"camera centre {np.round(c, 3).tolist()} m, fx {result.model.K[0, 0]:.1f} px")
    say(f"wrote the 'side' section to {done.path}")
    return 0


def args_point(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="?", default=f"twin:{DEFAULT_POINT_SCENARIO}",
                   help="backend URL (default: %(default)s)")
    p.add_argument("--calibration", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder with the 'side' section (default: %(default)s)")
    p.add_argument("--frames", type=positive_int, default=None,
                   help="at most this many frame pairs")


def cmd_point(args: argparse.Namespace) -> int:
    """Print one line per side frame: the ray, or why there is none."""
    from pwb.backends import open_backend
    from pwb.calibration.side import side_model_from, under_model_for
    from pwb.pointing.tracker import PointingTracker

    side_model = side_model_from(args.calibration)
    with open_backend(args.source) as backend:
        rig = backend.rig
        under_model, _ = under_model_for(args.calibration, backend.nominal_models["under"])
        light = rig.ceiling.positions[rig.ceiling.gesture_light]
        cams = backend.cameras
        # the first pair of frames is the empty desk: the scenario starts without an arm
        bg_u, _ = cams["under"].read()
        bg_s, _ = cams["side"].read()
        tracker = PointingTracker(under_model, side_model, light, bg_u.image, bg_s.image,
                                  desk_z=rig.desk.z)
        n = 0
        while args.frames is None or n < args.frames:
            try:
                for name in ("under", "side"):
                    frame, _ = cams[name].read()
                    for r in tracker.update(frame):
                        if r.ok:
                            cur = ("-" if r.cursor_desk is None
                                   else np.round(r.cursor_desk[:2], 3).tolist())
                            say(f"t={r.timestamp:.3f} tip {np.round(r.fingertip_world, 3).tolist()}"
                                f" dir {np.round(r.direction_world, 3).tolist()} cursor {cur}")
                        else:
                            say(f"t={r.timestamp:.3f} no ray: {r.message}")
            except StopIteration:
                break
            n += 1
    return 0


COMMANDS = [
    Command("calibrate-side", "calibrate the side camera from chessboards (writes 'side')",
            cmd_calibrate_side, args_calibrate_side),
    Command("point", "print the 3D pointing rays of a backend's frames",
            cmd_point, args_point),
]
