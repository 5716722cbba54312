"""TUIO as strict clients expect it, without a render: splitting at an Ethernet MTU, the
last frame's empty alives, wall-clock frame times, session ids that are never reused, the
reference client's rule for late frames."""

from __future__ import annotations

import time
from dataclasses import replace

from pythonosc import osc_bundle

from pwb.config import TUIO_OUTPUT
from pwb.output.listen import TuioDecoder
from pwb.output.sessions import SessionIds
from pwb.output.tuio import TuioCursor, TuioEncoder, TuioObject


def test_sixty_cursors_split_below_1472_bytes_and_all_arrive():
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=1472))
    cursors = [TuioCursor(100 + i, -0.7 + 0.02 * i, 0.1) for i in range(60)]
    dgrams = enc.update(0.0, cursors=cursors)
    assert len(dgrams) > 1 and all(len(d) <= 1472 for d in dgrams)
    for d in dgrams:  # python-osc, an independent parser, reads every part
        list(osc_bundle.OscBundle(d))
    dec = TuioDecoder()
    events = [e for d in dgrams for e in dec.feed(d)]
    assert sorted(e.s_id for e in events if e.kind == "add") == [100 + i for i in range(60)]
    assert dec.errors == 0


def test_shutdown_removes_every_session_with_a_wall_clock_frame_time():
    enc, dec = TuioEncoder(), TuioDecoder()
    for d in enc.update(0.0, objects=[TuioObject(1, 0, 0.0, 0.0)],
                        cursors=[TuioCursor(2, 0.1, 0.1)]):
        dec.feed(d)
    t0 = time.time()
    last = enc.shutdown()
    removed = sorted(e.s_id for d in last for e in dec.feed(d) if e.kind == "remove")
    assert removed == [1, 2]
    from pythonosc import osc_message

    frm = [m for d in last for m in osc_bundle.OscBundle(d)
           if isinstance(m, osc_message.OscMessage) and m.address == "/tuio2/frm"]
    assert len(frm) == 1
    import datetime

    t = frm[0].params[1][0].replace(tzinfo=datetime.UTC).timestamp()
    assert abs(t - t0) < 5


def test_session_ids_one_counter_never_reused():
    ids = SessionIds()
    a = ids.assign("2Dcur", [0, 1])
    b = ids.assign("2Dobj", [0])
    assert set(a.values()).isdisjoint(b.values())
    ids.assign("2Dcur", [1])           # ray 0 ends
    c = ids.assign("2Dcur", [0, 1])    # a new arm takes slot 0: a new session
    assert c[1] == a[1] and c[0] not in (*a.values(), *b.values())
    assert ids.issued == 4


def test_fseq_zero_and_repeated_fseq_are_accepted_late_frames_dropped():
    from pwb.output import osc

    def frame(fseq, x):
        a = "/tuio/2Dcur"
        return osc.bundle([osc.message(a, "si", "alive", 5),
                           osc.message(a, "sifffff", "set", 5, x, 0.5, 0, 0, 0),
                           osc.message(a, "si", "fseq", fseq)])

    dec = TuioDecoder()
    xs = []
    for fseq, x in [(0, 0.1), (0, 0.2), (10, 0.3), (10, 0.4), (9, 0.5), (200, 0.6), (90, 0.7)]:
        xs += [round(e.values["x"], 3) for e in dec.feed(frame(fseq, x))]
    # 9 is late (1 behind 10); 90 is 110 behind 200: outside the window, taken as a restart
    assert xs == [0.1, 0.2, 0.3, 0.4, 0.6, 0.7]


# ------------------------------------------- an alive list too long for one datagram

def test_capacity_is_what_the_encoder_fits():
    """At the limit frame_bytes(a, n) the alive list holds exactly n (one byte less: fewer);
    a full refresh of n sessions then goes out in parts within the limit, each carrying
    the whole alive list, the parts before the last at least half full of sets."""
    from pythonosc import osc_message

    from pwb.output.tuio import (
        P3D,
        PROFILE_BLB,
        PROFILE_CUR,
        PROFILE_OBJ,
        Pointer3D,
        TuioBlob,
        alive_capacity,
        frame_bytes,
    )

    make = {PROFILE_OBJ: lambda i: TuioObject(i, 3, 0.01 * i, 0.0),
            PROFILE_CUR: lambda i: TuioCursor(i, 0.01 * i, 0.0),
            PROFILE_BLB: lambda i: TuioBlob(i, 0.01 * i, 0.0, 0.1, 0.05, 0.04, 0.002),
            P3D: lambda i: Pointer3D(i, (0.01 * i, 0.0, 0.2), (0.0, 1.0, -1.0))}
    kw = {PROFILE_OBJ: "objects", PROFILE_CUR: "cursors", PROFILE_BLB: "blobs", P3D: "pointers"}
    for address, n in ((PROFILE_OBJ, 1), (PROFILE_CUR, 9), (PROFILE_BLB, 30), (P3D, 13)):
        limit = frame_bytes(address, n)
        assert alive_capacity(address, limit) == n and alive_capacity(address, limit - 1) < n
        enc = TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=max(limit, 244)))
        assert enc.capacity[address] >= n
        dgrams = enc.update(0.0, **{kw[address]: [make[address](i) for i in range(1, n + 1)]},
                            wall_time_s=0.0)
        n_sets = 0
        for d in dgrams:
            assert len(d) <= enc.settings.max_datagram_bytes
            msgs = [m for m in osc_bundle.OscBundle(d) if isinstance(m, osc_message.OscMessage)]
            if address == P3D:
                n_sets += sum(m.address == P3D for m in msgs)
            else:
                assert [m.params[1:] for m in msgs if m.params[0] == "alive"] == [
                    list(range(1, n + 1))]
                n_sets += sum(m.params[0] == "set" for m in msgs)
        for d in dgrams[:-1]:
            assert len(d) > enc.settings.max_datagram_bytes / 2
        assert n_sets == n


def test_a_limit_too_small_for_the_alive_list_is_refused_at_start(capsys):
    import pytest

    from pwb import cli
    from pwb.output.tuio import min_datagram_bytes

    least = min_datagram_bytes()
    TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=least))  # just enough
    with pytest.raises(ValueError, match=f"at least {least} bytes"):
        TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=least - 1))
    with pytest.raises(SystemExit):
        cli.main(["run", "--max-datagram", str(least - 1)])
    err = capsys.readouterr().err
    assert f"give {least}..65507 bytes" in err and "never split" in err, err


class _Calls:
    """A python-tuio listener: every add / remove of a cursor, in order."""

    def __init__(self):
        self.calls: list[tuple[str, int]] = []

    def add_tuio_cursor(self, c):
        self.calls.append(("add", c.session_id))

    def remove_tuio_cursor(self, c):
        self.calls.append(("remove", c.session_id))

    def __getattr__(self, name):
        return lambda *a: None


def test_an_alive_list_over_the_limit_is_capped_and_no_client_misreads_it():
    """300 cursors at 1472 bytes: the alive list carries at most ``capacity`` of them.
    Real UDP on loopback to python-tuio (an independent client library from PyPI) and
    pwb's decoder; every datagram parsed by python-osc. The client sees the first
    ``capacity`` sessions, never one removed while it is present or added twice; the
    withheld ones appear when there is room; the encoder counts what it withheld."""
    import socket
    import threading

    from pythonosc import osc_message
    from pythontuio import TuioClient

    from pwb.output.listen import TuioListener
    from pwb.output.transport import UdpTransport

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    client, calls = TuioClient(("127.0.0.1", port)), _Calls()
    client.add_listener(calls)
    th = threading.Thread(target=client.start, daemon=True)
    th.start()
    time.sleep(0.3)
    enc = TuioEncoder(settings=replace(TUIO_OUTPUT, max_datagram_bytes=1472))
    cap = enc.capacity["/tuio/2Dcur"]
    assert 100 < cap < 200  # 135: the ids fill at most half of each datagram

    def cursors(ids):
        return [TuioCursor(i, -0.7 + 0.004 * i, 0.1) for i in ids]

    frames = [range(1, 301), range(51, 351), range(300, 351), []]
    expect_alive = [list(range(1, cap + 1)),    # the first cap, in order
                    list(range(51, cap + 51)),  # those the client has, then 50 new ones
                    list(range(300, 351)),      # room for all again: the withheld appear
                    []]
    try:
        with TuioListener("127.0.0.1", 0) as lis, \
                UdpTransport([("127.0.0.1", port), ("127.0.0.1", lis.port)]) as tx:
            for ids, want in zip(frames, expect_alive, strict=True):
                dgrams = enc.update(0.0, cursors=cursors(ids))
                assert all(len(d) <= 1472 for d in dgrams)
                for d in dgrams:  # python-osc reads every part; each alive is complete
                    msgs = [m for m in osc_bundle.OscBundle(d)
                            if isinstance(m, osc_message.OscMessage)]
                    alive = [m.params[1:] for m in msgs if m.params[0] == "alive"]
                    assert alive == [want]
                tx.send(dgrams)
                deadline = time.monotonic() + 30
                while (sorted(c.session_id for c in client.cursors) != sorted(want)
                       and time.monotonic() < deadline):
                    time.sleep(0.02)
                assert sorted(c.session_id for c in client.cursors) == sorted(want)
            shown = sorted(set(range(1, cap + 51)) | set(range(300, 351)))
            assert lis.wait_for(lambda evs: sum(e.kind == "remove" for e in evs)
                                >= len(shown), 5.0)
            assert lis.decoder.errors == 0
    finally:
        client.shutdown()
        client.server_close()
    for prev, ids, now in zip(expect_alive[:-1], frames[1:], expect_alive[1:], strict=True):
        assert set(prev) & set(ids) <= set(now)  # never removed while present
    added = [i for k, i in calls.calls if k == "add"]
    assert sorted(added) == shown  # each once: no id vanished and came back
    assert sorted(i for k, i in calls.calls if k == "remove") == shown
    assert enc.withheld["/tuio/2Dcur"]["frames"] == 2
    assert enc.withheld["/tuio/2Dcur"]["most"] == 300 - cap
