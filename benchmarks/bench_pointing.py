"""Accuracy and speed of deictic pointing on the twin (issues 4 and 16).

Run: ``python benchmarks/bench_pointing.py [--quick] [--out FILE]``. Writes
``benchmarks/results/pointing.json``.

1. The side camera is calibrated first, as ``pwb calibrate-side`` does it, by playing
   ``scenes/scenarios/calibrate_side.toml`` (chessboards) through the twin backend; the
   under-desk camera uses the backend's nominal model. Realism is on throughout.
2. Random arm poses over the reachable desk (``twin.arm.random_arm_pose``), drawn from
   ``POSE_SEED``, a seed the pipeline was never tuned on: straight and bent arms, pointing
   hand, flat hand, fist. Each pose is rendered once per camera (shadow frame under the
   gesture light, side frame under it and the side spotlight) before any timing; the
   empty-desk backgrounds are rendered the same way without the arm.
3. Each pair is triangulated by :class:`pwb.pointing.PointingTracker` (unfiltered: the
   poses are independent) and compared with the truth of the pointing model
   (``docs/pointing.md``): the distance to the hand's pointing tip (index tip, middle tip,
   front of the fist: ``twin.arm.arm_keypoints``), the angle to the shoulder->tip line, and
   the cursor against that line's intersection with the glass. Refused pairs (a reason
   instead of a ray) are counted, not scored.
4. Two users (``two_arm_``): short sequences of two arms moving side by side
   (``twin.arm.random_two_arm_sequence``; their bodies merge in the side view), one
   tracker per sequence. Each truth arm is matched to the answered ray nearest its tip; an
   arm-frame is answered when its ray is ok, has an id no other ray of that frame has, and
   lies within ``TWO_ARM_MATCH_M`` of it. ``two_arm_id_swaps`` counts arms whose id changed
   within a sequence; ``two_arm_ambiguous_fraction`` the arm-frames refused as ambiguous.
   With ``--two-alone`` every arm of every two-user frame is also rendered alone (a one-arm
   world) and tracked on its own: ``meta.two_arm_alone`` holds what the same arm-frames
   give without the other user, and the p95 with every arm-frame that is worse in the
   two-user frame (by more than 0.5 degrees) given its alone error.
5. Speed: the filtered tracker on one core (the whole run is pinned to one CPU before drjit
   starts its threads), both frames of a pair to a filtered ray; median over all single-arm
   pairs and repeats. The same run times each stage of the tracker
   (``PointingTracker.STAGES``: shadow regions, shadow on the desk, filters, the light
   lines, side regions, the search along the light lines, triangulation): their medians in
   ms are ``meta.stage_ms_median``.

Headline figures are the straight arms with a pointing hand; the other sets carry a prefix.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402
from _common import (  # noqa: E402
    ROOT,
    Reference,
    calibrate_side_camera,
    parse_args,
    pin_one_core,
    write_results,
)

SETS = {  # name: (bent, hand, full count, quick count)
    "": (False, "point", 320, 60),
    "bent_": (True, "point", 100, 20),
    "flat_": (False, "flat", 60, 15),
    "fist_": (False, "fist", 60, 15),
}
#: Held out: development used other seeds; never tune on the poses this one draws.
POSE_SEED = 16016
#: Two-arm sequences: (full count, quick count) of sequences, frames in each.
TWO_ARM_SEQUENCES, TWO_ARM_FRAMES = (16, 5), 10
#: A ray farther than this from a truth arm's tip (m) is not that arm's.
TWO_ARM_MATCH_M = 0.08


def angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b),
                                              -1, 1))))


def score(ray, kp: dict, desk_z: float) -> tuple[float, float, float | None]:
    """Fingertip error (cm), direction error (deg) and cursor error (cm, None when the
    truth points up) of an ok ray against the truth keypoints."""
    true_d = kp["fingertip"] - kp["shoulder"]
    tip = float(np.linalg.norm(ray.fingertip_world - kp["fingertip"]) * 100)
    cur = None
    if true_d[2] < 0 and ray.cursor_desk is not None:
        true_c = kp["fingertip"] + true_d * (desk_z - kp["fingertip"][2]) / true_d[2]
        cur = float(np.linalg.norm(ray.cursor_desk[:2] - true_c[:2]) * 100)
    return tip, angle_deg(ray.direction_world, true_d), cur


def summarise(figures: dict, prefix: str, tip_e, dir_e, cur_e, answered: float) -> None:
    """Median and p95 of each error list into ``figures`` under ``prefix``."""
    for key, vals in (("fingertip_err_cm", tip_e), ("direction_err_deg", dir_e),
                      ("cursor_err_cm", cur_e)):
        vals = np.asarray(vals, float)
        figures[f"{prefix}{key}_median"] = float(np.median(vals)) if len(vals) else float("nan")
        figures[f"{prefix}{key}_p95"] = (float(np.percentile(vals, 95)) if len(vals)
                                         else float("nan"))
    figures[f"{prefix}valid_fraction"] = float(answered)


def two_arm_set(args, rig, under_model, side_model, light, bg_u, bg_s, lu, ls, figures,
                meta) -> None:
    """Render and score the two-user sequences (see the module header, step 4)."""
    from pwb.pointing.tracker import PointingTracker
    from pwb.types import Frame
    from twin.arm import random_two_arm_sequence
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path, arms=["a", "b"]), rig, realism=True, seed=12)
    # --two-alone: every arm of every frame also rendered alone (a one-arm world) and
    # tracked by a tracker of its own: what the same arm gives without the other user
    alone_world = (TwinWorld(Scenario.static(rig.path, arms=["a"]), rig, realism=True, seed=11)
                   if getattr(args, "two_alone", False) else None)
    alone: dict = {"two": [], "alone": [], "cur_two": [], "cur_alone": [], "answered": 0}
    rng = np.random.default_rng(POSE_SEED + 1)
    n_seq = TWO_ARM_SEQUENCES[1] if args.quick else TWO_ARM_SEQUENCES[0]
    period = 1.0 / rig.render.fps
    tip_e, dir_e, cur_e = [], [], []
    answered = total = ambiguous = swaps = 0
    reasons: dict = {}
    index = 100_000
    for _ in range(n_seq):
        seq = random_two_arm_sequence(rng, TWO_ARM_FRAMES, light)
        tracker = PointingTracker(under_model, side_model, light, bg_u, bg_s, filtered=False)
        alone_trackers = {a: PointingTracker(under_model, side_model, light, bg_u, bg_s,
                                             filtered=False) for a in "ab"}
        ids: dict = {"a": [], "b": []}
        for j, (pa, pb) in enumerate(seq):
            st = SceneState(0.0, {}, {"a": pa, "b": pb}, None)
            iu, tr = world.render_state("under", st, lu, index)
            is_, _ = world.render_state("side", st, ls, index)
            index += 1
            t = j * period
            tracker.update(Frame(iu, j, t, "under"))
            rays = tracker.update(Frame(is_, j, t + period / 2, "side"))
            kps = {arm["id"]: {k: np.asarray(v) for k, v in arm["keypoints"].items()}
                   for arm in tr["arms"]}
            ok = [r for r in rays if r.ok]
            for r in rays:
                if not r.ok:
                    reasons[r.reason] = reasons.get(r.reason, 0) + 1
            frame_ids = [getattr(r, "arm_id", None) for r in ok]
            solo = {}
            if alone_world is not None:
                for aid, pose in (("a", pa), ("b", pb)):
                    st1 = SceneState(0.0, {}, {"a": pose}, None)
                    alone_trackers[aid].update(Frame(alone_world.render_state(
                        "under", st1, lu, 300_000 + index)[0], j, t, "under"))
                    solo[aid] = alone_trackers[aid].update(Frame(alone_world.render_state(
                        "side", st1, ls, 300_000 + index)[0], j, t + period / 2, "side"))[0]
            for aid, kp in kps.items():
                total += 1
                if aid in solo and solo[aid].ok:
                    alone["answered"] += 1
                if not ok:
                    ambiguous += any(r.reason == "ambiguous" for r in rays)
                    continue
                dist = [np.linalg.norm(r.fingertip_world - kp["fingertip"]) for r in ok]
                i = int(np.argmin(dist))
                rid = frame_ids[i]
                if dist[i] > TWO_ARM_MATCH_M or rid is None or frame_ids.count(rid) > 1:
                    ambiguous += any(r.reason == "ambiguous" for r in rays)
                    continue
                answered += 1
                ids[aid].append(rid)
                tip, d, cur = score(ok[i], kp, rig.desk.z)
                tip_e.append(tip)
                dir_e.append(d)
                if cur is not None:
                    cur_e.append(cur)
                if aid in solo and solo[aid].ok:
                    _, d1, cur1 = score(solo[aid], kp, rig.desk.z)
                    alone["two"].append(d)
                    alone["alone"].append(d1)
                    if cur is not None and cur1 is not None:
                        alone["cur_two"].append(cur)
                        alone["cur_alone"].append(cur1)
        swaps += sum(len(set(v)) > 1 for v in ids.values())
    summarise(figures, "two_arm_", tip_e, dir_e, cur_e, answered / max(total, 1))
    figures["two_arm_id_swaps"] = int(swaps)
    figures["two_arm_ambiguous_fraction"] = float(ambiguous / max(total, 1))
    meta["two_arm_sequences"] = n_seq
    meta["two_arm_frames"] = TWO_ARM_FRAMES
    meta["two_arm_arm_frames"] = total
    meta["two_arm_refused"] = reasons
    if alone_world is not None and alone["two"]:
        two, one = np.array(alone["two"]), np.array(alone["alone"])
        # the other user's part removed: each arm-frame worse than alone takes its alone error
        mixed = np.where(two - one > 0.5, one, two)
        meta["two_arm_alone"] = {
            "valid_fraction": alone["answered"] / max(total, 1),
            "arm_frames_scored_both": len(two),
            "direction_err_deg_median": float(np.median(one)),
            "direction_err_deg_p95": float(np.percentile(one, 95)),
            "cursor_err_cm_median": float(np.median(alone["cur_alone"]))
            if alone["cur_alone"] else None,
            "two_direction_err_deg_p95": float(np.percentile(two, 95)),
            "other_user_removed_direction_err_deg_p95": float(np.percentile(mixed, 95))}


def main() -> None:
    args = parse_args("pointing", __doc__.splitlines()[0], extra=lambda p: p.add_argument(
        "--two-alone", action="store_true",
        help="also render every two-user arm alone and report what it gives without the "
             "other user (meta.two_arm_alone; docs/pointing.md, session 9)"))
    cpu = pin_one_core()
    import cv2

    cv2.setNumThreads(1)
    from pwb.env import configure_llvm

    configure_llvm()
    ref = Reference()
    ref.sample()
    from pwb.pointing.tracker import PointingTracker
    from pwb.rig import load_rig
    from pwb.types import Frame, LightState
    from twin.arm import random_arm_pose
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    rig = load_rig(ROOT / "scenes" / "rigs" / "reference.toml")
    t0 = time.perf_counter()
    cal, under_model = calibrate_side_camera()
    if not cal.ok:
        raise SystemExit(f"side calibration failed: {cal.reason}")
    cal_s = time.perf_counter() - t0
    world = TwinWorld(Scenario.static(rig.path, arms=["a"]), rig, realism=True, seed=11)
    truth_side = world.models["side"]
    R_err = cal.model.T_world_cam[:3, :3].T @ truth_side.T_world_cam[:3, :3]
    cal_meta = {"side_cal_centre_err_mm": float(np.linalg.norm(
        cal.model.center_world - truth_side.center_world) * 1e3),
        "side_cal_rot_err_deg": float(np.degrees(np.arccos(np.clip((np.trace(R_err) - 1) / 2,
                                                                    -1, 1)))),
        "side_cal_intrinsic_rms_px": cal.intrinsic_rms_px,
        "side_cal_extrinsic_rms_px": cal.extrinsic_rms_px, "side_cal_views": cal.views,
        "side_cal_s": cal_s}
    k = rig.ceiling.gesture_light
    light = rig.ceiling.positions[k]
    lu, ls = LightState(ceiling=(k,)), LightState(ceiling=(k,), side=True)
    empty = SceneState(0.0, {}, {}, None)
    bg_u, _ = world.render_state("under", empty, lu, 0)
    bg_s, _ = world.render_state("side", empty, ls, 0)
    rng = np.random.default_rng(POSE_SEED)
    figures: dict = {}
    meta: dict = {"quick": args.quick, "rig": "reference", "realism": True,
                  "pose_seed": POSE_SEED, "pointing_model": "shoulder -> pointing tip "
                  "(docs/pointing.md)",
                  "gesture_light": k, "light_world": light.tolist(), **cal_meta}
    all_pairs = []
    period = 1.0 / rig.render.fps
    index = 1
    for prefix, (bent, hand, n_full, n_quick) in SETS.items():
        n = n_quick if args.quick else n_full
        pairs = []
        for _ in range(n):
            pose = random_arm_pose(rng, bent=bent, hand=hand)
            st = SceneState(0.0, {}, {"a": pose}, None)
            iu, tr = world.render_state("under", st, lu, index)
            is_, _ = world.render_state("side", st, ls, index)
            kp = {k_: np.asarray(v) for k_, v in tr["arms"][0]["keypoints"].items()}
            pairs.append((iu, is_, kp))
            index += 1
        all_pairs += pairs
        tracker = PointingTracker(under_model, cal.model, light, bg_u, bg_s, filtered=False)
        tip_e, dir_e, cur_e, reasons = [], [], [], {}
        sources = {}
        for j, (iu, is_, kp) in enumerate(pairs):
            t = j * period
            tracker.update(Frame(iu, j, t, "under"))
            (ray,) = tracker.update(Frame(is_, j, t + period / 2, "side"))[:1]
            if not ray.ok:
                reasons[ray.reason] = reasons.get(ray.reason, 0) + 1
                continue
            sources[ray.arm_source] = sources.get(ray.arm_source, 0) + 1
            tip, d, cur = score(ray, kp, rig.desk.z)
            tip_e.append(tip)
            dir_e.append(d)
            if cur is not None:
                cur_e.append(cur)
        summarise(figures, prefix, tip_e, dir_e, cur_e, len(tip_e) / n)
        meta[f"{prefix or 'straight_'}poses"] = n
        meta[f"{prefix or 'straight_'}refused"] = reasons
        meta[f"{prefix or 'straight_'}arm_source"] = sources
    two_arm_set(args, rig, under_model, cal.model, light, bg_u, bg_s, lu, ls, figures, meta)
    # speed: the filtered tracker, one core, frames pre-rendered
    tracker = PointingTracker(under_model, cal.model, light, bg_u, bg_s, filtered=True,
                              profile=True)
    repeats = 2 if args.quick else 3
    times = []
    j = 0
    for _ in range(repeats):
        for iu, is_, _ in all_pairs:
            t = j * period
            fu, fs = Frame(iu, j, t, "under"), Frame(is_, j, t + period / 2, "side")
            t0 = time.perf_counter()
            tracker.update(fu)
            tracker.update(fs)
            times.append((time.perf_counter() - t0) * 1e3)
            j += 1
    skip = len(all_pairs) // 4
    figures["frame_pair_ms_median"] = float(np.median(times[skip:]))
    meta["stage_ms_median"] = {k: float(np.median(v[skip:]) * 1e3)
                               for k, v in tracker.stage_s.items() if len(v) > skip}
    meta["frame_pair_ms_p95"] = float(np.percentile(times, 95))
    meta["resolution"] = f"{rig.under_camera.width}x{rig.under_camera.height}"
    meta["pinned_cpu"] = cpu
    ref.add_to(figures, meta)
    write_results(args.out, figures, meta)


if __name__ == "__main__":
    main()
