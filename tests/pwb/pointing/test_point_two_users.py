"""Two users at once (issue 16, point 4): the shadow tells their arms apart, continuity in
time keeps each arm's id, a merged side view does not make them ambiguous."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.pointing.tracker import PointingTracker, match_arms
from pwb.types import Frame, LightState


def test_match_arms_continues_the_nearest_and_starts_new_ones():
    prev = [np.array([-0.2, -0.6, -0.1, 0.1]), np.array([0.2, -0.6, 0.25, 0.0])]
    # the two arms moved a little and arrive in the other order; a third one appears
    new = [np.array([0.21, -0.6, 0.27, 0.02]), np.array([0.0, -0.6, 0.0, 0.4]),
           np.array([-0.19, -0.6, -0.12, 0.12])]
    assert match_arms(prev, new, 0.25) == [1, None, 0]
    assert match_arms([], new, 0.25) == [None, None, None]
    assert match_arms(prev, [np.array([0.9, 0.9, 0.9, 0.9])], 0.25) == [None]


@pytest.mark.render
def test_two_users_keep_their_ids_through_a_merged_side_view(rig):
    from twin.arm import random_two_arm_sequence
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path, arms=["a", "b"]), rig, realism=True, seed=3)
    k = rig.ceiling.gesture_light
    light = rig.ceiling.positions[k]
    lu, ls = LightState(ceiling=(k,)), LightState(ceiling=(k,), side=True)
    empty = SceneState(0.0, {}, {}, None)
    bg_u, _ = world.render_state("under", empty, lu, 0)
    bg_s, _ = world.render_state("side", empty, ls, 0)
    # the nominal models stand in for calibration here (test_point_calibration covers it)
    tracker = PointingTracker(world.models["under"], world.models["side"], light, bg_u, bg_s,
                              filtered=False)
    seq = random_two_arm_sequence(np.random.default_rng(5), 4, light)
    ids = {"a": set(), "b": set()}
    answered = 0
    for j, (pa, pb) in enumerate(seq):
        st = SceneState(0.0, {}, {"a": pa, "b": pb}, None)
        iu, tr = world.render_state("under", st, lu, 10 + j)
        is_, _ = world.render_state("side", st, ls, 10 + j)
        tracker.update(Frame(iu, j, j / 30, "under"))
        rays = tracker.update(Frame(is_, j, j / 30 + 1 / 60, "side"))
        assert len(rays) == 2
        assert all(r.reason != "ambiguous" for r in rays)
        for arm in tr["arms"]:
            tip = np.asarray(arm["keypoints"]["fingertip"])
            ok = [r for r in rays if r.ok]
            if not ok:
                continue
            r = min(ok, key=lambda r: np.linalg.norm(r.fingertip_world - tip))
            assert np.linalg.norm(r.fingertip_world - tip) < 0.03
            ids[arm["id"]].add(r.arm_id)
            answered += 1
    assert answered >= 6  # of 8 arm-frames
    assert len(ids["a"]) == len(ids["b"]) == 1 and ids["a"] != ids["b"]


def test_an_arm_missing_for_a_frame_keeps_its_id(rig):
    from types import SimpleNamespace

    # the id bookkeeping alone: arms stand in for ShadowArm (only their desk points count)
    bg = np.ones((rig.under_camera.height, rig.under_camera.width), np.float32)
    tracker = PointingTracker(rig.under_camera.model(), rig.side_camera.model(),
                              rig.ceiling.positions[0], bg, bg, filtered=False)

    def arm(x, tip_y):
        return SimpleNamespace(origin_desk=np.array([x, -0.6, 0.0]),
                               tip_desk=np.array([x + 0.05, tip_y, 0.0]))

    a, b = tracker._assign_ids([arm(-0.3, 0.0), arm(0.3, 0.1)], 0.0)
    assert a != b
    # b's shadow merges away for one frame, then comes back: the same id
    assert tracker._assign_ids([arm(-0.29, 0.01)], 1 / 30) == [a]
    assert tracker._assign_ids([arm(-0.28, 0.02), arm(0.31, 0.11)], 2 / 30) == [a, b]
    # gone for longer than max_gap_s: a new arm
    later = 2 / 30 + tracker.params.max_gap_s + 0.1
    (c,) = tracker._assign_ids([arm(0.31, 0.11)], later)
    assert c not in (a, b)


def _ray(anchor, tip, source="shadow_origin"):
    from pwb.pointing.ray import PointingRay, desk_cursor

    anchor, tip = np.asarray(anchor, float), np.asarray(tip, float)
    d = (tip - anchor) / np.linalg.norm(tip - anchor)
    return PointingRay(True, "", 0.0, tip, anchor, d, desk_cursor(tip, d, 0.0),
                       arm_source=source, arm_id=1)


def test_a_side_tip_on_the_nearer_arm_is_that_arms_outline(rig):
    """A side tip lying on the other arm's image short of its tip, with its own 3D tip
    farther from the side camera than that arm there, is hidden by it (the exit found was
    the other arm's outline); the nearer arm's own tip over the farther arm is not."""
    from pwb.pointing.continuity import behind_other_arm, on_arm_image, polyline_distance
    from pwb.pointing.projection import camera_center

    side = rig.side_camera.model()
    c = camera_center(side)
    near = _ray([0.3, -0.6, 0.4], [0.1, -0.1, 0.15])
    # a point of the near arm's forearm, seen from the camera, and one 0.3 m behind it
    p = 0.5 * (near.arm_world + near.fingertip_world)
    behind = p + 0.3 * (p - c) / np.linalg.norm(p - c)
    img = side.project(np.stack([near.arm_world, p, near.fingertip_world]))
    assert polyline_distance(img[1], img[[0, 2]]) < 0.5
    assert on_arm_image(img[1], img[[0, 2]]) and not on_arm_image(img[2], img[[0, 2]])
    far = _ray([-0.3, -0.6, 0.4], behind)
    assert behind_other_arm(far, img[1], near, side)
    in_front = p - 0.2 * (p - c) / np.linalg.norm(p - c)
    assert not behind_other_arm(_ray([-0.3, -0.6, 0.4], in_front), img[1], near, side)


def test_a_hidden_tip_is_held_on_its_shadow_tips_light_ray():
    """The held tip lies on the light's ray through the shadow tip, nearest the last tip;
    refused where that ray passes farther than tip_jump_m from it."""
    from pwb.config import POINTING
    from pwb.pointing.continuity import held_ray
    from pwb.pointing.triangulation import shadow_of

    light = np.array([0.0, -1.0, 2.0])
    last = _ray([0.2, -0.6, 0.4], [0.0, -0.1, 0.2])
    moved = np.array([0.02, -0.08, 0.19])  # the hand 3 cm on
    from pwb.pointing.observations import ShadowArm, evolve

    arm = ShadowArm(None, shadow_of(last.arm_world[None], light)[0],
                    shadow_of(moved[None], light)[0], 0.1)  # its region is not read
    held = held_ray(arm, light, last, last.fingertip_world, POINTING, timestamp=1.0)
    assert held is not None and held.ok and held.arm_source == "continuity"
    u = (arm.tip_desk - light) / np.linalg.norm(arm.tip_desk - light)
    off = held.fingertip_world - light
    assert np.linalg.norm(off - (off @ u) * u) < 1e-9  # on the light's ray
    assert np.linalg.norm(held.fingertip_world - moved) < 0.03
    np.testing.assert_allclose(np.linalg.norm(held.direction_world), 1.0)
    arm = evolve(arm, tip_desk=shadow_of(np.array([[0.3, -0.1, 0.2]]), light)[0])  # 30 cm off
    assert held_ray(arm, light, last, last.fingertip_world, POINTING) is None


def test_the_nearer_arms_tip_on_the_farther_arms_outline_is_held(rig):
    """The nearer user's side tip found on the farther user's arm (its light line ran on
    past its own tip), with no other exit on its line, is held on its shadow tip's light
    ray (``hold_of``); the farther arm's tip on the nearer arm, hidden behind it, is not
    held (there the last exit off the nearer arm is taken where there is one)."""
    from types import SimpleNamespace

    from pwb.config import POINTING
    from pwb.pointing.continuity import behind_other_arm, off_other_arm

    side = rig.side_camera.model()
    near = _ray([0.3, -0.6, 0.4], [0.1, -0.1, 0.15])   # the user nearer the side camera
    far = _ray([-0.3, -0.6, 0.4], [-0.25, -0.1, 0.2])
    far_mid = side.project(0.5 * (far.arm_world + far.fingertip_world)[None])[0]
    # a change image with no arm in it: the light line has no other exit
    view = SimpleNamespace(regions=SimpleNamespace(change=np.zeros((side.height, side.width),
                                                                   np.float32)))
    line = SimpleNamespace(tip_img=np.array([[0.0, 0.0], [1.0, 1.0]]), t=np.array([0.0, 1.0]))
    held = _ray([0.3, -0.6, 0.4], [0.12, -0.1, 0.16], source="continuity")
    calls = []

    def hold_of(k):
        calls.append(k)
        return held

    def ray_of(k, alt):  # no other exit: never asked
        raise AssertionError("no other exit to triangulate")

    far_tip = side.project(far.fingertip_world[None])[0]
    used = [SimpleNamespace(tip_img=far_mid, crossing_img=None, origin_img=far_mid),
            SimpleNamespace(tip_img=far_tip, crossing_img=None, origin_img=far_tip)]
    assert not behind_other_arm(near, far_mid, far, side)  # the nearer tip is in front
    rays = [near, far]
    off_other_arm(rays, used, 0, 1, view, side, POINTING, lambda k: line, ray_of, hold_of)
    assert rays[0] is held and rays[1] is far and calls == [0]
    # the farther arm's tip on the nearer arm's forearm, its 3D tip behind it: not held
    near_mid = side.project(0.5 * (near.arm_world + near.fingertip_world)[None])[0]
    c = np.asarray(side.T_world_cam)[:3, 3]  # the side camera's centre
    p = 0.5 * (near.arm_world + near.fingertip_world)
    hidden = _ray([-0.3, -0.6, 0.4], p + 0.3 * (p - c) / np.linalg.norm(p - c))
    near_tip = side.project(near.fingertip_world[None])[0]
    used = [SimpleNamespace(tip_img=near_tip, crossing_img=None, origin_img=near_tip),
            SimpleNamespace(tip_img=near_mid, crossing_img=None, origin_img=near_mid)]
    rays, calls[:] = [near, hidden], []
    off_other_arm(rays, used, 0, 1, view, side, POINTING, lambda k: line, ray_of, hold_of)
    assert rays[0] is near and rays[1] is hidden and calls == []
