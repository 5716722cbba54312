"""The light controller's firmware, simulated: the device side of the byte protocol.

``LightFirmware`` turns command bytes into reply bytes and drives a LightController (the
twin's :class:`~twin.lights.TwinLights`), exactly as the reference firmware
(``drivers/firmware/pwb_lights/pwb_lights.ino``) drives the LED drivers of a real board:
protocol 2 by default (framed, CRC-8, sequence numbers, watchdog; see
``docs/light-protocol.md``), or protocol 1 (``protocol=1``) to stand for an old device.
``serve_pty(lights)`` puts it behind a real pseudo-terminal, so
:class:`drivers.serial_lights.SerialLightController` runs unchanged against the twin.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from collections.abc import Callable

from drivers import light_protocol as proto

FIRMWARE_NAME = "pwb-lights/2.0-twin"
#: Watchdog timeout a device starts with (ms), as the reference firmware's default.
DEFAULT_WATCHDOG_MS = 2000


class LightFirmware:
    """Parses command lines and answers them (the device side).

    Parameters
    ----------
    lights : LightController
        What the firmware switches (``TwinLights`` in simulation).
    protocol : {2, 1}
        Version spoken; 1 is the legacy line protocol (no watchdog).
    watchdog_ms : int
        Watchdog timeout at power-up (the host usually sets its own with ``W``).
    clock : callable
        Seconds, monotonic: the device's ``millis()`` (wall time; the watchdog watches the
        host, which lives in wall time).
    """

    def __init__(self, lights, *, protocol: int = 2, watchdog_ms: int = DEFAULT_WATCHDOG_MS,
                 clock: Callable[[], float] = time.monotonic):
        if protocol not in proto.SUPPORTED_VERSIONS:
            raise ValueError(f"protocol {protocol} is not one of {proto.SUPPORTED_VERSIONS}")
        self.lights, self.protocol, self.clock = lights, protocol, clock
        self.channels = proto.Channels(lights.count, 1, 1)
        self._boot_watchdog_ms = int(watchdog_ms)
        self.reset()

    # -- power ---------------------------------------------------------------------------
    def reset(self) -> bytes:
        """Power-cycle: lamps off, no session, watchdog at its default; the boot frame."""
        self.session = 0
        self.flags = 0
        self.watchdog_ms = self._boot_watchdog_ms if self.protocol == 2 else 0
        self.t_last = self.clock()
        self._lines = proto.LineSplitter(keep_plain=self.protocol == 1)
        self._all_off()
        self.watchdog_trips = 0
        if self.protocol == 2:
            return proto.encode_frame(proto.DEVICE_SEQ, "B", FIRMWARE_NAME)
        return b""

    def tick(self) -> None:
        """The firmware's main loop between bytes: the watchdog."""
        if self.watchdog_ms <= 0:
            return
        if (self.clock() - self.t_last) * 1e3 > self.watchdog_ms and self._mask() != 0:
            self._all_off()
            self.flags |= proto.FLAG_WATCHDOG
            self.watchdog_trips += 1

    # -- bytes in, bytes out -------------------------------------------------------------
    def feed(self, data: bytes) -> bytes:
        """Consume incoming bytes; return the replies to every complete line."""
        out = b""
        for line in self._lines.feed(data):
            out += self.handle(line.strip())
        return out

    def handle(self, line: bytes) -> bytes:
        if self.protocol == 1:
            return self._handle_v1(line)
        return self._handle_v2(line)

    def _handle_v2(self, line: bytes) -> bytes:
        if not line.startswith(b"#"):
            return b""  # not a frame: line noise, a v1 host; ignored as garbage
        try:
            f = proto.decode_frame(line)
        except proto.ChecksumError:
            return proto.encode_frame(proto.DEVICE_SEQ, "N", proto.NAK_CRC)
        except proto.ProtocolError:
            return proto.encode_frame(proto.DEVICE_SEQ, "N", proto.NAK_SYNTAX)
        self.t_last = self.clock()  # any good frame feeds the watchdog
        nak = self._execute(f)
        if nak is not None:
            return proto.encode_frame(f.seq, "N", *nak)
        if f.kind == "V":
            c = self.channels
            return proto.encode_frame(f.seq, "I", proto.PROTOCOL_VERSION, c.ceiling, c.under,
                                      c.side, self.watchdog_ms, FIRMWARE_NAME)
        reply = proto.encode_frame(f.seq, "A", proto.encode_mask(self._mask()),
                                   f"{self.session:02X}", f"{self.flags:02X}")
        self.flags = 0
        return reply

    def _execute(self, f: proto.Frame) -> tuple[str, ...] | None:
        """Run one command; the NAK's (code, text) when refused."""
        a = f.args
        try:
            if f.kind in ("V", "S", "P") and not a:
                return None
            if f.kind == "H" and len(a) == 1 and 1 <= int(a[0], 16) <= 0xFF:
                self.session = int(a[0], 16)
                if hasattr(self.lights, "manual"):  # a host in charge ends a scenario's
                    self.lights.manual = True       # scripted lights, as on a real board
                return None
            if f.kind == "W" and len(a) == 1 and 0 <= int(a[0]) <= 600000:
                self.watchdog_ms = int(a[0])
                return None
            if f.kind == "L" and len(a) == 1:
                mask = int(a[0], 16)
                why = self.channels.refuse(mask)
                if why is not None:
                    return proto.NAK_MASK, why.replace(" ", "_")
                self._apply(mask)
                return None
        except ValueError:
            pass
        return proto.NAK_SYNTAX, f.kind

    def _handle_v1(self, line: bytes) -> bytes:
        cmd = line.decode("ascii", errors="replace")
        try:
            if cmd == "V":
                return f"PWB-LIGHTS 1 N={self.lights.count}\n".encode()
            if cmd == "?":
                pass
            elif cmd == "C-":
                self.lights.set_ceiling(None)
            elif cmd.startswith("C") and cmd[1:].isdigit():
                self.lights.set_ceiling(int(cmd[1:]))
            elif cmd in ("U0", "U1"):
                self.lights.set_under(cmd == "U1")
            elif cmd in ("S0", "S1"):
                self.lights.set_side(cmd == "S1")
            else:
                return f"ERR unknown command {cmd!r}\n".encode()
        except ValueError as e:
            return f"ERR {e}\n".encode()
        return proto.encode_state(self.lights.state())

    # -- the lamps -----------------------------------------------------------------------
    def _mask(self) -> int:
        return self.channels.mask_of(self.lights.state())

    def _apply(self, mask: int) -> None:
        want = self.channels.state_of(mask)
        now = self.lights.state()
        if want.under != now.under or want.ceiling != now.ceiling:
            if want.under:
                self.lights.set_under(True)
            else:
                if now.under:
                    self.lights.set_under(False)
                self.lights.set_ceiling(want.ceiling[0] if want.ceiling else None)
        if want.side != now.side:
            self.lights.set_side(want.side)

    def _all_off(self) -> None:
        self._apply(0)


class PtyServer:
    """Runs a firmware behind a pseudo-terminal in a background thread.

    Attributes
    ----------
    port_name : str
        The slave side's path (``/dev/pts/N``): open it with pyserial.
    """

    def __init__(self, firmware: LightFirmware):
        self.firmware = firmware
        self._master, slave = os.openpty()
        self.port_name = os.ttyname(slave)
        self._slave = slave
        tty.setraw(slave)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="light-firmware", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.01)
            with self._lock:
                self.firmware.tick()
                if not ready:
                    continue
                try:
                    data = os.read(self._master, 1024)
                except OSError:
                    return
                reply = self.firmware.feed(data)
                if reply:
                    self._write(reply)

    def _write(self, data: bytes) -> None:
        try:
            os.write(self._master, data)
        except OSError:
            pass

    def inject(self, data: bytes) -> None:
        """Send raw bytes to the host as if from the device (line noise, a stray line)."""
        with self._lock:
            self._write(data)

    def reset(self) -> None:
        """Power-cycle the device (a brown-out, the reset button): it announces its boot."""
        with self._lock:
            self._write(self.firmware.reset())

    def unplug(self) -> None:
        """Pull the cable: the host's next read or write fails."""
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1

    def __enter__(self) -> PtyServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def serve_pty(lights, **firmware_options) -> PtyServer:
    """Put ``lights`` behind a pty speaking the protocol; returns the running server.

    ``firmware_options`` go to :class:`LightFirmware` (``protocol=1`` for a legacy device).
    """
    return PtyServer(LightFirmware(lights, **firmware_options))
