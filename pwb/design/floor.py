"""The floor: the visual hull of exact shadows, scored as the paper's Table 1.

Stage: design, one unit of work. For a rig, an object and a pose, the object's true mesh
casts one exact shadow per ceiling light (:mod:`pwb.design.truth`); views the pipeline
would drop (a shadow leaving the camera's view) are dropped; the rest go through the
pipeline's own hull (:func:`pwb.reconstruction.hull.visual_hull`) and are measured with
its Metro distances (:func:`pwb.reconstruction.evaluation.metro`). This is what a perfect
imaging pipeline would give with this rig: the rig's own limit.

A pose whose usable views are too few is **not reconstructed**: the result says so (with
the pipeline's reason) and carries no error, so a layout whose lights cannot see the desk
never scores as a perfect one.

The **blind spot** is the cap the hull leaves over a flat top (the paper's cylinder
problem): the hull's highest point above the object's; with ``side=True`` also the cap
after the side camera's exact silhouette cuts it, and the error then.
"""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from pwb.design.objects import OBJECT_LIFT_M, PoseSpec, diameter_m, placed_mesh
from pwb.design.rigfile import rig_from_flat
from pwb.design.truth import exact_views, side_cone, view_region

#: Metro samples per direction for the designer's floors (the benchmark uses 100,000;
#: 10,000 moves a mean by well under 1 % of itself and is ten times faster).
DEFAULT_SAMPLES = 10_000
#: Dense surface samples behind each distance index (candidate triangles for the exact
#: point-to-triangle distances; :class:`pwb.reconstruction.evaluation.SurfaceDistance`
#: defaults to 200,000). Against brute-force exact distances, 25,000 moves a mean by about
#: 1e-4 of itself (200,000: 5e-6), far below Metro's sampling noise at the designer's
#: 3,000 to 20,000 samples, and builds eight times faster.
INDEX_SAMPLES = 25_000


def flat_top_m2(mesh, tol_m: float = 1e-3) -> float:
    """Area (m^2) of the up-facing horizontal faces at the mesh's top (0 for a cone)."""
    n = mesh.face_normals
    zc = mesh.triangles_center[:, 2]
    top = (n[:, 2] > 0.999) & (zc > mesh.bounds[1, 2] - tol_m)
    return float(mesh.area_faces[top].sum())


def bbox_diagonal_m(mesh) -> float:
    """The object's bounding-box diagonal (m)."""
    lo, hi = mesh.bounds
    return float(np.linalg.norm(hi - lo))


@lru_cache(maxsize=256)
def _truth_side(key: tuple, samples: int, seed: int, index_samples: int = INDEX_SAMPLES):
    """Metro's truth-side half for one placed object, cached per worker: the truth's
    samples (seed + 1) and its distance index (seed + 2), as
    :func:`pwb.reconstruction.evaluation.metro` draws them. ``key`` = (name, x, y, yaw,
    lift)."""
    from pwb.reconstruction.evaluation import SurfaceDistance, sample_surface

    name, x, y, yaw, lift = key
    truth = placed_mesh(name, PoseSpec(x, y, yaw, 0), lift)
    pb, _ = sample_surface(truth.vertices, truth.faces, samples, seed=seed + 1)
    return pb, SurfaceDistance(truth.vertices, truth.faces, seed=seed + 2,
                               n_index=index_samples)


def metro_cached(rec, truth_key: tuple, *, diameter_m: float, samples: int, seed: int,
                 index_samples: int = INDEX_SAMPLES):
    """:func:`pwb.reconstruction.evaluation.metro` of ``rec`` against the placed object
    ``truth_key``, with the truth's half cached (half the index builds when many layouts
    are scored on the same poses) and ``index_samples`` behind each distance index (with
    metro's 200,000: metro's numbers exactly)."""
    from pwb.reconstruction.evaluation import MetroResult, SurfaceDistance, sample_surface

    pb, sd_truth = _truth_side(truth_key, samples, seed, int(index_samples))
    pa, _ = sample_surface(rec.vertices, rec.faces, samples, seed=seed)
    d_ab = sd_truth(pa)
    d_ba = SurfaceDistance(rec.vertices, rec.faces, seed=seed + 3,
                           n_index=int(index_samples))(pb)
    d = np.concatenate([d_ab, d_ba])
    mx, mean, rms = float(d.max()), float(d.mean()), float(np.sqrt(np.mean(d ** 2)))
    k = 100.0 / diameter_m
    return MetroResult(mx, mean, rms, mx * k, mean * k, rms * k, float(diameter_m),
                       float(d_ab.mean()), float(d_ba.mean()), int(samples))


def _scores(rec, truth, diam: float, diag: float, samples: int, seed: int,
            truth_key: tuple | None = None) -> dict:
    from pwb.reconstruction.evaluation import metro

    if truth_key is None:
        r = metro(rec, truth, diameter_m=diam, samples=samples, seed=seed)
    else:
        r = metro_cached(rec, truth_key, diameter_m=diam, samples=samples, seed=seed)
    k = diam / diag
    return {"mean_pct": r.mean_pct, "rms_pct": r.rms_pct, "max_pct": r.max_pct,
            "mean_m": r.mean_m, "rms_m": r.rms_m, "max_m": r.max_m,
            "mean_pct_diag": r.mean_pct * k, "rms_pct_diag": r.rms_pct * k,
            "max_pct_diag": r.max_pct * k}


def floor_unit(task: dict) -> dict:
    """One floor evaluation: a pure function of (rig, object, pose, seed).

    Parameters
    ----------
    task : dict
        ``rig`` (flattened rig table, :mod:`pwb.design.rigfile`), ``object`` (library
        name), ``pose`` (:meth:`PoseSpec.to_dict`), ``seed`` (Metro's), optional
        ``samples`` (Metro samples per direction) and ``side`` (also the blind spot with
        the side camera's silhouette).

    Returns
    -------
    dict
        ``ok``; when ok the Table 1 scores (``mean_pct``, ``rms_pct``, ``max_pct`` in % of
        the object's diameter, the same in % of its bounding-box diagonal ``*_pct_diag``,
        and in metres), ``cap_mm`` (hull top above the object's top) and ``hull_ms``;
        otherwise ``reason``. Always ``views_used`` and ``dropped`` (light -> flags).
    """
    from pwb.reconstruction.hull import visual_hull

    rig = rig_from_flat(task["rig"])
    p = task["pose"]
    pose = PoseSpec(p["x"], p["y"], float(np.radians(p["yaw_deg"])), p["index"])
    name = task["object"]
    samples = int(task.get("samples", DEFAULT_SAMPLES))
    seed = int(task["seed"])
    truth = placed_mesh(name, pose, OBJECT_LIFT_M)
    lights = rig.ceiling.positions
    views = exact_views(truth, lights, view_region(rig), rig.desk.z)
    out = {"object": name, "pose": p, "seed": seed, "lights": int(len(lights))}
    t0 = time.perf_counter()
    hull = visual_hull(views, lights, desk_z=rig.desk.z)
    hull_ms = (time.perf_counter() - t0) * 1e3
    out["views_used"] = [int(k) for k in hull.views_used]
    out["dropped"] = {str(k): list(v) for k, v in hull.dropped.items()}
    if not hull.ok:
        out.update(ok=False, reason=hull.reason)
        return out
    diam, diag = diameter_m(name), bbox_diagonal_m(truth)
    top = float(truth.bounds[1, 2])
    key = (name, pose.x, pose.y, pose.yaw, OBJECT_LIFT_M)
    out.update(ok=True, hull_ms=hull_ms, diameter_m=diam, bbox_diagonal_m=diag,
               flat_top_m2=flat_top_m2(truth),
               cap_mm=(float(hull.mesh.bounds[1, 2]) - top) * 1e3,
               **_scores(hull.mesh, truth, diam, diag, samples, seed, key))
    if task.get("side"):
        cone = side_cone(truth, rig.side_camera.model())
        if cone is None:
            out["side"] = {"ok": False, "reason": "the object is not wholly in front of the "
                                                  "side camera"}
        else:
            hs = visual_hull(views, lights, desk_z=rig.desk.z, extra_cones=[cone])
            if hs.ok:
                out["side"] = {"ok": True,
                               "cap_mm": (float(hs.mesh.bounds[1, 2]) - top) * 1e3,
                               **_scores(hs.mesh, truth, diam, diag, samples, seed, key)}
            else:
                out["side"] = {"ok": False, "reason": hs.reason}
    return out
