"""Scenario files: parsing, interpolation, and errors that name the field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pwb.errors import ConfigError
from twin.scenario import load_scenario

HEAD = """
name = "t"
rig = "{rig}"
duration = 4.0
[[objects]]
id = "c"
mesh = "cone"
[[arms]]
id = "a"
"""


def _write(tmp_path, body: str) -> Path:
    rig = Path("scenes/rigs/reference.toml").resolve()
    p = tmp_path / "s.toml"
    p.write_text(HEAD.format(rig=rig) + body)
    return p


def test_demo_scenario_loads():
    sc = load_scenario("scenes/scenarios/demo.toml")
    assert sc.duration > 0 and sc.objects and sc.arms
    st = sc.state_at(4.0)
    assert st.lights is not None and st.lights.under
    assert all(p is None for p in st.arms.values())


def test_object_keyframes_interpolate_and_remove(tmp_path):
    p = _write(tmp_path, """
[[events]]
t = 1.0
object = "c"
place = { x = 0.0, y = 0.0, yaw = 0 }
[[events]]
t = 2.0
object = "c"
move = { x = 0.2, y = 0.1, yaw = 90 }
[[events]]
t = 3.0
object = "c"
remove = true
""")
    sc = load_scenario(p)
    assert sc.state_at(0.5).objects["c"] is None
    mid = sc.state_at(1.5).objects["c"]
    assert np.allclose(mid.t, [0.1, 0.05, 0.0])
    assert math.atan2(mid.R[1, 0], mid.R[0, 0]) == pytest.approx(math.radians(45))
    assert np.allclose(sc.state_at(2.5).objects["c"].t, [0.2, 0.1, 0])
    assert sc.state_at(3.5).objects["c"] is None


def test_arm_keyframes_in_degrees(tmp_path):
    p = _write(tmp_path, """
[[events]]
t = 0.0
arm = "a"
pose = { shoulder = [0, -0.75, 0.45], yaw = 0, pitch = -20 }
[[events]]
t = 2.0
arm = "a"
pose = { shoulder = [0, -0.75, 0.45], yaw = 40, pitch = -20, hand = "fist" }
""")
    sc = load_scenario(p)
    a = sc.state_at(1.0).arms["a"]
    assert a.yaw == pytest.approx(math.radians(20))
    assert sc.state_at(2.0).arms["a"].hand == "fist"


@pytest.mark.parametrize("body,field", [
    ('[[events]]\nt = 9.0\nobject = "c"\nplace = { x = 0, y = 0 }\n', "events[0].t"),
    ('[[events]]\nt = 1.0\nobject = "zz"\nplace = { x = 0, y = 0 }\n', "events[0].object"),
    ('[[events]]\nt = 1.0\nobject = "c"\nmove = { x = 0, y = 0 }\n', "events[0].move"),
    ('[[events]]\nt = 1.0\narm = "a"\npose = { shoulder = [0, 0] }\n', "events[0].pose.shoulder"),
    ('[[events]]\nt = 1.0\narm = "a"\npose = { shoulder = [0, 0, 0.4], hand = "claw" }\n',
     "events[0].pose.hand"),
    ('[[events]]\nt = 1.0\nlights = { ceiling = 0, under = true }\n', "events[0].lights"),
    ('[[events]]\nt = 1.0\nwave = true\n', "events[0]"),
])
def test_malformed_scenario_names_field(tmp_path, body, field):
    with pytest.raises(ConfigError) as e:
        load_scenario(_write(tmp_path, body))
    assert field in str(e.value) and "Fix:" in str(e.value) and "s.toml" in str(e.value)


def test_missing_rig_and_duration(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('rig = "nope.toml"\nduration = 1.0\n')
    with pytest.raises(ConfigError, match="rig"):
        load_scenario(p)
    p.write_text(f'rig = "{Path("scenes/rigs/reference.toml").resolve()}"\n')
    with pytest.raises(ConfigError, match="duration"):
        load_scenario(p)
