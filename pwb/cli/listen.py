"""``pwb listen``: print the TUIO events a UDP port receives (a client to check a stream)."""

from __future__ import annotations

import argparse
import logging

from pwb.cli.console import Command, say

log = logging.getLogger("pwb")


def args_listen(p: argparse.ArgumentParser) -> None:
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


COMMANDS = [
    Command("listen", "print TUIO add/update/remove events received on a UDP port",
            cmd_listen, args_listen),
]
