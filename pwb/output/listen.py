"""A small TUIO client: add, update and remove events from TUIO datagrams (output stage, debug).

:class:`TuioDecoder` is pure: datagrams in, :class:`TuioEvent` out. It parses with
python-osc (``pythonosc.osc_bundle`` / ``osc_message``), a parser independent of
:mod:`pwb.output.osc`, so the tests cross-check pwb's encoder against it.
:class:`TuioListener` binds a UDP port and feeds the decoder (``pwb listen``, tests).

Events follow TUIO's session semantics, per profile (``2Dobj``, ``2Dcur``, ``2Dblb``,
``p3d``):

- **add**: a session id enters the alive list (TUIO 1.1), or a p3d component appears
  for a new session id (TUIO 2.0), with the values of its ``set`` / ``p3d``;
- **update**: a ``set`` for a known session changes one of its values (the periodic full
  refresh repeats unchanged values: those are not reported);
- **remove**: a session id leaves the alive list (``alive`` / ``/tuio2/alv``);
- **mesh**: pwb's ``/pwb/mesh s_id path`` announcement (:func:`pwb.output.tuio.encode_mesh`).

A frame older than the last one processed is dropped as late (UDP reorders), as TUIO's
reference client (TuioClient.cpp) does: a positive ``fseq`` below the last one of that
profile and source, by at most 100; an equal ``fseq`` and any ``fseq <= 0`` (``-1``: a
split bundle's leading parts; ``0``: senders that do not count frames) are processed.

Datagrams are untrusted: the decoder never hangs, crashes or grows without bound. Before
python-osc sees a bundle its structure is checked (element sizes positive, multiples of 4,
inside the datagram; nesting at most :data:`MAX_NESTING`); any datagram that fails to
parse, or whose arguments have the wrong types (a string where an id belongs), is counted
in :attr:`TuioDecoder.errors` by reason and skipped, and the next one is processed. Known
sessions per profile are capped (:data:`MAX_SESSIONS`), the listener keeps the last
:data:`MAX_EVENTS` events and drains at most :data:`MAX_DRAIN` datagrams a poll.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any
from urllib.parse import unquote

from pythonosc import osc_bundle, osc_message

from pwb.config import TUIO_OUTPUT
from pwb.output import tuio
from pwb.output.transport import bind_udp

log = logging.getLogger(__name__)

#: Field names of each profile's values, after the session id.
FIELDS = {
    "2Dobj": ("class_id", "x", "y", "a", "X", "Y", "A", "m", "r"),
    "2Dcur": ("x", "y", "X", "Y", "m"),
    "2Dblb": ("x", "y", "a", "w", "h", "f", "X", "Y", "A", "m", "r"),
    "p3d": ("tu_id", "c_id", "x", "y", "z", "x_ax", "y_ax", "z_ax", "radius",
            "x_vel", "y_vel", "z_vel", "r_vel", "m_acc", "r_acc"),
}
_PROFILE11 = {tuio.PROFILE_OBJ: "2Dobj", tuio.PROFILE_CUR: "2Dcur", tuio.PROFILE_BLB: "2Dblb"}
LATE_WINDOW = 100
#: Deepest bundle nesting accepted (TUIO senders nest none; python-osc recurses).
MAX_NESTING = 8
#: Most sessions one profile may hold; a flood of new ids beyond is counted, not stored.
MAX_SESSIONS = 4096
#: Events a :class:`TuioListener` keeps (oldest dropped first).
MAX_EVENTS = 100_000
#: Datagrams one :meth:`TuioListener.poll` takes before returning, so a flood cannot
#: keep it from returning (and ``pwb listen --duration`` from ending).
MAX_DRAIN = 2048


class BadDatagram(ValueError):
    """A datagram that is not well-formed OSC / TUIO; ``reason`` is the counter's key."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


def check_structure(dgram: bytes, depth: int = 0) -> None:
    """Refuse a datagram whose bundle structure would mislead a parser (BadDatagram).

    Checks what python-osc trusts: a bundle is ``#bundle``, an 8-byte time tag, then
    elements each an int32 size (> 0, a multiple of 4, inside the datagram) and that many
    bytes; nested bundles at most :data:`MAX_NESTING` deep. A bare message must be a
    multiple of 4 bytes and start with ``/``.
    """
    if depth > MAX_NESTING:
        raise BadDatagram("nesting", f"bundles nested deeper than {MAX_NESTING}")
    n = len(dgram)
    if n == 0 or n % 4:
        raise BadDatagram("size", f"{n} bytes is not a positive multiple of 4")
    if not dgram.startswith(b"#bundle\x00"):
        if dgram[:1] != b"/":
            raise BadDatagram("not-osc", "neither a bundle nor a message (no leading '/')")
        return
    if n < 16:
        raise BadDatagram("size", f"bundle of {n} bytes has no time tag")
    i = 16
    while i < n:
        if i + 4 > n:
            raise BadDatagram("size", f"element size at byte {i} is cut off")
        size = int.from_bytes(dgram[i:i + 4], "big", signed=True)
        i += 4
        if size <= 0 or size % 4 or i + size > n:
            raise BadDatagram("element-size", f"element size {size} at byte {i - 4} of {n}")
        check_structure(dgram[i:i + size], depth + 1)
        i += size


def _int(v) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise BadDatagram("types", f"expected an int32, got {v!r:.40}")
    return v


def _str(v) -> str:
    if not isinstance(v, str):
        raise BadDatagram("types", f"expected a string, got {v!r:.40}")
    return v


def _values(args: list) -> list:
    """A ``set``'s values: numbers only (int32 ids, float32 values)."""
    for v in args:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise BadDatagram("types", f"expected a number, got {v!r:.40}")
    return list(args)


@dataclass(frozen=True)
class TuioEvent:
    """One add / update / remove (or mesh) of one session.

    Attributes
    ----------
    kind : str
        ``"add"``, ``"update"``, ``"remove"`` or ``"mesh"``.
    profile : str
        ``"2Dobj"``, ``"2Dcur"``, ``"2Dblb"``, ``"p3d"`` or ``"mesh"``.
    s_id : int
        Session id.
    values : dict
        The entity's values by TUIO name (:data:`FIELDS`); for remove, the last known.
    frame : int
        ``fseq`` / ``f_id`` of the frame that carried it (0 for mesh).
    source : str
        The sender's ``source`` (TUIO 1.1) or ``/tuio2/frm`` source string.
    """

    kind: str
    profile: str
    s_id: int
    values: dict[str, Any] = field(default_factory=dict)
    frame: int = 0
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; a non-finite float (a sender's NaN) becomes ``None``."""
        d = asdict(self)
        d["values"] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                       for k, v in d["values"].items()}
        return d


class _Session:
    """Known sessions of one profile, and its last frame number per source."""

    def __init__(self) -> None:
        self.known: dict[int, dict[str, Any]] = {}
        self.last_frame: dict[str, int] = {}

    def late(self, frame: int, source: str = "") -> bool:
        """TuioClient.cpp's rule: late if ``0 < frame < last`` and at most 100 behind."""
        if frame <= 0:
            return False
        last = self.last_frame.get(source)
        if last is not None and frame < last and last - frame <= LATE_WINDOW:
            return True
        if len(self.last_frame) < MAX_SESSIONS or source in self.last_frame:
            self.last_frame[source] = frame
        return False


class TuioDecoder:
    """TUIO 1.1 (2Dobj, 2Dcur, 2Dblb), TUIO 2.0 p3d and ``/pwb/mesh`` datagrams to events.

    ``errors`` counts datagrams that could not be used (skipped), ``error_reasons`` counts
    them by reason (``element-size``, ``nesting``, ``not-osc``, ``parse``, ``types``,
    ``sessions``); the first of each reason is logged at warning level, the rest at debug.
    """

    def __init__(self) -> None:
        self._sessions = {p: _Session() for p in FIELDS}
        self.errors = 0
        self.error_reasons: dict[str, int] = {}

    def _bad(self, reason: str, err: Exception) -> list[TuioEvent]:
        self.errors += 1
        first = reason not in self.error_reasons
        self.error_reasons[reason] = self.error_reasons.get(reason, 0) + 1
        log.log(logging.WARNING if first else logging.DEBUG,
                "skipping a bad datagram (%s): %s", reason, err)
        return []

    def feed(self, dgram: bytes) -> list[TuioEvent]:
        """Decode one datagram (an OSC bundle or a bare message) into events; never raises."""
        try:
            check_structure(bytes(dgram))
            if osc_bundle.OscBundle.dgram_is_bundle(dgram):
                msgs = list(_flatten(osc_bundle.OscBundle(dgram)))
            else:
                msgs = [osc_message.OscMessage(dgram)]
        except BadDatagram as e:
            return self._bad(e.reason, e)
        except Exception as e:  # python-osc: ParseError, UnicodeDecodeError, struct.error ...
            return self._bad("parse", e)
        try:
            return self._messages(msgs)
        except BadDatagram as e:
            return self._bad(e.reason, e)
        except (ValueError, TypeError, OverflowError, IndexError) as e:
            return self._bad("types", e)

    def _messages(self, msgs: list) -> list[TuioEvent]:
        events: list[TuioEvent] = []
        frame11: dict[str, dict[str, Any]] = {}
        frame20: dict[str, Any] | None = None
        for m in msgs:
            addr, args = m.address, list(m.params)
            if addr in _PROFILE11 and args:
                f = frame11.setdefault(addr, {"source": "", "alive": None, "sets": {}})
                cmd = args[0]
                if cmd == "source" and len(args) > 1:
                    f["source"] = _str(args[1])
                elif cmd == "alive":
                    f["alive"] = [_int(a) for a in args[1:]]
                elif cmd == "set" and len(args) >= 2:
                    f["sets"][_int(args[1])] = _values(args[2:])
                elif cmd == "fseq" and len(args) > 1:
                    events += self._commit11(_PROFILE11[addr], frame11.pop(addr), _int(args[1]))
            elif addr == tuio.FRM and args:
                frame20 = {"frame": _int(args[0]), "source": _str(args[3]) if len(args) > 3
                           else "", "sets": {}, "alive": None}
            elif addr == tuio.P3D and frame20 is not None and args:
                frame20["sets"][_int(args[0])] = _values(args[1:])
            elif addr == tuio.ALV and frame20 is not None:
                frame20["alive"] = [_int(a) for a in args]
            elif addr == tuio.MESH and len(args) >= 2:
                events.append(TuioEvent("mesh", "mesh", _int(args[0]),
                                        {"path": unquote(_str(args[1]))}))
        if frame20 is not None:
            events += self._commit("p3d", frame20["sets"], frame20["alive"], frame20["frame"],
                                   frame20["source"])
        return events

    def _commit11(self, profile: str, f: dict[str, Any], fseq: int) -> list[TuioEvent]:
        return self._commit(profile, f["sets"], f["alive"], fseq, f["source"])

    def _commit(self, profile: str, sets: dict[int, list], alive: list[int] | None,
                frame: int, source: str) -> list[TuioEvent]:
        """Removals (known, not alive), then adds (a set for an unknown id), then updates."""
        ses = self._sessions[profile]
        if ses.late(frame, source):
            return []
        names = FIELDS[profile]
        out: list[TuioEvent] = []
        if alive is not None:
            for s in [s for s in ses.known if s not in alive]:
                out.append(TuioEvent("remove", profile, s, ses.known.pop(s), frame, source))
        ids = alive if alive is not None else list(sets)
        for s in ids:
            if s in ses.known:
                if s in sets:
                    vals = dict(zip(names, sets[s], strict=False))
                    if vals != ses.known[s]:
                        ses.known[s] = vals
                        out.append(TuioEvent("update", profile, s, vals, frame, source))
            elif s in sets:  # as TUIO's reference client: an add needs the values of a set
                if len(ses.known) >= MAX_SESSIONS:
                    self._bad("sessions", BadDatagram(
                        "sessions", f"{profile}: more than {MAX_SESSIONS} alive sessions"))
                    continue
                vals = dict(zip(names, sets[s], strict=False))
                ses.known[s] = vals
                out.append(TuioEvent("add", profile, s, vals, frame, source))
        return out


def _flatten(b: osc_bundle.OscBundle):
    for c in b:
        if isinstance(c, osc_bundle.OscBundle):
            yield from _flatten(c)
        else:
            yield c


class TuioListener:
    """A TUIO client on a UDP port: receive, decode, collect events.

    Parameters
    ----------
    host : str
        Address to listen on (default 127.0.0.1).
    port : int
        UDP port (default TUIO's 3333; 0 picks a free one, see :attr:`port`).

    Raises
    ------
    pwb.output.transport.TransportError
        The port is in use (the message says how to find who has it).

    Examples
    --------
    Synchronously: ``events = listener.poll(0.5)``. In the background::

        with TuioListener(port=0) as lis:      # lis.port: the port it got
            lis.start()
            ...                                # send to ("127.0.0.1", lis.port)
            lis.wait_for(lambda evs: len(evs) >= 3, timeout=2.0)
        lis.events
    """

    def __init__(self, host: str = TUIO_OUTPUT.host, port: int = TUIO_OUTPUT.port):
        self._sock = bind_udp(host, port)
        self.host, self.port = host, self._sock.getsockname()[1]
        self.decoder = TuioDecoder()
        self.datagrams = 0
        self._events: deque[TuioEvent] = deque(maxlen=MAX_EVENTS)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def events(self) -> list[TuioEvent]:
        """A copy of every event received so far."""
        with self._lock:
            return list(self._events)

    def poll(self, timeout: float) -> list[TuioEvent]:
        """Wait up to ``timeout`` s for datagrams, decode all that have come, return new events."""
        self._sock.settimeout(timeout if timeout > 0 else 0.0)  # 0.0: just drain
        new: list[TuioEvent] = []
        try:
            for _ in range(MAX_DRAIN):
                dgram = self._sock.recv(65535)
                self.datagrams += 1
                new += self.decoder.feed(dgram)
                self._sock.settimeout(0.0)  # drain what is already there, then return
        except (TimeoutError, BlockingIOError):
            pass
        except OSError:
            if not self._stop.is_set():
                raise
        with self._lock:
            self._events.extend(new)
        return new

    def start(self) -> TuioListener:
        """Receive in a background thread until :meth:`stop`."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="tuio-listener", daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            self.poll(0.05)

    def wait_for(self, predicate: Callable[[list[TuioEvent]], bool], timeout: float = 2.0
                 ) -> bool:
        """Until ``predicate(events)`` holds or ``timeout`` s pass; True if it held."""
        end = time.monotonic() + timeout
        while True:
            if predicate(self.events):
                return True
            left = end - time.monotonic()
            if left <= 0:
                return False
            if self._thread is None:
                self.poll(min(left, 0.05))
            else:
                time.sleep(min(left, 0.01))

    def stop(self) -> None:
        """Stop the background thread (if any) and close the socket (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._sock.close()

    def __enter__(self) -> TuioListener:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def format_event(e: TuioEvent) -> str:
    """One console line: ``add    2Dobj  s=3  class_id=1 x=0.500 y=0.250 ...``."""
    vals = " ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in e.values.items())
    return f"{e.kind:<6} {e.profile:<5} s={e.s_id:<4} f={e.frame:<6} {vals}".rstrip()


def listen(host: str, port: int, *, duration: float | None, as_json: bool,
           out: Callable[[str], None]) -> int:
    """``pwb listen``: print events until ``duration`` s pass or Ctrl-C; returns the count.

    Each event goes to ``out`` as a :func:`format_event` line, or with ``as_json`` as one
    JSON object per line (:meth:`TuioEvent.to_dict`; no banner, so the output parses).
    """
    import json

    n = 0
    lis = TuioListener(host, port)
    with lis:
        if not as_json:
            out(f"listening for TUIO on udp {host}:{lis.port}"
                f"{f' for {duration:g} s' if duration else ''} (Ctrl-C to stop)")
        end = None if duration is None else time.monotonic() + duration
        try:
            while end is None or time.monotonic() < end:
                left = 0.2 if end is None else min(0.2, end - time.monotonic())
                for e in lis.poll(max(left, 0.001)):
                    out(json.dumps(e.to_dict(), allow_nan=False) if as_json
                        else format_event(e))
                    n += 1
        except KeyboardInterrupt:
            pass
    dec = lis.decoder
    if dec.errors:
        log.warning("%d of %d datagrams were not usable TUIO and were skipped (%s)",
                    dec.errors, lis.datagrams,
                    ", ".join(f"{k} {v}" for k, v in sorted(dec.error_reasons.items())))
    return n
