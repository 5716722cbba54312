"""The rig file: the reference loads, another rig changes what follows, bad fields are named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pwb.errors import ConfigError
from pwb.rig import load_rig

REF = Path("scenes/rigs/reference.toml")


def test_reference_rig_geometry(rig):
    assert rig.desk.width == pytest.approx(1.60) and rig.desk.depth == pytest.approx(1.20)
    assert rig.ceiling.count == 7
    r = np.linalg.norm(rig.ceiling.positions[:, :2], axis=1)
    assert np.allclose(r, 1.0) and np.allclose(rig.ceiling.positions[:, 2], 2.0)
    under = rig.under_camera.model()
    assert (under.width, under.height) == (320, 240)
    # the image spans the desk: corners land on the image corners, front edge on top
    corners = np.array([[-0.8, -0.6, 0], [0.8, -0.6, 0], [0.8, 0.6, 0], [-0.8, 0.6, 0]])
    uv = under.project(corners)
    assert np.allclose(uv, [[-0.5, -0.5], [319.5, -0.5], [319.5, 239.5], [-0.5, 239.5]])
    # about 5 mm a pixel
    assert rig.desk.width / under.width == pytest.approx(0.005)
    # side camera: right of the desk, the front edge on the left of its image
    side = rig.side_camera.model()
    front, back = side.project(np.array([[0, -0.5, 0.3], [0, 0.5, 0.3]]))
    assert front[0] < side.width / 2 < back[0]


def test_another_rig_file_changes_everything_that_follows(tmp_path):
    text = REF.read_text().replace("count = 7", "count = 12").replace(
        "resolution = [320, 240]        #", "resolution = [640, 480]        #")
    p = tmp_path / "rig12.toml"
    p.write_text(text)
    rig = load_rig(p)
    assert rig.ceiling.count == 12
    assert rig.under_camera.model().width == 640
    assert rig.under_camera.model().K[0, 0] == pytest.approx(400.0)


def _broken(tmp_path, old, new) -> Path:
    text = REF.read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,field", [
    ("width = 1.60", "width = -1.6", "[desk].width"),
    ("width = 1.60", "width = \"wide\"", "[desk].width"),
    ("count = 7", "count = 7.5", "[ceiling_lights].count"),
    ("position = [0.0, 0.0, -1.0]", "position = [0.0, 0.0, 1.0]", "[under_camera].position"),
    ("resolution = [320, 240]        #", "resolution = [320]        #",
     "[under_camera].resolution"),
    ("[sensor]", "[sensr]", "[sensor]"),
])
def test_malformed_rig_names_file_field_and_fix(tmp_path, old, new, field):
    p = _broken(tmp_path, old, new)
    with pytest.raises(ConfigError) as e:
        load_rig(p)
    msg = str(e.value)
    assert str(p) in msg and field in msg and "Fix:" in msg


def test_missing_and_non_toml_rig(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_rig(tmp_path / "nope.toml")
    p = tmp_path / "x.toml"
    p.write_text("[desk\nwidth = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_rig(p)


def test_rigs_extend_the_reference():
    r640 = load_rig("scenes/rigs/reference_640.toml")
    assert (r640.under_camera.width, r640.under_camera.height) == (640, 480)
    assert r640.desk.width == pytest.approx(1.6) and r640.ceiling.count == 7
    r12 = load_rig("scenes/rigs/ring12.toml")
    assert r12.ceiling.count == 12
    assert np.allclose(np.linalg.norm(r12.ceiling.positions[:, :2], axis=1), 1.2)


def test_extends_a_missing_base(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('extends = "nothere.toml"\n')
    with pytest.raises(ConfigError, match="extends"):
        load_rig(p)
