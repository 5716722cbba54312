"""Who may see the view, and which files it serves: pure checks for :mod:`pwb.view.server`.

- the address: :func:`is_loopback` (127.0.0.0/8, ::1, localhost), :func:`parse_hostport`;
- the token (:func:`token_ok`): in the query (``?token=``) or the ``pwb_view`` cookie the
  first page load sets, compared in constant time;
- on a loopback address the ``Host`` header must name loopback (:func:`host_ok`: no DNS
  rebinding); a WebSocket's ``Origin``, when sent, must be the server itself
  (:func:`origin_ok`: no other site's page reads the desk);
- the files: :func:`static_table`, the only paths served, made once from the package's
  ``static/`` folder (a request for any other path, ``..`` included, matches nothing);
  :func:`check_three` says how to install three.js when it is missing;
  :func:`content_security_policy` keeps the page to this server's scripts.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import ipaddress
import re
from http.cookies import CookieError, SimpleCookie
from pathlib import Path
from urllib.parse import urlsplit

from pwb.errors import PwbError

STATIC = Path(__file__).resolve().parent / "static"
#: three.js, installed by scripts/setup.sh from the npm registry at this version.
THREE_VERSION = "0.187.0"
THREE_DIR = STATIC / "vendor" / "three"
DEFAULT_PORT = 8333
COOKIE = "pwb_view"
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".json": "application/json",
                 ".png": "image/png", ".svg": "image/svg+xml", ".txt": "text/plain",
                 ".glb": "model/gltf-binary", "": "text/plain; charset=utf-8"}


class ViewError(PwbError, OSError):
    """The viewer cannot start: port in use, bad address, three.js not installed."""


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_hostport(text: str, *, default_port: int = DEFAULT_PORT) -> tuple[str, int]:
    """``"HOST:PORT"``, ``"HOST"`` or ``":PORT"`` -> ``(host, port)``; port 0: a free one.

    >>> parse_hostport("0.0.0.0:8080")
    ('0.0.0.0', 8080)
    >>> parse_hostport(":9000")
    ('127.0.0.1', 9000)
    """
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, str(default_port)
    try:
        p = int(port)
    except ValueError:
        raise ViewError(f"view address {text!r}: port {port!r} is not a number; write "
                        "HOST:PORT, e.g. 127.0.0.1:8333") from None
    if not 0 <= p < 65536:
        raise ViewError(f"view address {text!r}: port {p} is outside 0..65535")
    return host.strip("[]") or "127.0.0.1", p


def static_table(root: Path = STATIC) -> dict[str, Path]:
    """URL path -> file for every file under ``root`` (hidden files left out)."""
    table = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if p.is_file() and not any(part.startswith(".") for part in rel.parts):
            table["/static/" + rel.as_posix()] = p
    return table


def check_three(root: Path = THREE_DIR) -> None:
    """ViewError naming the fix when three.js is not installed beside the page."""
    need = [root / "build" / "three.module.js", root / "build" / "three.core.js",
            root / "examples" / "jsm" / "controls" / "OrbitControls.js",
            root / "examples" / "jsm" / "loaders" / "GLTFLoader.js"]
    missing = [str(p) for p in need if not p.is_file()]
    if missing:
        raise ViewError(f"three.js is not installed ({missing[0]} is missing); run "
                        f"`bash scripts/setup.sh`, which fetches three@{THREE_VERSION} from "
                        "the npm registry into pwb/view/static/vendor/three")


def token_ok(headers, query: dict[str, list[str]], token: str | None) -> tuple[bool, bool]:
    """(the request may pass, the token came in the query: set the cookie).

    ``headers``: the request's (``.get(name, default)``); ``query``: ``parse_qs`` of its
    query string; ``token``: the one required, None for none.
    """
    if token is None:
        return True, False
    given = query.get("token", [None])[0]
    if given is not None:
        return hmac.compare_digest(given.encode(), token.encode()), True
    cookie = SimpleCookie()
    try:
        cookie.load(headers.get("Cookie", ""))
    except CookieError:
        return False, False
    c = cookie.get(COOKIE)
    return c is not None and hmac.compare_digest(c.value.encode(), token.encode()), False


def host_ok(headers) -> bool:
    """The ``Host`` header names a loopback host (for a server bound to loopback)."""
    host = headers.get("Host", "")
    if host.startswith("["):
        name = host[1:].split("]")[0]
    else:
        name = host.rsplit(":", 1)[0] if host.count(":") == 1 else host
    return is_loopback(name)


def origin_ok(headers) -> bool:
    """No ``Origin`` (not a browser), or one naming the host the request was sent to."""
    origin = headers.get("Origin")
    return origin is None or urlsplit(origin).netloc == headers.get("Host", "")


def content_security_policy(page: bytes) -> str:
    """The page's Content-Security-Policy: scripts only from this server (and the page's
    own import map, by its hash), connections only back to it, no frames, no plugins."""
    m = re.search(rb'<script type="importmap">(.*?)</script>', page, re.S)
    extra = ""
    if m:
        digest = base64.b64encode(hashlib.sha256(m.group(1)).digest()).decode()
        extra = f" 'sha256-{digest}'"
    return (f"default-src 'self'; script-src 'self'{extra}; style-src 'self'; "
            "img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; "
            "frame-ancestors 'none'")
