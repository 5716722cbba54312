"""Start-up of the live workbench: calibrated stages and backgrounds -> a ready Workbench.

Stage: wiring, start-up, as the paper does it. The object tracker re-measures the light
level under the under-desk lights (:func:`pwb.tracking.session.start_tracker`); the
calibrated camera models and lights are chosen by :mod:`pwb.calibration.inputs`; the empty
desk is taken under the gesture light by both cameras as the pointing backgrounds. Used by
``pwb run`` and the latency benchmark. Also here: the camera wrapper that records every
frame read, and the light controller assumed for sources that cannot switch lights.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from pwb.errors import BackendError
from pwb.types import LightState

log = logging.getLogger(__name__)

DEFAULT_BACKEND = "twin:scenes/scenarios/demo.toml"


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
        self.count = count
        self._state = LightState()

    def set_ceiling(self, k):
        self._state = LightState(() if k is None else (int(k),), False, self._state.side)

    def set_under(self, on):
        self._state = LightState(() if on else self._state.ceiling, bool(on), self._state.side)

    def set_side(self, on):
        self._state = LightState(self._state.ceiling, self._state.under, bool(on))

    def state(self):
        return self._state

    def close(self):
        pass


def backend_options(url: str) -> dict:
    """Options for the live loop's backend: the twin renders on one thread (see
    :func:`twin.backend.open_twin_backend`), leaving the other cores to the pipeline."""
    return {"render_threads": 1} if url.startswith("twin:") else {}


def settled_pair(backend, settle_s: float):
    """Read both cameras until exposed after the lights settled; the last pair.

    Raises
    ------
    BackendError
        30 frames passed without both cameras exposing after ``settle_s``.
    """
    t_switch = None
    for _ in range(30):
        fu, _ = backend.cameras["under"].read()
        fs, _ = backend.cameras["side"].read()
        if t_switch is None:
            t_switch = fu.timestamp
        if fu.timestamp > t_switch + settle_s and fs.timestamp > t_switch + settle_s:
            return fu, fs
    raise BackendError("lights never settled in 30 frames; check settle_s in the rig")


def start(backend, calibration: Path, out_dir: Path, transport, *, reopen=None, status=None,
          report: Callable[[str], None] | None = None, view=None):
    """Calibrated stages and backgrounds -> a ready :class:`~pwb.pipeline.Workbench`.

    Parameters
    ----------
    backend : pwb.backends.Backend
        Opened backend with an under-desk and a side camera.
    calibration : path
        Calibration folder (``under``, ``side``, optionally ``lights``; ``objects.json``).
    out_dir : path
        Where meshes and the session report go.
    transport : pwb.output.transport.UdpTransport
        Where the TUIO bundles go.
    report : callable(str), optional
        Where a note on the lights' source goes (default: logging).
    view : pwb.view.server.LiveFeed, optional
        The live view's hook (``pwb run --view``), handed to the Workbench.
    """
    from pwb.bringup import use_light_timing
    from pwb.calibration.inputs import live_light_positions
    from pwb.calibration.side import side_model_from
    from pwb.pipeline import Workbench
    from pwb.pointing.tracker import PointingTracker
    from pwb.tracking.session import start_tracker

    rig = backend.rig
    use_light_timing(backend, calibration)  # the settle time pwb doctor measured, if any
    tracker, check = start_tracker(backend, calibration)
    maintenance = start_maintenance(backend, calibration, check.gain, report)
    side_model = side_model_from(calibration)
    lights, _source = live_light_positions(calibration, rig, report=report)
    gl = rig.ceiling.gesture_light
    backend.lights.set_ceiling(gl)
    backend.lights.set_side(True)
    fu, fs = settled_pair(backend, backend.settle_s if backend.settle_s is not None
                          else rig.ceiling.settle_s)
    pointer = PointingTracker(tracker.cal.model, side_model, lights[gl], fu.image, fs.image,
                              desk_z=rig.desk.z)
    wb = Workbench(backend, tracker, pointer, fu.image, lights, side_model, transport, out_dir,
                   reopen=reopen, status=status,
                   lights_now=LightState((gl,), False, True), view=view)
    wb.light_gain = check.gain
    wb.maintenance = maintenance
    return wb


def start_maintenance(backend, calibration: Path, light_gain: float,
                      report: Callable[[str], None] | None = None):
    """Self-maintenance for the run (:mod:`pwb.maintenance`), with its first drift check:
    the under-desk camera's view now (under lights on, as the tracker start left them)
    against the calibration's background."""
    from pwb.calibration.under import load_under
    from pwb.maintenance import DRIFT_FRAMES, Maintenance

    cam = backend.cameras["under"]
    reference = load_under(calibration, cam.width, cam.height).background
    m = Maintenance(reference, notify=report, light_gain=light_gain)
    images, t = [], 0.0
    for _ in range(DRIFT_FRAMES // 2):
        try:
            frame, _info = cam.read()
        except StopIteration:
            break
        images.append(frame.image)
        t = frame.timestamp
    m.check_drift(images, t, confirm=1)  # at start one look is enough to ask
    return m
