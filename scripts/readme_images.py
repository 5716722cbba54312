"""Regenerate the README's pictures from the demo scenario and the reference rig.

Run: ``.venv/bin/python scripts/readme_images.py``. Writes ``docs/demo_shadow.png``,
``docs/demo_reflection.png``, ``docs/demo_side.png`` (8-bit, as the cameras deliver them)
and ``docs/rig.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pwb.backends import open_backend  # noqa: E402
from pwb.rig import load_rig  # noqa: E402
from pwb.rigplot import plot_rig  # noqa: E402

WANT = {"demo_shadow.png": ("under", 1.6), "demo_side.png": ("side", 1.6),
        "demo_reflection.png": ("under", 4.7)}


def main() -> None:
    docs = ROOT / "docs"
    docs.mkdir(exist_ok=True)
    with open_backend(f"twin:{ROOT / 'scenes/scenarios/demo.toml'}") as b:
        for name, (cam, t) in WANT.items():
            c = b.cameras[cam]
            while True:
                frame, truth = c.read()
                if frame.timestamp >= t:
                    break
            img = np.round(frame.image * 255).astype(np.uint8)
            cv2.imwrite(str(docs / name), img)
            print(f"wrote docs/{name} ({truth['kind']} frame at t={frame.timestamp:.2f} s)")
    plot_rig(load_rig(ROOT / "scenes/rigs/reference.toml"), docs / "rig.png")
    print("wrote docs/rig.png")


if __name__ == "__main__":
    main()
