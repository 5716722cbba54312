"""Accuracy and speed of 3D reconstruction from shadows (paper section 7, Table 1).

Run: ``python benchmarks/bench_reconstruction.py [--quick] [--out FILE]``. Writes
``benchmarks/results/reconstruction.json``.

On the reference rig (seven ceiling lights) with realism on, every library object is placed
three times at a random position (uniform within 0.1 m of the desk centre) and yaw; the
twin renders one shadow frame per light; the pipeline (``pwb.reconstruction``) turns them
into a hull with what calibration gives it, as on hardware: the under-desk and side cameras
calibrated from the twin's chessboard scenarios (``pwb calibrate``, ``pwb calibrate-side``)
and the ceiling lights from the rod scenario (``pwb calibrate-lights``), never the twin's own
models or light positions. Errors are Metro distances
(symmetric max / mean / RMS from 100,000 samples per direction) in metres and in % of the
object's diameter (its largest horizontal extent), at the true pose and after the paper's
alignment (centres of mass and principal axes). The **floor** is the hull of exact shadows
(central projection of the true mesh from the same lights, no rendering): what a perfect
imaging pipeline would give. Timings are medians on one core: the whole run is pinned to
one CPU (and BLAS to one thread) before drjit and manifold3d start their thread pools.
``hull_ms_*`` are wall-clock medians of seven frames to a mesh (what a user sees on a quiet
machine); ``hull_cpu_ms_*`` the same runs' CPU time of the calling thread
(``time.thread_time``: manifold3d's pool has one thread on the pinned core), which other
processes sharing the machine do not inflate.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import dataclasses  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import (  # noqa: E402
    ROOT,
    Reference,
    calibrate_side_camera,
    calibrate_under,
    parse_args,
    pin_one_core,
    write_results,
)

from pwb.config import RECONSTRUCTION  # noqa: E402
from pwb.env import configure_llvm  # noqa: E402
from pwb.types import LightState, Pose  # noqa: E402

REF_RIG = ROOT / "scenes" / "rigs" / "reference.toml"
ORGANIC = ROOT / "scenes" / "objects" / "organic"
POS_RANGE_M = 0.1
#: Untimed runs of each object before its timed ones.
WARMUP = 3


def _world(TwinWorld, Scenario, rig, objects: dict[str, str], seed: int = 0):
    return TwinWorld(Scenario.static(rig.path, objects), rig, realism=True, seed=seed)


def _state(SceneState, names, name, pose):
    return SceneState(0.0, {m: (pose if m == name else None) for m in names}, {}, None)


def _placed(mesh, pose):
    """The true mesh where the twin renders it: at ``pose``, lifted by ``OBJECT_LIFT_M``
    (0.5 mm: the render keeps the object's base off the glass plane)."""
    from twin.scene import OBJECT_LIFT_M

    out = mesh.copy()
    out.apply_transform(pose.matrix)
    out.apply_translation([0.0, 0.0, OBJECT_LIFT_M])
    return out


def _floor(mesh_world, rig):
    from pwb.reconstruction.hull import visual_hull
    from pwb.reconstruction.polygons import ShadowPolygon
    from pwb.reconstruction.projection import mesh_shadow

    v = np.asarray(mesh_world.vertices)
    views = [ShadowPolygon(mesh_shadow(v, mesh_world.faces, L), k)
             for k, L in enumerate(rig.ceiling.positions)]
    return visual_hull(views, rig.ceiling.positions)


def _floor_with_side(mesh_world, rig, side_model):
    """The floor plus the side camera's exact silhouette cone (true mesh, central projection
    into the side camera, no rendering): what seven lights and the side view can do at best."""
    from pwb.design.truth import side_cone
    from pwb.reconstruction.hull import visual_hull
    from pwb.reconstruction.polygons import ShadowPolygon
    from pwb.reconstruction.projection import mesh_shadow

    v = np.asarray(mesh_world.vertices)
    cone = side_cone(mesh_world, side_model)
    views = [ShadowPolygon(mesh_shadow(v, mesh_world.faces, L), k)
             for k, L in enumerate(rig.ceiling.positions)]
    return visual_hull(views, rig.ceiling.positions,
                       extra_cones=[cone] if cone is not None else None)


def _containment(hull, truth) -> dict:
    """How the hull sits around the object: the share of the object's volume the hull
    misses (0 for a true visual hull) and the hull's volume beyond the object, in % of the
    object's volume (exact booleans)."""
    import manifold3d as m3

    def solid(m):
        return m3.Manifold(m3.Mesh64(np.asarray(m.vertices, np.float64),
                                     np.asarray(m.faces, np.uint64)))

    h, t = solid(hull), solid(truth)
    vt = t.volume()
    return {"truth_outside_hull_pct": 100 * (t - h).volume() / vt,
            "hull_excess_pct": 100 * (h - t).volume() / vt}


def _shadow_area_bias(views, truth, lights) -> float:
    """Mean over the usable views of (pipeline shadow area / exact shadow area - 1), in %."""
    from pwb.reconstruction.projection import mesh_shadow

    v, f = np.asarray(truth.vertices), np.asarray(truth.faces)
    ratios = [view.region_desk.area / mesh_shadow(v, f, lights[view.light]).area - 1
              for view in views if view.usable]
    return 100 * float(np.mean(ratios)) if ratios else float("nan")


def _errors(rec, truth, diameter, samples, seed):
    from pwb.reconstruction.evaluation import align_principal, metro

    r = metro(rec, truth, diameter_m=diameter, samples=samples, seed=seed)
    a, _ = align_principal(rec, truth)
    ra = metro(a, truth, diameter_m=diameter, samples=samples, seed=seed)
    return r, ra


def _avg(results, attr):
    return float(np.mean([getattr(r, attr) for r in results]))


def bench_organic(meta, rig, model, lights_cal, rng, quick, samples, repeats, ref) -> dict:
    """The organic test objects (``scenes/objects/organic``) at 320x240 and 640x480.

    Per object and resolution: the pipeline's Metro errors beside the floor's (the hull of
    the exact shadows, holes kept: :func:`_floor`), their ratio, the share of the object's
    volume the hull misses, and (320x240) the median time from seven frames to the mesh.
    """
    from pwb.reconstruction.evaluation import horizontal_diameter, metro
    from pwb.reconstruction.reconstruct import reconstruct_from_frames
    from twin.objects import ObjectLibrary
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    lib = ObjectLibrary.load(ORGANIC)
    names = list(lib.names)
    out: dict = {}
    runs = 1 if quick else 3
    model640 = calibrate_under((640, 480)).model
    for res, rig_r, model_r in (("320x240", rig, model),
                                ("640x480", rig.with_resolution(640, 480), model640)):
        world = TwinWorld(Scenario.static(rig_r.path, {n: str(lib.path(n)) for n in names}),
                          rig_r, realism=True, seed=7)
        for name in names:
            mesh = lib.mesh(name)
            diam = horizontal_diameter(mesh)
            e = out.setdefault(name, {"diameter_m": diam, "description":
                                      lib.info(name).get("description", "")})
            rr, ff, missed, excess, fl_missed, hull_ms = [], [], [], [], [], []
            for run in range(runs):
                x, y = rng.uniform(-POS_RANGE_M / 2, POS_RANGE_M / 2, 2)
                pose = Pose.from_xy_yaw(x, y, rng.uniform(0, 2 * np.pi))
                st = _state(SceneState, names, name, pose)
                frames = {k: world.render_state("under", st, LightState(ceiling=(k,)),
                                                100 * run + k)[0]
                          for k in range(rig_r.ceiling.count)}
                truth = _placed(mesh, pose)
                res_, _ = reconstruct_from_frames(frames, model_r, lights_cal)
                if not res_.ok:
                    e.setdefault(f"refused_{res}", []).append(res_.reason)
                    continue
                rr.append(metro(res_.mesh, truth, diameter_m=diam, samples=samples))
                fl = _floor(truth, rig)
                ff.append(metro(fl.mesh, truth, diameter_m=diam, samples=samples))
                c = _containment(res_.mesh, truth)
                missed.append(c["truth_outside_hull_pct"])
                excess.append(c["hull_excess_pct"])
                fl_missed.append(_containment(fl.mesh, truth)["truth_outside_hull_pct"])
                if res == "320x240" and run == 0:
                    for _ in range(WARMUP):
                        reconstruct_from_frames(frames, model_r, lights_cal)
                    ts = []
                    cpu = []
                    for _ in range(max(3, repeats // 3)):
                        ref.between()
                        c0 = time.thread_time()
                        r_, _ = reconstruct_from_frames(frames, model_r, lights_cal)
                        cpu.append((time.thread_time() - c0) * 1e3)
                        ts.append(r_.timings_ms)
                    hull_ms = {k: float(np.median([t[k] for t in ts])) for k in ts[0]}
                    e["hull_cpu_ms"] = float(np.median(cpu))
                    e["hull_method"] = r_.method
                    e["watertight"] = bool(r_.mesh.is_watertight)
            if not rr:
                continue
            e[res] = {"mean_pct": _avg(rr, "mean_pct"), "rms_pct": _avg(rr, "rms_pct"),
                      "max_pct": _avg(rr, "max_pct"), "floor_mean_pct": _avg(ff, "mean_pct"),
                      "floor_max_pct": _avg(ff, "max_pct"),
                      "floor_ratio": _avg(rr, "mean_pct") / _avg(ff, "mean_pct"),
                      "missed_volume_pct": float(np.mean(missed)),
                      "hull_excess_pct": float(np.mean(excess)),
                      "floor_missed_volume_pct": float(np.mean(fl_missed)), "runs": len(rr),
                      "mean_pct_of_bbox_diagonal": _avg(rr, "mean_m") / float(
                          np.linalg.norm(mesh.extents)) * 100}
            if hull_ms:
                e["hull_ms"] = hull_ms
            print(f"{name:11s} {res} mean {e[res]['mean_pct']:.3f} % floor "
                  f"{e[res]['floor_mean_pct']:.3f} % ratio {e[res]['floor_ratio']:.3f} missed "
                  f"{e[res]['missed_volume_pct']:.3f} %"
                  + (f" hull {hull_ms['total']:.1f} ms" if hull_ms else ""), flush=True)
        del world
    meta["organic"] = out
    meta["organic_note"] = ("scenes/objects/organic (build_organic.py); placed within "
                            f"{POS_RANGE_M / 2} m of the desk centre at a random yaw; the "
                            "floor keeps the exact shadows' holes")

    def worst(res, key):
        vals = [e[res][key] for e in out.values() if res in e]
        return float(max(vals)) if vals else float("nan")
    return {"hull_ms_organic_max": float(max(e["hull_ms"]["total"] for e in out.values()
                                             if "hull_ms" in e)),
            "hull_cpu_ms_organic_max": float(max(e["hull_cpu_ms"] for e in out.values()
                                                 if "hull_cpu_ms" in e)),
            "organic_floor_ratio_max_320x240": worst("320x240", "floor_ratio"),
            "organic_floor_ratio_max_640x480": worst("640x480", "floor_ratio"),
            "organic_missed_volume_pct_max": max(worst("320x240", "missed_volume_pct"),
                                                 worst("640x480", "missed_volume_pct"))}


def main() -> int:
    args = parse_args("reconstruction", __doc__.splitlines()[0], lambda p: p.add_argument(
        "--organic-only", action="store_true",
        help="calibrate, then only the organic objects (their figures alone in the results)"))
    cpu = pin_one_core()
    load_start = [round(x, 2) for x in os.getloadavg()]
    configure_llvm()
    ref = Reference()
    ref.sample()
    from pwb.reconstruction.evaluation import horizontal_diameter, metro, pymeshlab_hausdorff
    from pwb.reconstruction.reconstruct import reconstruct_from_frames
    from pwb.rig import load_rig
    from twin.objects import ObjectLibrary
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    quick = args.quick
    samples = 20_000 if quick else 100_000
    repeats = 7 if quick else 25
    lib = ObjectLibrary.load()
    names = list(lib.names)
    d_cone = horizontal_diameter(lib.mesh("cone"))
    rig = load_rig(REF_RIG)
    rng = np.random.default_rng(2002)
    figures: dict = {}
    meta: dict = {"samples_per_direction": samples, "runs": 3, "position_range_m": POS_RANGE_M,
                  "rig": str(REF_RIG.relative_to(ROOT)), "realism": True,
                  "simplify_tol_m": RECONSTRUCTION.simplify_tol_m,
                  "simplify_tol_px": RECONSTRUCTION.simplify_tol_px,
                  "smooth_simplify_tol_m": RECONSTRUCTION.smooth_simplify_tol_m,
                  "pinned_cpu": cpu, "load_average_at_start": load_start,
                  "timing_warmup_runs": WARMUP,
                  "headline": "true pose (the twin's exact placement); aligned figures beside",
                  "objects": {}}
    t_start = time.perf_counter()

    # --- every library object at 320x240 ------------------------------------------------
    world = _world(TwinWorld, Scenario, rig, {n: n for n in names})
    # --- calibration, as the pipeline gets it on hardware ----------------------------------
    from pwb.backends import open_backend
    from pwb.reconstruction.lights_session import run_light_calibration
    from pwb.reconstruction.polygons import pixels_to_desk

    t_cal = time.perf_counter()
    under_cal = calibrate_under((rig.under_camera.width, rig.under_camera.height))
    model = under_cal.model
    side_cal, _ = calibrate_side_camera()
    if not side_cal.ok:
        raise SystemExit(f"side calibration failed: {side_cal.reason}")
    with open_backend(f"twin:{ROOT / 'scenes/scenarios/calibrate_lights.toml'}") as b:
        light_cal, _ = run_light_calibration(b, model)
    if not light_cal.ok:
        raise SystemExit(f"light calibration failed: {light_cal.reason}")
    lights_cal = light_cal.positions
    grid = np.stack(np.meshgrid(np.arange(0, model.width, 8.0),
                                np.arange(0, model.height, 8.0)), -1).reshape(-1, 2)
    desk_err = np.linalg.norm(pixels_to_desk(grid, model) - pixels_to_desk(
        grid, world.models["under"]), axis=1)
    meta["calibration"] = {
        "s": time.perf_counter() - t_cal,
        "under_rms_px": under_cal.rms_px, "under_dist": model.dist.tolist(),
        "under_desk_mapping_err_mm_max": float(desk_err.max() * 1e3),
        "under_desk_mapping_err_mm_median": float(np.median(desk_err) * 1e3),
        "side_extrinsic_rms_px": side_cal.extrinsic_rms_px,
        "lights_err_mm": (np.linalg.norm(lights_cal - rig.ceiling.positions, axis=1)
                          * 1e3).tolist(),
        "note": "errors against the twin's true models and lamp positions (the reference "
                "rig's lamps hang at nominal)"}
    if args.organic_only:
        figures.update(bench_organic(meta, rig, model, lights_cal, rng, quick, samples,
                                     repeats, ref))
        meta["wall_s"] = time.perf_counter() - t_start
        meta["quick"] = quick
        meta["organic_only"] = True
        ref.sample()
        ref.add_to(figures, meta)
        write_results(args.out, figures, meta)
        return 0
    per_obj_runs = {n: 3 for n in names}
    if quick:
        per_obj_runs.update({n: 1 for n in names if n not in ("cone", "pyramid")})
    first_frames, first_truth = {}, {}
    for name in names:
        mesh = lib.mesh(name)
        diam = horizontal_diameter(mesh)
        rec_t, rec_a, fl_t, fl_a, info = [], [], [], [], []
        bias = {"shadow_area_bias_pct": [], "truth_outside_hull_pct": [],
                "hull_excess_pct": [], "floor_truth_outside_hull_pct": [],
                "floor_hull_excess_pct": []}
        for run in range(per_obj_runs[name]):
            x, y = rng.uniform(-POS_RANGE_M, POS_RANGE_M, 2)
            yaw = rng.uniform(0, 2 * np.pi)
            pose = Pose.from_xy_yaw(x, y, yaw)
            st = _state(SceneState, names, name, pose)
            frames = {k: world.render_state("under", st, LightState(ceiling=(k,)), 100 * run + k)[0]
                      for k in range(rig.ceiling.count)}
            truth = _placed(mesh, pose)
            if run == 0:
                first_frames[name], first_truth[name] = frames, truth
            res, views = reconstruct_from_frames(frames, model, lights_cal)
            run_info = {"pose": [float(x), float(y), float(np.degrees(yaw))],
                        "views_used": list(res.views_used), "ok": res.ok, "reason": res.reason}
            if res.ok:
                r, ra = _errors(res.mesh, truth, diam, samples, run)
                rec_t.append(r)
                rec_a.append(ra)
                run_info["faces"] = len(res.mesh.faces)
                run_info["watertight"] = bool(res.mesh.is_watertight)
                for k_, v_ in _containment(res.mesh, truth).items():
                    bias[k_].append(v_)
                bias["shadow_area_bias_pct"].append(
                    _shadow_area_bias(views, truth, rig.ceiling.positions))
            fl = _floor(truth, rig)
            for k_, v_ in _containment(fl.mesh, truth).items():
                bias[f"floor_{k_}"].append(v_)
            f, fa = _errors(fl.mesh, truth, diam, samples, run)
            fl_t.append(f)
            fl_a.append(fa)
            info.append(run_info)
        entry = {"diameter_m": diam, "runs": info,
                 **{k_: float(np.mean(v_)) for k_, v_ in bias.items() if v_}}
        for tag, rs in (("", rec_t), ("aligned_", rec_a), ("floor_", fl_t),
                        ("floor_aligned_", fl_a)):
            if rs:
                for a in ("max", "mean", "rms"):
                    entry[f"{tag}{a}_pct"] = _avg(rs, f"{a}_pct")
                    entry[f"{tag}{a}_m"] = _avg(rs, f"{a}_m")
        meta["objects"][name] = entry
        print(f"{name:14s} mean {entry.get('mean_pct', float('nan')):.3f} % "
              f"rms {entry.get('rms_pct', float('nan')):.3f} % "
              f"max {entry.get('max_pct', float('nan')):.2f} % | floor mean "
              f"{entry['floor_mean_pct']:.3f} %", flush=True)
    for name in ("cone", "pyramid"):
        e = meta["objects"][name]
        figures[f"{name}_mean_pct"] = e["mean_pct"]
        figures[f"{name}_rms_pct"] = e["rms_pct"]
        figures[f"{name}_max_pct"] = e["max_pct"]
        figures[f"{name}_floor_mean_pct"] = e["floor_mean_pct"]
        meta[f"{name}_aligned"] = {k: e[f"aligned_{k}_pct"] for k in ("mean", "rms", "max")}
        meta[f"{name}_floor"] = {k: e[f"floor_{k}_pct"] for k in ("mean", "rms", "max")}
        meta[f"{name}_bias"] = {k: e[k] for k in (
            "shadow_area_bias_pct", "truth_outside_hull_pct", "hull_excess_pct",
            "floor_truth_outside_hull_pct", "floor_hull_excess_pct")}
    meta["bias_note"] = (
        "A visual hull contains its object and overshoots it (blind spots); the floor is that "
        "from exact shadows. The imaging pipeline's shadows come out slightly small "
        "(shadow_area_bias_pct < 0: the 50 % level under blur and the polygon's chords lie "
        "inside convex borders), so its hull misses a little of the object "
        "(truth_outside_hull_pct) and overshoots less: its Metro errors can fall below the "
        "floor's. The floor is then the reference of an unbiased pipeline, not a bound.")

    # --- speed: seven frames to a mesh ---------------------------------------------------
    for name in names:
        frames = first_frames[name]
        ts = []
        for _ in range(WARMUP):  # untimed: caches and allocator settle after the renders
            reconstruct_from_frames(frames, model, lights_cal)
        cpu = []
        for _ in range(repeats if name in ("cone", "pyramid") else max(3, repeats // 5)):
            ref.between()
            c0 = time.thread_time()
            res, _ = reconstruct_from_frames(frames, model, lights_cal)
            cpu.append((time.thread_time() - c0) * 1e3)
            ts.append(res.timings_ms)
        med = {k: float(np.median([t[k] for t in ts])) for k in ts[0]}
        meta["objects"][name]["hull_ms"] = med
        meta["objects"][name]["hull_cpu_ms"] = float(np.median(cpu))
        meta["objects"][name]["hull_method"] = res.method
        if name in ("cone", "pyramid"):
            figures[f"hull_ms_{name}_median"] = med["total"]
            figures[f"hull_cpu_ms_{name}_median"] = float(np.median(cpu))

    # --- cross-check against MeshLab ------------------------------------------------------
    cone = lib.mesh("cone")
    pose = Pose.from_xy_yaw(0.03, -0.02, 0.4)
    truth = _placed(cone, pose)
    frames = {k: world.render_state("under", _state(SceneState, names, "cone", pose),
                                    LightState(ceiling=(k,)), 900 + k)[0]
              for k in range(rig.ceiling.count)}
    res, _ = reconstruct_from_frames(frames, model, lights_cal)
    ours = metro(res.mesh, truth, diameter_m=d_cone, samples=samples)
    ml = pymeshlab_hausdorff(res.mesh, truth, samples=samples)
    figures["metro_pymeshlab_ratio"] = ours.mean_m / ml["mean_m"]
    meta["metro_vs_pymeshlab"] = {"ours": ours.to_dict(), "pymeshlab": ml}
    del world

    # --- 640x480 --------------------------------------------------------------------------
    rig640 = rig.with_resolution(640, 480)
    w640 = _world(TwinWorld, Scenario, rig640, {"cone": "cone"})
    model640 = calibrate_under((640, 480)).model
    rt, ft = [], []
    for run in range(1 if quick else 3):
        x, y = rng.uniform(-POS_RANGE_M, POS_RANGE_M, 2)
        pose = Pose.from_xy_yaw(x, y, rng.uniform(0, 2 * np.pi))
        st = _state(SceneState, ["cone"], "cone", pose)
        frames = {k: w640.render_state("under", st, LightState(ceiling=(k,)), 100 * run + k)[0]
                  for k in range(rig.ceiling.count)}
        truth = _placed(cone, pose)
        res, _ = reconstruct_from_frames(frames, model640, lights_cal)
        rt.append(metro(res.mesh, truth, diameter_m=d_cone, samples=samples))
        ft.append(metro(_floor(truth, rig).mesh, truth, diameter_m=d_cone,
                        samples=samples))
    figures["cone_mean_pct_640x480"] = _avg(rt, "mean_pct")
    figures["cone_floor_mean_pct_640x480"] = _avg(ft, "mean_pct")
    meta["cone_640x480"] = {"rms_pct": _avg(rt, "rms_pct"), "max_pct": _avg(rt, "max_pct")}
    del w640

    # --- the side silhouette on the cylinder ---------------------------------------------
    wcyl = _world(TwinWorld, Scenario, rig, {"cylinder": "cylinder"})
    cyl = lib.mesh("cylinder")
    d_cyl = horizontal_diameter(cyl)
    side_r, noside_r, floor_r, floor_side_r = [], [], [], []
    side_ms = []
    for run in range(1 if quick else 3):
        x, y = rng.uniform(-POS_RANGE_M, POS_RANGE_M, 2)
        pose = Pose.from_xy_yaw(x, y, rng.uniform(0, 2 * np.pi))
        st = _state(SceneState, ["cylinder"], "cylinder", pose)
        frames, side = {}, []
        for k in range(rig.ceiling.count):
            frames[k] = wcyl.render_state("under", st, LightState(ceiling=(k,)), 100 * run + k)[0]
            side.append(wcyl.render_state("side", st, LightState(ceiling=(k,), side=True),
                                          100 * run + k)[0])
        truth = _placed(cyl, pose)
        res0, _ = reconstruct_from_frames(frames, model, lights_cal)
        res1, _ = reconstruct_from_frames(frames, model, lights_cal, side_frames=side,
                                          side_model=side_cal.model)
        side_ms.append(res1.timings_ms["total"])
        noside_r.append(metro(res0.mesh, truth, diameter_m=d_cyl, samples=samples))
        side_r.append(metro(res1.mesh, truth, diameter_m=d_cyl, samples=samples))
        floor_r.append(metro(_floor(truth, rig).mesh, truth, diameter_m=d_cyl,
                             samples=samples))
        floor_side_r.append(metro(_floor_with_side(truth, rig,
                                                   wcyl.models["side"]).mesh, truth,
                                  diameter_m=d_cyl, samples=samples))
    figures["cylinder_side_mean_pct"] = _avg(side_r, "mean_pct")
    figures["cylinder_side_max_pct"] = _avg(side_r, "max_pct")
    meta["cylinder"] = {
        "side_capture": "max over the side frames taken with each ceiling light on in turn, "
                        "side spotlight on",
        "side": {a: _avg(side_r, f"{a}_pct") for a in ("mean", "rms", "max")},
        "no_side": {a: _avg(noside_r, f"{a}_pct") for a in ("mean", "rms", "max")},
        "floor_no_side": {a: _avg(floor_r, f"{a}_pct") for a in ("mean", "rms", "max")},
        "floor_side": {a: _avg(floor_side_r, f"{a}_pct") for a in ("mean", "rms", "max")},
        "floor_side_note": "depends on the side camera's height: the higher it is, the more "
                           "of the flat top's blind-spot cap its silhouette cuts",
        "hull_ms_with_side": float(np.median(side_ms))}
    del wcyl

    # --- cost against the number of lights and the polygon tolerance ----------------------
    scaling = {}
    with tempfile.TemporaryDirectory() as tmp:
        for count in (7, 12, 24):
            p = Path(tmp) / f"ring{count}.toml"
            p.write_text(f'extends = "{REF_RIG}"\n[ceiling_lights]\ncount = {count}\n')
            rign = load_rig(p)
            wn = _world(TwinWorld, Scenario, rign, {"cone": "cone"})
            pose = Pose.from_xy_yaw(0.03, -0.02, 0.4)
            st = _state(SceneState, ["cone"], "cone", pose)
            frames = {k: wn.render_state("under", st, LightState(ceiling=(k,)), k)[0]
                      for k in range(count)}
            truth = _placed(cone, pose)
            ts, cpu = [], []
            for _ in range(WARMUP):
                reconstruct_from_frames(frames, model, rign.ceiling.positions)
            for _ in range(max(3, repeats // 3)):
                ref.between()
                c0 = time.thread_time()
                res, _ = reconstruct_from_frames(frames, model, rign.ceiling.positions)
                cpu.append((time.thread_time() - c0) * 1e3)
                ts.append(res.timings_ms["total"])
            r = metro(res.mesh, truth, diameter_m=d_cone, samples=samples // 2)
            scaling[f"lights_{count}"] = {"hull_ms_median": float(np.median(ts)),
                                          "hull_cpu_ms_median": float(np.median(cpu)),
                                          "hull_stage_ms": {k: res.timings_ms[k] for k in (
                                              "polygons", "intersect")},
                                          "mean_pct": r.mean_pct, "max_pct": r.max_pct}
            del wn
    frames = first_frames["cone"]
    # the tolerance the cone's views actually use: the blurred trace's
    # (smooth_simplify_tol_m) where nothing thin was found, the fine trace's (simplify_tol_m)
    # otherwise; every field in use is swept
    _, views0 = reconstruct_from_frames(frames, model, lights_cal)
    traces = sorted({v.trace for v in views0})
    tol_fields = ((["smooth_simplify_tol_m"] if "blurred" in traces else [])
                  + (["simplify_tol_m"] if "fine" in traces else []))
    for tol in (0.5e-3, 1e-3, 1.5e-3, 2e-3, 3e-3):
        cfg = dataclasses.replace(RECONSTRUCTION, **{f: tol for f in tol_fields})
        ts, nv = [], 0
        for _ in range(max(3, repeats // 3)):
            res, views = reconstruct_from_frames(frames, model, lights_cal, cfg=cfg)
            ts.append(res.timings_ms["total"])
            nv = sum(v.n_vertices for v in views)
        r = metro(res.mesh, first_truth["cone"], diameter_m=d_cone, samples=samples // 2)
        scaling[f"tol_{tol * 1e3:.1f}mm"] = {"hull_ms_median": float(np.median(ts)),
                                             "polygon_vertices": nv, "mean_pct": r.mean_pct,
                                             "max_pct": r.max_pct}
    scaling["tol_fields"] = tol_fields
    scaling["tol_traces"] = traces
    scaling["note"] = ("lights_N: rings of N lights at the rig's nominal positions (no rod "
                       "session for them), the calibrated under-desk camera; tol_X: the "
                       "cone's first capture with the Reconstruction fields in tol_fields "
                       "(the tolerance of the traces its views took, tol_traces) set to X")
    meta["scaling"] = scaling
    figures["hull_ms_24_lights"] = scaling["lights_24"]["hull_ms_median"]
    figures["hull_cpu_ms_24_lights"] = scaling["lights_24"]["hull_cpu_ms_median"]

    # --- the peer: voxel carving from the same frames, camera and lights -----------------
    from _carve import carve_mesh

    carve_meta = {}
    for name in ("cone", "pyramid"):
        frames, truth = first_frames[name], first_truth[name]
        _, views = reconstruct_from_frames(frames, model, lights_cal)
        regions = [v.region_desk for v in views if v.usable]
        diam = horizontal_diameter(lib.mesh(name))
        for vox in ((2e-3, 1e-3) if name == "cone" else (2e-3,)):
            t0 = time.perf_counter()
            mesh, nvox = carve_mesh(frames, model, lights_cal, regions, vox)
            ms = (time.perf_counter() - t0) * 1e3
            r = metro(mesh, truth, diameter_m=diam, samples=samples)
            tag = f"carve_{vox * 1e3:.0f}mm"
            carve_meta[f"{name}_{tag}"] = {"ms": ms, "voxels_kept": nvox,
                                          "watertight": bool(mesh.is_watertight),
                                          **r.to_dict(), **_containment(mesh, truth)}
            if name == "cone":
                figures[f"{tag}_ms"] = ms
                figures[f"{tag}_cone_mean_pct"] = r.mean_pct
    figures["hull_speedup_vs_carve_1mm"] = figures["carve_1mm_ms"] / figures[
        "hull_ms_cone_median"]
    carve_meta["method"] = ("benchmarks/_carve.py: a numpy voxel carve (nearest-pixel "
                            "silhouette look-up through the calibrated camera from the "
                            "calibrated lights) and scikit-image marching cubes; one run "
                            "each (seconds: its timing is not a median); pwb's figures are "
                            "cone_mean_pct (3 runs) and hull_ms_cone_median")
    meta["carve_peer"] = carve_meta

    # --- organic objects: thin features, many-vertex shadows -------------------------------
    figures.update(bench_organic(meta, rig, model, lights_cal, rng, quick, samples, repeats,
                                 ref))
    meta["wall_s"] = time.perf_counter() - t_start
    meta["quick"] = quick
    ref.sample()
    order = ["cone_mean_pct", "cone_rms_pct", "cone_max_pct", "pyramid_mean_pct",
             "pyramid_rms_pct", "pyramid_max_pct", "cone_floor_mean_pct",
             "pyramid_floor_mean_pct", "cone_mean_pct_640x480", "cone_floor_mean_pct_640x480",
             "cylinder_side_mean_pct", "cylinder_side_max_pct", "hull_ms_cone_median",
             "hull_ms_pyramid_median", "hull_cpu_ms_cone_median", "hull_cpu_ms_pyramid_median",
             "metro_pymeshlab_ratio", "hull_ms_24_lights", "hull_cpu_ms_24_lights",
             "hull_ms_organic_max", "hull_cpu_ms_organic_max", "organic_floor_ratio_max_320x240",
             "organic_floor_ratio_max_640x480", "organic_missed_volume_pct_max",
             "carve_2mm_ms", "carve_2mm_cone_mean_pct", "carve_1mm_ms",
             "carve_1mm_cone_mean_pct", "hull_speedup_vs_carve_1mm"]
    figures = {k: figures[k] for k in order}
    ref.add_to(figures, meta)
    write_results(args.out, figures, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
