"""The TUIO client's decoder (pure, python-osc) and the ``pwb listen`` command."""

from __future__ import annotations

import json
import socket
import threading
import time

from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder

from pwb import cli
from pwb.output.listen import TuioDecoder, format_event
from pwb.output.transport import UdpTransport
from pwb.output.tuio import TuioBlob, TuioEncoder, TuioObject


def osc_bundle(*messages: tuple) -> bytes:
    """A bundle built by python-osc itself (an encoder independent of pwb's)."""
    b = OscBundleBuilder(IMMEDIATELY)
    for address, *args in messages:
        m = OscMessageBuilder(address)
        for a in args:
            m.add_arg(a)
        b.add_content(m.build())
    return b.build().dgram


def test_decoder_on_a_third_party_encoding():
    dec = TuioDecoder()
    evs = dec.feed(osc_bundle(("/tuio/2Dcur", "alive", 5), ("/tuio/2Dcur", "set", 5, 0.25,
                                                            0.5, 0.0, 0.0, 0.0),
                              ("/tuio/2Dcur", "fseq", 10)))
    assert [(e.kind, e.profile, e.s_id, e.frame) for e in evs] == [("add", "2Dcur", 5, 10)]
    assert evs[0].values == {"x": 0.25, "y": 0.5, "X": 0.0, "Y": 0.0, "m": 0.0}
    evs = dec.feed(osc_bundle(("/tuio/2Dcur", "alive"), ("/tuio/2Dcur", "fseq", 11)))
    assert [(e.kind, e.s_id) for e in evs] == [("remove", 5)]
    assert dec.feed(b"not osc at all") == [] and dec.errors == 1


def test_decoder_follows_the_encoder_through_a_session():
    enc, dec = TuioEncoder(), TuioDecoder()

    def frame(t, **kw):
        return [e for d in enc.update(t, **kw) for e in dec.feed(d)]

    blob = TuioBlob(8, 0.0, 0.0, 0.0, 0.1, 0.1, 0.008)
    assert [(e.kind, e.s_id) for e in frame(0.0, blobs=[blob])] == [("add", 8)]
    assert frame(0.1, blobs=[blob]) == []                         # unchanged: no set
    moved = frame(0.2, blobs=[TuioBlob(8, 0.1, 0.0, 0.0, 0.1, 0.1, 0.008)])
    assert [(e.kind, e.s_id) for e in moved] == [("update", 8)]
    assert "x=0.562" in format_event(moved[0])
    assert [(e.kind, e.s_id) for e in frame(0.3, blobs=[])] == [("remove", 8)]


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_pwb_listen_prints_json_events(capsys):
    port = free_port()
    rc = []
    th = threading.Thread(target=lambda: rc.append(cli.main(
        ["listen", "--port", str(port), "--duration", "1.5", "--json"])))
    th.start()
    enc = TuioEncoder()
    with UdpTransport([("127.0.0.1", port)]) as tx:
        deadline = time.monotonic() + 1.0
        k = 0
        while time.monotonic() < deadline:      # until the listener has bound: bounded
            tx.send(enc.update(0.05 * k, objects=[TuioObject(3, 1, 0.0, 0.01 * k)]))
            k += 1
            time.sleep(0.05)
    th.join(timeout=5.0)
    assert not th.is_alive() and rc == [0]
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert lines and lines[0]["kind"] == "add" and lines[0]["profile"] == "2Dobj"
    assert {ln["s_id"] for ln in lines} == {3}
    assert all(ln["kind"] in ("add", "update") for ln in lines)


def test_pwb_listen_on_a_port_in_use_exits_2_with_the_fix(capsys):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        rc = cli.main(["listen", "--port", str(s.getsockname()[1]), "--duration", "0.1"])
    finally:
        s.close()
    assert rc == cli.EXIT_ERROR
    err = capsys.readouterr().err
    assert "already in use" in err and "--port" in err
