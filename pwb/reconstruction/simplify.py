"""Area-keeping simplification of shadow regions on the desk.

Stage: reconstruction, the last step of a shadow polygon. Each ring is simplified with
Douglas-Peucker at a tolerance in metres on the desk (GEOS's topology-preserving variant
where plain Douglas-Peucker would break the polygon), pieces and holes under ``min_area_m2``
(the tracer's noise rule, in metres) are dropped; with ``refit`` the kept vertices move to
the corners of each span's least-squares line (:func:`_fitted_rings`: the lines average the
border's noise, so a span may be longer for the same fidelity); every ring is then offset by
the uniform distance that gives back its area (:func:`_keep_area`): Douglas-Peucker alone
shrinks convex borders. With ``contain`` the refit and the offset give way to the
containing simplification (:mod:`pwb.reconstruction.contain`: each span's line moved out
until it holds the border). An optional margin moves every border out by a further distance (outer
borders out, holes in): a containment margin for the hull.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from pwb.reconstruction.regions import as_multipolygon


def _kept_indices(orig: np.ndarray, simple: np.ndarray) -> np.ndarray | None:
    """Indices into ``orig`` (N, 2) of the vertices ``simple`` (M, 2) kept from it, in ring
    order; None unless every one is found exactly (they are the ring's own samples)."""
    order = np.argsort(orig[:, 0], kind="stable")
    pos = np.searchsorted(orig[order, 0], simple[:, 0])
    pos = np.minimum(pos, len(orig) - 1)
    idx = order[pos]
    if len(simple) < 3 or not np.array_equal(orig[idx], simple):
        return None
    idx = np.sort(idx)
    return idx if np.all(np.diff(idx) > 0) else None


def _fitted_rings(origs: list, idxs: list, tol_m: float) -> list:
    """Douglas-Peucker's vertices moved to the corners of least-squares lines, every ring
    at once.

    Each span between consecutive kept vertices of a ring (``origs[r][idxs[r]]``) gets the
    total-least-squares line through all its samples (both ends included: a span of two
    samples keeps its chord); each vertex moves to where its two spans' lines meet, unless
    that is farther than ``tol_m`` from it (nearly parallel lines), where it stays. The
    lines run through the border's noise instead of through two noisy samples, so the
    polygon follows the border more closely at the same vertex count.

    Parameters
    ----------
    origs : list of (N_r, 2) float
        Unclosed rings (m).
    idxs : list of (M_r >= 3,) int
        Sorted indices of each ring's kept vertices.

    Returns
    -------
    list of (M_r, 2) float
    """
    pts, lo, hi, cen, first = [], [], [], [], [0]
    off = 0
    for o, idx in zip(origs, idxs, strict=True):
        n = len(o)
        pts.append(o - o[0])  # each ring about its first sample (sums of small numbers)
        pts.append(pts[-1])  # doubled: spans wrap past the start
        lo.append(off + idx)
        hi.append(off + np.append(idx[1:], idx[0] + n))  # inclusive ends
        cen.append(o[0])
        first.append(first[-1] + len(idx))
        off += 2 * n
    lo, hi = (np.concatenate(lo), np.concatenate(hi)) if len(lo) > 1 else (lo[0], hi[0])
    cs = np.zeros((off + 1, 5))
    p = cs[1:, :2]
    np.concatenate(pts, out=p)
    x, y = p[:, 0], p[:, 1]
    np.multiply(x, x, out=cs[1:, 2])
    np.multiply(x, y, out=cs[1:, 3])
    np.multiply(y, y, out=cs[1:, 4])
    old = p[lo]  # before the sums overwrite p
    np.cumsum(cs[1:], axis=0, out=cs[1:])
    s = (cs[hi + 1] - cs[lo]) / (hi - lo + 1)[:, None]
    mx, my = s[:, 0], s[:, 1]
    th = 0.5 * np.arctan2(2 * (s[:, 3] - mx * my), (s[:, 2] - mx * mx) - (s[:, 4] - my * my))
    dx, dy = np.cos(th), np.sin(th)
    # vertex k of a ring: where the lines of spans k-1 and k meet
    first, last = first[:-1], [b - 1 for b in first[1:]]
    prev = np.arange(-1, len(lo) - 1)
    prev[first] = last
    cross = dx[prev] * dy - dy[prev] * dx
    wx, wy = mx - mx[prev], my - my[prev]
    t = np.divide(wx * dy - wy * dx, cross, out=np.full_like(cross, np.inf),
                  where=cross != 0)
    v = np.column_stack([mx[prev] + t * dx[prev], my[prev] + t * dy[prev]])
    bad = ~np.isfinite(v).all(axis=1) | (np.hypot(*(v - old).T) > tol_m)
    v[bad] = old[bad]
    return [v[a:b + 1] + c for a, b, c in zip(first, last, cen, strict=True)]


def _refit_polygon(simple: Polygon, original: Polygon, tol_m: float) -> Polygon:
    """:func:`_fitted_rings` on every ring of a Douglas-Peucker result; the result as it
    was where a ring's kept vertices cannot be found or the refitted polygon is invalid.

    Compiled (:func:`pwb.reconstruction.simplify_kernels.refit_rings`: every ring in one
    call); :func:`_refit_polygon_ref` is the reference."""
    from pwb.reconstruction.simplify_kernels import refit_rings

    if simple.is_empty or len(simple.interiors) != len(original.interiors):
        return simple
    pairs = [(simple.exterior, original.exterior),
             *zip(simple.interiors, original.interiors, strict=True)]
    rings = [(np.asarray(o.coords)[:-1], np.asarray(s_.coords)[:-1]) for s_, o in pairs]
    o_start = np.cumsum([0] + [len(o) for o, _ in rings])
    s_start = np.cumsum([0] + [len(s_) for _, s_ in rings])
    v = refit_rings(np.concatenate([o for o, _ in rings]), o_start,
                    np.concatenate([s_ for _, s_ in rings]), s_start, float(tol_m))
    out = Polygon(v[s_start[0]:s_start[1]], [v[a:b] for a, b in zip(s_start[1:-1], s_start[2:],
                                                                    strict=True)])
    return out if out.is_valid and len(out.interiors) == len(simple.interiors) else simple


def _refit_polygon_ref(simple: Polygon, original: Polygon, tol_m: float) -> Polygon:
    """Reference of :func:`_refit_polygon` (numpy, ring by ring)."""
    if simple.is_empty or len(simple.interiors) != len(original.interiors):
        return simple
    pairs = [(simple.exterior, original.exterior),
             *zip(simple.interiors, original.interiors, strict=True)]
    rings = [(np.asarray(o.coords)[:-1], np.asarray(s_.coords)[:-1]) for s_, o in pairs]
    idxs = [_kept_indices(o, s_) for o, s_ in rings]
    ok = [i for i, idx in enumerate(idxs) if idx is not None]
    fitted = [s_ for _, s_ in rings]
    if ok:
        for i, v in zip(ok, _fitted_rings([rings[i][0] for i in ok], [idxs[i] for i in ok],
                                          tol_m), strict=True):
            fitted[i] = v
    out = Polygon(fitted[0], fitted[1:])
    return out if out.is_valid and len(out.interiors) == len(simple.interiors) else simple


def _offset_ring(ring_simple, area_m2: float, tol_m: float):
    """One simplified ring (or a polygon without holes) as a polygon, moved out or in by
    the uniform distance that gives back ``area_m2``; None where that is degenerate (the
    ring is then left as it is)."""
    poly = ring_simple if isinstance(ring_simple, Polygon) else Polygon(ring_simple)
    perim = poly.exterior.length
    if perim <= 0 or not poly.is_valid:
        return None
    delta = (area_m2 - poly.area) / perim
    if abs(delta) < 1e-9 or abs(delta) > tol_m:
        return None
    out = poly.buffer(delta, join_style="mitre", mitre_limit=5.0)
    return out if isinstance(out, Polygon) and out.is_valid and not out.is_empty else None


def _offset_rings_each(simple: Polygon, original: Polygon, lim: float, margin_m: float):
    """The outer ring and the holes of :func:`_keep_area`, ring by ring
    (:func:`_offset_ring`); the reference of :func:`_offset_rings_all`."""
    ext = _offset_ring(simple.exterior, Polygon(original.exterior).area
                       + margin_m * original.exterior.length, lim)
    ext_ring = simple.exterior if ext is None else ext.exterior
    holes = []
    for h_s, h_o in zip(simple.interiors, original.interiors, strict=True):
        grown = _offset_ring(h_s, max(Polygon(h_o).area - margin_m * h_o.length, 0.0), lim)
        holes.append(h_s if grown is None else grown.exterior)
    return ext_ring, holes


def _offset_rings_all(simple: Polygon, original: Polygon, lim: float, margin_m: float):
    """:func:`_offset_rings_each` with every ring in one vectorised shapely call a step
    (one GEOS pass over the array instead of a Python call a ring): the same rings.

    Returns
    -------
    (exterior LinearRing, list of hole LinearRings)
    """
    import shapely

    rs = np.array([simple.exterior, *simple.interiors], dtype=object)
    ro = np.array([original.exterior, *original.interiors], dtype=object)
    ps = shapely.polygons(rs)
    len_o = shapely.length(ro)
    want = shapely.area(shapely.polygons(ro))  # the area each ring encloses (m^2)
    want[0] += margin_m * len_o[0]
    want[1:] = np.maximum(want[1:] - margin_m * len_o[1:], 0.0)
    perim = shapely.length(rs)
    ok = (perim > 0) & shapely.is_valid(ps)
    delta = np.zeros(len(rs))
    delta[ok] = (want[ok] - shapely.area(ps[ok])) / perim[ok]
    ok &= (np.abs(delta) >= 1e-9) & (np.abs(delta) <= lim)
    rings = list(rs)
    if ok.any():
        grown = shapely.buffer(ps[ok], delta[ok], join_style="mitre", mitre_limit=5.0)
        good = ((shapely.get_type_id(grown) == 3) & shapely.is_valid(grown)
                & ~shapely.is_empty(grown))  # 3: Polygon
        for i, g, e in zip(np.flatnonzero(ok), good, shapely.get_exterior_ring(grown),
                           strict=True):
            if g:
                rings[i] = e
    return rings[0], rings[1:]


def _keep_area(simple: Polygon, original: Polygon, tol_m: float, margin_m: float = 0.0):
    """Offset each ring of a simplified polygon by the distance that gives back its area.

    Douglas-Peucker keeps a subset of the border's points, so on a convex stretch every
    chord lies inside the border: a round shadow loses ~0.3 % of its area at 1.5 mm (the
    cone's), a small ring's border ~1 %, and the hull its share of the object. Moving the
    outer border out by ``(area - area_simplified) / perimeter`` and each hole's border
    likewise (by the hole's own loss: one uniform offset would move the outer border's
    loss into the hole), mitred so that the vertex count stays, makes the simplification
    unbiased in area, ring by ring. A ring whose offset is degenerate, larger than
    ``tol_m``, or that would break the polygon (a hole closing, rings crossing), keeps its
    simplified shape.
    """
    if simple.is_empty or len(simple.interiors) != len(original.interiors):
        return simple
    lim = tol_m + margin_m
    if not simple.interiors:  # the common case: no holes, no rebuilt polygons
        ext = _offset_ring(simple, original.area + margin_m * original.exterior.length, lim)
        if ext is None:
            return simple
        if not ext.interiors:
            return ext  # valid: _offset_ring checked it
        out = Polygon(ext.exterior)
        return out if out.is_valid else simple
    if len(simple.interiors) >= 2:  # several holes: every ring in one pass (~25 % less)
        ext_ring, holes = _offset_rings_all(simple, original, lim, margin_m)
    else:
        ext_ring, holes = _offset_rings_each(simple, original, lim, margin_m)
    out = Polygon(ext_ring, holes)
    if out.is_valid and len(out.interiors) == len(simple.interiors):
        return out
    out = Polygon(ext_ring, list(simple.interiors))  # the outer border alone
    return out if out.is_valid else simple


def _contain_polygon(simple: Polygon, original: Polygon, tol_m: float, *, k_noise: float,
                     corr_m: float, margin_m: float = 0.0) -> Polygon | None:
    """The Douglas-Peucker result ``simple`` with each span's line moved out until it holds
    ``original``'s border there (:mod:`pwb.reconstruction.contain`); None where a ring's
    kept vertices cannot be found or the result is not a valid polygon with the same holes
    (the caller then keeps the area-keeping path)."""
    from pwb.reconstruction.contain import contained_rings

    if simple.is_empty or len(simple.interiors) != len(original.interiors):
        return None
    pairs = [(simple.exterior, original.exterior),
             *zip(simple.interiors, original.interiors, strict=True)]
    origs, idxs, outs = [], [], []
    for i, (s_, o) in enumerate(pairs):
        oc = np.asarray(o.coords)[:-1]
        idx = _kept_indices(oc, np.asarray(s_.coords)[:-1])
        if idx is None:
            return None
        sign = 1.0 if o.is_ccw else -1.0  # the ring's turn (GEOS)
        origs.append(oc)
        idxs.append(idx)
        outs.append(sign if i == 0 else -sign)
    rings = contained_rings(origs, idxs, outs, k_noise=k_noise, corr_m=corr_m,
                            max_move_m=tol_m, margin_m=margin_m)
    out = Polygon(rings[0], rings[1:])
    if out.is_valid and len(out.interiors) == len(simple.interiors):
        return out
    return None


def fill_shallow_pockets(poly: Polygon, depth_m: float, *, keep_area: bool = True) -> Polygon:
    """Fill the dents of a polygon's outer border shallower than ``depth_m``.

    A dent of the border against its convex hull no deeper than the border's noise is not
    evidence of a concavity (a round shadow traced without blur carries such dents along
    its whole length); filled, the shadow stays convex where it is, so the hull keeps its
    convex fast path. With ``keep_area`` the filled border is then moved in by the uniform
    distance that gives back the polygon's area (the dents are noise on both sides of the
    true border: filling them alone would bias it out by about the noise). Each dent is a
    piece of ``convex hull - polygon``; its depth is the farthest its vertices lie from the
    hull's border. Deeper dents (gaps between legs, the space between fingers) are kept.
    """
    import shapely

    if depth_m <= 0 or poly.is_empty:
        return poly
    hull = poly.convex_hull
    dents = hull.difference(Polygon(poly.exterior))
    if dents.is_empty:
        return poly
    rim = hull.exterior
    shallow = []
    for d in getattr(dents, "geoms", [dents]):
        if d.geom_type != "Polygon" or d.is_empty:
            continue
        pts = shapely.points(np.asarray(d.exterior.coords))
        if float(shapely.distance(pts, rim).max()) < depth_m:
            shallow.append(d)
    if not shallow:
        return poly
    outer = Polygon(poly.exterior)
    filled = shapely.union_all([outer, *shallow])
    if filled.geom_type != "Polygon" or not filled.is_valid:
        return poly
    if keep_area:
        # the dents were noise about the border, not beside it: give the area back
        delta = (filled.area - outer.area) / max(filled.exterior.length, 1e-12)
        shrunk = filled.buffer(-delta, join_style="mitre", mitre_limit=5.0)
        if shrunk.geom_type == "Polygon" and shrunk.is_valid and not shrunk.is_empty:
            filled = shrunk
    holes = [h for h in poly.interiors if filled.contains(Polygon(h))]
    out = Polygon(filled.exterior, holes)
    out = out.simplify(0.0) if out.is_valid else poly
    return out if out.is_valid and out.geom_type == "Polygon" else poly


def simplify_region(region: MultiPolygon, tol_m: float, min_area_m2: float, *,
                    margin_m: float = 0.0, fill_depth_m: float = 0.0,
                    refit: bool = False, contain: bool = False, contain_k: float = 0.0,
                    corr_m: float = 0.0) -> MultiPolygon:
    """Area-keeping Douglas-Peucker simplification on the desk (m), dropping pieces and holes
    under ``min_area_m2``; ``margin_m`` moves every border out by that much more (holes
    shrink by it).

    Every ring keeps its topology: plain Douglas-Peucker where the result is a valid
    polygon with the same holes, GEOS's topology-preserving simplifier where it is not.
    With ``refit`` the kept vertices then move to the corners of the spans' least-squares
    lines (:func:`_fitted_rings`; each by at most ``tol_m``, the polygon kept only where
    it stays valid with its holes). The result is then offset to the area it had before
    (:func:`_keep_area`). With ``contain`` each span's line is instead moved out until it
    holds the border (:func:`_contain_polygon`; ``contain_k`` and ``corr_m`` are
    :func:`pwb.reconstruction.contain.contained_rings`' ``k_noise`` and ``corr_m``), the
    margin added to every span's shift; where that polygon is not valid with its holes,
    the refit and area-keeping path above.
    """
    out = []
    for p in region.geoms:
        if p.area < min_area_m2:
            continue
        inner = list(p.interiors)  # their areas in one vectorised call
        holes = ([h for h, a in zip(inner, shapely.area(shapely.polygons(inner)), strict=True)
                  if a >= min_area_m2] if inner else [])
        q = p if len(holes) == len(p.interiors) else Polygon(p.exterior, holes)
        if tol_m > 0:
            # plain Douglas-Peucker (~10 us a ring) unless it breaks the polygon (rings
            # crossing, a ring collapsed); then GEOS's topology-preserving version (~150 us)
            simple = q.simplify(tol_m, preserve_topology=False)
            if (simple.is_empty or not simple.is_valid or not isinstance(simple, Polygon)
                    or len(simple.interiors) != len(q.interiors)):
                simple = q.simplify(tol_m, preserve_topology=True)
            held = (_contain_polygon(simple, q, tol_m, k_noise=contain_k, corr_m=corr_m,
                                     margin_m=margin_m) if contain else None)
            if held is not None:
                q = held
            else:
                if refit:
                    simple = _refit_polygon(simple, q, tol_m)
                q = _keep_area(simple, q, tol_m, margin_m)
            if fill_depth_m > 0 and isinstance(q, Polygon):
                q = fill_shallow_pockets(q, fill_depth_m)
        out.extend(as_multipolygon(q).geoms)
    return MultiPolygon(out)
