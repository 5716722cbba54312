"""The light controller's bytes: pure encoding, and the real pyserial driver over a real pty.

The device side is the twin's simulated firmware (no real controller can be attached here);
the host side is the unchanged hardware driver.
"""

from __future__ import annotations

import pytest

from drivers import light_protocol as proto
from drivers.serial_lights import SerialLightController
from pwb.errors import BackendError
from pwb.types import LightState
from twin.firmware import LightFirmware, serve_pty
from twin.lights import SimClock, TwinLights


def test_encoding_byte_for_byte():
    assert proto.encode_ceiling(3) == b"C3\n"
    assert proto.encode_ceiling(None) == b"C-\n"
    assert proto.encode_under(True) == b"U1\n" and proto.encode_side(False) == b"S0\n"
    assert proto.encode_state(LightState((2,), False, True)) == b"OK C2 U0 S1\n"
    assert proto.parse_state(b"OK C- U1 S0\r\n") == LightState((), True, False)
    assert proto.parse_version(b"PWB-LIGHTS 1 N=7\n") == (1, 7)
    for bad in (b"", b"ERR nope\n", b"OK C2 U2 S0\n", b"\xff\xfe"):
        with pytest.raises(proto.ProtocolError):
            proto.parse_state(bad)


def test_firmware_answers_every_command():
    fw = LightFirmware(TwinLights(7, 0.0, SimClock()))
    assert fw.feed(b"V\nC4\n") == b"PWB-LIGHTS 1 N=7\nOK C4 U0 S0\n"
    assert fw.feed(b"U1\n") == b"OK C- U1 S0\n"  # under on switches the ceiling off
    assert fw.feed(b"C9\n").startswith(b"ERR")
    assert fw.feed(b"XYZ\n").startswith(b"ERR unknown")
    assert fw.feed(b"S") == b"" and fw.feed(b"1\n") == b"OK C- U1 S1\n"  # split across reads


def test_driver_over_a_pty_drives_the_twin_lights():
    lights = TwinLights(7, 0.0, SimClock())
    with serve_pty(lights) as server:
        ctl = SerialLightController(server.port_name, count=7)
        assert ctl.count == 7 and ctl.state() == LightState()
        ctl.set_ceiling(5)
        assert ctl.state() == LightState((5,)) == lights.state()
        ctl.set_side(True)
        ctl.set_under(True)
        assert lights.state() == LightState((), True, True) == ctl.state()
        with pytest.raises(ValueError, match="0..6"):
            ctl.set_ceiling(7)
        ctl.close()


def test_wrong_light_count_and_garbled_replies_are_clear_errors():
    with serve_pty(TwinLights(7, 0.0, SimClock())) as server:
        with pytest.raises(BackendError, match="rig file has 12"):
            SerialLightController(server.port_name, count=12)
    # loop:// echoes the command back: not a valid reply, as from a wrong device
    with pytest.raises(BackendError, match="no valid reply"):
        SerialLightController("loop://", timeout=0.05)
    with pytest.raises(BackendError, match="cannot open"):
        SerialLightController("/dev/does-not-exist")


@pytest.mark.render
def test_twin_backend_with_serial_lights_is_conformant():
    from pwb.conformance import check_backend

    report = check_backend("twin:tests/data/tiny.toml", n_frames=3, lights="serial")
    assert report.ok, str(report)
