"""The calibration folder: round trip, sections kept, versions and resolutions checked."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pwb.calibration.store import (
    Calibration,
    Section,
    check_resolution,
    load_calibration,
    save_calibration,
    update_section,
)
from pwb.errors import ConfigError


def test_round_trip_and_update_keeps_other_sections(tmp_path, rig):
    model = rig.under_camera.model()
    bg = np.random.default_rng(0).random((240, 320)).astype(np.float32)
    cal = Calibration("reference", {"under": Section({"model": model.to_dict()}, {"bg": bg})})
    save_calibration(tmp_path, cal)
    update_section(tmp_path, "side", Section({"model": rig.side_camera.model().to_dict()}))
    back = load_calibration(tmp_path)
    assert set(back.sections) == {"under", "side"}
    assert np.array_equal(back.section("under").arrays["bg"], bg)
    assert np.allclose(back.section("under").camera_model().K, model.K)
    assert not list(tmp_path.glob("*.tmp"))


def test_errors_say_what_to_do(tmp_path, rig):
    with pytest.raises(ConfigError, match="pwb calibrate"):
        load_calibration(tmp_path / "none")
    save_calibration(tmp_path, Calibration("r", {"under": Section(
        {"model": rig.under_camera.model().to_dict()})}))
    cal = load_calibration(tmp_path)
    with pytest.raises(ConfigError, match="lights"):
        cal.section("lights")
    with pytest.raises(ConfigError, match="640x480"):
        check_resolution(cal.section("under"), 640, 480)
    meta = json.loads((tmp_path / "calibration.json").read_text())
    meta["version"] = 99
    (tmp_path / "calibration.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="version"):
        load_calibration(tmp_path)
