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


def test_stray_temporaries_of_killed_writers_are_cleaned_and_old_files_kept(tmp_path, rig):
    """A writer killed mid-write leaves ``.NAME.*.tmp`` beside the file (the old file is
    intact); the next writer of the folder removes them, under the folder's lock."""
    model = rig.under_camera.model()
    bg = np.zeros((240, 320), np.float32)
    save_calibration(tmp_path, Calibration("r", {"under": Section({"model": model.to_dict()},
                                                                  {"bg": bg})}))
    strays = [tmp_path / ".calibration.json.k1ll3d.tmp", tmp_path / ".under.npz.k1ll3d.tmp"]
    for p in strays:
        p.write_bytes(b"half a file")
    assert load_calibration(tmp_path).section("under").arrays["bg"].shape == (240, 320)
    update_section(tmp_path, "under", Section({"model": model.to_dict()}, {"bg": bg + 1}))
    assert not any(p.exists() for p in strays)
    assert load_calibration(tmp_path).section("under").arrays["bg"][0, 0] == 1
