"""View cones: exact sections, holes subtracted, camera silhouette cones."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from pwb.reconstruction.cones import camera_cone, light_cone
from pwb.rig import look_at_T_world_cam


def _frustum_volume(a_bottom, a_top, h):
    return h / 3 * (a_bottom + a_top + np.sqrt(a_bottom * a_top))


def test_light_cone_is_the_exact_frustum():
    sq = Polygon([(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)])
    L = np.array([0.3, -0.2, 2.0])
    cone = light_cone(sq, L, height_m=1.0)
    s = 1 - 1.0 / 2.0
    assert cone.volume() == pytest.approx(_frustum_volume(0.04, 0.04 * s * s, 1.0), rel=1e-6)
    # the top section is the square scaled about the light's foot
    lo, hi = np.asarray(cone.bounding_box()[:3]), np.asarray(cone.bounding_box()[3:])
    assert hi[2] == pytest.approx(1.0) and lo[2] == pytest.approx(0.0)
    top = cone.trim_by_plane((0, 0, 1), 0.999999).bounding_box()
    assert top[0] == pytest.approx(L[0] + (-0.1 - L[0]) * s, abs=1e-5)


def test_points_on_the_rays_are_inside():
    tri = Polygon([(0, 0), (0.2, 0), (0.1, 0.15)])
    L = np.array([-0.5, 0.4, 1.8])
    cone = light_cone(tri, L, height_m=1.0)
    c = np.array([0.1, 0.05, 0.0])  # inside the triangle
    for t in (0.1, 0.4, 0.5):
        p = c + t * (L - c)
        probe = cone.__class__.cube((1e-4, 1e-4, 1e-4), True).translate(tuple(p))
        assert (cone ^ probe).volume() == pytest.approx(1e-12, rel=1e-3)


def test_hole_cone_is_subtracted():
    outer = [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)]
    hole = [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05)]
    L = np.array([0.0, 0.0, 2.0])
    full = light_cone(Polygon(outer), L, height_m=1.0)
    holed = light_cone(Polygon(outer, [hole]), L, height_m=1.0)
    inner = light_cone(Polygon(hole), L, height_m=1.0)
    assert holed.volume() == pytest.approx(full.volume() - inner.volume(), rel=1e-6)
    assert holed.genus() == 1


def test_camera_cone_contains_what_projects_inside(rig):
    model = rig.side_camera.model()
    # a silhouette: the image of a box around (0, 0, 0.1)
    corners = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05)
                        for z in (0.0, 0.2)])
    uv = model.project(corners)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    ring_img = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    K = model.K
    ring_norm = (ring_img - K[:2, 2]) / np.diag(K)[:2]
    cone = camera_cone([ring_norm], model.T_world_cam)
    assert cone.volume() > 0
    for p in corners * 0.99 + np.array([0, 0, 0.001]):
        probe = cone.__class__.cube((1e-4, 1e-4, 1e-4), True).translate(tuple(p))
        assert (cone ^ probe).volume() > 0.99e-12
    far = cone.__class__.cube((1e-3,) * 3, True).translate((0.0, 0.5, 0.1))
    assert (cone ^ far).volume() == 0


def test_look_at_is_a_proper_rotation(rig):
    T = look_at_T_world_cam(rig.side_camera.position, rig.side_camera.target, rig.side_camera.up)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_light_pyramid_is_the_whole_cone_to_the_light():
    from pwb.reconstruction.cones import light_pyramid

    sq = np.array([(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)])
    L = np.array([0.3, -0.2, 2.0])
    pyr = light_pyramid(sq, L)
    assert pyr.volume() == pytest.approx(0.04 * 2.0 / 3, rel=1e-9)
    assert pyr.num_tri() == 2 * 4 - 2
    # cut at the slab's top it is the frustum light_cone builds (whose extrusion is good
    # to about 1e-7)
    cut = pyr.trim_by_plane((0, 0, -1), -1.0)
    assert cut.volume() == pytest.approx(_frustum_volume(0.04, 0.01, 1.0), rel=1e-9)
    assert cut.volume() == pytest.approx(light_cone(Polygon(sq), L, height_m=1.0).volume(),
                                         rel=1e-6)
    # reaching below the desk, its base is the square scaled on the light's rays
    deep = light_pyramid(sq, L, below_m=0.5)
    assert deep.bounding_box()[2] == pytest.approx(-0.5)
    assert deep.volume() == pytest.approx(0.04 * (2.5 / 2.0) ** 2 * 2.5 / 3, rel=1e-9)
    with pytest.raises(ValueError, match="3 or more"):
        light_pyramid(sq[:2], L)
