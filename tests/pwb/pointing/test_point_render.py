"""Round trips on the twin: a known 3D arm, its rendered shadow and side view, back to 3D."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.pointing.tracker import PointingTracker
from pwb.types import Frame, LightState

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def scene(rig):
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path, arms=["a", "b"]), rig, realism=True, seed=7)
    k = rig.ceiling.gesture_light
    lu, ls = LightState(ceiling=(k,)), LightState(ceiling=(k,), side=True)
    empty = SceneState(0.0, {}, {}, None)
    bg_u, _ = world.render_state("under", empty, lu, 0)
    bg_s, _ = world.render_state("side", empty, ls, 0)
    return world, rig.ceiling.positions[k], lu, ls, bg_u, bg_s


def _tracker(scene, filtered=False):
    world, light, _, _, bg_u, bg_s = scene
    # the nominal models stand in for calibration here (test_point_calibration covers it)
    return PointingTracker(world.models["under"], world.models["side"], light, bg_u, bg_s,
                           filtered=filtered)


def _rays(scene, tracker, arms, index, t=0.0):
    from twin.scenario import SceneState

    world, _, lu, ls, _, _ = scene
    st = SceneState(t, {}, arms, None)
    iu, tr = world.render_state("under", st, lu, index)
    is_, _ = world.render_state("side", st, ls, index)
    tracker.update(Frame(iu, index, t, "under"))
    return tracker.update(Frame(is_, index, t + 1 / 60, "side")), tr


def _errors(ray, kp, desk_z=0.0):
    tip_e = np.linalg.norm(ray.fingertip_world - kp["fingertip"]) * 100
    d = kp["fingertip"] - kp["shoulder"]
    d = d / np.linalg.norm(d)
    dir_e = np.degrees(np.arccos(np.clip(ray.direction_world @ d, -1, 1)))
    cur_e = np.nan
    if d[2] < 0 and ray.cursor_desk is not None:
        c = kp["fingertip"] + d * (desk_z - kp["fingertip"][2]) / d[2]
        cur_e = np.linalg.norm(ray.cursor_desk[:2] - c[:2]) * 100
    return tip_e, dir_e, cur_e


def test_known_straight_arm_round_trip(scene):
    from twin.arm import ArmPose

    tracker = _tracker(scene)
    pose = ArmPose(shoulder=(0.1, -0.75, 0.45), yaw=np.radians(-10), pitch=np.radians(-25))
    (ray,), tr = _rays(scene, tracker, {"a": pose}, 1)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    tip_e, dir_e, cur_e = _errors(ray, kp)
    assert tip_e < 1.5 and dir_e < 2.0 and cur_e < 3.0
    assert ray.arm_source == "shadow_origin"


def test_accuracy_on_50_random_straight_arms(scene, rng):
    """The benchmark's check at a reduced size (same pose bounds)."""
    from twin.arm import random_arm_pose

    tracker = _tracker(scene)
    errs, refused = [], 0
    for i in range(50):
        (ray,), tr = _rays(scene, tracker, {"a": random_arm_pose(rng)}, 10 + i, t=i * 0.04)
        if not ray.ok:
            refused += 1
            continue
        kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
        errs.append(_errors(ray, kp))
    e = np.asarray(errs)
    assert refused <= 12  # degenerate geometry is refused, not scored (see REASONS)
    assert np.median(e[:, 0]) <= 1.0 and np.percentile(e[:, 0], 95) <= 2.5
    assert np.median(e[:, 1]) <= 2.0 and np.percentile(e[:, 1], 95) <= 5.0
    assert np.nanmedian(e[:, 2]) <= 3.5


def test_a_fist_is_modelled(scene):
    """A fist's pointing tip (the front of its curled middle finger, 5-6 cm below the
    knuckles the two views meet on) is found by the hand model, and the ray runs from the
    body model's shoulder (docs/pointing.md); before the model the tip was the knuckles,
    4 cm off."""
    from twin.arm import random_arm_pose

    tracker = _tracker(scene)
    rng = np.random.default_rng(21)
    errs = []
    for i in range(10):
        pose = random_arm_pose(rng, hand="fist")
        (ray,), tr = _rays(scene, tracker, {"a": pose}, 200 + i, t=i * 0.04)
        if ray.ok:
            kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
            errs.append(_errors(ray, kp) + (ray.arm_source == "shoulder_model",))
    e = np.asarray(errs)
    assert len(e) >= 8
    fists = e[e[:, 3] == 1]
    assert len(fists) >= 5  # modelled as a fist (the others: the views' tip, as before)
    assert np.median(fists[:, 0]) <= 3.0 and np.median(fists[:, 1]) <= 3.0


def test_no_arm_and_arm_in_one_view_only(scene):
    tracker = _tracker(scene)
    (ray,), _ = _rays(scene, tracker, {}, 100)
    assert not ray.ok and ray.reason == "no_arm"
    world, light, lu, ls, bg_u, bg_s = scene
    from twin.arm import ArmPose
    from twin.scenario import SceneState

    pose = ArmPose(shoulder=(0.1, -0.75, 0.45), pitch=np.radians(-20))
    st = SceneState(0.0, {}, {"a": pose}, None)
    is_, _ = world.render_state("side", st, ls, 101)
    tracker.update(Frame(bg_u, 101, 0.0, "under"))  # the shadow frame shows no arm
    (ray,) = tracker.update(Frame(is_, 101, 0.01, "side"))
    assert not ray.ok and ray.reason == "no_shadow_arm"
    iu, _ = world.render_state("under", st, lu, 102)
    tracker.update(Frame(iu, 102, 0.1, "under"))
    (ray,) = tracker.update(Frame(bg_s, 102, 0.11, "side"))  # the side camera sees none
    assert not ray.ok and ray.reason == "no_side_arm"


def test_two_arms_are_tracked_or_reported_ambiguous(scene):
    from twin.arm import ArmPose

    tracker = _tracker(scene)
    # far apart in x and in depth from the side camera: separate shadows and side blobs
    a = ArmPose(shoulder=(-0.35, -0.75, 0.45), yaw=np.radians(10), pitch=np.radians(-25))
    b = ArmPose(shoulder=(0.35, -0.75, 0.45), yaw=np.radians(-15), pitch=np.radians(-35))
    rays, tr = _rays(scene, tracker, {"a": a, "b": b}, 200)
    assert len(rays) == 2
    if all(r.ok for r in rays):
        truth = sorted((np.asarray(arm["keypoints"]["fingertip"]) for arm in tr["arms"]),
                       key=lambda p: p[0])
        for r, tip in zip(rays, truth, strict=True):
            assert np.linalg.norm(r.fingertip_world - tip) < 0.03
    else:
        assert all(r.reason == "ambiguous" for r in rays)
    # arms side by side at the same depth: the side view merges them -> never a wrong ray
    c = ArmPose(shoulder=(0.05, -0.75, 0.45), yaw=np.radians(5), pitch=np.radians(-25))
    d = ArmPose(shoulder=(-0.05, -0.75, 0.40), yaw=np.radians(-5), pitch=np.radians(-20))
    rays, tr = _rays(scene, tracker, {"a": c, "b": d}, 201)
    tips = [np.asarray(arm["keypoints"]["fingertip"]) for arm in tr["arms"]]
    for r in rays:
        assert (not r.ok and r.reason in ("ambiguous", "merged_arms")) or \
            min(np.linalg.norm(r.fingertip_world - t) for t in tips) < 0.03


def test_filtered_tracker_follows_a_moving_arm(scene):
    from dataclasses import replace

    from twin.arm import ArmPose

    tracker = _tracker(scene, filtered=True)
    base = ArmPose(shoulder=(0.0, -0.75, 0.45), pitch=np.radians(-25))
    period = 1 / 30
    last = None
    for i in range(12):
        pose = replace(base, yaw=np.radians(-20 + 3 * i))
        (ray,), tr = _rays(scene, tracker, {"a": pose}, 300 + i, t=i * period)
        last = (ray, tr)
    ray, tr = last
    assert ray.ok
    # unfiltered truth at the side frame's time is within a couple of cm of the filtered tip
    tip = np.asarray(tr["arms"][0]["keypoints"]["fingertip"])
    assert np.linalg.norm(ray.fingertip_world - tip) < 0.03


@pytest.mark.parametrize("pose_deg", [
    # shoulder (m); yaw, pitch, elbow, wrist pitch, wrist yaw, roll (deg): pointing hands
    # whose shadow looks wide (the curled fingers beside the index), no far end found
    ((-0.309, -0.754, 0.476), (30.5, -33.1, 3.0, 9.6, -1.3, -21.1)),
    ((-0.326, -0.747, 0.49), (0.3, -30.1, 1.6, 0.6, 12.5, -9.7)),
])
def test_filtering_keeps_a_wide_hands_missing_far_end(scene, pose_deg):
    """A wide hand whose far end was not found keeps the plane's cut with the filter on.

    The filter rebuilds the shadow's ``tip_desk`` (its prediction); ``ShadowArm.far_end``
    is a flag, so the rebuilt tip is not taken for the hand modelled (the light's ray tip,
    :func:`pwb.pointing.hand.light_ray_tip`). On a first frame pair the filters predict
    what they measured: the filtered ray is the unfiltered one.
    """
    from twin.arm import ArmPose

    (sx, sy, sz), angles = pose_deg
    yaw, pitch, elbow, wp, wy, roll = np.radians(angles)
    pose = ArmPose(shoulder=(sx, sy, sz), yaw=yaw, pitch=pitch, elbow=elbow, wrist_pitch=wp,
                   wrist_yaw=wy, roll=roll)
    plain, filtered = _tracker(scene), _tracker(scene, filtered=True)
    (r0,), _ = _rays(scene, plain, {"a": pose}, 400)
    (r1,), _ = _rays(scene, filtered, {"a": pose}, 400)
    arm = plain.shadow.arms[0]
    assert arm.wide_hand and not arm.far_end
    assert r0.ok and r1.ok, (r0.reason, r1.reason)
    assert np.linalg.norm(r1.fingertip_world - r0.fingertip_world) < 1e-6
    assert not filtered._shadow_at(1 / 60).arms[0].far_end


@pytest.mark.parametrize("pose_deg", [
    # bent arms whose shoulder model is not kept (the upper arm steeply down): the
    # upper-arm point's line runs 6-9 degrees off the shoulder's
    ((-0.336, -0.746, 0.496), (-38.7, -59.4, 44.8, -0.6, 5.2, 16.1)),
    ((0.265, -0.708, 0.385), (-55.1, -43.9, 59.9, -8.2, 8.2, -29.6)),
])
def test_a_bent_arm_is_anchored_through_its_elbow(scene, pose_deg):
    """The elbow model (:func:`pwb.pointing.body.elbow_ray`): the elbow where the side
    view's upper arm ends, the shoulder behind it through the upper-arm point."""
    from twin.arm import ArmPose

    (sx, sy, sz), angles = pose_deg
    yaw, pitch, elbow, wp, wy, roll = np.radians(angles)
    pose = ArmPose(shoulder=(sx, sy, sz), yaw=yaw, pitch=pitch, elbow=elbow, wrist_pitch=wp,
                   wrist_yaw=wy, roll=roll)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 410)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "elbow_model"
    assert np.linalg.norm(ray.elbow_world - kp["elbow"]) < 0.05
    tip_e, dir_e, _ = _errors(ray, kp)
    assert tip_e < 1.5 and dir_e < 4.0


def test_a_forearm_only_shadow_is_anchored_on_the_side_views_shoulder(scene):
    """The upper arm steeply down, its shadow off the desk: the shadow is the forearm's,
    and the shoulder is found in the side view (:mod:`pwb.pointing.shoulder`); the
    forearm's line ran 15-17 degrees off the shoulder's on this pose."""
    from twin.arm import ArmPose

    yaw, pitch, elbow, wp, wy, roll = np.radians((47.3, -53.9, 32.9, 14.9, 1.7, -1.7))
    pose = ArmPose(shoulder=(-0.106, -0.792, 0.458), yaw=yaw, pitch=pitch, elbow=elbow,
                   wrist_pitch=wp, wrist_yaw=wy, roll=roll)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 420)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "side_shoulder"
    assert np.linalg.norm(ray.elbow_world - kp["elbow"]) < 0.05
    tip_e, dir_e, _ = _errors(ray, kp)
    assert tip_e < 1.5 and dir_e < 4.0


def test_a_body_models_shoulder_is_moved_onto_the_side_views_shoulder(scene):
    """A bent arm (elbow 55 degrees) whose shoulder model's upper-arm axis is a few degrees
    off: the shoulder moved across the side camera's line of sight onto the side view's
    shoulder image (:func:`pwb.pointing.seen_shoulder.snapped_shoulder_ray`); without it this
    pose's ray was 7.0 degrees off here (development seed 3131, pose 48: 7.5)."""
    from twin.arm import ArmPose

    yaw, pitch, elbow, wp, wy, roll = np.radians((-41.4, -57.0, 55.4, 15.4, -0.6, 16.5))
    pose = ArmPose(shoulder=(-0.107, -0.749, 0.384), yaw=yaw, pitch=pitch, elbow=elbow,
                   wrist_pitch=wp, wrist_yaw=wy, roll=roll)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 440)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "shoulder_model"
    tip_e, dir_e, _ = _errors(ray, kp)
    # (its tip is 4 cm off on this pose, before this change too: not this test's)
    assert tip_e < 5.0 and dir_e < 3.0


def test_a_bent_arm_without_a_body_model_is_anchored_on_the_side_views_shoulder(scene):
    """Bent 58 degrees, the side view bent but neither body model fits: the shoulder on
    the side ray through the side view's shoulder image, where it passes the line from the
    tip through the upper-arm point (:func:`pwb.pointing.seen_shoulder.side_line_shoulder_ray`);
    from the upper-arm point this ray was 7.5 degrees off (development seed 3131, pose
    74)."""
    from twin.arm import ArmPose

    yaw, pitch, elbow, wp, wy, roll = np.radians((-9.1, -61.5, 58.2, 14.7, -2.2, -28.4))
    pose = ArmPose(shoulder=(-0.048, -0.719, 0.423), yaw=yaw, pitch=pitch, elbow=elbow,
                   wrist_pitch=wp, wrist_yaw=wy, roll=roll)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 450)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "side_shoulder"
    tip_e, dir_e, _ = _errors(ray, kp)
    assert tip_e < 1.5 and dir_e < 2.0


def test_a_forearm_only_shadow_whose_side_elbow_fails_takes_the_forearms_line(scene):
    """A forearm-only shadow whose side view's elbow (an end-on forearm's cut) gives no
    shoulder of an upper arm's width: the elbow on the forearm's 3D line,
    ``forearm_hand_m`` from the tip, the shoulder on the side ray through the shoulder's
    image ``upper_arm_m`` from it (:func:`pwb.pointing.shoulder.side_shoulder`, session
    10); the forearm's line was 6.1 degrees off here (2.6 now; development seed 555, bent
    pose 3: 6.1 -> 2.7)."""
    from twin.arm import ArmPose

    yaw, pitch, elbow, wp, wy, roll = np.radians((-64.0, -44.2, 33.2, 10.7, 8.2, -8.4))
    pose = ArmPose(shoulder=(-0.014, -0.796, 0.412), yaw=yaw, pitch=pitch, elbow=elbow,
                   wrist_pitch=wp, wrist_yaw=wy, roll=roll)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 324)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "side_shoulder"
    tip_e, dir_e, _ = _errors(ray, kp)
    assert tip_e < 1.5 and dir_e < 4.0


def test_a_forearm_anchor_gets_no_elbow_model(scene):
    """A forearm-only shadow (the anchor on the forearm) whose side-view shoulder is not
    found: the elbow model would run its upper arm from that forearm point (15.3 degrees
    off on this pose, development seed 3131, pose 46); the forearm's line is kept (3.6)."""
    from twin.arm import ArmPose

    yaw, pitch, elbow, wp, wy, roll = np.radians((-51.3, -63.1, 53.4, -1.4, 1.0, 10.8))
    pose = ArmPose(shoulder=(-0.213, -0.772, 0.425), yaw=yaw, pitch=pitch, elbow=elbow,
                   wrist_pitch=wp, wrist_yaw=wy, roll=roll)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 460)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "shadow_origin"
    _, dir_e, _ = _errors(ray, kp)
    assert dir_e < 6.0


def test_a_bent_arm_crossing_the_edge_obliquely_is_one_arm(scene):
    """A bent arm's shadow crosses the desk's front edge along its upper arm, 50 degrees
    off the line to its tip: across that line the border run is wider than two arms
    (``max_border_width_m``), across the stretch itself it is one arm's
    (:func:`pwb.pointing.shadow_view.shadow_on_desk`); answered, not ``ambiguous``."""
    from twin.arm import ArmPose

    yaw, pitch, elbow, wp, wy, roll = np.radians((50.7, -47.5, 40.2, -17.5, -10.5, 18.3))
    pose = ArmPose(shoulder=(0.391, -0.73, 0.492), yaw=yaw, pitch=pitch, elbow=elbow,
                   wrist_pitch=wp, wrist_yaw=wy, roll=roll)
    _assert_one_bent_arm(scene, pose, 430)


def test_a_bent_arm_entering_with_its_elbow_at_the_edge_is_one_arm(scene):
    """A bent arm whose elbow is at the desk's front edge: forearm and upper arm overlap
    there, so its shadow is wider than two arms where it enters and no one-limb stretch
    lies next to the border; 20-60 px in it is one forearm's width
    (``border_far_stretch_px``, :func:`pwb.pointing.shadow_view.shadow_on_desk`), so it
    is answered, not ``ambiguous`` (a development pose: bench_pointing bent_ on seed 7117,
    pose 10)."""
    from twin.arm import ArmPose

    pose = ArmPose(shoulder=(-0.2482, -0.7300, 0.4937), yaw=-0.44889, pitch=-1.31233,
                   elbow=0.96656, wrist_pitch=0.26187, wrist_yaw=-0.04541, roll=-0.35026)
    _assert_one_bent_arm(scene, pose, 440)


def _assert_one_bent_arm(scene, pose, index: int) -> None:
    """The pose rendered at ``index`` is answered as one arm (its border width measured
    under ``max_border_width_m``, 0.2 m), its tip within 1.5 cm and its direction 5 deg."""
    tracker = _tracker(scene)
    (ray,), tr = _rays(scene, tracker, {"a": pose}, index)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert tracker.shadow.arms[0].width_m < 0.2
    tip_e, dir_e, _ = _errors(ray, kp)
    assert tip_e < 1.5 and dir_e < 5.0


@pytest.mark.parametrize("arms", [
    # two converging arms' shadows merged into one run 20-60 px from the edge (as wide as
    # a forearm's shadow there, but its width changing along it)
    ((-0.009, -0.749, 0.419, -17.2, -33.7, 0.0), (0.111, -0.773, 0.428, 3.7, -31.4, 51.1)),
    # one arm's shadow 20-60 px from the edge with the other's beside it
    ((-0.269, -0.772, 0.473, -4.3, -38.7, 0.0), (-0.18, -0.731, 0.425, -11.7, -39.3, 0.0)),
])
def test_two_arms_side_by_side_stay_ambiguous_past_the_edge(scene, arms):
    """Two arms side by side whose shadows merge into one region touching the front edge
    once: wider there than ``max_border_width_m``, and the stretch farther in
    (``border_far_stretch_px``) is not one limb, so still ``ambiguous`` (not one ray on
    one of them)."""
    from twin.arm import ArmPose

    poses = {aid: ArmPose(shoulder=(x, y, z), yaw=np.radians(yaw), pitch=np.radians(pitch),
                          elbow=np.radians(elbow))
             for aid, (x, y, z, yaw, pitch, elbow) in zip("ab", arms, strict=True)}
    tracker = _tracker(scene)
    rays, _ = _rays(scene, tracker, poses, 441)
    assert len(tracker.shadow.arms) == 1
    assert all(not r.ok and r.reason == "ambiguous" for r in rays)


def test_a_grazing_fists_shoulder_is_taken_from_the_side_views_shoulder_image(scene):
    """A straight arm with a fist held toward the side camera: the knuckles' side ray
    meets the shadow plane at 4.5 degrees, so the fist model's shoulder, on the line from
    the upper-arm point through the knuckles, lay 12 cm off and the ray 11.6 degrees off
    here (development seed 7117, fist pose 15: 10.9); on the side view's shoulder image at
    the fist's reach (:func:`pwb.pointing.seen_shoulder.grazing_shoulder_ray`) the
    shoulder is 1.9 cm off and the ray 1.4 degrees (that seed: 1.3)."""
    from twin.arm import ArmPose

    pose = ArmPose(shoulder=(0.20377364, -0.74884822, 0.48534271), yaw=-0.8907904817816059,
                   pitch=-0.5774860173938199, elbow=0.04956929791810407,
                   wrist_pitch=-0.02394571028013165, wrist_yaw=0.20409785621439286,
                   hand="fist", roll=-0.41533509475672453)
    (ray,), tr = _rays(scene, _tracker(scene), {"a": pose}, 470)
    kp = {k: np.asarray(v) for k, v in tr["arms"][0]["keypoints"].items()}
    assert ray.ok, ray.reason
    assert ray.arm_source == "shoulder_model"
    assert ray.ray_plane_angle < 0.175
    tip_e, dir_e, _ = _errors(ray, kp)
    assert np.linalg.norm(ray.arm_world - kp["shoulder"]) < 0.05
    assert tip_e < 3.0 and dir_e < 3.0
