"""Ceiling-light positions by self-calibration from the shadows of a vertical rod.

Stage: calibration for reconstruction (paper section 11: the lights must be known to within
centimetres, and lights get moved). A rod of known height ``h`` and radius ``r`` stands on
the desk at a few places. From light ``L`` its top disc (centre ``T = (b, h)``) projects to
a circle of radius ``r (L_z - z0) / (L_z - h)`` centred at the central projection ``s`` of
``T``, so the rod's shadow is a strip from the base disc at ``b`` to a round end centred at
``s``. The round end is fitted as a circle (algebraic fit of the border points near the
tip), which gives ``s`` to a fraction of a pixel; the light lies on the 3D line from ``s``
through ``T``. With two or more placements, the light is the least-squares intersection of
its lines:

    ``L = argmin sum_j |(I - d_j d_j^T)(L - T_j)|^2``,  ``d_j = (T_j - s_j) / |T_j - s_j|``.

Base positions are either given (marks on the desk) or recovered: every light's shadow
contains the base disc, so the centroid of the intersection of a placement's shadows,
refined by the round near ends, is the base. The rig's nominal positions only check the
result (a light recovered far from nominal is reported, not silently used).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from pwb.reconstruction.polygons import region_rings


@dataclass(frozen=True)
class CalibrationRod:
    """The calibration object: a vertical cylinder standing on the desk (metres)."""

    height_m: float = 0.5
    radius_m: float = 0.01

    def mesh(self, segments: int = 48):
        """The rod as a watertight trimesh in its object frame (base on z = 0)."""
        import trimesh

        m = trimesh.creation.cylinder(radius=self.radius_m, height=self.height_m,
                                      sections=segments)
        m.apply_translation([0, 0, self.height_m / 2])
        return m


@dataclass(frozen=True)
class LightCalibration:
    """Recovered light positions.

    Attributes
    ----------
    positions : (L, 3) float
        World metres; the nominal value where a light could not be calibrated.
    calibrated : (L,) bool
    residual_m : (L,) float
        RMS distance of the light to its lines (how consistent the shadows were).
    shift_m : (L,) float
        Distance from nominal.
    ok : bool
    reason : str
    """

    positions: np.ndarray
    calibrated: np.ndarray
    residual_m: np.ndarray
    shift_m: np.ndarray
    ok: bool
    reason: str = ""
    bases_xy: list = field(default_factory=list)


def _fit_circle(pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kasa) circle fit: centre (2,), radius."""
    x, y = pts[:, 0], pts[:, 1]
    A = np.stack([x, y, np.ones_like(x)], axis=1)
    b = x * x + y * y
    c = np.linalg.solve(A.T @ A, A.T @ b)
    cx, cy = c[0] / 2, c[1] / 2
    return np.array([cx, cy]), float(np.sqrt(max(c[2] + cx * cx + cy * cy, 0.0)))


def _border(region) -> np.ndarray:
    rings = region_rings(region)
    if not rings:
        return np.zeros((0, 2))
    ext = max(rings, key=lambda r: len(r[0]))[0]
    return ext


def rod_tip(region_desk, base_xy: np.ndarray, rod: CalibrationRod, *,
            light_z_nominal: float = 2.0) -> np.ndarray | None:
    """Centre of the round far end of a rod's shadow (the projection of the top's centre).

    Parameters
    ----------
    region_desk : shapely (Multi)Polygon
        The rod's shadow from one light, desk metres (little or no simplification).
    base_xy : (2,) float
    light_z_nominal : float
        Only sets how much of the border near the tip is fitted.

    Returns
    -------
    tip_xy : (2,) float or None
        None when the shadow is too short or malformed.
    """
    ring = _border(region_desk)
    if len(ring) < 8:
        return None
    b = np.asarray(base_xy, float)
    rel = ring - b
    far = rel[np.argmax(np.linalg.norm(rel, axis=1))]
    length = np.linalg.norm(far)
    r_tip = rod.radius_m * light_z_nominal / max(light_z_nominal - rod.height_m, 1e-6)
    if length < 4 * r_tip:
        return None
    axis = far / length
    along = rel @ axis
    # the round end: border points within one tip radius of the far end
    sel = along > along.max() - 0.9 * r_tip
    if sel.sum() < 5:
        return None
    centre, _ = _fit_circle(ring[sel])
    return centre


def recover_base(regions: list, rod: CalibrationRod) -> np.ndarray | None:
    """Base of the rod from one placement's shadows.

    A first guess is the centroid of the shadows' intersection (each contains the base
    disc); then each shadow's round near end (the base disc, radius ``rod.radius_m``) is
    fitted as a circle and the centres' median is the base.
    """
    inter = None
    for r in regions:
        inter = r if inter is None else inter.intersection(r)
    if inter is None or inter.is_empty:
        return None
    c = shapely.centroid(inter)
    b0 = np.array([c.x, c.y])
    centres = []
    for reg in regions:
        ring = _border(reg)
        if len(ring) < 8:
            continue
        rel = ring - b0
        far = rel[np.argmax(np.linalg.norm(rel, axis=1))]
        if np.linalg.norm(far) < 4 * rod.radius_m:
            continue
        along = rel @ (far / np.linalg.norm(far))
        sel = along < along.min() + 0.9 * rod.radius_m
        if sel.sum() >= 5:
            centres.append(_fit_circle(ring[sel])[0])
    return np.median(centres, axis=0) if len(centres) >= 3 else b0


def intersect_lines(points: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares point nearest to 3D lines ``points + t dirs``; (point, RMS distance)."""
    d = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    P = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
    A = P.sum(axis=0)
    rhs = np.einsum("nij,nj->i", P, points)
    x = np.linalg.solve(A, rhs)
    res = np.einsum("nij,nj->ni", P, x[None] - points)
    return x, float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))


def uneven_capsule_sdf(q: np.ndarray, b: np.ndarray, r: float, s: np.ndarray, R: float
                       ) -> np.ndarray:
    """Signed distance of points to the convex hull of two discs (a rod's shadow).

    Parameters
    ----------
    q : (N, 2) float
    b, s : (2,) float
        Disc centres (the base, the projected top), radii ``r`` and ``R``.

    Returns
    -------
    (N,) float: negative inside. (Quilez's uneven-capsule distance.)
    """
    axis = s - b
    h = max(float(np.linalg.norm(axis)), 1e-9)
    ey = axis / h
    ex = np.array([ey[1], -ey[0]])
    rel = np.asarray(q, float) - b
    px = np.abs(rel @ ex)
    py = rel @ ey
    bb = (r - R) / h
    aa = np.sqrt(max(1.0 - bb * bb, 1e-12))
    k = -bb * px + aa * py
    d_side = aa * px + bb * py - r
    d_a = np.hypot(px, py) - r
    d_b = np.hypot(px, py - h) - R
    return np.where(k < 0, d_a, np.where(k > aa * h, d_b, d_side))


def refine_model(borders: dict[tuple[int, int], np.ndarray], lights0: np.ndarray,
                 bases0: list[np.ndarray], rod: CalibrationRod, desk_z: float = 0.0,
                 fit_bases: bool = True):
    """Jointly refine lights (and bases) so the modelled rod shadows fit every border point.

    Parameters
    ----------
    borders : dict of (placement, light) to (N, 2) float
        Observed shadow border points on the desk.
    lights0 : (L, 3) float
    bases0 : list of (2,) float

    Returns
    -------
    lights : (L, 3), bases : list of (2,), rms_m : float
    """
    from scipy.optimize import least_squares

    keys = sorted(borders)
    lights_used = sorted({k for _, k in keys})
    places = sorted({j for j, _ in keys})
    li = {k: i for i, k in enumerate(lights_used)}
    pj = {j: i for i, j in enumerate(places)}
    h = rod.height_m

    def unpack(x):
        L = x[: 3 * len(lights_used)].reshape(-1, 3)
        B = (x[3 * len(lights_used):].reshape(-1, 2) if fit_bases
             else np.array([bases0[j] for j in places]))
        return L, B

    def residuals(x):
        L, B = unpack(x)
        out = []
        for j, k in keys:
            Lk, b = L[li[k]], B[pj[j]]
            depth = Lk[2] - desk_z
            top = np.array([*b, desk_z + h])
            scale = depth / (Lk[2] - top[2])
            s = Lk[:2] + (top[:2] - Lk[:2]) * scale
            out.append(uneven_capsule_sdf(borders[(j, k)], b, rod.radius_m, s,
                                          rod.radius_m * scale))
        return np.concatenate(out)

    x0 = np.concatenate([np.asarray(lights0, float)[lights_used].ravel()]
                        + ([np.asarray([bases0[j] for j in places]).ravel()] if fit_bases
                           else []))
    sol = least_squares(residuals, x0, loss="soft_l1", f_scale=1e-3, x_scale="jac")
    L, B = unpack(sol.x)
    lights = np.asarray(lights0, float).copy()
    lights[lights_used] = L
    bases = list(bases0)
    for j in places:
        bases[j] = B[pj[j]]
    return lights, bases, float(np.sqrt(np.mean(sol.fun ** 2)))


def calibrate_lights(placements: list[dict[int, object]], rod: CalibrationRod,
                     nominal_world: np.ndarray, *, bases_xy: list | None = None,
                     desk_z: float = 0.0, max_shift_m: float = 0.3) -> LightCalibration:
    """Recover every light's position from rod shadows at several placements.

    Parameters
    ----------
    placements : list of dict of int to shapely (Multi)Polygon
        Per placement, the rod's shadow region from each light.
    rod : CalibrationRod
    nominal_world : (L, 3) float
        The rig's nominal light positions (checks only).
    bases_xy : list of (2,) float or None, optional
        Known base positions; recovered from the shadows where None.
    max_shift_m : float
        A light recovered farther than this from nominal is reported as not calibrated.

    Returns
    -------
    LightCalibration
    """
    nominal = np.asarray(nominal_world, float)
    n = len(nominal)
    bases = []
    for j, regs in enumerate(placements):
        b = None if bases_xy is None else bases_xy[j]
        if b is None:
            b = recover_base(list(regs.values()), rod)
        bases.append(None if b is None else np.asarray(b, float))
    lines: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {k: [] for k in range(n)}
    for j, regs in enumerate(placements):
        if bases[j] is None:
            continue
        top = np.array([*bases[j], desk_z + rod.height_m])
        for k, reg in regs.items():
            s = rod_tip(reg, bases[j], rod, light_z_nominal=nominal[k, 2] - desk_z)
            if s is not None:
                lines[k].append((top, top - np.array([*s, desk_z])))
    pos = nominal.copy()
    cal = np.zeros(n, bool)
    resid = np.full(n, np.nan)
    problems = []
    for k in range(n):
        if len(lines[k]) < 2:
            problems.append(f"light {k}: {len(lines[k])} usable rod shadows, need 2")
            continue
        pts = np.array([p for p, _ in lines[k]])
        dirs = np.array([d for _, d in lines[k]])
        x, r = intersect_lines(pts, dirs)
        if np.linalg.norm(x - nominal[k]) > max_shift_m:
            problems.append(f"light {k}: recovered {np.linalg.norm(x - nominal[k]):.2f} m from "
                            "nominal; check the rig file or the rod placements")
            continue
        pos[k], cal[k], resid[k] = x, True, r
    # refine: every border point of every rod shadow against the modelled shadow outline
    borders = {}
    for j, regs in enumerate(placements):
        if bases[j] is None:
            continue
        for k, reg in regs.items():
            if cal[k]:
                ring = _border(reg)
                if len(ring) >= 8:
                    borders[(j, k)] = ring
    if borders:
        pos_r, bases_r, rms = refine_model(borders, pos, bases, rod, desk_z,
                                           fit_bases=bases_xy is None)
        ok = cal & (np.linalg.norm(pos_r - nominal, axis=1) <= max_shift_m)
        pos[ok] = pos_r[ok]
        resid[ok] = rms
        bases = bases_r
    shift = np.linalg.norm(pos - nominal, axis=1)
    return LightCalibration(pos, cal, resid, shift, bool(cal.all()), "; ".join(problems), bases)
