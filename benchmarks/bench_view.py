"""Latency of the live view: TUIO datagram to WebSocket message, message to page update, and
what attaching the view costs the live loop.

Run: ``python benchmarks/bench_view.py [--quick] [--out FILE]``. Three measurements, all on
this machine over loopback:

1. **TUIO -> WebSocket** (``tuio_to_ws_ms_*``): frames made by pwb's encoder (two objects
   moving, a pointer sweeping, a cursor) are sent over UDP to the viewer's TUIO port at
   30 frames/s; a WebSocket client (the `websockets` library) receives the snapshots. Per
   frame: from before the frame's first ``sendto`` to the client having the snapshot that
   shows it. The same from the live loop's hook (``live_to_ws_ms_*``: ``LiveFeed.frame``
   called -> message received). Headless Chromium watches the page meanwhile.
2. **WebSocket -> page** (``ws_to_page_ms_median``): measured inside the browser, from the
   message event to the end of the animation frame that drew it (``window.__pwbState``'s
   ``latency.wsToPageMs``); the animation frame interval is measured there too. Chromium
   renders with SwiftShader (software) on this machine's CPUs.
3. **The live loop with and without the view** (``pipeline_latency_delta_ms``): the twin's
   demo through ``pwb.startup.start`` (as ``bench_latency``), frame -> datagram latency
   median, once without a view and once with one attached (``LiveFeed`` into a server with
   a WebSocket client in another process receiving every message); alternating runs,
   delta = median with - median without. Rendering is not counted.

Wall-clock figures on a shared 2-core machine are noisy; the medians are what counts.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from _common import ROOT, parse_args, write_results

from pwb.env import configure_llvm

TARGETS = {"tuio_to_ws_ms_median": 2.0, "tuio_to_ws_ms_p95": 5.0,
           "pipeline_latency_delta_ms": 0.2}
CLIENT = """
import sys
from websockets.sync.client import connect
n = 0
try:
    with connect(sys.argv[1]) as ws:
        for _ in ws:
            n += 1
except Exception:
    pass
print(n)
"""


def _frame(i: int):
    from pwb.output.tuio import Pointer3D, TuioCursor, TuioObject

    s = i / 30.0
    x = -0.4 + 0.8 * ((i * 0.004) % 1.0)  # moves 3.2 mm a frame: a set every frame
    objs = [TuioObject(3, 0, x, -0.2, 0.1 * s), TuioObject(5, 1, -0.3, 0.1 + 0.1 * np.sin(s), 1.0)]
    d = (0.3 * np.sin(s), 0.7, -0.3)
    return x, {"objects": objs, "cursors": [TuioCursor(1, 0.1, 0.2 + 0.01 * np.sin(s))],
               "blobs": [], "pointers": [Pointer3D(1, (0.1, -0.5, 0.3), d)]}


def measure_stream(n: int, rig, hello) -> dict:
    """(1) and (2): TUIO and live-hook frames -> WebSocket client, with a browser watching."""
    import socket

    from playwright.sync_api import sync_playwright
    from websockets.sync.client import connect

    from pwb.output.tuio import TuioEncoder
    from pwb.view.server import ViewServer

    out = {}
    with ViewServer(hello, port=0) as srv, sync_playwright() as pw:
        port = srv.listen_tuio("127.0.0.1", 0)
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=[
            "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
        page = browser.new_page(bypass_csp=True, viewport={"width": 900, "height": 600})
        page.goto(srv.url)
        page.wait_for_function("window.__pwbState.connected")
        raf_ms = page.evaluate("""() => new Promise(res => { const t = []; function f(now) {
            t.push(now); if (t.length < 61) requestAnimationFrame(f);
            else res((t[60] - t[0]) / 60); } requestAnimationFrame(f); })""")
        enc = TuioEncoder.from_rig(rig)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        tuio_ms, live_ms = [], []
        with connect(f"ws://127.0.0.1:{srv.port}/ws") as ws:
            ws.recv(timeout=5)  # hello
            feed = srv.live_feed()
            for i in range(n):
                x, items = _frame(i)
                dgrams = enc.update(i / 30.0, **items)
                t0 = time.perf_counter()
                for dg in dgrams:
                    tx.sendto(dg, ("127.0.0.1", port))
                tuio_ms.append(_wait_for(ws, x, t0))
                time.sleep(0.5 / 30)
                x2, items2 = _frame(i + 12_345)  # elsewhere on the desk
                t0 = time.perf_counter()
                feed.frame(i / 30.0, "gesture", items2)
                live_ms.append(_wait_for(ws, round(x2, 6), t0))
                time.sleep(0.5 / 30)
        time.sleep(0.5)
        st = page.evaluate("window.__pwbState")
        browser.close()
        tx.close()
    w = np.asarray(st["latency"]["wsToPageMs"], float)
    out.update(tuio=np.asarray(tuio_ms), live=np.asarray(live_ms), ws_to_page=w, raf_ms=raf_ms,
               coalesced=st["coalesced"], page_messages=st["messages"], page_errors=st["errors"])
    return out


def _wait_for(ws, x: float, t0: float) -> float:
    """Receive until a snapshot shows object 3 at ``x`` (float32 on TUIO); ms since t0."""
    while True:
        msg = json.loads(ws.recv(timeout=5))
        for o in msg.get("objects", ()):
            if o["id"] == 3 and abs(o["x"] - x) < 1e-5:
                return (time.perf_counter() - t0) * 1e3


def live_run(max_frames: int, with_view: bool, hello) -> list[float]:
    """(3): one run of the twin's demo; the loop's frame -> datagram latencies (ms)."""
    from pwb.backends import open_backend
    from pwb.output.listen import TuioListener
    from pwb.output.transport import UdpTransport
    from pwb.startup import DEFAULT_BACKEND, backend_options, start
    from pwb.view.server import ViewServer

    srv = client = None
    if with_view:
        srv = ViewServer(hello, port=0).start()
        client = subprocess.Popen([sys.executable, "-c", CLIENT,
                                   f"ws://127.0.0.1:{srv.port}/ws"], stdout=subprocess.PIPE,
                                  text=True)
        while srv.browsers == 0:
            time.sleep(0.05)
    try:
        with TuioListener("127.0.0.1", 0) as lis:
            lis.start()
            backend = open_backend(DEFAULT_BACKEND, **backend_options(DEFAULT_BACKEND))
            with UdpTransport([("127.0.0.1", lis.port)]) as tx:
                wb = start(backend, Path("calibration"), Path("out/bench_view"), tx,
                           view=srv.live_feed() if srv else None)
                wb.run(max_frames=max_frames)
            backend.close()
    finally:
        if srv is not None:
            srv.close()
            client.wait(timeout=10)
    return list(wb.stats.latency_ms)


def main() -> None:
    args = parse_args("view", __doc__)
    configure_llvm()
    import os

    from pwb.calibration.first_run import ensure_calibration
    from pwb.rig import load_rig
    from pwb.startup import DEFAULT_BACKEND
    from pwb.tracking.library import ObjectLibrary
    from pwb.view import protocol

    os.chdir(ROOT)
    ensure_calibration(DEFAULT_BACKEND, Path("calibration"), None)
    rig = load_rig(ROOT / "scenes" / "rigs" / "reference.toml")
    hello = protocol.hello(rig, ObjectLibrary.load("calibration/objects.json"), source="bench")
    n = 300 if args.quick else 1500
    s = measure_stream(n, rig, hello)
    frames, pairs = (120, 1) if args.quick else (321, 3)
    without, with_view = [], []
    for _ in range(pairs):
        without += live_run(frames, False, hello)
        with_view += live_run(frames, True, hello)
    figures = {
        "tuio_to_ws_ms_median": float(np.median(s["tuio"])),
        "tuio_to_ws_ms_p95": float(np.percentile(s["tuio"], 95)),
        "ws_to_page_ms_median": float(np.median(s["ws_to_page"])),
        "pipeline_latency_delta_ms": float(np.median(with_view) - np.median(without)),
        "live_to_ws_ms_median": float(np.median(s["live"])),
        "live_to_ws_ms_p95": float(np.percentile(s["live"], 95)),
        "ws_to_page_ms_p95": float(np.percentile(s["ws_to_page"], 95)),
        "animation_frame_ms": float(s["raf_ms"]),
    }
    meta = {"frames_streamed": n, "targets": TARGETS,
            "ws_to_page_target": "within one animation frame (animation_frame_ms)",
            "page_snapshots_drawn": int(len(s["ws_to_page"])),
            "page_snapshots_replaced_before_drawn": int(s["coalesced"]),
            "page_errors": s["page_errors"],
            "live_runs": {"pairs": pairs, "max_frames": frames,
                          "median_without_view_ms": float(np.median(without)),
                          "median_with_view_ms": float(np.median(with_view)),
                          "p95_without_view_ms": float(np.percentile(without, 95)),
                          "p95_with_view_ms": float(np.percentile(with_view, 95)),
                          "frames_without": len(without), "frames_with": len(with_view)},
            "browser": "Debian chromium, headless, SwiftShader", "quick": bool(args.quick)}
    write_results(args.out, figures, meta)
    ok = lambda k: "met" if abs(figures[k]) <= TARGETS[k] else "NOT met"  # noqa: E731
    print(f"\ntargets: tuio->ws median <= 2 ms ({ok('tuio_to_ws_ms_median')}), p95 <= 5 ms "
          f"({ok('tuio_to_ws_ms_p95')}); ws->page median {figures['ws_to_page_ms_median']:.1f}"
          f" ms vs one animation frame {figures['animation_frame_ms']:.1f} ms; pipeline delta"
          f" <= 0.2 ms ({ok('pipeline_latency_delta_ms')})")


if __name__ == "__main__":
    threading.current_thread().name = "bench-view"
    main()
