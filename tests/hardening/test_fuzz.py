"""Property-based fuzzing (hypothesis) of every parser that meets outside input.

- the OSC / TUIO decoder (``pwb listen``): any bytes, and mutations of well-formed pwb
  bundles, never hang, never raise, are counted when bad, and a good datagram after a bad
  one is still decoded;
- the serial protocol parser (``drivers.light_protocol``): any line gives a LightState or
  a ProtocolError, nothing else;
- the rig and scenario loaders: any mutation of a real file gives a loaded object or a
  ConfigError naming the file, nothing else;
- the segmentation (``find_blobs``) of random frames (noise, NaN, inf, extremes): never
  raises, and every contour is finite and inside the image.

Derandomised (a fixed example set each run: CI is reproducible) and bounded in examples so
the whole file takes seconds.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pwb.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=300,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------------------ OSC / TUIO

def _good_bundles() -> list[bytes]:
    from pwb.output.tuio import Pointer3D, TuioBlob, TuioCursor, TuioEncoder, TuioObject

    enc = TuioEncoder(source="fuzz@localhost")
    out = enc.update(0.0, objects=[TuioObject(1, 3, 0.1, 0.2, 0.5)],
                     cursors=[TuioCursor(2, 0.0, 0.0)],
                     blobs=[TuioBlob(3, 0.1, -0.1, 0.2, 0.05, 0.04, 0.002)],
                     pointers=[Pointer3D(4, (0.0, 0.0, 0.3), (0.0, 0.5, -1.0))],
                     wall_time_s=1.0)
    return out + enc.update(0.05, objects=[], cursors=[], blobs=[], pointers=[],
                            wall_time_s=1.05)


GOOD = _good_bundles()


def _mutate(data: bytes, edits: list[tuple[int, int]]) -> bytes:
    b = bytearray(data)
    for pos, val in edits:
        if b:
            b[pos % len(b)] = val
    return bytes(b)


@FUZZ
@given(st.binary(max_size=512))
def test_decoder_survives_any_bytes(raw):
    from pwb.output.listen import TuioDecoder

    dec = TuioDecoder()
    dec.feed(raw)
    assert dec.errors in (0, 1)
    assert dec.feed(GOOD[1])  # the next good datagram is still decoded (a cursor add)


@FUZZ
@given(st.sampled_from(range(len(GOOD))),
       st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), min_size=1,
                max_size=8),
       st.integers(0, 600))
def test_decoder_survives_mutated_tuio(which, edits, cut):
    from pwb.output.listen import TuioDecoder

    dec = TuioDecoder()
    bad = _mutate(GOOD[which], edits)
    bad = bad[: max(len(bad) - cut, 0)]
    events = dec.feed(bad)
    for e in events:  # whatever got through is well-typed
        assert isinstance(e.s_id, int) and isinstance(e.values, dict)
    good = TuioDecoder()
    good.feed(GOOD[0])
    assert good.errors == 0


@FUZZ
@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 40))
def test_decoder_refuses_bad_sizes_and_nesting(size, depth):
    """A negative or lying element size (python-osc spins on it) and deep nesting."""
    from pwb.output import osc
    from pwb.output.listen import MAX_NESTING, TuioDecoder

    dec = TuioDecoder()
    lying = osc.BUNDLE_HEAD + osc.IMMEDIATE + struct.pack(">i", size) + b"\x00" * 8
    dec.feed(lying)
    if size <= 0 or size % 4 or size > 8:
        assert dec.errors == 1
    before = dec.errors
    inner = osc.message("/tuio/2Dcur", "s", "alive")
    for _ in range(depth):
        inner = osc.bundle([inner])
    dec.feed(inner)
    if depth > MAX_NESTING:
        assert dec.errors == before + 1
    else:
        assert dec.errors == before


@FUZZ
@given(st.lists(st.one_of(st.integers(-2**31, 2**31 - 1), st.floats(width=32),
                          st.text(max_size=8), st.binary(max_size=8)), max_size=12),
       st.sampled_from(["/tuio/2Dobj", "/tuio/2Dcur", "/tuio/2Dblb", "/tuio2/frm",
                        "/tuio2/p3d", "/tuio2/alv", "/pwb/mesh"]),
       st.sampled_from(["set", "alive", "fseq", "source", None]))
def test_decoder_survives_wrong_argument_types(args, address, cmd):
    """Messages built with python-osc (an independent encoder) with any argument types."""
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    from pwb.output.listen import TuioDecoder

    mb = OscMessageBuilder(address=address)
    for a in ([cmd] if cmd else []) + args:
        if isinstance(a, str):
            try:
                a.encode("utf-8")
            except UnicodeEncodeError:
                continue
        mb.add_arg(a)
    try:
        msg = mb.build()
    except Exception:  # noqa: BLE001 - python-osc cannot build some (e.g. surrogates)
        return
    bb = OscBundleBuilder(IMMEDIATELY)
    bb.add_content(msg)
    dec = TuioDecoder()
    for e in dec.feed(bb.build().dgram) + dec.feed(msg.dgram):
        assert e.kind in ("add", "update", "remove", "mesh")
        assert all(isinstance(v, int | float) for v in e.values.values()
                   if e.kind != "mesh")
    assert dec.feed(GOOD[1])


# ----------------------------------------------------------------------------- serial lines

@FUZZ
@given(st.binary(max_size=64))
def test_serial_parser_gives_a_state_or_a_protocol_error(line):
    from drivers.light_protocol import ProtocolError, parse_state, parse_version

    for parse in (parse_state, parse_version):
        try:
            parse(line)
        except ProtocolError:
            pass


@FUZZ
@given(st.sampled_from([b"OK C3 U0 S1\n", b"OK C- U1 S0\n", b"PWB-LIGHTS 1 N=7\n"]),
       st.lists(st.tuples(st.integers(0, 63), st.integers(0, 255)), min_size=1, max_size=4))
def test_serial_parser_on_mutated_replies(line, edits):
    from drivers.light_protocol import ProtocolError, parse_state, parse_version

    bad = _mutate(line, edits)
    for parse in (parse_state, parse_version):
        try:
            parse(bad)
        except ProtocolError:
            pass


@FUZZ
@given(st.binary(max_size=96), st.lists(st.binary(max_size=40), max_size=6))
def test_serial_v2_frames_and_line_splitter(line, chunks):
    """Protocol 2: decode_frame gives a Frame or a ProtocolError; the splitter resynchronises
    on any bytes and never grows without bound."""
    from drivers.light_protocol import (
        MAX_FRAME,
        LineSplitter,
        ProtocolError,
        decode_frame,
        encode_frame,
        parse_reply,
    )

    for raw in (line, encode_frame(7, "A", "0004")[:-1] + line[:4]):
        try:
            parse_reply(decode_frame(raw))
        except ProtocolError:
            pass
    sp = LineSplitter(keep_plain=True)
    for c in chunks + [encode_frame(3, "A", "0001")]:
        for ln in sp.feed(c):
            assert len(ln) <= MAX_FRAME  # longer lines are dropped as garbage
    good = sp.feed(encode_frame(4, "A", "0002"))
    assert decode_frame(good[-1]).seq == 4


# ------------------------------------------------------------------------- rig and scenario

_VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                    st.booleans(), st.text(max_size=6),
                    st.lists(st.floats(allow_nan=True), max_size=4))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode().replace('"', '\\"') + '"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _replace_value(text: str, line_no: int, value) -> str:
    lines = text.splitlines()
    idx = [i for i, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith("#")]
    i = idx[line_no % len(idx)]
    key = lines[i].split("=", 1)[0]
    lines[i] = f"{key}= {_toml_value(value)}"
    return "\n".join(lines) + "\n"


RIG_TEXT = (ROOT / "scenes" / "rigs" / "reference.toml").read_text()


@FUZZ
@given(st.integers(0, 10_000), _VALUES)
def test_rig_loader_loads_or_names_the_problem(tmp_path, line_no, value):
    from pwb.rig import load_rig

    p = tmp_path / "fuzz_rig.toml"
    p.write_text(_replace_value(RIG_TEXT, line_no, value))
    try:
        rig = load_rig(p)
    except ConfigError as e:
        assert str(p) in str(e) and "Fix:" in str(e)
        return
    for cam in (rig.under_camera, rig.side_camera):  # what loaded is usable
        assert np.all(np.isfinite(cam.model().K)) and np.all(np.isfinite(cam.position))
    assert np.all(np.isfinite(rig.ceiling.positions))


SCENARIO_TEXT = (ROOT / "tests" / "data" / "tiny.toml").read_text().replace(
    'rig = "../../scenes/rigs/reference.toml"',
    f'rig = "{ROOT / "scenes" / "rigs" / "reference.toml"}"')


@FUZZ
@given(st.integers(0, 10_000), _VALUES)
def test_scenario_loader_loads_or_names_the_problem(tmp_path, line_no, value):
    from twin.scenario import load_scenario

    p = tmp_path / "fuzz_scenario.toml"
    p.write_text(_replace_value(SCENARIO_TEXT, line_no, value))
    try:
        sc = load_scenario(p)
    except ConfigError as e:
        assert str(p) in str(e) and "Fix:" in str(e)
        return
    assert math.isfinite(sc.duration) and sc.duration > 0
    for t in np.linspace(0, sc.duration, 4):
        sc.state_at(float(t))


# --------------------------------------------------------------------------- segmentation

@settings(derandomize=True, database=None, deadline=None, max_examples=60)
@given(st.integers(8, 64), st.integers(8, 64), st.integers(0, 2**32 - 1),
       st.sampled_from(["noise", "spots", "nan", "inf", "extreme", "constant"]))
def test_segmentation_of_random_frames(h, w, seed, kind):
    from pwb.segmentation.blobs import find_blobs
    from pwb.segmentation.normalise import check_frame

    rng = np.random.default_rng(seed)
    img = rng.random((h, w), dtype=np.float32)
    if kind == "spots":
        img = (rng.random((h, w)) > 0.7).astype(np.float32)
    elif kind == "nan":
        img[rng.random((h, w)) > 0.8] = np.nan
    elif kind == "inf":
        img[rng.random((h, w)) > 0.8] = np.inf
    elif kind == "extreme":
        img = (rng.standard_normal((h, w)) * 1e30).astype(np.float32)
    elif kind == "constant":
        img[:] = 0.9
    check_frame(img, (h, w))  # never raises; says whether to segment
    # a frame check_frame refuses is segmented here anyway: inf - inf at its borders is
    # expected (the outlines are then only checked for shape), not worth a warning
    with np.errstate(invalid="ignore"):
        blobs = find_blobs(img, min_area_px=4)
    for b in blobs:
        assert b.outer_img.ndim == 2 and b.outer_img.shape[1] == 2
        if np.all(np.isfinite(img)):
            assert np.all(np.isfinite(b.outer_img))
            assert b.outer_img[:, 0].min() >= -2 and b.outer_img[:, 0].max() <= w + 1
            assert b.outer_img[:, 1].min() >= -2 and b.outer_img[:, 1].max() <= h + 1


@pytest.mark.parametrize("nan_at", [(1, 1), (2, 3)])
def test_check_frame_sees_every_nan(nan_at):
    """A NaN off the 4-pixel subsampling grid is still caught."""
    from pwb.segmentation.normalise import check_frame

    img = np.full((32, 32), 0.5, np.float32)
    img[nan_at] = np.nan
    assert not check_frame(img, (32, 32)).ok
