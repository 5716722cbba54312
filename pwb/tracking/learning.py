"""Learning an object: show it to the under-desk camera, add its model to the library.

Stage: tracking, models. :func:`learn_object` plays a source that shows one object alone
on the desk (on the twin without a source: a scenario placing the library mesh at the
desk centre at yaw 0, which defines the object's frame, then at two other poses), keeps
one settled shape per pose (:func:`shapes_of_views`), learns the model
(:func:`pwb.tracking.library.learn_model`) and writes the library atomically.
"""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pwb.errors import PwbError

log = logging.getLogger(__name__)

LIBRARY_FILE = "objects.json"
#: Poses (x, y m, yaw deg) the twin's learn scenario shows the object in; the first one
#: defines the object's frame.
LEARN_POSES = ((0.0, 0.0, 0.0), (0.25, 0.15, 70.0), (-0.3, -0.2, 200.0))
LEARN_FRAMES_PER_POSE = 4


def learn_scenario_text(name: str, rig: str = "../rigs/reference.toml",
                        rig_abs: str | None = None) -> str:
    """A twin scenario showing library mesh ``name`` in :data:`LEARN_POSES`."""
    fps = 30.0
    lines = [f'name = "learn_{name}"', f'rig = "{rig_abs or rig}"',
             f"duration = {len(LEARN_POSES) * LEARN_FRAMES_PER_POSE / fps:.4f}",
             "seed = 0", "realism = true", f"fps = {fps}", "",
             "[[objects]]", 'id = "obj"', f'mesh = "{name}"', "",
             "[[events]]", "t = 0.0", "lights = { under = true }"]
    for i, (x, y, yaw) in enumerate(LEARN_POSES):
        t = max(0.0, (i * LEARN_FRAMES_PER_POSE - 0.5) / fps)
        lines += ["", "[[events]]", f"t = {t:.5f}", 'object = "obj"',
                  f"place = {{ x = {x}, y = {y}, yaw = {yaw} }}"]
    return "\n".join(lines) + "\n"


def shapes_of_views(images: list[np.ndarray], tracker) -> list:
    """One settled shape per distinct pose of a single object shown to the camera.

    Frames with other than exactly one uncut blob are skipped; a pose counts once its
    blob's area has settled, and a new pose starts when the centroid moves by over 5 mm.
    """
    from pwb.tracking.stability import Stability

    views, stab, last_c, pending = [], Stability(), None, None
    for img in images:
        blobs, shapes = tracker.shapes(img)
        if len(shapes) != 1 or blobs[0].cut:
            continue
        s = shapes[0]
        if last_c is not None and np.hypot(*(s.centroid - last_c)) > 0.005:
            if pending is not None:
                views.append(pending)
            stab.reset()
            pending = None
        last_c = s.centroid
        if stab.update(s.area, blobs[0].mean_intensity):
            pending = s
    if pending is not None:
        views.append(pending)
    return views


@dataclass(frozen=True)
class Learned:
    """A learned object: its model, the views it came from, the library written."""

    model: object  # pwb.tracking.library.ObjectModel
    views: int
    library_path: Path
    library_size: int


def learn_object(name: str, *, url: str | None = None,
                 calibration: str | Path = "calibration",
                 library_path: str | Path | None = None, seed: int = 0) -> Learned:
    """Show ``name`` to the under-desk camera through ``url`` and add it to the library.

    Parameters
    ----------
    name : str
        Object name (on the twin without ``url``: a library mesh, e.g. ``box``).
    url : str, optional
        A source showing the object alone on the desk; default the twin placing mesh
        ``name`` in :data:`LEARN_POSES`.
    calibration : path
        Calibration folder with the ``under`` section.
    library_path : path, optional
        Object library (default ``<calibration>/objects.json``).

    Raises
    ------
    PwbError
        No settled view of one whole object was seen.
    """
    from pwb.calibration.sessions import open_for_calibration, read_all
    from pwb.calibration.store import load_calibration
    from pwb.calibration.under import load_under
    from pwb.env import REPO_ROOT
    from pwb.tracking.library import ObjectLibrary, learn_model
    from pwb.tracking.tracker import ObjectTracker

    calibration = Path(calibration)
    lib_path = Path(library_path or calibration / LIBRARY_FILE)
    with tempfile.TemporaryDirectory() as tmp:
        if url is None:
            sc = Path(tmp) / f"learn_{name}.toml"
            sc.write_text(learn_scenario_text(
                name, rig_abs=str(REPO_ROOT / "scenes" / "rigs" / "reference.toml")))
            url = f"twin:{sc}"
        probe = load_calibration(calibration).section("under", path=calibration)
        w, h = int(probe.data["model"]["width"]), int(probe.data["model"]["height"])
        with open_for_calibration(url, (w, h) if url.startswith("twin:") else None,
                                  seed) as backend:
            cam = backend.cameras["under"]
            cal = load_under(calibration, cam.width, cam.height)
            images = read_all(cam)
    library = ObjectLibrary.load(lib_path) if lib_path.is_file() else ObjectLibrary()
    tracker = ObjectTracker(cal, library)
    views = shapes_of_views(images, tracker)
    if not views:
        raise PwbError(f"no settled view of one whole object in {len(images)} frames; show "
                       "the object alone, fully on the desk")
    model = learn_model(name, views)
    # read again under the lock: another `pwb learn` may have added an object meanwhile
    library = ObjectLibrary.update(lib_path, lambda lib: lib.add(model))
    return Learned(model, len(views), lib_path, len(library.models))
