"""``pwb design evaluate`` and ``compare``: the report folder a designer opens."""

from __future__ import annotations

import json
from pathlib import Path

from pwb.cli import main

ROOT = Path(__file__).resolve().parents[3]
REF = ROOT / "scenes" / "rigs" / "reference.toml"
RING12 = ROOT / "scenes" / "rigs" / "ring12.toml"
FAST = ["--objects", "cone,box", "--poses", "1", "--samples", "500", "--workers", "1",
        "--no-progress"]


def test_evaluate_writes_a_self_contained_report(tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["design", "evaluate", str(REF), "--out", str(out), *FAST]) == 0
    said = capsys.readouterr().out
    assert "floor mean" in said and "coverage" in said
    for name in ("report.html", "results.json", "coverage.png", "error_map.png",
                 "objects.png", "pointing.png", "rig_0.png"):
        assert (out / name).stat().st_size > 500, name
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 5 and "src=\"http" not in page
    res = json.loads((out / "results.json").read_text())["results"][0]
    assert res["lights"] == 7 and res["reconstructed"] == 2
    assert set(res["per_object"]) == {"cone", "box"}
    assert res["cost"]["capture_s"] > 0 and 0 < res["coverage"]["coverage_pct"] <= 100
    box = res["per_object"]["box"]
    assert box["cap_mm"] > 0 and box["side"]["ok"]


def test_compare_uses_the_same_poses_and_says_whether_it_matters(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["design", "compare", str(REF), str(RING12), "--out", str(out), *FAST]) == 0
    said = capsys.readouterr().out
    assert "ring12 - reference (floor)" in said
    data = json.loads((out / "results.json").read_text())
    a, b = data["results"]
    assert a["poses_by_object"] == b["poses_by_object"]
    c = data["comparison"][0]["floor"]
    assert c["n"] == 2 and isinstance(c["exceeds_spread"], bool)
    assert (out / "rig_1.png").is_file()


def test_a_layout_that_cannot_see_the_desk_is_reported(tmp_path, capsys):
    far = tmp_path / "far.toml"
    far.write_text(f'extends = "{REF}"\nname = "far"\n[ceiling_lights]\nradius = 30.0\n'
                   "height = 1.2\n")
    out = tmp_path / "far"
    assert main(["design", "evaluate", str(far), "--out", str(out), *FAST]) == 0
    said = capsys.readouterr().out
    assert "floor mean - %" in said and "reconstructed 0/2" in said
    res = json.loads((out / "results.json").read_text())["results"][0]
    assert res["floor_mean_pct"] is None and res["coverage_pct"] == 0


def test_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["design", "evaluate", str(REF), "--objects", "teapot", "--out",
                 str(tmp_path)]) == 2
    assert "teapot" in capsys.readouterr().err
    assert main(["design", "sweep", str(tmp_path / "missing.toml")]) == 2
    assert main(["design", "evaluate", str(REF), "--address", "auto", "--out",
                 str(tmp_path)]) == 2
