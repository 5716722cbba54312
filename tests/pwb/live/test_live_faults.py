"""Faults in the live loop: it keeps running, reports, reconnects, and always writes a report."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pwb.backends import open_backend
from pwb.errors import BackendError
from pwb.output.transport import UdpTransport
from pwb.startup import start

pytestmark = [pytest.mark.render, pytest.mark.slow]
DEMO = "twin:scenes/scenarios/demo.toml"


def _closed_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed again when this returns: nobody listens


class FlakyCamera:
    """Test double around a real twin camera (no real cable can be pulled here): raises
    BackendError once at read ``fail_at``, repeats one frame at ``repeat_at`` and drops one
    at ``drop_at``."""

    def __init__(self, cam, fail_at=None, repeat_at=None, drop_at=None):
        self.cam, self.n = cam, 0
        self.fail_at, self.repeat_at, self.drop_at = fail_at, repeat_at, drop_at
        self.name, self.width, self.height = cam.name, cam.width, cam.height
        self._last = None

    def read(self):
        self.n += 1
        if self.n == self.fail_at:
            raise BackendError("camera 'under' stopped delivering frames (test: cable pulled)")
        if self.n == self.repeat_at and self._last is not None:
            return self._last
        if self.n == self.drop_at:
            self.cam.read()
        self._last = self.cam.read()
        return self._last

    def close(self):
        self.cam.close()


def test_dropped_repeated_frames_and_a_disconnect(live_calibration, tmp_path):
    reopened = []

    def reopen():
        reopened.append(1)
        return open_backend(DEMO)

    backend = open_backend(DEMO)
    backend.cameras["under"] = FlakyCamera(backend.cameras["under"], fail_at=40,
                                           repeat_at=20, drop_at=30)
    with UdpTransport([("127.0.0.1", _closed_port())]) as tx:
        wb = start(backend, live_calibration, tmp_path, tx, reopen=reopen)
        rep = wb.run(max_frames=120)
        wb.backend.close()
        stats = next(iter(tx.stats.values()))
    assert rep["repeated"] >= 1 and rep["dropped"] >= 1
    assert rep["reconnects"] == 1 and reopened == [1]
    assert rep["frames"]["under"] >= 120  # it kept running after the fault
    assert stats.refused > 0 and stats.sent > 0  # nobody listening: counted, never raised


def test_sigterm_ends_cleanly_with_a_report(live_calibration, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "pwb", "run", "--calibration",
                             str(live_calibration), "--out", str(tmp_path), "--quiet",
                             "--target", f"127.0.0.1:{_closed_port()}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    report = Path(tmp_path) / "session_report.json"
    time.sleep(12.0)  # start-up, then some frames
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-2000:]
    rep = json.loads(report.read_text())
    assert rep["frames"]["under"] > 0 and "transitions" in rep
    assert "session report" in out


def test_a_recorded_session_replays_through_the_same_decisions(live_calibration, tmp_path):
    def run(*extra):
        r = subprocess.run([sys.executable, "-m", "pwb", "run", "--calibration",
                            str(live_calibration), "--quiet", "--target",
                            f"127.0.0.1:{_closed_port()}", *extra],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]

    run("--out", str(tmp_path / "live"), "--record", str(tmp_path / "rec"), "--max-frames", "130")
    run("--out", str(tmp_path / "again"), "--backend", f"replay:{tmp_path / 'rec'}")
    a, b = (json.loads((tmp_path / d / "session_report.json").read_text())
            for d in ("live", "again"))
    assert a["transitions"] and a["transitions"] == b["transitions"]
    assert [o["name"] for o in a["objects"]] == [o["name"] for o in b["objects"]]
