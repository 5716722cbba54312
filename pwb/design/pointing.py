"""Pointing coverage: where on the desk a pointing arm is seen by both views it needs.

Stage: design, geometry only. The arms are the twin's (``scenes/arms/pointing_arms.npz``,
written by ``scenes/arms/build_arms.py`` from ``twin.arm.random_arm_pose``). A pose is
**covered** when

- its shadow from the rig's gesture light reaches the desk's front edge (the under-desk
  image's top border, where the pipeline takes the arm's origin; a projected vertex within
  ``FRONT_STRIP_M`` of the edge) and the fingertip's shadow
  stays inside the camera's view; and
- the side camera sees the fingertip (inside its image, ``margin_px`` in) and the arm
  leaves the side image through its left border (the body carries it out there: the
  origin of the side view's analysis).

The share of covered poses, and a map of their fingertips over the desk, are the result.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import shapely

from pwb.design.truth import view_region
from pwb.env import REPO_ROOT
from pwb.errors import ConfigError
from pwb.reconstruction.projection import project_to_desk

ARMS = REPO_ROOT / "scenes" / "arms" / "pointing_arms.npz"
#: The front-edge strip (m) a shadow must reach to count as touching the image's top row.
FRONT_STRIP_M = 0.01


@lru_cache(maxsize=2)
def load_arms(path: str = str(ARMS)) -> dict:
    """The stored arm poses: ``vertices`` (N, V, 3) m, ``faces``, keypoints (N, 3)."""
    try:
        d = np.load(path)
    except FileNotFoundError:
        raise ConfigError(path, "<file>", "not found",
                          "build it: python scenes/arms/build_arms.py") from None
    out = {k: d[k] for k in d.files}
    out["vertices"] = out.pop("vertices_mm").astype(float) * 1e-3
    return out


def pointing_coverage(rig, margin_px: float = 2.0, arms_path: str = str(ARMS)) -> dict:
    """Which stored pointing poses the rig sees in both views.

    Returns
    -------
    dict
        ``pointing_pct`` (% of poses covered), ``shadow_ok_pct``, ``side_ok_pct``, and per
        pose ``tips_xy`` (N, 2) with ``covered`` (N,) bool for the map.
    """
    arms = load_arms(arms_path)
    L = rig.ceiling.positions[rig.ceiling.gesture_light]
    view = view_region(rig)
    hy = rig.desk.half_extent[1]
    side = rig.side_camera.model()
    T = side.T_cam_world
    shadow_ok, side_ok = [], []
    for verts, tip in zip(arms["vertices"], arms["fingertip"], strict=True):
        if verts[:, 2].max() >= L[2]:
            shadow_ok.append(False)
        else:
            sh = project_to_desk(verts, L, rig.desk.z)  # the shadow's points: its vertices
            tip_sh = project_to_desk(tip[None], L, rig.desk.z)[0]
            shadow_ok.append(bool((sh[:, 1] < -hy + FRONT_STRIP_M).any()) and
                             bool(shapely.contains_xy(view, *tip_sh)))
        pc = verts @ T[:3, :3].T + T[:3, 3]
        tc = T[:3, :3] @ tip + T[:3, 3]
        ok = tc[2] > 0
        if ok:
            uv = side.project(tip[None])[0]
            ok = bool(margin_px <= uv[0] <= side.width - 1 - margin_px
                      and margin_px <= uv[1] <= side.height - 1 - margin_px)
        if ok:
            front_pts = pc[pc[:, 2] > 1e-3]
            u = side.K[0, 0] * front_pts[:, 0] / front_pts[:, 2] + side.K[0, 2]
            # the arm leaves through the left border: points behind the camera or left of it
            ok = bool((pc[:, 2] <= 1e-3).any() or (u < 0).any())
        side_ok.append(ok)
    shadow_ok, side_ok = np.array(shadow_ok), np.array(side_ok)
    covered = shadow_ok & side_ok
    return {"pointing_pct": 100.0 * float(covered.mean()),
            "shadow_ok_pct": 100.0 * float(shadow_ok.mean()),
            "side_ok_pct": 100.0 * float(side_ok.mean()),
            "poses": int(len(covered)), "gesture_light": int(rig.ceiling.gesture_light),
            "tips_xy": arms["fingertip"][:, :2].tolist(), "covered": covered.tolist()}
