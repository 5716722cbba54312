"""Object recognition and tracking on the twin: accuracy, identity, speed (issue 3).

Run: ``python benchmarks/bench_objects.py [--quick] [--out FILE]``; writes
``benchmarks/results/objects.json``. Realism on throughout.

1. **Calibration** through the pipeline's own procedure on the calibration scenario
   (``scenes/scenarios/calibrate.toml`` via the twin backend), and **learning** of every
   library object from renders (three views each, the first at yaw 0 at the desk centre:
   the object's frame).
2. **Accuracy**: random placements of library objects (1-3 at a time, non-overlapping,
   anywhere their footprint lies at least 1 cm inside the desk, any rotation, a random arm
   over the desk in a third of the scenes). Each scene is set down over 5 frames (lifted
   15 mm and 6 mm, then on the glass 3 frames) and read after the last frame: a fresh
   tracker per scene, recognition after stability. Position error: the track's reported
   reference point against the truth pose ``t`` (the footprint's bounding-box centre in
   the object frame). Orientation error for footprints that have an orientation, modulo
   the footprint's own symmetry (measured on the truth footprint: the mug's handle and
   the watering can's spout and handle do not touch the glass, so the mug reads round and
   the can 2-fold); ``false_objects`` counts recognised tracks with no object there or of
   the wrong name.
3. **Identity**: ``scenes/scenarios/objects_moving.toml`` (5 objects at 0.5 m/s, an arm
   sweeping low over them): each truth object is matched to the nearest track every frame;
   a swap is a change of the track id matched to an object after its first match.
4. **Speed**: frames rendered first, then ``ObjectTracker.update`` (segmentation,
   recognition, tracking) timed per frame on one core (BLAS and OpenCV single-threaded),
   over repeats of the rendered frames after warm-up, the timing thread pinned to one CPU.
5. **Profile**: a second pass over the same frames with a :class:`pwb.stageclock.StageClock`
   on the tracker: the median milliseconds per frame of each stage (check, normalise,
   blobs, contours, describe, associate, recognition, pose, filters, tracks) in
   ``meta.profile_ms``, so that a slowdown has a name. Taken apart from the timed pass
   (the laps cost a little).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import contextlib  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _common import ROOT, Reference, calibrate_under, parse_args, write_results  # noqa: E402

from pwb.env import configure_llvm  # noqa: E402

NAMES = ["cone", "pyramid", "box", "cylinder", "ring", "chiral_left", "chiral_right",
         "l_block", "doll", "watering_can", "mug"]
SMALL = ["box", "chiral_left", "chiral_right", "l_block", "doll", "mug", "watering_can",
         "ring"]
SET_DOWN_Z = (0.015, 0.006, 0.0, 0.0, 0.0)
LEARN_POSES = ((0.0, 0.0, 0.0), (0.25, 0.15, 1.2), (-0.3, -0.2, 3.5))


def footprint_fold(mesh) -> int:
    """Rotational symmetry of the truth contact footprint: 0 round, else n (1 none)."""
    from shapely import affinity

    from pwb.types import Pose
    from twin.objects import footprint

    fp = footprint(mesh, Pose())
    def iou(deg):
        r = affinity.rotate(fp, deg, origin=(0, 0))
        return fp.intersection(r).area / fp.union(r).area
    if all(iou(a) > 0.985 for a in (17, 41, 73, 131)):
        return 0
    for n in (8, 6, 4, 3, 2):
        if all(iou(360 * k / n) > 0.985 for k in range(1, n)):
            return n
    return 1


def learn_library(world, tracker_cls, cal, names, light):
    from pwb.tracking.library import ObjectLibrary, learn_model
    from pwb.types import Pose
    from twin.scenario import SceneState

    lib = ObjectLibrary()
    probe = tracker_cls(cal, lib)
    lib.hu_views = {}  # the same learning views' outer contours, for the Hu-moment peer
    for n in names:
        views = []
        for k, (x, y, yaw) in enumerate(LEARN_POSES):
            img, _ = world.render_state("under", SceneState(0.0, {n: Pose.from_xy_yaw(
                x, y, yaw)}, {}, None), light, 10_000 + k)
            _, shapes = probe.shapes(img)
            views.append(shapes[0])
        lib.add(learn_model(n, views))
        lib.hu_views[n] = [_hu_contour(v.outer_desk) for v in views]
    return lib


def _hu_contour(outer_desk):
    """A desk contour (m) as OpenCV wants it for ``cv2.matchShapes``: (N, 1, 2) float32 mm."""
    return np.ascontiguousarray((np.asarray(outer_desk) * 1e3).astype(np.float32)[:, None, :])


def hu_classify(views: dict, contour) -> str:
    """The Hu-moment nearest neighbour (the peer): the library object whose learning view
    is nearest by ``cv2.matchShapes`` (CONTOURS_MATCH_I1, log-scaled Hu moments)."""
    import cv2

    best, name = np.inf, None
    for n, cs in views.items():
        for c in cs:
            d = cv2.matchShapes(contour, c, cv2.CONTOURS_MATCH_I1, 0.0)
            if d < best:
                best, name = d, n
    return name


def random_scene(rng, half, sizes, names, k):
    """Up to k non-overlapping placements: list of (name, x, y, yaw)."""
    out = []
    for _ in range(200):
        if len(out) == k:
            break
        n = names[rng.integers(len(names))]
        if any(o[0] == n for o in out):
            continue
        r = 0.5 * np.hypot(*sizes[n]) + 0.01
        x, y = rng.uniform(-half[0] + r, half[0] - r), rng.uniform(-half[1] + r, half[1] - r)
        if all(np.hypot(x - o[1], y - o[2]) > r + o[4] + 0.01 for o in out):
            out.append((n, x, y, rng.uniform(0, 2 * np.pi), r))
    return out


def accuracy(world, cal, lib, folds, rng, placements, light):
    from pwb.tracking.tracker import ObjectTracker
    from pwb.types import Frame, Pose
    from twin.arm import random_arm_pose
    from twin.scenario import SceneState

    half = world.rig.desk.half_extent
    sizes = {n: world.meshes[n].extents[:2] for n in NAMES}
    correct = total = false = 0
    hu_correct, hu_ms = 0, []
    probe = ObjectTracker(cal, lib, refine=False)
    pos_err, ang_err, per_name_wrong = [], [], {}
    idx = 0
    while total < placements:
        scene = random_scene(rng, half, sizes, NAMES, int(rng.integers(1, 4)))
        arms = {"right": random_arm_pose(rng, hand=("flat", "point", "fist")[idx % 3])} \
            if rng.random() < 1 / 3 else {}
        tracker = ObjectTracker(cal, lib, refine=False)
        out = None
        for f, z in enumerate(SET_DOWN_Z):
            objs = {n: Pose.from_xy_yaw(x, y, yaw, z) for n, x, y, yaw, _ in scene}
            img, _ = world.render_state("under", SceneState(0.0, objs, arms, None), light, idx)
            idx += 1
            out = tracker.update(Frame(img, f, f / 30.0, "under"))
        # the peer on the same (last) frame: the same blobs, a Hu-moment nearest neighbour
        t0 = time.perf_counter()
        _, shapes = probe.shapes(img)
        hu_names = [hu_classify(lib.hu_views, _hu_contour(sh.outer_desk)) for sh in shapes]
        hu_ms.append((time.perf_counter() - t0) * 1e3)
        used = set()
        for n, x, y, yaw, _ in scene:
            near = [(np.hypot(*(sh.bbox_centre - (x, y))), k) for k, sh in enumerate(shapes)]
            near = [(d, k) for d, k in near if d < 0.03]
            if near and hu_names[min(near)[1]] == n:
                hu_correct += 1
            total += 1
            best = None
            for tr in out.tracks:
                d = np.hypot(tr.position[0] - x, tr.position[1] - y)
                if d < 0.03 and (best is None or d < best[0]):
                    best = (d, tr)
            if best is None or best[1].name != n:
                per_name_wrong[n] = per_name_wrong.get(n, 0) + 1
                continue
            tr = best[1]
            used.add(tr.id)
            correct += 1
            pos_err.append(best[0] * 1e3)
            fold = folds[n]
            if fold != 0 and tr.angle is not None:
                per = 2 * np.pi / fold
                ang_err.append(abs(np.degrees((tr.angle - yaw + per / 2) % per - per / 2)))
        false += sum(1 for tr in out.tracks if tr.name is not None and tr.id not in used)
    return {"total": total, "correct": correct, "false": false, "pos": np.array(pos_err),
            "hu_correct": hu_correct, "hu_ms": np.array(hu_ms),
            "ang": np.array(ang_err), "wrong_by_name": per_name_wrong}


def id_swaps(cal, lib, rig):
    from pwb.tracking.tracker import ObjectTracker
    from pwb.types import Frame
    from twin.scenario import load_scenario
    from twin.world import TwinWorld

    sc = load_scenario(ROOT / "scenes" / "scenarios" / "objects_moving.toml")
    world = TwinWorld(sc, rig, realism=True, seed=3)
    tracker = ObjectTracker(cal, lib)
    weights = {"under00": 1.0, "under01": 1.0}
    assigned, swaps, frames, matched = {}, 0, 0, 0
    n = int(sc.duration * 30) + 1
    for i in range(n):
        t = i / 30.0
        img, truth = world.render("under", t, weights, i)
        out = tracker.update(Frame(img, i, t, "under"))
        frames += 1
        for o in truth["objects"]:
            x, y = o["pose"]["t"][:2]
            best = None
            for tr in out.tracks:
                d = np.hypot(tr.position[0] - x, tr.position[1] - y)
                if d < 0.05 and (best is None or d < best[0]):
                    best = (d, tr)
            if best is None:
                continue
            matched += 1
            if o["id"] in assigned and assigned[o["id"]] != best[1].id:
                swaps += 1
            assigned[o["id"]] = best[1].id
    names_ok = sum(1 for tr in out.tracks if tr.name is not None)
    return swaps, {"frames": frames, "matches": matched, "recognised_at_end": names_ok,
                   "objects": len(sc.objects)}


def render_timing_frames(rig, count, nobj, seed=0):
    from pwb.types import LightState, Pose
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    ids = {f"o{i}": SMALL[i % len(SMALL)] for i in range(nobj)}
    world = TwinWorld(Scenario.static(rig.path, ids), rig, realism=True, seed=seed)
    rng = np.random.default_rng(seed)
    poses = {}
    for i in range(nobj):
        cx, cy = -0.64 + 0.32 * (i % 5), -0.45 + 0.30 * (i // 5)
        if nobj <= 5:
            cx, cy = -0.5 + 0.25 * i, 0.1 * (i % 2)
        poses[f"o{i}"] = Pose.from_xy_yaw(cx + rng.uniform(-0.02, 0.02),
                                          cy + rng.uniform(-0.02, 0.02), rng.uniform(0, 6.28))
    return [world.render_state("under", SceneState(0.0, poses, {}, None),
                               LightState(under=True), k)[0] for k in range(count)]


@contextlib.contextmanager
def pinned():
    """Pin the calling thread to one CPU (the last it may use) for the block."""
    try:
        before = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {max(before)})
    except (AttributeError, OSError):  # not Linux: unpinned
        yield None
        return
    try:
        yield max(before)
    finally:
        os.sched_setaffinity(0, before)


def stage_profile(cal, lib, images, repeats):
    """Median ms per frame of each tracker stage (``StageClock.summary``), pinned; on a
    copy of the library (online refinement here leaves the timed passes' library as is)."""
    import copy

    import cv2

    from pwb.stageclock import StageClock
    from pwb.tracking.tracker import ObjectTracker
    from pwb.types import Frame

    cv2.setNumThreads(1)
    tracker = ObjectTracker(cal, copy.deepcopy(lib))
    for k, img in enumerate(images[:5]):
        tracker.update(Frame(img, k, k / 30, "under"))
    tracker.clock = StageClock()
    i = 5
    with pinned():
        for _ in range(repeats):
            for img in images:
                tracker.update(Frame(img, i, i / 30, "under"))
                i += 1
    return {k: round(v["median_ms"], 4) for k, v in tracker.clock.summary().items()}


def time_tracker(cal, lib, images, repeats):
    import cv2

    from pwb.tracking.tracker import ObjectTracker
    from pwb.types import Frame

    cv2.setNumThreads(1)
    tracker = ObjectTracker(cal, lib)
    for k, img in enumerate(images[:5]):  # warm-up: tracks created and recognised
        tracker.update(Frame(img, k, k / 30, "under"))
    ms, i = [], 5
    with pinned():
        for _ in range(repeats):
            for img in images:
                f = Frame(img, i, i / 30, "under")
                t0 = time.perf_counter()
                out = tracker.update(f)
                ms.append((time.perf_counter() - t0) * 1e3)
                i += 1
    return np.array(ms), len(out.tracks)


def main() -> None:
    args = parse_args("objects", __doc__)
    configure_llvm()
    ref = Reference()
    ref.sample()
    from pwb.rig import load_rig
    from pwb.tracking.tracker import ObjectTracker
    from pwb.types import LightState
    from twin.scenario import Scenario
    from twin.world import TwinWorld

    t_start = time.perf_counter()
    placements = 50 if args.quick else 510
    light = LightState(under=True)
    rig = load_rig(ROOT / "scenes" / "rigs" / "reference.toml")
    cal = calibrate_under((320, 240))
    world = TwinWorld(Scenario.static(rig.path, {n: n for n in NAMES}, arms=["right"]), rig,
                      realism=True, seed=11)
    lib = learn_library(world, ObjectTracker, cal, NAMES, light)
    folds = {n: footprint_fold(world.meshes[n]) for n in NAMES}
    acc = accuracy(world, cal, lib, folds, np.random.default_rng(5), placements, light)
    swaps, swap_meta = id_swaps(cal, lib, rig)

    n_frames, repeats = (40, 5) if not args.quick else (10, 20)
    timing, profile = {}, {}
    for nobj in (1, 5, 20):
        imgs = render_timing_frames(rig, n_frames, nobj)
        timing[(320, nobj)] = time_tracker(cal, lib, imgs, repeats)
        profile[f"320_{nobj}obj"] = stage_profile(cal, lib, imgs, repeats)
    rig640 = rig.with_resolution(640, 480)
    cal640 = calibrate_under((640, 480))
    world640 = TwinWorld(Scenario.static(rig640.path, {n: n for n in NAMES}), rig640,
                         realism=True, seed=11)
    lib640 = learn_library(world640, ObjectTracker, cal640, NAMES, light)
    imgs = render_timing_frames(rig640, n_frames, 5)
    timing[(640, 5)] = time_tracker(cal640, lib640, imgs, repeats)
    profile["640_5obj"] = stage_profile(cal640, lib640, imgs, repeats)

    med = {k: float(np.median(v[0])) for k, v in timing.items()}
    p95 = {k: float(np.percentile(v[0], 95)) for k, v in timing.items()}
    figures = {
        "recognition_accuracy": acc["correct"] / acc["total"],
        "hu_recognition_accuracy": acc["hu_correct"] / acc["total"],
        "hu_frame_ms_median": float(np.median(acc["hu_ms"])),
        "false_objects": int(acc["false"]),
        "position_err_mm_median": float(np.median(acc["pos"])),
        "position_err_mm_p95": float(np.percentile(acc["pos"], 95)),
        "angle_err_deg_median": float(np.median(acc["ang"])),
        "angle_err_deg_p95": float(np.percentile(acc["ang"], 95)),
        "id_swaps": int(swaps),
        "frame_ms_320x240_1obj_median": med[(320, 1)],
        "frame_ms_320x240_5obj_median": med[(320, 5)],
        "frame_ms_320x240_5obj_p95": p95[(320, 5)],
        "frame_ms_640x480_5obj_median": med[(640, 5)],
        "frame_ms_320x240_20obj_median": med[(320, 20)],
    }
    meta = {
        "placements": acc["total"], "recognised": acc["correct"],
        "wrong_or_missed_by_name": acc["wrong_by_name"],
        "angle_samples": int(len(acc["ang"])), "position_err_mm_max": float(acc["pos"].max()),
        "angle_err_deg_max": float(acc["ang"].max()),
        "hu_peer": "on the same last frame of every scene: the pipeline's own blobs (the "
                   "tracker's shapes()), each outer contour classified by cv2.matchShapes "
                   "(CONTOURS_MATCH_I1) against the same three learning views per object; "
                   "correct when the blob within 3 cm of the object is named right. "
                   "hu_frame_ms_median: shapes() plus the classification of every blob",
        "footprint_folds": folds, "set_down_z_m": list(SET_DOWN_Z),
        "calibration_rms_px_320": cal.rms_px, "calibration_dist_320": cal.model.dist.tolist(),
        "calibration_rms_px_640": cal640.rms_px,
        "identity": swap_meta,
        "timed_frames": {f"{w}_{n}obj": int(len(v[0])) for (w, n), v in timing.items()},
        "tracks_in_timing": {f"{w}_{n}obj": int(v[1]) for (w, n), v in timing.items()},
        "frame_ms_p95": {f"{w}_{n}obj": p95[(w, n)] for (w, n) in timing},
        "frame_ms_320x240_1obj_p95": p95[(320, 1)],
        "frame_ms_320x240_20obj_p95": p95[(320, 20)],
        "frame_ms_640x480_5obj_p95": p95[(640, 5)],
        "per_object_ms_320_1_to_5": (med[(320, 5)] - med[(320, 1)]) / 4,
        "per_object_ms_320_5_to_20": (med[(320, 20)] - med[(320, 5)]) / 15,
        "one_core": "OMP/OPENBLAS threads 1, cv2.setNumThreads(1), timing thread pinned",
        "profile_ms": profile,
        "profile_note": "median ms per frame of each ObjectTracker stage (pwb.stageclock), "
                        "a second pass over the timed frames; 'total' is the profiled "
                        "frame",
        "targets": {"recognition_accuracy": ">= 0.995", "false_objects": 0,
                    "position_err_mm_median": "<= 1.0", "position_err_mm_p95": "<= 3",
                    "angle_err_deg_median": "<= 1", "angle_err_deg_p95": "<= 3",
                    "id_swaps": 0, "frame_ms_320x240_1obj_median": "<= 1",
                    "frame_ms_320x240_5obj_median": "<= 1.5",
                    "frame_ms_640x480_5obj_median": "<= 3"},
        "quick": bool(args.quick), "wall_s": time.perf_counter() - t_start,
    }
    ref.add_to(figures, meta)
    write_results(args.out, figures, meta)


if __name__ == "__main__":
    main()
