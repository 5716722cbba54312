"""Latency of the live view: TUIO datagram to WebSocket message, message to page update, and
what attaching the view costs the live loop.

Run: ``python benchmarks/bench_view.py [--quick] [--out FILE]``. Three measurements, all on
this machine over loopback:

1. **TUIO -> WebSocket** (``tuio_to_ws_ms_*``): frames made by pwb's encoder (two objects
   moving, a pointer sweeping, a cursor) are sent over UDP to the viewer's TUIO port at
   30 frames/s; a WebSocket client (the `websockets` library) receives the snapshots. Per
   frame: from before the frame's first ``sendto`` to the client having the snapshot that
   shows it. The same from the live loop's hook (``live_to_ws_ms_*``: ``LiveFeed.frame``
   called -> message received). Then again with headless Chromium watching (in ``meta``:
   on this machine its software rendering takes CPU from the server).
2. **WebSocket -> page** (``ws_to_page_ms_median``): measured inside the browser, from the
   message event to the end of the animation frame that drew it (``window.__pwbState``'s
   ``latency.wsToPageMs``); the animation frame interval is measured there too. Chromium
   renders with SwiftShader (software) on this machine's CPUs.
3. **The live loop with and without the view** (``pipeline_latency_delta_ms``): the twin's
   demo through ``pwb.startup.start`` (as ``bench_latency``), frame -> datagram latency,
   with the view (``LiveFeed`` into a server, a WebSocket client in another process
   receiving every message) attached to alternate blocks of 10 frames of a run, so a
   shared machine's changing load falls on both alike; delta = median with - median
   without, per mode (gesture frames cost more than object frames), weighted by the
   mode's share of frames; the first frame of each block is left out. Rendering is not
   counted.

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


def measure_stream(n: int, rig, hello, *, browser_page: bool) -> dict:
    """(1) and (2): TUIO and live-hook frames -> a WebSocket client; with ``browser_page``
    headless Chromium watches too and its in-page ws -> page latencies are returned."""
    import socket
    from contextlib import ExitStack

    from websockets.sync.client import connect

    from pwb.output.tuio import TuioEncoder
    from pwb.view.server import ViewServer

    out = {}
    with ExitStack() as stack:
        srv = stack.enter_context(ViewServer(hello, port=0))
        port = srv.listen_tuio("127.0.0.1", 0)
        page = None
        if browser_page:
            from playwright.sync_api import sync_playwright

            pw = stack.enter_context(sync_playwright())
            browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=[
                "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
            stack.callback(browser.close)
            page = browser.new_page(bypass_csp=True, viewport={"width": 900, "height": 600})
            page.goto(srv.url)
            page.wait_for_function("window.__pwbState.connected")
            out["raf_ms"] = page.evaluate("""() => new Promise(res => { const t = [];
                function f(now) { t.push(now); if (t.length < 61) requestAnimationFrame(f);
                else res((t[60] - t[0]) / 60); } requestAnimationFrame(f); })""")
        enc = TuioEncoder.from_rig(rig)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stack.callback(tx.close)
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
        out.update(tuio=np.asarray(tuio_ms), live=np.asarray(live_ms))
        if page is not None:
            time.sleep(0.5)
            st = page.evaluate("window.__pwbState")
            out.update(ws_to_page=np.asarray(st["latency"]["wsToPageMs"], float),
                       coalesced=st["coalesced"], page_errors=st["errors"])
    return out


def _wait_for(ws, x: float, t0: float) -> float:
    """Receive until a snapshot shows object 3 at ``x`` (float32 on TUIO); ms since t0."""
    while True:
        msg = json.loads(ws.recv(timeout=5))
        for o in msg.get("objects", ()):
            if o["id"] == 3 and abs(o["x"] - x) < 1e-5:
                return (time.perf_counter() - t0) * 1e3


def live_run(max_frames: int | None, hello, block: int = 10) -> dict[str, list[float]]:
    """(3): one run of the twin's demo with the view attached to alternate blocks of
    ``block`` frames (so the machine's changing load falls on both alike); a WebSocket
    client in another process receives every message. Returns the loop's frame -> datagram
    latencies (ms) by ``"with <mode>"`` / ``"without <mode>"``; the first frame of each
    block is left out (it may still carry the other block's effect)."""
    from pwb.backends import open_backend
    from pwb.output.listen import TuioListener
    from pwb.output.transport import UdpTransport
    from pwb.startup import DEFAULT_BACKEND, backend_options, start
    from pwb.view.server import ViewServer

    srv = ViewServer(hello, port=0).start()
    client = subprocess.Popen([sys.executable, "-c", CLIENT, f"ws://127.0.0.1:{srv.port}/ws"],
                              stdout=subprocess.PIPE, text=True)
    while srv.browsers == 0:
        time.sleep(0.05)
    feed = _TimedFeed(srv.live_feed())
    frames: list[tuple[bool, str, bool]] = []  # (view attached, mode, first of its block)
    cpu0 = _server_cpu_s(srv)

    def toggle(wb, frame) -> None:  # after each frame: was the view on; switch per block
        first = not frames or frames[-1][0] != (wb.view is not None)
        frames.append((wb.view is not None, wb.machine.mode.value, first))
        wb.view = feed if (len(frames) // block) % 2 == 0 else None

    try:
        with TuioListener("127.0.0.1", 0) as lis:
            lis.start()
            backend = open_backend(DEFAULT_BACKEND, **backend_options(DEFAULT_BACKEND))
            with UdpTransport([("127.0.0.1", lis.port)]) as tx:
                wb = start(backend, Path("calibration"), Path("out/bench_view"), tx,
                           view=feed, status=toggle)
                wb.run(max_frames=max_frames)
            backend.close()
        cpu_s = _server_cpu_s(srv) - cpu0
    finally:
        srv.close()
        client.wait(timeout=10)
    out: dict[str, list[float]] = {"hook_us": feed.us, "server_cpu_us_per_frame": [
        1e6 * cpu_s / max(len(feed.us), 1)]}
    for lat, (on, mode, first) in zip(wb.stats.latency_ms, frames, strict=False):
        if not first:
            out.setdefault(f"{'with' if on else 'without'} {mode}", []).append(lat)
    return out


class _TimedFeed:
    """The live loop's hook, timed on the loop's thread (what the loop itself pays)."""

    def __init__(self, feed):
        self.feed, self.us = feed, []

    def frame(self, *args) -> None:
        t0 = time.perf_counter()
        self.feed.frame(*args)
        self.us.append((time.perf_counter() - t0) * 1e6)

    def mesh(self, *args) -> None:
        self.feed.mesh(*args)


def _server_cpu_s(srv) -> float:
    """CPU time the server's thread has used so far (s), read on that thread."""
    box, done = [], threading.Event()
    srv.submit(lambda: (box.append(time.thread_time()), done.set()))
    done.wait(5.0)
    return box[0]


def pipeline_delta(groups: dict[str, list[float]]) -> float:
    """Median with - median without the view, per mode, weighted by the mode's frames (the
    modes cost differently, and the blocks need not split them evenly)."""
    modes = {k.split(" ", 1)[1] for k in groups if k.startswith("with")}
    both = [m for m in modes if f"with {m}" in groups and f"without {m}" in groups]
    n = {m: len(groups[f"with {m}"]) + len(groups[f"without {m}"]) for m in both}
    return float(sum(n[m] * (np.median(groups[f"with {m}"]) - np.median(groups[f"without {m}"]))
                     for m in both) / sum(n.values()))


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
    s = measure_stream(n, rig, hello, browser_page=False)
    b = measure_stream(n // 2, rig, hello, browser_page=True)
    groups: dict[str, list[float]] = {}
    for _ in range(1 if args.quick else 2):
        for k, v in live_run(150 if args.quick else None, hello).items():
            groups.setdefault(k, []).extend(v)
    hook_us, server_us = groups.pop("hook_us"), groups.pop("server_cpu_us_per_frame")
    with_view = [x for k, v in groups.items() if k.startswith("with ") for x in v]
    without = [x for k, v in groups.items() if k.startswith("without ") for x in v]
    figures = {
        "tuio_to_ws_ms_median": float(np.median(s["tuio"])),
        "tuio_to_ws_ms_p95": float(np.percentile(s["tuio"], 95)),
        "ws_to_page_ms_median": float(np.median(b["ws_to_page"])),
        "pipeline_latency_delta_ms": pipeline_delta(groups),
        "live_to_ws_ms_median": float(np.median(s["live"])),
        "live_to_ws_ms_p95": float(np.percentile(s["live"], 95)),
        "ws_to_page_ms_p95": float(np.percentile(b["ws_to_page"], 95)),
        "animation_frame_ms": float(b["raf_ms"]),
    }
    meta = {"frames_streamed": n, "targets": TARGETS,
            "ws_to_page_target": "within one animation frame (animation_frame_ms)",
            "with_browser_watching": {
                "frames_streamed": n // 2,
                "tuio_to_ws_ms_median": float(np.median(b["tuio"])),
                "tuio_to_ws_ms_p95": float(np.percentile(b["tuio"], 95)),
                "page_snapshots_drawn": int(len(b["ws_to_page"])),
                "page_snapshots_replaced_before_drawn": int(b["coalesced"]),
                "page_errors": b["page_errors"]},
            "live_run": {"block_frames": 10, "runs": 1 if args.quick else 2,
                         "hook_us_median": float(np.median(hook_us)),
                         "hook_us_p95": float(np.percentile(hook_us, 95)),
                         "server_thread_cpu_us_per_frame": float(np.mean(server_us)),
                         "median_ms_by_group": {k: float(np.median(v)) for k, v in groups.items()},
                         "frames_by_group": {k: len(v) for k, v in groups.items()},
                         "median_with_view_ms": float(np.median(with_view)),
                         "median_without_view_ms": float(np.median(without)),
                         "p95_with_view_ms": float(np.percentile(with_view, 95)),
                         "p95_without_view_ms": float(np.percentile(without, 95)),
                         "frames_with": int(len(with_view)),
                         "frames_without": int(len(without))},
            "browser": "Debian chromium, headless, SwiftShader", "quick": bool(args.quick)}
    write_results(args.out, figures, meta)
    ok = lambda k: "met" if abs(figures[k]) <= TARGETS[k] else "NOT met"  # noqa: E731
    print(f"\ntargets: tuio->ws median <= 2 ms ({ok('tuio_to_ws_ms_median')}), p95 <= 5 ms "
          f"({ok('tuio_to_ws_ms_p95')}); ws->page median {figures['ws_to_page_ms_median']:.1f}"
          f" ms vs one animation frame {figures['animation_frame_ms']:.1f} ms; pipeline delta"
          f" <= 0.2 ms ({ok('pipeline_latency_delta_ms')})")
    lr = meta["live_run"]
    print(f"the view's own cost per frame: {lr['hook_us_median']:.1f} us on the loop's thread"
          f" (median), {lr['server_thread_cpu_us_per_frame']:.0f} us CPU on the server's")


if __name__ == "__main__":
    threading.current_thread().name = "bench-view"
    main()
