"""The side view's fingertip as the end of the finger's own axis (issue 16).

Stage: pointing, 2D analysis of the side frame, for arms the side view shows bent.
:func:`pwb.pointing.side_view.tip_on_line` takes the arm pixel farthest from the
upper-arm point; on a bent arm the finger turns from that direction, and the pixel lies
off the finger's axis on its rounded end. :func:`finger_axis_tip` takes the farthest
pixel along the finger's own direction, :func:`mass_direction` (the principal axis of the
change image's mass in a small disc behind the tip; compiled, its reference
:func:`mass_direction_reference`). Used by :func:`pwb.pointing.one_arm.arm_ray` where the
shoulder model's gate opens.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np
from numba import njit

from pwb.config import POINTING, Pointing
from pwb.pointing.line_kernels import local_tip as _local_tip


def finger_axis_tip(change: np.ndarray, tip_img: np.ndarray, from_img: np.ndarray,
                    params: Pointing = POINTING) -> np.ndarray | None:
    """The side fingertip as the end of the finger's own axis, not of the arm's.

    :func:`pwb.pointing.side_view.tip_on_line` takes the arm pixel farthest from the
    upper-arm point: on the finger's rounded end that is the point facing the upper arm,
    off the finger's axis by the finger's radius times the sine of the angle between the
    finger and that direction (a bent arm's forearm and finger point 10-30 degrees above
    the shoulder-tip line: 2-4 mm below the truth's tip, which is the end of the finger's
    axis). Here the finger's direction is the principal axis of the change image's mass
    within ``finger_axis_px`` of the point that far behind ``tip_img``
    (:func:`mass_direction`: a finger 3-4 px wide in the side view leaves too few whole
    pixels for :func:`pwb.pointing.side_view.local_direction`'s count), and the tip is the
    arm pixel near ``tip_img`` farthest along it, refined to sub-pixel.

    Parameters
    ----------
    change : (H, W) float32
        The side change image.
    tip_img, from_img : (2,) float
        The side tip found first and the upper-arm point's image (side pixels).

    Returns
    -------
    tip_img : (2,) float64 or None
        None where the finger's direction is not found (round: the finger points at the
        camera) or turns from the upper arm's direction by more than ``finger_max_turn``.
    """
    r = params.finger_axis_px
    if r <= 0:
        return None
    tip = np.asarray(tip_img, np.float64)
    u = tip - np.asarray(from_img, np.float64)
    u /= max(math.hypot(float(u[0]), float(u[1])), 1e-9)
    d = mass_direction(change, tip - r * u, r)
    if d is None:
        return None
    if d @ u < 0:
        d = -d
    if d @ u < math.cos(params.finger_max_turn):
        return None
    return _local_tip(change, tip, tip - 1000.0 * d, params.side_level,
                      radius_px=params.side_tip_radius_px)


def mass_direction(change: np.ndarray, at_img: np.ndarray, radius_px: float
                   ) -> np.ndarray | None:
    """(2,) unit principal axis of the change image's mass within ``radius_px`` of
    ``at_img`` (sign arbitrary), compiled: :func:`mass_direction_reference` (the same
    definition in OpenCV calls, 4-6 times slower) gives the same axis to float rounding.

    Parameters
    ----------
    change : (H, W) float32
        The change image, in [0, 1] (as :func:`pwb.pointing.side_view.side_change` clips
        it).
    at_img : (2,) float
        The disc's centre (px).
    radius_px : float

    Returns
    -------
    direction : (2,) float64 or None
        None where the disc leaves the image, is round (the two moments within 20 %) or
        holds less than five pixels' mass.
    """
    ok, th = _mass_axis(change, float(at_img[0]), float(at_img[1]), float(radius_px))
    if not ok:
        return None
    return np.array([math.cos(th), math.sin(th)])


@njit(cache=True)
def _mass_axis(img, x0, y0, radius_px):
    """``(found, angle)`` of :func:`mass_direction`: the same sums in one pass."""
    h, w = img.shape
    r = int(math.ceil(radius_px)) + 1
    xa, ya = int(x0) - r, int(y0) - r
    n = 2 * r + 2
    if xa < 0 or ya < 0 or xa + n > w or ya + n > h:
        return False, 0.0
    fx, fy = np.float32(x0 - xa), np.float32(y0 - ya)
    edge = np.float32(radius_px + 0.5)
    m0 = m1x = m1y = sxx = sxy = syy = 0.0
    for j in range(n):
        for i in range(n):
            dx, dy = np.float32(i) - fx, np.float32(j) - fy
            inside = min(max(edge - np.float32(math.sqrt(dx * dx + dy * dy)), np.float32(0.0)),
                         np.float32(1.0))
            v = float(np.float32(img[ya + j, xa + i] * inside))
            m0 += v
            m1x += v * i
            m1y += v * j
            sxx += v * i * i
            sxy += v * i * j
            syy += v * j * j
    if m0 < 5.0:
        return False, 0.0
    cx, cy = m1x / m0, m1y / m0
    a = sxx - m1x * cx
    b = sxy - m1x * cy
    c = syy - m1y * cy
    half = 0.5 * math.hypot(a - c, 2.0 * b)
    lo, hi = 0.5 * (a + c) - half, 0.5 * (a + c) + half
    if hi < 1.2 * max(lo, 1e-9):
        return False, 0.0
    return True, 0.5 * math.atan2(2.0 * b, a - c)


def mass_direction_reference(change: np.ndarray, at_img: np.ndarray, radius_px: float
                             ) -> np.ndarray | None:
    """:func:`mass_direction` in OpenCV calls: the readable definition, and the reference
    its compiled body is tested against. (2,) unit principal axis of the change image's
    mass within ``radius_px`` of
    ``at_img`` (sign arbitrary): :func:`pwb.pointing.side_view.local_direction` with every
    pixel weighted by its change (in [0, 1], as :func:`pwb.pointing.side_view.side_change`
    clips it) and by how much of it lies inside the disc, so that the silhouette's partly
    covered edge pixels place a finger 3-4 px wide to a fraction of a pixel.

    Returns
    -------
    direction : (2,) float64 or None
        None where the disc leaves the image, is round (the two moments within 20 %) or
        holds less than five pixels' mass.
    """
    h, w = change.shape
    x0, y0 = float(at_img[0]), float(at_img[1])
    r = int(math.ceil(radius_px)) + 1
    xa, ya = int(x0) - r, int(y0) - r
    if xa < 0 or ya < 0 or xa + 2 * r + 2 > w or ya + 2 * r + 2 > h:
        return None
    win = change[ya:ya + 2 * r + 2, xa:xa + 2 * r + 2]
    gx, gy = _grid(2 * r + 2)
    dist = cv2.magnitude(cv2.subtract(gx, x0 - xa), cv2.subtract(gy, y0 - ya))
    inside = cv2.min(cv2.max(cv2.subtract(radius_px + 0.5, dist), 0.0), 1.0)
    m = cv2.moments(cv2.multiply(win, inside))
    if m["m00"] < 5.0:
        return None
    a, b, c = m["mu20"], m["mu11"], m["mu02"]
    half = 0.5 * math.hypot(a - c, 2.0 * b)
    lo, hi = 0.5 * (a + c) - half, 0.5 * (a + c) + half
    if hi < 1.2 * max(lo, 1e-9):
        return None
    th = 0.5 * math.atan2(2.0 * b, a - c)
    return np.array([math.cos(th), math.sin(th)])


@lru_cache(maxsize=8)
def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) float32 column and row indices (read-only)."""
    gy, gx = np.mgrid[0:n, 0:n].astype(np.float32)
    gx.flags.writeable = gy.flags.writeable = False
    return gx, gy
