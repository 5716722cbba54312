"""``pwb reconstruct`` and ``pwb evaluate`` end to end."""

from __future__ import annotations

import json

import pytest
import trimesh

from pwb.cli import main


def test_evaluate_prints_metro(tmp_path, capsys):
    a = trimesh.creation.box((0.2, 0.1, 0.05))
    b = a.copy()
    b.apply_translation([0.001, 0, 0])
    a.export(tmp_path / "a.ply")
    b.export(tmp_path / "b.stl")
    assert main(["evaluate", str(tmp_path / "b.stl"), str(tmp_path / "a.ply"),
                 "--samples", "5000"]) == 0
    out = capsys.readouterr().out
    assert "largest horizontal extent, as the paper's Table 1 uses it" in out
    assert "% of bbox diagonal" in out
    row = next(line for line in out.splitlines() if line.startswith("max"))
    m, pct_size, pct_diag = (float(x) for x in row.split()[1:])
    assert m == pytest.approx(0.001, abs=2e-5)
    # size: the footprint's largest extent (its diagonal), as the paper's Table 1
    assert pct_size == pytest.approx(100 * m / (0.2 ** 2 + 0.1 ** 2) ** 0.5, rel=1e-3)
    assert pct_diag == pytest.approx(100 * m / (0.2 ** 2 + 0.1 ** 2 + 0.05 ** 2) ** 0.5,
                                     rel=1e-3)


def test_evaluate_missing_file(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "x.ply"), str(tmp_path / "y.ply")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.render
def test_reconstruct_on_the_twin(tmp_path, capsys):
    out = tmp_path / "rec"
    assert main(["reconstruct", "--out", str(out)]) == 0
    rep = json.loads((out / "hull.json").read_text())
    assert rep["lights_used"] == list(range(7)) and rep["watertight"]
    assert rep["resolution"] == [320, 240]
    for ext in ("ply", "obj", "stl", "glb"):
        assert (out / f"hull.{ext}").stat().st_size > 0
    mesh = trimesh.load(out / "hull.ply", force="mesh")
    assert mesh.is_watertight
    # the picture beside it: seven shadow panels over the hull, a real PNG
    assert rep["plot"] == "hull.png"
    import cv2

    img = cv2.imread(str(out / "hull.png"))
    assert img is not None and img.shape[1] >= 1000 and img.shape[0] >= 500
