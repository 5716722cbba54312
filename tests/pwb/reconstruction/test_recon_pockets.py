"""The hull as a convex polytope minus the shadows' pockets: the same solid as every cone
intersected (cone(P) = cone(conv P) - cone(conv P - P)), on exact shadows."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.reconstruction.hull import _view_solids, intersect_cones
from pwb.reconstruction.pockets import hull_by_pockets, pockets
from pwb.reconstruction.polygons import ShadowPolygon
from pwb.reconstruction.projection import mesh_shadow


def _lib(organic=False):
    from twin.objects import ObjectLibrary

    root = ObjectLibrary.load().dir
    return ObjectLibrary.load(root / "organic") if organic else ObjectLibrary.load()


def _views(mesh, lights):
    return [ShadowPolygon(mesh_shadow(mesh.vertices, mesh.faces, L), k)
            for k, L in enumerate(lights)]


def _solid(mesh):
    import manifold3d as m3

    return m3.Manifold(m3.Mesh64(np.asarray(mesh.vertices, np.float64),
                                 np.asarray(mesh.faces, np.uint64)))


@pytest.mark.parametrize("name, organic", [("cone", False), ("l_block", False),
                                           ("ring", False), ("letter_a", True),
                                           ("figure", True)])
def test_pockets_give_the_cones_intersection(rig, name, organic):
    mesh = _lib(organic).mesh(name).copy()
    mesh.apply_translation([0.03, -0.02, 5e-4])
    lights = rig.ceiling.positions
    views = _views(mesh, lights)
    solid, n = hull_by_pockets([v.region_desk for v in views], list(lights))
    cones, holes = _view_solids(views, lights, 0.0, 1.0)
    ref = intersect_cones(cones, holes=holes)
    assert solid.volume() == pytest.approx(ref.volume(), rel=1e-7)
    assert (solid - ref).volume() < 1e-9 * ref.volume()  # the same solid, not just volume
    assert solid.genus() == ref.genus()
    # a true visual hull: the object lies inside it
    assert (_solid(mesh) - solid).volume() < 1e-6 * mesh.volume
    if name == "cone":
        assert n == 0  # convex shadows: a Qhull polytope, no boolean
    if name == "ring":
        assert n == len(views)  # one hole a view, each a pocket


def test_pocket_is_grown_across_its_lid():
    from shapely.geometry import MultiPolygon, Polygon

    u = Polygon([(0, 0), (0.3, 0), (0.3, 0.2), (0.2, 0.2), (0.2, 0.1), (0.1, 0.1),
                 (0.1, 0.2), (0, 0.2)])  # a U: one pocket, its lid on y = 0.2
    hull, ps = pockets(MultiPolygon([u]))
    assert len(hull) == 4 and len(ps) == 1
    p = Polygon(ps[0])
    assert p.area == pytest.approx(0.1 * 0.1 + 0.1 * 0.01)  # the slot plus the grown strip
    assert p.bounds[3] == pytest.approx(0.21)


@pytest.mark.parametrize("name, organic, method", [("cone", False, "pockets"),
                                                   ("ring", False, "pockets"),
                                                   ("dog", True, "pvh")])
def test_visual_hull_picks_the_cheaper_exact_path(rig, name, organic, method):
    """Near-convex shadows (at most ``max_pockets`` pockets a view) take the polytope minus
    pockets, deeply non-convex ones the polyhedron built edge by edge
    (:mod:`pwb.reconstruction.pvh`); both give a watertight hull."""
    from pwb.reconstruction.hull import visual_hull

    mesh = _lib(organic).mesh(name).copy()
    mesh.apply_translation([0.0, 0.02, 5e-4])
    res = visual_hull(_views(mesh, rig.ceiling.positions), rig.ceiling.positions)
    assert res.ok and res.method == method and res.mesh.is_watertight


def test_inconsistent_shadows_are_refused_with_what_to_do(rig):
    """Shadows whose convex hulls share no point on the desk (a moving object, wrong light
    positions) are refused with the fix, not turned into an empty or broken solid."""
    from shapely.geometry import MultiPolygon, box

    from pwb.errors import PwbError

    lights = list(rig.ceiling.positions[:3])
    regions = [MultiPolygon([box(x, 0.0, x + 0.05, 0.05)]) for x in (-0.3, 0.0, 0.3)]
    with pytest.raises(PwbError, match="recalibrate the lights"):
        hull_by_pockets(regions, lights)


def test_an_off_centre_common_part_still_gives_the_cones_intersection(rig):
    """Where the rings' mean centre lies outside the common part (the interior guess fails),
    the common part's point seeds Qhull: the same solid as the cones' intersection."""
    from shapely.geometry import MultiPolygon, Polygon

    lights = list(rig.ceiling.positions[:3])
    # long thin shadows crossing near one end: their centres' mean lies off the overlap
    rings = [Polygon([(0.0, 0.0), (0.3, 0.0), (0.3, 0.02), (0.0, 0.02)]),
             Polygon([(0.0, 0.0), (0.02, 0.0), (0.02, 0.3), (0.0, 0.3)]),
             Polygon([(0.0, 0.0), (0.03, 0.0), (0.03, 0.03), (0.0, 0.03)])]
    regions = [MultiPolygon([r]) for r in rings]
    solid, n = hull_by_pockets(regions, lights)
    views = [ShadowPolygon(r, k) for k, r in enumerate(regions)]
    cones, holes = _view_solids(views, np.asarray(lights), 0.0, 1.0)
    ref = intersect_cones(cones, holes=holes)
    assert n == 0 and solid.volume() == pytest.approx(ref.volume(), rel=1e-7)
