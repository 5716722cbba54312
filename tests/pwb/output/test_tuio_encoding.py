"""TUIO / OSC encoding, byte for byte, and cross-checked with python-osc's parser."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import pytest
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_message import OscMessage

from pwb.config import TUIO_OUTPUT
from pwb.output import osc
from pwb.output.tuio import (
    Pointer3D,
    TuioBlob,
    TuioCursor,
    TuioEncoder,
    TuioObject,
    desk_angle_to_tuio,
    desk_to_tuio,
    encode_mesh,
    tuio_to_desk,
)

I1 = b"\x00\x00\x00\x01"
F0, F_HALF, F1 = b"\x00\x00\x00\x00", b"\x3f\x00\x00\x00", b"\x3f\x80\x00\x00"
IMMEDIATE = b"\x00\x00\x00\x00\x00\x00\x00\x01"


def msgs(dgram: bytes) -> list[OscMessage]:
    return list(OscBundle(dgram))


def type_tags(msg: bytes) -> str:
    """The type tag string of an encoded message, read from the raw bytes."""
    addr_end = msg.index(b"\x00")
    start = (addr_end // 4 + 1) * 4
    return msg[start:msg.index(b"\x00", start)].decode()


def elements(dgram: bytes) -> list[bytes]:
    """A bundle's raw elements (size-prefixed), read by hand."""
    assert dgram[:16] == b"#bundle\x00" + IMMEDIATE
    out, i = [], 16
    while i < len(dgram):
        (n,) = struct.unpack(">i", dgram[i:i + 4])
        out.append(dgram[i + 4:i + 4 + n])
        i += 4 + n
    assert i == len(dgram)
    return out


# --- OSC atoms --------------------------------------------------------------------------

@pytest.mark.parametrize("s, expected", [
    ("", b"\x00\x00\x00\x00"), ("a", b"a\x00\x00\x00"), ("abc", b"abc\x00"),
    ("abcd", b"abcd\x00\x00\x00\x00"), ("abcde", b"abcde\x00\x00\x00"),
])
def test_osc_strings_are_nul_terminated_and_padded_to_4(s, expected):
    assert osc.osc_string(s) == expected


def test_osc_numbers_are_big_endian_int32_and_float32():
    assert osc.osc_int32(1) == I1
    assert osc.osc_int32(-1) == b"\xff\xff\xff\xff"
    assert osc.osc_float32(1.0) == F1
    assert osc.osc_float32(0.5) == F_HALF
    assert osc.osc_float32(-2.0) == b"\xc0\x00\x00\x00"
    with pytest.raises(ValueError, match="int32"):
        osc.osc_int32(2**31)
    with pytest.raises(ValueError, match="finite"):
        osc.osc_float32(math.nan)
    with pytest.raises(ValueError, match="ASCII"):
        osc.osc_string("é")


def test_osc_timetags_are_ntp():
    assert osc.osc_timetag(None) == IMMEDIATE
    assert osc.osc_timetag(0.5) == struct.pack(">II", 2_208_988_800, 2**31)


def test_message_with_explicit_types_sends_integral_floats_as_f():
    assert osc.message("/a", "fi", 2, 2) == b"/a\x00\x00" + b",fi\x00" + b"\x40\x00\x00\x00" + \
        b"\x00\x00\x00\x02"
    with pytest.raises(ValueError, match="2 arguments"):
        osc.message("/a", "ff", 1.0)


# --- TUIO 1.1 messages and bundles, byte for byte ---------------------------------------

def test_2dobj_bundle_byte_for_byte():
    enc = TuioEncoder(source="pwb@host")
    (dgram,) = enc.update(0.0, objects=[TuioObject(1, 7, 0.0, 0.0, 0.0)])
    source = (b"/tuio/2Dobj\x00" b",ss\x00" b"source\x00\x00" b"pwb@host\x00\x00\x00\x00")
    alive = b"/tuio/2Dobj\x00" b",si\x00" b"alive\x00\x00\x00" + I1
    # set s i x y a X Y A m r: ',siiffffffff' is 12 characters, so 16 bytes with the NULs
    set_ = (b"/tuio/2Dobj\x00" b",siiffffffff\x00\x00\x00\x00" b"set\x00" + I1
            + b"\x00\x00\x00\x07" + F_HALF + F_HALF + F0 * 6)
    fseq = b"/tuio/2Dobj\x00" b",si\x00" b"fseq\x00\x00\x00\x00" + I1
    expected = b"#bundle\x00" + IMMEDIATE + b"".join(
        struct.pack(">i", len(m)) + m for m in (source, alive, set_, fseq))
    assert dgram == expected
    assert [len(m) for m in (source, alive, set_, fseq)] == [36, 28, 72, 28]


def test_alive_with_no_entities_and_the_order_source_alive_set_fseq():
    enc = TuioEncoder(source="pwb@host")
    (dgram,) = enc.update(0.0, cursors=[])
    assert elements(dgram)[1] == b"/tuio/2Dcur\x00" b",s\x00\x00" b"alive\x00\x00\x00"
    (dgram,) = enc.update(0.1, cursors=[TuioCursor(4, 0.1, 0.1)])
    assert [(m.address, m.params[0]) for m in msgs(dgram)] == [
        ("/tuio/2Dcur", "source"), ("/tuio/2Dcur", "alive"), ("/tuio/2Dcur", "set"),
        ("/tuio/2Dcur", "fseq")]


def test_every_float_is_typed_f_and_every_id_i():
    enc = TuioEncoder()
    out = enc.update(0.0, objects=[TuioObject(1, 2, 0.0, 0.0)], cursors=[TuioCursor(3, 0, 0)],
                     blobs=[TuioBlob(5, 0, 0, 0, 0, 0, 0)],
                     pointers=[Pointer3D(6, (0, 0, 0), (0, 0, -1))])
    tags = {}
    for dgram in out:
        for m in elements(dgram):
            tags.setdefault(m[:m.index(b"\x00")].decode(), set()).add(type_tags(m))
    assert tags["/tuio/2Dobj"] == {",ss", ",si", ",siiffffffff"}
    assert tags["/tuio/2Dcur"] == {",ss", ",si", ",sifffff"}
    assert tags["/tuio/2Dblb"] == {",ss", ",si", ",si" + "f" * 11}
    assert tags["/tuio2/frm"] == {",itis"}
    assert tags["/tuio2/p3d"] == {",iii" + "f" * 13}
    assert tags["/tuio2/alv"] == {",i"}


def test_python_osc_decodes_the_values():
    enc = TuioEncoder(source="pwb@host")
    obj = TuioObject(11, 3, 0.4, -0.3, math.pi / 2)
    blob = TuioBlob(12, -0.4, 0.3, 0.0, 0.16, 0.12, 0.0144)
    d_obj, d_cur, d_blb = enc.update(0.0, objects=[obj], cursors=[TuioCursor(13, 0.0, 0.6)],
                                     blobs=[blob])
    s = msgs(d_obj)[2].params
    assert s[:3] == ["set", 11, 3]
    assert s[3:6] == pytest.approx([0.75, 0.75, 1.5 * math.pi], rel=1e-6)
    assert msgs(d_cur)[2].params[2:4] == pytest.approx([0.5, 0.0])
    b = msgs(d_blb)[2].params
    assert b[2:8] == pytest.approx([0.25, 0.25, 0.0, 0.1, 0.1, 0.0075], rel=1e-6)
    assert msgs(d_obj)[0].params == ["source", "pwb@host"]
    assert msgs(d_obj)[-1].params == ["fseq", 1]


# --- the coordinate mapping -------------------------------------------------------------

def test_desk_to_tuio_puts_the_far_left_corner_at_the_origin():
    assert desk_to_tuio(-0.8, 0.6) == (0.0, 0.0)    # far left: top-left as the user sees it
    assert desk_to_tuio(0.8, -0.6) == (1.0, 1.0)    # near right
    assert desk_to_tuio(0.0, 0.0) == (0.5, 0.5)
    assert desk_to_tuio(0.4, 0.3) == (0.75, 0.25)   # right and away: right, up the screen
    assert tuio_to_desk(*desk_to_tuio(0.123, -0.456)) == pytest.approx((0.123, -0.456))
    assert desk_to_tuio(0.5, 0.5, width_m=2.0, depth_m=1.0) == (0.75, 0.0)


def test_angles_turn_clockwise_in_tuio():
    assert desk_angle_to_tuio(0.0) == 0.0
    # pointing away from the user (desk +y) is "up" the screen: TUIO -pi/2, i.e. 3 pi/2
    assert desk_angle_to_tuio(math.pi / 2) == pytest.approx(1.5 * math.pi)
    assert desk_angle_to_tuio(-math.pi / 2) == pytest.approx(0.5 * math.pi)
    # never float32(2 pi), which is outside 0..2 pi
    assert desk_angle_to_tuio(1e-9) == 0.0


def test_velocities_by_differences_in_tuio_units():
    enc = TuioEncoder()
    enc.update(0.0, objects=[TuioObject(1, 0, 0.0, 0.0, 0.0)])
    (d,) = enc.update(0.1, objects=[TuioObject(1, 0, 0.16, 0.12, 0.1 * math.pi)])
    _, _, _, x, y, a, X, Y, A, m, r = msgs(d)[2].params
    assert (X, Y) == pytest.approx((1.0, -1.0), rel=1e-5)  # +y on the desk is up the screen
    assert A == pytest.approx(-0.5, rel=1e-5)              # CCW on the desk: -0.5 turn/s
    assert m == pytest.approx(math.sqrt(2) / 0.1, rel=1e-5)
    assert r == pytest.approx(-5.0, rel=1e-5)
    # given velocities win over differences
    (d,) = enc.update(0.2, objects=[TuioObject(1, 0, 0.5, 0.12, 0.1 * math.pi,
                                               velocity_mps=(0.0, 0.6), omega_radps=0.0)])
    assert msgs(d)[2].params[6:9] == pytest.approx([0.0, -0.5, 0.0])


# --- set only what changed, and the periodic refresh -----------------------------------

def sets_of(dgram: bytes) -> list[int]:
    return [m.params[1] for m in msgs(dgram) if m.params[0] == "set"]


def alive_of(dgram: bytes) -> list[int]:
    return [m for m in msgs(dgram) if m.params[0] == "alive"][0].params[1:]


def test_set_only_for_entities_that_moved_beyond_the_threshold():
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, refresh_frames=1000, refresh_s=1e9))
    a, b = TuioObject(1, 0, 0.0, 0.0), TuioObject(2, 0, 0.3, 0.3)
    (d,) = enc.update(0.00, objects=[a, b])
    assert sets_of(d) == [1, 2]                           # new: both
    (d,) = enc.update(0.05, objects=[replace(a, x_m=0.001), replace(b, x_m=0.35)])
    assert sets_of(d) == [2] and alive_of(d) == [1, 2]    # 1 mm is below 2 mm
    (d,) = enc.update(0.10, objects=[replace(a, x_m=0.0015), replace(b, x_m=0.35)])
    assert sets_of(d) == []                               # measured from the last *sent* state
    (d,) = enc.update(0.15, objects=[replace(a, x_m=0.0025), replace(b, angle_rad=0.1)])
    assert sets_of(d) == [1, 2]                           # 2.5 mm; a 5.7 degree turn
    (d,) = enc.update(0.20, objects=[replace(a, x_m=0.0025, class_id=4)])
    assert sets_of(d) == [1] and alive_of(d) == [1]       # recognised; 2 left
    (d,) = enc.update(0.25, objects=[replace(a, x_m=0.0025, class_id=4), b])
    assert sets_of(d) == [2]                              # 2 is back: new again


def test_full_refresh_every_n_frames_or_t_seconds():
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, refresh_frames=5, refresh_s=10.0))
    objs = [TuioObject(1, 0, 0.0, 0.0), TuioObject(2, 0, 0.2, 0.0)]
    counts = [len(sets_of(enc.update(0.01 * k, objects=objs)[0])) for k in range(11)]
    assert counts == [2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2]
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, refresh_frames=1000, refresh_s=1.0))
    counts = [len(sets_of(enc.update(t, objects=objs)[0])) for t in (0.0, 0.5, 0.99, 1.0, 1.5)]
    assert counts == [2, 0, 0, 2, 0]


def test_fseq_counts_frames_and_skipped_profiles_send_nothing():
    enc = TuioEncoder()
    assert enc.update(0.0) == []
    out = enc.update(0.1, objects=[], blobs=[])
    assert [msgs(d)[-1].params for d in out] == [["fseq", 2], ["fseq", 2]]
    assert enc.frame_id == 2


# --- oversize bundles are split ----------------------------------------------------------

def test_a_bundle_over_the_datagram_limit_is_split_like_the_reference_server():
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=300))
    objs = [TuioObject(i, 0, 0.05 * i, 0.0) for i in range(1, 9)]
    out = enc.update(0.0, objects=objs)
    assert len(out) > 1 and all(len(d) <= 300 for d in out)
    for d in out:
        assert [m.params[0] for m in msgs(d)][:2] == ["source", "alive"]
        assert alive_of(d) == list(range(1, 9))
    assert [msgs(d)[-1].params for d in out] == [["fseq", -1]] * (len(out) - 1) + [["fseq", 1]]
    assert sorted(s for d in out for s in sets_of(d)) == list(range(1, 9))
    with pytest.raises(ValueError, match="max_datagram_bytes"):
        TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=80)).update(
            0.0, objects=objs)


# --- TUIO 2.0 p3d ------------------------------------------------------------------------

def test_p3d_bundle_frm_first_alv_last_byte_for_byte_head():
    enc = TuioEncoder(source="pwb@host")
    tip, direction = (0.4, -0.3, 0.24), (0.0, 3.0, -4.0)
    (d,) = enc.update(5.0, pointers=[Pointer3D(9, tip, direction, type_id=1)],
                      wall_time_s=1.5)
    frm, p3d, alv = elements(d)
    assert frm == (b"/tuio2/frm\x00\x00" b",itis\x00\x00\x00" + I1
                   + struct.pack(">II", 2_208_988_801, 2**31)
                   + struct.pack(">i", 320 << 16 | 240) + b"pwb:0@host\x00\x00")
    assert alv == b"/tuio2/alv\x00\x00" b",i\x00\x00" + b"\x00\x00\x00\x09"
    args = OscMessage(p3d).params
    assert OscMessage(p3d).address == "/tuio2/p3d"
    assert args[:3] == [9, 1, 0]
    assert args[3:6] == pytest.approx([0.75, 0.75, 0.2], rel=1e-6)   # z / desk depth
    assert args[6:9] == pytest.approx([0.0, -0.6, -0.8], rel=1e-6)   # unit, y towards user
    assert args[9] == pytest.approx(TUIO_OUTPUT.pointer_radius_m / 1.2, rel=1e-6)


def test_p3d_only_when_the_ray_changed():
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, refresh_frames=1000, refresh_s=1e9))
    p = Pointer3D(1, (0.0, 0.0, 0.3), (0.0, 1.0, -1.0))
    assert len(elements(enc.update(0.0, pointers=[p])[0])) == 3
    assert len(elements(enc.update(0.1, pointers=[replace(p, tip_m=(0.0, 0.001, 0.3))])[0])) == 2
    turned = replace(p, direction=(0.1, 1.0, -1.0))                   # ~4 degrees
    assert len(elements(enc.update(0.2, pointers=[turned])[0])) == 3
    frm, alv = elements(enc.update(0.3, pointers=[])[0])
    assert OscMessage(alv).params == []


# --- the mesh announcement and bad input -------------------------------------------------

def test_mesh_announcement():
    m = encode_mesh(7, "/out/meshes/obj 7.gltf")
    assert m == (b"/pwb/mesh\x00\x00\x00" b",is\x00" b"\x00\x00\x00\x07"
                 b"/out/meshes/obj%207.gltf\x00\x00\x00\x00")
    assert OscMessage(m).params == [7, "/out/meshes/obj%207.gltf"]


def test_bad_input_is_refused_with_what_to_fix():
    enc = TuioEncoder()
    with pytest.raises(ValueError, match="appear twice"):
        enc.update(0.0, objects=[TuioObject(1, 0, 0, 0), TuioObject(1, 0, 0.1, 0)])
    with pytest.raises(ValueError, match="non-finite"):
        enc.update(0.0, cursors=[TuioCursor(1, math.nan, 0)])
    with pytest.raises(ValueError, match="no length"):
        enc.update(0.0, pointers=[Pointer3D(1, (0, 0, 0.2), (0, 0, 0))])
    with pytest.raises(ValueError, match="65507"):
        TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=70000))


def test_encoder_from_rig_uses_its_desk_and_camera(rig):
    enc = TuioEncoder.from_rig(rig, source="pwb@host")
    (d,) = enc.update(0.0, objects=[TuioObject(1, 0, rig.desk.width / 4, 0.0)])
    assert msgs(d)[2].params[3] == pytest.approx(0.75)
    (d,) = enc.update(0.1, pointers=[Pointer3D(2, (0, 0, 0.1), (0, 0, -1))])
    w, h = rig.under_camera.width, rig.under_camera.height
    assert msgs(d)[0].params[2] == (w << 16 | h)
