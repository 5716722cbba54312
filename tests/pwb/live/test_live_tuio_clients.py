"""``pwb run``'s stream as strict TUIO clients see it: python-tuio (an independent client
library from PyPI) and python-osc's parser, receiving a real run on the twin over UDP.

Checked, as issue 12 asks: session ids unique across profiles and never reused within the
run; an empty ``alive`` per profile at the end (the client keeps no ghost); ``/tuio2/frm``
time tags in wall-clock time; every datagram within the datagram limit.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time

import pytest
from pythonosc import osc_bundle, osc_message

pytestmark = [pytest.mark.render, pytest.mark.slow]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Recorder:
    """A python-tuio listener: every callback it gets, in order."""

    def __init__(self):
        self.calls: list[tuple[str, int]] = []

    def __getattr__(self, name):
        if name.startswith(("add_", "update_", "remove_")):
            return lambda obj: self.calls.append((name, obj.session_id))
        if name == "refresh":
            return lambda t: None
        raise AttributeError(name)


def _messages(dgram: bytes):
    if osc_bundle.OscBundle.dgram_is_bundle(dgram):
        b = osc_bundle.OscBundle(dgram)
        return b, [m for m in b if isinstance(m, osc_message.OscMessage)]
    return None, [osc_message.OscMessage(dgram)]


@pytest.fixture(scope="module")
def stream(live_calibration, tmp_path_factory):
    from pythontuio import TuioClient

    tmp = tmp_path_factory.mktemp("tuio_clients")
    port_tuio, port_raw = _free_port(), _free_port()
    client = TuioClient(("127.0.0.1", port_tuio))
    rec = _Recorder()
    client.add_listener(rec)
    th = threading.Thread(target=client.start, daemon=True)
    th.start()
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind(("127.0.0.1", port_raw))
    raw.settimeout(0.2)
    got: list[bytes] = []
    stop = threading.Event()

    def collect():
        while not stop.is_set():
            try:
                got.append(raw.recv(65535))
            except TimeoutError:
                pass

    tr = threading.Thread(target=collect, daemon=True)
    tr.start()
    time.sleep(0.5)
    t0 = time.time()
    run = subprocess.run([sys.executable, "-m", "pwb", "run", "--calibration",
                          str(live_calibration), "--out", str(tmp / "out"), "--quiet",
                          "--max-frames", "150", "--max-datagram", "1472",
                          "--target", f"127.0.0.1:{port_tuio}",
                          "--target", f"127.0.0.1:{port_raw}"],
                         capture_output=True, text=True, timeout=900)
    t1 = time.time()
    time.sleep(0.5)
    stop.set()
    tr.join(2)
    raw.close()
    client.shutdown()
    th.join(5)
    client.server_close()
    assert run.returncode == 0, run.stderr[-3000:]
    return {"client": client, "calls": rec.calls, "datagrams": got, "t0": t0, "t1": t1}


def test_python_tuio_client_sees_sessions_come_and_go(stream):
    client, calls = stream["client"], stream["calls"]
    adds = [c for c in calls if c[0].startswith("add_")]
    removes = [c for c in calls if c[0].startswith("remove_")]
    assert adds, calls[:20]
    assert sorted(s for _, s in adds) == sorted(s for _, s in removes)
    # the last frame's empty alive: the client keeps no ghost cursor, object or blob
    assert client.cursors == [] and client.objects == [] and client.blobs == []


def test_session_ids_unique_across_profiles_and_never_reused(stream):
    owner: dict[int, str] = {}
    alive_now: dict[str, set[int]] = {}
    retired: set[tuple[str, int]] = set()
    for dg in stream["datagrams"]:
        _, msgs = _messages(dg)
        for m in msgs:
            if m.address.startswith("/tuio/") and m.params and m.params[0] == "alive":
                prof, ids = m.address, set(m.params[1:])
            elif m.address == "/tuio2/alv":
                prof, ids = m.address, set(m.params)
            else:
                continue
            for s in ids:
                assert owner.setdefault(s, prof) == prof, f"id {s} in {owner[s]} and {prof}"
                assert (prof, s) not in retired, f"{prof} id {s} came back after it left"
            for s in alive_now.get(prof, set()) - ids:
                retired.add((prof, s))
            alive_now[prof] = ids
    assert owner, "no alive lists received"
    assert all(not ids for ids in alive_now.values()), alive_now  # ended with empty alives


def test_frame_time_tags_are_wall_clock_and_datagrams_fit_the_limit(stream):
    import datetime

    frm = []
    for dg in stream["datagrams"]:
        assert len(dg) <= 1472
        _, msgs = _messages(dg)
        for m in msgs:
            if m.address == "/tuio2/frm":
                frm.append(m.params[1])
    assert frm
    for tag in frm:  # python-osc gives the time tag as (naive UTC datetime, fraction)
        secs = tag[0].replace(tzinfo=datetime.UTC).timestamp()
        assert stream["t0"] - 5 <= secs <= stream["t1"] + 5, (tag, stream["t0"])


def test_run_from_another_folder_with_the_default_backend(live_calibration, tmp_path):
    """The default backend (the demo) and every file it names are found from any folder."""
    r = subprocess.run([sys.executable, "-m", "pwb", "run", "--calibration",
                        str(live_calibration), "--out", str(tmp_path / "out"), "--quiet",
                        "--max-frames", "5", "--target", f"127.0.0.1:{_free_port()}"],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Traceback" not in r.stderr
    assert (tmp_path / "out" / "session_report.json").is_file()


def test_sigterm_then_ctrl_c_during_shutdown_keeps_the_report(live_calibration, tmp_path):
    import json
    import signal

    p = subprocess.Popen([sys.executable, "-m", "pwb", "run", "--calibration",
                          str(live_calibration), "--out", str(tmp_path), "--quiet",
                          "--target", f"127.0.0.1:{_free_port()}"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(15.0)  # start-up, then some frames (on a loaded machine: maybe still start-up)
    p.send_signal(signal.SIGTERM)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode in (0, 130), err[-2000:]
    assert "Traceback" not in err
    rep = json.loads((tmp_path / "session_report.json").read_text())
    assert "frames" in rep or "aborted" in rep
