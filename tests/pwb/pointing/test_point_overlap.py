"""Two users in one side view: an upper arm's edge that is the other arm's, mended
(pwb.pointing.overlap). Synthetic cylinders drawn through the calibrated side camera's
model (no render: geometry only, milliseconds)."""

from __future__ import annotations

import numpy as np

from pwb.config import POINTING
from pwb.pointing.arm_axis import edge_points
from pwb.pointing.observations import SideArm
from pwb.pointing.overlap import arm_radius, image_half_width, mend_edges
from pwb.pointing.side_view import first_crossing
from pwb.pointing.triangulation import light_lines, shadow_of
from tests.pwb.pointing.test_point_arm_axis import _cylinder_change


def _tangent_edges(L, p, u, r, n=12):
    """The two lines where the light's tangent planes of the cylinder (axis ``p + s u``,
    radius ``r``) cut the glass z = 0: (n, 3) points each."""
    u = u / np.linalg.norm(u)
    w = p - L
    foot = L + w - (w @ u) * u  # the axis' point nearest the light
    e = foot - L
    D = np.linalg.norm(e)
    e /= D
    m = np.cross(u, e)
    a = np.arcsin(r / D)
    out = []
    for sgn in (1.0, -1.0):
        g = np.cos(a) * e + sgn * np.sin(a) * m  # in the tangent plane, with u
        pts = []
        for s in np.linspace(-0.1, 0.1, n):
            q = L + s * u
            b = -q[2] / g[2]
            pts.append(q + b * g)
        out.append(np.array(pts))
    return out


def test_arm_radius_is_the_axis_distance_to_the_lights_tangent_planes():
    L = np.array([0.0, -1.0, 2.0])
    p, u = np.array([0.1, -0.6, 0.42]), np.array([0.2, 1.0, -0.3])
    left, right = _tangent_edges(L, p, u, 0.045)
    assert np.allclose(left[:, 2], 0) and np.allclose(right[:, 2], 0)
    for s in (-0.1, 0.0, 0.15):  # any point of the axis
        assert abs(arm_radius(L, left, right, p + s * u / np.linalg.norm(u)) - 0.045) < 1e-6
    assert arm_radius(L, left[:2], right, p) is None


def test_image_half_width_is_half_a_cylinders_outline_width(rig):
    side = rig.side_camera.model()
    a, b = np.array([-0.25, -0.75, 0.42]), np.array([-0.2, -0.45, 0.36])
    change = _cylinder_change(side, a, b, 0.045)
    mid = side.project(np.stack([0.6 * a + 0.4 * b, 0.4 * a + 0.6 * b]))
    left, right, _ = edge_points(change, mid[0], mid[1] - mid[0], 0.5, t_range=(-5, 5))
    width = float(np.median(np.linalg.norm(left - right, axis=1)))
    half = image_half_width(side, 0.5 * (a + b), 0.045)
    assert abs(2 * half - width) < 0.05 * width


def _side_arm(side, light, a, b, radius):
    """A cylinder's SideArm as look_along finds it: the crossing of the light's ray
    through the shadow of its axis' middle, and its edges there."""
    change = _cylinder_change(side, a, b, radius)
    mid = 0.5 * (a + b)
    origin = shadow_of(mid[None], light)[0]
    tip = shadow_of(b[None], light)[0]
    lines = light_lines(origin, tip, light, side)
    idx = first_crossing(change, lines.origin_img, 0.5)
    t = float(np.interp(idx, np.arange(len(lines.t)), lines.t))
    crossing_img = side.project(lines.origin_point(t)[None])[0]
    tip_img = side.project(b[None])[0]
    left, right, d = edge_points(change, crossing_img, tip_img - crossing_img, 0.5,
                                 t_range=(-3, 25))
    sa = SideArm(crossing_img, tip_img, t, crossing_img, left, right, d)
    return sa, lines, mid


def test_edges_taken_over_by_the_other_arm_are_refitted(rig):
    side = rig.side_camera.model()
    light = rig.ceiling.positions[rig.ceiling.gesture_light]
    a, b = np.array([-0.25, -0.75, 0.42]), np.array([-0.2, -0.35, 0.34])
    sa, lines, mid = _side_arm(side, light, a, b, 0.045)
    half = image_half_width(side, mid, 0.045)
    nrm = (sa.axis_right_img - sa.axis_left_img) / np.linalg.norm(
        sa.axis_right_img - sa.axis_left_img, axis=1)[:, None]
    others = sa.axis_right_img + 30.0 * nrm  # the other arm lies beyond the right edge
    # consistent edges: left as they are
    assert mend_edges(sa, others, half, lines, side, params=POINTING) is sa
    k = len(sa.axis_left_img)
    # the right edge ran on into the other arm on the first third of the profiles
    # (8 px beyond the outline) and stopped at its spotlight shadow on the last third
    # (5 px short): the midline is refitted, the crossing moved back onto the axis
    right = sa.axis_right_img.copy()
    right[: k // 3] += 8.0 * nrm[: k // 3]
    right[-(k // 3):] -= 5.0 * nrm[-(k // 3):]
    wrong = SideArm(sa.origin_img, sa.tip_img, sa.crossing_t + 0.03,
                    sa.crossing_img + 3.0 * nrm[0], sa.axis_left_img, right,
                    sa.axis_dir_img)
    fixed = mend_edges(wrong, others, half, lines, side, params=POINTING)
    assert fixed is not wrong
    assert np.allclose(fixed.axis_left_img, sa.axis_left_img)  # on the outline: kept
    assert _line_dist(fixed.axis_right_img, sa.axis_right_img) < 0.5
    angle = np.degrees(np.arccos(min(1.0, abs(float(fixed.axis_dir_img @ sa.axis_dir_img)))))
    assert angle < 1.0
    # the crossing within 5 mm of the clean edges' one along the light's ray (the
    # clean midline is the edges' own: a few tenths of a pixel from the refitted one)
    assert np.linalg.norm(lines.origin_point(fixed.crossing_t)
                          - lines.origin_point(sa.crossing_t)) < 0.005
    # the other arm on the left, the left edge cut short everywhere (its shadow): the
    # right edge's candidates win, the left edge is rebuilt from them
    short = SideArm(sa.origin_img, sa.tip_img, sa.crossing_t, sa.crossing_img,
                    sa.axis_left_img + 4.0 * nrm, sa.axis_right_img, sa.axis_dir_img)
    fixed = mend_edges(short, sa.axis_left_img - 30.0 * nrm, half, lines, side,
                       params=POINTING)
    assert np.allclose(fixed.axis_right_img, sa.axis_right_img)
    assert _line_dist(fixed.axis_left_img, sa.axis_left_img) < 1.0


def _line_dist(pts, line_pts):
    """Median distance (px) of ``pts`` from the line fitted through ``line_pts``."""
    c = line_pts.mean(0)
    d = np.linalg.svd(line_pts - c)[2][0]
    return float(np.median(np.abs((pts - c) @ np.array([-d[1], d[0]]))))


def test_the_compiled_consensus_line_is_the_references(rng):
    from pwb.pointing.overlap import _min_dist, consensus_line_reference
    from pwb.pointing.overlap_kernels import consensus_line, median_nearest

    for trial in range(20):
        # points on a line, a parallel stray set, and scattered outliers
        t = rng.uniform(0, 30, 20)
        d = np.array([np.cos(0.3 * trial), np.sin(0.3 * trial)])
        n = np.array([-d[1], d[0]])
        on = 50 + t[:, None] * d + rng.normal(0, 0.2, 20)[:, None] * n
        stray = 50 + t[:8, None] * d + 6.0 * n
        junk = rng.uniform(30, 90, (5, 2))
        pts = np.concatenate([on, stray, junk])
        w = rng.choice([0.5, 1.0, 2.0], len(pts))
        ref = consensus_line_reference(pts, w, 1.0)
        out = consensus_line(pts, w, 1.0)
        assert ref is not None and out is not None
        assert np.allclose(out[0], ref[0], atol=1e-9)
        assert abs(abs(float(out[1] @ ref[1])) - 1.0) < 1e-9
        assert abs(float(out[1] @ d)) > 0.995  # the line of the 20 points (a few degrees)
        assert median_nearest(on, junk) == _min_dist(on, junk)
    # too few points agree: none
    assert consensus_line(np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 9.0]]), np.ones(3),
                          1.0) is None
    assert consensus_line_reference(np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 9.0]]),
                                    np.ones(3), 1.0) is None
