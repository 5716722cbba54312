"""The rendered stage through the backend seam: scenarios written for a rig and a pose."""

from __future__ import annotations

from pathlib import Path

import pytest

from pwb.design.cost import frames_per_light
from pwb.design.rendered import SCENARIOS, _scenario_copy, _write_rig, render_unit
from pwb.design.rigfile import merge, read_flat

ROOT = Path(__file__).resolve().parents[3]
REF = ROOT / "scenes" / "rigs" / "reference.toml"


def test_calibration_scenarios_are_copied_for_the_rig_under_study(tmp_path):
    from twin.scenario import load_scenario

    flat = merge(read_flat(REF), {"ceiling_lights": {"height": 1.6}, "name": "low"})
    rig_file = _write_rig(flat, tmp_path)
    for name in ("calibrate.toml", "calibrate_side.toml", "calibrate_lights.toml"):
        copy = _scenario_copy(SCENARIOS / name, rig_file, tmp_path / name)
        sc = load_scenario(copy)
        assert Path(sc.rig_path).resolve() == rig_file.resolve()
        assert sc.duration == load_scenario(SCENARIOS / name).duration


def test_the_light_calibration_rod_keeps_its_shadows_off_the_front_edge():
    """The reference ring calibrates with the 0.5 m rod; a wide ring (lamps 2 m out, one
    behind the desk) would throw that rod's shadow across the front edge, where it reads as
    an arm and the capture is refused: a shorter rod is taken, whose shadows stay clear."""
    import numpy as np

    from pwb.design.rendered import calibration_rod
    from pwb.design.rigfile import rig_from_flat
    from pwb.reconstruction.lights_session import DEFAULT_MARKS_XY

    assert calibration_rod(rig_from_flat(read_flat(REF))).height_m == 0.5
    wide = rig_from_flat(merge(read_flat(REF), {"ceiling_lights": {
        "count": 6, "radius": 2.0, "height": 2.3}}))
    rod = calibration_rod(wide)
    assert rod.height_m < 0.5
    marks = np.asarray(DEFAULT_MARKS_XY, float)
    for L in wide.ceiling.positions:
        s = L[2] / (L[2] - rod.height_m)
        tip_y = L[1] + (marks[:, 1] - L[1]) * s
        assert np.all(tip_y - rod.radius_m * s > -wide.desk.half_extent[1] + 0.02)


@pytest.mark.render
@pytest.mark.slow
def test_one_rendered_reconstruction_of_the_cone(tmp_path):
    """The twin renders the cone's seven shadows and the pipeline reconstructs them. The
    folder has no calibration, so the pipeline takes the rig's nominal models (what
    :mod:`pwb.calibration.inputs` falls back to); the error is near the floor's."""
    from pwb.env import configure_llvm

    configure_llvm()
    flat = read_flat(REF)
    rig_file = _write_rig(flat, tmp_path)
    r = render_unit({"rig": flat, "folder": str(tmp_path), "rig_file": str(rig_file),
                     "object": "cone", "pose": {"x": 0.05, "y": -0.03, "yaw_deg": 20.0,
                                                "index": 0},
                     "seed": 0, "samples": 2000})
    assert r["ok"], r.get("reason")
    assert r["views_used"] == list(range(7))
    assert 0.1 < r["mean_pct"] < 1.5
    # the first frame exposed after the 30 ms ramp, one frame a light
    assert r["capture_s"] == pytest.approx(7 * frames_per_light(0.03, 30.0) / 30, abs=0.05)


#: What differs between two runs of the same unit: timings.
TIMINGS = ("render_s", "hull_ms")


def _scores(r: dict) -> dict:
    return {k: v for k, v in r.items() if k not in TIMINGS}


def render_tasks(tmp_path, poses) -> list[dict]:
    """Rendered tasks on the reference rig, uncalibrated (nominal models), one per
    (object, x, y, yaw)."""
    flat = read_flat(REF)
    rig_file = _write_rig(flat, tmp_path)
    return [{"rig": flat, "folder": str(tmp_path), "rig_file": str(rig_file), "object": name,
             "pose": {"x": x, "y": y, "yaw_deg": yaw, "index": i}, "seed": 3 + i,
             "samples": 1000}
            for i, (name, x, y, yaw) in enumerate(poses)]


@pytest.mark.render
@pytest.mark.slow
def test_a_rigs_scene_is_loaded_once_and_restaged_with_the_same_results(tmp_path):
    """Two units of one rig on one :class:`Stages`: the scene is loaded for the first and
    the second object (another mesh) is placed in it; the second unit's result is the one a
    freshly loaded scene gives."""
    from pwb.design.rendered import Stages
    from pwb.env import configure_llvm

    configure_llvm()
    first, second = render_tasks(tmp_path, [("cone", 0.1, 0.05, 10.0),
                                            ("pyramid", -0.15, -0.1, 40.0)])
    stages = Stages()
    a = render_unit(first, stages)
    b = render_unit(second, stages)
    assert stages.info() == {"loads": 1, "restaged": 1, "rigs_held": 1}
    fresh = Stages()
    b_fresh = render_unit(second, fresh)
    assert fresh.loads == 1
    assert a["ok"] and b["ok"], (a.get("reason"), b.get("reason"))
    assert _scores(b) == _scores(b_fresh)
