"""The body model's upper arm: its 3D axis from the two views, the shoulder behind it.

Stage: pointing, 3D; pure geometry (split from :mod:`pwb.pointing.triangulation`, which
uses it for bent arms). The upper arm's axis is where the side camera's axis plane (fitted
to the upper arm's edges in the side image) meets the light's plane through the shadow's
straight stretch (:func:`upper_arm_axis`); the body model (``upper_arm_m``,
``forearm_hand_m``) puts the elbow on that axis at the forearm's reach from the pointing
tip and the shoulder an upper arm behind it (:func:`shoulder_point`).
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.plane_kernels import axis_plane
from pwb.pointing.tri_kernels import _f64, _floats3
from pwb.pointing.tri_kernels import light_axis_plane as _light_axis_plane

__all__ = ["shoulder_point", "upper_arm_axis"]


def upper_arm_axis(side_normal: np.ndarray, side_center: np.ndarray,
                   light_world: np.ndarray, axis_left_desk: np.ndarray,
                   axis_right_desk: np.ndarray, origin_desk: np.ndarray,
                   toward_world: np.ndarray, near_world: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The upper arm's 3D axis: where the side camera's axis plane and the light's meet.

    The axis lies in the side camera's axis plane (normal ``side_normal``) and in the
    light's: the plane through the light and the shadow's straight stretch, fitted to its
    edges on the glass (:func:`pwb.pointing.arm_axis.axis_plane` with the light as the
    centre); it runs along their intersection, toward ``toward_world``. Its point given is
    the one nearest ``near_world`` (the upper-arm point): the point of both planes nearest
    it.

    Parameters
    ----------
    side_normal : (3,) float
        Unit normal of the side camera's axis plane, which holds ``side_center`` (m).

    Returns
    -------
    (point_world, direction) : ((3,) float64, (3,) float64)
        The point is ``near_world`` itself where the planes are (nearly) parallel.
    """
    L = np.asarray(light_world, np.float64)
    lx, ly, lz = L.tolist()
    b0, b1, b2, ok = _light_axis_plane(_f64(axis_left_desk), _f64(axis_right_desk), lx, ly,
                                       lz, *_floats3(origin_desk))
    if not ok:  # the reference fit
        b0, b1, b2 = axis_plane(L, np.asarray(axis_left_desk) - L,
                                np.asarray(axis_right_desk) - L,
                                np.asarray(origin_desk, np.float64) - L).tolist()
    a0, a1, a2 = _floats3(side_normal)
    dx, dy, dz = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0  # np.cross
    sin_ab = math.sqrt(dx * dx + dy * dy + dz * dz)
    d = np.array([dx, dy, dz]) / max(sin_ab, 1e-12)
    if d @ toward_world < 0:
        d = -d
    p = np.asarray(near_world, np.float64)
    if sin_ab < 1e-3:
        return p, d
    # min |x - p| with a . x = a . c and b . x = b . L (a, b unit): x = p - s a - t b
    px, py, pz = p.tolist()
    cx, cy, cz = (float(v) for v in side_center)
    ra = a0 * (px - cx) + a1 * (py - cy) + a2 * (pz - cz)
    rb = b0 * (px - lx) + b1 * (py - ly) + b2 * (pz - lz)
    ab = a0 * b0 + a1 * b1 + a2 * b2
    det = 1.0 - ab * ab
    s_a, t_b = (ra - ab * rb) / det, (rb - ab * ra) / det
    return np.array([px - s_a * a0 - t_b * b0, py - s_a * a1 - t_b * b1,
                     pz - s_a * a2 - t_b * b2]), d


def _max_turn(params: Pointing) -> float:
    """The largest angle (rad) between the upper arm and the shoulder-tip line that the
    body model gives: at the elbow's largest flexion for pointing, ``elbow_max_flexion``
    (beyond it the measured axis is not the upper arm's: the shadow's straight stretch
    was the forearm's)."""
    f, u, a = params.forearm_hand_m, params.upper_arm_m, params.elbow_max_flexion
    return math.atan2(f * math.sin(a), u + f * math.cos(a))


def shoulder_point(arm_world: np.ndarray, up_dir: np.ndarray, tip_world: np.ndarray, *,
                   params: Pointing = POINTING, forearm_m: float | None = None
                   ) -> np.ndarray | None:
    """The shoulder of a bent arm from a point and the direction of its upper arm's axis.

    The body model (``upper_arm_m``, ``forearm_hand_m``): the elbow ``E = A + s u`` lies
    on the axis ``forearm_hand_m`` from the pointing tip ``T`` (the root nearer ``A`` of
    ``|A + s u - T| = l_f``), the shoulder ``upper_arm_m`` behind the elbow.
    ``forearm_m`` replaces ``forearm_hand_m`` (a fist: its knuckles, ``forearm_fist_m``).

    Returns
    -------
    shoulder_world : (3,) float64 or None
        None when ``A`` lies beyond the elbow (``s <= 0``: the point is on the forearm) or
        no elbow fits (the tip is farther from the axis than ``forearm_hand_m``).
    """
    (ax, ay, az), (tx, ty, tz), (ux, uy, uz) = (_floats3(arm_world), _floats3(tip_world),
                                                _floats3(up_dir))
    wx, wy, wz = tx - ax, ty - ay, tz - az
    b = ux * wx + uy * wy + uz * wz
    reach = params.forearm_hand_m if forearm_m is None else forearm_m
    disc = b * b - (wx * wx + wy * wy + wz * wz) + reach ** 2
    if disc < 0:
        return None
    s = b - math.sqrt(disc)
    if s <= 0:
        return None
    f = s - params.upper_arm_m
    return np.array([ax + f * ux, ay + f * uy, az + f * uz])
