"""Tests of twin/arm.py: fixed topology, kinematics, keypoints and random poses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from twin.arm import (
    HAND_SHAPES,
    ArmPose,
    _parts,
    arm_faces,
    arm_keypoints,
    arm_mesh,
    pointing_direction,
    random_arm_pose,
)

N_PARTS = 19  # torso, upper arm, forearm, palm, 5 fingers x 3 phalanges


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def _random_angles(rng, hand) -> ArmPose:
    u = rng.uniform
    return ArmPose(shoulder=u([-0.4, -0.8, 0.35], [0.4, -0.7, 0.5]), yaw=u(-1.5, 1.5),
                   pitch=u(-1.4, 0.3), elbow=u(0, 2.0), wrist_pitch=u(-0.8, 0.8),
                   wrist_yaw=u(-0.5, 0.5), hand=hand, roll=u(-1, 1))


def test_topology_is_the_same_for_every_pose_and_hand(rng):
    v0, f0 = arm_mesh(ArmPose())
    assert v0.dtype == np.float64 and f0.dtype == np.int32
    assert v0.shape[1] == 3 and f0.shape[1] == 3 and f0.max() == len(v0) - 1
    np.testing.assert_array_equal(arm_faces(), f0)
    for k in range(30):
        v, f = arm_mesh(_random_angles(rng, HAND_SHAPES[k % 3]))
        assert v.shape == v0.shape and np.all(np.isfinite(v))
        np.testing.assert_array_equal(f, f0)


@pytest.mark.parametrize("hand", HAND_SHAPES)
def test_every_part_is_closed_and_outward(rng, hand):
    v, f = arm_mesh(_random_angles(rng, hand))
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    bodies = mesh.split(only_watertight=False)
    assert len(bodies) == N_PARTS
    assert all(b.volume > 0 for b in bodies)


def test_faces_are_a_copy():
    faces = arm_faces()
    faces[:] = 0
    assert arm_faces().max() > 0


def test_keypoints_respect_segment_lengths_and_elbow_angle(rng):
    for hand in HAND_SHAPES:
        pose = dataclasses.replace(_random_angles(rng, hand), upper_len=0.32, fore_len=0.25)
        kp = arm_keypoints(pose)
        upper, fore = kp["elbow"] - kp["shoulder"], kp["wrist"] - kp["elbow"]
        assert np.linalg.norm(upper) == pytest.approx(0.32, abs=1e-12)
        assert np.linalg.norm(fore) == pytest.approx(0.25, abs=1e-12)
        cos = upper @ fore / (0.32 * 0.25)
        assert np.arccos(np.clip(cos, -1, 1)) == pytest.approx(pose.elbow, abs=1e-9)
        np.testing.assert_array_equal(kp["shoulder"], pose.shoulder)


def test_angle_conventions():
    kp = arm_keypoints(ArmPose(shoulder=(0.1, -0.75, 0.45)))
    np.testing.assert_allclose(kp["elbow"], [0.1, -0.45, 0.45], atol=1e-12)
    left = arm_keypoints(ArmPose(yaw=np.pi / 2))["elbow"] - [0, -0.75, 0.45]
    np.testing.assert_allclose(left, [-0.30, 0, 0], atol=1e-12)
    down = arm_keypoints(ArmPose(pitch=-np.pi / 2))["elbow"]
    np.testing.assert_allclose(down, [0, -0.75, 0.15], atol=1e-12)
    # a bent arm pointing down lifts its forearm toward the horizontal
    bent = arm_keypoints(ArmPose(pitch=-np.pi / 2, elbow=np.pi / 2))
    np.testing.assert_allclose(bent["wrist"] - bent["elbow"], [0, 0.27, 0], atol=1e-12)


def test_straight_pointing_arm_is_collinear(rng):
    for _ in range(10):
        pose = ArmPose(shoulder=rng.uniform([-0.4, -0.8, 0.35], [0.4, -0.7, 0.5]),
                       yaw=rng.uniform(-1, 1), pitch=rng.uniform(-1, 0), roll=rng.uniform(-1, 1))
        kp = arm_keypoints(pose)
        d = pointing_direction(pose)
        assert np.linalg.norm(d) == pytest.approx(1.0)
        for name in ("elbow", "wrist", "fingertip"):
            off = kp[name] - kp["shoulder"]
            assert np.linalg.norm(off - (off @ d) * d) < 1e-9, name
        reach = (kp["fingertip"] - kp["shoulder"]) @ d
        assert 0.57 + 0.15 < reach < 0.57 + 0.25  # arm plus a hand's length


@pytest.mark.parametrize("hand", HAND_SHAPES)
def test_fingertip_is_on_the_mesh_and_ahead_of_the_wrist(rng, hand):
    for _ in range(5):
        pose = _random_angles(rng, hand)
        v, _ = arm_mesh(pose)
        kp = arm_keypoints(pose)
        # the fist's tip lies on a knuckle's skin, between tessellation vertices
        assert np.linalg.norm(v - kp["fingertip"], axis=1).min() < (
            3e-3 if hand == "fist" else 1e-6)
        fore = (kp["wrist"] - kp["elbow"]) / pose.fore_len
        # a fist's knuckles sit low on a strongly bent wrist: less reach along the forearm
        assert (kp["fingertip"] - kp["wrist"]) @ fore > (0.02 if hand == "fist" else 0.05)


def test_pointing_finger_is_the_farthest_point_of_a_straight_hand():
    pose = ArmPose(pitch=-0.3, yaw=0.4, elbow=0.5, hand="point")
    v, _ = arm_mesh(pose)
    kp = arm_keypoints(pose)
    fore = (kp["wrist"] - kp["elbow"]) / pose.fore_len
    assert np.max(v @ fore) == pytest.approx(kp["fingertip"] @ fore, abs=1e-9)


def test_fist_tip_is_the_front_of_the_fist():
    # the knuckles' front: near the hand's extreme along its own axis, not on the palm
    for wrist_yaw in (-0.25, 0.0, 0.25):
        pose = ArmPose(pitch=-0.4, wrist_yaw=wrist_yaw, wrist_pitch=0.2, hand="fist")
        v, _ = arm_mesh(pose)
        kp = arm_keypoints(pose)
        _, info = _parts(pose)
        ax = info["R_hand"][:, 1]
        hand = v[info["hand_slice"]]
        assert np.max(hand @ ax) - kp["fingertip"] @ ax < 0.008
        assert (kp["fingertip"] - kp["wrist"]) @ ax > 0.09


def test_hand_shapes_change_the_fingers():
    kps = {h: arm_keypoints(ArmPose(hand=h)) for h in HAND_SHAPES}
    reach = {h: kps[h]["fingertip"][1] - kps[h]["wrist"][1] for h in HAND_SHAPES}
    assert reach["fist"] < 0.11 < reach["point"] < reach["flat"]


def test_torso_stub_leaves_the_desk_toward_the_user():
    v, _ = arm_mesh(ArmPose(shoulder=(0.0, -0.72, 0.4)))
    assert v[:, 1].min() < -0.9  # well beyond the desk's front edge (y = -0.6)


@pytest.mark.parametrize("bent", [False, True])
@pytest.mark.parametrize("hand", HAND_SHAPES)
def test_random_poses_satisfy_their_constraints(rng, bent, hand):
    for _ in range(8):
        pose = random_arm_pose(rng, bent=bent, hand=hand)
        assert pose.hand == hand
        assert -0.4 <= pose.shoulder[0] <= 0.4 and -0.8 <= pose.shoulder[1] <= -0.7
        assert 0.35 <= pose.shoulder[2] <= 0.5
        if bent:
            assert np.radians(20) <= pose.elbow <= np.radians(60)
        else:
            assert pose.elbow < np.radians(5)
        tip = arm_keypoints(pose)["fingertip"]
        assert abs(tip[0]) < 0.7 and -0.5 < tip[1] < 0.5 and 0.05 <= tip[2] <= 0.35
        assert arm_mesh(pose)[0][:, 2].min() >= 0.02


def test_random_poses_are_reproducible():
    a = random_arm_pose(np.random.default_rng(7), bent=True)
    b = random_arm_pose(np.random.default_rng(7), bent=True)
    np.testing.assert_array_equal(arm_mesh(a)[0], arm_mesh(b)[0])


def test_bad_poses_are_refused():
    with pytest.raises(ValueError, match="hand"):
        ArmPose(hand="wave")
    with pytest.raises(ValueError, match="shoulder"):
        ArmPose(shoulder=(0, 1))
    with pytest.raises(ValueError, match="positive"):
        ArmPose(upper_len=0)
    with pytest.raises(RuntimeError, match="no arm pose"):
        random_arm_pose(np.random.default_rng(0), desk=(0.1, 0.1), max_tries=50)
