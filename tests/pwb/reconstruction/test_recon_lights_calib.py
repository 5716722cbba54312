"""Light self-calibration from a rod's shadows: every light within 1 cm on the twin."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pwb.config import RECONSTRUCTION
from pwb.reconstruction.lights_calib import CalibrationRod, calibrate_lights, intersect_lines
from pwb.reconstruction.polygons import normalise_shadow, shadow_polygon
from pwb.types import LightState, Pose


def test_intersect_lines_exact():
    L = np.array([0.3, -0.2, 2.0])
    pts = np.array([[0, 0, 0.5], [0.2, 0.1, 0.5], [-0.1, 0.3, 0.4]])
    x, r = intersect_lines(pts, L - pts)
    assert np.allclose(x, L) and r < 1e-12


@pytest.mark.render
def test_perturbed_lights_recovered_within_1cm(tmp_path, rig):
    from pwb.rig import load_rig
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    rng = np.random.default_rng(7)
    true = rig.ceiling.positions + rng.uniform(-0.05, 0.05, rig.ceiling.positions.shape)
    p = tmp_path / "perturbed.toml"
    p.write_text(f'extends = "{rig.path}"\n[ceiling_lights]\npositions = {true.tolist()}\n')
    prig = load_rig(p)
    rod = CalibrationRod()
    rod.mesh().export(tmp_path / "rod.ply")
    world = TwinWorld(Scenario.static(prig.path, {"rod": str(tmp_path / "rod.ply")}), prig,
                      realism=True, seed=1)
    cfg = dataclasses.replace(RECONSTRUCTION, contour_smooth_px=0.0)  # thin shadows: no blur
    bases = [(x, y) for x in (-0.25, 0.0, 0.25) for y in (-0.18, 0.0, 0.18)]
    placements = []
    for j, b in enumerate(bases):
        st = SceneState(0.0, {"rod": Pose.from_xy_yaw(*b, 0.0)}, {}, None)
        regs = {}
        for k in range(prig.ceiling.count):
            img = world.render_state("under", st, LightState(ceiling=(k,)), 7 * j + k)[0]
            v = shadow_polygon(normalise_shadow(img, cfg=cfg), world.models["under"], k,
                               tol_m=0.0, cfg=cfg)
            if v.usable:
                regs[k] = v.region_desk
        placements.append(regs)
    cal = calibrate_lights(placements, rod, rig.ceiling.positions, bases_xy=bases)  # marks
    err = np.linalg.norm(cal.positions - true, axis=1)
    assert cal.ok, cal.reason
    assert err.max() < 0.01, f"errors (mm): {np.round(err * 1e3, 1)}"
    # bases recovered from the shadows themselves: weaker (the base disc is small)
    rec = calibrate_lights(placements, rod, rig.ceiling.positions)
    err_rec = np.linalg.norm(rec.positions - true, axis=1)
    assert rec.ok and err_rec.max() < 0.015, f"errors (mm): {np.round(err_rec * 1e3, 1)}"
    assert np.linalg.norm(rig.ceiling.positions - true, axis=1).max() > 0.02  # really moved
