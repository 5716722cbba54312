"""3D from two views, exactly: a known arm's shadow and side points back to the 3D arm."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.triangulation import (
    camera_rays,
    intersect_rays_plane,
    shadow_of,
    shadow_plane,
    triangulate_arm,
    unproject_desk,
)

LIGHT = np.array([0.0, -1.0, 2.0])


@pytest.fixture
def side(rig):
    return rig.side_camera.model(dist=np.array([-0.05, 0.01, 0, 0, 0]))


def _views(arm_world, tip_world, side_model):
    """Shadow points on the glass and side pixels of a 3D arm point and fingertip."""
    o, f = shadow_of(np.stack([arm_world, tip_world]), LIGHT)
    uv = side_model.project(np.stack([arm_world, tip_world]))
    return o, f, uv[0], uv[1]


def test_round_trip_known_arm(side, rng):
    for _ in range(50):
        arm = rng.uniform([-0.4, -0.62, 0.3], [0.4, -0.5, 0.45])
        tip = rng.uniform([-0.5, -0.4, 0.08], [0.5, 0.0, 0.3])
        o, f, uo, ut = _views(arm, tip, side)
        ray = triangulate_arm(o, f, uo, ut, side, LIGHT)
        if not ray.ok:
            assert ray.reason == "parallel"
            continue
        np.testing.assert_allclose(ray.fingertip_world, tip, atol=1e-9)
        np.testing.assert_allclose(ray.arm_world, arm, atol=1e-9)
        d = (tip - arm) / np.linalg.norm(tip - arm)
        np.testing.assert_allclose(ray.direction_world, d, atol=1e-9)
        if d[2] < 0:
            assert ray.cursor_desk[2] == pytest.approx(0.0, abs=1e-12)
            np.testing.assert_allclose(np.cross(ray.cursor_desk - tip, d), 0, atol=1e-9)
        assert ray.arm_source == "side_origin" and ray.tip_mismatch_m < 1e-9


def test_ray_in_the_plane_is_degenerate(side):
    # an arm pointing straight at the side camera: its rays lie in the shadow plane
    c = side.center_world
    tip = np.array([0.2, -0.1, 0.2])
    arm = tip - 0.5 * (c - tip) / np.linalg.norm(c - tip)
    arm[2] = tip[2] + 0.001
    o, f, uo, ut = _views(arm, tip, side)
    ray = triangulate_arm(o, f, uo, ut, side, LIGHT)
    assert not ray.ok and ray.reason in ("parallel", "too_short")
    assert ray.fingertip_world is None and ray.direction_world is None


def test_views_of_two_different_arms_are_inconsistent(side):
    o, f, _, _ = _views(np.array([0.0, -0.55, 0.4]), np.array([0.0, -0.1, 0.15]), side)
    _, _, uo, ut = _views(np.array([0.3, -0.55, 0.4]), np.array([0.45, -0.2, 0.3]), side)
    ray = triangulate_arm(o, f, uo, ut, side, LIGHT)
    assert not ray.ok and ray.reason in ("inconsistent", "behind")


def test_plane_and_intersection_maths():
    n, off = shadow_plane(LIGHT, np.array([0.0, -0.6, 0]), np.array([0.0, 0.2, 0]))
    np.testing.assert_allclose(np.abs(n), [1, 0, 0], atol=1e-12)
    assert shadow_plane(LIGHT, LIGHT * 0.5, LIGHT * 0.25) is None
    pts, s, sin_a = intersect_rays_plane(np.array([1.0, 0, 0]), np.array([[-1.0, 0, 0]]), n, off)
    np.testing.assert_allclose(pts[0], 0, atol=1e-12)
    assert s[0] == pytest.approx(1.0) and sin_a[0] == pytest.approx(1.0)


def test_fast_rays_match_the_camera_model(side, rng):
    px = rng.uniform([0, 0], [320, 240], (40, 2))
    np.testing.assert_allclose(camera_rays(side, px), side.rays(px), atol=1e-10)
    np.testing.assert_allclose(unproject_desk(side, px[:5], 0.0),
                               side.unproject_to_plane(px[:5], 0.0), atol=1e-9)


def test_desk_cursor_and_failed_rays():
    np.testing.assert_allclose(desk_cursor(np.array([0, 0, 0.2]), np.array([0, 1.0, -1.0])),
                               [0, 0.2, 0], atol=1e-12)
    assert desk_cursor(np.array([0, 0, 0.2]), np.array([0, 1.0, 0.1])) is None
    r = PointingRay.failed("ambiguous", 1.5)
    assert not r.ok and "several arms" in r.message and r.to_dict()["reason"] == "ambiguous"
    with pytest.raises(ValueError, match="unknown reason"):
        PointingRay.failed("bogus")


def test_fast_projection_matches_the_camera_model(side, rng):
    from pwb.pointing.triangulation import project_points

    pts = rng.uniform([-0.5, -0.6, 0.0], [0.5, 0.6, 0.5], (40, 3))
    np.testing.assert_allclose(project_points(side, pts), side.project(pts), atol=1e-9)
    np.testing.assert_allclose(project_points(side, pts[0]), side.project(pts[:1]), atol=1e-9)


def test_fist_ray_cuts_the_shadow_plane_and_anchors_on_the_shoulder(side):
    from pwb.config import POINTING
    from pwb.pointing.hand import fist_ray

    top = np.array([0.10, 0.00, 0.20])  # the knuckles, where both views' tips meet
    arm = np.array([0.05, -0.55, 0.38])  # the upper-arm point, on the axis
    o, f = shadow_of(np.stack([arm, top]), LIGHT)
    n, off = shadow_plane(LIGHT, o, f)
    down = np.array([0.0, 0.0, -1.0]) - n[2] * n
    front = top + 0.05 * down / np.linalg.norm(down)  # 5 cm down the fist's face, in plane
    d0 = (top - arm) / np.linalg.norm(top - arm)
    ray = PointingRay(True, "", 0.0, top, arm, d0, desk_cursor(top, d0), 0.5, 0.0,
                      "shadow_origin")
    out = fist_ray(ray, side.project(front[None])[0], side, (n, off))
    assert out is not None and out.ok and out.arm_source == "shoulder_model"
    assert np.linalg.norm(out.fingertip_world - front) < 1e-3
    # the shoulder: behind the knuckles on the line through the upper-arm point
    reach = POINTING.upper_arm_m + POINTING.forearm_fist_m
    assert abs(np.linalg.norm(top - out.arm_world) - reach) < 1e-9
    assert np.linalg.norm(np.cross(out.arm_world - arm, d0)) < 1e-9
    d = out.fingertip_world - out.arm_world
    assert np.allclose(out.direction_world, d / np.linalg.norm(d))
    assert np.allclose(out.cursor_desk, desk_cursor(out.fingertip_world, out.direction_world))
    # a bent arm: the model's shoulder moved along its upper arm, the elbow at the
    # fist's reach from the knuckles
    s2, e2 = np.array([0.0, -0.75, 0.45]), np.array([0.05, -0.50, 0.30])
    e2 = s2 + POINTING.upper_arm_m * (e2 - s2) / np.linalg.norm(e2 - s2)
    bent = fist_ray(PointingRay(True, "", 0.0, top, s2, d0, None, 0.5, 0.0, "shoulder_model",
                                elbow_world=e2), side.project(front[None])[0], side, (n, off))
    assert bent is not None
    assert abs(np.linalg.norm(bent.elbow_world - top) - POINTING.forearm_fist_m) < 1e-9
    assert np.linalg.norm(np.cross(bent.arm_world - s2, e2 - s2)) < 1e-9
    # a corner next to the knuckles is a finger's end, not a fist's front: None
    assert fist_ray(ray, side.project(top[None])[0], side, (n, off)) is None


def test_on_side_arm_checks_the_model_against_the_side_view(side, rig):
    import cv2

    from pwb.pointing.body import on_side_arm

    p_in, p_out = np.array([0.0, -0.5, 0.3]), np.array([0.3, 0.2, 0.05])
    change = np.zeros((rig.side_camera.height, rig.side_camera.width), np.float32)
    u, v = side.project(p_in[None])[0]
    cv2.circle(change, (int(round(u)), int(round(v))), 6, 1.0, thickness=-1)
    assert on_side_arm(change, side, p_in[None])
    assert not on_side_arm(change, side, np.stack([p_in, p_out]))
    assert on_side_arm(None, side, p_out[None])  # no side image: nothing to check


def test_fist_ray_takes_the_joints_depth_from_the_light_line_moved_down(side):
    """The hand model's depth: the light's line through the front centre's shadow, moved
    ``fist_height_m`` down square to the hand's axis (and ``fist_middle_offset_m`` across
    it, to a right hand's thumb side), meets the corner's side ray at the joint, where the
    shadow plane (tilted: the arm is off the light's azimuth) is off it."""
    from pwb.config import POINTING
    from pwb.pointing.hand import fist_ray

    top = np.array([0.40, 0.10, 0.15])  # the knuckles' top centre
    arm = np.array([-0.10, -0.55, 0.38])
    axis = (top - arm) / np.linalg.norm(top - arm)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    up /= np.linalg.norm(up)
    right = np.cross(axis, up)
    joint = top - POINTING.fist_height_m * up - POINTING.fist_middle_offset_m * right
    o, f = shadow_of(np.stack([arm, top]), LIGHT)
    plane = shadow_plane(LIGHT, o, f)
    n, off = plane
    assert abs(n @ joint - off) > 0.005  # the plane misses the joint
    ray = PointingRay(True, "", 0.0, top, arm, axis, desk_cursor(top, axis), 0.5, 0.0,
                      "shadow_origin")
    corner = side.project(joint[None])[0]
    out = fist_ray(ray, corner, side, plane, light_world=LIGHT, centre_desk=f)
    assert out is not None and np.linalg.norm(out.fingertip_world - joint) < 1e-3
    # without the light line: the plane's cut, off the joint
    cut = fist_ray(ray, corner, side, plane)
    assert cut is not None and np.linalg.norm(cut.fingertip_world - joint) > 0.004


def test_fist_ray_averages_the_joint_with_the_knuckles_corner(side):
    """Given the upper front corner too (the knuckles' top, which the light's line through
    the front centre grazes), the joint is also that line's point on the corner's side ray
    moved down to the joint and forward by the rounding and the phalanx' lean; the tip is
    the weighted mean of the two joints (``fist_top_weight``): where the lower corner is
    pulled off (a thumb curled below the joint), the tip moves back toward the joint."""
    from pwb.config import POINTING as P
    from pwb.pointing.hand import fist_ray

    top = np.array([0.40, 0.10, 0.15])
    arm = np.array([-0.10, -0.55, 0.38])
    axis = (top - arm) / np.linalg.norm(top - arm)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    up /= np.linalg.norm(up)
    right = np.cross(axis, up)
    drop = P.fist_height_m * up + P.fist_middle_offset_m * right
    joint = top - drop
    o, f = shadow_of(np.stack([arm, top]), LIGHT)
    plane = shadow_plane(LIGHT, o, f)
    u = (f - LIGHT) / np.linalg.norm(f - LIGHT)
    k = top - (P.finger_radius_m + P.fist_knuckle_lean_m) * axis
    knuckles = LIGHT + ((k - LIGHT) @ u) * u  # on the light's line, over the joint's front
    from_top = knuckles - drop + (P.finger_radius_m + P.fist_knuckle_lean_m) * axis
    ray = PointingRay(True, "", 0.0, top, arm, axis, desk_cursor(top, axis), 0.5, 0.0,
                      "shadow_origin")
    lower, upper = side.project(np.stack([joint, knuckles]))
    off = side.project((joint - 0.02 * up)[None])[0]  # the lower corner 2 cm too low
    for corner in (lower, off):
        alone = fist_ray(ray, corner, side, plane, light_world=LIGHT, centre_desk=f)
        both = fist_ray(ray, np.stack([corner, upper]), side, plane, light_world=LIGHT,
                        centre_desk=f)
        w = P.fist_top_weight
        want = (1.0 - w) * alone.fingertip_world + w * from_top
        assert np.linalg.norm(both.fingertip_world - want) < 1e-6
    assert np.linalg.norm(both.fingertip_world - joint) < 0.6 * np.linalg.norm(
        alone.fingertip_world - joint)


def test_a_tip_whose_shadow_lands_off_is_taken_on_the_light_ray(side):
    """The side tip 5 px off: the plane's cut puts the tip's shadow 2.3 cm from the
    shadow's tip (within ``max_tip_mismatch_m``, so it stood); with ``light_tip_m`` (a
    single pointing hand's ``finger_light_tip_m``) the tip is the light ray's point
    nearest the side ray, nearer the truth (session 10)."""
    from pwb.pointing.observations import SideArm
    from pwb.pointing.triangulation import tip_on_light_ray, triangulate

    tip = np.array([0.1, -0.1, 0.15])
    o, f = shadow_of(np.stack([np.array([0.0, -0.6, 0.4]), tip]), LIGHT)
    t_c = 0.8
    anchor = LIGHT + t_c * (o - LIGHT)
    uv = side.project(np.stack([anchor, tip]))
    arm = SideArm(uv[0], uv[1] + np.array([5.0, 0.0]), crossing_t=t_c, crossing_img=uv[0])
    cut = triangulate(o, f, arm, side, LIGHT)
    assert cut.ok and 0.02 < cut.tip_mismatch_m < 0.05
    moved = triangulate(o, f, arm, side, LIGHT, light_tip_m=0.02)
    assert moved.ok and moved.tip_mismatch_m == 0.0
    d = camera_rays(side, arm.tip_img[None])[0]
    np.testing.assert_allclose(moved.fingertip_world,
                               tip_on_light_ray(LIGHT, f, side.center_world, d), atol=1e-12)
    assert np.linalg.norm(moved.fingertip_world - tip) < 0.5 * np.linalg.norm(
        cut.fingertip_world - tip)
    # below the threshold the cut stands
    assert np.array_equal(triangulate(o, f, arm, side, LIGHT, light_tip_m=0.03).fingertip_world,
                          cut.fingertip_world)


def test_compiled_cut_is_the_step_by_step_cut(side, rng):
    """triangulate's first half in one compiled call (tri_kernels.cut) gives the step by
    step cut's values exactly (every float the same), or hands over to it; so do the
    whole rays, with and without the crossing and the side view's axis edges."""
    from pwb.config import POINTING
    from pwb.pointing import triangulation as tri
    from pwb.pointing.observations import SideArm

    states = set()
    for _ in range(300):
        arm = rng.uniform([-0.4, -0.62, 0.3], [0.4, -0.5, 0.45])
        tip = rng.uniform([-0.5, -0.4, 0.08], [0.5, 0.0, 0.3])
        o, f, uo, ut = _views(arm, tip, side)
        kind = rng.integers(3)
        kw = {}
        if kind > 0:  # a crossing near the arm point, with (2) or without (1) edges
            kw = dict(crossing_t=float(rng.uniform(0.5, 0.9)),
                      crossing_img=uo + rng.normal(0, 2, 2))
        if kind == 2:
            k = int(rng.integers(4, 12))
            along = uo + np.outer(np.linspace(0, 40, k), (ut - uo) / np.linalg.norm(ut - uo))
            normal = np.array([-(ut - uo)[1], (ut - uo)[0]]) / np.linalg.norm(ut - uo)
            kw.update(axis_left_img=along + 8 * normal + rng.normal(0, 0.3, (k, 2)),
                      axis_right_img=along - 8 * normal + rng.normal(0, 0.3, (k, 2)))
        s = SideArm(uo + rng.normal(0, 1, 2), ut + rng.normal(0, 1, 2), **kw)
        L = np.asarray(LIGHT, np.float64)
        ref = tri._cut_reference(o, f, s, side, L, 0.0, POINTING)
        fast = tri._cut_compiled(o, f, s, side, L, 0.0, POINTING)
        states.add("reference" if fast is None else fast[0] or "ok")
        if fast is not None:
            assert repr(fast) == repr(ref), (fast, ref)
        a = tri.triangulate(o, f, s, side, L)
        b = tri.triangulate(o, f, s, side, L, compiled=False)
        assert repr(a) == repr(b)
        for name in ("fingertip_world", "arm_world", "direction_world", "cursor_desk"):
            x, y = getattr(a, name), getattr(b, name)
            assert (x is None and y is None) or x.tolist() == y.tolist()
    # the draw reaches the made cut, a refused one and the reference's hand-over
    assert {"ok", "parallel", "reference"} <= states, states


def test_float_norms_are_numpys(rng):
    """The few-coordinate norms done as floats (one_arm._norm, ArmObservation.length_px)
    are np.linalg.norm's bit for bit: its dot product of 2 or 3 coordinates is their
    squares' plain sum. That is a property of the pinned numpy wheel's BLAS (no fused
    multiply-add for so few terms): on a numpy built on another BLAS this test fails to
    say the float norms may differ from numpy's in the last bit, not that a ray is wrong."""
    from pwb.pointing.border import ArmObservation
    from pwb.pointing.one_arm import _norm

    for n in (2, 3):
        for v in rng.normal(0, 1, (20000, n)) * rng.choice([1e-3, 1.0, 300.0], (20000, 1)):
            assert _norm(v) == float(np.linalg.norm(v))
    for a, b in rng.uniform(-500, 500, (20000, 2, 2)):
        obs = ArmObservation(a, b, np.zeros((2, 2)), 0)
        assert obs.length_px == float(np.linalg.norm(b - a))
