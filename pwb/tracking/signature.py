"""The shape of a blob on the desk: its 72-direction radial signature and its moments.

Stage: tracking, feature extraction. A blob's sub-pixel contour is mapped to desk metres
(so the signature is in real units, independent of where on the desk the object lies and
of the view from below being mirrored), then described by

- the paper's **radial signature**: the distance from the centroid to the contour in 72
  directions, every 5 degrees counter-clockwise from the desk's +x (the farthest crossing
  where a ray crosses the contour more than once). Rotating the object cyclically shifts
  the signature; mirroring reverses it, which no shift undoes (mirror shapes stay
  distinct);
- area and hole area (round shapes differ by absolute size and by holes);
- complex moments ``c21, c20, c30, c40`` about the centroid, whose phases give the
  orientation to a fraction of a degree (:func:`pwb.segmentation.contours.complex_moments`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pwb.config import OBJECTS
from pwb.segmentation.contours import complex_moments, polygon_area_centroid, roll_rows

#: Complex moments kept per shape, and the rotation order (p - q) of each.
MOMENT_ORDERS = ((2, 1), (2, 0), (3, 0), (4, 0))
MOMENT_M = np.array([p - q for p, q in MOMENT_ORDERS])
#: Contours are thinned to at most this many points for the signature (it is a recognition
#: feature; the moments use every point).
SIGNATURE_POINTS = 160


@dataclass(frozen=True)
class Shape:
    """A blob described in desk metres.

    The signature and the moments are computed when first asked for (a tracked object
    whose identity is not in doubt needs one moment per frame, not its signature).

    Attributes
    ----------
    outer_desk : (N, 2) float64
        Contour on the desk (m).
    holes_desk : tuple of (M, 2) float64
    area : float
        Area without holes (m^2).
    hole_area : float
        Total hole area (m^2).
    centroid : (2,) float64
        Area centroid (m).
    bbox_centre : (2,) float64
        Centre of the contour's axis-aligned bounding box on the desk (m).
    signature : (D,) float64
        Radial signature (m), D = ``OBJECTS.directions`` (computed on demand).
    moments : (4,) complex128
        ``c21, c20, c30, c40`` about the centroid (m^(p+q+2)) (computed on demand).
    """

    outer_desk: np.ndarray
    holes_desk: tuple[np.ndarray, ...]
    area: float
    hole_area: float
    centroid: np.ndarray
    bbox_centre: np.ndarray

    @cached_property
    def signature(self) -> np.ndarray:
        return radial_signature(self.outer_desk, self.centroid)

    @cached_property
    def moments(self) -> np.ndarray:
        return complex_moments([self.outer_desk, *self.holes_desk], self.centroid,
                               MOMENT_ORDERS)

    def moment(self, index: int) -> complex:
        """One of :attr:`moments` (only that one is computed when the rest are not)."""
        if "moments" in self.__dict__:
            return complex(self.__dict__["moments"][index])
        return complex(complex_moments([self.outer_desk, *self.holes_desk], self.centroid,
                                       (MOMENT_ORDERS[index],))[0])

    @property
    def hole_radius(self) -> float:
        """Radius of a disc of the hole area (m)."""
        return float(np.sqrt(self.hole_area / np.pi))


_DIRS: dict[int, np.ndarray] = {}


def directions(n: int) -> np.ndarray:
    """(n, 2) unit vectors at ``2 pi k / n``, counter-clockwise from +x."""
    if n not in _DIRS:
        a = 2 * np.pi * np.arange(n) / n
        _DIRS[n] = np.stack([np.cos(a), np.sin(a)], axis=1)
    return _DIRS[n]


def radial_signature(pts: np.ndarray, centre: np.ndarray, n: int = OBJECTS.directions,
                     *, offset: float = 0.0,
                     max_points: int | None = SIGNATURE_POINTS) -> np.ndarray:
    """Distance from ``centre`` to a closed contour in ``n`` directions.

    Direction ``k`` is ``phi_k = 2 pi k / n + offset``. Each contour edge ``P_i -> P_i+1``
    (relative to the centre) covers the directions between its end points' angles; for
    each such direction the ray ``r d`` meets the edge at ``r = (P x E) / (d x E)``. The
    signature keeps the largest ``r`` per direction (the farthest crossing). Only the few
    (edge, direction) pairs that can meet are evaluated: O(N + n), not O(N n).

    Parameters
    ----------
    pts : (N, 2) float
        Closed contour (m).
    centre : (2,) float
    n : int
    offset : float
        Rotation of the direction fan (rad): the signature of the shape turned by
        ``-offset``.
    max_points : int or None
        Contours are thinned to this many points first (None: every point, for thin
        features such as a star's 1-2 px spikes).

    Returns
    -------
    r : (n,) float64
        0 where a ray meets nothing.
    """
    p = np.asarray(pts, float) - centre
    if max_points is not None and len(p) > max_points:
        p = p[np.linspace(0, len(p), max_points, endpoint=False).astype(np.intp)]
    step = 2 * np.pi / n
    a = np.arctan2(p[:, 1], p[:, 0]) - offset
    q = roll_rows(p, -1)
    da = (roll_rows(a, -1) - a + np.pi) % (2 * np.pi) - np.pi
    lo = np.where(da >= 0, a, a + da)
    # a little slack: a vertex exactly on a ray must not fall between its two edges
    k_lo = np.ceil(lo / step - 1e-9).astype(np.intp)
    k_hi = np.floor((lo + np.abs(da)) / step + 1e-9).astype(np.intp)
    count = np.maximum(k_hi - k_lo + 1, 0)
    total = int(count.sum())
    sig = np.zeros(n)
    if total == 0:
        return sig
    edge = np.repeat(np.arange(len(p)), count)
    first = np.cumsum(count) - count
    k = k_lo[edge] + (np.arange(total) - first[edge])
    phi = k * step + offset
    dx, dy = np.cos(phi), np.sin(phi)
    P = p[edge]
    E = q[edge] - P
    dxe = dx * E[:, 1] - dy * E[:, 0]
    pxe = P[:, 0] * E[:, 1] - P[:, 1] * E[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.abs(dxe) > 1e-15, pxe / dxe, 0.0)
    np.maximum.at(sig, k % n, r)
    return sig


def describe(outer_desk: np.ndarray, holes_desk: tuple[np.ndarray, ...] = ()) -> Shape:
    """A :class:`Shape` from a contour (and holes) in desk metres."""
    a, c = polygon_area_centroid(outer_desk)
    area = abs(a)
    hole_area = 0.0
    if holes_desk:
        hs = [polygon_area_centroid(h) for h in holes_desk]
        hole_area = sum(abs(ha) for ha, _ in hs)
        # centroid of the region with holes
        c = (c * area - sum(abs(ha) * hc for ha, hc in hs)) / max(area - hole_area, 1e-12)
    lo, hi = outer_desk.min(axis=0), outer_desk.max(axis=0)
    return Shape(outer_desk, tuple(holes_desk), area - hole_area, hole_area, c, (lo + hi) / 2)


_SHIFT_IDX: dict[int, np.ndarray] = {}


def shifted(sig: np.ndarray) -> np.ndarray:
    """(D, D) every cyclic shift: row ``k`` is ``sig[(j + k) % D]`` (the shape turned by
    ``-k`` steps)."""
    n = len(sig)
    if n not in _SHIFT_IDX:
        _SHIFT_IDX[n] = (np.arange(n)[None, :] + np.arange(n)[:, None]) % n
    return sig[_SHIFT_IDX[n]]


def cyclic_costs(sig: np.ndarray, templates: np.ndarray) -> np.ndarray:
    """Mean squared distance (m^2) for every shift and template.

    ``cost[k, m] = mean_j (sig[(j + k) % D] - T_m[j])^2``: the observed shape is template
    ``m`` turned by ``+k`` steps of ``2 pi / D``.

    Parameters
    ----------
    sig : (D,) float
    templates : (M, D) float

    Returns
    -------
    cost : (D, M) float64
    """
    S = shifted(sig)
    cross = S @ templates.T
    return (float(sig @ sig) + (templates * templates).sum(axis=1)[None, :] - 2 * cross) / len(
        sig)


def best_shift(cost_col: np.ndarray) -> tuple[float, float]:
    """Minimum of one template's cost over shifts, refined by a parabola.

    Returns
    -------
    rms : float
        Root of the minimum cost (m).
    angle : float
        Rotation of the observed shape against the template (rad), sub-step.
    """
    n = len(cost_col)
    k = int(np.argmin(cost_col))
    c0, c1, c2 = cost_col[(k - 1) % n], cost_col[k], cost_col[(k + 1) % n]
    den = c0 - 2 * c1 + c2
    dk = 0.5 * (c0 - c2) / den if den > 1e-18 else 0.0
    dk = float(np.clip(dk, -0.5, 0.5))
    return float(np.sqrt(max(c1, 0.0))), 2 * np.pi * (k + dk) / n
