"""Export: every format loads back with the same geometry; faces coloured by normal."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from pwb.reconstruction.export import export_mesh, normal_colours


def test_export_round_trip(tmp_path):
    mesh = trimesh.creation.box((0.1, 0.2, 0.05))
    paths = export_mesh(mesh, tmp_path, report={"lights_used": [0, 1, 2]})
    assert set(paths) == {"ply", "obj", "stl", "gltf", "json"}
    for fmt in ("ply", "obj", "stl", "gltf"):
        back = trimesh.load(paths[fmt], force="mesh")
        assert abs(back.volume - mesh.volume) < 1e-9, fmt
    rep = json.loads(paths["json"].read_text())
    assert rep["lights_used"] == [0, 1, 2] and rep["watertight"]
    ply = trimesh.load(paths["ply"], force="mesh")
    up = np.argmax(ply.face_normals[:, 2])
    assert tuple(ply.visual.face_colors[up][:3]) == (128, 128, 255)


def test_normal_colours():
    mesh = trimesh.creation.box((1, 1, 1))
    c = normal_colours(mesh)
    n = mesh.face_normals
    assert np.allclose(c[:, :3] / 255.0, (n + 1) / 2, atol=1 / 255)


def test_an_unknown_format_writes_nothing(tmp_path):
    import trimesh

    from pwb.errors import ConfigError
    from pwb.reconstruction.export import export_mesh

    with pytest.raises(ConfigError, match="choose from"):
        export_mesh(trimesh.creation.box(), tmp_path / "out", formats=("ply", "fbx"))
    assert not (tmp_path / "out").exists()
