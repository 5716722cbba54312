"""A parametric human arm for the twin: fixed-topology mesh, keypoints, random poses.

Stage: scene construction and ground truth for pointing. The arm is a chain of rigid
segments (torso stub, upper arm, forearm, palm, five fingers of three phalanges each)
posed by an :class:`ArmPose`. Every part is a closed, outward-wound capsule or box; parts
overlap (the mesh is for rendering, not a manifold solid). The vertex and face counts and
the faces array are identical for every pose and hand shape, so a renderer builds the mesh
once and updates its vertex positions each frame.

Kinematics (world frame: metres, x to the user's right, y away from the user, z up). Each
segment has a frame whose columns are (x: its right, y: along it, z: its back / up)::

    R_upper = Rz(yaw) @ Rx(pitch) @ Ry(roll)          elbow = shoulder + upper_len * R_upper[:, 1]
    R_fore  = R_upper @ Rx(elbow)                     wrist = elbow + fore_len * R_fore[:, 1]
    R_hand  = R_fore @ Rz(wrist_yaw) @ Rx(wrist_pitch)

So yaw = pitch = 0 points the arm straight away from the user (+y); yaw > 0 turns it toward
-x (counter-clockwise seen from above); pitch < 0 points it down at the desk; elbow > 0
flexes the forearm toward the segment's up side (a pointing arm leaning over the desk bends
its forearm up, toward horizontal); wrist_pitch > 0 lifts the hand. It is a right hand,
palm down at zero angles, thumb on the -x side; the index finger lies on the forearm's
axis, so a straight pointing arm has shoulder, elbow, wrist and fingertip collinear.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

HAND_SHAPES = ("point", "flat", "fist")

# Hand geometry in the hand frame (m): origin at the wrist, y toward the fingers, z up
# (the back of the hand), x to the right; the index finger's axis is x = 0.
PALM_LEN, PALM_THICK, PALM_X = 0.090, 0.026, (-0.011, 0.066)
KNUCKLE_Y = 0.085
# finger: (x of its knuckle, phalanx lengths proximal -> distal, radius, splay about z)
FINGERS = {
    "thumb": (-0.012, (0.040, 0.032, 0.027), 0.0105, 0.0),
    "index": (0.000, (0.042, 0.025, 0.020), 0.0085, 0.0),
    "middle": (0.020, (0.046, 0.028, 0.021), 0.0088, -0.04),
    "ring": (0.039, (0.043, 0.027, 0.020), 0.0083, -0.08),
    "little": (0.056, (0.034, 0.020, 0.018), 0.0075, -0.14),
}
CURL_STRAIGHT = (0.0, 0.0, 0.0)
CURL_FIST = tuple(np.radians([85.0, 100.0, 60.0]))  # MCP, PIP, DIP flexion
THUMB_BASE = np.array([-0.012, 0.025, -0.006])
# thumb swing toward -x, palmar tilt, then flexion of its three joints (rad)
THUMB_FLAT = (0.75, -0.15, (0.05, 0.10, 0.10))
THUMB_CURLED = (0.30, -0.85, (0.25, 0.75, 0.55))
# Torso stub: from the shoulder back toward the user and down, out of every camera's view
# (long enough to leave the side camera's image through its left border: the arm, joined to
# the body, always touches that border, as the paper's side-view analysis assumes).
TORSO_DIR = np.array([0.0, -1.0, -0.2])
TORSO_LEN, TORSO_RADIUS = 1.0, 0.07
# Tessellation: (segments around, rings per hemispherical cap).
ARM_RES, FINGER_RES = (24, 6), (12, 3)

# random_arm_pose limits (m): the fingertip stays this far inside the desk edges, and no
# part of the arm comes closer to the glass than MIN_CLEARANCE (it must cast a shadow, not
# touch the desk).
DESK_MARGIN, TIP_Z, MIN_CLEARANCE = 0.10, (0.05, 0.35), 0.02


@dataclass(frozen=True, eq=False)
class ArmPose:
    """Joint angles and sizes of the arm. Angles in radians, lengths in metres.

    Attributes
    ----------
    shoulder : (3,) float
        Shoulder joint in the world (typically ``(x, -0.75, 0.45)``: behind the desk's front
        edge at y = -0.6, 0.45 m above the glass).
    yaw, pitch, roll : float
        Direction of the upper arm: rotation about +z (0 = +y), elevation (< 0 = down),
        rotation about the arm's own axis (> 0 turns the elbow's bending plane to the right).
    elbow : float
        Forearm flexion relative to the upper arm, 0 = straight.
    wrist_pitch, wrist_yaw : float
        Hand relative to the forearm: lifted (> 0) and turned toward -x (> 0).
    hand : {"point", "flat", "fist"}
        Finger shape: index straight with the others and the thumb curled / all straight /
        all curled.
    upper_len, fore_len, upper_radius, fore_radius : float
        Segment lengths (shoulder-elbow, elbow-wrist) and radii at their proximal ends.
    """

    shoulder: np.ndarray = (0.0, -0.75, 0.45)
    yaw: float = 0.0
    pitch: float = 0.0
    elbow: float = 0.0
    wrist_pitch: float = 0.0
    wrist_yaw: float = 0.0
    hand: str = "point"
    roll: float = 0.0
    upper_len: float = 0.30
    fore_len: float = 0.27
    upper_radius: float = 0.045
    fore_radius: float = 0.035

    def __post_init__(self):
        shoulder = np.array(self.shoulder, dtype=np.float64).reshape(-1)
        if shoulder.shape != (3,) or not np.all(np.isfinite(shoulder)):
            raise ValueError(f"ArmPose.shoulder must be 3 finite numbers, got {self.shoulder!r}")
        shoulder.flags.writeable = False
        object.__setattr__(self, "shoulder", shoulder)
        if self.hand not in HAND_SHAPES:
            raise ValueError(f"ArmPose.hand must be one of {HAND_SHAPES}, got {self.hand!r}")
        sizes = (self.upper_len, self.fore_len, self.upper_radius, self.fore_radius)
        if not all(s > 0 for s in sizes):
            raise ValueError(f"ArmPose lengths and radii must be positive, got {sizes}")


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


# --------------------------------------------------------------------------- templates
@cache
def _capsule_template(n_around: int, n_cap: int):
    """Unit capsule: per vertex its end (0 or 1) and offset coefficients (u, v, e).

    Vertex ``i`` sits at ``end[s_i] + r[s_i] * (c_i[0] u + c_i[1] v + c_i[2] e)`` with
    ``e`` the unit axis from end 0 to end 1 and ``(u, v, e)`` right-handed. Faces wind
    counter-clockwise seen from outside.

    Returns
    -------
    side : (n,) int
    coef : (n, 3) float64
    faces : (m, 3) int64
    """
    phi = 2 * np.pi * np.arange(n_around) / n_around
    lat_a = -np.pi / 2 + np.pi / 2 * np.arange(1, n_cap + 1) / n_cap  # pole a -> equator
    lat_b = np.pi / 2 * np.arange(0, n_cap) / n_cap  # equator -> pole b
    rings = [(0, la) for la in lat_a] + [(1, lb) for lb in lat_b]
    side, coef = [0], [(0.0, 0.0, -1.0)]
    for s, lat in rings:
        side += [s] * n_around
        coef += [(np.cos(lat) * np.cos(p), np.cos(lat) * np.sin(p), np.sin(lat)) for p in phi]
    side.append(1)
    coef.append((0.0, 0.0, 1.0))
    n_rings = len(rings)
    ring = 1 + np.arange(n_rings)[:, None] * n_around + np.arange(n_around)[None, :]
    nxt = np.roll(ring, -1, axis=1)
    faces = [np.stack([np.zeros(n_around, int), nxt[0], ring[0]], axis=1)]
    for i in range(n_rings - 1):
        faces.append(np.stack([ring[i], nxt[i], ring[i + 1]], axis=1))
        faces.append(np.stack([nxt[i], nxt[i + 1], ring[i + 1]], axis=1))
    pole_b = 1 + n_rings * n_around
    faces.append(np.stack([np.full(n_around, pole_b), ring[-1], nxt[-1]], axis=1))
    return np.array(side), np.array(coef), np.vstack(faces)


# (8, 3) corners of the unit cube [0, 1]^3 and its (12, 3) outward-wound triangles.
_BOX_CORNERS = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float)
_BOX_FACES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                       [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])


def _capsule(a, b, r_a: float, r_b: float, frame: np.ndarray, res) -> np.ndarray:
    """(n, 3) vertices of a tapered capsule from ``a`` to ``b``; ``frame`` (3, 3) fixes its
    seam so the surface does not twist between poses."""
    side, coef, _ = _capsule_template(*res)
    e = np.asarray(b, float) - a
    e /= np.linalg.norm(e)
    u = frame[:, 0] - e * (frame[:, 0] @ e)
    if np.linalg.norm(u) < 1e-9:  # axis along the frame's x: use its z for the seam
        u = frame[:, 2] - e * (frame[:, 2] @ e)
    u /= np.linalg.norm(u)
    v = np.cross(e, u)
    ends = np.stack([a, b])[side]
    radii = np.array([r_a, r_b])[side]
    return ends + radii[:, None] * (coef @ np.stack([u, v, e]))


def _parts(pose: ArmPose):
    """Build every part of the posed arm: its vertices, local faces and the hand data.

    Returns
    -------
    parts : list of ((n, 3) float64, (m, 3) int64)
    info : dict
        ``elbow``, ``wrist`` (3,), ``R_fore``, ``R_hand`` (3, 3), ``tips`` {finger: (3,)},
        ``joints`` {finger: (4, 3): knuckle, the two middle joints, last joint}, ``radii``
        {finger: float} and ``hand_slice`` (the vertex range of the palm and fingers in the
        stacked mesh).
    """
    sh = pose.shoulder
    R_up = _rz(pose.yaw) @ _rx(pose.pitch) @ _ry(pose.roll)
    elbow = sh + pose.upper_len * R_up[:, 1]
    R_fore = R_up @ _rx(pose.elbow)
    wrist = elbow + pose.fore_len * R_fore[:, 1]
    R_hand = R_fore @ _rz(pose.wrist_yaw) @ _rx(pose.wrist_pitch)
    cap_f = _capsule_template(*FINGER_RES)[2]
    cap_a = _capsule_template(*ARM_RES)[2]

    torso_end = sh + TORSO_LEN * TORSO_DIR / np.linalg.norm(TORSO_DIR)
    r_elbow = 0.5 * (pose.upper_radius + pose.fore_radius)
    parts = [
        (_capsule(sh, torso_end, TORSO_RADIUS, TORSO_RADIUS, np.eye(3), ARM_RES), cap_a),
        (_capsule(sh, elbow, pose.upper_radius, r_elbow, R_up, ARM_RES), cap_a),
        (_capsule(elbow, wrist, pose.fore_radius, 0.72 * pose.fore_radius, R_fore, ARM_RES),
         cap_a),
    ]
    hand_start = sum(len(p[0]) for p in parts)
    lo = np.array([PALM_X[0], 0.0, -PALM_THICK / 2])
    hi = np.array([PALM_X[1], PALM_LEN, PALM_THICK / 2])
    palm_hand = lo + _BOX_CORNERS * (hi - lo)
    parts.append((wrist + palm_hand @ R_hand.T, _BOX_FACES))

    tips, joints, radii = {}, {}, {}
    for name, (x0, lengths, radius, splay) in FINGERS.items():
        if name == "thumb":
            swing, tilt, curls = THUMB_CURLED if pose.hand in ("point", "fist") else THUMB_FLAT
            F = R_hand @ _rz(swing) @ _rx(tilt) @ _ry(-np.pi / 2)
            p = wrist + R_hand @ THUMB_BASE
        else:
            straight = pose.hand == "flat" or (pose.hand == "point" and name == "index")
            curls = CURL_STRAIGHT if straight else CURL_FIST
            F = R_hand @ _rz(splay)
            p = wrist + R_hand @ np.array([x0, KNUCKLE_Y, 0.0])
        js = [p]
        for length, curl in zip(lengths, curls, strict=True):
            F = F @ _rx(-curl)  # flex toward the palm side (-z of the finger)
            q = p + length * F[:, 1]
            parts.append((_capsule(p, q, radius, radius, F, FINGER_RES), cap_f))
            p = q
            js.append(p)
        tips[name] = p + radius * F[:, 1]
        joints[name], radii[name] = np.array(js), radius
    hand_stop = sum(len(p[0]) for p in parts)
    info = {"elbow": elbow, "wrist": wrist, "R_fore": R_fore, "R_hand": R_hand, "tips": tips,
            "joints": joints, "radii": radii, "hand_slice": slice(hand_start, hand_stop)}
    return parts, info


# --------------------------------------------------------------------------- public API
def arm_mesh(pose: ArmPose) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of the posed arm (torso stub, arm, hand) in world coordinates.

    Parameters
    ----------
    pose : ArmPose

    Returns
    -------
    vertices_world : (N, 3) float64
        Metres. N is the same for every pose and hand shape.
    faces : (M, 3) int32
        Vertex indices, counter-clockwise seen from outside; identical for every pose (also
        returned alone by :func:`arm_faces`).
    """
    parts, _ = _parts(pose)
    return np.vstack([v for v, _ in parts]), arm_faces()


def arm_faces() -> np.ndarray:
    """(M, 3) int32 faces of :func:`arm_mesh`, the same for every pose (a fresh copy)."""
    return _faces_cached().copy()


@lru_cache(maxsize=1)
def _faces_cached() -> np.ndarray:
    parts, _ = _parts(ArmPose())
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return np.vstack([f + o for (_, f), o in zip(parts, offsets, strict=True)]).astype(np.int32)


def arm_keypoints(pose: ArmPose) -> dict[str, np.ndarray]:
    """Ground-truth joint positions of the posed arm.

    Returns
    -------
    keypoints : dict of str to (3,) float64
        World metres: ``shoulder``, ``elbow``, ``wrist`` and ``fingertip``, the hand's
        pointing tip (``docs/pointing.md``): the tip of the index finger (``"point"``), of
        the middle finger (``"flat"``), or for ``"fist"`` the front of the fist, the
        foremost point along the hand's own axis of the middle finger's curled knuckle (its
        first middle joint, the PIP). Finger tips are on the surface (the tip vertex of the
        last phalanx), not at the last joint. The fist's tip is an anatomical point, not the
        hand's extreme vertex along some direction: that one jumps between knuckles as the
        wrist turns.
    """
    _, info = _parts(pose)
    if pose.hand == "point":
        tip = info["tips"]["index"]
    elif pose.hand == "flat":
        tip = info["tips"]["middle"]
    else:
        tip = info["joints"]["middle"][1] + info["radii"]["middle"] * info["R_hand"][:, 1]
    return {"shoulder": pose.shoulder.copy(), "elbow": info["elbow"], "wrist": info["wrist"],
            "fingertip": np.array(tip, dtype=np.float64)}


def pointing_direction(pose: ArmPose) -> np.ndarray:
    """(3,) unit vector from the shoulder to the fingertip, world frame."""
    kp = arm_keypoints(pose)
    d = kp["fingertip"] - kp["shoulder"]
    return d / np.linalg.norm(d)


def random_arm_pose(rng: np.random.Generator, *, bent: bool = False, hand: str = "point",
                    desk=(0.8, 0.6), max_tries: int = 100_000,
                    shoulder_x: tuple[float, float] = (-0.4, 0.4)) -> ArmPose:
    """Sample a pose that points over the desk, by rejection.

    The shoulder is drawn near the front edge (x in ``shoulder_x``, y in [-0.80, -0.70], z in
    [0.35, 0.50]); a pose is kept when its fingertip lies over the desk (``|x| < hx - 0.1``,
    ``-hy + 0.1 < y < hy - 0.1``, z in [0.05, 0.35]) and no mesh vertex is below z = 0.02.

    Parameters
    ----------
    rng : numpy.random.Generator
    bent : bool
        Elbow flexion in [20, 60] degrees; otherwise below 5 degrees (a straight arm).
    hand : {"point", "flat", "fist"}
    desk : (2,) float
        Half width and half depth of the desk (m).
    max_tries : int
        Give up after this many rejected samples.
    shoulder_x : (2,) float
        Range of the shoulder's x (m): one user's place along the front edge.

    Returns
    -------
    pose : ArmPose

    Raises
    ------
    RuntimeError
        No valid pose within ``max_tries`` (the desk is too small for the arm).
    """
    if hand not in HAND_SHAPES:
        raise ValueError(f"hand must be one of {HAND_SHAPES}, got {hand!r}")
    hx, hy = desk[0] - DESK_MARGIN, desk[1] - DESK_MARGIN
    deg = np.radians
    for _ in range(max_tries):
        shoulder = rng.uniform([shoulder_x[0], -0.80, 0.35], [shoulder_x[1], -0.70, 0.50])
        elbow = rng.uniform(deg(20), deg(60)) if bent else rng.uniform(0.0, deg(5))
        pose = ArmPose(shoulder=shoulder, yaw=rng.uniform(deg(-70), deg(70)),
                       pitch=rng.uniform(deg(-80), deg(5)), elbow=elbow,
                       wrist_pitch=rng.uniform(deg(-20), deg(20)),
                       wrist_yaw=rng.uniform(deg(-15), deg(15)),
                       hand=hand, roll=rng.uniform(deg(-30), deg(30)))
        tip = arm_keypoints(pose)["fingertip"]
        if not (abs(tip[0]) < hx and -hy < tip[1] < hy and TIP_Z[0] <= tip[2] <= TIP_Z[1]):
            continue
        if arm_mesh(pose)[0][:, 2].min() >= MIN_CLEARANCE:
            return pose
    raise RuntimeError(f"no arm pose over a desk of half extent {desk} in {max_tries} tries; "
                       "use a larger desk or relax the limits in twin/arm.py")


def _lerp_pose(a: ArmPose, b: ArmPose, s: float) -> ArmPose:
    """The pose a fraction ``s`` of the way from ``a`` to ``b`` (angles and shoulder linear)."""
    kw = {n: getattr(a, n) + (getattr(b, n) - getattr(a, n)) * s
          for n in ("yaw", "pitch", "roll", "elbow", "wrist_pitch", "wrist_yaw")}
    return ArmPose(shoulder=a.shoulder + (b.shoulder - a.shoulder) * s, hand=a.hand, **kw)


def _shadow_polyline(pose: ArmPose, light_world: np.ndarray) -> np.ndarray:
    """(4, 2) shoulder, elbow, wrist and tip carried from the light onto the glass (x, y)."""
    kp = arm_keypoints(pose)
    p = np.stack([kp["shoulder"], kp["elbow"], kp["wrist"], kp["fingertip"]])
    s = light_world[2] / (light_world[2] - p[:, 2])
    return (light_world + s[:, None] * (p - light_world))[:, :2]


def _segment_distance(a0, a1, b0, b1) -> float:
    """Smallest distance between 2D segments a0-a1 and b0-b1 (they do not cross)."""
    def point_seg(p, q0, q1):
        d = q1 - q0
        t = np.clip((p - q0) @ d / max(d @ d, 1e-12), 0.0, 1.0)
        return float(np.linalg.norm(p - (q0 + t * d)))
    return min(point_seg(a0, b0, b1), point_seg(a1, b0, b1), point_seg(b0, a0, a1),
               point_seg(b1, a0, a1))


def shadows_apart(pose_a: ArmPose, pose_b: ArmPose, light_world, min_gap_m: float) -> bool:
    """Whether the two arms' shadow axes (shoulder-elbow-wrist-tip, from the light onto the
    glass) stay ``min_gap_m`` apart and do not cross (the shadows are separate regions when
    the gap exceeds an arm's shadow width)."""
    L = np.asarray(light_world, np.float64)
    pa, pb = _shadow_polyline(pose_a, L), _shadow_polyline(pose_b, L)
    for i in range(3):
        for j in range(3):
            a0, a1, b0, b1 = pa[i], pa[i + 1], pb[j], pb[j + 1]
            da, db = a1 - a0, b1 - b0
            den = da[0] * db[1] - da[1] * db[0]
            if abs(den) > 1e-12:  # crossing segments
                w = b0 - a0
                s = (w[0] * db[1] - w[1] * db[0]) / den
                t = (w[0] * da[1] - w[1] * da[0]) / den
                if 0 <= s <= 1 and 0 <= t <= 1:
                    return False
            if _segment_distance(a0, a1, b0, b1) < min_gap_m:
                return False
    return True


def random_two_arm_sequence(rng: np.random.Generator, frames: int, light_world, *,
                            hand: str = "point", min_gap_m: float = 0.15,
                            desk=(0.8, 0.6), max_tries: int = 10_000
                            ) -> list[tuple[ArmPose, ArmPose]]:
    """Two users side by side at the front edge, both arms moving: ``frames`` pose pairs.

    User ``a`` stands on the left half (shoulder x in [-0.40, -0.12]), ``b`` on the right
    ([0.12, 0.40]); each arm moves linearly (angles and shoulder) from one random pose
    (:func:`random_arm_pose`, bent or straight at random per arm) to another. Kept when
    every frame keeps the arms' shadows ``min_gap_m`` apart (seen from the gesture light
    ``light_world``) and above the glass; their bodies always merge in the side view (both
    leave it through the front edge).

    Returns
    -------
    poses : list of (ArmPose, ArmPose)
        Per frame, user ``a``'s arm and user ``b``'s.

    Raises
    ------
    RuntimeError
        No such sequence within ``max_tries``.
    """
    if frames < 1:
        raise ValueError(f"frames must be at least 1, got {frames}")
    for _ in range(max_tries):
        ends = []
        for sx in ((-0.40, -0.12), (0.12, 0.40)):
            bent = bool(rng.uniform() < 0.5)
            ends.append([random_arm_pose(rng, bent=bent, hand=hand, desk=desk, shoulder_x=sx)
                         for _ in range(2)])
        seq = []
        for k in range(frames):
            s = k / max(frames - 1, 1)
            pa, pb = (_lerp_pose(e[0], e[1], s) for e in ends)
            if not shadows_apart(pa, pb, light_world, min_gap_m):
                break
            if min(arm_mesh(pa)[0][:, 2].min(), arm_mesh(pb)[0][:, 2].min()) < MIN_CLEARANCE:
                break
            seq.append((pa, pb))
        if len(seq) == frames:
            return seq
    raise RuntimeError(f"no two-arm sequence of {frames} frames with shadows {min_gap_m} m "
                       f"apart in {max_tries} tries; lower min_gap_m")
