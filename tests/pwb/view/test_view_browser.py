"""The page in a real browser: headless Chromium (Debian's) driven by Playwright.

One browser for the module; each test opens its own page. The stream replayed here is
real TUIO: datagrams made by pwb's encoder (``TuioEncoder``, as ``pwb run`` makes them)
sent over UDP on loopback to the server's TUIO port, the way ``pwb view --tuio`` mirrors
any source. What the page holds is read back from its scene graph through the read-only
hook ``window.__pwbState``. (The same page fed by a real ``pwb run`` on the twin:
tests/pwb/live/test_live_view.py.)
"""

from __future__ import annotations

import math
import socket
import time

import cv2
import numpy as np
import pytest
from view_support import CHROMIUM, CHROMIUM_ARGS

from pwb.output.tuio import Pointer3D, TuioBlob, TuioEncoder, TuioObject, encode_mesh
from pwb.view.server import ViewServer

pytestmark = [pytest.mark.browser, pytest.mark.skipif(
    not CHROMIUM.exists(), reason=f"{CHROMIUM} is missing: apt-get install chromium "
                                  "(scripts/setup.sh does, as root)")]


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
    yield b
    b.close()
    pw.stop()


class Page:
    """A page with its console errors collected."""

    def __init__(self, browser, url):
        self.page = browser.new_page(viewport={"width": 900, "height": 600})
        self.errors = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.response = self.page.goto(url)

    def state(self):
        return self.page.evaluate("window.__pwbState")

    def wait(self, js, timeout=10_000):
        """Until ``js`` is true in the page. Polled with ``evaluate`` (the DevTools
        protocol), which the page's Content-Security-Policy allows, unlike
        ``wait_for_function``'s in-page eval."""
        end = time.monotonic() + timeout / 1e3
        while not self.page.evaluate(js):
            assert time.monotonic() < end, f"timed out waiting for {js}"
            time.sleep(0.05)

    def close(self):
        self.page.close()


def angle_deg(u, v):
    u, v = np.asarray(u, float), np.asarray(v, float)
    return math.degrees(math.acos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))


def test_page_loads_without_errors(browser, hello):
    with ViewServer(hello, port=0) as srv:
        p = Page(browser, srv.url)
        p.wait("window.__pwbState.connected && window.__pwbState.view === 'user'")
        p.page.click("text=From above")
        p.wait("window.__pwbState.view === 'above'")
        st = p.state()
        assert st["camera"][2] > 1.5 and "connected" in st["status"]
        assert st["desk"] == {"width": 1.6, "depth": 1.2, "z": 0.0}
        from playwright.sync_api import Error

        with pytest.raises(Error, match="read only"):       # the hook is read-only
            p.page.evaluate("'use strict'; window.__pwbState.mode = 'capture'")
        p.close()
        assert p.errors == [] and st["errors"] == []


@pytest.fixture(scope="module")
def replayed(browser, rig, hello, mesh_file):
    """A stream replayed into the page: two objects placed and moved, the cone's mesh
    announced, a blob, the user pointing; then everything held still past a full refresh."""
    srv = ViewServer(hello, port=0).start()
    port = srv.listen_tuio("127.0.0.1", 0)
    p = Page(browser, srv.url)
    p.wait("window.__pwbState.connected")
    enc = TuioEncoder.from_rig(rig)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    n = 70
    for i in range(n):
        k = min(i, 30) / 30          # move for a second, then hold still
        cone = TuioObject(3, 0, 0.25 + 0.05 * k, -0.20 + 0.05 * k, 0.0)
        block = TuioObject(5, 1, -0.30 + 0.1234 * k, 0.10 - 0.0321 * k, 0.2 + 0.9 * k)
        ptr = Pointer3D(1, (0.15, -0.45, 0.25), (-0.05 + 0.1 * k, 0.65, -0.25 - 0.1 * k))
        blob = TuioBlob(7, -0.5, -0.3, 0.2, 0.12, 0.06, 0.0072)
        for dg in enc.update(i / 30, objects=[cone, block], blobs=[blob], pointers=[ptr]):
            tx.sendto(dg, ("127.0.0.1", port))
        if i == 0:  # reconstructed where the cone stood first
            tx.sendto(encode_mesh(3, str(mesh_file)), ("127.0.0.1", port))
        time.sleep(1 / 30)
    tx.close()
    p.wait("Object.values(window.__pwbState.meshes).some(m => m.status === 'loaded')")
    time.sleep(0.3)
    yield {"page": p, "server": srv, "objects": [cone, block], "pointer": ptr}
    p.close()
    srv.close()


def test_replayed_stream_is_mirrored(replayed):
    p = replayed["page"]
    st = p.state()
    got = {o["id"]: o for o in st["objects"]}
    assert sorted(got) == [3, 5]
    for o in replayed["objects"]:
        g = got[o.s_id]
        assert math.hypot(g["x"] - o.x_m, g["y"] - o.y_m) < 1e-3        # within 1 mm
        assert abs(g["a"] - o.angle_rad) < math.radians(0.1)
    assert got[3]["label"] == "cone #3" and got[5]["label"] == "l_block #5"
    (ray,) = st["pointers"]
    assert angle_deg(ray["dir"], replayed["pointer"].direction) < 0.1
    assert np.allclose(ray["tip"], replayed["pointer"].tip_m, atol=1e-3)
    assert ray["hit"][2] == pytest.approx(0.0, abs=1e-9)                  # ends on the glass
    (blob,) = st["blobs"]
    assert (blob["w"], blob["h"]) == pytest.approx((0.12, 0.06), abs=1e-6)
    assert st["mode"] == "gesture" and "inferred" in st["modeText"]
    assert p.errors == [] and st["errors"] == []


def test_announced_mesh_appears_and_follows_its_object(replayed):
    st = replayed["page"].state()
    m = st["meshes"]["3"]
    assert m["status"] == "loaded" and m["visible"] and m["triangles"] == 12
    # the cube stood centred on the cone when announced; the cone moved by (5, 5) cm since
    assert np.allclose(m["centre"], [0.30, -0.15, 0.03], atol=1e-3)
    cone = next(o for o in st["objects"] if o["id"] == 3)
    assert cone["mesh"] == "loaded" and not cone["footprint"]   # the mesh replaces it


def test_screenshot_shows_the_red_ray(replayed, tmp_path):
    png = replayed["page"].page.screenshot(path=tmp_path / "view.png")
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    b, g, r = (img[..., i].astype(int) for i in range(3))
    red = (r > 200) & (g < 70) & (b < 70)
    red[-60:] = False                 # the legend's red swatch is not the ray
    ys, xs = np.nonzero(red)
    assert red.sum() > 150, f"only {red.sum()} red pixels ({tmp_path / 'view.png'})"
    assert math.hypot(np.ptp(xs), np.ptp(ys)) > 40     # a ray, not only the fingertip
    mesh_blue = (b > 170) & (r < 170) & (g > 120)
    assert mesh_blue.sum() > 100


def test_a_late_browser_converges(browser, replayed):
    late = Page(browser, replayed["server"].url)
    late.wait("window.__pwbState.seq > 0 && Object.values(window.__pwbState.meshes)"
              ".some(m => m.status === 'loaded')")
    a, b = replayed["page"].state(), late.state()
    key = lambda s: sorted((o["id"], round(o["x"], 9), round(o["y"], 9)) for o in s["objects"])  # noqa: E731
    assert key(a) == key(b) and a["seq"] == b["seq"]
    assert b["pointers"] == a["pointers"]
    late.close()
    assert late.errors == []


def test_wrong_token_is_refused(browser, hello):
    with ViewServer(hello, host="0.0.0.0", port=0) as srv:
        p = Page(browser, f"http://127.0.0.1:{srv.port}/?token=wrong")
        assert p.response.status == 403
        p.close()
        p = Page(browser, f"http://127.0.0.1:{srv.port}/?token={srv.token}")
        p.wait("window.__pwbState.connected")
        p.close()
        assert p.errors == []


def test_reconnects_after_the_server_restarts(browser, hello):
    srv = ViewServer(hello, port=0).start()
    port = srv.port
    p = Page(browser, srv.url)
    p.wait("window.__pwbState.connected")
    srv.close()                                        # `pwb run` ends ...
    p.wait("!window.__pwbState.connected && window.__pwbState.connection === 'reconnecting'")
    with ViewServer(hello, port=port) as again:        # ... and starts again
        p.wait("window.__pwbState.connected", timeout=15_000)
        again.live_feed().frame(0.5, "object", {"objects": [TuioObject(4, 1, 0.1, 0.1, 0.0)]})
        p.wait("window.__pwbState.objects.length === 1 && window.__pwbState.mode === 'object'")
    p.close()
