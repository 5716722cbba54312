"""Deictic gesture tracking (the paper's section 6): arm shadow + side view -> 3D ray.

Data flow: :mod:`~pwb.pointing.arm_shadow` (shadow frame -> origin and fingertip on the
desk) and :mod:`~pwb.pointing.side_view` (side frame -> origin and fingertip in pixels),
both through :mod:`~pwb.pointing.border`; :mod:`~pwb.pointing.arm_axis` (the upper arm's
axis plane from its outline edges); :mod:`~pwb.pointing.triangulation` (shadow plane
cut by the side camera's rays -> :class:`~pwb.pointing.ray.PointingRay`);
:mod:`~pwb.pointing.filters` and :mod:`~pwb.pointing.tracker` (asynchronous cameras,
Kalman filtering, latency prediction, several arms). The ``calibrate-side`` and ``point``
commands live in :mod:`pwb.cli.pointing`. Names below load on first use, so importing the
package costs nothing.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "analyze_shadow": "arm_shadow", "shadow_points_desk": "arm_shadow",
    "shadow_reference": "arm_shadow", "ArmObservation": "border", "BorderAnalysis": "border",
    "ConstantVelocityKalman": "filters", "OneEuroFilter": "filters", "REASONS": "ray",
    "PointingRay": "ray", "desk_cursor": "ray", "analyze_side": "side_view",
    "PointingTracker": "tracker", "pair_rays": "tracker", "shadow_plane": "triangulation",
    "triangulate_arm": "triangulation",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"pwb.pointing.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'pwb.pointing' has no attribute {name!r}")
