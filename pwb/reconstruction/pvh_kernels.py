"""Compiled kernels of the polyhedral visual hull (:mod:`pwb.reconstruction.pvh`).

Stage: reconstruction, the hull's intersection (issue 15). Planes are rows ``(n, c)`` of
``n . x + c = 0`` with outward normals (inside: ``n . x + c <= 0``); plane 0 is the desk,
plane 1 the slab's top, planes 2.. the cone faces (one per shadow-ring edge, see
:func:`pwb.reconstruction.pvh.face_planes`). A vertex of the hull is the meet of three
planes, named by their sorted ids packed into one int64 (:func:`key`), so that the faces
that share it name it alike and its position is computed once, the same way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pwb.reconstruction.pvh_prune_kernels import (
    _BLOCK,
    _band,
    _bands,
    _edge_blocks,
    _inside_blocks,
    face_tops,
)

DESK = 0
TOP = 1
_SH = 20  # bits per plane id in a key (up to ~1e6 planes)


@njit(cache=True)
def key(a, b, c):
    """Sorted plane ids ``a, b, c`` packed into one int64."""
    if a > b:
        a, b = b, a
    if b > c:
        b, c = c, b
    if a > b:
        a, b = b, a
    return (a << (2 * _SH)) | (b << _SH) | c


@njit(cache=True)
def _clip(pl, p, sigma, X0, D, lo, hi):
    """Keep ``sigma * (n . X(t) + c) <= 0``; returns (lo, plo, hi, phi, ok) updates."""
    g0 = sigma * (pl[p, 0] * X0[0] + pl[p, 1] * X0[1] + pl[p, 2] * X0[2] + pl[p, 3])
    g1 = sigma * (pl[p, 0] * D[0] + pl[p, 1] * D[1] + pl[p, 2] * D[2])
    if abs(g1) < 1e-300:
        return g0 <= 0.0, 0.0, 0
    r = -g0 / g1
    if g1 > 0:
        return True, r, 1  # upper bound
    return True, r, -1  # lower bound


@njit(cache=True)
def _side(pl, p, x, y, z):
    v = pl[p, 0] * x + pl[p, 1] * y + pl[p, 2] * z + pl[p, 3]
    return 1.0 if v > 0 else -1.0


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def _crosses(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether segments ab and cd cross (general position)."""
    if (max(cx, dx) < min(ax, bx) or min(cx, dx) > max(ax, bx) or max(cy, dy) < min(ay, by)
            or min(cy, dy) > max(ay, by)):
        return False
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    if (o1 > 0) == (o2 > 0):
        return False
    o3 = _orient(cx, cy, dx, dy, ax, ay)
    o4 = _orient(cx, cy, dx, dy, bx, by)
    return (o3 > 0) != (o4 > 0)


@njit(cache=True)
def _candidates(pl, lights, view, prv, ea, eb, vs, desk_z, zt, eps):
    """For each face ``e`` and view ``h``: the ring edges of ``h`` whose segment meets the
    projection from ``h``'s light of ``e``'s strip (desk to ``zt[e]``; a convex quad, grown
    by ``eps``), CSR ``(cs, cl)`` indexed ``e * V + h``, in ring order; and a reference
    point of that quad with its inside status in ``h`` (``cref``: x, y, 1 or 0): the
    strip's start on the desk, ``ea[e]`` (the quad's first corner). Every crossing of a
    line on face ``e`` with ``h``'s faces is with one of those edges. Only the edges whose
    extent across the strips of ``e``'s view seen from ``h`` meets the quad's
    (:func:`~pwb.reconstruction.pvh_prune_kernels._band`, grown by ``2 eps``) are tested;
    the status of ``ea[e]`` is carried from the previous face of the ring's (the edges that
    cross that face's ring edge are among its candidates), and tested afresh
    (:func:`~pwb.reconstruction.pvh_prune_kernels._inside_blocks`) at each ring's first."""
    M = pl.shape[0]
    nv = len(vs) - 1
    cs = np.zeros(M * nv + 1, np.int64)
    cl = np.empty(64 * M * nv + 1024, np.int64)
    cref = np.zeros((M * nv, 3))
    qx = np.empty(4)
    qy = np.empty(4)
    qux = np.empty(4)
    quy = np.empty(4)
    qln = np.empty(4)
    seg = np.empty(M)  # each ring edge's length
    for q in range(M):
        ux, uy = eb[q, 0] - ea[q, 0], eb[q, 1] - ea[q, 1]
        seg[q] = np.sqrt(ux * ux + uy * uy)
    bs, bb = _edge_blocks(ea, eb, vs)
    axis, bok, elo, ehi, blo, bhi = _bands(lights, ea, eb, vs, bs)
    n = 0
    for e in range(M):
        for h in range(nv):
            fh = e * nv + h
            cs[fh] = n
            if e < 2 or view[e] == h:
                continue
            Li = lights[view[e]]
            Lh = lights[h]
            ztop = zt[e]
            si = (Li[2] - ztop) / (Li[2] - desk_z)
            sh = (Lh[2] - desk_z) / (Lh[2] - ztop)
            qx[0], qy[0] = ea[e, 0], ea[e, 1]
            qx[1], qy[1] = eb[e, 0], eb[e, 1]
            for r, src in ((2, 1), (3, 0)):
                X = Li[0] + (qx[src] - Li[0]) * si
                Y = Li[1] + (qy[src] - Li[1]) * si
                qx[r] = Lh[0] + (X - Lh[0]) * sh
                qy[r] = Lh[1] + (Y - Lh[1]) * sh
            # orientation of the quad
            ar = 0.0
            for r in range(4):
                ar += qx[r] * qy[(r + 1) % 4] - qx[(r + 1) % 4] * qy[r]
            sg = 1.0 if ar > 0 else -1.0
            x0, x1 = min(qx[0], qx[1], qx[2], qx[3]) - eps, max(qx[0], qx[1], qx[2], qx[3]) + eps
            y0, y1 = min(qy[0], qy[1], qy[2], qy[3]) - eps, max(qy[0], qy[1], qy[2], qy[3]) + eps
            for r in range(4):  # the quad's edges (the same for every ring edge)
                qux[r], quy[r] = qx[(r + 1) % 4] - qx[r], qy[(r + 1) % 4] - qy[r]
                qln[r] = np.sqrt(qux[r] * qux[r] + quy[r] * quy[r])
            i = view[e]
            n0, n1 = -np.inf, np.inf
            if bok[i, h]:
                n0, n1 = _band(qx, qy, sg, 2.0 * eps, axis[i, h, 0], axis[i, h, 1])
            for k in range(bs[h], bs[h + 1]):
                if bb[k, 1] < x0 or bb[k, 0] > x1 or bb[k, 3] < y0 or bb[k, 2] > y1:
                    continue  # no edge of the block can meet the box
                if bhi[i, k] < n0 or blo[i, k] > n1:
                    continue  # nor the band
                q0 = vs[h] + (k - bs[h]) * _BLOCK
                for q in range(q0, min(q0 + _BLOCK, vs[h + 1])):
                    if ehi[i, q] < n0 or elo[i, q] > n1:
                        continue
                    ax, ay, bx, by = ea[q, 0], ea[q, 1], eb[q, 0], eb[q, 1]
                    if (max(ax, bx) < x0 or min(ax, bx) > x1 or max(ay, by) < y0
                            or min(ay, by) > y1):
                        continue
                    sep = False
                    for r in range(4):  # the quad's edges as separating axes
                        ux, uy, ln = qux[r], quy[r], qln[r]
                        if ln == 0:
                            continue
                        # distances times ln (no division): both beyond eps outside
                        lim = -eps * ln
                        da = sg * (ux * (ay - qy[r]) - uy * (ax - qx[r]))
                        db = sg * (ux * (by - qy[r]) - uy * (bx - qx[r]))
                        if da < lim and db < lim:
                            sep = True
                            break
                    if not sep:  # the segment's line as the axis
                        ux, uy = bx - ax, by - ay
                        ln = seg[q]
                        pos_, neg = False, False
                        lim = eps * ln
                        for r in range(4):
                            d = ux * (qy[r] - ay) - uy * (qx[r] - ax)
                            if d > -lim:
                                pos_ = True
                            if d < lim:
                                neg = True
                        sep = not (pos_ and neg)
                    if sep:
                        continue
                    if n >= len(cl):
                        return cs, cl[:0], cref
                    cl[n] = q
                    n += 1
            ax, ay = ea[e, 0], ea[e, 1]
            cref[fh, 0], cref[fh, 1] = ax, ay
            p = prv[e]
            if p < e:  # carried along the ring across the previous face's ring edge
                fp = p * nv + h
                inside = cref[fp, 2] > 0.5
                px, py = ea[p, 0], ea[p, 1]
                for c in range(cs[fp], cs[fp + 1]):
                    q = cl[c]
                    if _crosses(px, py, ax, ay, ea[q, 0], ea[q, 1], eb[q, 0], eb[q, 1]):
                        inside = not inside
                cref[fh, 2] = 1.0 if inside else 0.0
            else:
                cref[fh, 2] = 1.0 if _inside_blocks(ax, ay, ea, eb, vs, h, bs, bb) else 0.0
    cs[M * nv] = n
    return cs, cl[:n], cref


@njit(cache=True, inline="always")
def _line(pl, lights, view, prv, nxt, ea, eb, vs, desk_z, A, B, kind, X0, D, out, n_out,
          own_i, own_j, wk, F, G, ztl, cs, cl, cref, first):
    """Clip one line (planes A, B) to its hull edges and append their half-edges to
    ``out`` (rows: face, from key, to key). Returns the new count, or -1 when an edge
    ends on the slab's top or a degenerate case is met (the caller falls back)."""
    lo, hi = -np.inf, np.inf
    plo, phi = -1, -1
    # convex constraints: the slab and the owners' face strips
    ncons = 0
    cons_p, cons_s, iv_t, iv_p, ct, cp, nt, np_, hv_t, hv_p, s_prv, s_nxt = wk
    if kind != 1:  # not a desk line
        cons_p[ncons] = DESK
        cons_s[ncons] = 1.0
        ncons += 1
    # the slab's top, lowered to this line's faces' tops (``ztl``, :func:`face_tops`)
    g1 = D[2]
    if abs(g1) < 1e-300:
        if X0[2] > ztl:
            return n_out
    elif g1 > 0:
        hi, phi = (ztl - X0[2]) / g1, TOP
    else:
        lo, plo = (ztl - X0[2]) / g1, TOP
    for f in (A, B):
        if f < 2 or kind == 2:
            continue
        p = prv[f]
        cons_p[ncons] = p
        cons_s[ncons] = s_prv[f]
        ncons += 1
        q = nxt[f]
        cons_p[ncons] = q
        cons_s[ncons] = s_nxt[f]
        ncons += 1
    for c in range(ncons):
        ok, r, how = _clip(pl, cons_p[c], cons_s[c], X0, D, lo, hi)
        if not ok:
            return n_out
        if how == 1 and r < hi:
            hi, phi = r, cons_p[c]
        elif how == -1 and r > lo:
            lo, plo = r, cons_p[c]
    if not lo < hi:
        return n_out
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return -1
    # intervals (t0, p0, t1, p1), intersected view by view
    cap = iv_t.shape[0]
    iv_t[0, 0], iv_t[0, 1], iv_p[0, 0], iv_p[0, 1] = lo, hi, plo, phi
    n_iv = 1
    nv = len(vs) - 1
    for hh in range(nv):
        h = (first[0] + hh) % nv  # the view that emptied the last line first
        if h == own_i or h == own_j:
            continue
        Lh = lights[h]
        kz = (Lh[2] - desk_z)
        nc = 0
        fh = F * nv + h
        if G >= 0 and cs[G * nv + h + 1] - cs[G * nv + h] < cs[fh + 1] - cs[fh]:
            fh = G * nv + h  # the line lies in both strips: the shorter list will do
        for c in range(cs[fh], cs[fh + 1]):
            q = cl[c]
            den = pl[q, 0] * D[0] + pl[q, 1] * D[1] + pl[q, 2] * D[2]
            if abs(den) < 1e-300:
                continue
            t = -(pl[q, 0] * X0[0] + pl[q, 1] * X0[1] + pl[q, 2] * X0[2] + pl[q, 3]) / den
            if t <= lo or t >= hi:
                continue
            x = X0[0] + t * D[0]
            y = X0[1] + t * D[1]
            z = X0[2] + t * D[2]
            k = kz / (Lh[2] - z)
            px = Lh[0] + (x - Lh[0]) * k
            py = Lh[1] + (y - Lh[1]) * k
            dx, dy = eb[q, 0] - ea[q, 0], eb[q, 1] - ea[q, 1]
            lam = ((px - ea[q, 0]) * dx + (py - ea[q, 1]) * dy) / (dx * dx + dy * dy)
            if lam < 0.0 or lam >= 1.0:
                continue
            if nc >= 256:
                return -1
            ct[nc] = t
            cp[nc] = q
            nc += 1
        for r in range(1, nc):  # insertion sort (a few crossings)
            t, q = ct[r], cp[r]
            w = r - 1
            while w >= 0 and ct[w] > t:
                ct[w + 1], cp[w + 1] = ct[w], cp[w]
                w -= 1
            ct[w + 1], cp[w + 1] = t, q
        # inside status just after lo: midpoint to the first crossing (or hi)
        t1 = hi if nc == 0 else ct[0]
        tm = 0.5 * (lo + t1)
        x = X0[0] + tm * D[0]
        y = X0[1] + tm * D[1]
        z = X0[2] + tm * D[2]
        k = kz / (Lh[2] - z)
        px, py = Lh[0] + (x - Lh[0]) * k, Lh[1] + (y - Lh[1]) * k
        rx, ry = cref[fh, 0], cref[fh, 1]
        inside = cref[fh, 2] > 0.5
        for c in range(cs[fh], cs[fh + 1]):  # parity of the path from the reference point
            q = cl[c]
            if _crosses(rx, ry, px, py, ea[q, 0], ea[q, 1], eb[q, 0], eb[q, 1]):
                inside = not inside
        # this view's intervals
        m = 0
        st, sp = lo, plo
        for r in range(nc):
            t = ct[r]
            q = cp[r]
            if inside:
                hv_t[m, 0], hv_t[m, 1], hv_p[m, 0], hv_p[m, 1] = st, t, sp, q
                m += 1
            else:
                st, sp = t, q
            inside = not inside
        if inside:
            hv_t[m, 0], hv_t[m, 1], hv_p[m, 0], hv_p[m, 1] = st, hi, sp, phi
            m += 1
        # intersect with the current intervals
        nn = 0
        a_ = 0
        b_ = 0
        while a_ < n_iv and b_ < m:
            s0, s1 = iv_t[a_, 0], iv_t[a_, 1]
            r0, r1 = hv_t[b_, 0], hv_t[b_, 1]
            t0 = s0 if s0 >= r0 else r0
            p0 = iv_p[a_, 0] if s0 >= r0 else hv_p[b_, 0]
            t1_ = s1 if s1 <= r1 else r1
            p1 = iv_p[a_, 1] if s1 <= r1 else hv_p[b_, 1]
            if t0 < t1_:
                if nn >= cap:
                    return -1
                nt[nn, 0], nt[nn, 1], np_[nn, 0], np_[nn, 1] = t0, t1_, p0, p1
                nn += 1
            if s1 <= r1:
                a_ += 1
            else:
                b_ += 1
        for r in range(nn):
            iv_t[r, 0], iv_t[r, 1] = nt[r, 0], nt[r, 1]
            iv_p[r, 0], iv_p[r, 1] = np_[r, 0], np_[r, 1]
        n_iv = nn
        if n_iv == 0:
            first[0] = h
            return n_out
    # orientation: the face A's edge runs along s * (n_A x n_B)
    cx = pl[A, 1] * pl[B, 2] - pl[A, 2] * pl[B, 1]
    cy = pl[A, 2] * pl[B, 0] - pl[A, 0] * pl[B, 2]
    cz = pl[A, 0] * pl[B, 1] - pl[A, 1] * pl[B, 0]
    s = 1.0
    if kind == 2:  # a ray edge: reflex vertex between A = prev(B) and B
        ax, ay = ea[A, 0], ea[A, 1]
        vx, vy = ea[B, 0], ea[B, 1]
        bx, by = eb[B, 0], eb[B, 1]
        if (vx - ax) * (by - vy) - (vy - ay) * (bx - vx) < 0:
            s = -1.0
    fwd = s * (cx * D[0] + cy * D[1] + cz * D[2]) > 0
    for r in range(n_iv):
        if iv_p[r, 0] == TOP or iv_p[r, 1] == TOP or iv_p[r, 0] < 0 or iv_p[r, 1] < 0:
            return -1
        k0 = key(A, B, iv_p[r, 0])
        k1 = key(A, B, iv_p[r, 1])
        if n_out + 2 > out.shape[0]:
            return -1
        if fwd:
            out[n_out, 0], out[n_out, 1], out[n_out, 2] = A, k0, k1
            out[n_out + 1, 0], out[n_out + 1, 1], out[n_out + 1, 2] = B, k1, k0
        else:
            out[n_out, 0], out[n_out, 1], out[n_out, 2] = A, k1, k0
            out[n_out + 1, 0], out[n_out + 1, 1], out[n_out + 1, 2] = B, k0, k1
        n_out += 2
    return n_out


@njit(cache=True)
def hull_edges(pl, lights, view, prv, nxt, ea, eb, vs, desk_z, top_margin):
    """Every half-edge of the visual hull: rows (face plane, from key, to key).

    Parameters
    ----------
    pl : (M, 4) float
        Planes (see the module header); rows 2.. the cone faces.
    lights : (V, 3) float
    view, prv, nxt : (M,) int
        Per face plane: its view, the previous and next face of its ring.
    ea, eb : (M, 2) float
        Per face plane: its ring edge's start and end on the desk (m).
    vs : (V + 1,) int
        Face planes of view ``h`` are ``vs[h]:vs[h + 1]``.
    Returns
    -------
    (K, 3) int64, or a (0, 3) array when the kernel meets a case it does not handle (an
    edge on the slab's top, a degenerate line): the caller falls back.
    """
    M = pl.shape[0]
    out = np.empty((64 * M + 1024, 3), np.int64)
    n = 0
    X0 = np.empty(3)
    D = np.empty(3)
    nv = len(vs) - 1
    # per face, the sides of its strip's neighbour planes it keeps (computed once, not a
    # line): the previous face's plane at its edge's end, the next one's at its start
    s_prv = np.zeros(M)
    s_nxt = np.zeros(M)
    for f in range(2, M):
        s_prv[f] = -_side(pl, prv[f], eb[f, 0], eb[f, 1], desk_z)
        s_nxt[f] = -_side(pl, nxt[f], ea[f, 0], ea[f, 1], desk_z)
    # working arrays of _line: constraints (planes, sides), intervals (parameters, planes),
    # crossings, the next intervals, one view's intervals, the faces' sides above
    wk = (np.empty(6, np.int64), np.empty(6), np.empty((64, 2)), np.empty((64, 2), np.int64),
          np.empty(256), np.empty(256, np.int64), np.empty((64, 2)),
          np.empty((64, 2), np.int64), np.empty((256, 2)), np.empty((256, 2), np.int64),
          s_prv, s_nxt)
    zt = face_tops(lights, view, ea, eb, vs, desk_z, -pl[TOP, 3], top_margin)
    cs, cl, cref = _candidates(pl, lights, view, prv, ea, eb, vs, desk_z, zt, 1e-7)
    first = np.zeros(1, np.int64)
    if len(cl) == 0 and cs[-1] > 0:
        return out[:0]
    for e in range(2, M):
        i = view[e]
        # desk line of face e
        X0[0], X0[1], X0[2] = ea[e, 0], ea[e, 1], desk_z
        D[0], D[1], D[2] = eb[e, 0] - ea[e, 0], eb[e, 1] - ea[e, 1], 0.0
        n = _line(pl, lights, view, prv, nxt, ea, eb, vs, desk_z, DESK, e, 1, X0, D, out,
                  n, i, -1, wk, e, -1, zt[e], cs, cl, cref, first)
        if n < 0:
            return out[:0]
        # ray edge at the start vertex of e (between prv[e] and e)
        L = lights[i]
        D[0], D[1], D[2] = L[0] - ea[e, 0], L[1] - ea[e, 1], L[2] - desk_z
        n = _line(pl, lights, view, prv, nxt, ea, eb, vs, desk_z, prv[e], e, 2, X0, D, out,
                  n, i, -1, wk, e, prv[e], min(zt[e], zt[prv[e]]), cs, cl, cref,
                  first)
        if n < 0:
            return out[:0]
    # lines between faces of different views: the faces g of a later view j that meet
    # the strip of e are among e's candidates for j (the strip's projection meets g's edge)
    for e in range(2, M):
        i = view[e]
        for j in range(i + 1, nv):
            fj = e * nv + j
            for c in range(cs[fj], cs[fj + 1]):
                g = cl[c]
                dx = pl[e, 1] * pl[g, 2] - pl[e, 2] * pl[g, 1]
                dy = pl[e, 2] * pl[g, 0] - pl[e, 0] * pl[g, 2]
                dz = pl[e, 0] * pl[g, 1] - pl[e, 1] * pl[g, 0]
                nd = dx * dx + dy * dy + dz * dz
                if nd < 1e-24:
                    continue
                # the point of both planes nearest the origin
                D[0], D[1], D[2] = dx, dy, dz
                # X0 = ((c_g n_e - c_e n_g) x d) / |d|^2 ... solved for n.x = -c
                ce, cg = -pl[e, 3], -pl[g, 3]
                ux = ce * pl[g, 0] - cg * pl[e, 0]
                uy = ce * pl[g, 1] - cg * pl[e, 1]
                uz = ce * pl[g, 2] - cg * pl[e, 2]
                X0[0] = (uy * dz - uz * dy) / nd
                X0[1] = (uz * dx - ux * dz) / nd
                X0[2] = (ux * dy - uy * dx) / nd
                n = _line(pl, lights, view, prv, nxt, ea, eb, vs, desk_z, e, g, 3, X0, D,
                          out, n, i, j, wk, e, g, min(zt[e], zt[g]), cs, cl, cref,
                          first)
                if n < 0:
                    return out[:0]
    return out[:n]
