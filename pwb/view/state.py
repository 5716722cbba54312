"""The desk as the viewer knows it: fed by the live loop or by TUIO, read as snapshots.

:class:`DeskState` holds what is on the desk now (objects, cursors, blobs, 3D pointers, the
mode, the announced meshes) in the wire format of :mod:`pwb.view.protocol`, and makes the
``frame`` snapshot the server sends. Two feeders:

- the live loop (``pwb run --view``): :meth:`DeskState.apply_live` takes one frame's
  results as the loop hands them to its TUIO encoder (:class:`pwb.output.tuio.TuioObject`
  and friends, desk metres, every frame, at full precision) with the mode;
- any TUIO source (``pwb view --tuio PORT``): :class:`TuioFeed` decodes the datagrams with
  :class:`pwb.output.listen.TuioDecoder` and maps TUIO's normalised surface coordinates
  back to desk metres (:func:`pwb.output.tuio.tuio_to_desk`); TUIO sends a ``set`` only
  when an entity moved more than ``TuioOutput.position_threshold_m`` (2 mm) or turned more
  than 1 degree, so this view is as exact as that (and exact after each full refresh).

A mesh announcement (``/pwb/mesh``, or the live loop's) names a local glTF file; it is read
once here (a binary glTF, ``.glb``, at most :data:`MAX_MESH_BYTES`) and kept in memory, so
the server hands browsers bytes, never a path. Pure: no sockets, no threads.
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

from pwb.output.listen import TuioDecoder
from pwb.output.tuio import tuio_to_desk
from pwb.view import protocol
from pwb.view.protocol import r

log = logging.getLogger(__name__)

#: Largest mesh file the viewer reads (bytes); a reconstructed hull is well under 1 MB.
MAX_MESH_BYTES = 32 * 2**20
#: Meshes kept; the oldest is dropped beyond this.
MAX_MESHES = 64
GLB_MAGIC = b"glTF"
MODES = ("gesture", "object", "capture")


class DeskState:
    """What is on the desk now, and the snapshots of it.

    Parameters
    ----------
    hello : dict
        The ``hello`` message (:func:`pwb.view.protocol.hello`): desk, views, classes.
    clock : callable
        Unix time in seconds (``time.time``), for ``wall_ms`` where the feeder gives none.
    """

    def __init__(self, hello: dict[str, Any], *, clock=time.time):
        self.hello = hello
        self.names = {int(k): v["name"] for k, v in hello.get("classes", {}).items()}
        self.clock = clock
        self.seq = 0
        self.t = 0.0
        self.wall_ms = 0.0
        self.mode = "unknown"
        self.mode_inferred = False
        self.objects: dict[int, dict] = {}
        self.cursors: dict[int, dict] = {}
        self.blobs: dict[int, dict] = {}
        self.pointers: dict[int, dict] = {}
        self.meshes: OrderedDict[int, dict] = OrderedDict()
        self.mesh_bytes: dict[int, bytes] = {}
        self.last: dict[str, Any] | None = None

    # -- the live loop ------------------------------------------------------------------
    def apply_live(self, t: float, mode: str, tuio: dict[str, list] | None,
                   wall_s: float | None = None) -> None:
        """One frame of the live loop.

        Parameters
        ----------
        t : float
            Frame time (s, the backend's clock).
        mode : str
            ``"gesture"``, ``"object"`` or ``"capture"``.
        tuio : dict or None
            ``{"objects": [TuioObject], "cursors": [TuioCursor], "blobs": [TuioBlob],
            "pointers": [Pointer3D]}`` as the loop gives its encoder; a missing key or
            None keeps what was there (e.g. during a capture).
        wall_s : float, optional
            Unix time the frame became available (default: now).
        """
        self.t, self.mode, self.mode_inferred = float(t), str(mode), False
        self.wall_ms = 1e3 * (self.clock() if wall_s is None else wall_s)
        tuio = tuio or {}
        if tuio.get("objects") is not None:
            self.objects = {int(o.s_id): self._object(int(o.s_id), int(o.class_id), o.x_m,
                                                      o.y_m, o.angle_rad)
                            for o in tuio["objects"]}
        if tuio.get("cursors") is not None:
            self.cursors = {int(c.s_id): {"id": int(c.s_id), "x": r(c.x_m), "y": r(c.y_m)}
                            for c in tuio["cursors"]}
        if tuio.get("blobs") is not None:
            self.blobs = {int(b.s_id): {"id": int(b.s_id), "x": r(b.x_m), "y": r(b.y_m),
                                        "a": r(b.angle_rad), "w": r(b.width_m),
                                        "h": r(b.height_m)} for b in tuio["blobs"]}
        if tuio.get("pointers") is not None:
            self.pointers = {}
            for p in tuio["pointers"]:
                try:
                    d = protocol.check_direction(p.direction)
                except ValueError:
                    continue
                self.pointers[int(p.s_id)] = {"id": int(p.s_id),
                                              "tip": [r(c) for c in p.tip_m], "dir": d}

    def _object(self, sid: int, class_id: int, x: float, y: float, a: float) -> dict:
        return {"id": sid, "class": class_id, "name": self.names.get(class_id, f"class {class_id}"),
                "x": r(x), "y": r(y), "a": r(a % (2 * math.pi))}

    # -- meshes -------------------------------------------------------------------------
    def add_mesh(self, sid: int, path: str | Path) -> bool:
        """Read an announced mesh (binary glTF) for object ``sid``; False when refused.

        Refused (logged, never raised: a bad announcement must not stop the viewer): not a
        ``.glb`` file, missing, larger than :data:`MAX_MESH_BYTES`, or not starting with
        the glTF magic. The mesh's pose is its object's pose now (identity when unknown).
        """
        path = Path(path)
        try:
            if path.suffix.lower() != ".glb":
                raise ValueError("not a binary glTF (.glb) file")
            size = path.stat().st_size
            if size > MAX_MESH_BYTES:
                raise ValueError(f"{size} bytes, over the {MAX_MESH_BYTES}-byte limit")
            data = path.read_bytes()
            if data[:4] != GLB_MAGIC:
                raise ValueError("does not start with the glTF magic")
        except (OSError, ValueError) as e:
            log.warning("mesh of object %d at %s not shown: %s", sid, path, e)
            return False
        o = self.objects.get(int(sid))
        pose = [o["x"], o["y"], o["a"]] if o is not None else [0.0, 0.0, 0.0]
        self.meshes[int(sid)] = {"url": f"/mesh/{int(sid)}.glb", "pose": pose}
        self.mesh_bytes[int(sid)] = data
        while len(self.meshes) > MAX_MESHES:
            old, _ = self.meshes.popitem(last=False)
            self.mesh_bytes.pop(old, None)
        return True

    # -- snapshots ----------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """The next ``frame`` message: the whole desk now (also kept as :attr:`last`)."""
        self.seq += 1
        self.last = {"type": "frame", "seq": self.seq, "t": r(self.t),
                     "wall_ms": round(self.wall_ms, 3), "mode": self.mode,
                     "mode_inferred": self.mode_inferred,
                     "objects": list(self.objects.values()),
                     "cursors": list(self.cursors.values()),
                     "blobs": list(self.blobs.values()),
                     "pointers": list(self.pointers.values()),
                     "meshes": {str(k): v for k, v in self.meshes.items()}}
        return self.last


class TuioFeed:
    """TUIO datagrams (any source) into a :class:`DeskState`.

    Parameters
    ----------
    state : DeskState
        Its ``hello`` gives the desk size that maps TUIO's 0..1 coordinates to metres.
    """

    def __init__(self, state: DeskState):
        self.state = state
        desk = state.hello["desk"]
        self.width, self.depth = float(desk["width"]), float(desk["depth"])
        self.decoder = TuioDecoder()
        self.live: dict[str, dict[int, dict]] = {"2Dobj": {}, "2Dcur": {}, "2Dblb": {},
                                                  "p3d": {}}
        self.datagrams = 0

    def feed(self, dgram: bytes, wall_s: float | None = None) -> bool:
        """Decode one datagram into the state; True when the desk changed.

        ``wall_s``: Unix time the datagram arrived (default now).
        """
        self.datagrams += 1
        events = self.decoder.feed(dgram)
        st = self.state
        st.wall_ms = 1e3 * (st.clock() if wall_s is None else wall_s)
        changed = set()
        for e in events:
            if e.kind == "mesh":
                st.add_mesh(e.s_id, e.values["path"])
                changed.add("mesh")
                continue
            live = self.live[e.profile]
            if e.kind == "remove":
                live.pop(e.s_id, None)
            else:
                live[e.s_id] = e.values
            changed.add(e.profile)
        for prof in changed - {"mesh"}:
            self._rebuild(prof)
        if changed - {"mesh"}:
            self._infer_mode()
        return bool(changed)

    def _desk(self, v: dict) -> tuple[float, float]:
        return tuio_to_desk(float(v["x"]), float(v["y"]), width_m=self.width,
                            depth_m=self.depth)

    def _rebuild(self, profile: str) -> None:
        st, live = self.state, self.live[profile]
        if profile == "2Dobj":
            st.objects = {}
            for s, v in live.items():
                x, y = self._desk(v)
                st.objects[s] = st._object(s, int(v["class_id"]), x, y, -float(v["a"]))
        elif profile == "2Dcur":
            st.cursors = {}
            for s, v in live.items():
                x, y = self._desk(v)
                st.cursors[s] = {"id": s, "x": r(x), "y": r(y)}
        elif profile == "2Dblb":
            st.blobs = {}
            for s, v in live.items():
                x, y = self._desk(v)
                st.blobs[s] = {"id": s, "x": r(x), "y": r(y),
                               "a": r((-float(v["a"])) % (2 * math.pi)),
                               "w": r(float(v["w"]) * self.width),
                               "h": r(float(v["h"]) * self.depth)}
        else:  # p3d: axes as TUIO runs them (x right, y towards the user, z up)
            st.pointers = {}
            for s, v in live.items():
                x, y = self._desk(v)
                try:
                    d = protocol.check_direction((v["x_ax"], -float(v["y_ax"]), v["z_ax"]))
                except (ValueError, KeyError):
                    continue
                st.pointers[s] = {"id": s, "tip": [r(x), r(y), r(float(v["z"]) * self.depth)],
                                  "dir": d}

    def _infer_mode(self) -> None:
        st = self.state
        st.mode_inferred = True
        if st.pointers or st.cursors:
            st.mode = "gesture"
        elif st.objects or st.blobs:
            st.mode = "object"
