"""OSC 1.0 encoding, written out by hand: the bytes every TUIO message is made of (output stage).

Pure functions from values to bytes; no sockets. The rules (opensoundcontrol.org, OSC 1.0):

- every atom is a multiple of 4 bytes, big-endian;
- ``i`` int32 two's complement, ``f`` IEEE 754 float32, ``t`` a 64-bit NTP time tag
  (seconds since 1900-01-01 in the high 32 bits, fraction of a second in the low 32);
- ``s`` an ASCII string, then one to four NUL bytes so the total is a multiple of 4
  (a string of length 4 takes 8 bytes: there is always at least one NUL);
- a message is the address pattern (a string), the type tag string (a string starting
  with ``,``, one character per argument), then the arguments;
- a bundle is the string ``#bundle``, a time tag (``1`` = "immediately"), then each
  element as an int32 byte count followed by the element (a message or a bundle).

Types are always given explicitly (``message("/a", "if", 1, 2)`` sends ``2`` as the
float32 2.0): strict TUIO clients reject a ``0`` typed ``i`` where they expect ``f``, which
is the usual bug of encoders that infer types from Python values.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

#: The "immediately" time tag of OSC 1.0: 63 zero bits and a one.
IMMEDIATE = b"\x00\x00\x00\x00\x00\x00\x00\x01"
#: Seconds from the NTP epoch (1900-01-01) to the Unix epoch (1970-01-01).
NTP_UNIX_OFFSET_S = 2_208_988_800
BUNDLE_HEAD = b"#bundle\x00"
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def osc_string(s: str) -> bytes:
    """``s`` as an OSC string: ASCII bytes, a NUL, padded with NULs to a multiple of 4.

    >>> osc_string("set")
    b'set\\x00'
    >>> osc_string("fseq")
    b'fseq\\x00\\x00\\x00\\x00'
    """
    try:
        raw = s.encode("ascii")
    except UnicodeEncodeError:
        raise ValueError(f"OSC strings are ASCII; {s!r} is not. Use ASCII names "
                         "(a path can be percent-encoded with urllib.parse.quote)") from None
    if b"\x00" in raw:
        raise ValueError(f"OSC string {s!r} contains a NUL byte, which would end it early")
    return raw + b"\x00" * (4 - len(raw) % 4)


def osc_int32(v: int) -> bytes:
    """``v`` as a big-endian int32; refuses values outside the int32 range."""
    v = int(v)
    if not INT32_MIN <= v <= INT32_MAX:
        raise ValueError(f"{v} does not fit an OSC int32 ({INT32_MIN}..{INT32_MAX}); "
                         "session and class ids must be 32-bit")
    return struct.pack(">i", v)


def osc_float32(v: float) -> bytes:
    """``v`` as a big-endian IEEE 754 float32; refuses NaN and infinities."""
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{v} is not a finite number; TUIO clients cannot use it. "
                         "Fix the stage that produced it")
    return struct.pack(">f", v)


def osc_timetag(unix_s: float | None) -> bytes:
    """A 64-bit NTP time tag for a Unix time in seconds; ``None`` gives :data:`IMMEDIATE`."""
    if unix_s is None:
        return IMMEDIATE
    secs = math.floor(unix_s)
    frac = min(int((unix_s - secs) * 2**32), 2**32 - 1)
    return struct.pack(">II", (secs + NTP_UNIX_OFFSET_S) & 0xFFFFFFFF, frac)


def message(address: str, types: str, *args: object) -> bytes:
    """One OSC message.

    Parameters
    ----------
    address : str
        OSC address pattern, starting with ``/`` (e.g. ``/tuio/2Dobj``).
    types : str
        One tag per argument, without the leading comma: ``i`` int32, ``f`` float32,
        ``s`` string, ``t`` time tag (a Unix time in seconds, or ``None`` = immediately).
    *args
        The arguments, as many as ``types`` has characters.

    Returns
    -------
    bytes
        Address, type tag string ``","+types`` and arguments, each padded to 4 bytes.
    """
    if not address.startswith("/"):
        raise ValueError(f"OSC address {address!r} must start with '/'")
    if len(types) != len(args):
        raise ValueError(f"{address}: type tags {types!r} name {len(types)} arguments, "
                         f"got {len(args)}")
    out = [osc_string(address), osc_string("," + types)]
    for tag, arg in zip(types, args, strict=True):
        if tag == "i":
            out.append(osc_int32(arg))  # type: ignore[arg-type]
        elif tag == "f":
            out.append(osc_float32(arg))  # type: ignore[arg-type]
        elif tag == "s":
            out.append(osc_string(str(arg)))
        elif tag == "t":
            out.append(osc_timetag(arg))  # type: ignore[arg-type]
        else:
            raise ValueError(f"{address}: OSC type tag {tag!r} is not supported here; "
                             "use i, f, s or t")
    return b"".join(out)


def bundle(elements: Sequence[bytes], timetag: bytes = IMMEDIATE) -> bytes:
    """An OSC bundle: ``#bundle``, the time tag, then each element prefixed by its size.

    Parameters
    ----------
    elements : sequence of bytes
        Encoded messages (or bundles), each a multiple of 4 bytes long.
    timetag : bytes
        8 bytes from :func:`osc_timetag`; default :data:`IMMEDIATE`.
    """
    if len(timetag) != 8:
        raise ValueError(f"an OSC time tag is 8 bytes, got {len(timetag)}")
    out = [BUNDLE_HEAD, timetag]
    for e in elements:
        if len(e) % 4:
            raise ValueError(f"bundle element of {len(e)} bytes is not a multiple of 4: "
                             "build it with message() or bundle()")
        out.append(struct.pack(">i", len(e)))
        out.append(e)
    return b"".join(out)


def bundle_size(element_sizes: Sequence[int]) -> int:
    """Bytes of a bundle holding elements of these sizes (16 of header, 4 per element)."""
    return len(BUNDLE_HEAD) + 8 + sum(4 + n for n in element_sizes)
