"""Render speed of the twin: first-frame compile time and per-frame cost of each kind.

Run: ``python benchmarks/bench_twin.py [--quick] [--out FILE]``. Writes
``benchmarks/results/twin.json``. Frames come from ``TwinWorld.render`` on the demo scenario
with realism on (sensor model and ground truth included), after warm-up; medians.
"""

from __future__ import annotations

import time

import numpy as np
from _common import ROOT, Reference, parse_args, time_ms, write_results

from pwb.env import configure_llvm

T_ARM, T_OBJ = 1.0, 3.0  # demo times: an arm over the desk; two objects on it


def _ceil(k: int) -> dict:
    return {f"ceil{k:02d}": 1.0}


def bench_resolution(TwinWorld, rig, sc, n: int) -> tuple[dict, dict]:
    """Time every frame kind at one under-camera resolution."""
    w, h = rig.under_camera.width, rig.under_camera.height
    res = f"{w}x{h}"
    t0 = time.perf_counter()
    world = TwinWorld(sc, rig, realism=True, seed=0)
    meta = {f"scene_load_ms_{res}": (time.perf_counter() - t0) * 1e3}
    t0 = time.perf_counter()
    world.render("under", T_ARM, _ceil(0), 0)
    first_ms = (time.perf_counter() - t0) * 1e3
    meta[f"first_frame_ms_{res}"] = first_ms
    under = {"under00": 1.0, "under01": 1.0}
    side_lights = {"sidelight": 1.0, **_ceil(0)}
    world.render("under", T_OBJ, under, 0)  # warm-up: compile the reflection kernels
    world.render("side", T_ARM, side_lights, 0)
    idx = iter(range(1, 10**6))
    shadow = time_ms(lambda: world.render("under", T_ARM, _ceil(0), next(idx)), n)
    refl = time_ms(lambda: world.render("under", T_OBJ, under, next(idx)), n)
    figures = {f"shadow_frame_ms_{res}": float(np.median(shadow)),
               f"reflection_frame_ms_{res}": float(np.median(refl))}
    meta[f"shadow_frame_ms_{res}_p95"] = float(np.percentile(shadow, 95))
    meta[f"reflection_frame_ms_{res}_p95"] = float(np.percentile(refl, 95))
    if w == 320:
        figures["first_frame_ms"] = first_ms
        side = time_ms(lambda: world.render("side", T_ARM, side_lights, next(idx)), n)
        figures["side_frame_ms_320x240"] = float(np.median(side))
        for k in range(rig.ceiling.count):  # warm-up per light
            world.render("under", T_OBJ, _ceil(k), 0)

        def capture():
            for k in range(rig.ceiling.count):
                world.render("under", T_OBJ, _ceil(k), next(idx))

        figures["capture7_ms_320x240"] = float(np.median(time_ms(capture, max(5, n // 4))))
    return figures, meta


def main() -> None:
    args = parse_args("twin", __doc__)
    configure_llvm()
    ref = Reference()
    ref.sample()
    from pwb.rig import load_rig
    from twin.scenario import load_scenario
    from twin.world import TwinWorld

    n = 20 if args.quick else 60
    sc = load_scenario(ROOT / "scenes" / "scenarios" / "demo.toml")
    figures, meta = {}, {"frames_per_kind": n, "scenario": "demo", "realism": True}
    for w, h in [(320, 240), (640, 480)]:
        f, m = bench_resolution(TwinWorld, load_rig(sc.rig_path).with_resolution(w, h), sc, n)
        figures.update(f)
        meta.update(m)
    order = ["first_frame_ms", "shadow_frame_ms_320x240", "reflection_frame_ms_320x240",
             "side_frame_ms_320x240", "capture7_ms_320x240", "shadow_frame_ms_640x480",
             "reflection_frame_ms_640x480"]
    meta["targets"] = {"shadow_frame_ms_320x240": 15, "capture7_ms_320x240": 150,
                       "reflection_frame_ms_320x240": 150}
    figures = {k: figures[k] for k in order}
    ref.add_to(figures, meta)
    write_results(args.out, figures, meta)


if __name__ == "__main__":
    main()
