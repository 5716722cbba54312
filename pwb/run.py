"""``pwb run``: the main job. Start the workbench on a backend and stream TUIO until it ends.

Start-up, as the paper does it: the calibration folder is loaded (on the twin, a missing
calibration is made first: ``pwb calibrate``, ``pwb calibrate-side``,
``pwb calibrate-lights``, ``pwb learn`` for the object library, once; on hardware the
message says which command to run, and the lights fall back to nominal); the object
tracker re-measures the light level under the under-desk lights; the empty desk is taken
under the gesture light by both cameras as the pointing backgrounds. Then the loop runs.
On exit (end of the scenario, Ctrl-C, SIGTERM) a session report is printed and written.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

DEFAULT_BACKEND = "twin:scenes/scenarios/demo.toml"
DEFAULT_OUT = Path("out/run")
OBJECT_LIBRARY = Path("scenes/objects/library.toml")


def _args_run(p: argparse.ArgumentParser) -> None:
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


def ensure_calibration(url: str, folder: Path, learn: list[str] | None) -> None:
    """Make what the calibration folder lacks, on the twin; say what to run elsewhere."""
    from pwb import cli
    from pwb.calibration.store import load_calibration
    from pwb.errors import ConfigError

    have = set()
    if (folder / "calibration.json").is_file():
        have = set(load_calibration(folder).sections)
    lib = folder / "objects.json"
    missing = [s for s in ("under", "side") if s not in have] + ([] if lib.is_file()
                                                                  else ["objects"])
    if "lights" not in have:
        if url.startswith("twin:"):
            missing.append("lights")
        else:  # the nominal lights work, less well: say so, do not refuse
            cli.say("pwb run: no 'lights' section: the reconstruction uses the rig's nominal "
                    "light positions; run `pwb calibrate-lights` to measure them")
    if not missing:
        return
    if not url.startswith("twin:"):
        raise ConfigError(folder, "calibration", f"lacks {', '.join(missing)}",
                          "run `pwb calibrate`, `pwb calibrate-side` and `pwb learn NAME` "
                          "for each object on this rig first")
    cli.say(f"pwb run: first run on the twin: calibrating into {folder}/ ({', '.join(missing)})")
    if "under" in missing:
        cli.main(["calibrate", "--out", str(folder)])
    if "side" in missing:
        cli.main(["calibrate-side", "--out", str(folder)])
    if "lights" in missing:
        cli.main(["calibrate-lights", "--out", str(folder)])
    if "objects" in missing:
        names = learn or sorted(tomllib.loads(OBJECT_LIBRARY.read_text())["objects"])
        for name in names:
            cli.main(["learn", name, "--calibration", str(folder)])


class RecordingCamera:
    """Writes every frame read (start-up and capture included) to a recording, then hands it
    on; replaying the folder through ``pwb run`` then meets the same frames in the same order."""

    def __init__(self, cam, writer):
        self.cam, self.writer = cam, writer
        self.name, self.width, self.height = cam.name, cam.width, cam.height

    def read(self):
        frame, info = self.cam.read()
        self.writer.write(frame, info)
        return frame, info

    def close(self):
        self.cam.close()


class AssumedLights:
    """A LightController for sources that cannot switch lights (a replay): it keeps the
    commanded state, so a recording made by this loop replays through the same decisions."""

    def __init__(self, count: int):
        from pwb.types import LightState

        self.count = count
        self._state = LightState()

    def set_ceiling(self, k):
        from pwb.types import LightState

        self._state = LightState(() if k is None else (int(k),), False, self._state.side)

    def set_under(self, on):
        from pwb.types import LightState

        self._state = LightState(() if on else self._state.ceiling, bool(on), self._state.side)

    def set_side(self, on):
        from pwb.types import LightState

        self._state = LightState(self._state.ceiling, self._state.under, bool(on))

    def state(self):
        return self._state

    def close(self):
        pass


def backend_options(url: str) -> dict:
    """Options for the live loop's backend: the twin renders on one thread (see
    :func:`twin.backend.open_twin_backend`), leaving the other cores to the pipeline."""
    return {"render_threads": 1} if url.startswith("twin:") else {}


def _settled_pair(backend, settle_s: float):
    """Read both cameras until exposed after the lights settled; the last pair."""
    t_switch = None
    for _ in range(30):
        fu, _ = backend.cameras["under"].read()
        fs, _ = backend.cameras["side"].read()
        if t_switch is None:
            t_switch = fu.timestamp
        if fu.timestamp > t_switch + settle_s and fs.timestamp > t_switch + settle_s:
            return fu, fs
    raise RuntimeError("lights never settled in 30 frames; check settle_s in the rig")


def start(backend, calibration: Path, out_dir: Path, transport, *, reopen=None, status=None):
    """Calibrated stages and backgrounds -> a ready :class:`~pwb.pipeline.Workbench`."""
    from pwb.calibration.side import side_model_from
    from pwb.cli import say
    from pwb.errors import ConfigError
    from pwb.pipeline import Workbench
    from pwb.pointing.tracker import PointingTracker
    from pwb.reconstruction.cli import light_positions
    from pwb.tracking.session import start_tracker
    from pwb.types import LightState

    rig = backend.rig
    tracker, check = start_tracker(backend, calibration)
    side_model = side_model_from(calibration)
    try:
        lights, _source = light_positions(calibration, rig)
    except ConfigError as e:  # another rig's lights: the nominal ones work, less well
        say(f"pwb run: {e}; using the rig's nominal light positions")
        lights = rig.ceiling.positions
    gl = rig.ceiling.gesture_light
    backend.lights.set_ceiling(gl)
    backend.lights.set_side(True)
    fu, fs = _settled_pair(backend, rig.ceiling.settle_s)
    pointer = PointingTracker(tracker.cal.model, side_model, lights[gl], fu.image, fs.image,
                              desk_z=rig.desk.z)
    wb = Workbench(backend, tracker, pointer, fu.image, lights, side_model, transport, out_dir,
                   reopen=reopen, status=status,
                   lights_now=LightState((gl,), False, True))
    wb.light_gain = check.gain
    return wb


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


def _print_report(rep: dict, path: Path) -> None:
    from pwb.cli import say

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


def cmd_run(args: argparse.Namespace) -> int:
    from pwb.backends import open_backend
    from pwb.output.transport import UdpTransport, parse_target
    from pwb.recording import RecordingWriter, atomic_write_json

    url = args.backend
    ensure_calibration(url, args.calibration, args.learn.split(",") if args.learn else None)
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
    try:
        wb = start(backend, args.calibration, args.out, transport,
                   reopen=lambda: open_backend(url, **backend_options(url)),
                   status=None if args.quiet else _status_line())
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
            _print_report(rep, path)
        (wb.backend if wb is not None else backend).close()
        if record is not None:
            record.close()
        transport.close()
    return 0
