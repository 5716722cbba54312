"""Regenerate the README's pictures from the demo scenario and the reference rig.

Run: ``.venv/bin/python scripts/readme_images.py``. Writes ``docs/demo_shadow.png``,
``docs/demo_reflection.png``, ``docs/demo_side.png`` (8-bit, as the cameras deliver them)
``docs/rig.png`` and ``docs/reconstruction_cone.png`` / ``docs/reconstruction_pyramid.png``
(seven rendered shadows with their polygons, the hull beside the true mesh, its Metro
errors in the title).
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
    reconstruction_figures(docs)


def reconstruction_figures(docs: Path) -> None:
    """The cone and the pyramid rendered by the twin, reconstructed, measured and drawn."""
    from pwb.env import configure_llvm

    configure_llvm()
    from pwb.reconstruction.evaluation import horizontal_diameter, metro
    from pwb.reconstruction.plot import plot_reconstruction
    from pwb.reconstruction.reconstruct import reconstruct_from_frames
    from pwb.types import LightState, Pose
    from twin.objects import ObjectLibrary
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    rig = load_rig(ROOT / "scenes/rigs/reference.toml")
    lib = ObjectLibrary.load()
    names = ("cone", "pyramid")
    world = TwinWorld(Scenario.static(rig.path, {n: n for n in names}), rig, realism=True,
                      seed=0)
    for name, pose in (("cone", Pose.from_xy_yaw(0.04, -0.03, 0.3)),
                       ("pyramid", Pose.from_xy_yaw(-0.03, 0.02, 0.5))):
        st = SceneState(0.0, {n: (pose if n == name else None) for n in names}, {}, None)
        frames = {k: world.render_state("under", st, LightState(ceiling=(k,)), k)[0]
                  for k in range(rig.ceiling.count)}
        res, views = reconstruct_from_frames(frames, world.models["under"],
                                             rig.ceiling.positions)
        truth = lib.mesh(name).copy()
        truth.apply_transform(pose.matrix)
        m = metro(res.mesh, truth, diameter_m=horizontal_diameter(truth), samples=50_000)
        title = (f"{name}: hull from {len(res.views_used)} shadows at "
                 f"{rig.under_camera.width}x{rig.under_camera.height}; "
                 f"Metro mean {m.mean_pct:.2f} %, "
                 f"RMS {m.rms_pct:.2f} %, max {m.max_pct:.2f} % of the diameter")
        out = docs / f"reconstruction_{name}.png"
        plot_reconstruction(frames, views, world.models["under"], res.mesh, out, truth=truth,
                            title=title)
        print(f"wrote docs/{out.name} ({title})")


if __name__ == "__main__":
    main()
