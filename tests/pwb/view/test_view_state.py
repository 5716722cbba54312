"""The viewer's desk state: fed by TUIO datagrams from pwb's encoder, or by the live loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pwb.output.tuio import Pointer3D, TuioBlob, TuioCursor, TuioEncoder, TuioObject, encode_mesh
from pwb.view import protocol
from pwb.view.state import DeskState, TuioFeed


def _angle_deg(u, v) -> float:
    u, v = np.asarray(u, float), np.asarray(v, float)
    c = u @ v / np.linalg.norm(u) / np.linalg.norm(v)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def test_footprint_is_the_learned_shape(library):
    from shapely.geometry import Polygon

    for name, area in (("cone", math.pi * 0.045 ** 2), ("l_block", 0.1 * 0.04 + 0.04 * 0.04)):
        poly = Polygon(protocol.footprint(library.models[name]))
        assert poly.is_valid
        assert poly.area == pytest.approx(area, rel=0.03)
    # the reference point is the bounding-box centre of the first view: the L's box centre
    fp = np.array(protocol.footprint(library.models["l_block"]))
    lo, hi = fp.min(axis=0), fp.max(axis=0)
    assert np.allclose((lo + hi) / 2, 0.0, atol=2e-3)


def test_tuio_feed_maps_back_to_desk_metres(rig, hello, mesh_file):
    enc = TuioEncoder.from_rig(rig)
    state = DeskState(hello)
    feed = TuioFeed(state)
    objs = [TuioObject(3, 0, 0.25, -0.20, 0.3), TuioObject(5, 1, -0.3123, 0.1077, 5.9)]
    ptr = Pointer3D(1, (0.15, -0.45, 0.25), (-0.05, 0.65, -0.25))
    for dg in enc.update(0.0, objects=objs, cursors=[TuioCursor(1, 0.1, 0.2)],
                         blobs=[TuioBlob(7, -0.5, -0.3, 0.2, 0.12, 0.06, 0.007)],
                         pointers=[ptr]):
        feed.feed(dg)
    feed.feed(encode_mesh(3, str(mesh_file)))
    snap = state.snapshot()
    got = {o["id"]: o for o in snap["objects"]}
    for o in objs:
        g = got[o.s_id]
        assert math.hypot(g["x"] - o.x_m, g["y"] - o.y_m) < 1e-6   # float32 on the wire
        assert abs((g["a"] - o.angle_rad + math.pi) % (2 * math.pi) - math.pi) < 1e-5
    assert got[3]["name"] == "cone" and got[5]["name"] == "l_block"
    (p,) = snap["pointers"]
    assert np.allclose(p["tip"], ptr.tip_m, atol=1e-6)
    assert _angle_deg(p["dir"], ptr.direction) < 1e-3
    (b,) = snap["blobs"]
    assert (b["w"], b["h"]) == pytest.approx((0.12, 0.06), abs=1e-6)
    assert snap["cursors"] == [{"id": 1, "x": pytest.approx(0.1), "y": pytest.approx(0.2)}]
    assert snap["mode"] == "gesture" and snap["mode_inferred"]
    assert snap["meshes"] == {"3": {"url": "/mesh/3.glb", "pose": [0.25, -0.2, 0.3]}}
    assert state.mesh_bytes[3] == mesh_file.read_bytes()
    # everything leaves: removals reach the state
    for dg in enc.update(0.1, objects=[], cursors=[], blobs=[], pointers=[]):
        feed.feed(dg)
    snap = state.snapshot()
    assert snap["objects"] == snap["pointers"] == snap["blobs"] == snap["cursors"] == []
    assert snap["seq"] == 2


def test_bad_mesh_announcements_are_refused(hello, tmp_path, mesh_file, caplog):
    state = DeskState(hello)
    fake = tmp_path / "x.glb"
    fake.write_bytes(b"not a gltf file")
    other = tmp_path / "passwd"
    other.write_text("root:x:0:0")
    assert not state.add_mesh(1, fake)
    assert not state.add_mesh(2, other)
    assert not state.add_mesh(3, tmp_path / "missing.glb")
    assert state.meshes == {} and "not shown" in caplog.text
    assert state.add_mesh(4, mesh_file)


def test_live_frames_keep_full_precision(hello):
    state = DeskState(hello, clock=lambda: 100.0)
    tuio = {"objects": [TuioObject(2, 1, 0.123456789, -0.2, -0.5)], "cursors": [],
            "blobs": [], "pointers": [Pointer3D(1, (0.0, -0.5, 0.3), (0.0, 2.0, -1.0))]}
    state.apply_live(4.5, "gesture", tuio, wall_s=99.5)
    snap = state.snapshot()
    assert snap["objects"][0]["x"] == 0.123457 and snap["objects"][0]["name"] == "l_block"
    assert snap["objects"][0]["a"] == pytest.approx(2 * math.pi - 0.5, abs=1e-6)
    assert snap["pointers"][0]["dir"] == pytest.approx([0.0, 2 / 5 ** 0.5, -1 / 5 ** 0.5],
                                                       abs=1e-6)
    assert (snap["mode"], snap["mode_inferred"], snap["wall_ms"]) == ("gesture", False, 99500.0)
    state.apply_live(4.6, "capture", None)   # a capture: the desk as it was
    snap = state.snapshot()
    assert snap["mode"] == "capture" and len(snap["objects"]) == 1
    assert protocol.encode(snap).startswith('{"type":"frame"')
