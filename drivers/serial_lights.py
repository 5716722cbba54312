"""The real light controller over a serial port (pyserial), as a LightController.

``SerialLightController("/dev/ttyACM0")`` or any pyserial URL (``loop://``,
``socket://host:port``, a pty path). At open it asks the device for its version: protocol 2
devices (``docs/light-protocol.md``) get framed commands with sequence numbers and CRC-8,
a session, a watchdog timeout and a keep-alive thread; protocol 1 devices get the legacy
line commands, each reply checked against the command it answers (the echo check).

The driver never holds a wrong belief:

- a v2 reply counts only when its sequence number is the command's; anything else on the
  line (a stale reply, an extra line, garbage, a reply with a bad CRC) is drained and
  counted, and the command is sent again (same sequence number: every command is an
  absolute state, so a repeat is harmless) up to ``retries`` times;
- a reply that contradicts the command (the device reports lamps other than those
  commanded) is a :class:`~pwb.errors.BackendError`;
- a device that was reset (its boot frame, or session 0 in an ack) is reported (log,
  ``stats["resets"]``, ``on_reset``), given a new session and the lamps as they were;
- a disconnect (pyserial's ``SerialException``, ``OSError``) is a ``BackendError`` that
  names the port; the live loop reopens the backend.

Every method is safe to call from several threads (one lock around each exchange).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable

from drivers import light_protocol as proto
from pwb.errors import BackendError
from pwb.types import LightState

log = logging.getLogger(__name__)

#: Keep-alive period as a fraction of the watchdog timeout.
KEEPALIVE_FRACTION = 0.25


class SerialLightController:
    """LightController over pyserial, protocol 2 or 1 (whichever the device speaks).

    Parameters
    ----------
    url : str
        Device path or pyserial URL.
    baudrate : int
    timeout : float
        Seconds to wait for each reply before sending the command again.
    count : int, optional
        Expected number of ceiling lights; checked against the device's version reply.
    retries : int
        Repeats of a command after a timeout, a bad checksum or a stale reply.
    watchdog_s : float
        Protocol 2: the device turns every lamp off after this long without a frame from
        the host (0: off). A keep-alive thread pings it four times per period.
    keepalive : bool
        Run the keep-alive thread (off only to let the watchdog trip in a test).
    on_reset : callable(str), optional
        Called with a message when the device was found reset.
    boot_wait_s : float
        How long the version query keeps asking at open: an Arduino Uno resets when its
        port opens (DTR) and its bootloader takes about 1.5 s to start the firmware.
    """

    def __init__(self, url: str, *, baudrate: int = 115200, timeout: float = 0.25,
                 count: int | None = None, retries: int = 3, watchdog_s: float = 2.0,
                 keepalive: bool = True, on_reset: Callable[[str], None] | None = None,
                 boot_wait_s: float = 2.0):
        import serial

        self.url, self.timeout, self.retries = url, float(timeout), int(retries)
        self.boot_wait_s = float(boot_wait_s)
        self.on_reset = on_reset
        self.stats = {"retries": 0, "bad_crc": 0, "garbage_bytes": 0, "stale_replies": 0,
                      "resets": 0, "watchdog_trips": 0}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._keepalive: threading.Thread | None = None
        self._fault: BackendError | None = None
        self._closed = False
        try:
            self._port = serial.serial_for_url(url, baudrate=baudrate, timeout=min(timeout, 0.05))
        except (serial.SerialException, OSError, ValueError) as e:
            raise BackendError(f"cannot open the light controller at {url!r} ({e}). Check the "
                               "cable and the device path (ls /dev/ttyACM* /dev/ttyUSB*), and "
                               "that no other program holds the port") from e
        self._lines = proto.LineSplitter(keep_plain=True)
        self._seq = 0
        self._state = LightState()
        self.session = 0
        self.protocol = 2
        try:
            self._open_session(count, watchdog_s)
        except BaseException:
            self._port.close()
            raise
        if self.protocol == 2 and keepalive and watchdog_s > 0:
            self._keepalive = threading.Thread(
                target=self._keep_alive, args=(watchdog_s * KEEPALIVE_FRACTION,),
                name=f"lights-keepalive {url}", daemon=True)
            self._keepalive.start()

    # -- opening -------------------------------------------------------------------------
    def _open_session(self, count: int | None, watchdog_s: float) -> None:
        info = self._probe_v2()
        if info is not None:
            self.protocol, self.channels = 2, info.channels
            self._lines = proto.LineSplitter(keep_plain=False)  # plain lines are noise now
            self.firmware, n = info.firmware, info.channels.ceiling
        else:
            version, n = self._request_v1(proto.VERSION, proto.parse_version)
            if version != proto.V1_VERSION:
                raise BackendError(f"light controller at {self.url!r} speaks protocol "
                                   f"v{version}; pwb speaks v1 and v2: update its firmware")
            self.protocol, self.channels, self.firmware = 1, proto.Channels(n, 1, 1), "v1"
            log.warning("light controller at %s speaks the legacy protocol 1 (no checksum, no "
                        "watchdog); flash drivers/firmware/pwb_lights for protocol 2", self.url)
        if count is not None and n != count:
            raise BackendError(f"light controller at {self.url!r} drives {n} ceiling lights, "
                               f"the rig file has {count}; fix [ceiling_lights] in the rig "
                               "file or the firmware's PWB_CEILING_LIGHTS")
        self.count = n
        if self.protocol == 2:
            self.watchdog_ms = int(round(watchdog_s * 1e3))
            self._hello()
            self._reset_seen = None  # a boot frame before the first session is no reset
            self._transact("W", self.watchdog_ms)
            ack = self._transact("S")
            self._state = self.channels.state_of(ack.mask)
        else:
            self.watchdog_ms = 0
            self._state = self._request_v1(proto.QUERY, proto.parse_state)

    def _probe_v2(self) -> proto.Info | None:
        """Ask for the v2 version; None when the device answers like a v1 device."""
        self._seq = 1
        frame = proto.encode_frame(self._seq, "V")
        v1_seen = False
        t_give_up = time.monotonic() + self.boot_wait_s
        attempt = 0
        while attempt <= self.retries or time.monotonic() < t_give_up:
            attempt += 1
            self._write(frame)
            for line in self._read_lines(self.timeout):
                if not line.startswith(b"#"):
                    v1_seen = v1_seen or line.startswith((b"ERR", b"OK", b"PWB-LIGHTS"))
                    continue
                reply = self._decode(line)
                if isinstance(reply, proto.Info) and reply.seq == self._seq:
                    if reply.protocol != proto.PROTOCOL_VERSION:
                        raise BackendError(
                            f"light controller at {self.url!r} speaks protocol "
                            f"v{reply.protocol}; pwb speaks v1 and v2: update its firmware")
                    return reply
            if v1_seen:
                self._drain()
                return None
            self.stats["retries"] += 1
        return None  # nothing framed came back: let the v1 probe say what it got

    def _hello(self) -> None:
        sid = os.urandom(1)[0] % 255 + 1
        self.session = sid
        ack = self._transact("H", f"{sid:02X}", check_session=False)
        if ack.session != sid:
            raise BackendError(f"light controller at {self.url!r} acknowledged session "
                               f"{ack.session:02X} for {sid:02X}; check the firmware")

    # -- transport -----------------------------------------------------------------------
    def _disconnected(self, e: Exception) -> BackendError:
        return BackendError(f"light controller at {self.url!r} disconnected ({e}); check the "
                            "USB cable and the board's power. The live loop reopens it")

    def _write(self, data: bytes) -> None:
        import serial

        try:
            self._port.write(data)
            self._port.flush()
        except (serial.SerialException, OSError, ValueError) as e:
            raise self._disconnected(e) from e

    def _read_lines(self, timeout: float):
        """Lines arriving within ``timeout`` seconds (a generator: stop reading early)."""
        import serial

        deadline = time.monotonic() + timeout
        while True:
            try:
                n = self._port.in_waiting
                data = self._port.read(max(1, n))
            except (serial.SerialException, OSError, ValueError, TypeError) as e:
                raise self._disconnected(e) from e
            before = self._lines.garbage_bytes
            lines = self._lines.feed(data)
            self.stats["garbage_bytes"] += self._lines.garbage_bytes - before
            yield from lines
            if time.monotonic() > deadline:
                return

    def _drain(self) -> None:
        """Read and count what is already waiting (stale replies, an extra line, noise)."""
        import serial

        try:
            waiting = self._port.in_waiting
            data = self._port.read(waiting) if waiting else b""
        except (serial.SerialException, OSError, ValueError, TypeError) as e:
            raise self._disconnected(e) from e
        before = self._lines.garbage_bytes
        lines = self._lines.feed(data)
        self.stats["garbage_bytes"] += self._lines.garbage_bytes - before
        for line in lines:
            if self.protocol == 2 and line.startswith(b"#"):
                reply = self._decode(line)
                if reply is not None and not isinstance(reply, proto.Boot):
                    self.stats["stale_replies"] += 1
            else:
                self.stats["stale_replies"] += 1
                log.warning("light controller %s: drained a stray line %r", self.url, line)

    def _decode(self, line: bytes):
        """A device frame's typed reply; None (counted) for a bad one. Boot frames are
        noted as a reset."""
        try:
            reply = proto.parse_reply(proto.decode_frame(line))
        except proto.ChecksumError:
            self.stats["bad_crc"] += 1
            return None
        except proto.ProtocolError:
            self.stats["garbage_bytes"] += len(line) + 1
            return None
        if isinstance(reply, proto.Boot):
            self._reset_seen = f"the device announced a boot ({reply.firmware})"
        return reply

    # -- v2 exchange ---------------------------------------------------------------------
    _reset_seen: str | None = None

    def _next_seq(self) -> int:
        self._seq = self._seq % 255 + 1
        return self._seq

    def _transact(self, kind: str, *args, check_session: bool = True) -> proto.Ack:
        """Send one v2 command and return its ack; retries, resync and reset recovery."""
        with self._lock:
            if self._closed:
                raise BackendError(f"light controller at {self.url!r} is closed; open the "
                                   "backend again")
            self._drain()
            seq = self._next_seq()
            frame = proto.encode_frame(seq, kind, *args)
            last = "no reply"
            for attempt in range(self.retries + 1):
                if attempt:
                    self.stats["retries"] += 1
                    log.info("light controller %s: %s, sending %r again", self.url, last,
                             frame.strip())
                self._write(frame)
                reply, last = self._await(seq)
                if reply is None:
                    continue
                if isinstance(reply, proto.Nak):
                    raise BackendError(f"light controller at {self.url!r} refused "
                                       f"{frame.strip().decode()!r}: {reply.code} "
                                       f"{reply.text.replace('_', ' ')}")
                if not isinstance(reply, proto.Ack):
                    raise BackendError(f"light controller at {self.url!r} answered "
                                       f"{frame.strip().decode()!r} with {reply}; check the "
                                       "firmware")
                if check_session and (reply.session != self.session or self._reset_seen):
                    self._recover_reset(reply)
                    return self._transact(kind, *args)
                if reply.watchdog_tripped:
                    self.stats["watchdog_trips"] += 1
                    log.warning("light controller %s: its watchdog turned the lamps off (the "
                                "host was silent for over %d ms)", self.url, self.watchdog_ms)
                return reply
            raise BackendError(f"light controller at {self.url!r} gave no valid reply to "
                               f"{frame.strip().decode()!r} in {self.retries + 1} tries "
                               f"({last}). Check the cable, the baud rate and that the "
                               "device runs the pwb light firmware")

    def _await(self, seq: int):
        """(reply to ``seq``, None) or (None, why not) after one timeout."""
        why = "no reply"
        for line in self._read_lines(self.timeout):
            if not line.startswith(b"#"):
                self.stats["stale_replies"] += 1
                continue
            reply = self._decode(line)
            if reply is None:
                return None, "a reply with a bad checksum"
            if isinstance(reply, proto.Nak) and reply.seq == proto.DEVICE_SEQ:
                if reply.code == proto.NAK_CRC:
                    self.stats["bad_crc"] += 1
                return None, f"the device could not read the command ({reply.code})"
            if isinstance(reply, proto.Boot):
                why = "the device was reset"
                continue
            if reply.seq != seq:
                self.stats["stale_replies"] += 1
                log.info("light controller %s: drained a reply to #%02X while waiting for "
                         "#%02X", self.url, reply.seq, seq)
                continue
            return reply, ""
        return None, why

    def _recover_reset(self, ack: proto.Ack) -> None:
        why = self._reset_seen or f"its session is {ack.session:02X}, not {self.session:02X}"
        self._reset_seen = None
        self.stats["resets"] += 1
        msg = (f"light controller at {self.url!r} was reset ({why}); restored the watchdog "
               f"and the lamps ({self._state})")
        log.warning("%s", msg)
        self._hello()
        self._transact("W", self.watchdog_ms)
        self._transact("L", proto.encode_mask(self.channels.mask_of(self._state)))
        if self.on_reset is not None:
            self.on_reset(msg)

    def _set_v2(self, want: LightState) -> None:
        mask = self.channels.mask_of(want)
        with self._lock:
            ack = self._transact("L", proto.encode_mask(mask))
            if ack.mask != mask:
                raise BackendError(f"light controller at {self.url!r} reports lamps "
                                   f"{proto.encode_mask(ack.mask)} after being told "
                                   f"{proto.encode_mask(mask)}; check its firmware and wiring")
            self._state = want

    def _keep_alive(self, period: float) -> None:
        while not self._stop.wait(period):
            try:
                with self._lock:
                    if self._closed:
                        return
                    ack = self._transact("P")
                    want = self.channels.mask_of(self._state)
                    if ack.mask != want:
                        if ack.watchdog_tripped:  # lamps went off while the host was busy
                            self._transact("L", proto.encode_mask(want))
                        else:
                            self._fault = BackendError(
                                f"light controller at {self.url!r}: the device reports lamps "
                                f"{proto.encode_mask(ack.mask)}, the host set "
                                f"{proto.encode_mask(want)}; check its firmware and wiring")
            except BackendError as e:
                log.warning("light controller %s: keep-alive stopped: %s", self.url, e)
                self._fault = e  # the next call (or check()) raises it
                return

    # -- v1 exchange ---------------------------------------------------------------------
    def _request_v1(self, command: bytes, parse, check: bool = False):
        import serial

        last = None
        with self._lock:
            for attempt in range(self.retries + 1):
                try:
                    self._port.reset_input_buffer()
                except (serial.SerialException, OSError, ValueError) as e:
                    raise self._disconnected(e) from e
                self._lines = proto.LineSplitter(keep_plain=True)
                self._write(command)
                line = next(iter(self._read_lines(self.timeout)), b"")
                try:
                    result = parse(line)
                    why = proto.v1_contradiction(command, self._state, result) if check \
                        else None
                    if why is None:
                        self._drain()
                        return result
                    last = proto.ProtocolError(why)
                except proto.ProtocolError as e:
                    last = e
                if attempt < self.retries:
                    self.stats["retries"] += 1
                log.warning("light controller %s: bad reply to %r (%s), attempt %d",
                            self.url, command, last, attempt + 1)
        kind = "contradicts the command" if isinstance(last, proto.ProtocolError) and \
            str(last).startswith("reply") else "is not valid"
        raise BackendError(f"light controller at {self.url!r}: the reply to "
                           f"{command.decode().strip()!r} {kind}: {last}. Check the baud rate "
                           "and that the device runs the pwb light firmware")

    # -- LightController -----------------------------------------------------------------
    def check(self) -> None:
        """Raise the fault the keep-alive thread found since the last call (a disconnect,
        lamps the host did not set), as a :class:`BackendError`; no I/O, cheap to call
        every frame."""
        if self._fault is not None:
            fault, self._fault = self._fault, None
            raise fault

    def set_ceiling(self, k: int | None) -> None:
        if k is not None and not (0 <= int(k) < self.count):
            raise ValueError(f"ceiling light {k} does not exist; this rig has 0..{self.count - 1}")
        self.check()
        s = self._state
        if self.protocol == 2:
            self._set_v2(LightState(() if k is None else (int(k),),
                                    s.under and k is None, s.side))
        else:
            self._state = self._request_v1(proto.encode_ceiling(k), proto.parse_state, True)

    def set_under(self, on: bool) -> None:
        self.check()
        s = self._state
        if self.protocol == 2:
            self._set_v2(LightState(() if on else s.ceiling, bool(on), s.side))
        else:
            self._state = self._request_v1(proto.encode_under(on), proto.parse_state, True)

    def set_side(self, on: bool) -> None:
        self.check()
        s = self._state
        if self.protocol == 2:
            self._set_v2(LightState(s.ceiling, s.under, bool(on)))
        else:
            self._state = self._request_v1(proto.encode_side(on), proto.parse_state, True)

    def state(self) -> LightState:
        """The state the device last confirmed."""
        return self._state

    def query(self) -> LightState:
        """Ask the device what is on now (and check it against the belief)."""
        self.check()
        if self.protocol == 1:
            got = self._request_v1(proto.QUERY, proto.parse_state)
        else:
            got = self.channels.state_of(self._transact("S").mask)
        if got != self._state:
            raise BackendError(f"light controller at {self.url!r} reports {got}, the host "
                               f"set {self._state}; check its firmware and wiring")
        return got

    def close(self, *, lights_off: bool = True) -> None:
        """Turn the lamps off (best effort) and close the port."""
        self._stop.set()
        if self._keepalive is not None and self._keepalive is not threading.current_thread():
            self._keepalive.join(timeout=2 * self.timeout + 1.0)
        with self._lock:
            if self._closed:
                return
            if lights_off:
                try:
                    if self.protocol == 2:
                        self._set_v2(LightState())
                    elif self._state != LightState():
                        self.set_ceiling(None)
                        self.set_under(False)
                        self.set_side(False)
                except (BackendError, ValueError):
                    pass
            self._closed = True
            try:
                self._port.close()
            except Exception:  # closing a port whose device is gone
                pass
