"""Reduced accuracy check on the twin: cone and pyramid within the issue's bounds.

Same bounds as the benchmark (mean <= 0.6 %, RMS <= 0.9 %, max <= 3.5 % of the diameter),
one placement each and fewer Metro samples. Also: an object too near the desk's edge has
its cut views dropped, and the side silhouette cuts the cylinder's cap.
"""

from __future__ import annotations

import pytest

from pwb.reconstruction.evaluation import horizontal_diameter, metro
from pwb.reconstruction.reconstruct import reconstruct_from_frames
from pwb.types import LightState, Pose

pytestmark = pytest.mark.render

NAMES = ["cone", "pyramid", "cylinder"]


@pytest.fixture(scope="module")
def world(rig):
    from twin.scenario import Scenario
    from twin.world import TwinWorld

    return TwinWorld(Scenario.static(rig.path, {n: n for n in NAMES}), rig, realism=True, seed=3)


def _frames(world, name, pose, side=False):
    from twin.scenario import SceneState

    st = SceneState(0.0, {n: (pose if n == name else None) for n in NAMES}, {}, None)
    under = {k: world.render_state("under", st, LightState(ceiling=(k,)), k)[0]
             for k in range(world.rig.ceiling.count)}
    sides = [world.render_state("side", st, LightState(ceiling=(k,), side=True), k)[0]
             for k in range(world.rig.ceiling.count)] if side else None
    return under, sides


def _truth(name, pose):
    from twin.objects import ObjectLibrary

    m = ObjectLibrary.load().mesh(name).copy()
    d = horizontal_diameter(m)
    m.apply_transform(pose.matrix)
    return m, d


@pytest.mark.parametrize("name,x,y,yaw", [("cone", 0.06, -0.04, 0.5),
                                          ("pyramid", -0.05, 0.07, 0.3)])
def test_cone_and_pyramid_within_bounds(world, rig, name, x, y, yaw):
    pose = Pose.from_xy_yaw(x, y, yaw)
    frames, _ = _frames(world, name, pose)
    res, views = reconstruct_from_frames(frames, world.models["under"], rig.ceiling.positions)
    assert res.ok and res.mesh.is_watertight and len(res.views_used) == 7
    truth, d = _truth(name, pose)
    r = metro(res.mesh, truth, diameter_m=d, samples=20_000)
    assert r.mean_pct <= 0.6 and r.rms_pct <= 0.9 and r.max_pct <= 3.5, r


def test_object_at_the_desk_edge_drops_cut_views(world, rig):
    pose = Pose.from_xy_yaw(0.62, 0.0, 0.0)  # shadows from the left-hand lights leave the desk
    frames, _ = _frames(world, "cone", pose)
    res, views = reconstruct_from_frames(frames, world.models["under"], rig.ceiling.positions)
    cut = [v.light for v in views if "cut_by_desk_edge" in v.flags]
    assert cut, "no view was flagged"
    assert set(cut).isdisjoint(res.views_used)
    if not res.ok:
        assert "usable views" in res.reason


def test_side_silhouette_cuts_the_cap(world, rig):
    pose = Pose.from_xy_yaw(0.02, 0.03, 0.0)
    frames, sides = _frames(world, "cylinder", pose, side=True)
    truth, d = _truth("cylinder", pose)
    base, _ = reconstruct_from_frames(frames, world.models["under"], rig.ceiling.positions)
    cut, _ = reconstruct_from_frames(frames, world.models["under"], rig.ceiling.positions,
                                     side_frames=sides, side_model=world.models["side"])
    assert cut.extra_cones == 1 and cut.mesh.is_watertight
    r0 = metro(base.mesh, truth, diameter_m=d, samples=10_000)
    r1 = metro(cut.mesh, truth, diameter_m=d, samples=10_000)
    assert r0.max_pct > 50 and r1.max_pct < 20 and r1.mean_pct < 3


def test_empty_desk_is_refused(world, rig):
    frames, _ = _frames(world, "none", Pose())
    res, views = reconstruct_from_frames(frames, world.models["under"], rig.ceiling.positions)
    assert not res.ok and all("empty" in v.flags for v in views)
    assert "usable views" in res.reason
