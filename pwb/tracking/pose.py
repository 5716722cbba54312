"""The pose of a recognised shape: its fine angle and reference point in the desk frame.

Stage: tracking, pose. The coarse angle of a match is the best cyclic shift of the radial
signature (5 degree steps); :func:`estimate_angle` refines it from the phase of the model's
orientation moment, and :func:`reference_point` turns the model's reference offset by that
angle onto the blob's centroid. Used by learning (:mod:`pwb.tracking.library`, to turn each
view back into the object frame), recognition and the tracker. Imports only the model and the
signature.
"""

from __future__ import annotations

import cmath

import numpy as np

from pwb.tracking.model import ObjectModel
from pwb.tracking.signature import MOMENT_M, Shape


def rotate(pts: np.ndarray, angle: float) -> np.ndarray:
    """(N, 2) points turned counter-clockwise by ``angle`` (rad) about the origin."""
    c, s = np.cos(angle), np.sin(angle)
    return np.asarray(pts) @ np.array([[c, s], [-s, c]])


def wrap(angle: float, period: float = 2 * np.pi) -> float:
    """``angle`` into ``[-period / 2, period / 2)``."""
    return float((angle + period / 2) % period - period / 2)


def estimate_angle(shape: Shape, model: ObjectModel, coarse: float) -> float:
    """Fine rotation of a shape against the object frame (rad).

    From the phase of the model's orientation moment, ``(arg c_obs - arg c_model) / m``,
    taking the one of its ``m`` solutions nearest the coarse (signature) angle; the coarse
    angle itself when the model has no usable moment. Modulo the model's period, in
    ``[0, period)``; 0 for a round footprint.
    """
    if model.fold == 0:
        return 0.0
    period = model.period()
    angle = coarse
    if model.moment_index >= 0:
        m = int(MOMENT_M[model.moment_index])
        c = shape.moment(model.moment_index)
        base = (cmath.phase(c) - cmath.phase(model.moment)) / m
        step = 2 * np.pi / m
        angle = base + step * round((coarse - base) / step)
    return float(angle % period)


def reference_point(shape: Shape, model: ObjectModel, angle: float) -> np.ndarray:
    """(2,) the model's reference point on the desk for a shape at ``angle`` (m)."""
    return shape.centroid + rotate(model.ref_offset[None, :], angle)[0]
