"""UDP transport and the TUIO listener over real loopback sockets (127.0.0.1, ephemeral ports)."""

from __future__ import annotations

import logging
import socket
import sys
import time

import pytest

from pwb.output.listen import TuioListener
from pwb.output.transport import TransportError, UdpTransport, bind_udp, parse_target
from pwb.output.tuio import Pointer3D, TuioCursor, TuioEncoder, TuioObject, encode_mesh

LOOPBACK = "127.0.0.1"


def closed_port() -> int:
    """A UDP port on which nothing listens (bound once, then released)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def listener():
    with TuioListener(LOOPBACK, 0) as lis:
        yield lis


def kinds(events, profile):
    return [(e.kind, e.s_id) for e in events if e.profile == profile]


def test_listener_reports_add_update_remove_from_the_encoders_bundles(listener):
    enc = TuioEncoder(source="pwb@test")
    with UdpTransport([(LOOPBACK, listener.port)]) as tx:
        frames = [
            dict(objects=[TuioObject(1, 5, 0.0, 0.0)], cursors=[TuioCursor(2, 0.1, 0.1)],
                 pointers=[Pointer3D(3, (0.0, -0.2, 0.3), (0.0, 1.0, -1.0))]),
            dict(objects=[TuioObject(1, 5, 0.1, 0.0)], cursors=[TuioCursor(2, 0.1, 0.1)],
                 pointers=[Pointer3D(3, (0.05, -0.2, 0.3), (0.0, 1.0, -1.0))]),
            dict(objects=[], cursors=[], pointers=[]),
        ]
        for k, f in enumerate(frames):
            assert tx.send(enc.update(0.1 * k, **f)) == 3
            listener.poll(1.0)  # bounded: one frame's datagrams, at most 1 s
        assert listener.wait_for(lambda evs: sum(e.kind == "remove" for e in evs) >= 3, 2.0)
    evs = listener.events
    assert kinds(evs, "2Dobj") == [("add", 1), ("update", 1), ("remove", 1)]
    assert kinds(evs, "2Dcur") == [("add", 2), ("remove", 2)]   # unchanged: no update
    assert kinds(evs, "p3d") == [("add", 3), ("update", 3), ("remove", 3)]
    add = next(e for e in evs if e.profile == "2Dobj")
    assert add.values["class_id"] == 5 and add.values["x"] == pytest.approx(0.5)
    assert add.source == "pwb@test" and add.frame == 1
    upd = next(e for e in evs if e.profile == "2Dobj" and e.kind == "update")
    assert upd.values["x"] == pytest.approx(0.5625) and upd.values["X"] == pytest.approx(0.625)
    p3d = next(e for e in evs if e.profile == "p3d")
    assert p3d.values["z"] == pytest.approx(0.25) and p3d.values["z_ax"] < 0


def test_background_listener_collects_split_bundles_and_mesh_announcements(listener):
    from dataclasses import replace

    from pwb.config import TUIO_OUTPUT

    listener.start()
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=400))
    objs = [TuioObject(i, 0, -0.7 + 0.1 * i, 0.0) for i in range(1, 13)]
    with UdpTransport([f"{LOOPBACK}:{listener.port}"]) as tx:
        dgrams = enc.update(0.0, objects=objs)
        assert len(dgrams) > 1
        tx.send(dgrams + [encode_mesh(4, "/tmp/mesh 4.gltf")])
        assert listener.wait_for(lambda evs: len(evs) >= 13, timeout=2.0)
    assert sorted(s for k, s in kinds(listener.events, "2Dobj")) == list(range(1, 13))
    mesh = [e for e in listener.events if e.kind == "mesh"]
    assert mesh and mesh[0].s_id == 4 and mesh[0].values["path"] == "/tmp/mesh 4.gltf"


def test_late_frames_are_dropped(listener):
    enc = TuioEncoder()
    first = enc.update(0.0, objects=[TuioObject(1, 0, 0.0, 0.0)])
    second = enc.update(0.1, objects=[TuioObject(1, 0, 0.3, 0.0)])
    with UdpTransport([(LOOPBACK, listener.port)]) as tx:
        tx.send(second)
        listener.poll(1.0)
        tx.send(first)      # arrives after the newer frame: ignored
        listener.poll(0.2)
    assert kinds(listener.events, "2Dobj") == [("add", 1)]
    assert listener.events[0].values["x"] == pytest.approx(0.6875)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ICMP refusal is Linux's")
def test_an_unreachable_client_never_raises_and_is_counted():
    port = closed_port()
    with UdpTransport([(LOOPBACK, port)]) as tx:
        enc = TuioEncoder()
        for k in range(5):
            tx.send(enc.update(0.1 * k, objects=[TuioObject(1, 0, 0.0, 0.0)]))
            time.sleep(0.01)  # time for the ICMP port unreachable to come back
        st = tx.stats[(LOOPBACK, port)]
    assert st.refused >= 1 and st.errors == 0
    assert st.sent == 5        # each datagram still went out (resent once after the refusal)


def test_one_dead_client_does_not_stop_the_others(listener, caplog):
    dead = closed_port()
    now = [0.0]
    with caplog.at_level(logging.WARNING, logger="pwb.output.transport"):
        with UdpTransport([(LOOPBACK, dead), (LOOPBACK, listener.port)],
                          error_log_interval_s=5.0, clock=lambda: now[0]) as tx:
            enc = TuioEncoder()
            for k in range(6):
                now[0] = 1.0 * k
                tx.send(enc.update(0.1 * k, objects=[TuioObject(1, 0, 0.01 * k, 0.0)]))
                time.sleep(0.01)
        assert tx.stats[(LOOPBACK, listener.port)].sent == 6
    assert listener.wait_for(lambda evs: len(evs) >= 6, timeout=2.0)
    if sys.platform.startswith("linux"):
        # refusals at t = 1..5 s, logged at most once per 5 s: at t = 1 and t = 5 (or t = 2, 7)
        warned = [r for r in caplog.records if str(dead) in r.getMessage()]
        assert 1 <= len(warned) <= 2
        assert "refused" in warned[0].getMessage()


def test_port_in_use_says_how_to_fix_it(listener):
    with pytest.raises(TransportError, match=rf"{listener.port}.*already in use.*--port"):
        TuioListener(LOOPBACK, listener.port)
    with pytest.raises(TransportError, match="not an address of this machine"):
        bind_udp("192.0.2.1", 0)   # TEST-NET-1: never local


def test_oversize_datagram_and_bad_targets_are_refused():
    with UdpTransport([(LOOPBACK, closed_port())]) as tx:
        with pytest.raises(TransportError, match="65507"):
            tx.send([b"\x00" * 65508])
    assert parse_target("127.0.0.1:4000") == ("127.0.0.1", 4000)
    assert parse_target(":4000") == ("127.0.0.1", 4000)
    with pytest.raises(TransportError, match="not a number"):
        parse_target("127.0.0.1:tuio")
    with pytest.raises(TransportError, match="at least one"):
        UdpTransport([])
