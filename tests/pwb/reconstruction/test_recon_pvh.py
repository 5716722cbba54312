"""The polyhedral visual hull built edge by edge (pwb.reconstruction.pvh): the same solid
as manifold3d's cone intersection (up to its 10 nm move of the shadows' vertices),
watertight, and a fall-back where it cannot close.

Shadows: the exact central projections of the organic test objects from the reference
rig's lights, simplified by 0.5 mm and their vertices moved by 20 um Gaussian noise (as the
imaging pipeline's polygons are never exact), or exact (degenerate: several lights' cone
faces through one edge of the mesh).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import MultiPolygon, Polygon

from pwb.reconstruction import pvh_kernels as pk
from pwb.reconstruction import pvh_mesh_kernels as pmk
from pwb.reconstruction import pvh_prune_kernels as ppk
from pwb.reconstruction.hull import _view_solids, intersect_cones, visual_hull
from pwb.reconstruction.polygons import ShadowPolygon
from pwb.reconstruction.projection import mesh_shadow
from pwb.reconstruction.pvh import face_planes, pvh_solid


def _organic(name):
    from twin.objects import ObjectLibrary

    mesh = ObjectLibrary.load(ObjectLibrary.load().dir / "organic").mesh(name).copy()
    mesh.apply_translation([0.01, 0.02, 5e-4])
    return mesh


def _noisy(region, rng, sigma=2e-5):
    def ring(c):
        c = np.asarray(c)[:-1]
        return c + rng.normal(0.0, sigma, c.shape)

    return MultiPolygon([Polygon(ring(g.exterior.coords), [ring(h.coords) for h in g.interiors])
                         for g in getattr(region, "geoms", [region])])


def _shadows(mesh, lights, rng=None):
    regs = [mesh_shadow(mesh.vertices, mesh.faces, L) for L in lights]
    if rng is None:
        return regs
    return [_noisy(r.simplify(5e-4), rng) for r in regs]


def _reference(regs, lights):
    views = [ShadowPolygon(r, k) for k, r in enumerate(regs)]
    cones, holes = _view_solids(views, lights, 0.0, 1.0)
    return intersect_cones(cones, holes=holes)


@pytest.mark.parametrize("name", ["dog", "torus_knot", "letter_a"])
def test_pvh_is_the_cones_intersection(rig, name):
    lights = rig.ceiling.positions
    regs = _shadows(_organic(name), lights, np.random.default_rng(3))
    assert all(r.is_valid for r in regs)
    solid = pvh_solid(regs, list(lights))
    ref = _reference(regs, lights)
    assert solid is not None
    _same(solid, ref)


def _same(solid, ref):
    """The same solid up to the 10 nm move of the vertices (over ~0.1 m^2 of surface)."""
    assert solid.volume() == pytest.approx(ref.volume(), rel=1e-6)
    assert (solid - ref).volume() < 1e-6 * ref.volume()  # the same solid, not just volume
    assert (ref - solid).volume() < 1e-6 * ref.volume()
    assert solid.genus() == ref.genus()


def test_visual_hull_takes_the_pvh(rig):
    lights = rig.ceiling.positions
    regs = _shadows(_organic("hand"), lights, np.random.default_rng(4))
    res = visual_hull([ShadowPolygon(r, k) for k, r in enumerate(regs)], lights)
    assert res.ok and res.method == "pvh" and res.mesh.is_watertight
    assert res.mesh.volume == pytest.approx(_reference(regs, lights).volume(), rel=1e-6)


@pytest.mark.parametrize("name", ["letter_a", "hand"])
def test_exact_shadows_of_a_mesh(rig, name):
    """Degenerate shadows (cone faces of several lights through one edge of the mesh, four
    planes through its corners): the vertices' 10 nm move makes their edges chain."""
    lights = rig.ceiling.positions
    regs = _shadows(_organic(name), lights)
    solid = pvh_solid(regs, list(lights))
    assert solid is not None
    _same(solid, _reference(regs, lights))


def test_a_hull_that_reaches_the_slab_top_falls_back(rig):
    from pwb.config import RECONSTRUCTION

    lights = rig.ceiling.positions
    regs = _shadows(_organic("hand"), lights, np.random.default_rng(5))
    assert pvh_solid(regs, list(lights), height_m=0.02) is None
    cfg = dataclasses.replace(RECONSTRUCTION, max_height_m=0.02)
    res = visual_hull([ShadowPolygon(r, k) for k, r in enumerate(regs)], lights, cfg=cfg)
    assert res.ok and res.method == "cones" and res.mesh.is_watertight
    assert res.mesh.bounds[1, 2] == pytest.approx(0.02)


def test_compiled_kernels_match_their_python(rig):
    """The numba kernels give their own Python (``py_func``) results on a small case."""
    rng = np.random.default_rng(6)
    lights = rig.ceiling.positions[:3]
    regs = []
    for _ in range(3):
        t = np.sort(rng.uniform(0, 2 * np.pi, 9))
        r = 0.1 * (1 + 0.3 * rng.uniform(-1, 1, 9))
        regs.append(MultiPolygon([Polygon(np.c_[r * np.cos(t), r * np.sin(t)])]))
    pl, L, view, prv, nxt, ea, eb, vs = face_planes(regs, list(lights), 0.0, 1.0)
    he = pk.hull_edges(pl, L, view, prv, nxt, ea, eb, vs, 0.0, 0.002)
    assert len(he) > 0
    np.testing.assert_array_equal(
        he, pk.hull_edges.py_func(pl, L, view, prv, nxt, ea, eb, vs, 0.0, 0.002))
    keys, inv = np.unique(he[:, 1:], return_inverse=True)
    pos = pmk.vertex_positions(keys, pl, L, view, nxt, ea, 0.0)
    np.testing.assert_allclose(pos, pmk.vertex_positions.py_func(keys, pl, L, view, nxt, ea,
                                                                0.0), rtol=0, atol=1e-15)
    inv = inv.reshape(-1, 2)
    order = np.argsort(he[:, 0], kind="stable")
    args = (he[order, 0], inv[order, 0].copy(), inv[order, 1].copy(), len(keys), pos, pl)
    tri, hard = pmk.simple_faces(*args)
    tri_py, hard_py = pmk.simple_faces.py_func(*args)
    np.testing.assert_array_equal(tri, tri_py)
    np.testing.assert_array_equal(hard, hard_py)


@pytest.mark.parametrize("name", ["torus_knot", "hand"])
def test_face_tops_change_no_edge(rig, name):
    """Each face's lines and candidates end at its own top (:func:`pk.face_tops`) instead
    of the slab's top: the same half-edges, in the same order, as with every face reaching
    the slab's top (a margin that puts every face top above it)."""
    lights = rig.ceiling.positions
    regs = _shadows(_organic(name), lights, np.random.default_rng(7))
    pl, L, view, prv, nxt, ea, eb, vs = face_planes(regs, list(lights), 0.0, 1.0)
    zt = ppk.face_tops(L, view, ea, eb, vs, 0.0, -pl[pk.TOP, 3], 0.002)
    assert np.all(zt <= -pl[pk.TOP, 3]) and np.median(zt[2:]) < -pl[pk.TOP, 3]
    he = pk.hull_edges(pl, L, view, prv, nxt, ea, eb, vs, 0.0, 0.002)
    np.testing.assert_array_equal(he, pk.hull_edges(pl, L, view, prv, nxt, ea, eb, vs, 0.0,
                                                    10.0))


@pytest.mark.parametrize("name", ["letter_a", "hand"])
def test_bands_and_carried_statuses_change_no_candidate(rig, name, monkeypatch):
    """The candidates found through the bands across the strips (:func:`ppk._band`) are
    those found without them (every block and edge tested), in the same order; each
    reference point's status carried along its ring is its even-odd test's."""
    lights = rig.ceiling.positions
    regs = _shadows(_organic(name), lights, np.random.default_rng(8))
    pl, L, view, prv, nxt, ea, eb, vs = face_planes(regs, list(lights), 0.0, 1.0)
    zt = ppk.face_tops(L, view, ea, eb, vs, 0.0, -pl[pk.TOP, 3], 0.002)
    cs, cl, cref = pk._candidates(pl, L, view, prv, ea, eb, vs, 0.0, zt, 1e-7)

    def no_bands(*a):
        axis, ok, *rest = ppk._bands(*a)
        return (axis, np.zeros_like(ok), *rest)

    monkeypatch.setattr(pk, "_bands", no_bands)
    cs0, cl0, _ = pk._candidates.py_func(pl, L, view, prv, ea, eb, vs, 0.0, zt, 1e-7)
    np.testing.assert_array_equal(cs, cs0)
    np.testing.assert_array_equal(cl, cl0)
    bs, bb = ppk._edge_blocks(ea, eb, vs)
    nv = len(vs) - 1
    for e in range(2, len(pl)):
        for h in range(nv):
            if h != view[e]:
                fh = e * nv + h
                assert tuple(cref[fh, :2]) == (ea[e, 0], ea[e, 1])
                assert (cref[fh, 2] > 0.5) == ppk._inside_blocks(ea[e, 0], ea[e, 1], ea, eb,
                                                                 vs, h, bs, bb)


def test_convex_hull_matches_qhull():
    """face_tops' hulls: Qhull's vertices, counter-clockwise, none collinear."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(9)
    for n in (3, 4, 9, 40, 120):
        for _ in range(20):
            p = rng.normal(size=(n, 2))
            out = np.empty((n, 2))
            k = ppk._convex_hull(p, out)
            ref = p[ConvexHull(p).vertices]
            assert k == len(ref)
            assert set(map(tuple, out[:k])) == set(map(tuple, ref))
            x, y = out[:k, 0], out[:k, 1]
            assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0
    line = np.c_[np.linspace(0, 1, 5), np.linspace(0, 2, 5)]
    assert ppk._convex_hull(line, np.empty((5, 2))) < 3


def test_closed_oriented():
    """The closedness check the hull takes instead of building a Manifold: a closed,
    consistently oriented mesh passes; a missing, flipped or doubled triangle fails."""
    import trimesh

    box = trimesh.creation.box()
    tri = np.asarray(box.faces, np.int64)
    n = len(box.vertices)
    for f in (pmk.closed_oriented, pmk.closed_oriented.py_func):
        assert f(tri, n)
        assert not f(tri[1:], n)
        flipped = tri.copy()
        flipped[0] = flipped[0, ::-1]
        assert not f(flipped, n)
        assert not f(np.concatenate([tri, tri[:1]]), n)
        assert not f(tri, n - 1)  # an index out of range
