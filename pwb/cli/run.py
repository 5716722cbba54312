"""``pwb run``: the main job. Start the workbench on a backend and stream TUIO until it ends.

Start-up (:mod:`pwb.startup`), as the paper does it: the calibration folder is loaded (on
the twin, a missing calibration is made first by :func:`pwb.calibration.first_run.
ensure_calibration`, once; on hardware the message says which command to run, and the
lights fall back to nominal); the object tracker re-measures the light level; the empty
desk is taken under the gesture light by both cameras as the pointing backgrounds. Then the
loop runs. On exit (end of the scenario, Ctrl-C, SIGTERM) a session report is printed and
written.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from pathlib import Path

import numpy as np

from pwb.cli.console import Command, say
from pwb.startup import DEFAULT_BACKEND

log = logging.getLogger("pwb.run")
DEFAULT_OUT = Path("out/run")


def args_run(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", default=DEFAULT_BACKEND, metavar="URL",
                   help="twin:SCENARIO, replay:DIR or cv:... (default: %(default)s)")
    p.add_argument("--calibration", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder (default: %(default)s)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                   help="meshes and the session report (default: %(default)s)")
    p.add_argument("--target", action="append", default=None, metavar="HOST:PORT",
                   help="TUIO client (repeatable; default 127.0.0.1:3333)")
    p.add_argument("--record", type=Path, default=None, metavar="DIR",
                   help="also record every frame read (with the twin's truth) to DIR")
    p.add_argument("--learn", default=None, metavar="NAMES",
                   help="twin first run: objects to learn, comma-separated (default: all in "
                        "scenes/objects/library.toml)")
    p.add_argument("--max-frames", type=int, default=None, help="stop after N under frames")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.add_argument("--view", default=None, metavar="HOST:PORT",
                   help="also serve the live view (the desk in a browser) at HOST:PORT; "
                        "off loopback a token is required, printed in the URL "
                        "(PWB_VIEW_TOKEN fixes it)")


def _status_line(every: int = 10):
    count = {"n": 0}
    t0 = time.perf_counter()

    def show(wb, frame) -> None:
        count["n"] += 1
        if count["n"] % every:
            return
        fps = count["n"] / max(time.perf_counter() - t0, 1e-9)
        lat = wb.stats.latency_ms[-every:]
        objs = len([o for o in wb.stats.objects.values() if o.get("last_t") == frame.timestamp])
        sys.stderr.write(f"\rt={frame.timestamp:6.2f} s  mode {wb.machine.mode.value:<8} "
                         f"objects {objs}  rays ok {wb.stats.rays_ok:<5} "
                         f"{fps:5.1f} frames/s  latency {np.median(lat):5.2f} ms   ")
        sys.stderr.flush()

    return show


def print_report(rep: dict, path: Path) -> None:
    """The session report, as the console shows it after a run."""
    say("")
    say(f"session report ({path}):")
    say(f"  frames: {rep['frames']}, dropped {rep['dropped']}, repeated {rep['repeated']}, "
        f"bad {rep['bad_frames']}, discarded while lights settled {rep['discarded_settling']}")
    for tr in rep["transitions"]:
        say(f"  t={tr['t']:6.2f} s  {tr['from']} -> {tr['to']}: {tr['reason']}")
    for o in rep["objects"]:
        say(f"  object {o['session_id']}: {o['name']}, seen {o['first_t']:.2f}-{o['last_t']:.2f} s")
    for m in rep["meshes"]:
        say(f"  mesh: {m.get('path', 'refused: ' + m.get('reason', ''))}")
    say(f"  pointing rays: {rep['rays']['ok']} ok, failed {rep['rays']['failed']}")
    lat = rep["frame_to_datagram_ms"]
    if lat["n"]:
        say(f"  frame -> datagram: median {lat['median']:.2f} ms, p95 {lat['p95']:.2f} ms "
            f"over {lat['n']} frames")
    for k, v in rep["stage_ms"].items():
        if v["n"]:
            say(f"  stage {k}: median {v['median']:.2f} ms, p95 {v['p95']:.2f} ms")


def _open_view(args: argparse.Namespace, rig, url: str):
    """The live view's server for ``--view`` (:mod:`pwb.view.server`), its URL shown."""
    import os

    from pwb.view.server import open_view

    view = open_view(args.view, rig=rig, calibration=args.calibration, source=url,
                     token=os.environ.get("PWB_VIEW_TOKEN"))
    say(f"live view: {view.url}", flush=True)
    return view


def cmd_run(args: argparse.Namespace) -> int:
    """The main job: the live workbench on a backend (default: the twin's demo)."""
    from pwb.backends import open_backend
    from pwb.calibration.first_run import ensure_calibration
    from pwb.output.transport import UdpTransport, parse_target
    from pwb.recording import RecordingWriter, atomic_write_json
    from pwb.startup import AssumedLights, RecordingCamera, backend_options, start

    url = args.backend
    ensure_calibration(url, args.calibration, args.learn.split(",") if args.learn else None,
                       report=say)
    targets = [parse_target(t) for t in (args.target or ["127.0.0.1:3333"])]
    backend = open_backend(url, **backend_options(url))
    if backend.lights is None:
        log.warning("%s cannot switch lights: assuming each recorded frame was lit as this "
                    "loop commands (true for a recording of `pwb run --record`)", url)
        backend.lights = AssumedLights(backend.rig.ceiling.count)
    record = None
    if args.record is not None:
        record = RecordingWriter(args.record, dict(backend.nominal_models), source=url,
                                 rig=getattr(backend.rig, "path", None), overwrite=True)
        backend.cameras = {n: RecordingCamera(c, record) for n, c in backend.cameras.items()}
    transport = UdpTransport(targets)
    wb = None

    def on_sigterm(*_):
        if wb is None:
            raise KeyboardInterrupt  # still starting: abort start-up, report below
        wb.stop()

    old = signal.signal(signal.SIGTERM, on_sigterm)
    rep = {"aborted": "during start-up"}
    view = None
    try:
        if args.view is not None:
            view = _open_view(args, backend.rig, url)
        wb = start(backend, args.calibration, args.out, transport,
                   reopen=lambda: open_backend(url, **backend_options(url)),
                   status=None if args.quiet else _status_line(), report=say,
                   view=None if view is None else view.live_feed())
        wb.run(max_frames=args.max_frames)
    except KeyboardInterrupt:
        log.info("interrupted")
    finally:
        signal.signal(signal.SIGTERM, old)
        if wb is not None:
            rep = wb.report()
        path = args.out / "session_report.json"
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, rep)
        if wb is not None:
            print_report(rep, path)
        (wb.backend if wb is not None else backend).close()
        if record is not None:
            record.close()
        transport.close()
        if view is not None:
            view.close()
    return 0


COMMANDS = [
    Command("run", "the main job: the live workbench, streaming TUIO (default: the twin's demo)",
            cmd_run, args_run),
]
