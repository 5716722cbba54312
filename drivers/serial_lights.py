"""The real light controller over a serial port (pyserial), as a LightController.

``SerialLightController("/dev/ttyACM0")`` or any pyserial URL (``loop://``,
``socket://host:port``, a pty path). Every command waits for its one-line reply; a reply
that is not in the protocol (:mod:`drivers.light_protocol`) is retried once after flushing
the input, then raises :class:`~pwb.errors.BackendError` saying what to check. The last
good state is kept, so a garbled reply never leaves the caller with a wrong belief.
"""

from __future__ import annotations

import logging

from drivers import light_protocol as proto
from pwb.errors import BackendError
from pwb.types import LightState

log = logging.getLogger(__name__)


class SerialLightController:
    """LightController over pyserial.

    Parameters
    ----------
    url : str
        Device path or pyserial URL.
    baudrate : int
    timeout : float
        Seconds to wait for each reply line.
    count : int, optional
        Expected number of ceiling lights; checked against the device's ``V`` reply.
    """

    def __init__(self, url: str, *, baudrate: int = 115200, timeout: float = 0.5,
                 count: int | None = None):
        import serial

        self.url = url
        try:
            self._port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout)
        except (serial.SerialException, OSError, ValueError) as e:
            raise BackendError(f"cannot open the light controller at {url!r} ({e}). Check the "
                               "cable and the device path (ls /dev/ttyACM* /dev/ttyUSB*), and "
                               "that no other program holds the port") from e
        self._state = LightState()
        version, n = self._request(proto.VERSION, proto.parse_version)
        if version != proto.PROTOCOL_VERSION:
            raise BackendError(f"light controller at {url!r} speaks protocol v{version}, pwb "
                               f"speaks v{proto.PROTOCOL_VERSION}; update its firmware")
        if count is not None and n != count:
            raise BackendError(f"light controller at {url!r} drives {n} ceiling lights, the rig "
                               f"file has {count}; fix [ceiling_lights] in the rig file")
        self.count = n
        self._state = self._request(proto.QUERY, proto.parse_state)

    def _request(self, command: bytes, parse):
        last = None
        for attempt in range(2):
            self._port.write(command)
            self._port.flush()
            line = self._port.readline()
            try:
                return parse(line)
            except proto.ProtocolError as e:
                last = e
                log.warning("light controller %s: bad reply to %r (%s), attempt %d",
                            self.url, command, e, attempt + 1)
                self._port.reset_input_buffer()
        raise BackendError(f"light controller at {self.url!r} gave no valid reply to "
                           f"{command.decode().strip()!r}: {last}. Check the baud rate and that "
                           "the device runs the pwb light firmware")

    def set_ceiling(self, k: int | None) -> None:
        if k is not None and not (0 <= int(k) < self.count):
            raise ValueError(f"ceiling light {k} does not exist; this rig has 0..{self.count - 1}")
        self._state = self._request(proto.encode_ceiling(k), proto.parse_state)

    def set_under(self, on: bool) -> None:
        self._state = self._request(proto.encode_under(on), proto.parse_state)

    def set_side(self, on: bool) -> None:
        self._state = self._request(proto.encode_side(on), proto.parse_state)

    def state(self) -> LightState:
        """The state the device last confirmed."""
        return self._state

    def close(self) -> None:
        self._port.close()
