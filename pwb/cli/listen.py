"""``pwb listen``: print the TUIO events a UDP port receives (a client to check a stream)."""

from __future__ import annotations

import argparse
import logging

from pwb.cli.console import Command, say

log = logging.getLogger("pwb")


def port_number(text: str) -> int:
    """argparse type: a UDP port 0..65535 (0: any free port)."""
    try:
        p = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"port {p} is outside 0..65535; TUIO's is 3333")
    return p


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite number of seconds > 0")
    return v


def args_listen(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=port_number, default=3333,
                   help="UDP port (default: %(default)s)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default: "
                   "%(default)s; 0.0.0.0 for every interface, ::1 or :: for IPv6)")
    p.add_argument("--duration", type=positive_seconds, default=None, metavar="S",
                   help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="one JSON object per event and line")


def cmd_listen(args: argparse.Namespace) -> int:
    from pwb.output.listen import listen

    n = listen(args.host, args.port, duration=args.duration, as_json=args.json, out=say)
    log.info("%d TUIO events", n)
    return 0


COMMANDS = [
    Command("listen", "print TUIO add/update/remove events received on a UDP port",
            cmd_listen, args_listen),
]
