"""Several users in one frame: one side-view hand per arm, and arms found apart.

Stage: pointing, 3D (issue 16, point 4). The steps :func:`pwb.pointing.tracker.pair_rays`
takes once every shadow arm has its ray, where a frame has more than one:
:func:`one_hand_each` (two arms' side tips on one hand, or one arm's tip on the other's
outline: :mod:`pwb.pointing.continuity`) and :func:`apart` (two rays found on one arm are
both refused). Split from the tracker, which wires the loop.
"""

from __future__ import annotations

import numpy as np

from pwb.config import Pointing
from pwb.pointing.continuity import off_other_arm, other_hand
from pwb.pointing.light_kernels import light_lines
from pwb.pointing.observations import LightLines, ShadowObservation, SideObservation
from pwb.pointing.one_arm import arm_ray
from pwb.pointing.ray import PointingRay
from pwb.types import CameraModel


def lines_of(lines, i: int, arm, light_world, side_model, desk_z: float, params: Pointing
             ) -> LightLines:
    """Shadow arm ``i``'s light lines: the ones given (``lines[i]``), else computed."""
    ln = lines[i] if lines is not None else None
    return ln if ln is not None else light_lines(arm.origin_desk, arm.tip_desk, light_world,
                                                 side_model, desk_z=desk_z, params=params)


def one_hand_each(rays: list[PointingRay], used: list, shadow: ShadowObservation,
                  side: SideObservation, side_model: CameraModel, light_world: np.ndarray,
                  *, desk_z: float, timestamp: float, params: Pointing,
                  under_model: CameraModel | None,
                  lines: list[LightLines | None] | None = None,
                  hold_of=None) -> list[PointingRay]:
    """One hand of the side view is one arm's: where two arms' side tips (``used``, the
    side arms their rays were made from) lie within ``side_tip_radius_px`` of each other
    and only one of them has another exit on its light line, that one takes it (the last
    of its others, :func:`pwb.pointing.continuity.other_hand`), kept when its ray is ok.
    Where neither has (two tips on one line of sight: each right in its own shadow plane)
    or both have, both stay. Tips apart: :func:`pwb.pointing.continuity.off_other_arm`
    (``hold_of(k)``: arm ``k``'s held ray, :func:`pwb.pointing.continuity.held_ray`, or
    None)."""
    out = list(rays)
    n = len(rays)
    for i in range(n):
        for j in range(i + 1, n):
            if not (out[i].ok and out[j].ok) or "continuity" in (out[i].arm_source,
                                                                 out[j].arm_source):
                continue  # a held ray's side tip is not its own (continuity.held_ray)
            if np.linalg.norm(used[i].tip_img - used[j].tip_img) > params.side_tip_radius_px:
                off_other_arm(out, used, i, j, side, side_model, params, lambda k: lines_of(
                    lines, k, shadow.arms[k], light_world, side_model, desk_z, params),
                    lambda k, alt: arm_ray(shadow, k, alt, side, side_model, light_world,
                                           desk_z=desk_z, timestamp=timestamp,
                                           params=params, under_model=under_model),
                    hold_of)
                continue
            alts = [other_hand(used[k], side,
                               lines_of(lines, k, shadow.arms[k], light_world, side_model,
                                         desk_z, params), params)
                    for k in (i, j)]
            if (alts[0] is None) == (alts[1] is None):
                continue
            q = 0 if alts[0] is not None else 1
            k = (i, j)[q]
            ray = arm_ray(shadow, k, alts[q], side, side_model, light_world, desk_z=desk_z,
                          timestamp=timestamp, params=params, under_model=under_model)
            if ray.ok:
                out[k], used[k] = ray, alts[q]
    return out


def apart(rays: list[PointingRay], params: Pointing, timestamp: float) -> list[PointingRay]:
    """Rays of several arms, each failed ``ambiguous`` where it and another were both
    found on one arm (their 3D fingertips coincide). Each ray already passed its own
    consistency check: its fingertip's shadow lands on its own shadow's fingertip."""
    out = list(rays)
    for i in range(len(rays)):
        for j in range(i + 1, len(rays)):
            a, b = rays[i], rays[j]
            if a.ok and b.ok and np.linalg.norm(a.fingertip_world - b.fingertip_world) < (
                    params.min_tip_separation_m):
                out[i] = out[j] = PointingRay.failed("ambiguous", timestamp)
    return out


