"""Any mesh in, its truth out (issue 16.5): a scenario's mesh in any format trimesh reads
(OFF here) with its units and origin stated; ``pwb render`` writes the placed true mesh."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from pwb.errors import ConfigError
from twin.objects import MESH_SUFFIXES, load_mesh, place_mesh
from twin.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _box_off_mm(path):
    """A 60 x 40 x 30 mm box, its corner at the file's origin, written as OFF in mm."""
    box = trimesh.creation.box((60.0, 40.0, 30.0))
    box.apply_translation([30.0, 20.0, 15.0])
    path.write_text(trimesh.exchange.off.export_off(box))
    return path


def _scenario(tmp_path, mesh_line, root):
    p = tmp_path / "mine.toml"
    p.write_text(f'rig = "{root}/scenes/rigs/reference.toml"\nduration = 0.1\nfps = 30.0\n'
                 f'[[objects]]\nid = "mine"\n{mesh_line}\n'
                 '[[events]]\nt = 0.0\nlights = { under = true }\n'
                 '[[events]]\nt = 0.0\nobject = "mine"\n'
                 'place = { x = 0.1, y = -0.05, yaw = 90 }\n')
    return p


def test_formats_include_off():
    assert {".off", ".ply", ".obj", ".stl", ".glb"} <= set(MESH_SUFFIXES)


def test_units_and_origin(tmp_path):
    m = load_mesh(_box_off_mm(tmp_path / "box.off"))
    assert m.extents == pytest.approx([60, 40, 30])
    p = place_mesh(m, units="mm", origin="base_centre")
    assert p.extents == pytest.approx([0.06, 0.04, 0.03])
    assert p.bounds[0] == pytest.approx([-0.03, -0.02, 0.0])
    assert place_mesh(m, units="mm").bounds[0] == pytest.approx([0, 0, 0])


def test_scenario_rejects_unknown_units(tmp_path):
    _box_off_mm(tmp_path / "box.off")
    p = _scenario(tmp_path, 'mesh = "box.off"\nunits = "furlong"', ROOT)
    with pytest.raises(ConfigError, match="units"):
        load_scenario(p)


@pytest.mark.render
def test_render_writes_placed_truth(tmp_path):
    from pwb.cli import main

    _box_off_mm(tmp_path / "box.off")
    p = _scenario(tmp_path, 'mesh = "box.off"\nunits = "mm"\norigin = "base_centre"',
                  ROOT)
    sc = load_scenario(p)
    assert sc.object_specs["mine"] == {"units": "mm", "origin": "base_centre"}
    out = tmp_path / "rec"
    assert main(["render", str(p), "--out", str(out), "--frames", "1", "--no-exr",
                 "--quiet"]) == 0
    index = json.loads((out / "truth_meshes" / "meshes.json").read_text())
    assert index["mine"]["pose_t_m"][:2] == pytest.approx([0.1, -0.05])
    placed = trimesh.load(out / "truth_meshes" / "mine.ply", force="mesh")
    # yawed 90 degrees: 40 x 60 mm on the desk, centred at the pose, lifted 0.5 mm
    assert placed.extents == pytest.approx([0.04, 0.06, 0.03], abs=1e-6)
    assert placed.bounds[0] == pytest.approx([0.08, -0.08, 5e-4], abs=1e-6)
    assert np.isclose(placed.volume, 0.06 * 0.04 * 0.03, rtol=1e-5)
