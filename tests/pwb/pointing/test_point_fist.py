"""A fist's roll from its shadow's front, and its joint swung by it (pwb.pointing.fist)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from pwb.config import POINTING
from pwb.pointing.fist import fist_roll, hand_frame
from pwb.pointing.projection import project_points
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.triangulation import shadow_of, shadow_plane

LIGHT = np.array([0.0, -1.0, 2.0])  # the reference rig's gesture light
TOP = np.array([0.10, 0.05, 0.15])  # the knuckles' top centre
ARM = np.array([-0.05, -0.55, 0.38])  # the upper-arm point, on the forearm's axis


def _fist_shadow(under, roll: float) -> tuple[np.ndarray, np.ndarray]:
    """A fist's shadow as the under camera sees it: its front the shadow of the knuckles'
    line rolled by ``roll`` (8 cm long), its sides running back along the hand's axis;
    the change image (1 in the shadow, edges blurred) and the front centre on the glass."""
    axis, up, right = hand_frame(TOP, ARM)
    edge = math.cos(roll) * right - math.sin(roll) * up
    corners = np.stack([TOP + 0.04 * edge, TOP - 0.04 * edge,
                        TOP - 0.04 * edge - 0.25 * axis, TOP + 0.04 * edge - 0.25 * axis])
    img_pts = project_points(under, shadow_of(corners, LIGHT))
    h, w = under.height, under.width
    change = np.zeros((h, w), np.float32)
    cv2.fillPoly(change, [np.round(img_pts * 16).astype(np.int32)], 1.0, cv2.LINE_AA, shift=4)
    return cv2.GaussianBlur(change, (3, 3), 0.7), shadow_of(TOP[None], LIGHT)[0]


@pytest.mark.parametrize("roll_deg", [-25.0, -10.0, 0.0, 15.0, 28.0])
def test_fist_roll_reads_the_slant_of_the_shadows_front(rig, roll_deg):
    under = rig.under_camera.model()
    change, centre = _fist_shadow(under, math.radians(roll_deg))
    got = fist_roll(change, under, TOP, ARM, centre, LIGHT)
    assert abs(math.degrees(got) - roll_deg) <= 4.0


def test_fist_roll_is_zero_without_a_front(rig):
    under = rig.under_camera.model()
    empty = np.zeros((under.height, under.width), np.float32)
    assert fist_roll(empty, under, TOP, ARM, shadow_of(TOP[None], LIGHT)[0], LIGHT) == 0.0
    assert fist_roll(empty, under, TOP, TOP, TOP, LIGHT) == 0.0  # no axis


def test_fist_ray_swings_the_joint_about_the_cross_sections_centre(rig):
    """Rolled by r, the joint lies ``fist_roll_pivot_m`` below the cross-section's centre
    along the rolled up and ``fist_middle_offset_m`` toward the thumb (a right hand's:
    against the rolled right), the centre ``fist_height_m - fist_roll_pivot_m`` below the
    top along the palm-down up: the light's line moved so meets the corner's side ray
    there."""
    from pwb.pointing.hand import fist_ray

    side = rig.side_camera.model(dist=np.array([-0.05, 0.01, 0, 0, 0]))
    top = np.array([0.40, 0.10, 0.15])
    axis, up, right = hand_frame(top, ARM)
    r = math.radians(25.0)
    rolled = math.cos(r) * up + math.sin(r) * right
    rolled_right = math.cos(r) * right - math.sin(r) * up
    piv = POINTING.fist_roll_pivot_m
    joint = (top - (POINTING.fist_height_m - piv) * up - piv * rolled
             - POINTING.fist_middle_offset_m * rolled_right)
    o, f = shadow_of(np.stack([ARM, top]), LIGHT)
    plane = shadow_plane(LIGHT, o, f)
    ray = PointingRay(True, "", 0.0, top, ARM, axis, desk_cursor(top, axis), 0.5, 0.0,
                      "shadow_origin")
    corner = side.project(joint[None])[0]
    out = fist_ray(ray, corner, side, plane, light_world=LIGHT, centre_desk=f, roll=r)
    assert out is not None and np.linalg.norm(out.fingertip_world - joint) < 1e-3
    # the palm-down model misses it by the swing across the hand
    flat = fist_ray(ray, corner, side, plane, light_world=LIGHT, centre_desk=f)
    assert flat is not None and np.linalg.norm(flat.fingertip_world - joint) > 0.003


def test_front_slope_compiled_twin_agrees_with_the_reference(rig):
    """:func:`pwb.pointing.fist_kernels.front_slope` gives the reference's slope and
    centreline (float rounding) on fists' shadows, noisy and clean, and its None."""
    from pwb.pointing import fist, fist_kernels

    under = rig.under_camera.model()
    axis = hand_frame(TOP, ARM)[0]
    ends = shadow_of(np.stack([TOP, TOP - 0.1 * axis]), LIGHT)
    im = project_points(under, ends)
    d0 = im[0] - im[1]
    mpp = float(np.linalg.norm(ends[0] - ends[1]) / np.linalg.norm(d0))
    rng = np.random.default_rng(3)
    found = 0
    for roll_deg in (-28.0, -5.0, 12.0, 25.0):
        change, centre = _fist_shadow(under, math.radians(roll_deg))
        noisy = np.clip(change + rng.normal(0, 0.08, change.shape).astype(np.float32), 0, 1)
        c_img = project_points(under, centre[None])[0]
        for img in (change, noisy):
            for turn in (-0.1, 0.0, 0.1):  # the rough direction a few degrees off
                c, s_ = math.cos(turn), math.sin(turn)
                d = np.array([c * d0[0] - s_ * d0[1], s_ * d0[0] + c * d0[1]])
                ref = fist.front_slope(img, c_img, d, 0.5, mpp)
                got = fist_kernels.front_slope(img, c_img, d, 0.5, mpp)
                assert (ref is None) == (got is None)
                if ref is not None:
                    found += 1
                    assert abs(ref[0] - got[0]) < 1e-6
                    np.testing.assert_allclose(ref[1], got[1], atol=1e-9)
    assert found >= 20
    empty = np.zeros((under.height, under.width), np.float32)
    assert fist_kernels.front_slope(empty, np.array([100.0, 100.0]), np.array([1.0, 0.0]),
                                    0.5, 0.005) is None


@pytest.mark.render
def test_the_roll_of_rendered_fists_is_read_from_their_shadows(rig):
    """Rendered fists (the twin, realism on) through the tracker: the roll ``fist_roll``
    reads from each shadow's front follows the twin's roll about the arm's axis."""
    from pwb.pointing import one_arm
    from pwb.pointing.tracker import PointingTracker
    from pwb.types import Frame, LightState
    from twin.arm import random_arm_pose
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path, arms=["a"]), rig, realism=True, seed=9)
    k = rig.ceiling.gesture_light
    lu, ls = LightState(ceiling=(k,)), LightState(ceiling=(k,), side=True)
    empty = SceneState(0.0, {}, {}, None)
    bg_u, _ = world.render_state("under", empty, lu, 0)
    bg_s, _ = world.render_state("side", empty, ls, 0)
    tracker = PointingTracker(world.models["under"], world.models["side"],
                              rig.ceiling.positions[k], bg_u, bg_s, filtered=False)
    got: list = []
    real = one_arm.fist_roll
    mp = pytest.MonkeyPatch()
    mp.setattr(one_arm, "fist_roll", lambda *a, **kw: got.append(real(*a, **kw)) or got[-1])
    rng = np.random.default_rng(4)
    pairs = []
    try:
        for i in range(10):
            pose = random_arm_pose(rng, hand="fist")
            st = SceneState(0.0, {}, {"a": pose}, None)
            iu, _ = world.render_state("under", st, lu, i + 1)
            is_, _ = world.render_state("side", st, ls, i + 1)
            n = len(got)
            tracker.update(Frame(iu, i, i / 30, "under"))
            tracker.update(Frame(is_, i, i / 30 + 1 / 60, "side"))
            if len(got) > n:
                pairs.append((got[-1], pose.roll))
    finally:
        mp.undo()
    est, true = np.degrees(np.array(pairs)).T
    assert len(pairs) >= 6
    assert np.corrcoef(est, true)[0, 1] > 0.6
    assert np.median(np.abs(est - true)) < 12.0


def test_fist_ray_puts_the_middle_finger_on_the_thumbs_side(rig):
    """A right hand's middle finger lies ``fist_middle_offset_m`` from the fist's middle
    toward the thumb (against the hand's right), a left hand's the other way: the same
    corner's tip moves across by twice that."""
    from dataclasses import replace

    from pwb.pointing.hand import fist_ray

    side = rig.side_camera.model(dist=np.array([-0.05, 0.01, 0, 0, 0]))
    top = np.array([0.40, 0.10, 0.15])
    axis, up, right = hand_frame(top, ARM)
    off = POINTING.fist_middle_offset_m
    joint = top - POINTING.fist_height_m * up - off * right
    o, f = shadow_of(np.stack([ARM, top]), LIGHT)
    plane = shadow_plane(LIGHT, o, f)
    ray = PointingRay(True, "", 0.0, top, ARM, axis, desk_cursor(top, axis), 0.5, 0.0,
                      "shadow_origin")
    corner = side.project(joint[None])[0]
    out = fist_ray(ray, corner, side, plane, light_world=LIGHT, centre_desk=f)
    assert out is not None and np.linalg.norm(out.fingertip_world - joint) < 1e-3
    left = fist_ray(ray, corner, side, plane, light_world=LIGHT, centre_desk=f,
                    params=replace(POINTING, right_handed=False))
    assert left is not None
    # the left hand's joint: on the same corner's ray, its light line 2 off to the right
    assert float((left.fingertip_world - out.fingertip_world) @ right) > off


def _grazing_fist_ray(angle: float, shoulder: np.ndarray, tip: np.ndarray) -> PointingRay:
    d = (tip - shoulder) / np.linalg.norm(tip - shoulder)
    return PointingRay(True, "", 0.0, tip, shoulder, d, desk_cursor(tip, d), angle, 0.0,
                       "shoulder_model")


def test_a_grazing_fists_shoulder_moves_onto_the_side_views_shoulder_image(rig, monkeypatch):
    """Where the top's side ray grazed the shadow plane (``ray_plane_angle`` below
    ``fist_grazing_angle``) the fist model's shoulder, 14 cm low, is moved onto the side
    ray through the side view's shoulder image at its reach from the tip
    (:func:`pwb.pointing.seen_shoulder.grazing_shoulder_ray`); a well-conditioned ray, or a
    model shoulder imaged within ``fist_shoulder_min_px`` of that image, keeps its own."""
    import pwb.pointing.seen_shoulder as seen

    side = rig.side_camera.model()
    tip = np.array([0.05, 0.02, 0.12])
    true = np.array([-0.10, -0.62, 0.46])
    reach = float(np.linalg.norm(true - tip))
    # the model's shoulder: the same reach from the tip, on a line turned 12 degrees down
    d = (true - tip) / reach
    down = np.cross(d, np.cross(np.array([0.0, 0.0, 1.0]), d))
    down /= np.linalg.norm(down)
    a = math.radians(12.0)
    model = tip + reach * (math.cos(a) * d - math.sin(a) * down)
    assert model[2] < true[2] - 0.1
    s_img = side.project(true[None])[0]
    monkeypatch.setattr(seen, "upper_arm_shoulder_image", lambda *a, **k: s_img)
    grazing = _grazing_fist_ray(0.05, model, tip)
    out = seen.grazing_shoulder_ray(grazing, None, None, side)
    assert np.linalg.norm(out.arm_world - true) < 1e-3
    assert np.linalg.norm(out.direction_world - (tip - true) / reach) < 2e-3
    assert out.arm_source == "shoulder_model" and out.cursor_desk is not None
    steep = _grazing_fist_ray(POINTING.fist_grazing_angle + 0.01, model, tip)
    assert seen.grazing_shoulder_ray(steep, None, None, side) is steep
    near = tip + reach * (math.cos(0.003) * d - math.sin(0.003) * down)
    close = _grazing_fist_ray(0.05, near, tip)
    assert np.linalg.norm(side.project(near[None])[0] - s_img) < POINTING.fist_shoulder_min_px
    assert seen.grazing_shoulder_ray(close, None, None, side) is close
    monkeypatch.setattr(seen, "upper_arm_shoulder_image", lambda *a, **k: None)
    assert seen.grazing_shoulder_ray(grazing, None, None, side) is grazing
