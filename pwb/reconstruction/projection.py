"""Central projection of meshes onto the desk: the exact shadow a point light casts.

Stage: reconstruction, geometry only (no images). A point light at ``L`` sends a point
``p`` (below it) to the desk plane ``z = z0`` at

    ``s = L + (p - L) * (L_z - z0) / (L_z - p_z)``.

The shadow of a closed mesh is the union of its projected triangles. This gives the
reconstruction's **floor** (the hull of exact shadows: what a perfect imaging pipeline
would give from the same lights) and the round-trip test (a hull re-projected from each
light gives back the shadow it was cut from).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from pwb.reconstruction.polygons import as_multipolygon


def project_to_desk(pts_world: np.ndarray, light_world: np.ndarray, desk_z: float = 0.0
                    ) -> np.ndarray:
    """Project points from a point light onto the desk plane.

    Parameters
    ----------
    pts_world : (N, 3) float
        Points below the light (``p_z < L_z``), metres.
    light_world : (3,) float

    Returns
    -------
    pts_desk : (N, 2) float64
        ``(x, y)`` on the plane ``z = desk_z``.
    """
    p = np.asarray(pts_world, float).reshape(-1, 3)
    L = np.asarray(light_world, float)
    s = (L[2] - desk_z) / np.maximum(L[2] - p[:, 2], 1e-9)
    return (L[:2] + (p[:, :2] - L[:2]) * s[:, None])


#: Closing radius (m) of the union of projected triangles: seals round-off cracks between
#: neighbouring triangles (a micrometre, far below a pixel) so real holes alone remain.
CLOSE_M = 1e-6
#: Holes smaller than this (m^2) after closing are round-off slivers, not holes.
MIN_HOLE_M2 = 1e-8


def mesh_shadow(vertices_world: np.ndarray, faces: np.ndarray, light_world: np.ndarray,
                desk_z: float = 0.0, *, min_area_m2: float = 1e-14):
    """Exact shadow of a triangle mesh from a point light on the desk.

    Parameters
    ----------
    vertices_world : (V, 3) float
    faces : (F, 3) int
    light_world : (3,) float

    Returns
    -------
    region_desk : shapely MultiPolygon
        Union of the projected triangles (holes where light passes through the mesh).
    """
    q = project_to_desk(vertices_world, light_world, desk_z)
    tri = q[np.asarray(faces)]
    a = 0.5 * np.abs((tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1])
                     - (tri[:, 2, 0] - tri[:, 0, 0]) * (tri[:, 1, 1] - tri[:, 0, 1]))
    tri = tri[a > min_area_m2]
    polys = shapely.polygons(np.concatenate([tri, tri[:, :1]], axis=1))
    return close_shadow(shapely.union_all(polys, grid_size=None))


def close_shadow(region) -> MultiPolygon:
    """A union of projected triangles with round-off cracks sealed and slivers dropped.

    Closes by ``CLOSE_M`` (mitre joins keep corners sharp) and drops holes under
    ``MIN_HOLE_M2``: what remains are the shadow's real borders and holes.

    Parameters
    ----------
    region : shapely Polygon or MultiPolygon
        Desk metres.
    """
    region = region.buffer(CLOSE_M, join_style="mitre").buffer(-CLOSE_M, join_style="mitre")
    out = []
    for p in as_multipolygon(region).geoms:
        holes = [h for h in p.interiors if Polygon(h).area >= MIN_HOLE_M2]
        out.append(Polygon(p.exterior, holes))
    return MultiPolygon(out)
