"""``pwb calibrate`` and ``pwb learn``: the object pipeline's commands (issue 3).

Stage: calibration and recognition models, driven through a backend URL (the twin, a
recording or hardware); this module never imports the twin.

- ``pwb calibrate [--backend URL] [--out DIR] [--resolution WxH]`` plays the calibration
  sequence (default ``twin:scenes/scenarios/calibrate.toml``: empty desk, white card
  sweep, chessboards on the glass; see :func:`pwb.calibration.under.calibrate_from_frames`)
  and writes the ``under`` section of the calibration folder.
- ``pwb learn NAME [--backend URL] [--calibration DIR] [--library FILE]`` shows one object
  to the camera and adds it to the object library (default ``DIR/objects.json``). On the
  twin without ``--backend``, a scenario that places the library mesh ``NAME`` at the desk
  centre at yaw 0 (its frame; see :mod:`pwb.tracking.library`) and then at two other poses
  is written to a temporary file and played.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import numpy as np

from pwb.rig import parse_resolution

log = logging.getLogger(__name__)

DEFAULT_CALIBRATION = Path("calibration")
DEFAULT_CALIBRATE_SCENARIO = "scenes/scenarios/calibrate.toml"
LIBRARY_FILE = "objects.json"
#: Poses (x, y m, yaw deg) the twin's learn scenario shows the object in; the first one
#: defines the object's frame.
LEARN_POSES = ((0.0, 0.0, 0.0), (0.25, 0.15, 70.0), (-0.3, -0.2, 200.0))
LEARN_FRAMES_PER_POSE = 4


def _open(url: str, resolution, seed: int):
    from pwb.backends import open_backend

    opts = {"seed": seed}
    if resolution:
        opts["resolution"] = resolution
    if url.startswith("twin:"):
        opts["realism"] = True
    return open_backend(url, **opts)


def read_all(camera, limit: int = 10_000) -> list[np.ndarray]:
    """Every frame image of a finite camera (a scenario, a recording) until it ends."""
    out = []
    for _ in range(limit):
        try:
            frame, _info = camera.read()  # info (truth) is never read
        except StopIteration:
            break
        out.append(frame.image)
    return out


# --- calibrate ----------------------------------------------------------------------------

def _args_calibrate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", default=f"twin:{DEFAULT_CALIBRATE_SCENARIO}", metavar="URL",
                   help="what plays the calibration sequence (default: %(default)s)")
    p.add_argument("--out", type=Path, default=DEFAULT_CALIBRATION, metavar="DIR",
                   help="calibration folder (default: %(default)s)")
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="under-desk camera resolution, e.g. 640x480")
    p.add_argument("--seed", type=int, default=0)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from pwb.calibration.under import calibrate_from_frames, save_under
    from pwb.cli import say
    from pwb.errors import PwbError

    with _open(args.backend, parse_resolution(args.resolution), args.seed) as backend:
        if backend.lights is not None:
            backend.lights.set_under(True)
        images = read_all(backend.cameras["under"])
        nominal = backend.nominal_models["under"]
        rig = getattr(backend.rig, "name", "")
    fit = calibrate_from_frames(images, nominal)
    if not fit.ok:
        raise PwbError(f"calibration failed: {fit.reason} (frames: {fit.counts})")
    cal = fit.calibration
    path = save_under(args.out, cal, rig)
    say(f"under-desk calibration: {fit.counts['boards']} boards, reprojection rms "
        f"{cal.rms_px:.3f} px, k1 {cal.model.dist[0]:+.4f} k2 {cal.model.dist[1]:+.4f}, "
        f"{fit.counts['white']} white frames, {fit.counts['empty']} empty frames")
    say(f"wrote {path}")
    return 0


# --- learn ------------------------------------------------------------------------------

def _args_learn(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="object name (on the twin: a library mesh, e.g. box)")
    p.add_argument("--backend", default=None, metavar="URL",
                   help="a source showing the object alone on the desk (default: the twin "
                        "placing the library mesh NAME)")
    p.add_argument("--calibration", type=Path, default=DEFAULT_CALIBRATION, metavar="DIR")
    p.add_argument("--library", type=Path, default=None, metavar="FILE",
                   help=f"object library (default: DIR/{LIBRARY_FILE})")
    p.add_argument("--seed", type=int, default=0)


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


def cmd_learn(args: argparse.Namespace) -> int:
    from pwb.calibration.under import load_under
    from pwb.cli import say
    from pwb.env import REPO_ROOT
    from pwb.errors import PwbError
    from pwb.tracking.library import ObjectLibrary, learn_model
    from pwb.tracking.tracker import ObjectTracker

    lib_path = args.library or args.calibration / LIBRARY_FILE
    with tempfile.TemporaryDirectory() as tmp:
        url = args.backend
        if url is None:
            sc = Path(tmp) / f"learn_{args.name}.toml"
            sc.write_text(learn_scenario_text(
                args.name, rig_abs=str(REPO_ROOT / "scenes" / "rigs" / "reference.toml")))
            url = f"twin:{sc}"
        probe = None
        from pwb.calibration.store import load_calibration

        probe = load_calibration(args.calibration).section("under", path=args.calibration)
        w, h = int(probe.data["model"]["width"]), int(probe.data["model"]["height"])
        with _open(url, (w, h) if url.startswith("twin:") else None, args.seed) as backend:
            cam = backend.cameras["under"]
            cal = load_under(args.calibration, cam.width, cam.height)
            images = read_all(cam)
    library = ObjectLibrary.load(lib_path) if Path(lib_path).is_file() else ObjectLibrary()
    tracker = ObjectTracker(cal, library)
    views = shapes_of_views(images, tracker)
    if not views:
        raise PwbError(f"no settled view of one whole object in {len(images)} frames; show "
                       "the object alone, fully on the desk")
    model = learn_model(args.name, views)
    library.add(model)
    library.save(lib_path)
    say(f"learned {args.name}: {len(views)} views, area {model.area * 1e6:.0f} mm^2, "
        f"symmetry {'round' if model.fold == 0 else f'{model.fold}-fold'}; "
        f"library {lib_path} holds {len(library.models)} objects")
    return 0
