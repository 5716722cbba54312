"""The visual hull as a convex polytope minus the shadows' pockets (the fast exact path).

Stage: reconstruction, the hull's intersection (called by :mod:`pwb.reconstruction.hull`).
A light's cone through its shadow ``P`` is every point whose central projection from the
light lands in ``P``. Write ``P = conv(P) - D`` with ``D`` the convex deficiency (the
pockets between the shadow's concave stretches and its convex hull, and its holes). The
projection is a function, so ``cone(P) = cone(conv P) - cone(D)`` exactly, and

    ``hull = (cap_i cone(conv P_i)) - cup_i cone(D_i)``.

The first term is one convex polytope: the desk and slab-top half-spaces and one half-space
per convex-hull edge per light, intersected by Qhull (``scipy.spatial.HalfspaceIntersection``)
in well under a millisecond. What remains for manifold3d's exact booleans is only the
pockets' pyramids (apex at their light, reaching 1 cm below the desk so that no face lies in
the desk plane), one batch subtraction. Convex shadows (the cone, the cylinder, the
pyramid) need no boolean at all. Each pocket is grown outward across its lid (the convex
hull's edge that closes it) by :data:`LID_GROW_M`: outside ``conv P`` the polytope is empty
already, so the grown pocket removes the same and no pocket face lies in a polytope face.

This replaces intersecting every light's whole (non-convex) cone: there the cones' faces
all meet at grazing angles along the object's outline and manifold3d's cost grew to
10-25 ms a boolean for a few hundred triangles.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from pwb.errors import PwbError
from pwb.reconstruction.cones import _m3, check_light_above

#: How far (m) each pocket is grown outward across its lid (outside every cone's hull).
LID_GROW_M = 0.01
#: A pocket vertex this close (m) to the convex hull's border lies on it (a lid's end).
ON_HULL_M = 1e-9
#: Pockets thinner than this area (m^2) are round-off between a ring and its hull.
MIN_POCKET_M2 = 1e-12
#: Pocket frusta end this far (m) above the polytope's top (they need not reach the light).
POCKET_TOP_M = 0.01


def _hull_ring(region: MultiPolygon) -> np.ndarray:
    """Counter-clockwise, unclosed ring of the region's convex hull, (N, 2)."""
    h = shapely.convex_hull(region)
    if not isinstance(h, Polygon) or h.is_empty or h.area <= 0:
        raise PwbError("a shadow's convex hull is degenerate (a line or a point): drop that "
                       "view (its flags) or capture again with the object on the desk")
    h = shapely.orient_polygons(h, exterior_cw=False)
    return np.asarray(h.exterior.coords)[:-1]


def _halfspaces(ring: np.ndarray, L: np.ndarray, desk_z: float) -> np.ndarray:
    """Outward half-spaces ``n . p + c <= 0`` of the cone of light ``L`` through a convex
    counter-clockwise desk ring: one per edge, (N, 4)."""
    a = np.column_stack([ring, np.full(len(ring), desk_z)])
    b = np.roll(a, -1, axis=0)
    n = np.cross(a - L, b - L)  # CCW ring seen from above, light above: points outward
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.column_stack([n, -(n @ L)])


def _interior_point(hs: np.ndarray, guess: np.ndarray) -> np.ndarray:
    """A point strictly inside every half-space: ``guess`` if it is, else the Chebyshev
    centre (a linear programme)."""
    if np.max(hs[:, :3] @ guess + hs[:, 3]) < -1e-7:
        return guess
    from scipy.optimize import linprog

    norm = np.linalg.norm(hs[:, :3], axis=1)
    c = np.zeros(4)
    c[3] = -1.0
    res = linprog(c, A_ub=np.column_stack([hs[:, :3], norm]), b_ub=-hs[:, 3],
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if not res.success or res.x[3] <= 1e-9:
        raise PwbError("the lights' convex cones do not intersect: the shadows are "
                       "inconsistent (wrong light positions or a moving object); recalibrate "
                       "the lights (pwb calibrate-lights) and keep the object still")
    return res.x[:3]


def _inside_guess(rings: list[np.ndarray], hs: np.ndarray, desk_z: float) -> np.ndarray:
    """A point strictly inside every half-space: the mean of the convex rings' vertex
    centroids just above the desk (nearly always inside for one object's shadows), else a
    point of the rings' common part, else the Chebyshev centre (:func:`_interior_point`)."""
    c = np.mean([r.mean(axis=0) for r in rings], axis=0)
    guess = np.array([c[0], c[1], desk_z + 1e-4])
    if np.max(hs[:, :3] @ guess + hs[:, 3]) < -1e-7:
        return guess
    base = shapely.intersection_all([Polygon(r) for r in rings])
    if base.is_empty or base.area <= 0:
        raise PwbError("the shadows' convex hulls do not overlap on the desk: the shadows "
                       "are inconsistent (wrong light positions or a moving object); "
                       "recalibrate the lights (pwb calibrate-lights)")
    c = np.asarray(base.representative_point().coords[0])
    return _interior_point(hs, np.array([c[0], c[1], desk_z + 1e-4]))


def convex_part(rings: list[np.ndarray], lights: list[np.ndarray], desk_z: float,
                height_m: float):
    """``cap_i cone(conv P_i)`` cut to the slab, as a manifold3d Manifold.

    Qhull's half-space intersection gives the polytope's vertices; manifold3d's own convex
    hull of them gives the watertight mesh (a third of the time of Qhull's hull, its
    facets' orientation and the vertex renumbering).

    Parameters
    ----------
    rings : list of (N_i, 2) float
        Each view's convex hull on the desk, counter-clockwise (world metres).
    lights : list of (3,) float
        The matching light positions.

    Returns
    -------
    manifold3d.Manifold
        A convex polytope (empty when the cones do not meet).
    """
    from scipy.spatial import HalfspaceIntersection

    m3 = _m3()
    hs = [np.array([[0.0, 0.0, -1.0, desk_z], [0.0, 0.0, 1.0, -(desk_z + height_m)]])]
    hs += [_halfspaces(r, L, desk_z) for r, L in zip(rings, lights, strict=True)]
    hs = np.concatenate(hs)
    inside = _inside_guess(rings, hs, desk_z)
    pts = HalfspaceIntersection(hs, inside).intersections
    return m3.Manifold.hull_points(np.ascontiguousarray(pts))


def _grown_pocket(pocket: Polygon, hull_poly: Polygon) -> Polygon:
    """The pocket with a strip of ``LID_GROW_M`` added outside each lid edge (an edge of
    the pocket lying on the convex hull's border)."""
    hull_border = hull_poly.exterior
    ring = np.asarray(pocket.exterior.coords)[:-1]
    on = shapely.distance(shapely.points(ring), hull_border) < ON_HULL_M
    strips = []
    nxt = np.roll(np.arange(len(ring)), -1)
    for i in np.flatnonzero(on & on[nxt]):
        a, b = ring[i], ring[nxt[i]]
        mid = shapely.Point((a + b) / 2)
        if shapely.distance(mid, hull_border) >= ON_HULL_M:
            continue
        t = b - a
        n = np.array([t[1], -t[0]]) / max(np.hypot(*t), 1e-15)
        if hull_poly.contains(shapely.Point((a + b) / 2 + n * 1e-6)):
            n = -n  # outward of the hull
        strips.append(Polygon([a, b, b + n * LID_GROW_M, a + n * LID_GROW_M]))
    if not strips:
        return pocket
    grown = shapely.union_all([pocket, *strips])
    return grown if isinstance(grown, Polygon) else pocket


def pockets(region: MultiPolygon, min_depth_m: float = 0.0
            ) -> tuple[np.ndarray, list[np.ndarray]]:
    """A shadow's convex hull ring and its pockets (grown across their lids).

    Pockets no deeper than ``min_depth_m`` from the hull's border (the polygon's own
    tolerance: a straight edge's pixel noise) are left in the hull: the hull then grows by
    at most that depth there and still contains the object. Holes are always kept.

    Returns
    -------
    hull_ring : (N, 2) float
        Counter-clockwise, unclosed.
    pocket_rings : list of (M, 2) float
        Counter-clockwise, unclosed; holes of the shadow included (not grown).
    """
    hull_ring, hull_poly, kept = _pocket_pieces(region, min_depth_m)
    return hull_ring, _grown_pockets(kept, hull_poly)


def _pocket_pieces(region: MultiPolygon, min_depth_m: float):
    """:func:`pockets` before growing them: the hull ring, the hull polygon and the
    pockets (shapely Polygons, as cut from the hull)."""
    hull_ring = _hull_ring(region)
    hull_poly = Polygon(hull_ring)
    if hull_poly.area - region.area < MIN_POCKET_M2:
        return hull_ring, hull_poly, []  # convex: every pocket would be round-off
    rest = hull_poly.difference(region)
    kept = []
    for p in getattr(rest, "geoms", [rest]):
        if not isinstance(p, Polygon) or p.is_empty or p.area < MIN_POCKET_M2:
            continue
        if min_depth_m > 0 and p.exterior.intersects(hull_poly.exterior) and (
                shapely.hausdorff_distance(p.exterior, hull_poly.exterior.intersection(
                    p.buffer(ON_HULL_M))) <= min_depth_m):
            continue  # a shallow pocket (its lid within min_depth_m of all of it)
        kept.append(p)
    return hull_ring, hull_poly, kept


def _grown_pockets(kept: list, hull_poly: Polygon) -> list[np.ndarray]:
    """The pockets of :func:`_pocket_pieces` grown across their lids, as rings."""
    out = []
    for p in kept:
        g = _grown_pocket(p, hull_poly)
        g = shapely.orient_polygons(g, exterior_cw=False)
        out.append(np.asarray(g.exterior.coords)[:-1])
        if len(g.interiors):  # a shadow island inside a pocket: rare, the cones' path
            raise _IslandInPocket
    return out


class _IslandInPocket(Exception):
    """A pocket that holds a shadow island (cannot be one pyramid)."""



def hull_by_pockets(regions: list[MultiPolygon], lights: list[np.ndarray], *,
                    desk_z: float = 0.0, height_m: float = 1.0, min_depth_m: float = 0.0,
                    max_pockets: int | None = None):
    """The exact visual hull of desk shadows from point lights, cut to the slab.

    Parameters
    ----------
    regions : list of shapely MultiPolygon
        Shadow regions on the desk (world metres), one per view.
    lights : list of (3,) float
        The light of each region.

    Returns
    -------
    solid : manifold3d.Manifold or None
        None when a pocket holds a shadow island, or when there are more than
        ``max_pockets`` pockets (then the general cone intersection is faster: each
        light's pockets cost one boolean against a polytope whose faces all graze theirs).
    n_pockets : int
        When None for too many: the pockets counted before it stopped (at least
        ``max_pockets + 1``).
    """
    m3 = _m3()
    rings, cut = [], []
    if max_pockets is not None:  # every hole is a pocket: too many of them, before any work
        rings_h = [h for r in regions for p in r.geoms for h in p.interiors]
        holes = (int(np.count_nonzero(shapely.area(shapely.polygons(rings_h)) >= MIN_POCKET_M2))
                 if rings_h else 0)  # the holes' areas in one vectorised call
        if holes > max_pockets:
            return None, holes
    polys = []
    for region, L in zip(regions, lights, strict=True):
        check_light_above(L, desk_z=desk_z, height_m=height_m)
        h, hull_poly, kept = _pocket_pieces(region, min_depth_m)
        rings.append(h)
        polys.append(hull_poly)
        cut.append(kept)
        if max_pockets is not None and sum(len(c) for c in cut) > max_pockets:
            return None, sum(len(c) for c in cut)  # counted before growing any of them
    try:
        cut = [_grown_pockets(kept, hp) for kept, hp in zip(cut, polys, strict=True)]
    except _IslandInPocket:
        return None, 0
    lights = [np.asarray(L, float) for L in lights]
    solid = convex_part(rings, lights, desk_z, height_m)
    n = sum(len(ps) for ps in cut)
    if n:
        top = solid.bounding_box()[5] + POCKET_TOP_M
        for ps, L in zip(cut, lights, strict=True):
            if ps:  # one light's pockets are disjoint: one composed solid, no boolean
                solid = solid - m3.Manifold.compose(
                    [pocket_frustum(p, L, desk_z=desk_z, top_z=top) for p in ps])
                solid.num_tri()  # evaluate now: a lazy chain is batched into one slow union
    return solid, n


def pocket_frustum(ring_desk: np.ndarray, light_world: np.ndarray, *, desk_z: float,
                   top_z: float, below_m: float = 0.01):
    """The cone of a light through a simple polygon between ``desk_z - below_m`` and
    ``top_z``: a frustum (no apex, so that one light's pockets never touch).

    Parameters
    ----------
    ring_desk : (N >= 3, 2) float
        Counter-clockwise, unclosed, on the desk (m).
    light_world : (3,) float
        Above ``top_z``.

    Returns
    -------
    manifold3d.Manifold
        ``4N - 4`` triangles.
    """
    m3 = _m3()
    L = np.asarray(light_world, float)
    ring = np.asarray(ring_desk, float)
    n = len(ring)
    depth = L[2] - desk_z
    v = np.empty((2 * n, 3))
    for k, z in ((0, desk_z - below_m), (1, top_z)):
        v[k * n:(k + 1) * n, :2] = L[:2] + (ring - L[:2]) * ((L[2] - z) / depth)
        v[k * n:(k + 1) * n, 2] = z
    tri = np.asarray(m3.triangulate([ring]), np.int64)
    i = np.arange(n)
    j = (i + 1) % n
    f = np.concatenate([tri[:, ::-1], tri + n, np.stack([i, j, j + n], 1),
                        np.stack([i, j + n, i + n], 1)])
    return m3.Manifold(m3.Mesh64(v, np.ascontiguousarray(f.astype(np.uint64))))
