"""Faults that need real processes: the listener on a real socket, signals, full and
read-only disks, two writers of the object library at once.

Real parts throughout: ``pwb listen`` as a subprocess on loopback UDP (IPv4 and IPv6), a
real ``pwb render`` / ``pwb run`` interrupted by real signals, a real tmpfs filled up or
mounted read-only (skipped where this machine cannot mount), two real processes taking the
library's flock.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pwb.output import osc

ROOT = Path(__file__).resolve().parents[2]
PWB = [sys.executable, "-m", "pwb"]


def _free_port(family=socket.AF_INET, host="127.0.0.1") -> int:
    with socket.socket(family, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _no_traceback(text: str) -> None:
    assert "Traceback" not in text and "internal error" not in text, text[-3000:]


def _cursor_frame(fseq: int, s_id: int = 7, x: float = 0.25) -> bytes:
    a = "/tuio/2Dcur"
    return osc.bundle([osc.message(a, "ss", "source", "test@localhost"),
                       osc.message(a, "si", "alive", s_id),
                       osc.message(a, "sifffff", "set", s_id, x, 0.5, 0.0, 0.0, 0.0),
                       osc.message(a, "si", "fseq", fseq)])


def _bad_datagrams() -> list[bytes]:
    head = osc.BUNDLE_HEAD + osc.IMMEDIATE
    deep = osc.message("/tuio/2Dcur", "s", "alive")
    for _ in range(3000):
        deep = osc.bundle([deep])
    return [
        head + struct.pack(">i", -8) + b"\x00" * 4,             # negative size: python-osc spins
        osc.message("/tuio/2Dcur", "s", "alive")[:-4] + b"\xff\xfe\xfd\x00",  # not UTF-8
        b"/tuio/2Dcur\x00,ss\x00alive\x00\x00\x00bad\x00",      # a string where an id belongs
        deep[: 65000],                                          # nested 3000 deep (cut to fit)
        b"\x00" * 1000, os.urandom(999),
    ]


def _listen(port: int, host: str = "127.0.0.1", duration: float = 4.0) -> subprocess.Popen:
    p = subprocess.Popen([*PWB, "listen", "--host", host, "--port", str(port), "--json",
                          "--duration", str(duration)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=ROOT)
    time.sleep(1.5)  # let it import and bind
    return p


def test_listener_survives_bad_datagrams_and_a_flood(tmp_path):
    port = _free_port()
    lis = _listen(port, duration=5.0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(200):  # a flood of bad datagrams
            for d in _bad_datagrams():
                s.sendto(d, ("127.0.0.1", port))
        s.sendto(_cursor_frame(0), ("127.0.0.1", port))        # a sender that always says 0
        s.sendto(_cursor_frame(0, x=0.5), ("127.0.0.1", port))
        s.sendto(_cursor_frame(5, x=0.75), ("127.0.0.1", port))
        s.sendto(_cursor_frame(5, x=0.8), ("127.0.0.1", port))  # same fseq again: accepted
    out, err = lis.communicate(timeout=30)
    assert lis.returncode == 0, err
    _no_traceback(err)
    events = [json.loads(line) for line in out.splitlines()]  # every line is JSON
    xs = [e["values"]["x"] for e in events if e["s_id"] == 7]
    assert xs[:4] == [0.25, 0.5, 0.75, pytest.approx(0.8)], events
    assert "not usable TUIO" in err and "element-size" in err


def test_listener_json_has_no_nan(tmp_path):
    port = _free_port()
    lis = _listen(port, duration=3.0)
    a = "/tuio/2Dcur"
    nan = struct.pack(">f", float("nan"))
    setmsg = (osc.osc_string(a) + osc.osc_string(",sifffff") + osc.osc_string("set")
              + struct.pack(">i", 3) + nan + struct.pack(">f", 0.5) + b"\x00" * 12)
    dg = osc.bundle([osc.message(a, "si", "alive", 3), setmsg, osc.message(a, "si", "fseq", 1)])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(dg, ("127.0.0.1", port))
    out, err = lis.communicate(timeout=30)
    _no_traceback(err)
    (ev,) = [json.loads(line) for line in out.splitlines()]
    assert ev["values"]["x"] is None and "NaN" not in out


def _has_ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _has_ipv6_loopback(), reason="no IPv6 loopback on this machine")
def test_ipv6_target_and_listener():
    from pwb.output.listen import TuioListener
    from pwb.output.transport import UdpTransport
    from pwb.output.tuio import TuioCursor, TuioEncoder

    with TuioListener("::1", 0) as lis, UdpTransport([f"[::1]:{lis.port}"]) as tx:
        enc = TuioEncoder()
        tx.send(enc.update(0.0, cursors=[TuioCursor(1, 0.0, 0.0)]))
        tx.send(enc.shutdown())
        assert lis.wait_for(lambda evs: [e.kind for e in evs] == ["add", "remove"], 2.0)
    assert tx.max_datagram_bytes == 65507  # loopback: no MTU to respect


def test_datagram_limit_by_target():
    from pwb.output.transport import datagram_limit, parse_target

    assert datagram_limit([parse_target("127.0.0.1:3333"), parse_target("[::1]:1")]) == 65507
    assert datagram_limit([parse_target("127.0.0.1"), parse_target("192.168.1.20:3333")]) == 1472


# -------------------------------------------------------------------------------- signals

@pytest.mark.render
def test_ctrl_c_inside_a_render_is_a_clean_stop(tmp_path):
    p = subprocess.Popen([*PWB, "render", "scenes/scenarios/demo.toml", "--out",
                          str(tmp_path / "rec"), "--quiet", "--no-exr"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    jl = tmp_path / "rec" / "under" / "frames.jsonl"
    while time.monotonic() < deadline and not (jl.is_file() and jl.stat().st_size > 0):
        time.sleep(0.1)  # until it is rendering frames
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    _no_traceback(err)
    assert p.returncode in (0, 130), err
    lines = jl.read_text().splitlines()
    assert lines and all(json.loads(x)["index"] == i for i, x in enumerate(lines))


@pytest.mark.render
@pytest.mark.parametrize("sigs", [(signal.SIGTERM,), (signal.SIGTERM, signal.SIGINT),
                                  (signal.SIGINT, signal.SIGINT, signal.SIGTERM)],
                         ids=["term", "term-int", "int-int-term"])
def test_signals_during_start_up_keep_the_report(tmp_path, sigs):
    """The first-run calibration is start-up: signals there still leave a report."""
    p = subprocess.Popen([*PWB, "run", "--backend", "twin:tests/data/tiny.toml",
                          "--calibration", str(tmp_path / "cal"), "--out", str(tmp_path / "out"),
                          "--quiet", "--target", f"127.0.0.1:{_free_port()}"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)  # imported, rendering the calibration scenario
    for s in sigs:
        p.send_signal(s)
        time.sleep(0.3)
    out, err = p.communicate(timeout=120)
    _no_traceback(err)
    assert p.returncode in (0, 130), err
    rep = json.loads((tmp_path / "out" / "session_report.json").read_text())
    assert "aborted" in rep


# ------------------------------------------------------------------------- disks and locks

@pytest.fixture
def small_tmpfs(tmp_path):
    """A real 256 kB tmpfs (root only; skipped elsewhere)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_full_disk_is_found_before_the_run(small_tmpfs, capsys):
    from pwb import cli

    filler = small_tmpfs / "filler"
    with open(filler, "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\x00" * 4096)
        except OSError:
            pass
    rc = cli.main(["run", "--backend", "twin:tests/data/tiny.toml", "--calibration",
                   str(small_tmpfs / "cal"), "--out", str(small_tmpfs / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "not writable" in err and "No space left" in err, err
    assert not list(small_tmpfs.glob("**/*.tmp"))


def test_read_only_folder_is_found_before_the_run(small_tmpfs, capsys):
    from pwb import cli

    r = subprocess.run(["mount", "-o", "remount,ro", str(small_tmpfs)], capture_output=True)
    if r.returncode:
        pytest.skip("cannot remount read-only")
    rc = cli.main(["run", "--backend", "twin:tests/data/tiny.toml", "--calibration",
                   str(small_tmpfs / "cal"), "--out", str(tmp_path_out := small_tmpfs / "o"),
                   "--record", str(small_tmpfs / "rec"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "not writable" in err and str(tmp_path_out) in err, err


def test_a_read_only_calibration_folder_is_found_before_the_session(small_tmpfs, capsys):
    """`pwb calibrate` and `pwb learn` into a read-only folder: refused at once, naming the
    folder, before any frame is rendered (issue 12: tracebacks instead of the fix)."""
    from pwb import cli

    (small_tmpfs / "cal").mkdir()
    r = subprocess.run(["mount", "-o", "remount,ro", str(small_tmpfs)], capture_output=True)
    if r.returncode:
        pytest.skip("cannot remount read-only")
    for argv, what in ((["calibrate", "--out", str(small_tmpfs / "cal")], "calibration"),
                       (["calibrate-side", "--out", str(small_tmpfs / "cal")], "calibration"),
                       (["learn", "cone", "--calibration", str(small_tmpfs / "cal")],
                        "object library")):
        rc = cli.main(argv)
        err = capsys.readouterr().err
        _no_traceback(err)
        assert rc == 2 and f"{what} folder {small_tmpfs / 'cal'} is not writable" in err, err
        assert "Read-only file system" in err, err


def test_a_full_disk_while_writing_keeps_the_old_file(small_tmpfs):
    from pwb.recording import WriteError, atomic_write_bytes

    target = small_tmpfs / "report.json"
    atomic_write_bytes(target, b"old")
    with pytest.raises(WriteError, match="cannot be written"):
        atomic_write_bytes(target, b"x" * 400_000)
    assert target.read_bytes() == b"old" and not list(small_tmpfs.glob(".*.tmp"))


@pytest.fixture
def tmpfs_1m(tmp_path):
    """A real 1 MB tmpfs (root only; skipped elsewhere)."""
    mnt = tmp_path / "mnt1m"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(folder: Path) -> Path:
    """Write a file until the disk refuses (ENOSPC); the file is returned."""
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\x00" * 4096)
        except OSError:
            pass
    return filler


def test_a_full_disk_cuts_no_frame_line_short_and_the_recording_goes_on(tmpfs_1m):
    """The disk fills exactly when a frame's line is appended to frames.jsonl (the frame's
    image took the last free page, the line crosses into a new page): the line written in
    part is cut back, the frame's image removed, WriteError names the file; once space is
    freed the same frame is written and the recording replays whole. A real tmpfs, real
    ENOSPC from the kernel; nothing simulated."""
    from pwb.backends import open_backend
    from pwb.recording import RecordingWriter, WriteError
    from pwb.types import CameraModel, Frame

    K = np.array([[8.0, 0.0, 3.5], [0.0, 8.0, 3.5], [0.0, 0.0, 1.0]])
    model = CameraModel(K, np.zeros(5), np.eye(4), 8, 8, "under")
    rec = tmpfs_1m / "rec"
    w = RecordingWriter(rec, {"under": model}, exr=False)
    jl = rec / "under" / "frames.jsonl"
    img = np.full((8, 8), 0.5)
    def t(i):
        return 0.0331234567 * (i + 1)

    i = 0
    while True:  # until the next line crosses a 4096-byte page of frames.jsonl
        w.write(Frame(img, i, t(i), "under"))
        i += 1
        line = json.dumps({"index": i, "timestamp": t(i), "file": f"{i:06d}.png",
                           "source_index": i}) + "\n"  # the writer's next line
        free_in_page = -jl.stat().st_size % 4096
        if 0 < free_in_page < len(line):
            break
    before = jl.read_bytes()
    filler = _fill(tmpfs_1m)
    os.truncate(filler, filler.stat().st_size - 4096)  # one page free: the image takes it
    with pytest.raises(WriteError, match="frames.jsonl: cannot be written .No space left"):
        w.write(Frame(img, i, t(i), "under"))
    assert jl.read_bytes() == before  # no line cut short
    assert not (rec / "under" / f"{i:06d}.png").exists()  # the frame's image is gone too
    assert not list(tmpfs_1m.glob("**/*.tmp"))
    filler.unlink()
    assert w.write(Frame(img, i, t(i), "under")) == i  # goes on
    w.close()
    with open_backend(f"replay:{rec}") as backend:
        got = [backend.cameras["under"].read()[0].index for _ in range(i + 1)]
    assert got == list(range(i + 1))


def _add_models(path: str, prefix: str, n: int) -> None:
    from pwb.tracking.library import ObjectLibrary, ObjectModel

    for i in range(n):
        m = ObjectModel(f"{prefix}{i}", np.ones((1, 72)), 0.01, 0.0, np.zeros(2))
        ObjectLibrary.update(path, lambda lib, m=m: lib.add(m))


def test_two_learners_at_once_lose_nothing(tmp_path):
    from pwb.tracking.library import ObjectLibrary

    path = tmp_path / "objects.json"
    (tmp_path / ".objects.json.dead.tmp").write_text("left by a killed writer")
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_add_models, args=(str(path), p, 15)) for p in "ab"]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    lib = ObjectLibrary.load(path)
    assert len(lib.models) == 30
    assert sorted(lib.class_ids.values()) == list(range(30))
    assert not list(tmp_path.glob(".objects.json.*.tmp"))


def test_class_ids_are_stable_when_an_object_is_learned(tmp_path):
    from pwb.tracking.library import ObjectLibrary, ObjectModel

    path = tmp_path / "objects.json"
    for name in ("mug", "box"):
        m = ObjectModel(name, np.ones((1, 72)), 0.01, 0.0, np.zeros(2))
        ObjectLibrary.update(path, lambda lib, m=m: lib.add(m))
    before = ObjectLibrary.load(path).class_ids
    m = ObjectModel("apple", np.ones((1, 72)), 0.01, 0.0, np.zeros(2))
    after = ObjectLibrary.update(path, lambda lib: lib.add(m)).class_ids
    assert before == {"mug": 0, "box": 1}  # the order they were learned, not alphabetical
    assert after == {"mug": 0, "box": 1, "apple": 2}
