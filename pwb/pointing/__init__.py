"""Deictic gesture tracking (the paper's section 6): arm shadow + side view -> 3D ray.

A one-way pipeline of views, each analysed once into a typed observation
(:mod:`~pwb.pointing.observations`):

- image primitives: :mod:`~pwb.pointing.border` (border-touching regions, sub-pixel edges)
  and :mod:`~pwb.pointing.arm_axis` (a limb's outline edges, the axis plane between them);
  camera maths: :mod:`~pwb.pointing.projection`;
- the views: :mod:`~pwb.pointing.shadow_view` (shadow frame -> ``ShadowObservation``: arms,
  origins and fingertips in pixels and on the desk) and :mod:`~pwb.pointing.side_view`
  (side frame, searched along the shadow's light rays -> ``SideObservation``: crossing,
  fingertip, upper-arm edges);
- geometry over the observations, no image analysis: :mod:`~pwb.pointing.triangulation`
  (the light rays' images; the shadow plane cut by the side camera's rays ->
  :class:`~pwb.pointing.ray.PointingRay`);
- wiring: :mod:`~pwb.pointing.filters` and :mod:`~pwb.pointing.tracker` (asynchronous
  cameras, Kalman filtering, latency prediction, several arms).

The ``calibrate-side`` and ``point`` commands live in :mod:`pwb.cli.pointing`. Names below
load on first use, so importing the package costs nothing.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "analyze_shadow": "shadow_view", "observe_shadow": "shadow_view",
    "shadow_points_desk": "shadow_view", "shadow_reference": "shadow_view",
    "ArmObservation": "border", "BorderAnalysis": "border",
    "ConstantVelocityKalman": "filters", "OneEuroFilter": "filters",
    "LightLines": "observations", "ShadowArm": "observations",
    "ShadowObservation": "observations", "SideArm": "observations",
    "SideObservation": "observations", "REASONS": "ray", "PointingRay": "ray",
    "desk_cursor": "ray", "analyze_side": "side_view", "observe_side": "side_view",
    "PointingTracker": "tracker", "pair_rays": "tracker", "light_lines": "triangulation",
    "shadow_plane": "triangulation", "triangulate": "triangulation",
    "triangulate_arm": "triangulation",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"pwb.pointing.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'pwb.pointing' has no attribute {name!r}")
