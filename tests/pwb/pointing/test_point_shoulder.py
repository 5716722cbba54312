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
