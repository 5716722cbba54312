"""View cones: the solid a light (or a camera) sees through a shadow (or silhouette) polygon.

Stage: reconstruction, before the hull. The cone of light ``L`` through a desk polygon
``P`` (on ``z = z0``) is every point between the light and the polygon,
``{L + s (p - L) : p in P, s in [0, 1]}``, cut to the slab ``z0 <= z <= z0 + h``. Its
horizontal section at height ``z`` is ``P`` scaled about the light's foot ``(L_x, L_y)`` by
``(L_z - z) / (L_z - z0)``: exactly manifold3d's linear extrusion with a scaled top, so a
cone is built exactly (no sampling) by extruding ``P - L_xy`` with
``scale_top = 1 - h / (L_z - z0)`` and moving it back. A polygon with holes gives the outer
cone minus the hole cones in the same extrusion (the section's holes scale alike).

A shadow that is one polygon (the common case) is built instead as the whole pyramid from
the light down to its outer border (apex at the light, :func:`light_pyramid`), and its holes
as pyramids subtracted after the intersection (``cap(O_i - H_i) = cap(O_i) - cup(H_i)``): the
same solid below the slab's top in about half the triangles (no top cap, one triangle a
side), which is what the booleans' cost follows. :func:`pwb.reconstruction.hull.intersect_cones`
cuts the result at the slab's top.

A camera's silhouette cone (the side camera, the paper's future work) is built the same way
in the camera frame: the silhouette in normalised image coordinates ``(x/z, y/z)`` is the
section at unit depth; extruding from depth ``near`` to ``far`` and mapping by
``T_world_cam`` gives the solid of every point whose image lies in the silhouette.
"""

from __future__ import annotations

import numpy as np

from pwb.errors import PwbError
from pwb.reconstruction.polygons import region_rings


def _m3():
    try:
        import manifold3d
    except ImportError as e:  # pragma: no cover - pinned dependency
        raise PwbError("reconstruction needs manifold3d: pip install manifold3d") from e
    return manifold3d


def cross_section(region_desk, offset_xy=(0.0, 0.0)):
    """shapely (Multi)Polygon -> manifold3d CrossSection (outer CCW, holes CW), shifted."""
    m3 = _m3()
    off = np.asarray(offset_xy, float)
    contours = []
    for ext, holes in region_rings(region_desk):
        contours.append(ext - off)
        contours.extend(h - off for h in holes)
    return m3.CrossSection(contours, m3.FillRule.Positive)


def check_light_above(light_world: np.ndarray, *, desk_z: float, height_m: float) -> None:
    """Raise :class:`PwbError` unless the light is higher than the hull's top."""
    z = float(light_world[2])
    if z - desk_z <= height_m:
        raise PwbError(f"light at z={z:.3f} m is not above the hull's top "
                       f"({desk_z + height_m:.3f} m); lower Reconstruction.max_height_m")


def light_cone(region_desk, light_world: np.ndarray, *, desk_z: float = 0.0,
               height_m: float = 1.0):
    """The view cone of a point light through its shadow polygon.

    Parameters
    ----------
    region_desk : shapely (Multi)Polygon
        Shadow on the desk, world metres.
    light_world : (3,) float
        Light position; it must lie higher than ``desk_z + height_m``.
    height_m : float
        The cone is cut at this height above the desk.

    Returns
    -------
    cone : manifold3d.Manifold
        Between ``z = desk_z`` and ``z = desk_z + height_m``, world metres.
    """
    m3 = _m3()
    L = np.asarray(light_world, float)
    check_light_above(L, desk_z=desk_z, height_m=height_m)
    depth = L[2] - desk_z
    cs = cross_section(region_desk, L[:2])
    scale = 1.0 - height_m / depth
    cone = m3.Manifold.extrude(cs, height_m, 0, 0.0, (scale, scale))
    return cone.translate((float(L[0]), float(L[1]), float(desk_z)))


def light_pyramid(ring_desk: np.ndarray, light_world: np.ndarray, *, desk_z: float = 0.0,
                  below_m: float = 0.0):
    """The whole cone of a point light through a simple polygon: a pyramid, apex at the light.

    Parameters
    ----------
    ring_desk : (N >= 3, 2) float
        The polygon's border on the desk ``z = desk_z``, counter-clockwise, unclosed,
        world metres.
    light_world : (3,) float
        Light position, above ``desk_z``.
    below_m : float
        Extend the pyramid this far below the desk (its base scaled on the same rays): a
        hole's pyramid, subtracted, then has no face in the desk plane to coincide with.

    Returns
    -------
    pyramid : manifold3d.Manifold
        Base on ``z = desk_z - below_m``, apex at the light; ``2N - 2`` triangles.
    """
    m3 = _m3()
    L = np.asarray(light_world, float)
    ring = np.asarray(ring_desk, float)
    n = len(ring)
    if n < 3:
        raise ValueError(f"a pyramid needs a polygon of 3 or more points, got {n}")
    k = (L[2] - desk_z + below_m) / (L[2] - desk_z)
    verts = np.empty((n + 1, 3))
    verts[:n, :2] = L[:2] + (ring - L[:2]) * k
    verts[:n, 2] = desk_z - below_m
    verts[n] = L
    base = np.asarray(m3.triangulate([ring]), np.uint64)[:, ::-1]  # faces down
    i = np.arange(n, dtype=np.uint64)
    sides = np.stack([i, (i + 1) % n, np.full(n, n, np.uint64)], axis=1)
    return m3.Manifold(m3.Mesh64(verts, np.ascontiguousarray(np.concatenate([base, sides]))))


def camera_cone(contours_norm: list[np.ndarray], T_world_cam: np.ndarray, *,
                near_m: float = 0.3, far_m: float = 4.0):
    """The silhouette cone of a calibrated camera.

    Parameters
    ----------
    contours_norm : list of (N, 2) float
        Silhouette borders in normalised (undistorted) image coordinates ``(X/Z, Y/Z)``;
        outer rings and holes, any orientation (even-odd fill).
    T_world_cam : (4, 4) float
        Camera pose (OpenCV axes, a proper rotation).
    near_m, far_m : float
        Depth range of the cone along the optical axis.

    Returns
    -------
    cone : manifold3d.Manifold
        World metres.
    """
    m3 = _m3()
    cs = m3.CrossSection([np.asarray(c, float) * near_m for c in contours_norm],
                         m3.FillRule.EvenOdd)
    k = far_m / near_m
    cone = m3.Manifold.extrude(cs, far_m - near_m, 0, 0.0, (k, k)).translate((0, 0, near_m))
    T = np.asarray(T_world_cam, float)
    return cone.transform(T[:3, :4])
