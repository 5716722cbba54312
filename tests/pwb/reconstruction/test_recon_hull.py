"""The hull: exact cones intersected; re-projected from each light it gives its shadow back."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.reconstruction.hull import visual_hull
from pwb.reconstruction.polygons import ShadowPolygon
from pwb.reconstruction.projection import mesh_shadow, project_to_desk


@pytest.fixture(scope="module")
def lib():
    from twin.objects import ObjectLibrary

    return ObjectLibrary.load()


def _views(mesh, lights):
    return [ShadowPolygon(mesh_shadow(mesh.vertices, mesh.faces, L), k)
            for k, L in enumerate(lights)]


def test_projection_formula():
    L = np.array([0.0, 0.0, 2.0])
    q = project_to_desk(np.array([[0.1, 0.0, 1.0]]), L)
    assert np.allclose(q, [[0.2, 0.0]])


@pytest.mark.parametrize("name", ["box", "pyramid", "ring"])
def test_hull_contains_object_and_reprojects_to_its_shadows(rig, lib, name):
    from pwb.reconstruction.cones import _m3

    mesh = lib.mesh(name).copy()
    mesh.apply_translation([0.05, -0.03, 0.0])
    lights = rig.ceiling.positions
    views = _views(mesh, lights)
    res = visual_hull(views, lights)
    assert res.ok and res.mesh.is_watertight and res.mesh.is_winding_consistent
    assert res.views_used == tuple(range(len(lights)))
    m3 = _m3()
    obj = m3.Manifold(m3.Mesh(np.asarray(mesh.vertices, np.float32),
                              np.asarray(mesh.faces, np.uint32)))
    hull = m3.Manifold(m3.Mesh(np.asarray(res.mesh.vertices, np.float32),
                               np.asarray(res.mesh.faces, np.uint32)))
    # the object lies inside its visual hull
    assert (obj - hull).volume() < 1e-6 * obj.volume()
    for v in views:
        back = mesh_shadow(res.mesh.vertices, res.mesh.faces, lights[v.light])
        iou = back.intersection(v.region_desk).area / back.union(v.region_desk).area
        assert iou > 0.999, f"light {v.light}: IoU {iou}"
    if name == "ring":  # the hole is empty up to the ring's top (a lid of blind spot above)
        probe = m3.Manifold.cylinder(0.02, 0.01, 0.01, 24).translate((0.05, -0.03, 0.0))
        assert (hull ^ probe).volume() < 1e-9


def test_too_few_views_refused_with_reason(rig, lib):
    mesh = lib.mesh("box")
    lights = rig.ceiling.positions
    views = _views(mesh, lights)
    from dataclasses import replace

    views = [v if v.light < 2 else replace(v, flags=("cut_by_desk_edge",)) for v in views]
    res = visual_hull(views, lights)
    assert not res.ok and res.mesh is None
    assert "only 2 usable views" in res.reason and "cut_by_desk_edge" in res.reason
    assert "towards the desk centre" in res.reason


def test_an_empty_desk_is_refused_with_what_to_do(rig):
    from shapely.geometry import MultiPolygon

    views = [ShadowPolygon(MultiPolygon(), k, ("empty",)) for k in range(7)]
    res = visual_hull(views, rig.ceiling.positions)
    assert not res.ok and "place an object on the desk" in res.reason


def test_flagged_views_are_dropped(rig, lib):
    from dataclasses import replace

    mesh = lib.mesh("box")
    lights = rig.ceiling.positions
    views = [replace(v, flags=("dark",)) if v.light == 3 else v for v in _views(mesh, lights)]
    res = visual_hull(views, lights)
    assert res.ok and 3 not in res.views_used and res.dropped == {3: ("dark",)}


@pytest.mark.parametrize("name", ["ring", "l_block"])
def test_pyramids_and_holes_give_the_slab_cut_cones_intersection(rig, lib, name):
    """The hull's pyramids (holes subtracted after the intersection) are the same solid as
    the intersection of the slab-cut cones with their holes: cap(O - H) = cap(O) - cup(H)."""
    from pwb.config import RECONSTRUCTION
    from pwb.reconstruction.cones import light_cone
    from pwb.reconstruction.hull import intersect_cones

    mesh = lib.mesh(name).copy()
    mesh.apply_translation([-0.04, 0.02, 0.0])
    lights = rig.ceiling.positions
    views = _views(mesh, lights)
    res = visual_hull(views, lights)
    h = RECONSTRUCTION.max_height_m
    ref = intersect_cones([light_cone(v.region_desk, lights[v.light], height_m=h)
                           for v in views], height_m=h)
    assert res.ok and res.mesh.is_watertight
    assert res.mesh.volume == pytest.approx(ref.volume(), rel=1e-6)
    assert res.mesh.euler_number == 2 - 2 * ref.genus()


def test_separate_shadows_take_the_cone_path(rig, lib):
    """Two objects far apart cast two shadows per light: each view's cone is built whole
    (several polygons), and the hull has two watertight parts."""
    import trimesh

    a = lib.mesh("box").copy()
    a.apply_translation([-0.12, 0.0, 0.0])
    b = lib.mesh("box").copy()
    b.apply_translation([0.12, 0.0, 0.0])
    both = trimesh.util.concatenate([a, b])
    lights = rig.ceiling.positions
    views = _views(both, lights)
    assert all(len(v.region_desk.geoms) == 2 for v in views)
    res = visual_hull(views, lights)
    assert res.ok and res.mesh.is_watertight
    parts = res.mesh.split(only_watertight=True)
    assert len(parts) == 2
    assert sum(p.volume for p in parts) >= a.volume + b.volume - 1e-9
