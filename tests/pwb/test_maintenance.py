"""Self-maintenance: a bumped camera and a dead lamp, found from real twin renders."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.maintenance import MAX_DRIFT_PX, Maintenance, image_shift_px
from pwb.types import LightState

pytestmark = pytest.mark.render
SCENARIO = "scenes/scenarios/bringup.toml"


@pytest.fixture(scope="module")
def under_views():
    """Under-lit empty desk: reference rig (two noise seeds) and the bumped rig."""
    from pwb.rig import load_rig
    from twin.scenario import load_scenario
    from twin.world import TwinWorld

    sc = load_scenario(SCENARIO)
    out = {}
    for name, rig, seed in (("ref", "scenes/rigs/reference.toml", 1),
                            ("ref2", "scenes/rigs/reference.toml", 2),
                            ("bumped", "tests/data/rigs/bumped.toml", 3)):
        world = TwinWorld(sc, load_rig(rig), realism=True, seed=seed)
        w = world.weights(LightState((), True, False))
        out[name] = [world.render("under", 0.0, w, i)[0] for i in range(4)]
    return out


def test_a_bumped_camera_is_told_from_noise_and_light_level(under_views):
    ref = np.mean(under_views["ref"], axis=0)
    dx, dy, _ = image_shift_px(ref, np.mean(under_views["bumped"], axis=0))
    assert np.hypot(dx, dy) > 1.5 * MAX_DRIFT_PX
    dx, dy, g = image_shift_px(ref, np.mean(under_views["ref2"], axis=0))
    assert np.hypot(dx, dy) < 0.5 * MAX_DRIFT_PX and g == pytest.approx(1.0, abs=0.03)
    dx, dy, g = image_shift_px(ref, 0.7 * np.mean(under_views["ref2"], axis=0))
    assert np.hypot(dx, dy) < 0.5 * MAX_DRIFT_PX and g == pytest.approx(0.7, abs=0.03)


def test_the_run_asks_for_recalibration_only_when_the_camera_moved(under_views):
    said = []
    ref = np.mean(under_views["ref"], axis=0)
    m = Maintenance(ref, notify=said.append)
    for t in range(3):
        m.check_drift(under_views["ref2"], float(t))
    assert m.recalibrate is None and not said
    m.check_drift(under_views["bumped"], 3.0)
    assert m.recalibrate is None  # one look could be a hand: confirmed by the next
    m.check_drift(under_views["bumped"], 4.0)
    assert "pwb calibrate" in m.recalibrate and said == [m.recalibrate]
    assert m.report()["recalibrate"] == m.recalibrate


def test_a_lamp_burning_out_is_reported_once_and_the_rest_used():
    from pwb.backends import open_backend
    from pwb.reconstruction.capture import capture_shadows

    said = []
    m = Maintenance(None, notify=said.append)
    with open_backend(f"twin:{SCENARIO}", resolution=(160, 120), loop=True,
                      burnt_out=(3,)) as backend:
        cap = capture_shadows(backend, lights=[2, 3, 4])
        assert cap.ok and cap.dark_lights == [3] and cap.flags == {3: ("dark",)}
        assert m.after_capture(cap, 1.0) == [3]
        assert m.after_capture(cap, 2.0) == []  # reported once
    assert len(said) == 1 and "ceiling light 3" in said[0] and "goes on" in said[0]
    assert m.report()["burnt_out"] == [{"light": 3, "t": 1.0}]
