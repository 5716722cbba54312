"""The light controller: protocol bytes, the twin's firmware, the reference C++ firmware.

The same driver tests run against two devices: the Python emulator (:mod:`twin.firmware`)
and the reference firmware (``drivers/firmware/pwb_lights``) compiled for this computer with
g++ and run on a pty. Both sit behind real pseudo-terminals and the real pyserial driver
talks to them; nothing is mocked. Line faults (a lost reply, a flipped bit) come from a real
relay between two ptys (``NoisyLink``), as a bad cable would cause them.
"""

from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty

import pytest

from drivers import light_protocol as proto
from drivers.firmware.host_build import HostFirmware, build_host_firmware, compiler
from drivers.serial_lights import SerialLightController
from pwb.errors import BackendError
from pwb.types import LightState
from twin.firmware import LightFirmware, serve_pty
from twin.lights import SimClock, TwinLights

N = 7  # ceiling lights of the reference rig: 9 channels with the under and side lights


# -- the two devices ---------------------------------------------------------------------------

class PyDevice:
    """The twin's firmware on a pty, driving TwinLights."""

    def __init__(self, **options):
        self.lights = TwinLights(N, 0.0, SimClock())
        self.server = serve_pty(self.lights, **options)
        self.port_name = self.server.port_name

    def lamps(self) -> LightState:
        return self.lights.state()

    def reset(self):
        self.server.reset()

    def inject(self, data: bytes):
        self.server.inject(data)

    def unplug(self):
        self.server.unplug()

    def close(self):
        self.server.close()


class CppDevice(HostFirmware):
    def lamps(self) -> LightState:
        deadline = time.monotonic() + 1.0  # the pin log arrives on its own pipe
        while not self.channel_pins and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(0.02)
        return super().lamps(N)


@pytest.fixture(scope="session")
def firmware_exe(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C++ compiler: the firmware's host build cannot run here")
    return build_host_firmware(tmp_path_factory.mktemp("firmware"), ceiling=N)


@pytest.fixture(params=["python", "cpp"])
def device(request):
    dev = PyDevice() if request.param == "python" else CppDevice(
        request.getfixturevalue("firmware_exe"))
    yield dev
    dev.close()


class NoisyLink:
    """A relay between the host and a device, on a second pty: drops or corrupts chosen
    lines from the device (``faults[i]`` is what happens to the i-th device line)."""

    def __init__(self, device_port: str, faults: dict[int, str]):
        self.faults = faults
        self._dev = os.open(device_port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self._dev)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port_name = os.ttyname(self._slave)
        self._n, self._buf, self._stop = 0, b"", threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        while not self._stop.is_set():
            ready, _, _ = select.select([self._dev, self._master], [], [], 0.01)
            try:
                if self._master in ready:
                    os.write(self._dev, os.read(self._master, 1024))
                if self._dev in ready:
                    self._buf += os.read(self._dev, 1024)
                    while b"\n" in self._buf:
                        line, self._buf = self._buf.split(b"\n", 1)
                        fault = self.faults.get(self._n)
                        self._n += 1
                        if fault == "drop":
                            continue
                        if fault == "flip":  # one bit of the payload
                            line = line[:5] + bytes([line[5] ^ 0x01]) + line[6:]
                        os.write(self._master, line + b"\n")
            except OSError:
                return

    def close(self):
        self._stop.set()
        self._t.join(1.0)
        for fd in (self._dev, self._master, self._slave):
            os.close(fd)


# -- pure protocol -----------------------------------------------------------------------------

def test_crc8_and_frames_byte_for_byte():
    assert proto.crc8(b"123456789") == 0xF4  # CRC-8/SMBUS check value
    f = proto.encode_frame(7, "L", "0004")
    assert f == b"#07 L 0004*" + f"{proto.crc8(b'07 L 0004'):02X}".encode() + b"\n"
    assert proto.decode_frame(f) == proto.Frame(7, "L", ("0004",))
    bad = f[:6] + b"5" + f[7:]
    with pytest.raises(proto.ChecksumError):
        proto.decode_frame(bad)
    for junk in (b"", b"#7 L*00", b"#07L*00", b"OK C1 U0 S0", b"#07  L*00"):
        with pytest.raises(proto.ProtocolError):
            proto.decode_frame(junk)
    ch = proto.Channels(7)
    assert ch.total == 9
    assert ch.mask_of(LightState((2,), False, True)) == 0b100000100
    assert ch.state_of(0b010000000) == LightState((), True, False)
    assert ch.refuse(0b11) and ch.refuse(0b10000001) and ch.refuse(1 << 9)
    assert ch.refuse(0b100000001) is None


def test_splitter_resynchronises_after_garbage():
    sp = proto.LineSplitter()
    good = proto.encode_frame(3, "S")
    lines = sp.feed(b"\x00\xffnoise" + good + b"more junk\n" + b"x" * 200 + good[:5])
    assert lines == [good.strip()]
    assert sp.feed(good[5:]) == [good.strip()]
    assert sp.garbage_bytes > 200


def test_v1_echo_check():
    off = LightState()
    assert proto.v1_contradiction(b"C3\n", off, LightState((3,))) is None
    assert proto.v1_contradiction(b"C3\n", off, LightState((4,)))
    assert proto.v1_contradiction(b"U1\n", LightState((3,)), LightState((3,), True))
    assert proto.v1_contradiction(b"S1\n", off, LightState((), False, True)) is None


def test_python_and_cpp_firmware_answer_byte_for_byte(firmware_exe):
    """The emulator is a twin of the firmware: every reply to the same lines is identical."""
    lines = [proto.encode_frame(1, "V"), proto.encode_frame(2, "H", "5A"),
             proto.encode_frame(3, "L", "0004"), proto.encode_frame(4, "S"),
             proto.encode_frame(5, "L", "0003"), proto.encode_frame(6, "L", "0081"),
             proto.encode_frame(7, "L", "FFFF"), proto.encode_frame(8, "L", "0180"),
             proto.encode_frame(9, "W", "1500"), proto.encode_frame(10, "Q"),
             proto.encode_frame(11, "L"), proto.encode_frame(12, "H", "00"),
             b"#0D L 0001*00\n", b"garbage\n", b"#0E P*ZZ\n", b"xx" + proto.encode_frame(15, "P"),
             proto.encode_frame(16, "V")]
    fw = LightFirmware(TwinLights(N, 0.0, SimClock()))
    want = [fw.feed(line) for line in lines]
    want_fixed = list(want)  # the version reply names its firmware: the board's name here
    for i, w in enumerate(want):
        if w.startswith(b"#") and proto.decode_frame(w).kind == "I":
            f = proto.decode_frame(w)
            want_fixed[i] = proto.encode_frame(f.seq, f.kind, *f.args[:5], "pwb-lights/2.0")
    with HostFirmware(firmware_exe) as dev:
        fd = os.open(dev.port_name, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd, termios.TCSANOW)  # TCSAFLUSH would drop the boot frame
        try:
            got, buf = [], b""
            boot = proto.encode_frame(0, "B", "pwb-lights/2.0")
            for line in [b""] + lines:  # the board's boot frame first
                if line:
                    os.write(fd, line)
                deadline = time.monotonic() + 2.0
                expect = want_fixed[len(got) - 1] if got else boot
                while len(buf) < len(expect) and time.monotonic() < deadline:
                    if select.select([fd], [], [], 0.05)[0]:
                        buf += os.read(fd, 256)
                got.append(buf[:len(expect)])
                buf = buf[len(expect):]
        finally:
            os.close(fd)
    assert got[0] == boot
    assert got[1:] == want_fixed
    assert b"N MASK" in want[4] and b"N CRC" in want[12] and want[13] == b""


# -- the driver, on both devices ---------------------------------------------------------------

def test_driver_opens_and_switches(device):
    ctl = SerialLightController(device.port_name, count=N)
    try:
        assert ctl.protocol == 2 and ctl.count == N and ctl.channels.total == 9
        assert ctl.state() == LightState() == device.lamps()
        ctl.set_ceiling(5)
        assert ctl.state() == LightState((5,)) == device.lamps()
        ctl.set_side(True)
        ctl.set_under(True)
        assert device.lamps() == LightState((), True, True) == ctl.state() == ctl.query()
        with pytest.raises(ValueError, match="0..6"):
            ctl.set_ceiling(7)
        with pytest.raises(BackendError, match="refused.*MASK"):
            ctl._transact("L", "0003")  # two ceiling lights: the firmware's own rule
    finally:
        ctl.close()
    assert device.lamps() == LightState()  # a clean close turns the lamps off


def test_garbage_and_stray_replies_are_drained(device):
    ctl = SerialLightController(device.port_name, count=N)
    try:
        ctl.set_ceiling(1)
        device.inject(b"\x00\xff line noise \x07\n")
        device.inject(proto.encode_frame(0x77, "A", "0010", "01", "00"))  # a stray ack
        ctl.set_ceiling(2)
        assert ctl.state() == LightState((2,)) == device.lamps()
        ctl.set_side(True)
        assert device.lamps() == LightState((2,), False, True)
        assert ctl.stats["garbage_bytes"] > 0 and ctl.stats["stale_replies"] >= 1
    finally:
        ctl.close()


@pytest.mark.parametrize("fault", ["drop", "flip"])
def test_lost_and_corrupted_replies_are_retried(device, fault):
    link = NoisyLink(device.port_name, {})
    ctl = SerialLightController(link.port_name, count=N, timeout=0.2, keepalive=False)
    try:
        link.faults = {link._n: fault}  # the reply to the next command
        ctl.set_ceiling(3)
        assert ctl.state() == LightState((3,)) == device.lamps()
        assert ctl.stats["retries"] == 1
        assert ctl.stats["bad_crc"] == (1 if fault == "flip" else 0)
        link.faults = {link._n + k: "drop" for k in range(10)}  # the cable is cut
        with pytest.raises(BackendError, match="no valid reply"):
            ctl.set_ceiling(4)
    finally:
        ctl.close(lights_off=False)
        link.close()


def test_a_device_reset_is_reported_and_the_lamps_restored(device):
    seen = []
    ctl = SerialLightController(device.port_name, count=N, on_reset=seen.append)
    try:
        ctl.set_ceiling(6)
        device.reset()
        time.sleep(0.1)
        assert device.lamps() == LightState()  # the board came up with its lamps off
        ctl.set_side(True)
        assert ctl.stats["resets"] == 1 and seen and "was reset" in seen[0]
        assert device.lamps() == LightState((6,), False, True) == ctl.state()
    finally:
        ctl.close()


def test_watchdog_turns_the_lamps_off_when_the_host_is_silent(device):
    ctl = SerialLightController(device.port_name, count=N, watchdog_s=0.3, keepalive=False)
    try:
        ctl.set_ceiling(2)
        time.sleep(0.8)  # the host "crashed"
        assert device.lamps() == LightState()
        ctl.set_side(True)  # the host is back: the trip is reported, the lamps restored
        assert ctl.stats["watchdog_trips"] == 1
        assert device.lamps() == LightState((2,), False, True)
    finally:
        ctl.close()
    ctl = SerialLightController(device.port_name, count=N, watchdog_s=0.3)  # keep-alive on
    try:
        ctl.set_ceiling(4)
        time.sleep(0.8)
        assert device.lamps() == LightState((4,)) and ctl.stats["watchdog_trips"] == 0
    finally:
        ctl.close()


def test_a_disconnect_is_a_backend_error(device):
    ctl = SerialLightController(device.port_name, count=N, timeout=0.1, keepalive=False)
    ctl.set_ceiling(1)
    device.unplug()
    with pytest.raises(BackendError, match="disconnected|no valid reply"):
        ctl.set_ceiling(2)
    assert ctl.state() == LightState((1,))  # what the device last confirmed
    ctl.close()


def test_an_idle_host_learns_of_a_disconnect_from_the_keep_alive(device):
    ctl = SerialLightController(device.port_name, count=N, timeout=0.1, watchdog_s=0.4)
    ctl.set_ceiling(1)
    ctl.check()  # nothing wrong yet
    device.unplug()
    deadline = time.monotonic() + 3.0
    while ctl._fault is None and time.monotonic() < deadline:
        time.sleep(0.02)
    with pytest.raises(BackendError, match="disconnected|no valid reply"):
        ctl.check()  # what the live loop calls every frame
    ctl.close()


def test_wrong_light_count_is_a_clear_error(device):
    with pytest.raises(BackendError, match="rig file has 12"):
        SerialLightController(device.port_name, count=12)


# -- legacy devices and foreign ones -----------------------------------------------------------

class LyingV1(LightFirmware):
    """A v1 device that answers ``C3`` with light 4 on."""

    def _handle_v1(self, line):
        out = super()._handle_v1(line)
        return out.replace(b"C3", b"C4") if line == b"C3" else out


def test_v1_devices_are_accepted_and_echo_checked():
    lights = TwinLights(N, 0.0, SimClock())
    with serve_pty(lights, protocol=1) as server:
        ctl = SerialLightController(server.port_name, count=N, timeout=0.1)
        assert ctl.protocol == 1 and ctl.count == N
        ctl.set_ceiling(5)
        server.inject(b"OK C0 U1 S1\n")  # an extra line: must not put the replies behind
        time.sleep(0.05)
        ctl.set_side(True)
        ctl.set_ceiling(2)
        assert ctl.state() == LightState((2,), False, True) == lights.state() == ctl.query()
        ctl.close()
    from twin.firmware import PtyServer

    with PtyServer(LyingV1(TwinLights(N, 0.0, SimClock()), protocol=1)) as server:
        ctl = SerialLightController(server.port_name, count=N, timeout=0.1)
        with pytest.raises(BackendError, match="contradicts"):
            ctl.set_ceiling(3)
        assert ctl.state() == LightState()  # the contradicted command left no belief
        ctl.close()


def test_foreign_and_missing_devices_are_clear_errors():
    # loop:// echoes every command back: not a reply, as from a wrong device
    with pytest.raises(BackendError, match="reply"):
        SerialLightController("loop://", timeout=0.05, retries=1, boot_wait_s=0.0)
    with pytest.raises(BackendError, match="cannot open"):
        SerialLightController("/dev/does-not-exist")


@pytest.mark.render
def test_twin_backend_with_serial_lights_is_conformant():
    from pwb.conformance import check_backend

    report = check_backend("twin:tests/data/tiny.toml", n_frames=3, lights="serial")
    assert report.ok, str(report)


def test_the_driver_waits_for_a_board_that_boots_when_its_port_opens(firmware_exe):
    """An Uno resets when the port opens and its bootloader starts the firmware ~1.5 s
    later: here the firmware process starts 0.8 s after the driver began asking."""
    dev = CppDevice(firmware_exe)
    dev.power_off()
    timer = threading.Timer(0.8, dev.power_on)
    timer.start()
    try:
        ctl = SerialLightController(dev.port_name, count=N)
        assert ctl.protocol == 2 and ctl.stats["resets"] == 0
        ctl.set_ceiling(3)
        assert dev.lamps() == LightState((3,))
        ctl.close()
    finally:
        timer.join()
        dev.close()


def test_random_bytes_never_crash_the_parser_or_the_firmware():
    """Seeded random input (noise, mangled frames): the splitter and decoder raise only
    ProtocolError, and every byte the firmware sends back is a well-formed frame."""
    import numpy as np

    rng = np.random.default_rng(11)
    fw = LightFirmware(TwinLights(N, 0.0, SimClock()))
    good = [proto.encode_frame(s, k, *a) for s, k, a in
            ((1, "L", ("0004",)), (2, "S", ()), (3, "H", ("12",)), (4, "W", ("900",)))]
    sp = proto.LineSplitter()
    for _ in range(400):
        kind = rng.integers(3)
        if kind == 0:
            data = rng.integers(0, 256, rng.integers(1, 80)).astype(np.uint8).tobytes()
        else:
            f = bytearray(good[rng.integers(len(good))])
            for _ in range(rng.integers(1, 3)):
                f[rng.integers(len(f))] = int(rng.integers(0, 256))
            data = bytes(f)
        for line in sp.feed(data):
            try:
                proto.parse_reply(proto.decode_frame(line))
            except proto.ProtocolError:
                pass
        for line in fw.feed(data).splitlines():
            proto.decode_frame(line)  # a valid frame, CRC included
    assert fw.channels.refuse(fw._mask()) is None  # never a forbidden lamp state
