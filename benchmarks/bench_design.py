"""The light-layout designer: floor speed, sweep wall time on the local pool and on Ray,
Ray's scaling and per-task overhead, and the reference ring against best7.

Run: ``python benchmarks/bench_design.py [--quick] [--out FILE]``. Writes
``benchmarks/results/design.json``.

- ``floor_evals_per_s_per_core``: one floor evaluation (the cone at the desk centre on the
  reference rig: seven exact shadows, the hull, Metro with 10,000 samples per direction)
  repeated in this process pinned to one core; 1 / median time.
- ``sweep20_s_local`` / ``sweep20_s_ray``: a 20-layout random sweep (ring radius and
  height, a second ring; cone and box, one pose each, Metro 2,000 samples: 2 base-rig
  units, then 40 floor units submitted at once) on the local pool with 2 workers and on a
  local Ray instance with 2 workers. Timed: ``run_sweep`` alone, on workers that are
  already up, as on a running cluster: the instance's start-up (``meta.ray_init_s``) and
  each worker's (process start, imports, first-call caches: :func:`~pwb.design.engines.
  warm_workers` runs one floor unit on every worker first, ``meta.warm``) are not timed.
  Median of ``meta.repeats`` runs, the engines alternating (Ray 2, Ray 1, Ray 2, ...).
- ``ray_scaling_2v1``: the same sweep's wall time on Ray with 1 worker over 2 workers
  (medians; each repeat's ratio in ``meta.ray_scaling_runs``). ``meta.worker_cores``: the
  CPU seconds the workers used per second of each sweep (from ``/proc``): 2 and 1 on idle
  cores; when other work holds the machine it shows what the workers got, and a ratio
  below 1.7 with ``worker_cores`` well under 2 is contention, not the engine.
- ``ray_overhead_frac``: 40 floor units on Ray with 1 worker, in the batches
  :class:`~pwb.design.engines.RayEngine` sends (``unit_batches``: up to 8 units a task),
  one task at a time: (wall time - the tasks' own time measured inside them) / the tasks'
  own time. ``meta.ray_overhead``: the round trip per task (ms) and the units per task.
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


def _warm(engine) -> dict:
    """Start ``engine``'s workers and run a floor unit on each (not timed by the sweep)."""
    from pwb.design.engines import warm_workers
    from pwb.design.rigfile import read_flat

    task = {"rig": read_flat(REF), "object": "cone", "seed": 0, "samples": 500,
            "pose": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0, "index": 0}}
    t0 = time.perf_counter()
    pids = warm_workers(engine, "floor", task)
    return {"workers": engine.workers, "warmed": len(pids), "pids": pids,
            "s": time.perf_counter() - t0}


def _cpu_s(pids) -> float:
    """CPU seconds (user + system) the processes ``pids`` have used so far."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def _sweep_s(engine, tmp: Path, tag: str, pids=()) -> float:
    from pwb.design.spec import load_spec
    from pwb.design.sweep import run_sweep

    spec_path = tmp / "sweep20.toml"
    spec_path.write_text(SWEEP20)
    spec = load_spec(spec_path)
    c0, t0 = _cpu_s(pids), time.perf_counter()
    state = run_sweep(spec, tmp / f"sweep20_{tag}", engine)
    dt = time.perf_counter() - t0
    assert len(state["trials"]) == 20
    # the cores the workers got: near their number on idle cores, less under contention
    state["worker_cores"] = (_cpu_s(pids) - c0) / dt
    return dt, state


def _overhead(ray, n: int) -> dict:
    from pwb.design.engines import run_units, unit_batches
    from pwb.design.evaluate import floor_tasks
    from pwb.design.objects import draw_poses
    from pwb.design.rigfile import read_flat

    @ray.remote(num_cpus=1)
    def timed(kind, batch):
        t0 = time.perf_counter()
        run_units(kind, batch)
        return time.perf_counter() - t0

    flat = read_flat(REF)
    tasks = floor_tasks(flat, draw_poses(["cone", "box"], n // 2, 11, (0.8, 0.6)), 11, 2000)
    ray.get(timed.remote("floor", tasks[:1]))  # warm the worker
    batches = [tasks[b] for b in unit_batches(len(tasks), 1)]  # as RayEngine sends them
    inside, walls = [], []
    for b in batches:
        t0 = time.perf_counter()
        inside.append(ray.get(timed.remote("floor", b)))
        walls.append(time.perf_counter() - t0)
    own, wall = float(np.sum(inside)), float(np.sum(walls))
    return {"frac": (wall - own) / own, "units": len(tasks), "tasks": len(batches),
            "units_per_task": [len(b) for b in batches],
            "median_overhead_ms": float(np.median(np.array(walls) - np.array(inside)) * 1e3),
            "median_task_ms": float(np.median(inside) * 1e3),
            "median_unit_ms": float(np.median(np.array(inside) / [len(b) for b in batches])
                                    * 1e3)}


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
        repeats = 1 if quick else 3
        meta["repeats"] = repeats
        meta["timed"] = ("run_sweep only, on warm workers (instance and worker start-up, "
                         "imports and first-call caches before the timing)")
        meta["warm"], meta["ray_init_s"] = {}, []
        meta["worker_cores"] = {}
        with LocalEngine(2, progress=False) as eng:
            meta["warm"]["local"] = _warm(eng)
            figures["sweep20_s_local"], local = _sweep_s(eng, tmp, "local",
                                                         meta["warm"]["local"]["pids"])
            meta["worker_cores"]["local"] = local["worker_cores"]
        runs: dict[int, list[float]] = {2: [], 1: []}
        results = {}
        for r in range(repeats):
            for w in (2, 1):
                t0 = time.perf_counter()
                ray = RayEngine(workers=w, progress=False)
                meta["ray_init_s"].append(time.perf_counter() - t0)
                warm = meta["warm"][f"ray{w}_{r}"] = _warm(ray)
                dt, results[w] = _sweep_s(ray, tmp, f"ray{w}_{r}", warm["pids"])
                runs[w].append(dt)
                meta["worker_cores"][f"ray{w}_{r}"] = results[w]["worker_cores"]
                if w == 1 and r == repeats - 1:
                    ov = _overhead(ray.ray, 10 if quick else 40)
                ray.close()
        figures["sweep20_s_ray"] = float(np.median(runs[2]))
        meta["sweep20_s_ray_runs"] = runs[2]
        meta["sweep20_s_ray_1worker"] = float(np.median(runs[1]))
        meta["sweep20_s_ray_1worker_runs"] = runs[1]
        figures["ray_scaling_2v1"] = meta["sweep20_s_ray_1worker"] / figures["sweep20_s_ray"]
        meta["ray_scaling_runs"] = [a / b for a, b in zip(runs[1], runs[2], strict=True)]
        c = meta["worker_cores"]
        cpu = {w: float(np.median([runs[w][r] * c[f"ray{w}_{r}"] for r in range(repeats)]))
               for w in (1, 2)}
        meta["ray_cpu_s"] = cpu
        meta["ray_scaling_2v1_cpu_estimate"] = {
            "value": 2.0 * cpu[1] / cpu[2],
            "note": "not measured: the scaling if each worker had a free core and stayed busy "
                    "(2 x the 1-worker sweep's worker CPU seconds / the 2-worker sweep's); "
                    "read it beside ray_scaling_2v1 when worker_cores is well under the "
                    "workers' number"}
        same = all(local["trials"][i]["value"] == results[w]["trials"][i]["value"]
                   for i in local["trials"] for w in (1, 2))
        meta["sweep20_same_results_local_and_ray"] = same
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
