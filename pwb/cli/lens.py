"""``pwb calibrate-lens``: a camera's lens from chessboard views.

``pwb calibrate-lens SOURCE --board 9x6 --square 0.025 [--camera side] [--out DIR]
[--json FILE] [--coverage FILE.png]`` reads SOURCE (a ``cv:`` camera index or device
path, a video file, a folder or glob of photographs, or any backend URL), fits the lens
(:func:`pwb.calibration.sessions.calibrate_lens_session`, :mod:`pwb.calibration.lens`) and
writes it as the ``lens_<camera>`` section of the calibration folder, where
``pwb calibrate-side`` and ``pwb calibrate`` take it up.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pwb.cli.console import Command, say

BOARD_HELP = ("the board's INNER corners COLSxROWS, as OpenCV counts them: a board of 10 x 7 "
              "squares has 9x6 inner corners (OpenCV's left*.jpg sample board is 9x6)")


def parse_board(text: str) -> tuple[int, int]:
    """``"9x6"`` -> ``(9, 6)`` inner corners; ConfigError naming the fix."""
    from pwb.errors import ConfigError

    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError("--board", "value", f"{text!r} is not COLSxROWS",
                          "write e.g. --board 9x6 (inner corners)") from None
    if c < 2 or r < 2:
        raise ConfigError("--board", "value", f"{text!r} has under 2 inner corners a side",
                          "count the inner corners (where four squares meet), e.g. 9x6")
    return c, r


def args_calibrate_lens(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", metavar="SOURCE",
                   help="a camera (device index 0 or /dev/video2), a video file, a folder or "
                        "quoted glob of photographs ('shots/*.png'), or a backend URL "
                        "(cv:..., twin:..., replay:...)")
    p.add_argument("--board", required=True, metavar="COLSxROWS", help=BOARD_HELP)
    p.add_argument("--square", type=float, required=True, metavar="M",
                   help="side of one square in metres, e.g. 0.025")
    p.add_argument("--camera", default="under", choices=("under", "side"),
                   help="which rig camera the lens belongs to (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder (default: %(default)s)")
    p.add_argument("--no-save", action="store_true",
                   help="fit and report only; leave the calibration folder alone")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help='also write {"fx", "fy", "cx", "cy", "dist", "rms_px", "views_used", '
                        '"views_offered", ...} here')
    p.add_argument("--coverage", type=Path, default=None, metavar="FILE.png",
                   help="write the coverage picture (where in the image corners fell)")
    p.add_argument("--every", type=int, default=1, metavar="K",
                   help="search every K-th frame of a video (default: %(default)s)")
    p.add_argument("--frames", type=int, default=40, metavar="N",
                   help="a live camera: frames to take (default: %(default)s)")
    p.add_argument("--interval", type=float, default=0.5, metavar="S",
                   help="a live camera: seconds between frames, to move the board "
                        "(default: %(default)s)")


def cmd_calibrate_lens(args: argparse.Namespace) -> int:
    import cv2

    from pwb.calibration.lens_coverage import coverage_fraction, coverage_image
    from pwb.calibration.sessions import calibrate_lens_session
    from pwb.errors import ConfigError
    from pwb.recording import atomic_write_bytes, atomic_write_json

    if args.every < 1:
        raise ConfigError("--every", "value", f"{args.every} is under 1", "give 1 or more")
    done = calibrate_lens_session(args.source, None if args.no_save else args.out,
                                  camera=args.camera, inner=parse_board(args.board),
                                  square=args.square, every=args.every,
                                  live_frames=args.frames, live_interval_s=args.interval)
    lens = done.lens
    K = lens.K
    say(f"lens of {args.camera!r} ({lens.width}x{lens.height}): fx {K[0, 0]:.2f} fy "
        f"{K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f} px (+-{lens.std['fx']:.2f}, "
        f"{lens.std['cx']:.2f}), model {lens.model}")
    say("dist (k1 k2 p1 p2 k3) " + " ".join(f"{v:+.5f}" for v in lens.dist))
    say(f"rms {lens.rms_px:.3f} px over {lens.views_used} of {lens.views_offered} views; "
        f"coverage {coverage_fraction(lens) * 100:.0f}% of the image")
    for v in lens.views:
        if not v.used:
            say(f"  {v.label}: {v.reason}")
    for note in lens.notes:
        say(f"  note: {note}")
    if args.json is not None:
        atomic_write_json(args.json, lens.summary())
        say(f"wrote {args.json}")
    if args.coverage is not None:
        ok, png = cv2.imencode(".png", coverage_image(lens))
        if not ok:
            raise ConfigError(args.coverage, "<file>", "the picture could not be encoded",
                              "write it as .png")
        atomic_write_bytes(args.coverage, png.tobytes())
        say(f"wrote {args.coverage}")
    if done.path is not None:
        say(f"wrote the 'lens_{args.camera}' section to {done.path}")
    return 0


COMMANDS = [
    Command("calibrate-lens", "a camera's lens (focal length, principal point, distortion) "
            "from chessboard photographs, a video or a camera", cmd_calibrate_lens,
            args_calibrate_lens),
]
