"""Light calibration through a backend: the rod on each mark, then every light fitted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pwb.calibration.inputs import light_positions
from pwb.cli import main
from pwb.cli.reconstruction import parse_marks
from pwb.errors import ConfigError, PwbError
from pwb.reconstruction.lights_session import DEFAULT_MARKS_XY, changed_fraction

SCENARIO = "scenes/scenarios/calibrate_lights.toml"


def test_marks_are_parsed_or_refused_with_the_fix():
    assert parse_marks(None) == (list(DEFAULT_MARKS_XY), None)
    assert parse_marks("-0.25,-0.18; 0,0") == ([(-0.25, -0.18), (0.0, 0.0)], None)
    assert parse_marks("recover:5") == (None, 5)
    for bad in ("1,2,3", "a,b", "recover:x", ""):
        with pytest.raises(PwbError, match="--marks"):
            parse_marks(bad)


def test_changed_fraction():
    """Counted on 4 x 4 block means: a changed patch counts, pixel noise does not."""
    rng = np.random.default_rng(0)
    a = np.full((40, 40), 0.5, np.float32)
    b = a.copy()
    b[0:8, 0:8] = 0.1  # four blocks of a hundred
    assert changed_fraction(a, b) == pytest.approx(0.04)
    noisy = a + rng.normal(0, 0.05, a.shape).astype(np.float32)  # ~3 sigma per pixel at 0.15
    assert changed_fraction(a, noisy) == 0.0
    with pytest.raises(ValueError, match="smaller than one"):
        changed_fraction(a[:2, :2], b[:2, :2])


def test_light_positions_fall_back_to_nominal_and_check_the_count(tmp_path, rig):
    from pwb.calibration.store import Section, update_section

    pos, src = light_positions(tmp_path, rig)
    assert np.array_equal(pos, rig.ceiling.positions) and "nominal" in src
    update_section(tmp_path, "lights", Section({"positions": [[0, 0, 2.0]] * 3}))
    with pytest.raises(ConfigError, match="calibrate-lights"):
        light_positions(tmp_path, rig)


@pytest.mark.render
def test_moved_lamps_are_found_within_1cm(tmp_path, rig):
    """The twin renders with lamps up to 5 cm from where the rig file says; the session
    (placement detection, checked capture, rod fit) finds each within 1 cm of where it is."""
    from pwb.backends import open_backend
    from pwb.reconstruction.lights_session import run_light_calibration
    from pwb.rig import load_rig

    rng = np.random.default_rng(7)
    true = rig.ceiling.positions + rng.uniform(-0.05, 0.05, rig.ceiling.positions.shape)
    moved = tmp_path / "moved.toml"
    moved.write_text(f'extends = "{rig.path}"\n[ceiling_lights]\npositions = {true.tolist()}\n')
    assert np.allclose(load_rig(moved).ceiling.positions, true)
    with open_backend(f"twin:{SCENARIO}", render_rig=moved) as backend:
        cal, session = run_light_calibration(backend, backend.nominal_models["under"])
    assert cal.ok, cal.reason
    assert len(session.placements) == 9 and all(len(p) == 7 for p in session.placements)
    err = np.linalg.norm(cal.positions - true, axis=1)
    assert err.max() < 0.01, f"errors (mm): {np.round(err * 1e3, 1)}"
    assert np.linalg.norm(rig.ceiling.positions - true, axis=1).max() > 0.03  # really moved


@pytest.mark.render
def test_calibrate_lights_then_reconstruct_uses_them(tmp_path, capsys):
    cal_dir, out = tmp_path / "cal", tmp_path / "rec"
    assert main(["calibrate-lights", f"twin:{SCENARIO}", "--out", str(cal_dir)]) == 0
    meta = json.loads((cal_dir / "calibration.json").read_text())
    data = meta["sections"]["lights"]["data"]
    assert len(data["positions"]) == 7 and max(data["shift_m"]) < 0.01  # twin: nominal = true
    assert main(["reconstruct", "--calibration", str(cal_dir), "--out", str(out),
                 "--no-plot"]) == 0
    rep = json.loads((out / "hull.json").read_text())
    assert "calibrate-lights" in rep["light_positions_source"]
    assert rep["camera_model_source"] == "under: nominal, side: nominal"  # no such sections
    assert np.allclose(rep["light_positions_m"]["0"], data["positions"][0])
    assert "stand the rod on mark 8" in capsys.readouterr().out



@pytest.mark.render
def test_a_dark_light_0_hands_the_watch_to_the_next_light(rig):
    """Light 0 burnt out: the placement watch moves to light 1; light 0's views are dropped
    (dark) at every mark, so it stays uncalibrated and the calibration says so."""
    from pwb.backends import open_backend
    from pwb.reconstruction.lights_session import run_light_calibration

    with open_backend(f"twin:{SCENARIO}", burnt_out=(0,)) as backend:
        cal, session = run_light_calibration(backend, backend.nominal_models["under"])
    assert len(session.placements) == 9
    assert all(0 not in p and d.get(0) for p, d in zip(session.placements, session.dropped,
                                                         strict=True))
    assert not cal.ok and "light 0" in cal.reason and not cal.calibrated[0]
    assert cal.calibrated[1:].all()


def test_wait_refuses_a_scene_that_never_settles_with_a_shadow(rig):
    """A test double (said here): a camera showing an empty, lit desk forever; the watch
    gives up after its frame budget with what to do, instead of hanging."""
    from pwb.backends import Backend
    from pwb.reconstruction.lights_session import wait_for_new_placement
    from pwb.types import Frame

    class Lights:
        count = 7

        def set_ceiling(self, k):
            pass

    class EmptyDesk:
        name, width, height, i = "under", 160, 120, 0

        def read(self):
            self.i += 1
            return Frame(np.full((120, 160), 0.5, np.float32), self.i, self.i / 30, "under"), {}

    b = Backend({"under": EmptyDesk()}, Lights(), rig=rig, frame_period=1 / 30,
                clock=lambda: 0.0)
    with pytest.raises(PwbError, match="stand still at a new place"):
        wait_for_new_placement(b, None, max_frames=60)
