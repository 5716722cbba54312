"""Learning an object: show it to the under-desk camera, add its model to the library.

Stage: tracking, models. :func:`learn_object` plays a source that shows one object alone
on the desk (on the twin without a source: a scenario placing the library mesh at the
desk centre at yaw 0, which defines the object's frame, then at two other poses), keeps
one settled shape per pose (:func:`shapes_of_views`), learns the model
(:func:`pwb.tracking.library.learn_model`) and writes the library atomically.

:func:`learn_from_images` does the same from photographs of the under-lit desk (``pwb
learn NAME --image FILE...``): each photograph, of the calibration's size, showing the
object alone, is one view; the first defines the object's frame.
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
    from pwb.locks import check_writable
    from pwb.tracking.library import ObjectLibrary, learn_model
    from pwb.tracking.tracker import ObjectTracker

    calibration = Path(calibration)
    lib_path = Path(library_path or calibration / LIBRARY_FILE)
    if lib_path.parent.is_dir():  # before the session, not after it
        check_writable(lib_path.parent, "object library")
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


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pnm")


def image_paths(items) -> list[Path]:
    """Files of ``items`` (files, or folders whose images are taken sorted by name).

    Raises
    ------
    PwbError
        A path that does not exist, or no image at all.
    """
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            out += sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        elif p.is_file():
            out.append(p)
        else:
            raise PwbError(f"{p}: no such file or folder; give photographs of the under-lit "
                           "desk (or a folder of them)")
    if not out:
        raise PwbError(f"no photographs in {[str(i) for i in items]} (looked for "
                       f"{', '.join(IMAGE_SUFFIXES)})")
    return out


def read_desk_image(path: str | Path) -> np.ndarray:
    """(H, W) float32 in [0, 1] from a photograph: grey (colour converted), 8 or 16 bit.

    Raises
    ------
    PwbError
        Not an image OpenCV reads, or another bit depth.
    """
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise PwbError(f"{path}: not an image OpenCV can read")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.dtype == np.uint8:
        return img.astype(np.float32) / 255.0
    if img.dtype == np.uint16:
        return img.astype(np.float32) / 65535.0
    raise PwbError(f"{path}: {img.dtype} pixels; give 8- or 16-bit photographs")


def shapes_of_images(images: list[np.ndarray], tracker, labels: list[str]):
    """One shape per photograph showing exactly one whole object.

    Returns
    -------
    (shapes, skipped) : (list of Shape, list of str)
        ``skipped`` says, per photograph left out, why.
    """
    shapes, skipped = [], []
    for img, label in zip(images, labels, strict=True):
        blobs, found = tracker.shapes(img)
        if len(found) != 1:
            skipped.append(f"{label}: {len(found)} objects seen, need exactly one")
        elif blobs[0].cut:
            skipped.append(f"{label}: the object is cut by the image border")
        else:
            shapes.append(found[0])
    return shapes, skipped


@dataclass(frozen=True)
class LearnedFromImages:
    """A model learned from photographs, the photographs left out and why."""

    learned: Learned
    skipped: list


def learn_from_images(name: str, images, *, calibration: str | Path = "calibration",
                      library_path: str | Path | None = None) -> LearnedFromImages:
    """Learn object ``name`` from photographs of the under-lit desk and add it to the library.

    Parameters
    ----------
    images : list of paths
        Photographs (or folders of them), each showing the object alone, wholly on the desk,
        at the calibration's resolution; the first defines the object's frame (angle 0 and
        its reference point).
    calibration : path
        Calibration folder with the ``under`` section (its model and background).
    library_path : path, optional
        Object library (default ``<calibration>/objects.json``).

    Raises
    ------
    PwbError
        No usable photograph (each says why), or photographs of another size than the
        calibration (ConfigError naming both).
    """
    from pwb.calibration.under import load_under
    from pwb.tracking.library import ObjectLibrary, learn_model
    from pwb.tracking.tracker import ObjectTracker

    calibration = Path(calibration)
    lib_path = Path(library_path or calibration / LIBRARY_FILE)
    paths = image_paths(images)
    frames = [read_desk_image(p) for p in paths]
    h, w = frames[0].shape
    for p, f in zip(paths, frames, strict=True):
        if f.shape != (h, w):
            raise PwbError(f"{p} is {f.shape[1]}x{f.shape[0]}, {paths[0]} {w}x{h}: give "
                           "photographs of one camera at one resolution")
    cal = load_under(calibration, w, h)
    library = ObjectLibrary.load(lib_path) if lib_path.is_file() else ObjectLibrary()
    tracker = ObjectTracker(cal, library)
    views, skipped = shapes_of_images(frames, tracker, [p.name for p in paths])
    if not views:
        raise PwbError(f"no photograph shows one whole object: {'; '.join(skipped)}")
    model = learn_model(name, views)
    library.add(model)
    library.save(lib_path)
    return LearnedFromImages(Learned(model, len(views), lib_path, len(library.models)),
                             skipped)
