"""The forearm-only arm's shoulder from the side view (pwb.pointing.shoulder): its searches
on drawn silhouettes (the rendered pose is in test_point_render.py)."""

import math

import numpy as np
import pytest

from pwb.config import POINTING
from pwb.pointing.ray import PointingRay
from pwb.pointing.shoulder import _meet, forearm_only, run_length, turn_direction


def _bent_silhouette():
    """(80, 120) float32 change image: a bar from (100, 60) left to (50, 60) (a forearm),
    turning up-left there to (20, 20) (an upper arm), 7 px wide each."""
    img = np.zeros((80, 120), np.float32)
    yy, xx = np.mgrid[0:80, 0:120]
    for (x0, y0), (x1, y1) in (((100.0, 60.0), (50.0, 60.0)), ((50.0, 60.0), (20.0, 20.0))):
        d = np.array([x1 - x0, y1 - y0])
        length = np.linalg.norm(d)
        d /= length
        t = (xx - x0) * d[0] + (yy - y0) * d[1]
        s = -(xx - x0) * d[1] + (yy - y0) * d[0]
        img[(t >= -3) & (t <= length + 3) & (np.abs(s) <= 3.5)] = 1.0
    return img


def test_run_length_stops_at_the_outline():
    img = _bent_silhouette()
    assert run_length(img, np.array([90.0, 60.0]), np.array([-1.0, 0.0]), 0.5, 200.0) == 44
    assert run_length(img, np.array([90.0, 60.0]), np.array([0.0, 1.0]), 0.5, 200.0) == 3
    assert run_length(img, np.array([90.0, 60.0]), np.array([-1.0, 0.0]), 0.5, 10.0) == 10


@pytest.mark.parametrize("compiled", [True, False])
def test_turn_direction_finds_the_upper_arm(compiled):
    img = _bent_silhouette()
    u = turn_direction(img, np.array([50.0, 60.0]), np.array([-1.0, 0.0]), 0.5,
                       min_turn=0.17, max_px=160.0, compiled=compiled)
    want = np.array([-30.0, -40.0]) / 50.0
    assert u is not None and math.degrees(math.acos(float(u @ want))) < 4.0
    # straight on is the longest: no turn
    assert turn_direction(img, np.array([95.0, 60.0]), np.array([-1.0, 0.0]), 0.5,
                          min_turn=0.17, max_px=30.0, compiled=compiled) is None


def test_turn_direction_twin_matches_its_reference():
    rng = np.random.default_rng(3)
    img = _bent_silhouette()
    for _ in range(40):
        at = rng.uniform([10, 10], [110, 70])
        a = rng.uniform(-math.pi, math.pi)
        back = np.array([math.cos(a), math.sin(a)])
        r = turn_direction(img, at, back, 0.5, min_turn=0.17, max_px=80.0, compiled=False)
        c = turn_direction(img, at, back, 0.5, min_turn=0.17, max_px=80.0)
        assert (r is None) == (c is None)
        if r is not None:
            assert np.allclose(r, c, atol=1e-12)


def test_meet_of_two_midlines():
    p = _meet(np.array([100.0, 60.0]), np.array([-1.0, 0.0]), np.array([20.0, 20.0]),
              np.array([0.6, 0.8]))
    assert np.allclose(p, [50.0, 60.0])
    assert _meet(np.zeros(2), np.array([1.0, 0.0]), np.ones(2), np.array([1.0, 0.0])) is None


def test_forearm_only_is_told_by_the_anchors_distance_to_the_tip():
    tip = np.array([0.0, 0.0, 0.2])

    def ray(anchor_m):
        arm = tip - np.array([0.0, anchor_m, 0.0])
        return PointingRay(True, "", 0.0, tip, arm, np.array([0.0, 1.0, 0.0]), None, 0.5, 0.0,
                           "shadow_origin")

    assert forearm_only(ray(0.40))
    assert not forearm_only(ray(POINTING.forearm_hand_m + POINTING.shoulder_anchor_margin_m
                                + 0.01))
    assert not forearm_only(PointingRay.failed("parallel", 0.0))


def test_end_on_elbow_is_on_both_planes_and_the_forearms_sphere():
    """A forearm pointing at the side camera: the elbow where the light's plane of its
    shadow and the side view's upper-arm plane meet, ``forearm_hand_m`` from the tip, the
    point farther from the camera."""
    from pwb.pointing.shoulder import end_on_elbow

    light = np.array([0.0, -1.2, 2.0])
    cam = np.array([1.3, 0.0, 0.4])
    tip = np.array([0.3, 0.05, 0.2])
    d = np.array([-0.85, -0.3, 0.25])
    elbow = tip + POINTING.forearm_hand_m * d / np.linalg.norm(d)
    anchor = tip + 0.8 * (elbow - tip) + 0.3 * (light - tip)  # on the light's plane
    shoulder = elbow + np.array([0.05, -0.1, 0.28])
    normal = np.cross(elbow - cam, shoulder - cam)  # the upper arm's plane through cam
    got = end_on_elbow(tip, anchor, light, cam, normal)
    assert got is not None and np.linalg.norm(got - elbow) < 1e-9
    # the planes parallel: none
    n_light = np.cross(anchor - light, tip - light)
    assert end_on_elbow(tip, anchor, light, cam, n_light) is None


def test_pick_root_drops_a_shoulder_beyond_the_largest_flexion():
    from pwb.pointing.shoulder import pick_root

    tip = np.array([0.0, 0.45, 0.0])
    elbow = np.zeros(3)
    ahead = np.array([0.0, 0.28, -0.1])  # upper arm turned back along the forearm
    behind = np.array([0.0, -0.25, -0.16])  # flexed ~33 degrees
    # the width alone would choose the first (nearer its prediction)
    assert pick_root([ahead, behind], [20.0, 16.0], 19.5, elbow, tip) == 1
    assert pick_root([behind, behind], [20.0, 16.0], 19.5, elbow, tip) == 0
    assert pick_root([ahead, ahead], [20.0, 16.0], 19.5, elbow, tip) is None


def test_a_straight_models_shoulder_is_not_moved():
    """A body model whose arm bends by less than ``shoulder_min_bend`` keeps its shoulder
    (no image is looked at: the change image here is None)."""
    from pwb.pointing.seen_shoulder import snapped_shoulder_ray

    tip = np.array([0.0, 0.3, 0.2])
    shoulder = np.array([0.0, -0.45, 0.45])
    elbow = shoulder + 0.3 * (tip - shoulder) / np.linalg.norm(tip - shoulder)
    ray = PointingRay(True, "", 0.0, tip, shoulder, np.array([0.0, 1.0, 0.0]), None, 0.5,
                      0.0, "shoulder_model", elbow_world=elbow + np.array([0.0, 0.0, 0.02]))
    assert snapped_shoulder_ray(ray, None, None, None) is ray
