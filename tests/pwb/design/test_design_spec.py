"""Sweep specs: what a spec may say, and the refusals that name the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from pwb.design.layout import overrides_for
from pwb.design.rigfile import read_flat, write_rig
from pwb.design.spec import load_spec
from pwb.errors import ConfigError

ROOT = Path(__file__).resolve().parents[3]
REF = ROOT / "scenes" / "rigs" / "reference.toml"

GOOD = f'''
base = "{REF}"
method = "grid"
[evaluate]
objects = ["cone"]
poses = 1
[constraints]
lights_max = 8
[space]
"ceiling_lights.count" = [6, 7]
"ceiling_lights.radius" = {{ min = 0.8, max = 1.2, steps = 3 }}
'''


def _spec(tmp_path, text):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


def test_good_spec_and_its_grid(tmp_path):
    from pwb.design.sweep import grid_params

    s = load_spec(_spec(tmp_path, GOOD))
    g = grid_params(s)
    assert len(g) == 6 and g[0] == {"ceiling_lights.count": 6, "ceiling_lights.radius": 0.8}


@pytest.mark.parametrize("text, field", [
    (GOOD + 'colour = "red"\n', "colour"),
    (GOOD.replace('"ceiling_lights.count"', '"ceiling_lights.colour"'),
     "space.ceiling_lights.colour"),
    (GOOD.replace("[evaluate]", "[evaluate]\nposes_per_object = 2"),
     "evaluate.poses_per_object"),
    (GOOD.replace("lights_max = 8", "lights_maximum = 8"), "constraints.lights_maximum"),
    (GOOD.replace("min = 0.8, max = 1.2", "min = 1.2, max = 0.8"),
     "space.ceiling_lights.radius"),
    (GOOD.replace("[6, 7]", "[]"), "space.ceiling_lights.count"),
    (GOOD.replace("lights_max = 8", "lights_max = 5"), "constraints.lights_max"),
    (GOOD.replace("lights_max = 8", "lights_min = 9"), "constraints.lights_min"),
    (GOOD.replace("lights_max = 8", "coverage_min_pct = 120"), "constraints.coverage_min_pct"),
    (GOOD.replace('method = "grid"', 'method = "annealing"'), "method"),
    (GOOD.replace('["cone"]', '["teapot"]'), "evaluate.objects"),
    (GOOD + '"ceiling_lights.height" = { min = 0.5, max = 2.0 }\n',
     "space.ceiling_lights.height"),
])
def test_bad_specs_are_refused_with_the_field_named(tmp_path, text, field):
    with pytest.raises(ConfigError) as e:
        load_spec(_spec(tmp_path, text))
    assert field in str(e.value)


def test_layout_overrides_are_rig_files_pwb_reads(tmp_path):
    """A mixed layout (two rings, one lamp overhead, one lamp moved) and a camera change
    become a rig file that extends the reference and loads like any other."""
    from pwb.rig import load_rig

    flat = read_flat(REF)
    over = overrides_for({"lights": 7, "ring2.count": 2, "ring2.radius": 0.4,
                          "ring2.height": 2.2, "overhead": 1, "light.0.x": 0.05,
                          "under_camera.resolution": (640, 480),
                          "side_camera.position.z": 0.6}, flat)
    path = write_rig(tmp_path / "rigs" / "mixed.toml", REF, over, name="mixed")
    text = path.read_text()
    assert text.startswith('extends = "') and "reference.toml" in text
    rig = load_rig(path)
    assert rig.ceiling.count == 7 and rig.under_camera.width == 640
    assert rig.side_camera.position[2] == 0.6
    assert rig.ceiling.positions[0, 0] == pytest.approx(0.05)
    assert rig.ceiling.positions[6].tolist() == [0.0, 0.0, 2.0]
    ring = overrides_for({"ceiling_lights.radius": 1.3}, flat)
    assert ring == {"ceiling_lights": {"count": 7, "radius": 1.3, "height": 2.0,
                                       "start_angle": -90.0}}
    with pytest.raises(ConfigError, match="ring 1"):
        overrides_for({"lights": 3, "ring2.count": 3}, flat)
