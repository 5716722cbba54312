"""The limb's straight stretch and the hand's far-end centre, on synthetic silhouettes."""

from __future__ import annotations

import cv2
import numpy as np

from pwb.pointing.limb import far_end_centre, limb_edges


def _band(img, p0, p1, width):
    cv2.line(img, tuple(int(round(v)) for v in p0), tuple(int(round(v)) for v in p1), 1.0,
             thickness=width)


def test_limb_edges_keep_the_straight_stretch_of_a_bent_limb():
    img = np.zeros((240, 320), np.float32)
    # from the top border obliquely down to an elbow, then turning sharply
    elbow = np.array([160.0 + 40 * np.cos(1.0), 40 * np.sin(1.0) * 1.5])
    _band(img, (160, -10), elbow, 15)
    _band(img, elbow, elbow + (90, 10), 13)
    img = cv2.GaussianBlur(img, (3, 3), 0.7)
    true_dir = (elbow - (160, -10)) / np.linalg.norm(elbow - (160, -10))
    # the first direction is off (toward the far end): the fit finds the upper limb's
    out = limb_edges(img, np.array([164.0, 0.0]), elbow + (90, 10) - (164, 0), 0.5,
                     t_range=(2.0, 80.0), half_width_px=30.0)
    assert out is not None
    left, right, d = out
    assert len(left) >= 5 and len(left) == len(right)
    assert abs(float(d @ true_dir)) > np.cos(np.radians(3))
    # every kept profile lies before the elbow
    assert np.all(0.5 * (left + right)[:, 1] < elbow[1])


def test_far_end_centre_is_the_middle_of_a_wide_hand_not_its_extreme():
    img = np.zeros((240, 320), np.float32)
    # an arm coming down, a palm and four fingers; the index (left) is the longest here
    _band(img, (160, 0), (160, 120), 18)
    cv2.rectangle(img, (146, 115), (174, 135), 1.0, thickness=-1)
    for x, length in ((149, 30), (156, 26), (163, 24), (170, 16)):  # touching fingers
        _band(img, (x, 130), (x, 130 + length), 7)
    img = cv2.GaussianBlur(img, (3, 3), 0.7)
    ys, xs = np.nonzero(img > 0.5)
    extreme = np.array([xs[np.argmax(ys)], ys.max()], float)  # the index finger's end
    assert extreme[0] < 153
    c = far_end_centre(img, extreme, np.array([0.0, 1.0]), 0.5, back_px=(16.0, 28.0),
                       half_width_px=30.0, max_shift_px=15.0)
    assert c is not None
    # on the hand's centreline (x ~ 159.5, in the second finger), at that finger's end
    assert abs(c[0] - 159.5) < 1.5
    assert 155 < c[1] < 161
    # a single finger: its own tip
    img2 = np.zeros((240, 320), np.float32)
    _band(img2, (100, 0), (100, 150), 5)
    img2 = cv2.GaussianBlur(img2, (3, 3), 0.7)
    ys, xs = np.nonzero(img2 > 0.5)
    c2 = far_end_centre(img2, np.array([100.0, ys.max()]), np.array([0.0, 1.0]), 0.5,
                        back_px=(16.0, 28.0), half_width_px=30.0,
                        max_shift_px=15.0)
    assert c2 is not None and abs(c2[0] - 100) < 0.5 and abs(c2[1] - ys.max()) < 1.0
