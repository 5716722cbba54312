"""Natural hands and two users (issue 16, points 3 and 4): a flat hand's tip on its shadow
tip's light ray, every exit of a light line, one side-view hand per arm."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pwb.pointing.observations import ShadowArm, SideArm
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.triangulation import shadow_of

LIGHT = np.array([0.0, -1.0, 2.0])


@pytest.fixture
def side(rig):
    return rig.side_camera.model(dist=np.array([-0.05, 0.01, 0, 0, 0]))


def test_light_ray_tip_is_the_shadow_tips_ray_at_the_side_views_height(side):
    from pwb.pointing.hand import light_ray_tip

    arm = np.array([0.05, -0.55, 0.38])
    tip = np.array([-0.20, 0.10, 0.15])  # the middle fingertip
    o, f = shadow_of(np.stack([arm, tip]), LIGHT)
    # the side view's extreme is another finger's end, 2 cm beside it at the same height
    other = tip + np.array([0.0, 0.02, 0.0])
    d0 = (other - arm) / np.linalg.norm(other - arm)
    ray = PointingRay(True, "", 0.0, other, arm, d0, desk_cursor(other, d0), 0.5, 0.0,
                      "shadow_origin")
    region = None  # not read
    shadow_arm = ShadowArm(region, o, f, 0.1, True)
    side_arm = SideArm(side.project(arm[None])[0], side.project(other[None])[0])
    out = light_ray_tip(ray, shadow_arm, side_arm, side, LIGHT)
    assert out.ok and out.arm_source == "shadow_origin"
    # on the light's ray through the shadow's tip: its shadow is that tip exactly
    assert np.linalg.norm(shadow_of(out.fingertip_world[None], LIGHT)[0][:2] - f[:2]) < 1e-9
    # nearer the modelled tip than the side view's point (2 cm off): about half of that
    # offset is across both rays and stays, at the fingers' common height
    assert np.linalg.norm(out.fingertip_world - tip) < 0.6 * np.linalg.norm(other - tip)
    assert abs(out.fingertip_world[2] - tip[2]) < 0.01
    d = out.fingertip_world - arm
    assert np.allclose(out.direction_world, d / np.linalg.norm(d))
    # a body model's anchor was placed from the old tip: left alone
    model = PointingRay(True, "", 0.0, other, arm, d0, None, 0.5, 0.0, "shoulder_model")
    assert light_ray_tip(model, shadow_arm, side_arm, side, LIGHT) is model
    # rays passing far apart (the side tip on another arm): left alone
    far = SideArm(side_arm.origin_img, side.project((tip + [0, 0, 0.2])[None])[0])
    assert light_ray_tip(ray, shadow_arm, far, side, LIGHT) is ray


def test_line_exits_finds_every_run_end_in_order():
    from pwb.pointing.continuity import line_exits

    img = np.zeros((100, 200), np.float32)
    cv2.rectangle(img, (40, 0), (59, 99), 1.0, thickness=-1)  # a hand
    cv2.rectangle(img, (120, 0), (129, 99), 1.0, thickness=-1)  # the other user's
    img = cv2.GaussianBlur(img, (3, 3), 0.7)
    line = np.stack([np.linspace(10, 190, 721), np.full(721, 50.0)], axis=1)
    exits = line_exits(img, line, 0.5)
    assert len(exits) == 2
    xs = np.interp(exits, np.arange(len(line)), line[:, 0])
    assert abs(xs[0] - 59.5) < 0.3 and abs(xs[1] - 129.5) < 0.3
    # a run cut by the line's end gives none
    assert len(line_exits(img, line[:300], 0.5)) == 1 and len(line_exits(img, line[:190], 0.5)) == 0


def test_nearest_to_gives_the_index_of_the_nearest_ok_ray():
    """Continuity's pick among a light line's exits: an index (the tracker took the ray's
    place with ``list.index``, which compares rays' arrays with ``==`` and raised where the
    pick was not the first candidate: the two-user benchmark on pose seed 555)."""
    from pwb.pointing.continuity import nearest_to

    def ray(tip):
        tip = np.asarray(tip, np.float64)
        return PointingRay(True, "", 0.0, tip, np.zeros(3), np.array([0.0, 1.0, 0.0]), None,
                           0.5, 0.0, "shadow_origin")

    prev = np.array([0.1, 0.0, 0.1])
    rays = [ray([0.3, 0.0, 0.1]), PointingRay.failed("inconsistent", 0.0),
            ray([0.12, 0.0, 0.1]), ray([0.14, 0.0, 0.1])]
    assert nearest_to(rays, prev, 0.07) == 2
    assert nearest_to(rays[:2], prev, 0.07) is None  # the only ok one jumped too far
