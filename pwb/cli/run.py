"""``pwb run``: the main job. Start the workbench on a backend and stream TUIO until it ends.

Start-up (:mod:`pwb.startup`), as the paper does it: the calibration folder is loaded (on
the twin, a missing calibration is made first by :func:`pwb.calibration.first_run.
ensure_calibration`, once; on hardware the message says which command to run, and the
lights fall back to nominal); the object tracker re-measures the light level; the empty
desk is taken under the gesture light by both cameras as the pointing backgrounds. Then the
loop runs. On exit (end of the scenario, Ctrl-C, SIGTERM) every TUIO client is sent an empty
``alive`` per profile, and a session report is printed and written (printed in full when it
cannot be written). The output folders are checked writable before anything starts.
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
from pwb.errors import PwbError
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
    p.add_argument("--max-frames", type=_positive_int, default=None,
                   help="stop after N under frames")
    p.add_argument("--max-datagram", type=_datagram_bytes, default=None, metavar="BYTES",
                   help="largest TUIO datagram; bigger frames are split as reacTIVision "
                        "splits them, an alive list is never split: sessions beyond what one "
                        "datagram carries are withheld and counted in the report (default: "
                        "65507 when every target is on this machine, else 1472, an Ethernet "
                        "MTU without fragmentation)")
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
    tuio = rep.get("tuio", {})
    for a, w in tuio.get("sessions_withheld", {}).items():
        say(f"  TUIO {a}: up to {w['most']} sessions withheld in {w['frames']} frames (its "
            f"alive list holds {tuio['alive_capacity'][a]} in {tuio['max_datagram_bytes']}-"
            "byte datagrams; raise --max-datagram)")
    if rep.get("error"):
        say(f"  ended by an error: {rep['error']}")


class _Signals:
    """SIGINT and SIGTERM for ``pwb run``: the first asks the loop to stop after the frame in
    hand (a render is never cut: no ``drjit`` error), a second one aborts at once; during
    start-up either aborts start-up; during shutdown both are ignored, so the report and
    the recording are always written."""

    def __init__(self) -> None:
        self.count = 0
        self.workbench = None
        self.shutting_down = False
        self.deferred = False
        self._old: dict[int, object] = {}

    def __enter__(self) -> _Signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, _frame) -> None:
        self.count += 1
        name = signal.Signals(signum).name
        log.debug("%s received (signal %d of this run)", name, self.count)
        if self.shutting_down:
            log.warning("%s during shutdown: finishing the session report first", name)
            return
        if self.deferred:  # importing: an exception now would break a module for good
            log.info("%s while loading: stopping once loaded", name)
            return
        if self.workbench is not None and self.count == 1:
            log.info("%s: stopping after this frame", name)
            self.workbench.stop()
            return
        self._keep_interrupting()
        raise KeyboardInterrupt

    def _keep_interrupting(self) -> None:
        """Raise KeyboardInterrupt in the main thread again every 0.5 s until shutdown starts.

        A KeyboardInterrupt raised while Mitsuba / drjit runs a Python callback can be lost
        on the way out (seen: a SIGTERM during the first-run calibration that changed
        nothing); the repeat makes the abort certain.
        """
        import _thread
        import threading

        if getattr(self, "_repeater", None) is not None:
            return

        def repeat() -> None:
            while not self.shutting_down:
                time.sleep(0.5)
                if not self.shutting_down:
                    _thread.interrupt_main(signal.SIGINT)

        self._repeater = threading.Thread(target=repeat, name="pwb-abort", daemon=True)
        self._repeater.start()

    def __exit__(self, *exc) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{v}: give a number > 0")
    return v


def _datagram_bytes(text: str) -> int:
    from pwb.config import TUIO_OUTPUT
    from pwb.output.tuio import min_datagram_bytes

    v = _positive_int(text)
    least = min_datagram_bytes()
    if not least <= v <= 65507:
        raise argparse.ArgumentTypeError(
            f"{v}: give {least}..65507 bytes (1472 for an Ethernet MTU of 1500). A TUIO alive "
            f"list is never split, and below {least} bytes one datagram cannot carry "
            f"{TUIO_OUTPUT.min_alive_sessions} sessions with their source, one set and fseq")
    return v


def _preload(url: str) -> None:
    """Import what start-up and the loop will need (numpy, OpenCV, trimesh, the stages; on
    the twin Mitsuba with its variant set)."""
    import importlib

    for name in ("cv2", "scipy.spatial", "trimesh", "pwb.pipeline", "pwb.startup",
                 "pwb.calibration.sessions", "pwb.tracking.learning",
                 "pwb.reconstruction.reconstruct", "pwb.reconstruction.export"):
        importlib.import_module(name)
    if url.startswith("twin:"):
        from pwb.env import import_mitsuba

        import_mitsuba()


def _default_from_anywhere(url: str) -> str:
    """The default backend names a repository file: find it from any working folder."""
    from pwb.env import REPO_ROOT

    if url == DEFAULT_BACKEND and not Path(url.partition(":")[2]).is_file():
        return f"twin:{REPO_ROOT / url.partition(':')[2]}"
    return url


def _write_report(path: Path, rep: dict) -> bool:
    """Write the session report; when it cannot be written, print it (nothing is lost)."""
    import json

    from pwb.recording import atomic_write_json, to_jsonable

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, rep)
        return True
    except (OSError, PwbError) as e:
        log.error("cannot write the session report to %s (%s); it follows on stdout", path, e)
        say(json.dumps(to_jsonable(rep), indent=2))
        return False


def _write_failed(e, args: argparse.Namespace, record) -> PwbError:
    """The error for a file of the run that could not be written mid-run (a full disk):
    which option's folder, what the recording kept, the fix."""
    path = getattr(e, "path", None)
    opt = folder = None
    for o, f in (("--record", args.record), ("--out", args.out)):
        if f is not None and path is not None and \
                Path(path).resolve().is_relative_to(Path(f).resolve()):
            opt, folder = o, f
            break
    if opt is None:
        return e
    kept = ""
    if record is not None:
        counts = ", ".join(f"{c} {n}" for c, n in record.counts.items())
        kept = (f" The recording {args.record} keeps the frames before, each complete "
                f"({counts}); `--backend replay:{args.record}` plays them.")
    return PwbError(f"{opt} {folder}: the run stopped because {path} cannot be written "
                    f"({e.reason or e}).{kept} Fix: free disk space where {folder} is, or "
                    f"give {opt} a folder on another disk, then run again.")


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
    from pwb.locks import check_writable
    from pwb.output.transport import UdpTransport, parse_target
    from pwb.recording import RecordingWriter, WriteError
    from pwb.startup import AssumedLights, RecordingCamera, backend_options, start

    url = _default_from_anywhere(args.backend)
    # everything that can be checked before a long run is checked now
    targets = [parse_target(t) for t in (args.target or ["127.0.0.1:3333"])]
    check_writable(args.out, "--out")
    if args.record is not None:
        check_writable(args.record, "--record")
    path = args.out / "session_report.json"
    sig = _Signals()
    backend = record = transport = wb = view = None
    rep: dict = {"aborted": "during start-up"}
    error: PwbError | None = None
    with sig:
        try:
            # load the heavy libraries first, with signals deferred: trimesh (among others)
            # catches any exception while importing its optional parts, a KeyboardInterrupt
            # included, and is broken for the rest of the process
            sig.deferred = True
            _preload(url)
            sig.deferred = False
            if sig.count:
                raise KeyboardInterrupt
            ensure_calibration(url, args.calibration,
                               args.learn.split(",") if args.learn else None, report=say)
            backend = open_backend(url, **backend_options(url))
            missing = [c for c in ("under", "side") if c not in backend.cameras]
            if missing:
                raise PwbError(f"{url}: the live loop needs an under-desk and a side camera; "
                               f"{' and '.join(missing)} missing. Add it to the URL, e.g. "
                               "cv:under=0,side=1")
            if backend.lights is None:
                log.warning("%s cannot switch lights: assuming each recorded frame was lit as "
                            "this loop commands (true for a recording of `pwb run --record`)",
                            url)
                backend.lights = AssumedLights(backend.rig.ceiling.count)
            if args.record is not None:
                try:
                    record = RecordingWriter(args.record, dict(backend.nominal_models),
                                             source=url, rig=getattr(backend.rig, "path", None),
                                             overwrite=True)
                except (OSError, ValueError) as e:
                    raise PwbError(f"--record {args.record}: {e}") from None
                backend.cameras = {n: RecordingCamera(c, record)
                                   for n, c in backend.cameras.items()}
            transport = UdpTransport(targets)
            if args.max_datagram is not None:
                transport.max_datagram_bytes = args.max_datagram
            if args.view is not None:
                view = _open_view(args, backend.rig, url)
            wb = start(backend, args.calibration, args.out, transport,
                       reopen=lambda: open_backend(url, **backend_options(url)),
                       status=None if args.quiet else _status_line(), report=say,
                       view=None if view is None else view.live_feed())
            sig.workbench = wb
            wb.run(max_frames=args.max_frames)
        except KeyboardInterrupt:
            log.info("interrupted")
        except StopIteration:
            error = PwbError(f"{url}: the source ended during start-up, before the first "
                             "frame of the live loop; give a longer scenario or recording "
                             "(start-up reads a few settled frames of both cameras)")
        except WriteError as e:  # a full disk or a folder gone read-only during the run
            error = _write_failed(e, args, record)
        except PwbError as e:
            error = e
        except RuntimeError as e:
            if not sig.count:
                raise
            log.info("interrupted inside a render (%s)", e)  # drjit wraps the Ctrl-C
        finally:
            sig.shutting_down = True
            if wb is not None:
                wb.say_goodbye()  # every client drops every session: no ghost cursor
                rep = wb.report()
                if error is not None:
                    rep["error"] = str(error)
            elif error is not None:
                rep = {"aborted": f"during start-up: {error}"}
            written = _write_report(path, rep)
            if error is not None and not written:
                error = PwbError(f"{str(error).rstrip('.')}. The session report could not "
                                 f"be written to {path} either: it is printed in full on "
                                 "stdout.")
            if wb is not None:
                print_report(rep, path if written else Path("<stdout>"))
            for what, close in (("backend", (wb.backend if wb is not None else backend)),
                                ("recording", record), ("transport", transport),
                                ("live view", view)):
                if close is not None:
                    try:
                        close.close()
                    except Exception as e:  # closing must not hide the run's outcome
                        log.warning("closing the %s failed: %s", what, e)
    if error is not None:
        raise error
    return 130 if sig.count and wb is None else 0


COMMANDS = [
    Command("run", "the main job: the live workbench, streaming TUIO (default: the twin's demo)",
            cmd_run, args_run),
]
