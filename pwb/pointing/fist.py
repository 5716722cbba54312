"""A fist's roll about its axis, from the slant of its shadow's front.

Stage: pointing, the hand model of a fist (issue 16, point 3; ``docs/pointing.md``). A
fist's pointing tip (the front of the curled middle finger's middle joint) lies 5.9 cm
below its knuckles' top (``fist_height_m``); rolled by ``r`` about its axis, it swings
across the hand, and neither view sees the joint's depth. The shadow shows the roll: the
top front edge of the fist (the knuckles' line, which casts the shadow's front: the light is
above and behind the user) runs square to the hand's axis and, for a palm-down fist, level;
rolled, one end rises and the other falls, and the shadow of that edge turns. Two effects
turn it: the hand's up leans forward wherever the arm points down (so a rolled edge's raised
end lies farther forward), and a raised end casts its shadow farther from the light. Both
are known from the hand's axis and the light, so the edge's shadow direction is predicted
for every roll and the roll is the one whose prediction matches the measured front
(:func:`fist_roll`).

The front's slant is measured in the under camera's change image (:func:`front_slope`;
its compiled twin :func:`pwb.pointing.fist_kernels.front_slope` runs in the tracker): the
shadow's centreline refitted to the midpoints of profiles across the fist 2-6 cm behind its
front's centre, and the last exit along lines parallel to it across the middle 60 % of the
fist's width; the exits' slope across is the front's slant. Fist-shaped hands only
(:func:`pwb.pointing.one_arm.arm_ray`).

On the development seeds (2024, 555, 7117, 3131: 156 fists that take the fist model) the
roll so measured follows the twin's (correlation 0.71-0.83, median error 7 degrees, the
twin's rolls spanning +-30), and moving the joint with it (about the cross-section's centre,
``fist_roll_pivot_m``; :func:`pwb.pointing.hand.fist_ray`) took those poses' median tip
error from 1.57 to 1.38 cm.
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.fist_kernels import FRONT_FRACS, GAP_PX, grids
from pwb.pointing.fist_kernels import front_slope as compiled_front_slope
from pwb.pointing.flat_hand import hand_profiles, line_exits
from pwb.pointing.limb import _line
from pwb.pointing.projection import project_points
from pwb.pointing.triangulation import shadow_of
from pwb.types import CameraModel

#: Rolls tried (rad), 1 degree apart.
_ROLLS = np.radians(np.arange(-45.0, 45.0 + 1e-9, 1.0))


def hand_frame(top_world: np.ndarray, base_world: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The palm-down hand frame of a fist: ``(axis, up, right)`` (3,) unit vectors, world.

    ``axis`` runs from ``base_world`` (the elbow, or a straight arm's shoulder) through
    ``top_world`` (the knuckles), ``up`` is the world's up made square to it, ``right =
    axis x up``. None where the axis is vertical."""
    axis = np.asarray(top_world, np.float64) - np.asarray(base_world, np.float64)
    n = float(np.linalg.norm(axis))
    if n < 1e-9:
        return None
    axis = axis / n
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    n_up = float(np.linalg.norm(up))
    if n_up < 1e-6:
        return None
    up = up / n_up
    # np.cross(axis, up), coordinate by coordinate (its products and differences, as
    # floats: the same values, without its overhead on (3,) arrays)
    (a0, a1, a2), (b0, b1, b2) = axis.tolist(), up.tolist()
    return axis, up, np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def front_slope(change: np.ndarray, centre_img: np.ndarray, dir_img: np.ndarray,
                level: float, m_per_px: float) -> tuple[float, np.ndarray] | None:
    """The slant of a fist's shadow front: ``(slope, dir)``.

    Parameters
    ----------
    change : (H, W) float32
        The under camera's normalised change image.
    centre_img : (2,) float
        The front's centre (px: where the shadow's centreline leaves it).
    dir_img : (2,) float
        The hand's rough direction in the image (toward the front).
    level : float
        Edge level of ``change``.
    m_per_px : float
        The shadow's scale there (m on the glass per px).

    Returns
    -------
    slope : float
        The front's exit along ``dir`` per pixel across (along ``(-dir[1], dir[0])``).
    dir : (2,) float64
        The centreline's unit direction it is measured against.
    None where fewer than three profiles find the fist whole or fewer than five lines
    leave its front inside the image.
    """
    img = change if change.dtype == np.float32 else change.astype(np.float32)
    d = np.asarray(dir_img, np.float64)
    n = math.hypot(float(d[0]), float(d[1]))
    if n < 1e-9 or m_per_px <= 0:
        return None
    d = d / n
    c = np.asarray(centre_img, np.float64)
    ts, ss, ks = grids(float(m_per_px))
    ns, mid = len(ss), len(ss) // 2
    idx = np.arange(ns)
    width = 0.0
    for _ in range(2):  # the centreline refitted to the profiles' midpoints, twice
        _, _, _, run = hand_profiles(img, c, d, level, ts, ss, GAP_PX)
        gap = ~run
        left = np.where(gap & (idx[None] < mid), idx[None], -1).max(axis=1)
        right = np.where(gap & (idx[None] > mid), idx[None], ns).min(axis=1)
        rows = np.flatnonzero(run[:, mid] & (left >= 0) & (right < ns))
        if len(rows) < 3:
            return None
        lo, hi = ss[left[rows] + 1], ss[right[rows] - 1]
        width = float(np.median(hi - lo))
        perp = np.array([-d[1], d[0]])
        mids = c + ts[rows, None] * d + (0.5 * (lo + hi))[:, None] * perp
        m0, u = _line(mids)  # the midpoints' principal axis
        if u @ d < 0:
            u = -u
        d = u
        c = m0 + ((c - m0) @ u) * u
    offs = FRONT_FRACS * width
    _, kk, ok = line_exits(img, c, d, level, offs, ks)
    if int(ok.sum()) < 5:
        return None
    x, y = offs[ok], kk[ok]  # the exits' least-squares slope (0.25 px per sample)
    x = x - x.mean()
    slope = 0.25 * float(x @ (y - y.mean())) / max(float(x @ x), 1e-12)
    return slope, d


def fist_roll(change: np.ndarray, under_model: CameraModel, top_world: np.ndarray,
              base_world: np.ndarray, centre_desk: np.ndarray, light_world: np.ndarray,
              *, desk_z: float = 0.0, params: Pointing = POINTING) -> float:
    """A fist's roll about its axis (rad, > 0: its up turned toward its right, as
    ``twin.arm``'s roll), from its shadow's front (module header); 0 where the front's
    slant is not measured.

    Parameters
    ----------
    change : (H, W) float32
        The under camera's normalised change image.
    under_model : CameraModel
    top_world, base_world : (3,) float
        The knuckles' top (the views' common point) and the forearm's far end behind it
        (the elbow, or a straight arm's anchor): the hand's axis.
    centre_desk : (3,) float
        The shadow's front centre on the glass (world m).
    light_world : (3,) float
    """
    frame = hand_frame(top_world, base_world)
    if frame is None:
        return 0.0
    axis, up, right = frame
    top = np.asarray(top_world, np.float64)
    pts = shadow_of(np.stack([top, top - 0.1 * axis]), light_world, desk_z)
    im = project_points(under_model, pts)
    dir_img = im[0] - im[1]
    px = float(np.linalg.norm(dir_img))
    if px < 1e-6:
        return 0.0
    m_per_px = float(np.linalg.norm(pts[0] - pts[1])) / px
    centre_img = project_points(under_model, np.asarray(centre_desk, np.float64)[None])[0]
    got = compiled_front_slope(change, centre_img, dir_img, 1.0 - params.shadow_level,
                               m_per_px)
    if got is None:
        return 0.0
    slope, d = got
    # the knuckles' line rolled by each r, its shadow from the top, in the image
    edges = np.cos(_ROLLS)[:, None] * right - np.sin(_ROLLS)[:, None] * up
    ends = project_points(under_model, shadow_of(
        np.concatenate([top[None], top + 0.03 * edges]), light_world, desk_z))
    v = ends[1:] - ends[0]
    across = v @ np.array([-d[1], d[0]])
    with np.errstate(divide="ignore", invalid="ignore"):
        pred = np.where(np.abs(across) > 1e-9, (v @ d) / across, np.inf)
    r = float(_ROLLS[int(np.argmin(np.abs(pred - slope)))])
    return max(-params.fist_roll_max, min(params.fist_roll_max, r))
