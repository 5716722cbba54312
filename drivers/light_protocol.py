"""The light controller's byte protocol, versions 1 and 2: pure encoding and parsing.

No transport here. The device side (the reference firmware in ``drivers/firmware/`` on a
real board; :mod:`twin.firmware` in simulation) and the host side
(:mod:`drivers.serial_lights`) share these definitions, so both speak the same bytes. The
full specification, with examples, is ``docs/light-protocol.md``.

Version 2 (framed)
------------------
One frame per line: ``#`` + two hex digits of sequence number + a space-separated command
+ ``*`` + two hex digits of CRC-8 + ``\\n``::

    #07 L 0004*C1\\n      host: lamp mask 0x0004 (ceiling light 2 on), sequence 7

The CRC-8 (polynomial 0x07, initial value 0, no reflection: CRC-8/SMBUS) covers the bytes
between ``#`` and ``*``. Host sequence numbers run 1..255 and wrap; 0 marks frames the
device sends on its own (``B`` boot announcement, ``N`` for a frame it could not read).

=====================  =========================================  =======================
host sends             meaning                                    device answers
=====================  =========================================  =======================
``V``                  version and channel layout                 ``I 2 <c> <u> <s> <wd> <fw>``
``H <sid>``            open a session (sid 1..FF, hex)            ``A <mask> <sid> <flags>``
``L <mask>``           set every lamp at once (hex bit mask)      ``A ...`` or ``N ...``
``S``                  state query                                ``A ...``
``P``                  keep-alive ping (feeds the watchdog)       ``A ...``
``W <ms>``             watchdog timeout in ms (0: off)            ``A ...``
=====================  =========================================  =======================

Channels: bit ``k`` for ceiling light ``k`` (``0..c-1``), then the ``u`` under-desk
illuminator channels, then the ``s`` side-spotlight channels. The device refuses (``N``) a
mask with more than one ceiling light, or ceiling and under lights together (the paper's
rule), or bits beyond its channels. ``flags`` bit 0: the watchdog turned every lamp off
since the previous ``A``. A device that was reset answers with session 0 until the next
``H``: that is how the host notices a reset.

Version 1 (legacy lines)
------------------------
``V`` -> ``PWB-LIGHTS 1 N=7``; ``C3`` / ``C-`` / ``U1`` / ``U0`` / ``S1`` / ``S0`` / ``?``
-> ``OK C<k|-> U<0|1> S<0|1>``; a refused command gets ``ERR <reason>``. No checksum, no
sequence numbers: the host checks each reply against the command it answers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from pwb.types import LightState

PROTOCOL_VERSION = 2
#: Versions the host driver accepts.
SUPPORTED_VERSIONS = (1, 2)
#: Longest frame line in bytes (``\\n`` included); longer input is garbage.
MAX_FRAME = 64
#: Sequence number of frames the device sends on its own.
DEVICE_SEQ = 0
#: ``flags`` bit: the watchdog turned every lamp off since the previous ``A``.
FLAG_WATCHDOG = 0x01

# NAK codes (the ``N`` reply's first argument)
NAK_CRC = "CRC"        # the frame's checksum was wrong (sent with sequence 0)
NAK_SYNTAX = "SYNTAX"  # unknown command or bad argument
NAK_MASK = "MASK"      # a lamp mask the device refuses (rule or channel count)


class ProtocolError(ValueError):
    """Bytes that are not in the protocol (garbled line, wrong baud rate, wrong device)."""


class ChecksumError(ProtocolError):
    """A v2 frame whose CRC does not match its contents (line noise)."""


# -- CRC-8 -------------------------------------------------------------------------------------

def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS (poly 0x07, init 0x00, no reflection, no final xor); ``b"123456789"``
    gives 0xF4."""
    c = 0
    for b in data:
        c = _CRC_TABLE[c ^ b]
    return c


# -- channels ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Channels:
    """The device's channel layout: ceiling lights first, then under, then side.

    Attributes
    ----------
    ceiling : int
        Number of ceiling light channels (bits ``0..ceiling-1``).
    under : int
        Under-desk illuminator channels (switched together).
    side : int
        Side spotlight channels (switched together).
    """

    ceiling: int
    under: int = 1
    side: int = 1

    @property
    def total(self) -> int:
        return self.ceiling + self.under + self.side

    @property
    def under_bits(self) -> int:
        return ((1 << self.under) - 1) << self.ceiling

    @property
    def side_bits(self) -> int:
        return ((1 << self.side) - 1) << (self.ceiling + self.under)

    @property
    def ceiling_bits(self) -> int:
        return (1 << self.ceiling) - 1

    def mask_of(self, state: LightState) -> int:
        """Lamp mask of a light state."""
        m = 0
        for k in state.ceiling:
            if not 0 <= k < self.ceiling:
                raise ValueError(f"ceiling light {k} does not exist; this device has "
                                 f"0..{self.ceiling - 1}")
            m |= 1 << k
        if state.under:
            m |= self.under_bits
        if state.side:
            m |= self.side_bits
        return m

    def state_of(self, mask: int) -> LightState:
        """Light state of a lamp mask (under / side on when all their channels are)."""
        ceiling = tuple(k for k in range(self.ceiling) if mask >> k & 1)
        return LightState(ceiling, bool(self.under) and mask & self.under_bits == self.under_bits,
                          bool(self.side) and mask & self.side_bits == self.side_bits)

    def refuse(self, mask: int) -> str | None:
        """Why the device refuses ``mask`` (None when it accepts it): the firmware's rule."""
        if mask < 0 or mask >> self.total:
            return "bits beyond the channels"
        c = mask & self.ceiling_bits
        if c & (c - 1):
            return "more than one ceiling light"
        if c and mask & self.under_bits:
            return "ceiling and under lights together"
        return None


# -- v2 frames ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Frame:
    """One decoded v2 frame: sequence number, command letter and its arguments."""

    seq: int
    kind: str
    args: tuple[str, ...] = ()


def encode_frame(seq: int, kind: str, *args: object) -> bytes:
    """``encode_frame(7, "L", "0004")`` -> ``b"#07 L 0004*C1\\n"`` (CRC over ``07 L 0004``)."""
    if not 0 <= int(seq) <= 0xFF:
        raise ValueError(f"sequence number {seq} is not 0..255")
    body = " ".join([f"{int(seq):02X}", kind, *(str(a) for a in args)]).encode("ascii")
    frame = b"#" + body + b"*" + f"{crc8(body):02X}".encode() + b"\n"
    if len(frame) > MAX_FRAME:
        raise ValueError(f"frame of {len(frame)} bytes exceeds {MAX_FRAME}")
    return frame


_FRAME = re.compile(rb"^#([0-9A-F]{2})( [!-~]+)+\*([0-9A-F]{2})$")


def decode_frame(line: bytes) -> Frame:
    """Decode one v2 line (with or without its ``\\r\\n``).

    Raises
    ------
    ChecksumError
        Well-formed frame, wrong CRC.
    ProtocolError
        Anything else that is not a v2 frame.
    """
    line = line.rstrip(b"\r\n")
    m = _FRAME.match(line)
    if not m:
        raise ProtocolError(f"not a v2 frame: {line[:MAX_FRAME]!r}")
    body = line[1:line.rindex(b"*")]
    if crc8(body) != int(m.group(3), 16):
        raise ChecksumError(f"bad CRC in {line!r}: computed {crc8(body):02X}")
    seq_s, kind, *args = body.decode("ascii").split(" ")
    return Frame(int(seq_s, 16), kind, tuple(args))


class LineSplitter:
    """Cuts a byte stream into lines, resynchronising after garbage.

    Bytes before a frame start (``#``) on a line, and lines longer than
    :data:`MAX_FRAME`, are dropped and counted in ``garbage_bytes``. With ``keep_plain``,
    lines without a frame are kept too (v1 replies), and a line that starts with a letter
    is kept whole (``ERR unknown command '#01 V*..'`` is a v1 device's answer, not noise).
    """

    def __init__(self, keep_plain: bool = False):
        self.keep_plain = keep_plain
        self._buf = b""
        self.garbage_bytes = 0

    def feed(self, data: bytes) -> list[bytes]:
        """The complete lines in ``data`` (and what was buffered), without ``\\n``."""
        self._buf += data
        out = []
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            line = line.rstrip(b"\r")
            start = line.rfind(b"#")
            if start > 0 and not (self.keep_plain and line[:1].isalpha()):
                self.garbage_bytes += start
                line = line[start:]
            if len(line) >= MAX_FRAME:
                self.garbage_bytes += len(line) + 1
                continue
            if line.startswith(b"#") or (self.keep_plain and line):
                out.append(line)
            else:
                self.garbage_bytes += len(line) + 1
        if len(self._buf) > MAX_FRAME:  # a line that never ends: keep its tail only
            start = self._buf.rfind(b"#")
            keep = self._buf[start:] if start >= 0 and len(self._buf) - start < MAX_FRAME \
                else b""
            self.garbage_bytes += len(self._buf) - len(keep)
            self._buf = keep
        return out


@dataclass(frozen=True)
class Ack:
    """``A <mask> <sid> <flags>``: the device's state after a command."""

    seq: int
    mask: int
    session: int
    flags: int

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & FLAG_WATCHDOG)


@dataclass(frozen=True)
class Info:
    """``I <proto> <ceiling> <under> <side> <wd_ms> <fw>``: the version reply."""

    seq: int
    protocol: int
    channels: Channels
    watchdog_ms: int
    firmware: str


@dataclass(frozen=True)
class Nak:
    """``N <code> [text]``: a refused or unreadable command."""

    seq: int
    code: str
    text: str = ""


@dataclass(frozen=True)
class Boot:
    """``B <fw>``: sent by the device once after a reset, sequence 0."""

    seq: int
    firmware: str


def parse_reply(frame: Frame) -> Ack | Info | Nak | Boot:
    """The typed reply in a decoded device frame; :class:`ProtocolError` for the rest."""
    a = frame.args
    try:
        if frame.kind == "A" and len(a) == 3:
            return Ack(frame.seq, int(a[0], 16), int(a[1], 16), int(a[2], 16))
        if frame.kind == "I" and len(a) == 6:
            return Info(frame.seq, int(a[0]), Channels(int(a[1]), int(a[2]), int(a[3])),
                        int(a[4]), a[5])
        if frame.kind == "N" and len(a) >= 1:
            return Nak(frame.seq, a[0], " ".join(a[1:]))
        if frame.kind == "B" and len(a) == 1:
            return Boot(frame.seq, a[0])
    except ValueError:
        pass
    raise ProtocolError(f"not a device reply: {frame}")


def encode_mask(mask: int) -> str:
    """A lamp mask as the protocol writes it: at least 4 hex digits."""
    return f"{int(mask):04X}"


# -- v1 lines (legacy devices) -----------------------------------------------------------------

V1_VERSION = 1
_STATE = re.compile(r"^OK C(-|\d+) U([01]) S([01])$")
_VERSION = re.compile(r"^PWB-LIGHTS (\d+) N=(\d+)$")


def encode_ceiling(k: int | None) -> bytes:
    return b"C-\n" if k is None else f"C{int(k)}\n".encode()


def encode_under(on: bool) -> bytes:
    return b"U1\n" if on else b"U0\n"


def encode_side(on: bool) -> bytes:
    return b"S1\n" if on else b"S0\n"


QUERY = b"?\n"
VERSION = b"V\n"


def encode_state(state: LightState) -> bytes:
    """The v1 device's ``OK`` reply for a state (at most one ceiling light is on)."""
    c = "-" if not state.ceiling else str(state.ceiling[0])
    return f"OK C{c} U{int(state.under)} S{int(state.side)}\n".encode()


def parse_state(line: bytes) -> LightState:
    """Parse a v1 ``OK`` reply; :class:`ProtocolError` for anything else (``ERR`` included)."""
    text = line.decode("ascii", errors="replace").strip()
    m = _STATE.match(text)
    if not m:
        raise ProtocolError(f"expected 'OK C<k|-> U<0|1> S<0|1>', got {text!r}")
    c = () if m.group(1) == "-" else (int(m.group(1)),)
    return LightState(c, m.group(2) == "1", m.group(3) == "1")


def parse_version(line: bytes) -> tuple[int, int]:
    """Parse the v1 ``V`` reply: (protocol version, number of ceiling lights)."""
    text = line.decode("ascii", errors="replace").strip()
    m = _VERSION.match(text)
    if not m:
        raise ProtocolError(f"expected 'PWB-LIGHTS <version> N=<count>', got {text!r}")
    return int(m.group(1)), int(m.group(2))


def v1_contradiction(command: bytes, before: LightState, reply: LightState) -> str | None:
    """Why a v1 ``OK`` reply cannot be the answer to ``command`` (None when it can).

    The echo check of version 1: ``C3`` must come back with ceiling light 3 alone on and the
    under lights off, ``U1`` with the under lights on and no ceiling light, ``S0`` with the
    spotlight off, and everything the command does not touch as it was.
    """
    cmd = command.strip().decode("ascii", errors="replace")
    if cmd == "?":
        return None
    if cmd == "C-":
        want = LightState((), before.under, before.side)
    elif cmd.startswith("C") and cmd[1:].isdigit():
        want = LightState((int(cmd[1:]),), False, before.side)
    elif cmd in ("U0", "U1"):
        on = cmd == "U1"
        want = LightState(() if on else before.ceiling, on, before.side)
    elif cmd in ("S0", "S1"):
        want = LightState(before.ceiling, before.under, cmd == "S1")
    else:
        return f"{cmd!r} is not a v1 command"
    if reply != want:
        return f"reply {reply} to {cmd!r} should be {want}"
    return None
