"""``pwb render``: play a scenario on the twin into a recording folder (PNG, EXR, truth)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pwb.cli.console import Command, nonneg_int, positive_int, say

DEFAULT_SCENARIO = "scenes/scenarios/demo.toml"


def args_render(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help="scenario TOML (default: %(default)s)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: out/<scenario name>)")
    p.add_argument("--bit-depth", type=int, choices=(8, 16), default=8)
    p.add_argument("--no-exr", action="store_true", help="skip the OpenEXR float copies")
    p.add_argument("--frames", type=positive_int, default=None, help="at most this many per camera")
    p.add_argument("--seed", type=nonneg_int, default=None)
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="under-desk camera resolution, e.g. 640x480")
    realism = p.add_mutually_exclusive_group()
    realism.add_argument("--realism", dest="realism", action="store_true", default=None)
    realism.add_argument("--no-realism", dest="realism", action="store_false")
    p.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def render(args: argparse.Namespace, *, overwrite: bool) -> Path:
    """Record ``args.scenario`` on the twin; the recording folder."""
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
    render(args, overwrite=False)
    return 0


COMMANDS = [
    Command("render", "render a scenario on the twin to a folder (PNG, EXR, truth JSON)",
            cmd_render, args_render),
]
