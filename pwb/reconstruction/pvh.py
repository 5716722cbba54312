"""The visual hull as a polyhedron built edge by edge (no general boolean).

Stage: reconstruction, the hull's intersection (called by :mod:`pwb.reconstruction.hull`
before its manifold3d booleans; issue 15). Every face of the hull lies in the desk plane or
in a face plane of one light's cone (through the light and one edge of a shadow ring), so
every edge of the hull lies on one of three kinds of line: a ring edge on the desk, a ray
from a light through a ring vertex, or the meet of two faces of different lights' cones.
Each such line is clipped to where it is an edge of the hull (inside its own faces' strips,
above the desk, and inside every other cone: 1-D intervals from where the line crosses the
other cones' face planes, an even-odd test at the start), the edge-based polyhedral visual
hull of Franco and Boyer (EPVH) with the shadows on one plane. A vertex is the meet of three
planes and is named by their ids (:func:`pwb.reconstruction.pvh_kernels.key`): the faces
around it name it alike, so the edges chain into each face's rings without any matching of
coordinates, and its position is computed once from its planes.

The faces are triangulated (ear clipping in the kernel; manifold3d's triangulation for a
face with holes) and the mesh handed to manifold3d as a Manifold: its constructor checks
that the mesh is closed and 2-manifold. The shadows' vertices are first moved by up to
:data:`JITTER_M` (10 nm), which breaks the degeneracies of exact shadows (the floor's, the
rig design's): the hull is that of shadows within 10 nm of the given ones. When anything
is still not as the kernel assumes (an edge that ends on the slab's top, a degenerate
line, a face whose edges do not chain), :func:`pvh_solid` returns None and the caller
intersects the cones with manifold3d's booleans instead.

Cost (seven views of an organic object, 30-55 vertices a view: ~350 face planes, ~2,700
lines that reach the clipping): ~7 ms on one core, against 35-60 ms for manifold3d's
booleans; what makes it fast is that a line on a face is clipped only against the ring
edges of each other view that meet the projection of that face's strip (desk to
:func:`top_bound`) into that view, found once per face and view
(:func:`pwb.reconstruction.pvh_kernels.hull_edges`; only the edges within a band across
the lights' baseline are tested, and the strips' reference statuses are carried along the
rings), and each face only up to its own top
(:func:`pwb.reconstruction.pvh_prune_kernels.face_tops`: where its strip leaves another
view's section's box or convex hull). The torus knot (~620 face planes, ~9,500 lines):
~10 ms before the bands, the carried statuses and the hulls' tops, ~8.6 ms with them
(one core, the same half-edges); see the measurements in :mod:`pwb.reconstruction.hull`.
:func:`pvh_mesh` gives the triangles; the hull checks them closed and oriented itself,
:func:`pvh_solid` hands them to manifold3d.
"""

from __future__ import annotations

import numpy as np

from pwb.reconstruction.cones import _m3, check_light_above
from pwb.reconstruction.polygons import region_rings
from pwb.reconstruction.pvh_kernels import hull_edges
from pwb.reconstruction.pvh_mesh_kernels import closed_oriented, simple_faces, vertex_positions

#: A ring vertex whose edges turn by less than this (rad) is dropped (its two faces would
#: be one plane; the boundary moves by at most this times the edges' length).
STRAIGHT_RAD = 1e-9


def _ring_links(sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Previous and next vertex of each vertex of rings stored one after another."""
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    end = start + np.repeat(sizes, sizes)
    i = np.arange(int(sizes.sum()))
    return np.where(i == start, end - 1, i - 1), np.where(i == end - 1, start, i + 1)


def _no_straight_vertices(pts: np.ndarray, sizes: np.ndarray):
    """Rings stored one after another ((N, 2) points, ring sizes) without repeated points
    and vertices where a ring runs straight on."""
    while True:
        prv, nxt = _ring_links(sizes)
        d_in, d_out = pts - pts[prv], pts[nxt] - pts
        cr = np.abs(d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0])
        lens = np.hypot(*d_in.T) * np.hypot(*d_out.T)
        bad = (cr <= STRAIGHT_RAD * lens) & (np.einsum("ij,ij->i", d_in, d_out) >= 0)
        bad |= lens == 0
        bad &= ~bad[prv]  # never two neighbours at once
        bad &= np.repeat(sizes > 3, sizes)
        if not bad.any():
            return pts, sizes, prv, nxt
        ring_of = np.repeat(np.arange(len(sizes)), sizes)
        sizes = sizes - np.bincount(ring_of[bad], minlength=len(sizes))
        pts = pts[~bad]


#: Every ring vertex is moved by up to this much (m; uniform, seeded: the same shadows give
#: the same hull). Exact shadows of a mesh are degenerate (several lights' cone faces pass
#: through one edge of the mesh, four planes meet at its corners); moved apart by far more
#: than the arithmetic's rounding and far less than a pixel (~1 mm), their edges chain.
JITTER_M = 1e-8

#: The slab's top plane is put this far (m) above :func:`top_bound` (when that is lower
#: than the slab's top): no hull edge ends on it, and the faces' strips stay short.
TOP_MARGIN_M = 0.002


def top_bound(regions: list, lights: list, desk_z: float) -> float:
    """A height (m) the hull cannot pass: above it the boxes of the cones' horizontal
    sections (each shadow's box scaled about its light's foot) no longer all overlap."""
    b = np.array([r.bounds for r in regions])  # (V, 4): x0, y0, x1, y1
    L = np.asarray(lights, float)
    depth = L[:, 2] - desk_z
    zb = np.inf
    for ax in (0, 1):
        lo, hi = b[:, ax], b[:, ax + 2]
        # section bound at height z: L + (bound - L) * (L_z - z) / depth, linear in z
        lo0, lo1 = L[:, ax] + (lo - L[:, ax]) * L[:, 2] / depth, -(lo - L[:, ax]) / depth
        hi0, hi1 = L[:, ax] + (hi - L[:, ax]) * L[:, 2] / depth, -(hi - L[:, ax]) / depth
        a = lo0[:, None] - hi0[None, :]  # lo_h(z) - hi_g(z) <= 0 for every pair
        s = lo1[:, None] - hi1[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = np.where(s > 0, -a / s, np.inf)
        zb = min(zb, float(lim.min()))
    return zb


def face_planes(regions: list, lights: list, desk_z: float, height_m: float):
    """The hull's candidate planes and their rings' topology (see
    :func:`pwb.reconstruction.pvh_kernels.hull_edges` for the arrays)."""
    rings, ring_view = [], []
    for h, (region, L) in enumerate(zip(regions, lights, strict=True)):
        check_light_above(np.asarray(L, float), desk_z=desk_z, height_m=height_m)
        for ext, holes in region_rings(region):
            rings.extend([ext, *holes])
            ring_view.extend([h] * (1 + len(holes)))
    sizes = np.array([len(r) for r in rings])
    pts, sizes, prv, nxt = _no_straight_vertices(np.concatenate(rings).astype(float), sizes)
    view = np.repeat(np.asarray(ring_view, np.int64), sizes)
    pts = pts + np.random.default_rng(0).uniform(-JITTER_M, JITTER_M, pts.shape)
    Lv = np.asarray(lights, float)[view]
    a, b = pts, pts[nxt]
    A = np.column_stack([a, np.full(len(a), desk_z)]) - Lv
    B = np.column_stack([b, np.full(len(a), desk_z)]) - Lv
    nn = np.cross(A, B)
    nn /= np.linalg.norm(nn, axis=1, keepdims=True)
    pl = np.concatenate([[[0.0, 0.0, -1.0, desk_z], [0.0, 0.0, 1.0, 0.0]],
                         np.column_stack([nn, -np.einsum("ij,ij->i", nn, Lv)])])
    pl[1, 3] = -min(desk_z + height_m, top_bound(regions, lights, desk_z) + TOP_MARGIN_M)
    view = np.concatenate([[-1, -1], view])
    prv = np.concatenate([[0, 1], prv + 2])
    nxt = np.concatenate([[0, 1], nxt + 2])
    ea = np.concatenate([np.zeros((2, 2)), a])
    eb = np.concatenate([np.zeros((2, 2)), b])
    vs = np.searchsorted(view[2:], np.arange(len(regions) + 1)) + 2
    return (np.ascontiguousarray(pl), np.ascontiguousarray(lights, dtype=float),
            view.astype(np.int64), prv.astype(np.int64), nxt.astype(np.int64),
            np.ascontiguousarray(ea), np.ascontiguousarray(eb), vs.astype(np.int64))


def _rings(half_edges: np.ndarray):
    """Chain one face's half-edges (rows from key, to key) into rings of keys, or None
    when they do not chain (a key starting two edges, or an open chain)."""
    nxt = {}
    for a, b in half_edges:
        if a in nxt:
            return None
        nxt[a] = b
    rings = []
    while nxt:
        start, cur = next(iter(nxt.items()))
        ring = [start]
        del nxt[start]
        while cur != start:
            ring.append(cur)
            cur = nxt.pop(cur, None)
            if cur is None:
                return None
        rings.append(ring)
    return rings


def pvh_mesh(regions: list, lights: list, *, desk_z: float = 0.0, height_m: float = 1.0):
    """The exact visual hull's triangles (see the header), or None where the kernel cannot
    build them (the caller falls back to the booleans).

    Parameters
    ----------
    regions : list of shapely (Multi)Polygon
        Shadow regions on the desk (world metres), one per view.
    lights : list of (3,) float
        The light of each region.

    Returns
    -------
    (pos, tri) or None
        ``pos`` (K, 3) float64 world metres, ``tri`` (T, 3) uint64 outward-facing triangles
        (not yet checked closed: :func:`pvh_solid` hands them to manifold3d, which checks,
        :func:`pwb.reconstruction.pvh_mesh_kernels.closed_oriented` checks them alone).
    """
    pl, L, view, prv, nxt, ea, eb, vs = face_planes(regions, lights, desk_z, height_m)
    he = hull_edges(pl, L, view, prv, nxt, ea, eb, vs, float(desk_z), TOP_MARGIN_M)
    if len(he) == 0:
        return None
    keys, inv = np.unique(he[:, 1:], return_inverse=True)
    inv = inv.reshape(-1, 2)
    pos = vertex_positions(keys, pl, L, view, nxt, ea, float(desk_z))
    order = np.argsort(he[:, 0], kind="stable")
    he, inv = he[order], inv[order]
    tri, hard = simple_faces(he[:, 0], inv[:, 0].copy(), inv[:, 1].copy(), len(keys), pos, pl)
    tris = [tri]
    for s, e in hard:
        f = he[s, 0]
        rings = _rings(inv[s:e].tolist())
        if rings is None:
            return None
        nrm = pl[f, :3]
        u = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(nrm, u)
        flat = [np.column_stack([pos[r] @ u, pos[r] @ v]) for r in rings]
        ids = np.concatenate([np.asarray(r) for r in rings])
        t = np.asarray(_m3().triangulate(flat), np.int64)
        if len(t) == 0:
            return None
        tris.append(ids[t])
    return np.ascontiguousarray(pos), np.ascontiguousarray(np.concatenate(tris).astype(np.uint64))


def manifold_of(pos: np.ndarray, tri: np.ndarray):
    """The triangles of :func:`pvh_mesh` as a manifold3d Manifold, or None where manifold3d
    finds them not closed and 2-manifold (or empty)."""
    m3 = _m3()
    solid = m3.Manifold(m3.Mesh64(pos, tri))
    if solid.status() != m3.Error.NoError or solid.is_empty():
        return None
    return solid


def pvh_solid(regions: list, lights: list, *, desk_z: float = 0.0, height_m: float = 1.0):
    """The exact visual hull of desk shadows from point lights, or None (see the header).

    Parameters
    ----------
    regions : list of shapely (Multi)Polygon
        Shadow regions on the desk (world metres), one per view.
    lights : list of (3,) float
        The light of each region.

    Returns
    -------
    manifold3d.Manifold or None
    """
    got = pvh_mesh(regions, lights, desk_z=desk_z, height_m=height_m)
    return None if got is None else manifold_of(*got)


def warm_up() -> float:
    """Compile (or load from numba's cache) the hull kernels on a small case; returns the
    seconds taken (``scripts/setup.sh`` runs it, so that a first capture does not pay the
    compilation, through :func:`pwb.reconstruction.jit.warm_up`)."""
    import time

    from shapely.geometry import MultiPolygon, Polygon

    t0 = time.perf_counter()
    t = np.linspace(0.0, 2 * np.pi, 7, endpoint=False)
    ring = np.c_[0.05 * np.cos(t), 0.04 * np.sin(t)]
    lights = [np.array([np.cos(a), np.sin(a), 2.0]) for a in (0.0, 2.1, 4.2)]
    regs = [MultiPolygon([Polygon(ring * (1 + 0.1 * k))]) for k in range(3)]
    pos, tri = pvh_mesh(regs, lights)
    closed_oriented(tri, len(pos))
    manifold_of(pos, tri)
    return time.perf_counter() - t0


__all__ = ["pvh_solid", "pvh_mesh", "manifold_of", "face_planes", "warm_up"]
