"""The light-layout designer: floor speed, sweep wall time on the local pool and on Ray,
Ray's scaling and per-task overhead, and the reference ring against best7.

Run: ``python benchmarks/bench_design.py [--quick] [--out FILE]``. Writes
``benchmarks/results/design.json``.

- ``floor_evals_per_s_per_core``: one floor evaluation (the cone at the desk centre on the
  reference rig: seven exact shadows, the hull, Metro with 10,000 samples per direction)
  repeated in this process pinned to one core; 1 / median time.
- ``sweep20_s_local`` / ``sweep20_s_ray``: a 20-layout random sweep (ring radius and
  height, a second ring; cone and box, one pose each, Metro 2,000 samples: 40 floor units)
  on the local pool with 2 workers and on a local Ray instance with 2 workers (its start-up
  not included: ``meta.ray_init_s``).
- ``ray_scaling_2v1``: the same sweep's wall time on Ray with 1 worker over 2 workers.
- ``ray_overhead_frac``: 40 floor units on Ray with 1 worker, one at a time: (wall time -
  the units' own time measured inside the tasks) / the units' own time.
- ``floor_mean_pct_*`` / ``rendered_mean_pct_*``: ``pwb design compare reference best7
  --render`` over the (object, pose) pairs both rigs reconstruct, on poses the best7 sweep
  never used (seed 4242, 2 poses of each of the eight
  default objects): floor, and the twin rendering with the pipeline reconstructing,
  calibrated as ``pwb run`` calibrates. ``--quick``: cone and cylinder, one pose.
  ``--confirm DIR`` takes that comparison from a finished ``pwb design sweep``
  confirmation (``DIR/results.json`` of ``confirm/``: the same call, the base rig and the
  sweep's best layout, which ``scenes/rigs/best7.toml`` copies) instead of rendering again.

Wall-clock figures on a shared machine are noisy: the load average is in ``meta``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import ROOT, parse_args, write_results  # noqa: E402

REF = ROOT / "scenes" / "rigs" / "reference.toml"
BEST7 = ROOT / "scenes" / "rigs" / "best7.toml"
SWEEP20 = f'''
base = "{REF}"
method = "random"
trials = 20
batch = 20
seed = 6
[evaluate]
objects = ["cone", "box"]
poses = 1
samples = 2000
[space]
"ceiling_lights.radius" = {{ min = 0.8, max = 1.6 }}
"ceiling_lights.height" = {{ min = 1.4, max = 2.4 }}
"ring2.count" = {{ min = 0, max = 2 }}
'''


def _floor_speed(repeats: int) -> tuple[float, list]:
    from pwb.design.floor import floor_unit
    from pwb.design.rigfile import read_flat

    flat = read_flat(REF)
    task = {"rig": flat, "object": "cone", "pose": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0,
                                                    "index": 0}, "seed": 0, "samples": 10_000}
    floor_unit(task)  # warm: meshes, view region, imports
    ts = []
    for i in range(repeats):
        task["pose"]["x"] = 1e-4 * (i + 1)  # a new pose each time: no cached truth side
        t0 = time.perf_counter()
        floor_unit(task)
        ts.append(time.perf_counter() - t0)
    return 1.0 / float(np.median(ts)), ts


def _sweep_s(engine, tmp: Path, tag: str) -> float:
    from pwb.design.spec import load_spec
    from pwb.design.sweep import run_sweep

    spec_path = tmp / "sweep20.toml"
    spec_path.write_text(SWEEP20)
    spec = load_spec(spec_path)
    t0 = time.perf_counter()
    state = run_sweep(spec, tmp / f"sweep20_{tag}", engine)
    dt = time.perf_counter() - t0
    assert len(state["trials"]) == 20
    return dt, state


def _overhead(ray, n: int) -> dict:
    from pwb.design.engines import run_unit
    from pwb.design.evaluate import floor_tasks
    from pwb.design.objects import draw_poses
    from pwb.design.rigfile import read_flat

    @ray.remote(num_cpus=1)
    def timed(kind, task):
        t0 = time.perf_counter()
        run_unit(kind, task)
        return time.perf_counter() - t0

    flat = read_flat(REF)
    tasks = floor_tasks(flat, draw_poses(["cone", "box"], n // 2, 11, (0.8, 0.6)), 11, 2000)
    ray.get(timed.remote("floor", tasks[0]))  # warm the worker
    inside, walls = [], []
    for t in tasks:
        t0 = time.perf_counter()
        inside.append(ray.get(timed.remote("floor", t)))
        walls.append(time.perf_counter() - t0)
    own, wall = float(np.sum(inside)), float(np.sum(walls))
    return {"frac": (wall - own) / own, "units": len(tasks),
            "median_overhead_ms": float(np.median(np.array(walls) - np.array(inside)) * 1e3),
            "median_unit_ms": float(np.median(inside) * 1e3)}


def _confirm_arg() -> Path | None:
    import sys

    if "--confirm" not in sys.argv:
        return None
    i = sys.argv.index("--confirm")
    path = Path(sys.argv[i + 1])
    del sys.argv[i:i + 2]
    return path


def _from_folder(folder: Path) -> tuple[dict, dict, dict]:
    """(reference, best) results and meta from a compare / confirmation folder."""
    import json

    data = json.loads((folder / "results.json").read_text())
    ref, best = data["results"][:2]
    return ref, best, {"source": str(folder / "results.json"), "rigs": data["rigs"][:2],
                       "objects": data["objects"], "poses": data["poses"],
                       "seed": data["seed"], "samples": data["samples"],
                       "comparison": data["comparison"][:1]}


def main() -> int:
    confirm = _confirm_arg()
    args = parse_args("design", __doc__.splitlines()[0])
    from pwb.env import configure_llvm

    configure_llvm()
    from pwb.design.engines import LocalEngine, RayEngine
    from pwb.design.report import write_compare

    quick = args.quick
    figures, meta = {}, {"load_average_at_start": [round(x, 2) for x in os.getloadavg()],
                         "quick": quick}
    # --- one core: floor evaluations -----------------------------------------------------
    mask = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {max(mask)})
    fps, ts = _floor_speed(3 if quick else 7)
    os.sched_setaffinity(0, mask)
    figures["floor_evals_per_s_per_core"] = fps
    meta["floor_eval_s"] = ts
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # --- a 20-layout sweep: local pool, Ray 2 workers, Ray 1 worker ----------------------
        with LocalEngine(2, progress=False) as eng:
            figures["sweep20_s_local"], local = _sweep_s(eng, tmp, "local")
        t0 = time.perf_counter()
        ray2 = RayEngine(workers=2, progress=False)
        meta["ray_init_s"] = time.perf_counter() - t0
        ray2.map("floor", [])  # nothing: the instance is up
        figures["sweep20_s_ray"], on_ray = _sweep_s(ray2, tmp, "ray2")
        ray2.close()
        same = all(local["trials"][i]["value"] == on_ray["trials"][i]["value"]
                   for i in local["trials"])
        meta["sweep20_same_results_local_and_ray"] = same
        ray1 = RayEngine(workers=1, progress=False)
        s1, _ = _sweep_s(ray1, tmp, "ray1")
        meta["sweep20_s_ray_1worker"] = s1
        figures["ray_scaling_2v1"] = s1 / figures["sweep20_s_ray"]
        ov = _overhead(ray1.ray, 10 if quick else 40)
        ray1.close()
        figures["ray_overhead_frac"] = ov["frac"]
        meta["ray_overhead"] = ov
    # --- reference against best7, rendered, on unseen poses -------------------------------
    from pwb.design.objects import DEFAULT_OBJECTS

    if confirm is not None:
        ref, best, cmeta = _from_folder(confirm)
        objects = cmeta["objects"]
    else:
        objects = ("cone", "cylinder") if quick else DEFAULT_OBJECTS
        out = ROOT / "out" / "design" / ("bench_confirm_quick" if quick else "bench_confirm")
        with LocalEngine(2, progress=False) as eng:
            t0 = time.perf_counter()
            res = write_compare([REF, BEST7], out, objects=objects, poses=1 if quick else 2,
                                seed=4242, samples=10_000, render=True, engine=eng,
                                calibration_root=ROOT / "out" / "design" / "calibration")
            meta["compare_render_s"] = time.perf_counter() - t0
        ref, best = res["results"]
        cmeta = {"source": str(out), "objects": list(objects), "seed": 4242,
                 "comparison": res["comparison"], "lines": res["summary_lines"]}
    # the same poses for both rigs: the (object, pose) pairs both reconstructed
    cmp = cmeta["comparison"][0]
    figures["floor_mean_pct_reference"] = cmp["floor"]["a_mean"]
    figures["floor_mean_pct_best7"] = cmp["floor"]["b_mean"]
    figures["rendered_mean_pct_reference"] = cmp["rendered"]["a_mean"]
    figures["rendered_mean_pct_best7"] = cmp["rendered"]["b_mean"]
    figures["floor_ratio_best7_reference"] = cmp["floor"]["b_mean"] / cmp["floor"]["a_mean"]
    figures["rendered_ratio_best7_reference"] = (cmp["rendered"]["b_mean"]
                                                 / cmp["rendered"]["a_mean"])
    cmeta["pairs"] = {"floor": cmp["floor"]["n"], "rendered": cmp["rendered"]["n"]}
    cmeta["own_reconstructed_means"] = {
        "note": "each rig's mean over the poses it reconstructed (best7 also reconstructs "
                "poses near the desk's edge that the reference cannot, and they are hard)",
        "floor": [ref["floor_mean_pct"], best["floor_mean_pct"]],
        "rendered": [ref["rendered"]["rendered_mean_pct"],
                     best["rendered"]["rendered_mean_pct"]]}
    cmeta.update({
        "reconstructed": {"reference": [ref["reconstructed"], ref["units"]],
                          "best7": [best["reconstructed"], best["units"]]},
        "rendered_reconstructed": {
            "reference": [ref["rendered"]["reconstructed"], ref["rendered"]["units"]],
            "best7": [best["rendered"]["reconstructed"], best["rendered"]["units"]]},
        "coverage_pct": {"reference": ref["coverage_pct"], "best7": best["coverage_pct"]},
        "pointing_pct": {"reference": ref["pointing_pct"], "best7": best["pointing_pct"]},
        "per_object_floor": {n: [ref["per_object"][n]["mean_pct"],
                                 best["per_object"][n]["mean_pct"]] for n in objects},
        "per_object_rendered": {n: [ref["rendered"]["per_object"][n]["mean_pct"],
                                    best["rendered"]["per_object"][n]["mean_pct"]]
                                for n in objects}})
    meta["compare"] = cmeta
    meta["targets"] = {"ray_scaling_2v1": ">= 1.7 on 2 idle cores",
                       "ray_overhead_frac": "<= 0.05",
                       "floor_ratio_best7_reference": "<= 0.75",
                       "rendered_ratio_best7_reference": "<= 0.80"}
    write_results(args.out, figures, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
