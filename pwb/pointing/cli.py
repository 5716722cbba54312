"""Command-line entry points of the pointing stage: ``pwb calibrate-side``, ``pwb point``.

``calibrate-side`` plays a calibration session from a backend (on the twin:
``scenes/scenarios/calibrate_side.toml``), collects the chessboard views, calibrates the
side camera (:mod:`pwb.calibration.side`) and writes the ``side`` section of the
calibration folder. ``point`` prints the pointing rays of a backend's frames.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

DEFAULT_CAL_SCENARIO = "scenes/scenarios/calibrate_side.toml"
DEFAULT_POINT_SCENARIO = "scenes/scenarios/pointing.toml"


def _squares(text: str) -> tuple[int, int]:
    from pwb.errors import ConfigError

    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError("--squares", "value", f"{text!r} is not COLSxROWS",
                          "write e.g. --squares 7x5") from None
    return c, r


def _args_calibrate_side(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="?", default=f"twin:{DEFAULT_CAL_SCENARIO}",
                   help="backend URL of the calibration session (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder (default: %(default)s)")
    p.add_argument("--squares", default="7x5", help="chessboard squares COLSxROWS (7x5)")
    p.add_argument("--square", type=float, default=0.06, help="square side in metres (0.06)")


def collect_views(backend, inner: tuple[int, int], *, every: int = 1):
    """Read a calibration session: side views, and (reflection, side) pairs on the glass.

    Only every ``every``-th frame of a camera is searched for the board (a placement lasts
    several frames; the search is the slow part).

    Returns
    -------
    intrinsic : list of (H, W) float32
        Side frames in which the board was found.
    pairs : list of ((H, W), (H', W'))
        Each under-desk reflection frame with the board, with the next side frame that
        shows the board.
    """
    from pwb.calibration.side import detect_corners

    intrinsic, pairs = [], []
    pending = None
    k = -1
    under, side = backend.cameras["under"], backend.cameras.get("side")
    if side is None:
        from pwb.errors import BackendError

        raise BackendError("this backend has no side camera; open one that has")
    while True:
        try:
            fu, _ = under.read()
            lu = backend.lights.state() if backend.lights is not None else None
            fs, _ = side.read()
            ls = backend.lights.state() if backend.lights is not None else None
        except StopIteration:
            break
        k += 1
        if k % every:
            continue
        if lu is None or lu.under:
            if detect_corners(fu.image, inner) is not None:
                pending = fu.image
        if (ls is None or (ls.ceiling and not ls.under)) and \
                detect_corners(fs.image, inner) is not None:
            intrinsic.append(fs.image)
            if pending is not None:
                pairs.append((pending, fs.image))
                pending = None
    return intrinsic, pairs


def cmd_calibrate_side(args: argparse.Namespace) -> int:
    from pwb.backends import open_backend
    from pwb.calibration.side import calibrate_side, chessboard_corners, under_model_for
    from pwb.calibration.store import update_section
    from pwb.cli import say
    from pwb.errors import PwbError

    squares = _squares(args.squares)
    inner = (squares[0] - 1, squares[1] - 1)
    with open_backend(args.source) as backend:
        under_model, source = under_model_for(args.out, backend.nominal_models["under"])
        intrinsic, pairs = collect_views(backend, inner)
        result = calibrate_side(intrinsic, pairs, chessboard_corners(squares, args.square),
                                inner, under_model, backend.nominal_models["side"])
        rig_name = getattr(backend.rig, "name", "")
    if not result.ok:
        raise PwbError(f"side calibration failed: {result.reason}")
    path = update_section(args.out, "side", result.section(source), rig=rig_name)
    c = result.model.center_world
    say(f"side camera calibrated from {result.views['intrinsic']} views (intrinsics, rms "
        f"{result.intrinsic_rms_px:.2f} px) and {result.views['extrinsic']} boards on the glass "
        f"(pose, rms {result.extrinsic_rms_px:.2f} px; under model: {source})")
    say(f"camera centre {np.round(c, 3).tolist()} m, fx {result.model.K[0, 0]:.1f} px")
    say(f"wrote the 'side' section to {path}")
    return 0


def _args_point(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="?", default=f"twin:{DEFAULT_POINT_SCENARIO}",
                   help="backend URL (default: %(default)s)")
    p.add_argument("--calibration", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder with the 'side' section (default: %(default)s)")
    p.add_argument("--frames", type=int, default=None, help="at most this many frame pairs")


def cmd_point(args: argparse.Namespace) -> int:
    """Print one line per side frame: the ray, or why there is none."""
    from pwb.backends import open_backend
    from pwb.calibration.side import side_model_from, under_model_for
    from pwb.cli import say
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
