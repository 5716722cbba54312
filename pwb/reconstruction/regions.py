"""Shadow regions on the desk: rings -> polygons with holes, and back to rings.

Stage: reconstruction. Outer and hole rings (desk metres) are assembled into a shapely
``MultiPolygon`` (:func:`rings_to_region`); :func:`region_rings` gives the oriented rings
that the cones, the hull and the light calibration read; :func:`as_multipolygon` brings any
areal geometry to that one type.

Conventions: desk points ``(x, y)`` in world metres; exteriors counter-clockwise, holes
clockwise (as :func:`region_rings` returns them).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon


def rings_to_region(outer: list[np.ndarray], holes: list[np.ndarray]) -> MultiPolygon:
    """Assemble outer and hole rings (desk metres) into polygons with holes.

    Each hole goes to the smallest outer ring containing it; an outer ring inside a hole
    (an island of shadow in a lit hole) becomes its own polygon.
    """
    if len(outer) == 1 and holes:
        # one shadow with holes: where its rings make a valid polygon as they are, every
        # ring is valid and every hole lies inside the border, so the assembly below would
        # keep them all, in this order (one validity check instead of one a ring)
        whole = Polygon(outer[0], holes)
        if whole.is_valid:
            return as_multipolygon(shapely.union_all([whole]))
    outers = [Polygon(r) for r in outer]
    outers = [p if p.is_valid else p.buffer(0) for p in outers]
    if len(outers) == 1 and not holes:  # the common case: one shadow, no hole
        return as_multipolygon(outers[0])
    hole_polys = [Polygon(h) for h in holes]
    hole_polys = [h if h.is_valid else h.buffer(0) for h in hole_polys]
    parts = []
    order = sorted(range(len(outers)), key=lambda i: outers[i].area)
    assigned = [False] * len(hole_polys)
    for i in order:
        p = outers[i]
        mine = []
        for j, h in enumerate(hole_polys):
            if not assigned[j] and h.area < p.area and p.contains(h.representative_point()):
                mine.append(h)
                assigned[j] = True
        if mine:
            # holes that are disjoint and inside their border (the usual case) make a valid
            # polygon as they are: no overlay (GEOS's difference: ~0.2 ms a hole)
            q = (Polygon(p.exterior, [h.exterior for h in mine])
                 if isinstance(p, Polygon) and not p.interiors
                 and all(isinstance(h, Polygon) and not h.interiors for h in mine) else None)
            parts.append(q if q is not None and q.is_valid
                         else p.difference(shapely.union_all(mine)))
        else:
            parts.append(p)
    region = shapely.union_all(parts) if parts else Polygon()
    return as_multipolygon(region)


def as_multipolygon(geom) -> MultiPolygon:
    """Any shapely areal geometry -> MultiPolygon (empty parts and lines dropped)."""
    if geom.is_empty:
        return MultiPolygon()
    if isinstance(geom, Polygon):
        return MultiPolygon([geom])
    if isinstance(geom, MultiPolygon):
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]
    return MultiPolygon(polys)


def region_rings(region: MultiPolygon) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """MultiPolygon -> [(exterior (N, 2) CCW, [hole (M, 2) CW, ...]), ...], unclosed rings."""
    out = []
    for p in shapely.orient_polygons(as_multipolygon(region), exterior_cw=False).geoms:
        ext = np.asarray(p.exterior.coords)[:-1]
        out.append((ext, [np.asarray(h.coords)[:-1] for h in p.interiors]))
    return out
