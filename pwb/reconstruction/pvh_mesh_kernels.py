"""Compiled kernels of the polyhedral visual hull's mesh (:mod:`pwb.reconstruction.pvh`).

Stage: reconstruction, the hull's intersection (issue 15). After
:func:`pwb.reconstruction.pvh_kernels.hull_edges`: the vertices' positions from the three
planes that name each (:func:`pwb.reconstruction.pvh_kernels.key`), and the faces' rings
of half-edges triangulated by ear clipping in their planes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pwb.reconstruction.pvh_kernels import _SH


@njit(cache=True)
def vertex_positions(keys, pl, lights, view, nxt, ea, desk_z):
    """(K, 3) positions of the vertices named by ``keys`` (see :func:`key`)."""
    mask = (1 << _SH) - 1
    out = np.empty((len(keys), 3))
    A = np.empty((3, 3))
    b = np.empty(3)
    for r in range(len(keys)):
        k = keys[r]
        p = np.array([(k >> (2 * _SH)) & mask, (k >> _SH) & mask, k & mask])
        # a vertex of a ring (two adjacent faces): its ray from the light, cut by the third
        done = False
        for u in range(3):
            for w in range(3):
                if u == w or p[u] < 2 or p[w] < 2 or nxt[p[u]] != p[w]:
                    continue
                third = p[3 - u - w]
                vx, vy = ea[p[w], 0], ea[p[w], 1]
                if third == 0:
                    out[r, 0], out[r, 1], out[r, 2] = vx, vy, desk_z
                else:
                    L = lights[view[p[w]]]
                    dx, dy, dz = vx - L[0], vy - L[1], desk_z - L[2]
                    f0 = pl[third, 0] * L[0] + pl[third, 1] * L[1] + pl[third, 2] * L[2] \
                        + pl[third, 3]
                    f1 = pl[third, 0] * dx + pl[third, 1] * dy + pl[third, 2] * dz
                    s = -f0 / f1
                    out[r, 0], out[r, 1], out[r, 2] = L[0] + s * dx, L[1] + s * dy, \
                        L[2] + s * dz
                done = True
                break
            if done:
                break
        if done:
            continue
        for u in range(3):
            A[u, 0], A[u, 1], A[u, 2] = pl[p[u], 0], pl[p[u], 1], pl[p[u], 2]
            b[u] = -pl[p[u], 3]
        out[r] = np.linalg.solve(A, b)
    return out


@njit(cache=True)
def _area(ring, pos, nrm):
    """Twice the signed area of a ring about the normal ``nrm`` (positive: CCW)."""
    a = 0.0
    m = len(ring)
    p0 = pos[ring[0]]
    for r in range(1, m - 1):
        p1, p2 = pos[ring[r]], pos[ring[r + 1]]
        ux, uy, uz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
        wx, wy, wz = p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]
        a += nrm[0] * (uy * wz - uz * wy) + nrm[1] * (uz * wx - ux * wz) \
            + nrm[2] * (ux * wy - uy * wx)
    return a


@njit(cache=True)
def _ear_clip(ring, pos, nrm, tris, nt):
    """Triangulate one simple ring (counter-clockwise about ``nrm``) into ``tris[nt:]`` by
    ear clipping in the face's plane; returns the new count, or -1 when no ear is found."""
    m = len(ring)
    ax = 0 if abs(nrm[0]) < 0.9 else 1
    ux, uy, uz = (0.0, -nrm[2], nrm[1]) if ax == 0 else (nrm[2], 0.0, -nrm[0])
    un = np.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / un, uy / un, uz / un
    vx = nrm[1] * uz - nrm[2] * uy
    vy = nrm[2] * ux - nrm[0] * uz
    vz = nrm[0] * uy - nrm[1] * ux
    x = np.empty(m)
    y = np.empty(m)
    for r in range(m):
        p = pos[ring[r]]
        x[r] = p[0] * ux + p[1] * uy + p[2] * uz
        y[r] = p[0] * vx + p[1] * vy + p[2] * vz
    idx = np.arange(m)
    n = m
    guard = 0
    i = 0
    while n > 3:
        guard += 1
        if guard > 4 * m * m:
            return -1
        a, b, c = idx[(i + n - 1) % n], idx[i % n], idx[(i + 1) % n]
        cr = (x[b] - x[a]) * (y[c] - y[b]) - (y[b] - y[a]) * (x[c] - x[b])
        ear = cr > 0
        if ear:
            for r in range(n):
                q = idx[r]
                if q == a or q == b or q == c:
                    continue
                d1 = (x[b] - x[a]) * (y[q] - y[a]) - (y[b] - y[a]) * (x[q] - x[a])
                d2 = (x[c] - x[b]) * (y[q] - y[b]) - (y[c] - y[b]) * (x[q] - x[b])
                d3 = (x[a] - x[c]) * (y[q] - y[c]) - (y[a] - y[c]) * (x[q] - x[c])
                if d1 >= 0 and d2 >= 0 and d3 >= 0:
                    ear = False
                    break
        if ear:
            tris[nt, 0], tris[nt, 1], tris[nt, 2] = ring[a], ring[b], ring[c]
            nt += 1
            for r in range(i % n, n - 1):
                idx[r] = idx[r + 1]
            n -= 1
            guard = 0
        else:
            i += 1
    tris[nt, 0], tris[nt, 1], tris[nt, 2] = ring[idx[0]], ring[idx[1]], ring[idx[2]]
    return nt + 1


@njit(cache=True)
def simple_faces(face, frm, to, n_vert, pos, pl):
    """Triangulate the faces whose rings are all outer (ear clipping); name the others.

    Parameters
    ----------
    face, frm, to : (K,) int
        Half-edges sorted by face: face plane, from and to vertex index.
    n_vert : int
    pos : (n_vert, 3) float
    pl : (M, 4) float

    Returns
    -------
    tris : (T, 3) int64
    hard : (H, 2) int64
        ``[start, end)`` ranges of the half-edges of the faces left to the caller (a ring
        that is a hole, a ring with no ear found, or half-edges that do not chain).
    """
    K = len(face)
    nxt = np.full(n_vert, -1, np.int64)
    tris = np.empty((K, 3), np.int64)
    hard = np.empty((K, 2), np.int64)
    ring = np.empty(K, np.int64)
    starts = np.empty(K + 1, np.int64)
    seen = np.zeros(K, np.bool_)
    where = np.full(n_vert, -1, np.int64)  # a vertex's half-edge in the current face
    nt = 0
    nh = 0
    s = 0
    while s < K:
        e = s
        while e < K and face[e] == face[s]:
            e += 1
        for r in range(s, e):
            where[frm[r]] = r
        ok = True
        for r in range(s, e):
            if nxt[frm[r]] != -1:
                ok = False
            nxt[frm[r]] = to[r]
        # walk the rings: ring[starts[k]:starts[k + 1]]
        m = 0
        nr = 0
        if ok:
            for r in range(s, e):
                seen[r - s] = False
            for r in range(s, e):
                if seen[r - s]:
                    continue
                starts[nr] = m
                nr += 1
                v = frm[r]
                cnt = 0
                while True:
                    ring[m] = v
                    m += 1
                    cnt += 1
                    v = nxt[v]
                    if v == frm[r] or v == -1 or cnt > e - s:
                        break
                if v != frm[r]:
                    ok = False
                    break
                for w in range(starts[nr - 1], m):  # mark the ring's half-edges
                    seen[where[ring[w]] - s] = True
            ok = ok and m == e - s
        if ok:
            starts[nr] = m
            nrm = pl[face[s], :3]
            for k in range(nr):  # a hole (clockwise ring) leaves the face to the caller
                if _area(ring[starts[k]:starts[k + 1]], pos, nrm) <= 0:
                    ok = False
        if ok:
            nt0 = nt
            for k in range(nr):
                got = _ear_clip(ring[starts[k]:starts[k + 1]], pos, nrm, tris, nt)
                if got < 0:
                    ok = False
                    break
                nt = got
            if not ok:
                nt = nt0
        if not ok:
            hard[nh, 0], hard[nh, 1] = s, e
            nh += 1
        for r in range(s, e):
            nxt[frm[r]] = -1
        s = e
    return tris[:nt], hard[:nh]


@njit(cache=True)
def closed_oriented(tri, n_vert):
    """Whether a triangle mesh is closed and consistently oriented: every directed edge
    ``a -> b`` of its triangles appears once, and ``b -> a`` once (each edge between
    exactly two triangles that run it opposite ways), all indices in ``[0, n_vert)``.

    Parameters
    ----------
    tri : (T, 3) int
    n_vert : int
    """
    T = tri.shape[0]
    if T == 0:
        return False
    start = np.zeros(n_vert + 1, np.int64)
    for t in range(T):
        for c in range(3):
            a = tri[t, c]
            if a < 0 or a >= n_vert:
                return False
            start[a + 1] += 1
    for v in range(n_vert):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    dst = np.empty(3 * T, np.int64)
    for t in range(T):
        for c in range(3):
            a, b = tri[t, c], tri[t, (c + 1) % 3]
            dst[fill[a]] = b
            fill[a] += 1
    for a in range(n_vert):
        for r in range(start[a], start[a + 1]):
            b = dst[r]
            if b == a:
                return False
            same = 0
            for w in range(start[a], start[a + 1]):
                if dst[w] == b:
                    same += 1
            back = 0
            for w in range(start[b], start[b + 1]):
                if dst[w] == a:
                    back += 1
            if same != 1 or back != 1:
                return False
    return True
