"""Render the pictures of docs/hardware.md from the twin: what each bring-up and calibration
step should look like through the rig's cameras.

    python scripts/render_hardware_docs.py [--out docs/hardware]

Each picture is a row of labelled 320x240 camera frames (real Mitsuba renders of the
scenarios the twin's calibration commands play, with sensor realism), written as PNG.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _world(scenario: str, render_rig: str | None = None, seed: int = 0):
    from pwb.rig import load_rig
    from twin.scenario import load_scenario
    from twin.world import TwinWorld

    sc = load_scenario(ROOT / scenario)
    rig = load_rig(render_rig or sc.rig_path)
    return TwinWorld(sc, rig, realism=True, seed=seed)


def _frame(world, camera: str, t: float, lights, index: int = 0, dead=()) -> np.ndarray:
    from pwb.types import LightState

    w = world.weights(LightState(*lights))
    for k in dead:
        w[f"ceil{k:02d}"] = 0.0
    img, _truth = world.render(camera, t, w, index)
    return np.asarray(img, np.float32)


def _panel(frames: list[tuple[np.ndarray, str]], path: Path) -> Path:
    import cv2

    from pwb.recording import atomic_write_bytes

    tiles = []
    for img, label in frames:
        g = (np.clip(img, 0, 1) * 255).astype(np.uint8)
        g = cv2.resize(g, (320, 240), interpolation=cv2.INTER_AREA)
        tile = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
        cv2.rectangle(tile, (0, 0), (319, 20), (0, 0, 0), -1)
        cv2.putText(tile, label, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (80, 255, 255), 1,
                    cv2.LINE_AA)
        tiles.append(tile)
        tiles.append(np.full((240, 4, 3), 255, np.uint8))
    ok, buf = cv2.imencode(".png", np.hstack(tiles[:-1]))
    assert ok
    atomic_write_bytes(path, buf.tobytes())
    return path


def main() -> int:
    from pwb import env

    env.configure_llvm()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "hardware")
    out = p.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    written = []

    # 1. bring-up: each lamp alone lights the desk from its side; a dead lamp is black
    w = _world("scenes/scenarios/bringup.toml")
    written.append(_panel([
        (_frame(w, "under", 0.0, ((0,),)), "lamp 0 alone (front)"),
        (_frame(w, "under", 0.0, ((3,),)), "lamp 3 alone (back right)"),
        (_frame(w, "under", 0.0, ((4,),), dead=(4,)), "lamp 4: burnt out"),
        (_frame(w, "under", 0.0, ((), True)), "under lights, empty desk"),
    ], out / "bringup_lamps.png"))

    # 2. pwb calibrate: empty desk, the white card, the chessboard (under lights)
    w = _world("scenes/scenarios/calibrate.toml")
    under = ((), True)
    written.append(_panel([
        (_frame(w, "under", 0.0, under), "1 empty desk (background)"),
        (_frame(w, "under", 0.2, under), "2 white card, moved over all"),
        (_frame(w, "under", 1.80, under), "3 chessboard, first = origin"),
    ], out / "calibrate_under.png"))

    # 3. pwb calibrate-side: the board held up in front of the side camera
    w = _world("scenes/scenarios/calibrate_side.toml")
    written.append(_panel([
        (_frame(w, "side", 0.0, ((0,), False, True)), "side camera: board held up"),
        (_frame(w, "side", 0.3, ((0,), False, True)), "another pose"),
        (_frame(w, "under", 2.45, ((), True)), "board flat, seen from below"),
    ], out / "calibrate_side.png"))

    # 4. pwb calibrate-lights: the rod's shadow under each lamp
    w = _world("scenes/scenarios/calibrate_lights.toml")
    written.append(_panel([
        (_frame(w, "under", 0.5, ((0,),)), "rod, lamp 0: shadow to the back"),
        (_frame(w, "under", 0.5, ((3,),)), "rod, lamp 3: shadow to the front"),
        (_frame(w, "under", 0.5, ((5,),)), "rod, lamp 5"),
    ], out / "calibrate_lights.png"))

    # 5. pwb run: pointing (gesture light + side spotlight), then an object under the lights
    w = _world("scenes/scenarios/demo.toml")
    written.append(_panel([
        (_frame(w, "under", 1.0, ((0,), False, True)), "run: arm shadow (lamp 0)"),
        (_frame(w, "side", 1.0, ((0,), False, True)), "run: side view, spotlight"),
        (_frame(w, "under", 3.8, ((), True)), "run: object, under lights"),
    ], out / "run.png"))
    for path in written:
        sys.stdout.write(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} kB)\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
