"""End to end: `pwb run --view` on the twin's demo, watched by headless Chromium.

A real `pwb run` process (the twin renders, the pipeline runs) serves the live view; the
page in Debian's chromium (Playwright) and a WebSocket client (the `websockets` library,
recording every message the run streamed) watch it. What the page's scene holds is read
through its read-only hook ``window.__pwbState`` and checked against the run's session
report (the objects' last positions, within 1 mm) and against the messages streamed (the
pointing ray, within 0.1 degree); the cone's reconstructed mesh must appear.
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
    run = subprocess.Popen([sys.executable, "-m", "pwb", "run", "--calibration",
                            str(live_calibration), "--out", str(out), "--quiet",
                            "--max-frames", str(MAX_FRAMES),
                            "--target", f"127.0.0.1:{_free(socket.SOCK_DGRAM)}",
                            "--view", f"127.0.0.1:{port}"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    messages, stop = [], threading.Event()
    rec = threading.Thread(target=_record, args=(f"ws://127.0.0.1:{port}/ws", messages, stop),
                           daemon=True)
    rec.start()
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
        browser.close()
    stop.set()
    rec.join(timeout=10)
    stdout, stderr = run.communicate(timeout=30)
    assert run.returncode == 0, stderr[-3000:]
    report = json.loads((out / "session_report.json").read_text())
    return {"samples": samples, "final": final, "messages": messages, "report": report,
            "errors": errors, "stdout": stdout}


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
