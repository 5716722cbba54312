"""The cost of a light layout: lights, capture time, hull time.

Stage: design. The capture (:func:`pwb.reconstruction.capture.capture_shadows`) switches
each light on in turn and keeps the first frame exposed after the lamp's ramp
(``ceiling_lights.settle_s`` plus the config's margin), switching the next light at once:
with the switch at an exposure, ``1 + floor(wait * fps)`` frames per light (the under-desk
camera alone; a side camera half a period out of step adds up to one more). The hull time
is the measured median of the floor's hulls (the pipeline's own
:func:`~pwb.reconstruction.hull.visual_hull` on exact shadows; on rendered shadows it is of
the same order).
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import RECONSTRUCTION


def frames_per_light(settle_s: float, fps: float, margin_s: float = 0.0) -> int:
    """Frames read per light before one settled frame is kept (the kept one included)."""
    wait = settle_s + margin_s
    return 1 + math.floor(wait * fps + 1e-9)


def layout_cost(rig, hull_ms: list[float] | None = None) -> dict:
    """Lights, capture and settle time (s) at the rig's frame rate, hull time (ms).

    Parameters
    ----------
    rig : pwb.rig.Rig
    hull_ms : list of float, optional
        Measured hull times; their median is reported.
    """
    fps = float(rig.render.fps)
    n = int(rig.ceiling.count)
    fpl = frames_per_light(rig.ceiling.settle_s, fps, RECONSTRUCTION.settle_margin_s)
    out = {"lights": n, "fps": fps, "settle_s": float(rig.ceiling.settle_s),
           "frames_per_light": fpl, "capture_s": n * fpl / fps,
           "settle_total_s": n * float(rig.ceiling.settle_s),
           "under_resolution": [rig.under_camera.width, rig.under_camera.height]}
    if hull_ms:
        out["hull_ms_median"] = float(np.median(hull_ms))
    return out
