"""Redraw docs/view.png: the live view during the twin's demo, taken by headless Chromium.

Run: ``python scripts/view_screenshot.py [--out docs/view.png]`` (after scripts/setup.sh;
the first run on the twin calibrates, ~2 min). Starts ``pwb run --view`` on the demo
scenario, opens the page in Debian's chromium (Playwright), and takes two pictures from the
user's view: while the user points (gesture mode: the red ray from the fingertip, the
cursor where it meets the glass) and after the cone's 3D capture (object mode: the cone's
reconstructed mesh and the L-block's library footprint, labelled). In the paper's loop the
two never share a moment (objects are tracked under the under-desk lights, the arm under
the ceiling light), so the picture puts them side by side.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "view.png")
    ap.add_argument("--timeout", type=float, default=600.0, help="give up after S seconds")
    args = ap.parse_args()
    import cv2
    import numpy as np
    from playwright.sync_api import sync_playwright

    from pwb.recording import atomic_write_bytes

    os.chdir(ROOT)
    env = dict(os.environ)
    env.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    port, tuio = free_port(), free_port(socket.SOCK_DGRAM)
    run = subprocess.Popen([sys.executable, "-m", "pwb", "run", "--quiet", "--out",
                            "out/view_screenshot", "--target", f"127.0.0.1:{tuio}",
                            "--view", f"127.0.0.1:{port}"], env=env, text=True)
    shots: dict[str, bytes] = {}
    end = time.monotonic() + args.timeout
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=[
                "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
            page = browser.new_page(bypass_csp=True, viewport={"width": 960, "height": 640})
            while True:  # the page is up once pwb run has started its server
                try:
                    page.goto(f"http://127.0.0.1:{port}/")
                    break
                except Exception:
                    if run.poll() is not None or time.monotonic() > end:
                        raise SystemExit("pwb run ended before its view came up") from None
                    time.sleep(1.0)
            page.wait_for_function("window.__pwbState.connected", timeout=60_000)
            while len(shots) < 2 and run.poll() is None and time.monotonic() < end:
                st = page.evaluate("window.__pwbState")
                rays = [p for p in st["pointers"] if p["hit"] is not None]
                if "gesture" not in shots and st["mode"] == "gesture" and rays and st["cursors"] \
                        and st["t"] > 1.8:
                    shots["gesture"] = page.screenshot()
                meshes = [m for m in st["meshes"].values() if m["visible"]]
                if "object" not in shots and st["mode"] == "object" and meshes \
                        and len(st["objects"]) >= 2:
                    time.sleep(0.5)
                    shots["object"] = page.screenshot()
                time.sleep(0.1)
            browser.close()
    finally:
        run.terminate()
        run.wait(timeout=60)
    if len(shots) < 2:
        raise SystemExit(f"only took {sorted(shots)}: the demo did not show both moments")
    imgs = [cv2.imdecode(np.frombuffer(shots[k], np.uint8), cv2.IMREAD_COLOR)
            for k in ("gesture", "object")]
    gap = np.full((imgs[0].shape[0], 8, 3), 255, np.uint8)
    ok, png = cv2.imencode(".png", np.hstack([imgs[0], gap, imgs[1]]))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out, png.tobytes())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
