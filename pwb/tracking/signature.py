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
from pwb.segmentation.contours import roll_rows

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
        # describe_all fills this in for every shape it makes (one pass for all blobs)
        return _moments_all([(self.outer_desk, *self.holes_desk)], self.centroid[None, :])[0]

    def moment(self, index: int) -> complex:
        """One of :attr:`moments`."""
        return complex(self.moments[index])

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
    return describe_all([(outer_desk, tuple(holes_desk))])[0]


def describe_all(regions: list[tuple[np.ndarray, tuple[np.ndarray, ...]]],
                 points: np.ndarray | None = None) -> list[Shape]:
    """:func:`describe` of several regions in one pass (a frame's blobs).

    Area, centroid, bounding box and the moments of every region come from one set of
    array operations over all their rings (the per-call overhead, not the points,
    dominates a frame's few blobs); each region gets the same result as on its own (sums
    run per ring, in order).

    Parameters
    ----------
    regions : list of (outer, holes)
        ``outer`` (N, 2) float contour on the desk (m), ``holes`` a tuple of (M, 2).
    points : (sum of N, 2) float64, optional
        Every ring of every region, in order, in one array (when the caller has it: the
        rings are then views of it), saving their concatenation.

    Returns
    -------
    shapes : list of Shape
        With :attr:`Shape.moments` already filled in.
    """
    if not regions:
        return []
    rings = [r for outer, holes in regions for r in (outer, *holes)]
    per_region = [1 + len(holes) for _, holes in regions]
    p, lens, starts, nxt = _rings(rings, points)
    x, y = p[:, 0], p[:, 1]
    xn, yn = x[nxt], y[nxt]
    c = x * yn - xn * y
    # per ring: 2 A, 6 A cx, 6 A cy (polygon_area_centroid's sums, ring by ring, in order)
    sums = np.add.reduceat(np.array([c, (x + xn) * c, (y + yn) * c]), starts, axis=1)
    area2, mx, my = sums.tolist()
    shapes_c, out_c = [], []
    r0 = 0
    for (outer, holes), k in zip(regions, per_region, strict=True):
        a = 0.5 * area2[r0]
        ca = np.array([mx[r0] / (6 * a), my[r0] / (6 * a)]) if abs(a) >= 1e-30 else \
            outer.mean(axis=0)
        area = abs(a) if abs(a) >= 1e-30 else 0.0
        hole_area = 0.0
        if holes:
            hs = []
            for j in range(r0 + 1, r0 + k):
                ha = 0.5 * area2[j]
                hc = np.array([mx[j] / (6 * ha), my[j] / (6 * ha)]) if abs(ha) >= 1e-30 else \
                    rings[j].mean(axis=0)
                hs.append((ha if abs(ha) >= 1e-30 else 0.0, hc))
            hole_area = sum(abs(ha) for ha, _ in hs)
            # centroid of the region with holes
            ca = (ca * area - sum(abs(ha) * hc for ha, hc in hs)) / max(area - hole_area,
                                                                         1e-12)
        shapes_c.append((area, hole_area))
        out_c.append(ca)
        r0 += k
    centres = np.array(out_c)
    moments = _moments_all([(o, *h) for o, h in regions], centres, (p, lens, starts, nxt))
    first = np.cumsum(per_region) - per_region  # each region's outer ring
    lo = np.minimum.reduceat(p, starts, axis=0)[first]
    hi = np.maximum.reduceat(p, starts, axis=0)[first]
    bbox = (lo + hi) / 2
    out = []
    for i, ((outer, holes), (area, hole_area)) in enumerate(zip(regions, shapes_c, strict=True)):
        sh = Shape(outer, tuple(holes), area - hole_area, hole_area, centres[i], bbox[i])
        sh.__dict__["moments"] = moments[i]
        out.append(sh)
    return out


def _rings(rings: list[np.ndarray], points: np.ndarray | None = None):
    """All rings as one (N, 2) float64 array (``points`` when given): the points, each
    ring's length and start, and the index of every point's successor in its ring."""
    lens = np.array([len(r) for r in rings], np.intp)
    if points is not None:
        p = np.asarray(points, float)
    else:
        p = np.concatenate(rings).astype(float, copy=False) if len(rings) > 1 else \
            np.asarray(rings[0], float)
    starts = np.cumsum(lens) - lens
    nxt = np.arange(1, len(p) + 1)
    nxt[starts + lens - 1] = starts
    return p, lens, starts, nxt


_MOMENT_SCALE = np.array([1 / 30, 1 / 6, 1 / 10, 1 / 15])[:, None]


def _moments_all(regions: list[tuple[np.ndarray, ...]], centres: np.ndarray,
                 packed=None) -> np.ndarray:
    """(R, 4) complex ``c21, c20, c30, c40`` of regions (outer ring, then holes) about
    their centres, every region at once.

    The same integrals as :func:`~pwb.segmentation.contours.complex_moments` (a fan of
    triangles ``(0, a, b)`` from the centre, ``a, b`` consecutive contour points as
    complex numbers, outer rings counted positive and holes negative), in closed form:
    over a triangle of area ``T``, with ``s = a^2 + b^2``,

    - ``c20 = T (s + ab) / 6``, ``c30 = T s (a + b) / 10``,
      ``c40 = T (s (s + ab) - (ab)^2) / 15``,
    - ``c21 = T (a^2 (3 conj a + conj b) + 2 ab (conj a + conj b)
      + b^2 (conj a + 3 conj b)) / 30``

    (the simplex integrals of the barycentric monomials, exact as the degree-4 rule is).
    """
    per_region = np.array([len(r) for r in regions], np.intp)
    rings = [r for reg in regions for r in reg]
    p, lens, starts, nxt = packed if packed is not None else _rings(rings)
    cen = centres.repeat(per_region, axis=0).repeat(lens, axis=0)
    z = np.ascontiguousarray(p - cen).view(np.complex128)[:, 0]
    zn = z.take(nxt)
    za, zb = z.conj(), zn.conj()
    tri = (za * zn).imag * 0.5  # signed triangle areas, fan from the centre
    # outer rings count positive, holes negative, whatever their orientation
    region_start = (per_region.cumsum() - per_region)
    ring_sum = np.add.reduceat(tri, starts)
    is_outer = np.zeros(len(lens), bool)
    is_outer[region_start] = True
    tri *= np.where((ring_sum > 0) != is_outer, -1.0, 1.0).repeat(lens)
    a2, b2, ab = z * z, zn * zn, z * zn
    s2 = a2 + b2
    h2 = s2 + ab
    # per triangle, before the constant factors: c21 (the a^2 (3 conj a + conj b) + ...
    # sum regrouped), c20, c30, c40
    f = np.array([s2 * (za + zb) + 2 * (a2 * za + b2 * zb + ab * (za + zb)), h2,
                  s2 * (z + zn), s2 * h2 - ab * ab])
    f *= tri
    m = np.add.reduceat(f, starts[region_start], axis=1)  # a region's rings in order
    return (m * _MOMENT_SCALE).T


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
