"""The pointing result: a 3D selection ray with its cursor on the desk, or why there is none.

Stage: pointing, output. A :class:`PointingRay` is what the gesture stage hands to the
interface: the 3D fingertip, a 3D point on the upper arm, the unit pointing direction and
its intersection with the glass (the cursor). A ray that cannot be trusted is never
returned as a wrong one: ``ok`` is False and ``reason`` names one of :data:`REASONS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pwb.pointing.frozen import fast_init

#: Why no ray was produced. Each maps to a sentence for logs and the CLI.
REASONS = {
    "no_arm": "no region of change in the image",
    "not_at_border": "a region of change touches no border (an object on the desk?)",
    "merged_arms": "one region touches the border twice (two arms merged)",
    "ambiguous": "several arms or users; the views cannot be matched one to one",
    "no_shadow_arm": "the side camera sees an arm but the shadow frame shows none",
    "no_side_arm": "the shadow frame shows an arm but the side camera sees none",
    "too_short": "the arm is too short in one image to give a direction",
    "parallel": "a side-camera ray is nearly parallel to the shadow plane",
    "behind": "the intersection lies behind the side camera or outside the light's side",
    "inconsistent": "the two views do not describe the same arm",
    "no_data": "no frame from one camera yet",
}


@fast_init
@dataclass(frozen=True)
class PointingRay:
    """One arm's 3D pointing ray at one time (world metres, see :mod:`pwb.types`).

    Attributes
    ----------
    ok : bool
        Whether the geometry is trustworthy; all arrays are None when not.
    reason : str
        ``""`` when ok, else a key of :data:`REASONS`.
    timestamp : float
        Time (s, backend clock) the ray describes.
    fingertip_world : (3,) float64 or None
        The 3D fingertip.
    arm_world : (3,) float64 or None
        The ray's anchor on the body: a 3D point on the upper arm, or for a bent arm the
        body model's shoulder (``arm_source``; the pointing model of ``docs/pointing.md``
        runs from the shoulder to the pointing tip).
    direction_world : (3,) float64 or None
        Unit vector from ``arm_world`` to ``fingertip_world``.
    cursor_desk : (3,) float64 or None
        Where the ray meets the glass; None when it points up or along the glass.
    ray_plane_angle : float
        Smallest angle (rad) between a side ray and the shadow plane: the conditioning.
    tip_mismatch_m : float
        Distance between the 3D fingertip's shadow and the observed shadow fingertip.
    arm_source : str
        Where ``arm_world`` came from: ``"shadow_origin"`` (the arm point casting the
        shadow's origin, seen by the side camera) or ``"side_origin"`` (the paper's: the
        side ray through the side view's origin), ``"shoulder_model"`` (a bent arm's
        shoulder, placed on its upper arm's 3D axis by the body model), ``"elbow_model"``
        (a bent arm's shoulder placed through its elbow seen in the side view,
        :func:`pwb.pointing.body.elbow_ray`), ``"side_shoulder"`` (a bent arm whose
        shadow is the forearm's alone: its shoulder measured in the side view,
        :func:`pwb.pointing.shoulder.side_shoulder_ray`), ``"continuity"`` (one of several users
        whose tip the side view hides: its last measured anchor, its tip on its shadow
        tip's light ray nearest its last tip, :func:`pwb.pointing.continuity.held_ray`);
        ``""`` when not ok.
    arm_id : int
        Which arm (which user) this is: the tracker gives each shadow arm an id when it
        appears and keeps it while the arm's shadow moves on continuously (1, 2, ...);
        -1 when no tracker assigned one.
    elbow_world : (3,) float64 or None
        The body model's elbow where it placed the shoulder of a bent arm
        (``arm_source`` ``"shoulder_model"`` or ``"elbow_model"``), for checking the model
        against the side view, or the side view's elbow (``"side_shoulder"``); None
        otherwise.
    """

    ok: bool
    reason: str = ""
    timestamp: float = 0.0
    fingertip_world: np.ndarray | None = None
    arm_world: np.ndarray | None = None
    direction_world: np.ndarray | None = None
    cursor_desk: np.ndarray | None = None
    ray_plane_angle: float = float("nan")
    tip_mismatch_m: float = float("nan")
    arm_source: str = ""
    arm_id: int = -1
    elbow_world: np.ndarray | None = None

    @classmethod
    def failed(cls, reason: str, timestamp: float = 0.0, **kw) -> PointingRay:
        """A ray that says why there is none."""
        if reason not in REASONS:
            raise ValueError(f"unknown reason {reason!r}; use one of {sorted(REASONS)}")
        return cls(False, reason, timestamp, **kw)

    @property
    def message(self) -> str:
        return "ok" if self.ok else REASONS[self.reason]

    def to_dict(self) -> dict:
        def arr(a):
            return None if a is None else np.asarray(a).tolist()

        return {"ok": self.ok, "reason": self.reason, "timestamp": self.timestamp,
                "fingertip_world": arr(self.fingertip_world), "arm_world": arr(self.arm_world),
                "direction_world": arr(self.direction_world),
                "cursor_desk": arr(self.cursor_desk), "ray_plane_angle": self.ray_plane_angle,
                "tip_mismatch_m": self.tip_mismatch_m, "arm_source": self.arm_source,
                "arm_id": self.arm_id}


def desk_cursor(origin_world: np.ndarray, direction_world: np.ndarray, desk_z: float = 0.0,
                *, min_descent: float = 1e-3) -> np.ndarray | None:
    """Where the ray ``origin + s * direction`` (s > 0) meets the plane ``z = desk_z``.

    Parameters
    ----------
    origin_world, direction_world : (3,) float
    min_descent : float
        A direction with ``-d_z`` below this (points up or along the glass) has no cursor.

    Returns
    -------
    cursor_desk : (3,) float64 or None
    """
    # as Python floats: numpy's operations on the 3-vectors, one by one
    ox, oy, oz = _floats(origin_world)
    dx, dy, dz = _floats(direction_world)
    if -dz < min_descent or oz < desk_z:
        return None
    s = (desk_z - oz) / dz
    return np.array([ox + s * dx, oy + s * dy, oz + s * dz])


def _floats(p) -> list[float]:
    """A (3,) point's coordinates as Python floats."""
    if type(p) is np.ndarray and p.dtype == np.float64:
        return p.tolist()
    return [float(v) for v in np.asarray(p, np.float64).ravel()]
