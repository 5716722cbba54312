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
