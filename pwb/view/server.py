"""The viewer's server: the page, its files, the meshes and the live feed on one port.

:class:`ViewServer` runs an asyncio event loop in a background thread with a `websockets
<https://websockets.readthedocs.io>`_ server on it: plain HTTP ``GET`` for the page
(``/``), its files (``/static/...``), the meshes (``/mesh/ID.glb``), ``/health`` and
``/state`` (the last snapshot as JSON), and the WebSocket ``/ws`` that carries the
messages of :mod:`pwb.view.protocol`: ``hello`` then the last ``frame`` to every new
browser (a late browser sees the desk at once), then each new frame.

Fed from the live loop through :class:`LiveFeed` (``pwb run --view``: the loop's thread
only hands the frame's results over, :meth:`ViewServer.submit`, a few microseconds; the
snapshot is built and sent on the server's thread) or by TUIO datagrams on a UDP port
(:meth:`ViewServer.listen_tuio`, ``pwb view --tuio PORT``).

Safe by default:

- binds 127.0.0.1; on a loopback address the ``Host`` header must name it (a web page
  elsewhere cannot reach the view through DNS rebinding), and a WebSocket's ``Origin``,
  when sent, must be this server (no other site's page can read the desk);
- any other address (``--host 0.0.0.0``) needs a token: generated when none is given and
  shown in the URL (``?token=...``); the page, its files, the socket and the meshes all
  need it (in the query, or the ``pwb_view`` cookie the page's first load sets: HttpOnly,
  SameSite=Strict); a wrong or missing one gets 403;
- read-only: the server reads nothing from a browser; a browser that sends a message is
  disconnected (code 1008), and one message is at most :data:`MAX_CLIENT_MESSAGE` bytes;
- at most ``max_connections`` browsers at once (503 beyond); a slow browser gets the
  latest snapshot, not a backlog (one pending message per browser);
- files are served only from a table made at start-up of the files in ``static/``: a
  request for any other path, ``..`` included, is 404; meshes only by object id, from
  memory (:meth:`pwb.view.state.DeskState.add_mesh`).
"""

from __future__ import annotations

import asyncio
import http
import json
import logging
import secrets
import socket
import threading
import time
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from pwb.errors import PwbError
from pwb.view import protocol
from pwb.view.access import (
    CONTENT_TYPES,
    COOKIE,
    DEFAULT_PORT,
    STATIC,
    THREE_DIR,
    THREE_VERSION,
    ViewError,
    check_three,
    content_security_policy,
    host_ok,
    is_loopback,
    origin_ok,
    parse_hostport,
    static_table,
    token_ok,
)
from pwb.view.state import DeskState, TuioFeed

__all__ = ["THREE_DIR", "THREE_VERSION", "LiveFeed", "ViewError", "ViewServer", "check_three",
           "open_view", "parse_hostport"]

log = logging.getLogger(__name__)

MAX_CLIENT_MESSAGE = 1024
DEFAULT_MAX_CONNECTIONS = 16


class _Client:
    """One browser: its socket and the one message waiting to go to it."""

    def __init__(self, ws):
        self.ws = ws
        self.pending: str | None = None
        self.ready = asyncio.Event()
        self.sent = 0

    def offer(self, text: str) -> None:
        self.pending = text  # a newer snapshot replaces one not yet sent
        self.ready.set()

    async def run(self) -> None:
        while True:
            await self.ready.wait()
            self.ready.clear()
            text, self.pending = self.pending, None
            if text is not None:
                await self.ws.send(text)
                self.sent += 1


class ViewServer:
    """The page and the live feed over HTTP and WebSocket, in a background thread.

    Parameters
    ----------
    hello : dict
        The ``hello`` message (:func:`pwb.view.protocol.hello`).
    host : str
        Address to bind (default 127.0.0.1, this machine only).
    port : int
        TCP port (0: a free one; :attr:`port` tells which).
    token : str, optional
        Required from every browser; default: none on a loopback address, a random one
        otherwise.
    max_connections : int
        Browsers served at once.

    Examples
    --------
    ::

        with ViewServer(protocol.hello(rig, library), port=0) as srv:
            srv.listen_tuio("127.0.0.1", 3333)      # or: feed = srv.live_feed()
            print(srv.url)
    """

    def __init__(self, hello: dict[str, Any], *, host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT, token: str | None = None,
                 max_connections: int = DEFAULT_MAX_CONNECTIONS, static_dir: Path = STATIC):
        if max_connections < 1:
            raise ViewError(f"max_connections must be at least 1, got {max_connections}")
        check_three(static_dir / "vendor" / "three")
        self.host, self.port = host, int(port)
        self.loopback = is_loopback(host)
        self.token = token if token else (None if self.loopback else secrets.token_urlsafe(16))
        self.max_connections = int(max_connections)
        self.files = static_table(static_dir)
        self.state = DeskState(hello)
        self.hello_text = protocol.encode(hello)
        self.stats = {"messages": 0, "refused": 0, "connections": 0, "datagrams": 0}
        self._clients: set[_Client] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stop: asyncio.Future | None = None
        self._udp: list[socket.socket] = []
        self._last_text: str | None = None

    # -- life cycle ---------------------------------------------------------------------
    def start(self) -> ViewServer:
        """Bind and serve in a background thread; ViewError when the port cannot be had."""
        self._thread = threading.Thread(target=self._main, name="pwb-view", daemon=True)
        self._thread.start()
        self._ready.wait(timeout=15.0)
        if self._error is not None:
            self._thread.join(timeout=5.0)
            raise self._error
        if not self._ready.is_set():
            raise ViewError("the viewer's server did not start within 15 s")
        return self

    def _main(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as e:  # reported to start(); after start, logged
            if not self._ready.is_set():
                self._error = e if isinstance(e, PwbError) else ViewError(
                    f"cannot serve the view on {self.host}:{self.port}: {e}")
                self._ready.set()
            else:
                log.exception("viewer server stopped")

    async def _serve(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stop = self._loop.create_future()
        try:
            server = await serve(self._handler, self.host, self.port,
                                 process_request=self._process_request,
                                 max_size=MAX_CLIENT_MESSAGE, max_queue=4, compression=None,
                                 server_header="pwb-view", ping_interval=10, ping_timeout=20)
        except OSError as e:
            raise ViewError(f"cannot listen on {self.host}:{self.port} ({e.strerror or e}); "
                            "the port may be in use (`ss -ltnp 'sport = :"
                            f"{self.port}'` shows who has it): choose another with --port "
                            "(or HOST:PORT)") from e
        self.port = server.sockets[0].getsockname()[1]
        self._ready.set()
        async with server:
            await self._stop
            for c in list(self._clients):  # the last snapshot first, then "going away"
                try:
                    if c.pending is not None:
                        await asyncio.wait_for(c.ws.send(c.pending), 1.0)
                    await asyncio.wait_for(c.ws.close(1001, "pwb view is shutting down"), 2.0)
                except Exception as e:
                    log.debug("closing a browser connection: %s", e)
        for s in self._udp:
            self._loop.remove_reader(s)
            s.close()

    def close(self) -> None:
        """Stop serving (browsers see 1001 "going away" and try to reconnect); idempotent."""
        if self._loop is not None and self._stop is not None and not self._loop.is_closed():
            try:
                self._loop.call_soon_threadsafe(
                    lambda: self._stop.done() or self._stop.set_result(None))
            except RuntimeError:
                pass
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None

    def __enter__(self) -> ViewServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def url(self) -> str:
        """The address to open in a browser (the token included when there is one)."""
        host = self.host
        if host in ("0.0.0.0", "::"):
            host = socket.gethostname()
        elif ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    # -- feeding ------------------------------------------------------------------------
    def submit(self, fn, *args) -> None:
        """From any thread: run ``fn(*args)`` on the server's thread, then send a snapshot.

        ``fn`` changes :attr:`state`; this returns at once (the caller's loop never waits
        for browsers).
        """
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self._apply, fn, args)
        except RuntimeError:  # the loop closed meanwhile
            pass

    def _apply(self, fn, args) -> None:
        try:
            fn(*args)
        except Exception:
            log.exception("viewer: a feed update failed (skipped)")
            return
        self._broadcast()

    def _broadcast(self) -> None:
        text = protocol.encode(self.state.snapshot())
        self._last_text = text
        for c in self._clients:
            c.offer(text)
        self.stats["messages"] += 1

    def live_feed(self) -> LiveFeed:
        """The hook the live loop calls (:class:`LiveFeed`)."""
        return LiveFeed(self)

    def listen_tuio(self, host: str = "127.0.0.1", port: int = 3333) -> int:
        """Also mirror TUIO datagrams received on UDP ``host:port``; returns the port bound.

        Raises
        ------
        pwb.output.transport.TransportError
            The port is in use (the message says how to find who has it).
        """
        from pwb.output.transport import bind_udp

        if self._loop is None:
            raise ViewError("listen_tuio needs a started server; call start() first")
        sock = bind_udp(host, port)
        sock.setblocking(False)
        feed = TuioFeed(self.state)
        done = threading.Event()

        def add():
            self._udp.append(sock)
            self._loop.add_reader(sock, self._on_udp, sock, feed)
            done.set()

        self._loop.call_soon_threadsafe(add)
        done.wait(timeout=5.0)
        return sock.getsockname()[1]

    def _on_udp(self, sock: socket.socket, feed: TuioFeed) -> None:
        """Every datagram waiting, decoded; then one snapshot (one TUIO frame's bundles
        usually arrive together)."""
        n = 0
        while True:
            try:
                dgram = sock.recv(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as e:
                log.debug("TUIO socket: %s", e)
                break
            n += 1
            feed.feed(dgram, time.time())
        if n:
            self.stats["datagrams"] += n
            self._broadcast()

    # -- HTTP ---------------------------------------------------------------------------
    def _respond(self, connection, status: int, body: bytes, ctype: str,
                 extra: list[tuple[str, str]] = ()):
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        st = http.HTTPStatus(status)
        headers = Headers([("Content-Type", ctype), ("Content-Length", str(len(body))),
                           ("Cache-Control", "no-store"), ("X-Content-Type-Options", "nosniff"),
                           ("Referrer-Policy", "no-referrer"), ("X-Frame-Options", "DENY"),
                           ("Connection", "close"), *extra])
        return Response(st.value, st.phrase, headers, body)

    def _text(self, connection, status: int, text: str):
        return self._respond(connection, status, (text + "\n").encode(),
                             "text/plain; charset=utf-8")

    def _process_request(self, connection, request):
        parts = urlsplit(request.path)
        path, query = parts.path, parse_qs(parts.query)
        if self.loopback and not host_ok(request.headers):
            self.stats["refused"] += 1
            return self._text(connection, 403, "this view answers only on 127.0.0.1 or "
                              "localhost; serve it with --host 0.0.0.0 (and a token) for others")
        ok, from_query = token_ok(request.headers, query, self.token)
        if not ok:
            self.stats["refused"] += 1
            return self._text(connection, 403, "wrong or missing token: open the URL that "
                              "`pwb view` (or `pwb run --view`) printed; it ends in ?token=...")
        extra = []
        if from_query:
            extra.append(("Set-Cookie", f"{COOKIE}={self.token}; HttpOnly; SameSite=Strict; "
                                        "Path=/"))
        if path == "/ws":
            if not origin_ok(request.headers):
                self.stats["refused"] += 1
                return self._text(connection, 403, "a WebSocket from another site "
                                  f"({request.headers.get('Origin')}) is refused; open the "
                                  "page from this server")
            if len(self._clients) >= self.max_connections:
                self.stats["refused"] += 1
                return self._text(connection, 503, f"{self.max_connections} browsers are "
                                  "watching already; try again later")
            return None  # the WebSocket handshake goes on
        if path in ("/", "/index.html"):
            path = "/static/index.html"
        if path in self.files:
            f = self.files[path]
            body = f.read_bytes()
            if f.suffix == ".html":
                extra.append(("Content-Security-Policy", content_security_policy(body)))
            return self._respond(connection, 200, body,
                                 CONTENT_TYPES.get(f.suffix, CONTENT_TYPES[""]), extra)
        if path.startswith("/mesh/") and path.endswith(".glb"):
            sid = path[len("/mesh/"):-len(".glb")]
            data = self.state.mesh_bytes.get(int(sid)) if sid.isdigit() else None
            if data is not None:
                return self._respond(connection, 200, data, CONTENT_TYPES[".glb"], extra)
            return self._text(connection, 404, f"no mesh for object {sid}")
        if path == "/health":
            body = json.dumps({"ok": True, "seq": self.state.seq,
                               "browsers": len(self._clients)}).encode()
            return self._respond(connection, 200, body, "application/json", extra)
        if path == "/state":
            body = (self._last_text or "null").encode()
            return self._respond(connection, 200, body, "application/json", extra)
        return self._text(connection, 404, f"{path}: not found (this server has the page at /, "
                          "its files under /static/, meshes under /mesh/)")

    # -- WebSocket ----------------------------------------------------------------------
    async def _handler(self, ws) -> None:
        client = _Client(ws)
        self._clients.add(client)
        self.stats["connections"] += 1
        sender = None
        try:
            await ws.send(self.hello_text)
            if self._last_text is not None:
                client.offer(self._last_text)
            sender = asyncio.create_task(client.run())
            async for _ in ws:
                await ws.close(1008, "this view is read-only: the page sends nothing")
                break
            await ws.wait_closed()
        except Exception as e:  # a browser going away is routine
            log.debug("browser connection ended: %s", e)
        finally:
            self._clients.discard(client)
            if sender is not None:
                sender.cancel()

    @property
    def browsers(self) -> int:
        """Browsers connected now."""
        return len(self._clients)


class LiveFeed:
    """The live loop's hook (``Workbench(view=...)``): hands each frame to the server.

    Called on the loop's thread; builds nothing and waits for nothing there.
    """

    def __init__(self, server: ViewServer):
        self.server = server

    def frame(self, t: float, mode: str, tuio: dict | None, latency_ms: float = 0.0) -> None:
        """One frame's results (``tuio``: the lists the loop gave its encoder; None during
        a capture), ``latency_ms`` after its frame was read."""
        wall = time.time() - latency_ms / 1e3
        self.server.submit(self.server.state.apply_live, t, mode, tuio, wall)

    def mesh(self, s_id: int, path: str | Path) -> None:
        """A reconstructed mesh (binary glTF) of object ``s_id`` was written to ``path``."""
        self.server.submit(self.server.state.add_mesh, s_id, path)


def open_view(address: str, *, rig, calibration: Path | None = None, source: str = "",
              token: str | None = None, max_connections: int = DEFAULT_MAX_CONNECTIONS
              ) -> ViewServer:
    """A started server for ``HOST:PORT``, with the rig's desk and the calibration folder's
    object library (its footprints and class names; none when the folder has none)."""
    from pwb.tracking.library import ObjectLibrary

    library = None
    if calibration is not None and (Path(calibration) / "objects.json").is_file():
        library = ObjectLibrary.load(Path(calibration) / "objects.json")
    host, port = parse_hostport(address)
    srv = ViewServer(protocol.hello(rig, library, source=source), host=host, port=port,
                     token=token, max_connections=max_connections)
    return srv.start()
