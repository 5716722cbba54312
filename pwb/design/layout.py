"""From a sweep's parameters to rig overrides (the keys a rig file knows).

Stage: design. Ring 1 is the base rig's ring (``ceiling_lights.count/radius/height/
start_angle``); ``ring2.*`` adds a second ring (another elevation: the mix), ``overhead``
lamps straight above the desk centre, ``lights`` fixes the total (ring 1 takes what the
others leave), ``light.K.x|y|z`` moves light K of the result. A layout of ring 1 alone is
written as ring keys; any other as explicit ``positions``. Cameras: ``under_camera.
resolution``, ``side_camera.position``/``target`` (whole or one axis), ``side_camera.fov_x``.
"""

from __future__ import annotations

import re

import numpy as np

from pwb.errors import ConfigError
from pwb.rig import ring_positions


def overrides_for(params: dict, base_flat: dict) -> dict:
    """Rig overrides (tables of keys the rig loader knows) for one parameter set.

    Raises
    ------
    ConfigError
        The parameters leave ring 1 without a light, or the base has no ring to start from.
    """
    cl = base_flat.get("ceiling_lights", {})
    ring_keys = ("count", "radius", "height", "start_angle")
    ring = {k: params.get(f"ceiling_lights.{k}", cl.get(k)) for k in ring_keys}
    if ring["start_angle"] is None:
        ring["start_angle"] = -90.0
    if any(ring[k] is None for k in ("count", "radius", "height")):
        raise ConfigError("base rig", "[ceiling_lights]", "has no ring (count, radius, "
                          "height) to vary", "sweep from a ring rig such as reference.toml")
    n2 = int(params.get("ring2.count", 0))
    n_over = int(params.get("overhead", 0))
    if "lights" in params:
        ring["count"] = int(params["lights"]) - n2 - n_over
    if int(ring["count"]) < 1:
        raise ConfigError("space", "lights", f"leaves ring 1 with {ring['count']} lights",
                          "keep ring2.count + overhead below lights")
    moved = {k: v for k, v in params.items() if re.fullmatch(r"light\.\d+\.(x|y|z)", k)}
    out: dict = {}
    if n2 == 0 and n_over == 0 and not moved:
        out["ceiling_lights"] = {"count": int(ring["count"]), "radius": float(ring["radius"]),
                                 "height": float(ring["height"]),
                                 "start_angle": float(ring["start_angle"])}
    else:
        pos = [ring_positions(int(ring["count"]), float(ring["radius"]), float(ring["height"]),
                              float(ring["start_angle"]))]
        if n2:
            pos.append(ring_positions(
                n2, float(params.get("ring2.radius", ring["radius"])),
                float(params.get("ring2.height", ring["height"])),
                float(params.get("ring2.start_angle", ring["start_angle"] + 180.0 / n2))))
        if n_over:
            h = float(params.get("overhead.height", ring["height"]))
            pos.append(np.array([[0.0, 0.0, h]] * n_over))
        p = np.concatenate(pos)
        for k, v in moved.items():
            _, idx, axis = k.split(".")
            if int(idx) < len(p):
                p[int(idx), "xyz".index(axis)] = float(v)
        out["ceiling_lights"] = {"positions": np.round(p, 4).tolist()}
    for cam in ("under_camera", "side_camera"):
        base_cam = base_flat.get(cam, {})
        tab = {}
        for k, v in params.items():
            if not k.startswith(cam + "."):
                continue
            parts = k.split(".")[1:]
            if len(parts) == 1:
                tab[parts[0]] = list(v) if isinstance(v, tuple | list) else float(v)
            else:
                vec = list(tab.get(parts[0], base_cam.get(parts[0])))
                vec["xyz".index(parts[1])] = float(v)
                tab[parts[0]] = vec
        if "resolution" in tab:
            tab["resolution"] = [int(x) for x in tab["resolution"]]
        if tab:
            out[cam] = tab
    return out
