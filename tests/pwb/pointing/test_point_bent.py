"""A bent arm's pieces on synthetic data: the finger's direction and tip in the side view,
the upper arm's 3D axis through its point nearest the upper-arm point (issue 16)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pwb.config import POINTING
from pwb.pointing.finger import finger_axis_tip, mass_direction, mass_direction_reference
from pwb.pointing.upper_arm import upper_arm_axis

SCALE = 16  # drawn at 16x and averaged down: partly covered edge pixels, as rendered


def _finger(p0, p1, width_px: float, shape=(120, 160)) -> np.ndarray:
    """A capsule (round ends) from ``p0`` to ``p1``, its change image in [0, 1]."""
    big = np.zeros((shape[0] * SCALE, shape[1] * SCALE), np.uint8)
    a = tuple(int(round((v + 0.5) * SCALE)) for v in p0)
    b = tuple(int(round((v + 0.5) * SCALE)) for v in p1)
    cv2.line(big, a, b, 255, thickness=int(round(width_px * SCALE)))
    return cv2.resize(big.astype(np.float32) / 255.0, (shape[1], shape[0]),
                      interpolation=cv2.INTER_AREA)


def test_mass_direction_places_a_thin_fingers_axis():
    for deg in (0.0, 17.0, 38.0, 71.0, 124.0):
        u = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        img = _finger((80 - 30 * u[0], 60 - 30 * u[1]), (80 + 30 * u[0], 60 + 30 * u[1]), 3.5)
        d = mass_direction(img, np.array([80.3, 60.2]), 3.0)
        assert d is not None
        assert abs(float(d @ u)) > math.cos(math.radians(2.0)), deg
    # a round blob has no direction; a disc leaving the image none either
    blob = np.zeros((120, 160), np.float32)
    cv2.circle(blob, (80, 60), 6, 1.0, -1)
    assert mass_direction(blob, np.array([80.0, 60.0]), 3.0) is None
    assert mass_direction(blob, np.array([1.0, 60.0]), 3.0) is None


def test_compiled_mass_direction_is_the_reference():
    rng = np.random.default_rng(7)
    img = _finger((20, 30), (140, 90), 3.5)
    img = np.clip(img + rng.normal(0.0, 0.03, img.shape), 0.0, 1.0).astype(np.float32)
    for _ in range(300):
        x = rng.uniform(0.0, 160.0)
        p = np.array([x, 30 + (x - 20) * 0.5 + rng.uniform(-4, 4)])
        a, b = mass_direction_reference(img, p, 3.0), mass_direction(img, p, 3.0)
        assert (a is None) == (b is None)
        if a is not None:
            assert abs(float(a @ b)) > 1.0 - 1e-9


def test_finger_axis_tip_is_the_end_of_the_fingers_axis():
    # a finger 3.5 px wide turned 25 degrees from the direction to the upper arm's point:
    # the pixel farthest from that point lies off the finger's axis, the axis tip on it
    end = np.array([110.0, 50.0])
    f = np.array([math.cos(math.radians(-25.0)), math.sin(math.radians(-25.0))])
    img = _finger(end - 22 * f, end, 3.5)
    from_img = np.array([10.0, 50.0])  # the upper-arm point, along +u from the finger
    tip_end = end + 1.75 * f  # the end of the capsule's axis, on its outline
    tip = finger_axis_tip(img, end + 1.75 * np.array([1.0, 0.0]), from_img, POINTING)
    assert tip is not None
    assert np.linalg.norm(tip - tip_end) < 0.5
    off = tip - tip_end
    assert abs(float(off[0] * -f[1] + off[1] * f[0])) < 0.35  # across the finger


def test_upper_arm_axis_point_lies_on_both_planes_nearest_the_point():
    rng = np.random.default_rng(3)
    light = np.array([0.0, -1.0, 2.0])
    cam = np.array([1.3, 0.0, 0.4])
    for _ in range(20):
        # a true axis through a shoulder, its side plane through the camera, its light
        # plane through the light and its shadow's two edges on the glass
        s = rng.uniform([-0.3, -0.8, 0.35], [0.3, -0.7, 0.5])
        u = rng.normal(size=3) * (0.3, 1, 0.3) + (0, 1.0, -0.6)
        u /= np.linalg.norm(u)
        n_s = np.cross(u, s - cam)
        n_s /= np.linalg.norm(n_s)
        pts = s + np.outer(np.linspace(0.05, 0.25, 6), u)
        shadow = light + (pts - light) * ((0.0 - light[2]) / (pts[:, 2] - light[2]))[:, None]
        across = np.cross(shadow[-1] - shadow[0], (0, 0, 1.0))
        across = 0.04 * across / np.linalg.norm(across)
        left, right = shadow + across, shadow - across
        near = s + 0.1 * u + 0.01 * np.cross(u, n_s)  # 1 cm off the axis
        p, d = upper_arm_axis(n_s, cam, light, left, right, shadow[0], u, near)
        assert float(d @ u) > math.cos(math.radians(0.5))
        # on the axis (to the light plane's fit: the bisector of the edges' planes, 0.1 mm
        # from the midline's here), and the point of it nearest ``near``
        assert np.linalg.norm(np.cross(p - s, u)) < 5e-4
        assert abs(float((near - p) @ d)) < 1e-9
