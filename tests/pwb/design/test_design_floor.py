"""The designer's floor, coverage, pointing and cost on real meshes and rigs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from pwb.design.coverage import coverage_map
from pwb.design.evaluate import summarise
from pwb.design.floor import floor_unit, metro_cached
from pwb.design.objects import OBJECT_LIFT_M, PoseSpec, diameter_m, draw_pose, placed_mesh
from pwb.design.pointing import pointing_coverage
from pwb.design.rigfile import merge, read_flat, rig_from_flat

ROOT = Path(__file__).resolve().parents[3]
REF = ROOT / "scenes" / "rigs" / "reference.toml"


@pytest.fixture(scope="module")
def flat():
    return read_flat(REF)


def _task(flat, name, x, y, yaw_deg, i=0, samples=4000, side=False):
    return {"rig": flat, "object": name, "pose": {"x": x, "y": y, "yaw_deg": yaw_deg,
                                                  "index": i},
            "seed": i, "samples": samples, "side": side}


def test_lift_matches_the_twin():
    from twin.scene import OBJECT_LIFT_M as twin_lift

    assert OBJECT_LIFT_M == twin_lift


def test_floor_agrees_with_bench_reconstruction(flat):
    """At the benchmark's own poses, the designer's floor is the benchmark's: the same
    solid as its ``_floor`` (exact shadows, same lights), its scores and the committed
    figures within Metro's sampling noise (the benchmark used 100,000 samples, this
    4,000)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_reconstruction as br

    from pwb.design.truth import exact_views, view_region
    from pwb.reconstruction.evaluation import metro
    from pwb.reconstruction.hull import visual_hull
    from pwb.rig import load_rig

    rig = load_rig(REF)
    committed = json.loads((ROOT / "benchmarks/results/reconstruction.json").read_text())
    for name in ("cone", "pyramid"):
        entry = committed["meta"]["objects"][name]
        ours = []
        for i, run in enumerate(entry["runs"]):
            x, y, yaw = run["pose"]
            r = floor_unit(_task(flat, name, x, y, yaw, i))
            assert r["ok"] and len(r["views_used"]) == 7
            ours.append(r["mean_pct"])
            if i == 0:  # the benchmark's own floor function on the same pose
                truth = placed_mesh(name, PoseSpec(x, y, np.radians(yaw), i), OBJECT_LIFT_M)
                hull = br._floor(truth, rig).mesh
                # the same solid (the designer's shadows are Clipper2's union, the
                # benchmark's GEOS's: equal to 1e-8 m, triangulated apart) ...
                ours_hull = visual_hull(exact_views(truth, rig.ceiling.positions,
                                                    view_region(rig)), rig.ceiling.positions)
                assert ours_hull.mesh.volume == pytest.approx(hull.volume, rel=1e-6)
                assert np.allclose(ours_hull.mesh.bounds, hull.bounds, atol=1e-7)
                # ... so the same scores to Metro's sampling noise (the samples fall on
                # other triangles of the same surface)
                theirs = metro(hull, truth, diameter_m=diameter_m(name), samples=4000, seed=i)
                assert r["mean_pct"] == pytest.approx(theirs.mean_pct, rel=0.03)
                assert r["max_pct"] == pytest.approx(theirs.max_pct, rel=0.03)
        assert np.mean(ours) == pytest.approx(entry["floor_mean_pct"], rel=0.05)


def test_metro_cached_equals_metro():
    from pwb.reconstruction.evaluation import metro

    truth = placed_mesh("box", PoseSpec(0.1, -0.05, 0.7, 0), OBJECT_LIFT_M)
    rec = truth.copy()
    rec.apply_scale(1.03)
    a = metro(rec, truth, diameter_m=0.14, samples=1500, seed=3)
    key = ("box", 0.1, -0.05, 0.7, OBJECT_LIFT_M)
    b = metro_cached(rec, key, diameter_m=0.14, samples=1500, seed=3, index_samples=200_000)
    assert (a.mean_m, a.rms_m, a.max_m) == (b.mean_m, b.rms_m, b.max_m)
    # the designer's smaller distance index: the same figures to well under Metro's noise
    c = metro_cached(rec, key, diameter_m=0.14, samples=1500, seed=3)
    assert c.mean_m == pytest.approx(a.mean_m, rel=1e-3)
    assert c.max_m == pytest.approx(a.max_m, rel=1e-2)


def test_blind_spot_cap_over_a_flat_top_and_the_side_cut(flat):
    r = floor_unit(_task(flat, "cylinder", 0.0, 0.0, 0.0, samples=1500, side=True))
    assert r["ok"] and r["flat_top_m2"] > 0.02
    assert r["cap_mm"] > 50  # seven lights at 63 deg leave a tall cap over the top
    assert r["side"]["ok"] and r["side"]["cap_mm"] < 0.5 * r["cap_mm"]
    cone = floor_unit(_task(flat, "cone", 0.0, 0.0, 0.0, samples=1500))
    assert cone["flat_top_m2"] == 0 and abs(cone["cap_mm"]) < 2


def test_lights_that_cannot_see_the_desk_are_reported_not_scored(flat):
    """Lamps far outside the desk: every shadow leaves the camera's view; nothing is
    reconstructed, the layout scores None (never 0 error) and its coverage is 0."""
    far = merge(flat, {"ceiling_lights": {"radius": 30.0, "height": 1.2}})
    r = floor_unit(_task(far, "cone", 0.0, 0.0, 0.0))
    assert not r["ok"] and "usable views" in r["reason"]
    assert "mean_pct" not in r and set(r["dropped"]) == {str(k) for k in range(7)}
    s = summarise([r], ["cone"])
    assert s["floor_mean_pct"] is None and s["reconstructed_pct"] == 0
    assert s["per_object"]["cone"]["mean_pct"] is None
    assert coverage_map(rig_from_flat(far)).coverage_pct == 0.0


def test_coverage_map_reference_and_lower_ring(flat):
    ref = coverage_map(rig_from_flat(flat), 0.3)
    assert ref.counts.shape == (60, 80) and ref.counts.max() == 7
    assert 50 < ref.coverage_pct < 100
    # the desk centre sees every light; the corners fewer than the hull needs
    assert ref.counts[30, 40] == 7 and not ref.reconstructable[0, 0]
    flat_post = coverage_map(rig_from_flat(flat), 0.0, 0.0)
    assert flat_post.coverage_pct == 100.0  # a flat object's shadow is itself
    low = coverage_map(rig_from_flat(merge(flat, {"ceiling_lights": {"height": 1.2}})), 0.3)
    assert low.coverage_pct < ref.coverage_pct  # longer shadows leave the view sooner


def test_pointing_coverage_reference_and_a_blind_side_camera(flat):
    ref = pointing_coverage(rig_from_flat(flat))
    assert ref["poses"] == 64 and ref["pointing_pct"] > 90
    away = merge(flat, {"side_camera": {"target": [3.0, 0.0, 0.4]}})  # looking away
    assert pointing_coverage(rig_from_flat(away))["side_ok_pct"] == 0


def test_poses_fit_on_the_desk_and_are_reproducible():
    a = [draw_pose("watering_can", i, 7, (0.8, 0.6)) for i in range(20)]
    b = [draw_pose("watering_can", i, 7, (0.8, 0.6)) for i in range(20)]
    assert a == b
    for p in a:
        m = placed_mesh("watering_can", p)
        assert np.all(np.abs(m.vertices[:, 0]) <= 0.8 + 1e-9)
        assert np.all(np.abs(m.vertices[:, 1]) <= 0.6 + 1e-9)
