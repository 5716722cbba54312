"""``pwb reconstruct``, ``pwb calibrate-lights`` and ``pwb evaluate``.

``reconstruct`` opens a backend by URL (default the twin playing
``scenes/scenarios/reconstruct_cone.toml``), captures one checked frame per ceiling light
(:mod:`pwb.reconstruction.capture`), builds the hull with the camera models and light
positions that :mod:`pwb.calibration.inputs` chooses (the calibration folder's, the rig's
nominal ones where a section is missing) and exports it. ``calibrate-lights`` plays a rod
session (:func:`pwb.calibration.sessions.calibrate_lights_session`) and writes the folder's
``lights`` section. ``evaluate`` measures a mesh against a reference mesh (Metro distances,
optionally after the paper's alignment, and MeshLab's figures beside).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

from pwb.cli.console import Command, nonneg_int, positive_float, say
from pwb.errors import PwbError
from pwb.rig import parse_resolution

log = logging.getLogger(__name__)

DEFAULT_URL = "twin:scenes/scenarios/reconstruct_cone.toml"
DEFAULT_LIGHTS_URL = "twin:scenes/scenarios/calibrate_lights.toml"


def args_reconstruct(p: argparse.ArgumentParser) -> None:
    p.add_argument("url", nargs="?", default=DEFAULT_URL,
                   help="backend URL (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("out/reconstruct"), metavar="DIR",
                   help="output folder (default: %(default)s)")
    p.add_argument("--formats", default="ply,obj,stl,gltf",
                   help="comma-separated mesh formats (default: %(default)s)")
    p.add_argument("--side", action="store_true",
                   help="add the side camera's silhouette cone (cuts caps over flat tops)")
    p.add_argument("--tol-mm", type=positive_float, default=None,
                   help="polygon simplification tolerance on the desk, mm")
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="under-desk camera resolution (twin only), e.g. 640x480")
    p.add_argument("--seed", type=nonneg_int, default=None)
    p.add_argument("--no-realism", dest="realism", action="store_false", default=None)
    p.add_argument("--no-plot", dest="plot", action="store_false",
                   help="skip hull.png (the shadows with their polygons, and the hull)")
    p.add_argument("--calibration", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder whose 'lights' section gives the light positions "
                        "(default: %(default)s; the rig's nominal ones where it has none)")


def cmd_reconstruct(args: argparse.Namespace) -> int:
    from pwb.backends import open_backend
    from pwb.calibration.inputs import camera_models, light_positions
    from pwb.reconstruction.capture import capture_shadows
    from pwb.reconstruction.export import export_mesh
    from pwb.reconstruction.reconstruct import reconstruct_from_frames

    opts = {}
    if args.seed is not None:
        opts["seed"] = args.seed
    if args.realism is not None:
        opts["realism"] = args.realism
    res_opt = parse_resolution(args.resolution)
    if res_opt:
        opts["resolution"] = res_opt
    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    with open_backend(args.url, **opts) as backend:
        rig = backend.rig
        if rig is None:
            raise PwbError(f"{args.url}: the backend does not say which rig it is; the "
                           "reconstruction needs the light positions (open a twin: scenario "
                           "or a hardware backend with a rig)")
        from pwb.bringup import use_light_timing

        use_light_timing(backend, args.calibration)  # the settle time pwb doctor measured
        t0 = time.perf_counter()
        cap = capture_shadows(backend, side=args.side)
        t_cap = time.perf_counter() - t0
        if not cap.ok:
            raise PwbError(f"capture refused: {cap.reason}")
        for k in cap.dark_lights:
            say(f"warning: ceiling light {k} gave a dark frame (burnt out?); view dropped")
        under, side_model, model_source = camera_models(args.calibration, backend, report=say)
        tol = None if args.tol_mm is None else args.tol_mm * 1e-3
        side_frames = list(cap.side_frames.values()) if args.side else None
        lights_world, lights_source = light_positions(args.calibration, rig)
        res, views = reconstruct_from_frames(cap.frames, under, lights_world,
                                             side_frames=side_frames, side_model=side_model,
                                             desk_z=rig.desk.z, tol_m=tol, flags=cap.flags)
    if not res.ok:
        raise PwbError(f"reconstruction refused: {res.reason}")
    report = {
        "source": args.url, "rig": rig.name,
        "lights_used": list(res.views_used),
        "lights_dropped": {str(k): list(v) for k, v in res.dropped.items()},
        "light_positions_m": {str(k): lights_world[k].tolist() for k in res.views_used},
        "light_positions_source": lights_source,
        "camera_model_source": model_source,
        "resolution": [under.width, under.height], "side_silhouette": bool(args.side),
        "polygon_vertices": {str(v.light): v.n_vertices for v in views},
        "timings_ms": {"capture_wall": t_cap * 1e3, **res.timings_ms},
        "capture_backend_s": cap.duration_s,
    }
    if args.plot:
        from pwb.reconstruction.plot import plot_reconstruction

        plot_reconstruction(cap.frames, views, under, res.mesh, Path(args.out) / "hull.png",
                            desk_z=rig.desk.z, title=f"{args.url}: hull from "
                            f"{len(res.views_used)} lights")
        report["plot"] = "hull.png"
    paths = export_mesh(res.mesh, args.out, formats=formats, report=report)
    say(f"hull from {len(res.views_used)} lights: {len(res.mesh.faces)} faces, "
         f"volume {res.mesh.volume * 1e6:.0f} cm^3, {res.timings_ms['total']:.0f} ms "
         f"(capture {cap.duration_s:.2f} s of backend time)")
    shown = list(paths.values()) + ([Path(args.out) / "hull.png"] if args.plot else [])
    say("wrote " + ", ".join(str(p) for p in shown))
    return 0


def args_calibrate_lights(p: argparse.ArgumentParser) -> None:
    p.add_argument("url", nargs="?", default=DEFAULT_LIGHTS_URL,
                   help="backend URL of the rod session (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("calibration"), metavar="DIR",
                   help="calibration folder; its 'lights' section is written (default: "
                        "%(default)s)")
    p.add_argument("--marks", default=None,
                   help="the rod's marks in order, 'x,y;x,y;...' in desk metres (default: "
                        "the 3 x 3 grid of the twin's calibrate_lights scenario), or "
                        "'recover:N' for N placements whose bases are found from the shadows")
    p.add_argument("--rod", default="0.5,0.01", metavar="HEIGHT,RADIUS",
                   help="the rod's height and radius in metres (default: %(default)s)")


def parse_marks(text: str | None):
    from pwb.reconstruction.lights_session import DEFAULT_MARKS_XY

    if text is None:
        return list(DEFAULT_MARKS_XY), None
    if text.startswith("recover:"):
        try:
            return None, int(text.split(":", 1)[1])
        except ValueError:
            raise PwbError(f"--marks {text!r}: write recover:N with N a whole number of "
                           "placements") from None
    try:
        marks = [tuple(float(v) for v in m.split(",")) for m in text.split(";") if m.strip()]
    except ValueError:
        marks = []
    if not marks or any(len(m) != 2 for m in marks):
        raise PwbError(f"--marks {text!r}: write x,y pairs in metres separated by ';', e.g. "
                       "'-0.25,-0.18;0,0;0.25,0.18'")
    return marks, None


def cmd_calibrate_lights(args: argparse.Namespace) -> int:
    import numpy as np

    from pwb.calibration.sessions import calibrate_lights_session
    from pwb.reconstruction.lights_calib import CalibrationRod

    marks_xy, n_recover = parse_marks(args.marks)
    try:
        h, r = (float(v) for v in args.rod.split(","))
    except ValueError:
        raise PwbError(f"--rod {args.rod!r}: write HEIGHT,RADIUS in metres, e.g. 0.5,0.01"
                       ) from None
    rod = CalibrationRod(h, r)

    def prompt(j: int) -> None:
        where = (f"mark {j} at ({marks_xy[j][0]:+.3f}, {marks_xy[j][1]:+.3f}) m"
                 if marks_xy is not None else f"placement {j + 1} of {n_recover}")
        say(f"stand the rod on {where}; the capture starts when it stands still")

    done = calibrate_lights_session(args.url, args.out, marks_xy=marks_xy, n_recover=n_recover,
                                    rod=rod, on_mark=prompt, report=say)
    cal, nominal = done.calibration, done.rig.ceiling.positions
    say(" light   nominal (m)              calibrated (m)           shift (mm)  rms (mm)")
    for k in range(len(nominal)):
        n_, c_ = nominal[k], cal.positions[k]
        state = "" if cal.calibrated[k] else "  NOT calibrated"
        say(f" {k:5d}   ({n_[0]:+.3f}, {n_[1]:+.3f}, {n_[2]:.3f})   "
            f"({c_[0]:+.3f}, {c_[1]:+.3f}, {c_[2]:.3f})   {cal.shift_m[k] * 1e3:8.1f}  "
            f"{cal.residual_m[k] * 1e3:8.2f}{state}")
    if done.path is None:
        raise PwbError(f"light calibration failed: {cal.reason}; nothing written. Check the "
                       "rod's marks and that every light's shadow of the rod stays on the desk")
    say(f"wrote the 'lights' section of {done.path}: {len(nominal)} lights from "
        f"{len(done.session.placements)} rod placements, largest shift "
        f"{np.max(cal.shift_m) * 1e3:.1f} mm")
    return 0


def _samples(text: str) -> int:
    from pwb.reconstruction.evaluation import MAX_SAMPLES

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 1 <= v <= MAX_SAMPLES:
        raise argparse.ArgumentTypeError(f"{v}: give 1..{MAX_SAMPLES} samples per direction")
    return v


def _positive_m(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of metres") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive, finite length (m)")
    return v


def args_evaluate(p: argparse.ArgumentParser) -> None:
    p.add_argument("mesh", type=Path, help="reconstructed mesh (PLY, OBJ, STL, glTF)")
    p.add_argument("truth", type=Path, help="reference mesh in the same frame")
    p.add_argument("--samples", type=_samples, default=100_000, help="per direction "
                   "(1..5000000, default %(default)s)")
    p.add_argument("--allow-open", action="store_true",
                   help="measure meshes that are not closed surfaces (refused by default)")
    p.add_argument("--align", action="store_true",
                   help="align centres of mass and principal axes first (the paper's method)")
    p.add_argument("--diameter", type=_positive_m, default=None,
                   help="object diameter (m) for the percentages (default: the reference "
                        "mesh's largest horizontal extent)")
    p.add_argument("--pymeshlab", action="store_true", help="also run MeshLab's filter")


def cmd_evaluate(args: argparse.Namespace) -> int:
    from pwb.reconstruction.evaluation import (
        align_principal,
        horizontal_diameter,
        load_mesh,
        metro,
        pymeshlab_hausdorff,
    )

    rec, truth = (load_mesh(p, require_closed=not args.allow_open)
                  for p in (args.mesh, args.truth))
    if args.align:
        rec, _ = align_principal(rec, truth)
    d = args.diameter or horizontal_diameter(truth)
    r = metro(rec, truth, diameter_m=d, samples=args.samples)
    say(f"diameter {d:.4f} m, {args.samples} samples per direction"
         + (", aligned" if args.align else ""))
    say(f"max  {r.max_m:.5f} m  ({r.max_pct:.2f} %)")
    say(f"mean {r.mean_m:.5f} m  ({r.mean_pct:.2f} %)")
    say(f"rms  {r.rms_m:.5f} m  ({r.rms_pct:.2f} %)")
    if args.pymeshlab:
        ml = pymeshlab_hausdorff(rec, truth, samples=args.samples)
        say(f"pymeshlab: max {ml['max_m']:.5f} m, mean {ml['mean_m']:.5f} m, "
             f"rms {ml['rms_m']:.5f} m")
    return 0


COMMANDS = [
    Command("reconstruct", "capture shadows through a backend and build the visual hull",
            cmd_reconstruct, args_reconstruct),
    Command("calibrate-lights", "find the ceiling lights from a rod's shadows (writes 'lights')",
            cmd_calibrate_lights, args_calibrate_lights),
    Command("evaluate", "measure a mesh against a reference (Metro: max, mean, RMS)",
            cmd_evaluate, args_evaluate),
]
