"""Recognition: a blob's shape against the library, rotation-invariantly; and its pose.

Stage: tracking, classification. The radial signature is compared with every template of
every object under all 72 cyclic shifts (one matrix product); the best shift is the
object's coarse angle (5 degree steps, refined by a parabola). The distance combines the
rms signature difference with the difference of hole radii (round shapes differ by size
and holes, both in the signature and the hole term). A shape is reported as **unknown**
unless its best object is within the acceptance distance and clearly better than the
next object (a ratio test): nothing is forced into a class. Near a track's last position
the acceptance distance grows (tracking informs recognition, as in the paper). A shape
with thin features (a star's 1-2 px spikes, which the 72 rays hit or miss as it turns)
has its acceptance scaled with its own detail (:func:`acceptance_for`), and where it has
no orientation moment (symmetry of an order no moment has, e.g. 10) its fine angle is
searched (:func:`_searched`).

The fine angle comes from the phase of the model's orientation moment
(:mod:`pwb.tracking.library`), resolved against the coarse angle; the reported position is
the centroid plus the model's reference offset turned by that angle. Both live in
:mod:`pwb.tracking.pose` (re-exported here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pwb.config import OBJECTS
from pwb.tracking.library import ObjectLibrary
from pwb.tracking.model import ObjectModel
from pwb.tracking.pose import estimate_angle, reference_point, rotate, wrap  # noqa: F401 (re-exported)
from pwb.tracking.signature import MOMENT_M, Shape, best_shift, cyclic_costs, radial_signature

#: A model whose :attr:`~pwb.tracking.library.ObjectModel.detail` exceeds this (m) and that
#: has no orientation moment gets its fine angle by search (:func:`_searched`).
DETAIL_SEARCH_M = 2.0e-3
#: Grid of the angle search over two direction steps.
ANGLE_SEARCH_STEPS = 21
#: Acceptance of a detailed shape: this many times its own sub-step signature change.
DETAIL_ACCEPT_GAIN = 0.5


@dataclass(frozen=True)
class Candidate:
    """One object's best fit to a shape."""

    name: str
    distance: float  # m, rms signature difference combined with the hole term
    angle: float  # coarse rotation of the shape against the object frame (rad)
    template: int
    accept: float = 0.0  # the object's own acceptance floor (m), acceptance_for


@dataclass(frozen=True)
class Match:
    """A recognition decision.

    Attributes
    ----------
    name : str or None
        The object, or None for unknown.
    distance : float
        Its distance (m).
    second : float
        Distance of the next-best object (m); inf when there is none.
    angle : float
        Coarse angle (rad).
    certain : bool
        Distance below ``OBJECTS.certain_rms_m``: a signature worth no refinement.
    reason : str
        Why unknown ("" when recognised).
    """

    name: str | None
    distance: float
    second: float
    angle: float
    certain: bool
    reason: str = ""


def _stack(library: ObjectLibrary):
    """All templates of a library as one matrix, cached on the library object."""
    key = tuple((n, len(m.templates)) for n, m in library.models.items())
    cache = getattr(library, "_stack_cache", None)
    if cache is not None and cache[0] == key:
        return cache[1]
    names, owner, rows, holes = [], [], [], []
    for i, (n, m) in enumerate(library.models.items()):
        names.append(n)
        owner.extend([i] * len(m.templates))
        rows.append(m.templates)
        holes.append(m.hole_radius)
    T = np.vstack(rows) if rows else np.zeros((0, OBJECTS.directions))
    val = (names, np.asarray(owner, np.intp), T, np.asarray(holes))
    library._stack_cache = (key, val)  # type: ignore[attr-defined]
    return val


def _refined(shape: Shape, model: ObjectModel, coarse: float) -> tuple[float, float, int]:
    """Distance at the fine angle: the shape's signature sampled in the object frame.

    Sampling the observed contour at ``2 pi k / D + angle`` removes the up-to-half-step
    misalignment of a cyclic shift (several millimetres near a square's corners). The rms
    leaves out the worst ``OBJECTS.trim_fraction`` of the directions: where a ray grazes
    the tip of a concave shape's arm (an F, an L) its farthest crossing jumps by the arm's
    length under sub-pixel noise.

    Returns
    -------
    rms : float
        Smallest rms signature difference over the model's templates (m).
    angle : float
        Fine angle (rad).
    template : int
    """
    if model.fold == 0:
        rms, j = distance_at(shape, model, 0.0)
        return rms, 0.0, j
    if model.moment_index < 0:
        angle = estimate_angle(shape, model, coarse)
        if model.detail > DETAIL_SEARCH_M:
            return _searched(shape, model, angle)
        rms, j = distance_at(shape, model, angle)
        return rms, angle, j
    # every solution of the moment's phase within one period: a near-square footprint
    # (the doll) can fool the coarse angle by a quarter turn
    m = int(MOMENT_M[model.moment_index])
    period = model.period()
    best = None
    for k in range(max(1, int(round(m * period / (2 * np.pi))))):
        angle = estimate_angle(shape, model, coarse + 2 * np.pi * k / m)
        rms, j = distance_at(shape, model, angle)
        if best is None or rms < best[0]:
            best = (rms, angle, j)
    return best


def _searched(shape: Shape, model: ObjectModel, coarse: float) -> tuple[float, float, int]:
    """The fine angle of a detailed shape without an orientation moment (a star): the
    distance minimised over angles around the coarse one, within one direction step
    either side, by a grid of :data:`ANGLE_SEARCH_STEPS` and a parabola through the best."""
    step = 2 * np.pi / OBJECTS.directions
    grid = coarse + np.linspace(-step, step, ANGLE_SEARCH_STEPS)
    res = [distance_at(shape, model, a) for a in grid]
    d = np.array([r[0] for r in res])
    k = int(np.argmin(d))
    angle = float(grid[k])
    if 0 < k < len(grid) - 1:
        den = d[k - 1] - 2 * d[k] + d[k + 1]
        if den > 1e-12:
            angle += float(np.clip(0.5 * (d[k - 1] - d[k + 1]) / den, -0.5, 0.5)) * (
                grid[1] - grid[0])
    rms, j = distance_at(shape, model, angle)
    if rms > d[k]:
        rms, j, angle = d[k], res[k][1], float(grid[k])
    return rms, float(angle % model.period()), j


def acceptance_for(model: ObjectModel, accept: float = OBJECTS.accept_rms_m) -> float:
    """The acceptance distance (m) for one object: ``accept``, raised for a shape whose
    signature changes much under sub-step rotation (thin features: :attr:`ObjectModel.
    detail`) to :data:`DETAIL_ACCEPT_GAIN` times that change."""
    return max(accept, DETAIL_ACCEPT_GAIN * model.detail)


def distance_at(shape: Shape, model: ObjectModel, angle: float) -> tuple[float, int]:
    """Trimmed rms signature distance (m) of a shape turned back by ``angle``, and the
    nearest template. A round model compares over every cyclic shift instead."""
    if model.fold == 0:
        cost = cyclic_costs(shape.signature, model.templates).min(axis=0)
        j = int(np.argmin(cost))
        return float(np.sqrt(max(cost[j], 0.0))), j
    sig = radial_signature(shape.outer_desk, shape.centroid, offset=angle)
    d = model.templates - sig[None, :]
    d2 = np.sort(d * d, axis=1)
    keep = d2.shape[1] - int(round(OBJECTS.trim_fraction * d2.shape[1]))
    cost = d2[:, :keep].mean(axis=1)
    j = int(np.argmin(cost))
    return float(np.sqrt(cost[j])), j


def rank(shape: Shape, library: ObjectLibrary, only: str | None = None,
         refine: int = 3) -> list[Candidate]:
    """Every object's (or only one's) best fit, best first.

    The coarse fit is the best cyclic shift over all templates; the ``refine`` best
    objects are then compared at their fine angle (:func:`_refined`).

    Parameters
    ----------
    shape : Shape
    library : ObjectLibrary
    only : str, optional
        Compare with this object alone (a track's confirmed object).
    refine : int
        How many of the best objects get the fine comparison.

    Returns
    -------
    candidates : list of Candidate
        ``distance = sqrt(rms_signature^2 + (hole radius difference)^2)``; ``angle`` is the
        fine angle for refined candidates, the coarse one otherwise.
    """
    if only is not None:
        m = library.models[only]
        cost = cyclic_costs(shape.signature, m.templates)
        j = int(np.argmin(cost.min(axis=0)))
        _, coarse = best_shift(cost[:, j])
        rms, angle, j = _refined(shape, m, coarse)
        dh = shape.hole_radius - m.hole_radius
        return [Candidate(only, float(np.hypot(rms, dh)), angle, j, acceptance_for(m, 0.0))]
    names, owner, T, holes = _stack(library)
    if not len(T):
        return []
    cost = cyclic_costs(shape.signature, T)  # (D, M)
    per_t = cost.min(axis=0)
    out = []
    dh = shape.hole_radius - holes
    for i, n in enumerate(names):
        idx = np.nonzero(owner == i)[0]
        j = int(idx[np.argmin(per_t[idx])])
        rms, angle = best_shift(cost[:, j])
        out.append(Candidate(n, float(np.hypot(rms, dh[i])), angle, j - int(idx[0])))
    out.sort(key=lambda c: c.distance)
    for k, c in enumerate(out[:refine]):
        m = library.models[c.name]
        rms, angle, j = _refined(shape, m, c.angle)
        out[k] = Candidate(c.name, float(np.hypot(rms, shape.hole_radius - m.hole_radius)),
                           angle, j, acceptance_for(m, 0.0))
    out.sort(key=lambda c: c.distance)
    return out


def decide(cands: list[Candidate], *, accept: float = OBJECTS.accept_rms_m,
           prefer: str | None = None) -> Match:
    """Accept the best candidate or report unknown.

    Parameters
    ----------
    cands : list of Candidate
        From :func:`rank` over the whole library, best first.
    accept : float
        Acceptance distance (m) (larger near a track).
    prefer : str, optional
        A track's object: accepted within ``accept`` even when the ratio test fails,
        as long as no other object is clearly better.
    """
    if not cands:
        return Match(None, np.inf, np.inf, 0.0, False, "empty library")
    best = cands[0]
    second = cands[1].distance if len(cands) > 1 else np.inf
    if prefer is not None and best.name != prefer:
        mine = next((c for c in cands if c.name == prefer), None)
        if mine is not None and mine.distance < max(accept, mine.accept) and \
                best.distance > OBJECTS.ratio_to_second * mine.distance:
            return Match(prefer, mine.distance, best.distance, mine.angle,
                         mine.distance < OBJECTS.certain_rms_m)
    if best.distance > max(accept, best.accept):
        return Match(None, best.distance, second, best.angle, False,
                     f"nearest object {best.name} is {best.distance * 1e3:.1f} mm away")
    if best.name != prefer and best.distance > OBJECTS.ratio_to_second * second:
        return Match(None, best.distance, second, best.angle, False,
                     f"ambiguous: {best.name} {best.distance * 1e3:.1f} mm vs "
                     f"{cands[1].name} {second * 1e3:.1f} mm")
    return Match(best.name, best.distance, second, best.angle,
                 best.distance < OBJECTS.certain_rms_m)


def acceptance(distance_to_track: float | None) -> float:
    """Acceptance distance (m) for a blob this far (m) from a track's prediction."""
    if distance_to_track is None:
        return OBJECTS.accept_rms_m
    g = float(np.exp(-0.5 * (distance_to_track / OBJECTS.near_radius_m) ** 2))
    return OBJECTS.accept_rms_m + (OBJECTS.accept_rms_near_m - OBJECTS.accept_rms_m) * g
