"""A disk that fills part-way through a whole ``pwb run --record --out`` (issue 12, point 4).

Real parts: ``pwb run`` as a subprocess on the twin, its ``--record`` folder (and, in one
case, its ``--out`` folder) on a real 64 MB tmpfs that this test fills with a file once the
live loop has recorded some frames, so the kernel refuses pwb's next write (ENOSPC). Root
only (CI runs as root); skipped with the reason where this machine cannot mount a tmpfs.

Asserted: exit status 2 with one ``pwb: error:`` naming the folder, what the recording
kept and the fix, no traceback; the recording holds only whole frames (every line of each
``frames.jsonl`` has its files, no file without its line, no ``.tmp``) and replays; the
session report is written where there is room, else printed in full on stdout.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pwb.backends import open_backend

pytestmark = [pytest.mark.render, pytest.mark.slow]


def _closed_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def tmpfs(tmp_path):
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _lines(path: Path) -> int:
    try:
        return len(path.read_text().splitlines())
    except OSError:
        return 0


def _fill(folder: Path) -> Path:
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\x00" * 65536)
        except OSError:  # ENOSPC: the disk is full
            pass
    return filler


def _check_whole_frames(rec: Path) -> dict[str, int]:
    """Every listed frame has its files, nothing else is there; frames per camera."""
    counts = {}
    for cam in ("under", "side"):
        lines = [json.loads(x) for x in (rec / cam / "frames.jsonl").read_text().splitlines()]
        assert [e["index"] for e in lines] == list(range(len(lines)))
        listed = {e["file"] for e in lines} | {e["file"][:-4] + ".exr" for e in lines}
        on_disk = {p.name for p in (rec / cam).iterdir() if p.name != "frames.jsonl"}
        assert on_disk == listed, sorted(on_disk ^ listed)
        counts[cam] = len(lines)
    assert not [p for p in rec.rglob("*") if p.name.endswith(".tmp")]
    return counts


@pytest.mark.parametrize("out_on_the_full_disk", [False, True], ids=["record-full",
                                                                      "record-and-out-full"])
def test_a_disk_that_fills_mid_run(live_calibration, tmp_path, tmpfs, out_on_the_full_disk):
    rec = tmpfs / "rec"
    out = (tmpfs if out_on_the_full_disk else tmp_path) / "out"
    p = subprocess.Popen([sys.executable, "-m", "pwb", "run", "--calibration",
                          str(live_calibration), "--out", str(out), "--record", str(rec),
                          "--quiet", "--target", f"127.0.0.1:{_closed_port()}"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while _lines(rec / "under" / "frames.jsonl") < 60 and p.poll() is None:
        assert time.monotonic() < deadline, "pwb run recorded no 60 frames in 300 s"
        time.sleep(0.2)  # start-up done, the live loop recording
    filler = _fill(tmpfs)
    stdout, err = p.communicate(timeout=300)
    assert p.returncode == 2, err[-3000:]
    assert "Traceback" not in err and "internal error" not in err, err[-3000:]
    msg = [line for line in err.splitlines() if line.startswith("pwb: error:")]
    assert len(msg) == 1, err[-3000:]
    assert f"--record {rec}: the run stopped" in msg[0] and "No space left" in msg[0]
    assert "keeps the frames before" in msg[0] and "Fix: free disk space" in msg[0]
    filler.unlink()  # room again: the recording is read as any user would
    counts = _check_whole_frames(rec)
    assert counts["under"] >= 60
    with open_backend(f"replay:{rec}") as backend:
        for cam, n in counts.items():
            frames = [backend.cameras[cam].read()[0] for _ in range(n)]
            assert [f.index for f in frames] == list(range(n))
    report = out / "session_report.json"
    if out_on_the_full_disk:
        # the report goes on the full disk too: written whole (atomically) where the room the
        # failed frame's deleted files left is enough, else printed in full; never half-written
        assert not list(out.glob(".*.tmp"))
        if report.exists():
            rep = json.loads(report.read_text())
        else:
            assert "printed in full on stdout" in msg[0]
            start = stdout.index("{\n")
            rep, _ = json.JSONDecoder().raw_decode(stdout[start:])
    else:
        rep = json.loads(report.read_text())
    assert rep["frames"]["under"] > 0 and "--record" in rep["error"]
