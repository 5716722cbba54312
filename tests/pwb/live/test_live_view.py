"""End to end: `pwb run --view` on the twin's demo, watched by headless Chromium.

A real `pwb run` process (the twin renders, the pipeline runs) serves the live view; the
page in Debian's chromium (Playwright) and a WebSocket client (the `websockets` library,
recording every message the run streamed) watch it, and a UDP socket records the run's TUIO
datagrams. What the page's scene holds is read through its read-only hook
``window.__pwbState`` and checked against the run's session report (the objects' last
positions, within 1 mm) and against the messages streamed (the pointing ray, within 0.1
degree); the cone's reconstructed mesh must appear. Then the recorded TUIO stream is
replayed into a fresh view (as ``pwb view --tuio`` mirrors any source) and a fresh page,
and checked the same way (the ray against the stream's own p3d, decoded here).
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.render, pytest.mark.slow, pytest.mark.browser, pytest.mark.skipif(
    not CHROMIUM.exists(), reason=f"{CHROMIUM} is missing: apt-get install chromium "
                                  "(scripts/setup.sh does, as root)")]
#: Under-desk frames: past the cone's capture (~5 s), before the objects are taken away.
MAX_FRAMES = 200


def _free(kind) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _record(url: str, messages: list, stop: threading.Event) -> None:
    from websockets.sync.client import connect

    while not stop.is_set():
        try:
            with connect(url, open_timeout=2) as ws:
                for m in ws:
                    messages.append(json.loads(m))
            return
        except (OSError, TimeoutError):
            time.sleep(0.2)
        except Exception:
            return


@pytest.fixture(scope="module")
def watched(tmp_path_factory, live_calibration):
    from playwright.sync_api import sync_playwright

    out = tmp_path_factory.mktemp("live_view") / "out"
    port = _free(socket.SOCK_STREAM)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(0.2)
    run = subprocess.Popen([sys.executable, "-m", "pwb", "run", "--calibration",
                            str(live_calibration), "--out", str(out), "--quiet",
                            "--max-frames", str(MAX_FRAMES),
                            "--target", f"127.0.0.1:{udp.getsockname()[1]}",
                            "--view", f"127.0.0.1:{port}"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    messages, datagrams, stop = [], [], threading.Event()
    rec = threading.Thread(target=_record, args=(f"ws://127.0.0.1:{port}/ws", messages, stop),
                           daemon=True)
    rec.start()
    rec_udp = threading.Thread(target=_record_udp, args=(udp, datagrams, stop), daemon=True)
    rec_udp.start()
    samples, errors = [], []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=[
            "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
        page = browser.new_page(bypass_csp=True, viewport={"width": 800, "height": 500})
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: m.type == "error" and errors.append(m.text))
        while True:
            try:
                page.goto(f"http://127.0.0.1:{port}/")
                break
            except Exception:
                assert run.poll() is None, run.stderr.read()[-3000:]
                time.sleep(0.5)
        page.wait_for_function("window.__pwbState.connected", timeout=120_000)
        while run.poll() is None:
            samples.append(page.evaluate("window.__pwbState"))
            time.sleep(0.15)
        page.wait_for_function("!window.__pwbState.connected", timeout=10_000)
        final = page.evaluate("window.__pwbState")
        stop.set()
        rec.join(timeout=10)
        rec_udp.join(timeout=10)
        udp.close()
        replay = _replay(browser, messages[0], datagrams)
        browser.close()
    stdout, stderr = run.communicate(timeout=30)
    assert run.returncode == 0, stderr[-3000:]
    report = json.loads((out / "session_report.json").read_text())
    return {"samples": samples, "final": final, "messages": messages, "report": report,
            "errors": errors, "stdout": stdout, "replay": replay}


def _record_udp(sock, datagrams: list, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            datagrams.append(sock.recv(65535))
        except TimeoutError:
            pass


def _replay(browser, hello: dict, datagrams: list[bytes]) -> dict:
    """The recorded TUIO stream into a fresh view and page: the page's state halfway
    through the pointing (with the stream's p3d then, decoded here) and at the end."""
    from pwb.output.listen import TuioDecoder
    from pwb.view.server import ViewServer

    assert hello["type"] == "hello" and datagrams
    dec, p3d, pointing = TuioDecoder(), {}, []
    for i, dg in enumerate(datagrams):
        for e in dec.feed(dg):
            if e.profile == "p3d" and e.kind == "remove":
                p3d.pop(e.s_id, None)
            elif e.profile == "p3d":
                p3d[e.s_id] = e.values
        if p3d:
            pointing.append((i, {k: dict(v) for k, v in p3d.items()}))
    mid, streamed = pointing[len(pointing) // 2]
    with ViewServer(hello, port=0) as srv:
        port = srv.listen_tuio("127.0.0.1", 0)
        page = browser.new_page(bypass_csp=True, viewport={"width": 800, "height": 500})
        page.goto(srv.url)
        page.wait_for_function("window.__pwbState.connected")
        states, sent = [], 0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for part in (datagrams[:mid + 1], datagrams[mid + 1:]):
                for dg in part:
                    tx.sendto(dg, ("127.0.0.1", port))
                    time.sleep(0.001)
                sent += len(part)
                end = time.monotonic() + 10
                while srv.stats["datagrams"] < sent and time.monotonic() < end:
                    time.sleep(0.05)
                seq = srv.state.seq
                page.wait_for_function(f"window.__pwbState.seq >= {seq}", timeout=10_000)
                time.sleep(0.3)
                states.append(page.evaluate("window.__pwbState"))
        page.close()
    return {"mid": states[0], "streamed_p3d": streamed, "final": states[1]}


def test_page_shows_the_reports_objects(watched):
    final, rep = watched["final"], watched["report"]
    assert "live view: http://127.0.0.1:" in watched["stdout"]
    assert final["mode"] == "object" and final["seq"] == watched["messages"][-1]["seq"]
    t_end = max(o["last_t"] for o in rep["objects"])
    present = [o for o in rep["objects"] if o["last_t"] == t_end]
    assert len(present) == 2, rep["objects"]
    shown = {o["id"]: o for o in final["objects"]}
    assert sorted(shown) == sorted(o["session_id"] for o in present)
    for o in present:
        s = shown[o["session_id"]]
        assert math.hypot(s["x"] - o["last_xy"][0], s["y"] - o["last_xy"][1]) < 1e-3
        assert s["name"] == o["name"] and s["label"].startswith(o["name"])
    # after the run the page retries its server, which is gone: those refusals are expected
    assert [e for e in watched["errors"] if "ERR_CONNECTION_REFUSED" not in e] == []
    assert final["errors"] == []


def test_ray_follows_the_stream(watched):
    by_seq = {m["seq"]: m for m in watched["messages"] if m["type"] == "frame"}
    checked = 0
    for s in watched["samples"]:
        m = by_seq.get(s["seq"])
        if not s["pointers"] or m is None:
            continue
        for p in s["pointers"]:
            (q,) = [q for q in m["pointers"] if q["id"] == p["id"]]
            c = np.dot(p["dir"], q["dir"]) / np.linalg.norm(p["dir"]) / np.linalg.norm(q["dir"])
            assert math.degrees(math.acos(min(1.0, c))) < 0.1
            assert np.allclose(p["tip"], q["tip"], atol=1e-3)
            checked += 1
    assert checked >= 3, "the page showed too few rays while the user pointed"
    assert any(s["mode"] == "gesture" for s in watched["samples"])


def test_the_captured_mesh_appears(watched):
    rep, final = watched["report"], watched["final"]
    (mesh,) = [m for m in rep["meshes"] if m["ok"]]
    shown = final["meshes"][str(mesh["session_id"])]
    assert shown["status"] == "loaded" and shown["visible"]
    assert shown["triangles"] == mesh["faces"]
    assert any(s["mode"] == "capture" for s in watched["samples"]) or any(
        m.get("mode") == "capture" for m in watched["messages"])


def test_replayed_tuio_stream_is_mirrored(watched):
    rep, replay = watched["report"], watched["replay"]
    final = replay["final"]
    t_end = max(o["last_t"] for o in rep["objects"])
    present = {o["session_id"]: o for o in rep["objects"] if o["last_t"] == t_end}
    shown = {o["id"]: o for o in final["objects"]}
    assert sorted(shown) == sorted(present)
    for sid, o in present.items():
        s = shown[sid]
        assert math.hypot(s["x"] - o["last_xy"][0], s["y"] - o["last_xy"][1]) < 1e-3
        assert s["label"].startswith(o["name"])
    (mesh,) = [m for m in rep["meshes"] if m["ok"]]
    assert final["meshes"][str(mesh["session_id"])]["status"] == "loaded"
    mid, streamed = replay["mid"], replay["streamed_p3d"]
    assert mid["pointers"] and len(mid["pointers"]) == len(streamed)
    for p in mid["pointers"]:
        v = streamed[p["id"]]
        d = np.array([v["x_ax"], -v["y_ax"], v["z_ax"]])      # TUIO's y runs towards the user
        c = np.dot(p["dir"], d) / np.linalg.norm(p["dir"]) / np.linalg.norm(d)
        assert math.degrees(math.acos(min(1.0, c))) < 0.1
    assert final["errors"] == [] and mid["errors"] == []
