"""``pwb view``: the desk mirrored live in a web browser (the paper's telepresence).

Serves the page (three.js, from this installation: no CDN) and feeds it over a WebSocket
from TUIO datagrams received on a UDP port, so it mirrors any TUIO source (``pwb run``
sends to 127.0.0.1:3333 by default). ``pwb run --view HOST:PORT`` serves the same page
from inside the live loop instead (exact positions and the mode). On an address other
than loopback a token is required; it is printed in the URL (``PWB_VIEW_TOKEN`` or
``--token`` keeps it the same across restarts, so open pages reconnect).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import time
from pathlib import Path

from pwb.cli.console import Command, add_rig_arg, say

log = logging.getLogger("pwb.view")
TOKEN_ENV = "PWB_VIEW_TOKEN"


def args_view(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1",
                   help="address to serve the page on (default: %(default)s, this machine "
                        "only; 0.0.0.0 for every interface, then a token is required)")
    p.add_argument("--port", type=int, default=8333, help="TCP port (default: %(default)s)")
    p.add_argument("--token", default=None,
                   help=f"token browsers must give (default: ${TOKEN_ENV}, else a random one "
                        "when not on loopback)")
    p.add_argument("--tuio", type=int, default=3333, metavar="PORT",
                   help="UDP port to receive TUIO on (default: %(default)s)")
    p.add_argument("--tuio-host", default="127.0.0.1",
                   help="address to receive TUIO on (default: %(default)s)")
    add_rig_arg(p)
    p.add_argument("--calibration", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder whose objects.json names the classes and gives "
                        "their footprints (default: %(default)s; optional)")
    p.add_argument("--max-connections", type=int, default=16,
                   help="browsers served at once (default: %(default)s)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S seconds (default: until Ctrl-C)")


def cmd_view(args: argparse.Namespace) -> int:
    """Serve the live view of a TUIO stream until Ctrl-C, SIGTERM or ``--duration``."""
    from pwb.rig import load_rig
    from pwb.view.server import open_view

    rig = load_rig(args.rig)
    srv = open_view(f"{args.host}:{args.port}", rig=rig, calibration=args.calibration,
                    source=f"TUIO udp {args.tuio_host}:{args.tuio}",
                    token=args.token or os.environ.get(TOKEN_ENV),
                    max_connections=args.max_connections)
    stop = {"now": False}

    def on_term(*_):
        stop["now"] = True

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        port = srv.listen_tuio(args.tuio_host, args.tuio)
        say(f"live view: {srv.url}", flush=True)
        say(f"mirroring TUIO from udp {args.tuio_host}:{port} (Ctrl-C to stop)", flush=True)
        end = None if args.duration is None else time.monotonic() + args.duration
        while not stop["now"] and (end is None or time.monotonic() < end):
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old)
        srv.close()
    log.info("view: %d snapshots sent, %d datagrams, %d requests refused",
             srv.stats["messages"], srv.stats["datagrams"], srv.stats["refused"])
    return 0


COMMANDS = [
    Command("view", "the desk mirrored live in a web browser (serves the page, mirrors TUIO)",
            cmd_view, args_view),
]
