"""The light controller's firmware, simulated: the device side of the byte protocol.

``LightFirmware`` turns command bytes into reply bytes and drives a LightController (the
twin's :class:`~twin.lights.TwinLights`), exactly as the microcontroller on the real rig
drives its LED drivers. ``serve_pty(firmware)`` puts it behind a real pseudo-terminal, so
:class:`drivers.serial_lights.SerialLightController` runs unchanged against the twin.
"""

from __future__ import annotations

import os
import select
import threading

from drivers import light_protocol as proto


class LightFirmware:
    """Parses command lines and answers them (the device side).

    Parameters
    ----------
    lights : LightController
        What the firmware switches (``TwinLights`` in simulation).
    """

    def __init__(self, lights):
        self.lights = lights
        self._buf = b""

    def feed(self, data: bytes) -> bytes:
        """Consume incoming bytes; return the replies to every complete line."""
        self._buf += data
        out = b""
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            out += self.handle(line.strip())
        return out

    def handle(self, line: bytes) -> bytes:
        cmd = line.decode("ascii", errors="replace")
        try:
            if cmd == "V":
                return f"PWB-LIGHTS {proto.PROTOCOL_VERSION} N={self.lights.count}\n".encode()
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
        import tty

        tty.setraw(slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="light-firmware", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self._master, 1024)
            except OSError:
                return
            reply = self.firmware.feed(data)
            if reply:
                os.write(self._master, reply)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> PtyServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def serve_pty(lights) -> PtyServer:
    """Put ``lights`` behind a pty speaking the protocol; returns the running server."""
    return PtyServer(LightFirmware(lights))
