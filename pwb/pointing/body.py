"""The body model checked against the side view's arm.

Stage: pointing, 3D with one image look-up (issue 16). The side camera sees the whole arm,
the shoulder included (its left border lies behind it), so the body model's shoulder and
the middle of its upper arm (:func:`pwb.pointing.triangulation.shoulder_point`,
``PointingRay.elbow_world``) must project onto the side view's arm: its change image above
``side_level`` (the elbow and the forearm are not checked: a model elbow a little off a
thin forearm's image is common on good rays). A model arm off it was built on an upper-arm axis
that was not the upper arm's (the shadow's straight stretch was the forearm's, the upper
arm's shadow falling off the desk; or the side camera's and the light's planes were nearly
parallel), and :func:`pwb.pointing.tracker.pair_rays` anchors that ray on the upper-arm
point instead.
"""

from __future__ import annotations

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.border import bilinear
from pwb.pointing.projection import project_points
from pwb.types import CameraModel


def on_side_arm(change: np.ndarray | None, side_model: CameraModel, pts_world: np.ndarray,
                params: Pointing = POINTING) -> bool:
    """Whether all (N, 3) points project onto the side view's arm (``change`` above
    ``side_level``); True without a change image."""
    if change is None:
        return True
    uv = project_points(side_model, np.asarray(pts_world, np.float64).reshape(-1, 3))
    h, w = change.shape
    if not np.all((uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0)
                  & (uv[:, 1] <= h - 1)):
        return False
    return bool(np.all(bilinear(change, uv) > params.side_level))
