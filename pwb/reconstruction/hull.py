"""The visual hull: view cones from the lights through their shadow polygons, intersected.

Stage: reconstruction, after the shadow polygons. Each usable view gives an exact polyhedral
cone (:mod:`pwb.reconstruction.cones`); their intersection (manifold3d's exact, robust
booleans), clipped to the slab above the desk, is a watertight manifold polyhedron that
contains the object. Optional extra cones (the side camera's silhouette) cut it further.

Views that cannot be trusted (cut by the desk's edge, empty, degenerate, dark) are dropped
and named in the result; fewer than ``Reconstruction.min_views`` usable views refuse the
reconstruction with the reason (a result, not an exception: a fit that can fail).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.cones import _m3, light_cone
from pwb.reconstruction.polygons import ShadowPolygon

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class HullResult:
    """Outcome of a reconstruction.

    Attributes
    ----------
    mesh : trimesh.Trimesh or None
        World metres, watertight; None when refused.
    ok : bool
    reason : str
        Why it was refused (empty when ok).
    views_used : tuple of int
        Light indices whose cones were intersected.
    dropped : dict of int to tuple of str
        Views left out and why.
    extra_cones : int
        Cones added besides the lights' (the side silhouette).
    timings_ms : dict of str to float
    """

    mesh: object
    ok: bool
    reason: str = ""
    views_used: tuple[int, ...] = ()
    dropped: dict = field(default_factory=dict)
    extra_cones: int = 0
    timings_ms: dict = field(default_factory=dict)


def manifold_to_trimesh(m):
    """manifold3d.Manifold -> trimesh.Trimesh (float64 vertices, shared, watertight)."""
    import trimesh

    mesh = m.to_mesh()
    v = np.asarray(mesh.vert_properties, np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, np.int64)
    return trimesh.Trimesh(v, f, process=False)


def intersect_cones(cones: list, *, desk_z: float = 0.0, height_m: float = 1.0):
    """Exact intersection of manifold cones, clipped to ``desk_z <= z <= desk_z + height_m``."""
    m3 = _m3()
    slab = m3.Manifold.cube((8.0, 8.0, height_m)).translate((-4.0, -4.0, desk_z))
    return m3.Manifold.batch_boolean([slab, *cones], m3.OpType.Intersect)


def visual_hull(views: list[ShadowPolygon], lights_world: np.ndarray, *, desk_z: float = 0.0,
                extra_cones: list | None = None, cfg: Reconstruction = RECONSTRUCTION
                ) -> HullResult:
    """Intersect the view cones of every usable shadow.

    Parameters
    ----------
    views : list of ShadowPolygon
        One per captured light; those with flags are dropped.
    lights_world : (L, 3) float
        Light positions (calibrated), indexed by ``ShadowPolygon.light``.
    extra_cones : list of manifold3d.Manifold, optional
        Further solids to intersect (the side camera's silhouette cone).

    Returns
    -------
    HullResult
    """
    t0 = time.perf_counter()
    lights_world = np.asarray(lights_world, float)
    usable = [v for v in views if v.usable]
    dropped = {v.light: v.flags for v in views if not v.usable}
    if len(usable) < cfg.min_views:
        why = "; ".join(f"light {k}: {', '.join(f)}" for k, f in sorted(dropped.items()))
        return HullResult(None, False,
                          f"only {len(usable)} usable views, need {cfg.min_views}"
                          + (f" ({why})" if why else "")
                          + ". Move the object towards the desk centre or check the lights.",
                          tuple(v.light for v in usable), dropped)
    cones = [light_cone(v.region_desk, lights_world[v.light], desk_z=desk_z,
                        height_m=cfg.max_height_m) for v in usable]
    t1 = time.perf_counter()
    solid = intersect_cones(cones + list(extra_cones or []), desk_z=desk_z,
                            height_m=cfg.max_height_m)
    t2 = time.perf_counter()
    if solid.is_empty() or solid.volume() <= 0:
        return HullResult(None, False, "the view cones do not intersect: the shadows are "
                          "inconsistent (wrong light positions or a moving object)",
                          tuple(v.light for v in usable), dropped)
    mesh = manifold_to_trimesh(solid)
    t3 = time.perf_counter()
    return HullResult(mesh, True, "", tuple(v.light for v in usable), dropped,
                      len(extra_cones or []),
                      {"cones": (t1 - t0) * 1e3, "intersect": (t2 - t1) * 1e3,
                       "mesh": (t3 - t2) * 1e3})
