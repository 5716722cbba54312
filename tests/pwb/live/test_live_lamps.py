"""The live loop over the serial light controller: the cable is pulled mid-run (the twin's
firmware pty is closed, a real disconnect for the real pyserial driver), the loop reopens
the backend and goes on; the session report carries the self-maintenance entry."""

from __future__ import annotations

import socket

import pytest

from pwb.backends import open_backend
from pwb.output.transport import UdpTransport
from pwb.startup import start

pytestmark = [pytest.mark.render, pytest.mark.slow]
DEMO = "twin:scenes/scenarios/demo.toml"


def _closed_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_loop_survives_the_light_controller_being_unplugged(live_calibration, tmp_path):
    reopened = []

    def reopen():
        reopened.append(1)
        return open_backend(DEMO, lights="serial")

    pulled = []

    def status(wb, frame):
        if frame.index >= 30 and not pulled:
            pulled.append(frame.index)
            wb.backend.lights._server.unplug()  # the USB cable comes out

    backend = open_backend(DEMO, lights="serial")
    with UdpTransport([("127.0.0.1", _closed_port())]) as tx:
        wb = start(backend, live_calibration, tmp_path, tx, reopen=reopen)
        wb.status = status
        rep = wb.run(max_frames=100)
        wb.backend.close()
    assert pulled and reopened and rep["reconnects"] >= 1
    assert rep["frames"]["under"] >= 100  # it kept running after the fault
    m = rep["maintenance"]
    assert m["recalibrate"] is None and m["burnt_out"] == [] and m["light_gain"] is not None
    assert m["camera_drift"]  # the start's check ran


def test_a_disconnect_mid_capture_is_a_refused_capture_and_the_loop_goes_on(live_calibration,
                                                                           tmp_path):
    """The cable comes out while the capture switches the ceiling lights one by one (issue
    12: a raw SerialException): the capture is refused with the reason, the backend
    reopened, and the loop goes on. A test double wraps the real driver's set_ceiling only
    to pull the real pty at the third light; the failure is the driver's own."""
    reopened = []

    def reopen():
        reopened.append(1)
        return open_backend(DEMO, lights="serial")

    backend = open_backend(DEMO, lights="serial")
    with UdpTransport([("127.0.0.1", _closed_port())]) as tx:
        wb = start(backend, live_calibration, tmp_path, tx, reopen=reopen)
        ctl = wb.backend.lights
        real, switched = ctl.set_ceiling, []

        def set_ceiling(k):
            switched.append(k)
            if len(switched) == 3:
                ctl._server.unplug()  # the USB cable comes out mid-capture
            return real(k)

        ctl.set_ceiling = set_ceiling
        wb._capture()
        entry = wb.stats.meshes[-1]
        n0 = wb.stats.frames["under"]
        rep = wb.run(max_frames=n0 + 20)
        wb.backend.close()
    assert len(switched) >= 3 and reopened == [1] and rep["reconnects"] == 1
    assert not entry["ok"] and "a device failed during the capture" in entry["reason"]
    assert rep["frames"]["under"] >= n0 + 20  # it kept running after the fault
