"""The rendered stage: the twin renders the shadows, the pipeline reconstructs them.

Stage: design, units of work that go through the backend seam only
(:func:`pwb.backends.open_backend` with a ``twin:`` scenario written for the unit), so pwb
still never imports the twin. Calibration is made the way ``pwb run`` makes it on its first
run (:mod:`pwb.calibration.sessions`: the under-desk camera from the chessboard scenario,
the side camera from the side boards, the ceiling lights from the rod session), here on
copies of those scenarios that name the rig under study; the pipeline then takes its models
and light positions from that folder through :mod:`pwb.calibration.inputs`, as
``pwb reconstruct`` does.

Calibration folders are cached under a root by content: the cameras' sections once per
camera set, the lights' once per rig, so a sweep's confirmation calibrates each layout once.
"""

from __future__ import annotations

import json
import logging
import re
import shutil
import time
from pathlib import Path

import numpy as np

from pwb.design.objects import OBJECT_LIFT_M, PoseSpec, diameter_m, placed_mesh
from pwb.design.rigfile import digest, dumps, rig_from_flat
from pwb.env import REPO_ROOT
from pwb.errors import PwbError
from pwb.recording import atomic_write_bytes

log = logging.getLogger(__name__)

SCENARIOS = REPO_ROOT / "scenes" / "scenarios"
DEFAULT_ROOT = Path("out/design/calibration")
#: Rig tables the cameras' calibration depends on (the lights' depends on all of it).
CAMERA_TABLES = ("desk", "under_camera", "side_camera", "side_light", "under_lights",
                 "sensor", "render")


def _scenario_copy(src: Path, rig_file: Path, dst: Path,
                   rod_file: Path | None = None) -> Path:
    """``src`` with its rig replaced by ``rig_file`` and relative paths made absolute.

    ``rod_file``, when given, replaces the scenario's calibration rod mesh. Written once,
    atomically.
    """
    text = src.read_text()
    text = re.sub(r'(?m)^rig = ".*"$', f"rig = {json.dumps(str(rig_file))}", text)
    text = re.sub(r'"(\.\./[^"]+)"', lambda m: json.dumps(str((src.parent / m.group(1))
                                                              .resolve())), text)
    if rod_file is not None:
        text = re.sub(r'mesh = "[^"]*calibration_rod\.ply"',
                      f"mesh = {json.dumps(str(rod_file))}", text)
    atomic_write_bytes(dst, text.encode())
    return dst


def _write_rig(flat: dict, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "rig.toml"
    if not path.is_file():
        path.write_text(dumps(flat, "The rig under study, flattened (pwb design)."))
    return path


#: Rod heights (m) the light calibration tries, tallest first (the longest lever).
ROD_HEIGHTS_M = (0.5, 0.4, 0.3, 0.2)


def calibration_rod(rig, marks_xy=None):
    """The tallest calibration rod whose shadows stay off the desk's front edge.

    On the front edge a shadow reads as an arm over the desk and the capture is refused;
    lamps far out behind the desk (a wide ring) throw the 0.5 m rod's shadow from the
    front marks across it. ``marks_xy`` defaults to the session's 3 x 3 grid.
    """
    from pwb.reconstruction.lights_calib import CalibrationRod
    from pwb.reconstruction.lights_session import DEFAULT_MARKS_XY

    marks = np.asarray(marks_xy if marks_xy is not None else DEFAULT_MARKS_XY, float)
    hx, hy = rig.desk.half_extent
    z0 = rig.desk.z
    for h in ROD_HEIGHTS_M:
        rod = CalibrationRod(h, 0.01)
        clear = True
        for L in np.asarray(rig.ceiling.positions, float):
            s = (L[2] - z0) / (L[2] - z0 - h)
            tip = L[:2] + (marks - L[:2]) * s
            # the tip's disc (radius widened by s) within 2 cm of the front edge, over glass
            near = (tip[:, 1] - rod.radius_m * s < -hy + 0.02) & (np.abs(tip[:, 0]) < hx)
            clear &= not near.any()
        if clear:
            return rod
    return CalibrationRod(ROD_HEIGHTS_M[-1], 0.01)


def calibrate_unit(task: dict) -> dict:
    """Calibrate a rig on the twin into ``root/<rig digest>/`` (cached).

    Parameters
    ----------
    task : dict
        ``rig`` (flattened table), ``root`` (cache folder).

    Returns
    -------
    dict
        ``folder``, ``rig_file``, ``made`` (sections made now) and ``seconds``.

    Raises
    ------
    PwbError
        A calibration session failed (the message says which and why).
    """
    from pwb.calibration.sessions import (
        calibrate_lights_session,
        calibrate_side_session,
        calibrate_under_session,
    )
    from pwb.env import configure_llvm

    configure_llvm()
    flat, root = task["rig"], Path(task["root"]).resolve()
    rig = rig_from_flat(flat)
    folder = root / f"rig-{digest(flat)}"
    rig_file = _write_rig(flat, folder)
    t0 = time.perf_counter()
    made = []
    cams = root / f"cameras-{digest({k: flat.get(k) for k in CAMERA_TABLES})}"
    if not (cams / "calibration.json").is_file() or not (cams / "done").is_file():
        cams.mkdir(parents=True, exist_ok=True)
        cam_rig = _write_rig(flat, cams)
        res = (rig.under_camera.width, rig.under_camera.height)
        for scn, session, kw in (("calibrate.toml", calibrate_under_session,
                                  {"resolution": res}),
                                 ("calibrate_side.toml", calibrate_side_session, {})):
            copy = _scenario_copy(SCENARIOS / scn, cam_rig, cams / scn)
            session(f"twin:{copy}", cams, **kw)
        (cams / "done").write_text("under, side\n")
        made += ["under", "side"]
    if not (folder / "done").is_file():
        for f in cams.iterdir():  # the cameras' sections: calibration.json and its arrays
            if f.suffix in (".json", ".npz"):
                shutil.copyfile(f, folder / f.name)
        rod = calibration_rod(rig)
        rod_file = None
        if rod.height_m != 0.5:  # the scenario's rod mesh is the 0.5 m one: swap it
            rod_file = folder / "calibration_rod.ply"
            rod.mesh().export(rod_file)
        scn = _scenario_copy(SCENARIOS / "calibrate_lights.toml", rig_file,
                             folder / "calibrate_lights.toml", rod_file)
        done = calibrate_lights_session(f"twin:{scn}", folder, rod=rod)
        if done.path is None:
            raise PwbError(f"light calibration failed on rig {rig.name}: "
                           f"{done.calibration.reason}")
        (folder / "done").write_text("lights\n")
        made.append("lights")
    return {"folder": str(folder), "rig_file": str(rig_file), "made": made,
            "seconds": time.perf_counter() - t0}


def _pose_scenario(task: dict, folder: Path) -> Path:
    p = task["pose"]
    name = task["object"]
    path = folder / "poses" / f"{name}_{p['index']}_{task['seed']}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        f'name = "design_{name}_{p["index"]}"\nrig = {json.dumps(task["rig_file"])}\n'
        f"duration = 30.0\nseed = {int(task['seed'])}\nrealism = true\n\n"
        f'[[objects]]\nid = "obj"\nmesh = "{name}"\n\n'
        f'[[events]]\nt = 0.0\nobject = "obj"\n'
        f'place = {{ x = {p["x"]!r}, y = {p["y"]!r}, yaw = {p["yaw_deg"]!r} }}\n\n'
        f"[[events]]\nt = 0.0\nlights = {{}}\n")
    return path


class Stages:
    """The backends a process has opened, one per rig, to stage the next unit on.

    The first unit of a rig opens its backend (the twin loads the Mitsuba scene and
    compiles its kernels); every later unit of that rig *restages* it
    (:attr:`pwb.backends.Backend.restage`: the object re-placed in the loaded scene), which
    gives the frames a fresh open gives. A Ray render actor holds one (:mod:`pwb.design.
    engines`); the other processes (the local pool's workers, this one) share
    :data:`PROCESS_STAGES`.

    Parameters
    ----------
    keep : int
        Rigs held at once (the least recently used is let go).

    Attributes
    ----------
    loads : int
        Backends opened (scene loads); ``restaged``: units staged on a loaded one.
    """

    def __init__(self, keep: int = 2):
        self.keep = int(keep)
        self.loads = 0
        self.restaged = 0
        self._held: dict[str, object] = {}

    def open(self, key: str, url: str):
        """A backend on ``url`` (a scenario of the rig named by ``key``)."""
        from pwb.backends import open_backend
        from pwb.errors import BackendError

        held = self._held.pop(key, None)
        backend = None
        if held is not None and held.restage is not None:
            try:
                backend = held.restage(url)
                self.restaged += 1
            except BackendError as e:
                log.info("loading the scene again: %s", e)
        if backend is None:
            backend = open_backend(url)
            self.loads += 1
        self._held[key] = backend
        while len(self._held) > self.keep:
            self._held.pop(next(iter(self._held)))
        return backend

    def info(self) -> dict:
        return {"loads": self.loads, "restaged": self.restaged, "rigs_held": len(self._held)}


#: The stages of this process (the local pool's workers and in-process runs).
PROCESS_STAGES = Stages()


def render_unit(task: dict, stages: Stages | None = None) -> dict:
    """One rendered reconstruction: a pure function of (rig, object, pose, seed).

    Parameters
    ----------
    task : dict
        ``rig`` (flattened table), ``folder`` and ``rig_file`` (from :func:`calibrate_unit`),
        ``object``, ``pose``, ``seed`` (the twin's noise and Metro's), ``samples``.
    stages : Stages, optional
        Where the backend comes from: a rig's scene is loaded once per :class:`Stages`
        and re-used for its later units (default :data:`PROCESS_STAGES`). The result
        does not depend on it.

    Returns
    -------
    dict
        As :func:`pwb.design.floor.floor_unit` (``ok``, scores or ``reason``) plus
        ``capture_s`` (backend time of the capture) and ``hull_ms``.
    """
    from pwb.calibration.inputs import camera_models, light_positions
    from pwb.design.floor import _scores, bbox_diagonal_m
    from pwb.env import configure_llvm
    from pwb.reconstruction.capture import capture_shadows
    from pwb.reconstruction.reconstruct import reconstruct_from_frames

    configure_llvm()
    folder = Path(task["folder"])
    p = task["pose"]
    name = task["object"]
    pose = PoseSpec(p["x"], p["y"], float(np.radians(p["yaw_deg"])), p["index"])
    scn = _pose_scenario(task, folder)
    out = {"object": name, "pose": p, "seed": int(task["seed"])}
    t0 = time.perf_counter()
    stages = PROCESS_STAGES if stages is None else stages
    with stages.open(digest(task["rig"]), f"twin:{scn}") as backend:
        rig = backend.rig
        cap = capture_shadows(backend)
        if not cap.ok:
            out.update(ok=False, reason=f"capture refused: {cap.reason}")
            return out
        under, _side, _src = camera_models(folder, backend)
        lights, _lsrc = light_positions(folder, rig)
        res, _views = reconstruct_from_frames(cap.frames, under, lights, desk_z=rig.desk.z,
                                              flags=cap.flags)
    out["render_s"] = time.perf_counter() - t0
    out["capture_s"] = cap.duration_s
    out["views_used"] = [int(k) for k in res.views_used]
    out["dropped"] = {str(k): list(v) for k, v in res.dropped.items()}
    if not res.ok:
        out.update(ok=False, reason=res.reason)
        return out
    truth = placed_mesh(name, pose, OBJECT_LIFT_M)
    out.update(ok=True, hull_ms=res.timings_ms["total"],
               **_scores(res.mesh, truth, diameter_m(name), bbox_diagonal_m(truth),
                         int(task.get("samples", 20_000)), int(task["seed"])))
    return out


def rendered_stage(flat: dict, pose_sets: dict, seed: int, engine,
                   calibration_root: str | Path | None = None, *, samples: int = 20_000,
                   rig_path=None) -> dict:
    """Calibrate the rig (cached) and render + reconstruct every (object, pose).

    Returns
    -------
    dict
        ``calibration`` (the folder, what was made), ``results`` (one per unit) and the
        summary of :func:`pwb.design.summary.summarise` (``rendered_`` prefixed means).
    """
    from pwb.design.summary import summarise

    root = Path(calibration_root or DEFAULT_ROOT)
    (cal,) = engine.map("calibrate", [{"rig": flat, "root": str(root)}], desc="calibrate")
    tasks = [{"rig": flat, "folder": cal["folder"], "rig_file": cal["rig_file"],
              "object": name, "pose": p.to_dict(), "seed": int(seed) + p.index,
              "samples": samples}
             for name, ps in pose_sets.items() for p in ps]
    units = engine.map("render", tasks, desc="render")
    summ = summarise(units, list(pose_sets), prefix="rendered_")
    return {"calibration": cal, **summ, "results": units}
