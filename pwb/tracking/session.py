"""Starting the object tracker on a backend: load calibration and library, re-measure light.

Stage: tracking, start-up. The paper's object tracker "adjusts to the light level each
time it starts": :func:`start_tracker` switches the under-desk lights on, averages a few
frames of the desk as it is now, measures their gain against the stored background
(:func:`~pwb.calibration.under.remeasure_light`) and builds the tracker on the adjusted
background and white images.
"""

from __future__ import annotations

import logging
from pathlib import Path

from pwb.calibration.under import LightCheck, load_under, remeasure_light
from pwb.tracking.library import ObjectLibrary
from pwb.tracking.tracker import ObjectTracker

log = logging.getLogger(__name__)

#: Frames averaged for the fresh background at start.
START_FRAMES = 5


def start_tracker(backend, calibration: str | Path = "calibration",
                  library: str | Path | None = None, *,
                  frames: int = START_FRAMES) -> tuple[ObjectTracker, LightCheck]:
    """An :class:`ObjectTracker` for ``backend``'s under-desk camera.

    Parameters
    ----------
    backend : pwb.backends.Backend
        Opened backend; its lights (if any) are switched to the under-desk lights.
    calibration : path
        Calibration folder with the ``under`` section (``pwb calibrate``).
    library : path, optional
        Object library (default ``<calibration>/objects.json``, from ``pwb learn``).
    frames : int
        Frames read for the light re-measurement (they are not tracked).

    Raises
    ------
    ConfigError
        Missing calibration or library, or a calibration made at another resolution; the
        message names the command that makes it.
    """
    cam = backend.cameras["under"]
    cal = load_under(calibration, cam.width, cam.height)
    lib = ObjectLibrary.load(library or Path(calibration) / "objects.json")
    if backend.lights is not None:
        backend.lights.set_under(True)
    images = []
    for _ in range(frames):
        try:
            frame, _info = cam.read()
        except StopIteration:
            break
        images.append(frame.image)
    check = remeasure_light(cal, images) if images else LightCheck(1.0, False, cal)
    log.info("object tracker: light gain %.3f against calibration", check.gain)
    return ObjectTracker(check.calibration, lib), check
