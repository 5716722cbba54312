"""The viewer's messages: what the page receives over the WebSocket, as JSON text.

Two messages, both JSON objects with a ``type``; desk metres and radians throughout, in
the world (desk) frame of :mod:`pwb.types` (x to the user's right, y away from the user,
z up, the glass at ``z = desk.z``)::

    {"type": "hello", "version": 1, "source": "twin:scenes/scenarios/demo.toml",
     "desk": {"width": 1.6, "depth": 1.2, "z": 0.0},
     "views": {"user": {"eye": [x, y, z], "target": [x, y, z], "up": [0, 0, 1]},
               "above": {...}, "side": {...}},
     "classes": {"0": {"name": "cone", "footprint": [[x, y], ...]}, ...}}

    {"type": "frame", "seq": 12, "t": 3.47, "wall_ms": 1.7e12, "mode": "object",
     "mode_inferred": false,
     "objects": [{"id": 3, "class": 0, "name": "cone", "x": 0.25, "y": -0.2, "a": 0.0}],
     "cursors": [{"id": 1, "x": 0.1, "y": 0.2}],
     "blobs": [{"id": 4, "x": 0.0, "y": 0.0, "a": 0.0, "w": 0.1, "h": 0.05}],
     "pointers": [{"id": 1, "tip": [x, y, z], "dir": [dx, dy, dz]}],
     "meshes": {"3": {"url": "/mesh/3.glb", "pose": [x, y, a]}}}

A ``frame`` is a whole snapshot of the desk (not a difference), so a browser that joins
late, or missed messages, is right again with the next one; the server sends the last one
to every new connection. ``seq`` counts the snapshots of one server; ``t`` is the frame
time on the source's clock (s); ``wall_ms`` the Unix time (ms) the frame's result was
available (the live loop: when its frame was read; TUIO: when its datagram arrived): the
page shows ``now - wall_ms`` as the frame-to-page latency. ``mode_inferred`` is true for a
TUIO source (TUIO carries no mode: a pointer means gesture, an object or blob object
mode). A mesh's ``pose`` is its object's pose when the mesh was announced: the mesh
(world coordinates, as reconstructed) follows the object by the object's motion since.

The footprint of a class (object frame, relative to the reference point the tracker
reports; m) is rebuilt from the library's first radial signature (72 directions from the
area centroid; :mod:`pwb.tracking.library`): point ``k`` is ``r_k (cos phi_k, sin phi_k)
- ref_offset``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

#: Bumped when a message changes shape; the page refuses another version.
VERSION = 1
#: Places kept in the JSON numbers (1 um; the direction to 1e-6, about 6e-5 degrees).
DIGITS = 6


def r(v: float) -> float:
    """A float rounded for the wire (:data:`DIGITS`)."""
    return round(float(v), DIGITS)


def encode(msg: dict[str, Any]) -> str:
    """One message as compact JSON text (NaN refused: a browser cannot parse it)."""
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)


def footprint(model) -> list[list[float]]:
    """A learned object's footprint polygon (object frame, about its reference point).

    Parameters
    ----------
    model : pwb.tracking.library.ObjectModel

    Returns
    -------
    list of [x, y]
        The polygon, counter-clockwise, m; directions where the signature is 0 (a ray that
        met nothing) are left out.
    """
    sig = np.asarray(model.templates[0], float)
    phi = 2 * np.pi * np.arange(len(sig)) / len(sig)
    pts = np.stack([sig * np.cos(phi), sig * np.sin(phi)], axis=1)[sig > 0]
    pts = pts - np.asarray(model.ref_offset, float)
    return [[r(x), r(y)] for x, y in pts]


def classes(library) -> dict[str, dict[str, Any]]:
    """``{class_id: {"name", "footprint"}}`` of an object library, ids as the live loop
    numbers them: the stable ids kept in the library
    (:attr:`pwb.tracking.library.ObjectLibrary.class_ids`), else the sorted names'."""
    if library is None:
        return {}
    ids = getattr(library, "class_ids", None) or {n: i for i, n in enumerate(library.names)}
    return {str(ids[n]): {"name": n, "footprint": footprint(library.models[n])}
            for n in library.names if n in ids}


def views(rig) -> dict[str, dict[str, list[float]]]:
    """The paper's three viewpoints for a rig: the user's, from above, from the side.

    The user stands at the front edge (``y = -depth/2``): the view is from a step behind
    and above (the whole desk in view, as over the user's shoulder); "above" looks (all
    but) straight down with the far edge at the top; "side" is the rig's side camera.
    ``up`` is z for all.
    """
    d, z = rig.desk, rig.desk.z
    side = rig.side_camera
    return {
        "user": {"eye": [0.0, r(-d.depth / 2 - 0.9), r(z + 1.0)],
                 "target": [0.0, r(0.05 * d.depth), r(z)], "up": [0.0, 0.0, 1.0]},
        # a hair in front of the vertical, so "up" (z) still gives the far edge at the top
        "above": {"eye": [0.0, r(-0.01 * d.depth), r(z + 1.25 * max(d.width, d.depth))],
                  "target": [0.0, 0.0, r(z)], "up": [0.0, 0.0, 1.0]},
        "side": {"eye": [r(v) for v in side.position], "target": [r(v) for v in side.target],
                 "up": [0.0, 0.0, 1.0]},
    }


def hello(rig, library=None, *, source: str = "") -> dict[str, Any]:
    """The ``hello`` message for a rig and an object library (None: no footprints)."""
    d = rig.desk
    return {"type": "hello", "version": VERSION, "source": source,
            "desk": {"width": r(d.width), "depth": r(d.depth), "z": r(d.z)},
            "views": views(rig), "classes": classes(library)}


def check_direction(v) -> list[float]:
    """A pointing direction as a unit 3-vector for the wire; ValueError when it has no
    length (the encoder refuses those too)."""
    x, y, z = (float(c) for c in v)
    n = math.sqrt(x * x + y * y + z * z)
    if not (n > 0 and math.isfinite(n)):
        raise ValueError(f"pointing direction {v} has no length")
    return [r(x / n), r(y / n), r(z / n)]
