"""UDP transport of the encoded datagrams to TUIO clients: thin, and never fatal to the loop.

:class:`UdpTransport` sends every datagram to every target. A client that is not running
must not stop the pipeline: nothing it does raises into the loop; failures are counted per
target (:class:`TargetStats`) and logged at most once per ``error_log_interval_s``.

Each target has its own *connected* UDP socket. On Linux (and macOS) the ICMP "port
unreachable" a datagram to a closed port provokes is then reported, as
``ConnectionRefusedError``, on the next send to that target; the transport counts it as
``refused`` (so ``pwb run`` can say "nobody listens at 127.0.0.1:3333") and sends the
datagram again once, since the error belonged to an earlier one. An unconnected socket
would hide the refusals instead, and a shared connected one would let one dead client's
error fall on another's send.

:func:`bind_udp` opens the listening side (``pwb listen``, tests) and turns "address in
use" into an error that names the fix.
"""

from __future__ import annotations

import errno
import logging
import socket
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from pwb.config import TUIO_OUTPUT
from pwb.errors import PwbError

log = logging.getLogger(__name__)

#: UDP's payload limit over IPv4: 65535 - 8 (UDP header) - 20 (IP header).
MAX_UDP_PAYLOAD = 65507
#: Largest datagram that crosses an Ethernet (MTU 1500) without IP fragmentation.
ETHERNET_PAYLOAD = 1472


class TransportError(PwbError, OSError):
    """A socket cannot be opened (port in use, unknown host) or a datagram is unsendable."""


@dataclass
class TargetStats:
    """Per-target counters: datagrams sent, refused (nobody listening), other errors."""

    sent: int = 0
    refused: int = 0
    errors: int = 0
    last_error: str = ""


def parse_target(text: str, *, default_port: int = TUIO_OUTPUT.port) -> tuple[str, int]:
    """``"host:port"``, ``"host"``, ``":port"``, ``"[v6]:port"`` or a bare IPv6 -> ``(host, port)``.

    >>> parse_target("127.0.0.1:3334")
    ('127.0.0.1', 3334)
    >>> parse_target("localhost")
    ('localhost', 3333)
    >>> parse_target("[::1]:3335")
    ('::1', 3335)
    >>> parse_target("::1")
    ('::1', 3333)
    """
    text = str(text).strip()
    if text.startswith("["):
        host, sep, rest = text[1:].partition("]")
        if not sep or (rest and not rest.startswith(":")):
            raise TransportError(f"target {text!r}: write an IPv6 target as [address]:port, "
                                 "e.g. [::1]:3333")
        port = rest[1:] if rest else str(default_port)
        sep = ":"
    elif text.count(":") > 1:  # a bare IPv6 address: no port
        host, sep, port = text, ":", str(default_port)
    else:
        host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, str(default_port)
    try:
        p = int(port)
    except ValueError:
        raise TransportError(f"target {text!r}: port {port!r} is not a number; "
                             "write host:port, e.g. 127.0.0.1:3333") from None
    if not 0 < p < 65536:
        raise TransportError(f"target {text!r}: port {p} is outside 1..65535")
    return host or "127.0.0.1", p


def is_loopback(host: str) -> bool:
    """True when ``host`` names this machine (127.0.0.0/8, ::1, ``localhost``)."""
    import ipaddress

    if host in ("localhost", "localhost.localdomain", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host.split("%")[0]).is_loopback
    except ValueError:
        return False


def datagram_limit(targets: Iterable[tuple[str, int]]) -> int:
    """The default datagram limit for these targets (bytes).

    :data:`MAX_UDP_PAYLOAD` when every target is on this machine (no MTU on loopback),
    else :data:`ETHERNET_PAYLOAD` (1500-byte Ethernet MTU less the IP and UDP headers, so no
    datagram is fragmented: reacTIVision's default for remote clients).
    """
    return (MAX_UDP_PAYLOAD if all(is_loopback(h) for h, _ in targets)
            else ETHERNET_PAYLOAD)


class UdpTransport:
    """Send datagrams over UDP to several clients.

    Parameters
    ----------
    targets : sequence of (host, port) or "host:port"
        Where clients listen (default: TUIO's 127.0.0.1:3333).
    error_log_interval_s : float
        A failing target is logged at most once per this many seconds.
    clock : callable
        Monotonic clock for the log rate limit (tests replace it).

    Examples
    --------
    ``with UdpTransport(["127.0.0.1:3333"]) as tx: tx.send(encoder.update(t, objects=objs))``
    """

    def __init__(self, targets: Sequence[tuple[str, int] | str] = (
                 (TUIO_OUTPUT.host, TUIO_OUTPUT.port),), *,
                 error_log_interval_s: float = TUIO_OUTPUT.error_log_interval_s,
                 clock: Callable[[], float] = time.monotonic):
        self.targets = [parse_target(t) if isinstance(t, str) else (str(t[0]), int(t[1]))
                        for t in targets]
        if not self.targets:
            raise TransportError("no targets to send to; give at least one host:port")
        self.stats = {t: TargetStats() for t in self.targets}
        #: Largest datagram the encoder should make for these targets (bytes).
        self.max_datagram_bytes = datagram_limit(self.targets)
        self._interval, self._clock = error_log_interval_s, clock
        self._last_log: dict[tuple[str, int], float] = {}
        self._socks: dict[tuple[str, int], socket.socket] = {}
        try:
            for t in self.targets:
                self._socks[t] = self._open(t)
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _open(target: tuple[str, int]) -> socket.socket:
        host, port = target
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except socket.gaierror as e:
            raise TransportError(f"cannot resolve target host {host!r} ({e}); give an IP "
                                 "address such as 127.0.0.1 or a name this machine knows") from e
        family, _, _, _, addr = infos[0]
        s = socket.socket(family, socket.SOCK_DGRAM)
        s.setblocking(False)
        if host.endswith(".255") or host == "255.255.255.255":
            s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        try:
            s.connect(addr)  # UDP connect only fixes the destination; nothing is sent
        except OSError as e:
            s.close()
            raise TransportError(f"cannot address {host}:{port} ({e}); check the target "
                                 "address and that this machine has a route to it") from e
        return s

    def send(self, datagrams: Iterable[bytes]) -> int:
        """Send each datagram to every target; never raises for a failing client.

        Returns
        -------
        int
            Number of (datagram, target) deliveries handed to the network.

        Raises
        ------
        TransportError
            A datagram over :data:`MAX_UDP_PAYLOAD` bytes: a bug of its encoder (the TUIO
            encoder splits its bundles below ``TuioOutput.max_datagram_bytes``).
        """
        ok = 0
        for dg in datagrams:
            if len(dg) > MAX_UDP_PAYLOAD:
                raise TransportError(
                    f"a datagram of {len(dg)} bytes exceeds UDP's {MAX_UDP_PAYLOAD}-byte "
                    "limit; encode with TuioEncoder, which splits bundles at "
                    "TuioOutput.max_datagram_bytes")
            for t, s in self._socks.items():
                ok += self._send_one(t, s, dg)
        return ok

    def _send_one(self, target: tuple[str, int], s: socket.socket, dg: bytes) -> int:
        st = self.stats[target]
        for attempt in (0, 1):
            try:
                s.send(dg)
                st.sent += 1
                return 1
            except ConnectionRefusedError:
                # an ICMP port unreachable for an earlier datagram: nobody listens (yet)
                st.refused += 1
                st.last_error = "refused (no client listening)"
                if attempt == 0:
                    self._log_failure(target)
                    continue
            except BlockingIOError:
                st.errors += 1
                st.last_error = "socket buffer full (datagram dropped)"
            except OSError as e:
                st.errors += 1
                st.last_error = f"{e.strerror or e}"
            break
        self._log_failure(target)
        return 0

    def _log_failure(self, target: tuple[str, int]) -> None:
        now = self._clock()
        last = self._last_log.get(target)
        if last is not None and now - last < self._interval:
            return
        self._last_log[target] = now
        st = self.stats[target]
        log.warning("TUIO client %s:%d: %s; still sending (%d sent, %d refused, %d errors)",
                    target[0], target[1], st.last_error, st.sent, st.refused, st.errors)

    def close(self) -> None:
        """Close every socket (idempotent)."""
        for s in self._socks.values():
            s.close()
        self._socks.clear()

    def __enter__(self) -> UdpTransport:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bind_udp(host: str = TUIO_OUTPUT.host, port: int = TUIO_OUTPUT.port) -> socket.socket:
    """A UDP socket bound to ``host:port`` (port 0: an ephemeral one), for a listener.

    No ``SO_REUSEADDR``: on Linux it would let a second listener bind the same port and
    silently take half the datagrams.

    Raises
    ------
    TransportError
        The port is in use, or ``host`` is not an address of this machine; the message
        says what to do.
    """
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM,
                                   flags=socket.AI_PASSIVE)
    except socket.gaierror as e:
        raise TransportError(f"cannot resolve listen host {host!r} ({e}); use an address "
                             "of this machine such as 127.0.0.1 or 0.0.0.0") from e
    family, _, _, _, addr = infos[0]
    s = socket.socket(family, socket.SOCK_DGRAM)
    try:
        s.bind(addr)
    except OSError as e:
        s.close()
        if e.errno == errno.EADDRINUSE:
            raise TransportError(
                f"UDP port {port} on {host} is already in use (another TUIO client or "
                f"`pwb listen` has it). Stop that program (`ss -ulpn 'sport = :{port}'` "
                "shows which), or listen on another port with --port and send there") from e
        if e.errno == errno.EADDRNOTAVAIL:
            raise TransportError(f"{host} is not an address of this machine; listen on "
                                 "127.0.0.1 (this machine only) or 0.0.0.0 (all)") from e
        raise TransportError(f"cannot listen on UDP {host}:{port}: {e}") from e
    return s
