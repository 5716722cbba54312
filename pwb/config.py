"""Pipeline settings and every tolerance, each with its reason (trimesh's ``tol`` idea).

Geometry lives in the rig file (:mod:`pwb.rig`); what the algorithms choose lives here, one
frozen dataclass per stage. Each stage's package owns its section below; values are plain
numbers in metres, radians, seconds or pixels as their names say.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FrameChecks:
    """What makes a frame unusable (all fractions of full scale)."""

    #: A frame whose 99th percentile is below this is dark: a light is out or the lens capped.
    dark_p99: float = 0.02
    #: More than this fraction of pixels at full scale: saturated (exposure far too long).
    saturated_fraction: float = 0.5


FRAME_CHECKS = FrameChecks()

# --- sections owned by the stages: segmentation/tracking, pointing, reconstruction ---------
