"""The light controller's byte protocol: pure encoding and parsing, no transport.

An ASCII line protocol, one command per line (``\\n``-terminated), one reply per command:

============  ==========================================  ==========================
host sends    meaning                                     device replies
============  ==========================================  ==========================
``V``         version and number of ceiling lights        ``PWB-LIGHTS 1 N=7``
``C3``        ceiling light 3 on, all other ceiling and   ``OK C3 U0 S1``
              the under lights off
``C-``        all ceiling lights off                      ``OK C- U0 S1``
``U1``/``U0`` under-desk lights on (ceiling off) / off    ``OK C- U1 S1``
``S1``/``S0`` side spotlight on / off                     ``OK C- U1 S0``
``?``         query                                       ``OK C- U1 S0``
============  ==========================================  ==========================

A refused command gets ``ERR <reason>``. The device side (a microcontroller on the real
rig; :mod:`twin.firmware` in simulation) and the host side (:mod:`drivers.serial_lights`)
share this module, so both speak exactly the same bytes.
"""

from __future__ import annotations

import re

from pwb.types import LightState

PROTOCOL_VERSION = 1
_STATE = re.compile(r"^OK C(-|\d+) U([01]) S([01])$")
_VERSION = re.compile(r"^PWB-LIGHTS (\d+) N=(\d+)$")


class ProtocolError(ValueError):
    """A reply that is not in the protocol (garbled line, wrong baud rate, wrong device)."""


def encode_ceiling(k: int | None) -> bytes:
    return b"C-\n" if k is None else f"C{int(k)}\n".encode()


def encode_under(on: bool) -> bytes:
    return b"U1\n" if on else b"U0\n"


def encode_side(on: bool) -> bytes:
    return b"S1\n" if on else b"S0\n"


QUERY = b"?\n"
VERSION = b"V\n"


def encode_state(state: LightState) -> bytes:
    """The device's ``OK`` reply for a state (at most one ceiling light is on)."""
    c = "-" if not state.ceiling else str(state.ceiling[0])
    return f"OK C{c} U{int(state.under)} S{int(state.side)}\n".encode()


def parse_state(line: bytes) -> LightState:
    """Parse an ``OK`` reply; :class:`ProtocolError` for anything else (``ERR`` included)."""
    text = line.decode("ascii", errors="replace").strip()
    m = _STATE.match(text)
    if not m:
        raise ProtocolError(f"expected 'OK C<k|-> U<0|1> S<0|1>', got {text!r}")
    c = () if m.group(1) == "-" else (int(m.group(1)),)
    return LightState(c, m.group(2) == "1", m.group(3) == "1")


def parse_version(line: bytes) -> tuple[int, int]:
    """Parse the ``V`` reply: (protocol version, number of ceiling lights)."""
    text = line.decode("ascii", errors="replace").strip()
    m = _VERSION.match(text)
    if not m:
        raise ProtocolError(f"expected 'PWB-LIGHTS <version> N=<count>', got {text!r}")
    return int(m.group(1)), int(m.group(2))
