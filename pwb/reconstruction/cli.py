"""``pwb reconstruct`` and ``pwb evaluate``: capture + hull through a backend, and Metro.

Stage: command line of the reconstruction. ``reconstruct`` opens a backend by URL (default
the twin playing ``scenes/scenarios/reconstruct_cone.toml``), captures one checked frame per
ceiling light (:mod:`capture`), builds the hull with the rig's nominal light positions and
camera models (the seam where calibration files will plug in) and exports it. ``evaluate``
measures a mesh against a reference mesh (Metro distances, optionally after the paper's
alignment, and MeshLab's figures beside).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from pwb.errors import ConfigError, PwbError
from pwb.rig import parse_resolution

log = logging.getLogger(__name__)

DEFAULT_URL = "twin:scenes/scenarios/reconstruct_cone.toml"


def _say(*parts) -> None:
    from pwb.cli import say

    say(*parts)


def _args_reconstruct(p: argparse.ArgumentParser) -> None:
    p.add_argument("url", nargs="?", default=DEFAULT_URL,
                   help="backend URL (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("out/reconstruct"), metavar="DIR",
                   help="output folder (default: %(default)s)")
    p.add_argument("--formats", default="ply,obj,stl,gltf",
                   help="comma-separated mesh formats (default: %(default)s)")
    p.add_argument("--side", action="store_true",
                   help="add the side camera's silhouette cone (cuts caps over flat tops)")
    p.add_argument("--tol-mm", type=float, default=None,
                   help="polygon simplification tolerance on the desk, mm")
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="under-desk camera resolution (twin only), e.g. 640x480")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--no-realism", dest="realism", action="store_false", default=None)
    p.add_argument("--no-plot", dest="plot", action="store_false",
                   help="skip hull.png (the shadows with their polygons, and the hull)")


def cmd_reconstruct(args: argparse.Namespace) -> int:
    from pwb.backends import open_backend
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
        t0 = time.perf_counter()
        cap = capture_shadows(backend, side=args.side)
        t_cap = time.perf_counter() - t0
        if not cap.ok:
            raise PwbError(f"capture refused: {cap.reason}")
        for k in cap.dark_lights:
            _say(f"warning: ceiling light {k} gave a dark frame (burnt out?); view dropped")
        under = backend.nominal_models["under"]
        side_model = backend.nominal_models.get("side")
        tol = None if args.tol_mm is None else args.tol_mm * 1e-3
        side_frames = list(cap.side_frames.values()) if args.side else None
        res, views = reconstruct_from_frames(cap.frames, under, rig.ceiling.positions,
                                             side_frames=side_frames, side_model=side_model,
                                             desk_z=rig.desk.z, tol_m=tol, flags=cap.flags)
    if not res.ok:
        raise PwbError(f"reconstruction refused: {res.reason}")
    report = {
        "source": args.url, "rig": rig.name,
        "lights_used": list(res.views_used),
        "lights_dropped": {str(k): list(v) for k, v in res.dropped.items()},
        "light_positions_m": {str(k): rig.ceiling.positions[k].tolist()
                              for k in res.views_used},
        "light_positions_source": "rig nominal",
        "camera_model_source": "backend nominal (calibration seam)",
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
    _say(f"hull from {len(res.views_used)} lights: {len(res.mesh.faces)} faces, "
         f"volume {res.mesh.volume * 1e6:.0f} cm^3, {res.timings_ms['total']:.0f} ms "
         f"(capture {cap.duration_s:.2f} s of backend time)")
    shown = list(paths.values()) + ([Path(args.out) / "hull.png"] if args.plot else [])
    _say("wrote " + ", ".join(str(p) for p in shown))
    return 0


def _args_evaluate(p: argparse.ArgumentParser) -> None:
    p.add_argument("mesh", type=Path, help="reconstructed mesh (PLY, OBJ, STL, glTF)")
    p.add_argument("truth", type=Path, help="reference mesh in the same frame")
    p.add_argument("--samples", type=int, default=100_000, help="per direction")
    p.add_argument("--align", action="store_true",
                   help="align centres of mass and principal axes first (the paper's method)")
    p.add_argument("--diameter", type=float, default=None,
                   help="object diameter (m) for the percentages (default: the reference "
                        "mesh's largest horizontal extent)")
    p.add_argument("--pymeshlab", action="store_true", help="also run MeshLab's filter")


def cmd_evaluate(args: argparse.Namespace) -> int:
    import trimesh

    from pwb.reconstruction.evaluation import (
        align_principal,
        horizontal_diameter,
        metro,
        pymeshlab_hausdorff,
    )

    meshes = []
    for p in (args.mesh, args.truth):
        if not p.is_file():
            raise ConfigError(p, "<file>", "does not exist", "give a mesh file path")
        m = trimesh.load(p, force="mesh")
        if len(m.faces) == 0:
            raise ConfigError(p, "<mesh>", "has no triangles", "export a triangle mesh")
        meshes.append(m)
    rec, truth = meshes
    if args.align:
        rec, _ = align_principal(rec, truth)
    d = args.diameter or horizontal_diameter(truth)
    r = metro(rec, truth, diameter_m=d, samples=args.samples)
    _say(f"diameter {d:.4f} m, {args.samples} samples per direction"
         + (", aligned" if args.align else ""))
    _say(f"max  {r.max_m:.5f} m  ({r.max_pct:.2f} %)")
    _say(f"mean {r.mean_m:.5f} m  ({r.mean_pct:.2f} %)")
    _say(f"rms  {r.rms_m:.5f} m  ({r.rms_pct:.2f} %)")
    if args.pymeshlab:
        ml = pymeshlab_hausdorff(rec, truth, samples=args.samples)
        _say(f"pymeshlab: max {ml['max_m']:.5f} m, mean {ml['mean_m']:.5f} m, "
             f"rms {ml['rms_m']:.5f} m")
    return 0
