"""Compiled pruning for the polyhedral visual hull's kernels
(:mod:`pwb.reconstruction.pvh_kernels`).

Stage: reconstruction, the hull's intersection (issue 15). Three ways to look at fewer ring
edges without changing what is found: each face plane's own top (:func:`face_tops`, where
its strip leaves another view's cone's box: the strip's lines and candidate edges end
there), boxes of runs of consecutive ring edges (:func:`_edge_blocks`), tested before
their edges, and bands across the strips (:func:`_bands`, :func:`_band`): the strips of
view ``i`` seen from the light of view ``h`` run along ``L_i - L_h`` (exactly where the
two lights hang at one height), so their extent across that direction is a few
millimetres, against the whole shadow's for a box.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Consecutive ring edges per box in :func:`_edge_blocks`.
_BLOCK = 8

#: How far (m) across the lights' baseline :func:`face_tops` looks for the hull's sides
#: a strip leaves through (its sideways drift as the sections shrink: under ~15 mm).
_DRIFT_M = 0.03


@njit(cache=True)
def _edge_blocks(ea, eb, vs):
    """Boxes of runs of ``_BLOCK`` consecutive ring edges within each view (a ring's edges
    lie close together): block ``k`` of view ``h`` (``bs[h] <= k < bs[h + 1]``) holds the
    edges from ``vs[h] + (k - bs[h]) * _BLOCK``; ``bb[k]`` is (x0, x1, y0, y1)."""
    nv = len(vs) - 1
    bs = np.zeros(nv + 1, np.int64)
    for h in range(nv):
        bs[h + 1] = bs[h] + (vs[h + 1] - vs[h] + _BLOCK - 1) // _BLOCK
    bb = np.empty((bs[nv], 4))
    for h in range(nv):
        for k in range(bs[h], bs[h + 1]):
            q0 = vs[h] + (k - bs[h]) * _BLOCK
            x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
            for q in range(q0, min(q0 + _BLOCK, vs[h + 1])):
                x0 = min(x0, ea[q, 0], eb[q, 0])
                x1 = max(x1, ea[q, 0], eb[q, 0])
                y0 = min(y0, ea[q, 1], eb[q, 1])
                y1 = max(y1, ea[q, 1], eb[q, 1])
            bb[k, 0], bb[k, 1], bb[k, 2], bb[k, 3] = x0, x1, y0, y1
    return bs, bb


@njit(cache=True)
def _inside_blocks(px, py, ea, eb, vs, h, bs, bb):
    """:func:`_inside_view` of view ``h``, skipping the blocks (:func:`_edge_blocks`) that
    lie wholly above or wholly at or below ``py`` (none of their edges can count)."""
    inside = False
    for k in range(bs[h], bs[h + 1]):
        if bb[k, 3] <= py or bb[k, 2] > py:
            continue
        q0 = vs[h] + (k - bs[h]) * _BLOCK
        for q in range(q0, min(q0 + _BLOCK, vs[h + 1])):
            ax, ay, bx, by = ea[q, 0], ea[q, 1], eb[q, 0], eb[q, 1]
            if (ay > py) != (by > py):
                xc = ax + (py - ay) * (bx - ax) / (by - ay)
                if px < xc:
                    inside = not inside
    return inside


@njit(cache=True)
def _below(f0a, f1a, f0b, f1b, H):
    """The lowest ``u`` in ``[0, H]`` from which both ``f0a + f1a u`` and ``f0b + f1b u``
    stay negative up to ``H``; ``H`` where there is none."""
    lo, hi = 0.0, np.inf
    for f0, f1 in ((f0a, f1a), (f0b, f1b)):
        if f1 == 0.0:
            if f0 >= 0.0:
                return H
        elif f1 < 0.0:
            lo = max(lo, -f0 / f1)
        else:
            hi = min(hi, -f0 / f1)
    if hi < H or lo >= H:
        return H
    return lo


@njit(cache=True)
def _convex_hull(pts, out):
    """The convex hull of ``pts`` (n, 2) into ``out`` (monotone chain: counter-clockwise,
    no collinear vertices); returns its vertex count (< 3 where the points are collinear)."""
    n = pts.shape[0]
    if n < 3:
        return 0
    o = np.argsort(pts[:, 1], kind="mergesort")
    o = o[np.argsort(pts[o, 0], kind="mergesort")]  # by x, then y
    buf = np.empty((2 * n, 2))
    k = 0
    for sweep in range(2):  # the lower chain left to right, then the upper right to left
        start = k
        for r in range(n):
            i = o[r] if sweep == 0 else o[n - 1 - r]
            x, y = pts[i, 0], pts[i, 1]
            while k >= start + 2 and ((buf[k - 1, 0] - buf[k - 2, 0]) * (y - buf[k - 2, 1])
                                      - (buf[k - 1, 1] - buf[k - 2, 1]) * (x - buf[k - 2, 0])
                                      <= 0.0):
                k -= 1
            buf[k, 0], buf[k, 1] = x, y
            k += 1
        k -= 1  # each chain's last point starts the other
    if k < 3:
        return 0
    out[:k] = buf[:k]
    return k


@njit(cache=True)
def face_tops(lights, view, ea, eb, vs, desk_z, ztop, margin):
    """Per face plane, a height (m) its part of the hull stays below: ``ztop``, or lower
    where the face's strip leaves, above some height, the box or the convex hull of another
    view's cone's horizontal section (each shadow's box, or its vertices' convex hull
    (:func:`_convex_hull`), scaled about its light's foot), plus ``margin``. Of the hull's
    sides only those facing ``L_i - L_h`` and within :data:`_DRIFT_M` of the strip across
    that direction are tried (the strip drifts that way as it rises, and leaves through
    them); every side gives a bound, so any of them will do.

    A face's strip at height ``z`` is its ring edge's segment scaled about its own light's
    foot; it, a section's box bounds and the lines of its hull's sides (scaling keeps their
    directions) are linear in ``z``: the height above which the segment lies wholly on the
    far side of one of the box's four sides or of one of the hull's sides is where two
    linear functions turn negative (:func:`_below`). Rows 0 and 1 (desk, top) keep
    ``ztop``. The hull's sides lower the tops of the organic set's faces by 10-45 % on
    average (the knot's: 0.144 -> 0.122 m), and the strips' candidates and lines with them.
    """
    M = len(view)
    nv = len(vs) - 1
    box = np.empty((nv, 4))
    for h in range(nv):
        box[h, 0], box[h, 1] = np.inf, np.inf
        box[h, 2], box[h, 3] = -np.inf, -np.inf
        for q in range(vs[h], vs[h + 1]):
            box[h, 0] = min(box[h, 0], ea[q, 0])
            box[h, 1] = min(box[h, 1], ea[q, 1])
            box[h, 2] = max(box[h, 2], ea[q, 0])
            box[h, 3] = max(box[h, 3], ea[q, 1])
    H = ztop - desk_z
    hull = np.empty((max(vs[nv] - vs[0], 1), 2))
    hs = np.zeros(nv + 1, np.int64)  # view h's hull: hull[hs[h]:hs[h + 1]], counter-clockwise
    for h in range(nv):
        k = _convex_hull(ea[vs[h]:vs[h + 1]], hull[hs[h]:])
        hs[h + 1] = hs[h] + k
    # per pair of views (i, h): the sides of h's hull that face L_i - L_h (a strip of view
    # i drifts that way across h's sections as it rises: it leaves through them)
    # and their extents across that direction (``across``: unit normal of L_i - L_h)
    nf = np.zeros((nv, nv), np.int64)
    facing = np.empty((nv, nv, max(hs[nv], 1)), np.int64)
    flo = np.empty((nv, nv, max(hs[nv], 1)))
    fhi = np.empty((nv, nv, max(hs[nv], 1)))
    across = np.zeros((nv, nv, 2))
    for i in range(nv):
        for h in range(nv):
            dx, dy = lights[i, 0] - lights[h, 0], lights[i, 1] - lights[h, 1]
            ln = np.sqrt(dx * dx + dy * dy)
            if ln > 0.0:
                across[i, h, 0], across[i, h, 1] = -dy / ln, dx / ln
            cx, cy = across[i, h, 0], across[i, h, 1]
            for k in range(hs[h], hs[h + 1]):
                k2 = k + 1 if k + 1 < hs[h + 1] else hs[h]
                if (hull[k2, 1] - hull[k, 1]) * dx + (hull[k, 0] - hull[k2, 0]) * dy > 0.0:
                    r = nf[i, h]
                    facing[i, h, r] = k
                    a = cx * hull[k, 0] + cy * hull[k, 1]
                    b = cx * hull[k2, 0] + cy * hull[k2, 1]
                    flo[i, h, r], fhi[i, h, r] = min(a, b), max(a, b)
                    nf[i, h] += 1
    zt = np.full(M, ztop)
    for e in range(2, M):
        i = view[e]
        Li = lights[i]
        ki = 1.0 / (Li[2] - desk_z)
        best = H
        for h in range(nv):
            if h == i or vs[h + 1] <= vs[h]:
                continue
            Lh = lights[h]
            kh = 1.0 / (Lh[2] - desk_z)
            for ax in range(2):
                pa, pb = ea[e, ax], eb[e, ax]
                sa, sb = (Li[ax] - pa) * ki, (Li[ax] - pb) * ki  # strip ends' slopes
                lo, hi = box[h, ax], box[h, ax + 2]
                slo, shi = (Lh[ax] - lo) * kh, (Lh[ax] - hi) * kh
                # both ends below the box's low side: p + s u - (lo + slo u) < 0
                best = min(best, _below(pa - lo, sa - slo, pb - lo, sb - slo, H))
                # both ends above its high side: (hi + shi u) - (p + s u) < 0
                best = min(best, _below(hi - pa, shi - sa, hi - pb, shi - sb, H))
            if hs[h + 1] - hs[h] < 3:
                continue
            ax0, ay0, bx0, by0 = ea[e, 0], ea[e, 1], eb[e, 0], eb[e, 1]
            ax1, ay1 = (Li[0] - ax0) * ki, (Li[1] - ay0) * ki  # the strip ends' slopes
            bx1, by1 = (Li[0] - bx0) * ki, (Li[1] - by0) * ki
            cx, cy = across[i, h, 0], across[i, h, 1]
            sa, sb = cx * ax0 + cy * ay0, cx * bx0 + cy * by0
            s0, s1 = min(sa, sb) - _DRIFT_M, max(sa, sb) + _DRIFT_M
            for r in range(nf[i, h]):
                if fhi[i, h, r] < s0 or flo[i, h, r] > s1:
                    continue  # a side the strip does not reach as it drifts
                k = facing[i, h, r]
                k2 = k + 1 if k + 1 < hs[h + 1] else hs[h]
                vx, vy = hull[k, 0], hull[k, 1]
                nx, ny = hull[k2, 1] - vy, vx - hull[k2, 0]  # outward: right of the side
                vx1, vy1 = (Lh[0] - vx) * kh, (Lh[1] - vy) * kh
                # both ends beyond the side: n . (end(u) - v(u)) > 0
                fa0 = nx * (ax0 - vx) + ny * (ay0 - vy)
                fa1 = nx * (ax1 - vx1) + ny * (ay1 - vy1)
                fb0 = nx * (bx0 - vx) + ny * (by0 - vy)
                fb1 = nx * (bx1 - vx1) + ny * (by1 - vy1)
                best = min(best, _below(-fa0, -fa1, -fb0, -fb1, H))
        zt[e] = min(ztop, desk_z + best + margin)
    return zt


@njit(cache=True)
def _bands(lights, ea, eb, vs, bs):
    """Per pair of views ``(i, h)``, the unit normal ``n`` of ``(L_i - L_h)`` on the desk
    (``ok[i, h]`` False where the lights are one above the other) and the extent along it
    of each ring edge of ``h`` (``elo[i, q]``, ``ehi[i, q]``) and of each block of them
    (:func:`_edge_blocks`; ``blo[i, k]``, ``bhi[i, k]``)."""
    nv = len(vs) - 1
    M = ea.shape[0]
    nb = bs[nv]
    axis = np.zeros((nv, nv, 2))
    ok = np.zeros((nv, nv), np.bool_)
    elo = np.empty((nv, M))
    ehi = np.empty((nv, M))
    blo = np.empty((nv, nb))
    bhi = np.empty((nv, nb))
    for i in range(nv):
        for h in range(nv):
            if h == i:
                continue
            dx, dy = lights[i, 0] - lights[h, 0], lights[i, 1] - lights[h, 1]
            ln = np.sqrt(dx * dx + dy * dy)
            if not ln > 1e-9:
                continue
            ux, uy = -dy / ln, dx / ln
            ok[i, h] = True
            axis[i, h, 0], axis[i, h, 1] = ux, uy
            for k in range(bs[h], bs[h + 1]):
                lo, hi = np.inf, -np.inf
                q0 = vs[h] + (k - bs[h]) * _BLOCK
                for q in range(q0, min(q0 + _BLOCK, vs[h + 1])):
                    a = ux * ea[q, 0] + uy * ea[q, 1]
                    b = ux * eb[q, 0] + uy * eb[q, 1]
                    elo[i, q], ehi[i, q] = min(a, b), max(a, b)
                    lo, hi = min(lo, a, b), max(hi, a, b)
                blo[i, k], bhi[i, k] = lo, hi
    return axis, ok, elo, ehi, blo, bhi


@njit(cache=True)
def _band(qx, qy, sg, grow, ux, uy):
    """The extent along ``(ux, uy)`` of a convex quad (corners ``qx, qy``, turning ``sg``)
    with every side moved out by ``grow`` (its mitred offset), widened by 1e-10 m for
    rounding; ``(-inf, inf)`` where the quad is not strictly convex or a corner is sharper
    than ~5 degrees (its mitre runs far).

    A segment that meets no point of the offset quad is separated from it by one of the
    quad's sides or by the segment's own line, and then, since every point of the quad lies
    ``grow`` inside the offset quad, is rejected by :func:`~pwb.reconstruction.pvh_kernels.
    _candidates`' separating-axis test with a tolerance of ``grow / 2``: an edge whose
    extent misses this band is never a candidate.
    """
    lo, hi = np.inf, -np.inf
    for r in range(4):
        p = (r + 3) % 4
        ax, ay = qx[r] - qx[p], qy[r] - qy[p]
        bx, by = qx[(r + 1) % 4] - qx[r], qy[(r + 1) % 4] - qy[r]
        la = np.sqrt(ax * ax + ay * ay)
        lb = np.sqrt(bx * bx + by * by)
        if not (la > 0.0 and lb > 0.0) or not sg * (ax * by - ay * bx) > 0.0:
            return -np.inf, np.inf
        n1x, n1y = sg * ay / la, -sg * ax / la  # outward normals of the two sides
        n2x, n2y = sg * by / lb, -sg * bx / lb
        den = 1.0 + n1x * n2x + n1y * n2y
        if not den > 1e-3:
            return -np.inf, np.inf
        v = (ux * (qx[r] + grow * (n1x + n2x) / den)
             + uy * (qy[r] + grow * (n1y + n2y) / den))
        lo, hi = min(lo, v), max(hi, v)
    return lo - 1e-10, hi + 1e-10
