"""The arm's axis from its outline: edges of a rendered cylinder -> a plane holding its axis."""

from __future__ import annotations

import numpy as np

from pwb.pointing.arm_axis import axis_plane, edge_points, plane_through
from pwb.pointing.projection import camera_rays


def _cylinder_change(model, a, b, radius, supersample=4):
    """(H, W) float32 coverage of a cylinder's image (box-filtered, like a render)."""
    import cv2

    s = supersample
    t = np.linspace(0, 1, 400)
    phi = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    e = (b - a) / np.linalg.norm(b - a)
    u = np.cross(e, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(e, u)
    pts = (a + t[:, None, None] * (b - a)
           + radius * (np.cos(phi)[None, :, None] * u + np.sin(phi)[None, :, None] * v))
    uv = model.project(pts.reshape(-1, 3))
    big = np.zeros((model.height * s, model.width * s), np.uint8)
    hull = cv2.convexHull(np.round((uv + 0.5) * s - 0.5).astype(np.int32))
    cv2.fillConvexPoly(big, hull, 1)
    return cv2.resize(big.astype(np.float32), (model.width, model.height),
                      interpolation=cv2.INTER_AREA)


def test_axis_plane_holds_the_axis_of_a_cylinder(rig):
    side = rig.side_camera.model()
    a, b = np.array([0.0, -0.45, 0.38]), np.array([0.1, -0.15, 0.30])
    change = _cylinder_change(side, a, b, 0.045)
    mid_img = side.project(np.stack([0.6 * a + 0.4 * b, 0.4 * a + 0.6 * b]))
    edges = edge_points(change, mid_img[0], mid_img[1] - mid_img[0], 0.5, t_range=(-10, 10))
    assert edges is not None
    left, right, d = edges
    assert len(left) >= 10 and abs(np.linalg.norm(d) - 1) < 1e-9
    c = side.center_world
    rays = camera_rays(side, np.vstack([left, right, mid_img[:1]]))
    k = len(left)
    n = axis_plane(c, rays[:k], rays[k:2 * k], rays[-1])
    # both ends of the axis lie in the plane (a few tenths of a millimetre)
    assert abs(n @ (a - c)) < 1e-3 and abs(n @ (b - c)) < 1e-3
    # the outline's own planes do not: they are tangent, a radius away
    n_left = plane_through(c, rays[:k])
    assert abs(n_left @ (0.5 * (a + b) - c)) > 0.03


def test_edge_points_reports_no_limb():
    change = np.zeros((240, 320), np.float32)
    assert edge_points(change, np.array([100.0, 100.0]), np.array([1.0, 0.0]), 0.5,
                       t_range=(0, 10)) is None


def test_local_direction_is_the_silhouettes_axis_near_a_point():
    """A bent arm's upper arm in the side view: its direction at the crossing from the
    silhouette's moments (pwb.pointing.side_view.local_direction), whatever the direction
    to the fingertip."""
    import cv2

    from pwb.pointing.side_view import local_direction

    img = np.zeros((120, 160), np.float32)
    a = np.radians(70.0)
    d = np.array([np.cos(a), np.sin(a)])
    p0, p1 = np.array([60.0, 10.0]), np.array([60.0, 10.0]) + 90 * d
    cv2.line(img, tuple(int(v) for v in p0), tuple(int(v) for v in p1), 1.0, thickness=14)
    got = local_direction(img, p0 + 40 * d, 0.5, 24.0)
    assert got is not None and abs(abs(float(got @ d)) - 1.0) < 1e-3
    # a round blob has no axis; an empty window none either
    disk = np.zeros_like(img)
    cv2.circle(disk, (80, 60), 20, 1.0, thickness=-1)
    assert local_direction(disk, np.array([80.0, 60.0]), 0.5, 15.0) is None
    assert local_direction(img, np.array([150.0, 110.0]), 0.5, 5.0) is None
