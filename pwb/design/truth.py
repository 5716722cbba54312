"""Exact shadows and silhouettes of known meshes: the floor's views (design tools only).

Stage: design, geometry from the true mesh (no rendering). The live pipeline never uses
this module: it sees only camera frames. Here the designer's own meshes are projected:

- :func:`exact_shadow`: the shadow a point light casts on the glass (the union of the
  projections of the triangles that face the light: for a closed mesh every ray into it
  enters through one, so this is the whole shadow at half the work of
  :func:`pwb.reconstruction.projection.mesh_shadow`; the union by Clipper2, a few times
  faster than GEOS's, the same region);
- :func:`view_region`: the part of the desk the under-desk camera sees, less the pipeline's
  border margin; a shadow that leaves it is cut by the edge (the pipeline drops that view);
- :func:`exact_views`: one :class:`~pwb.reconstruction.polygons.ShadowPolygon` per light,
  flagged as the pipeline would flag it (``cut_by_desk_edge``, ``empty``);
- :func:`side_cone`: the side camera's exact silhouette cone of the mesh.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import Polygon, box
from shapely.prepared import prep

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.polygons import ShadowPolygon


def exact_shadow(vertices_world: np.ndarray, faces: np.ndarray, light_world: np.ndarray,
                 desk_z: float = 0.0):
    """Exact shadow (shapely MultiPolygon, desk metres) of a closed mesh from a point light.

    The union of the projected light-facing triangles, as
    :func:`pwb.reconstruction.projection.mesh_shadow` makes it (the same closing of
    round-off cracks by ``CLOSE_M``, holes under ``MIN_HOLE_M2`` dropped), but computed
    by Clipper2 (manifold3d's ``CrossSection``, one sweep over every triangle with the
    positive fill rule) instead of GEOS's cascaded union: 4 to 7 times faster on the
    library's 3,000-triangle meshes, the same region to 1e-8 m.

    Parameters
    ----------
    vertices_world : (V, 3) float
    faces : (F, 3) int
        Outward-wound triangles of a closed mesh.
    light_world : (3,) float
    """
    from pwb.reconstruction.cones import _m3
    from pwb.reconstruction.projection import close_shadow, project_to_desk

    v = np.asarray(vertices_world, float)
    f = np.asarray(faces)
    L = np.asarray(light_world, float)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    front = np.einsum("ij,ij->i", n, L - tri.mean(axis=1)) > 0
    if not front.any():  # not a closed outward mesh: project everything
        front[:] = True
    t = project_to_desk(v, L, desk_z)[f[front]]
    a2 = ((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
          - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1]))
    keep = np.abs(a2) > 2 * MIN_TRIANGLE_M2
    t, neg = t[keep], a2[keep] < 0
    t[neg] = t[neg][:, ::-1]  # every triangle counter-clockwise: positive fill = union
    if not len(t):
        return shapely.MultiPolygon()
    m3 = _m3()
    # Clipper2 rounds to a fixed grid (1e-8 of a unit): in units of CLIPPER_UNIT_M the
    # rounding stays far below MIN_POCKET_M2's scale, so a convex shadow stays convex
    cs = m3.CrossSection([np.ascontiguousarray(x / CLIPPER_UNIT_M) for x in t],
                         m3.FillRule.Positive).simplify(SIMPLIFY_M / CLIPPER_UNIT_M)
    outers, holes = [], []
    for ring in cs.to_polygons():
        ring = np.asarray(ring, float) * CLIPPER_UNIT_M
        if len(ring) < 3:
            continue
        x, y = ring[:, 0], ring[:, 1]
        area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        (outers if area > 0 else holes).append((ring, abs(area)))
    # Clipper's outer rings are disjoint: each hole lies in the smallest outer holding it
    outers.sort(key=lambda o: o[1])
    shells = [Polygon(r) for r, _ in outers]
    inner: list[list] = [[] for _ in shells]
    for h, _ in holes:
        pt = shapely.Point(h[0])
        for i, sh in enumerate(shells):
            if sh.covers(pt):
                inner[i].append(h)
                break
    region = shapely.MultiPolygon([Polygon(r, hs) for (r, _), hs in
                                   zip(outers, inner, strict=True)])
    return close_shadow(region)  # as mesh_shadow: cracks sealed, round-off holes dropped


#: Clipper2's working unit (m): its fixed grid is 1e-8 of it, 1e-12 m.
CLIPPER_UNIT_M = 1e-4
#: Vertices this close (m) to the line through their neighbours are dropped from the
#: union (the collinear joints of neighbouring triangles, which GEOS's union drops too).
SIMPLIFY_M = 1e-10
#: Projected triangles with less area (m^2) are dropped (as ``mesh_shadow``'s default).
MIN_TRIANGLE_M2 = 1e-14


@lru_cache(maxsize=16)
def _view_region_cached(key: tuple, margin_px: float, desk_z: float) -> Polygon:
    from pwb.reconstruction.polygons import pixels_to_desk
    from pwb.types import CameraModel

    K, dist, T, w, h, hx, hy = key
    model = CameraModel(np.asarray(K).reshape(3, 3), np.asarray(dist, float),
                        np.asarray(T).reshape(4, 4), w, h, "under")
    n = 64  # pixel centres run from 0 to w - 1: the film's edge lies half a pixel out
    u = np.linspace(-0.5 + margin_px, w - 0.5 - margin_px, n)
    v = np.linspace(-0.5 + margin_px, h - 0.5 - margin_px, n)
    ring = np.concatenate([np.stack([u, np.full(n, v[0])], 1),
                           np.stack([np.full(n, u[-1]), v], 1),
                           np.stack([u[::-1], np.full(n, v[-1])], 1),
                           np.stack([np.full(n, u[0]), v[::-1]], 1)])
    seen = Polygon(pixels_to_desk(ring, model, desk_z)).buffer(0)
    return seen.intersection(box(-hx, -hy, hx, hy))


def view_region(rig, cfg: Reconstruction = RECONSTRUCTION) -> Polygon:
    """The desk the under-desk camera sees (shapely Polygon, desk metres), inside the
    pipeline's border margin (``cfg.border_margin_px``) and the glass."""
    model = rig.under_camera.model()
    hx, hy = rig.desk.half_extent
    key = (tuple(model.K.ravel()), tuple(model.dist), tuple(model.T_world_cam.ravel()),
           model.width, model.height, hx, hy)
    return _view_region_cached(key, float(cfg.border_margin_px), float(rig.desk.z))


def exact_views(mesh_world, lights_world: np.ndarray, view, desk_z: float = 0.0,
                cfg: Reconstruction = RECONSTRUCTION) -> list[ShadowPolygon]:
    """One flagged exact shadow per light.

    A shadow that is empty (below ``cfg.min_region_area_m2``) is flagged ``empty``; one not
    inside ``view`` (:func:`view_region`) ``cut_by_desk_edge``, as the pipeline flags a
    shadow touching the image border. Flagged views are not used for the hull.
    """
    v = np.asarray(mesh_world.vertices, float)
    f = np.asarray(mesh_world.faces)
    inside = prep(view)
    out = []
    for k, L in enumerate(np.asarray(lights_world, float)):
        if L[2] <= desk_z + v[:, 2].max():
            out.append(ShadowPolygon(shapely.MultiPolygon(), k, ("light_below_object",)))
            continue
        region = exact_shadow(v, f, L, desk_z)
        flags: tuple[str, ...] = ()
        if region.is_empty or region.area < cfg.min_region_area_m2:
            flags = ("empty",)
        elif not inside.contains(region):
            flags = ("cut_by_desk_edge",)
        out.append(ShadowPolygon(region, k, flags))
    return out


def side_cone(mesh_world, side_model, cfg: Reconstruction = RECONSTRUCTION):
    """The side camera's exact silhouette cone of a mesh (manifold3d solid), or None where
    the mesh is not wholly in front of the camera.

    Central projection of the true mesh into the side camera (no lens distortion), the
    union of its triangles, swept from the camera centre between ``cfg.side_near_m`` and
    ``cfg.side_far_m``.
    """
    from pwb.reconstruction.cones import camera_cone

    v = np.asarray(mesh_world.vertices, float)
    T = side_model.T_cam_world
    pc = v @ T[:3, :3].T + T[:3, 3]
    if np.any(pc[:, 2] <= 1e-6):
        return None
    xy = pc[:, :2] / pc[:, 2:3]
    tris = shapely.polygons(xy[np.asarray(mesh_world.faces)])
    sil = shapely.union_all(tris[shapely.area(tris) > 0])
    rings = []
    for g in getattr(sil, "geoms", [sil]):
        if isinstance(g, Polygon) and not g.is_empty:
            rings.append(np.asarray(g.exterior.coords)[:-1])
            rings.extend(np.asarray(h.coords)[:-1] for h in g.interiors)
    if not rings:
        return None
    return camera_cone(rings, side_model.T_world_cam, near_m=cfg.side_near_m,
                       far_m=cfg.side_far_m)
