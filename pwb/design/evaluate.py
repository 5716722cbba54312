"""One rig's evaluation: the floor over an object set, coverage, pointing, cost, and
(optionally) the rendered pipeline.

Stage: design. :func:`evaluate_rig` draws the poses (:mod:`pwb.design.objects`), hands the
units to an engine (:mod:`pwb.design.engines`) and gathers a JSON-able result that
:mod:`pwb.design.report` turns into ``results.json``, figures and ``report.html``.
"""

from __future__ import annotations

import logging
from pathlib import Path

from pwb.design.cost import layout_cost
from pwb.design.coverage import DEFAULT_HEIGHT_M, DEFAULT_RADIUS_M, coverage_map
from pwb.design.floor import DEFAULT_SAMPLES
from pwb.design.objects import DEFAULT_OBJECTS, check_names, draw_poses
from pwb.design.pointing import pointing_coverage
from pwb.design.rigfile import read_flat, rig_from_flat
from pwb.design.summary import SCORES, summarise  # noqa: F401  (re-exported)

log = logging.getLogger(__name__)

def floor_tasks(flat: dict, poses: dict, seed: int, samples: int = DEFAULT_SAMPLES, *,
                side_first: bool = False) -> list[dict]:
    """One floor task per (object, pose); ``side_first``: the blind spot with the side
    camera too, on each object's first pose."""
    return [{"rig": flat, "object": name, "pose": p.to_dict(), "seed": int(seed) + p.index,
             "samples": int(samples), "side": bool(side_first and p.index == 0)}
            for name, ps in poses.items() for p in ps]


def layout_metrics(flat: dict, floor_results: list[dict], objects, *,
                   coverage_height: float = DEFAULT_HEIGHT_M,
                   coverage_radius: float = DEFAULT_RADIUS_M) -> dict:
    """Everything one layout is judged by, from its floor units and its geometry."""
    rig = rig_from_flat(flat)
    summ = summarise(floor_results, objects)
    cov = coverage_map(rig, coverage_height, coverage_radius)
    pt = pointing_coverage(rig)
    cost = layout_cost(rig, [r["hull_ms"] for r in floor_results if r.get("ok")])
    return {**{k: v for k, v in summ.items() if k != "per_object"},
            "per_object": summ["per_object"], "coverage_pct": cov.coverage_pct,
            "pointing_pct": pt["pointing_pct"], "lights": cost["lights"],
            "capture_s": cost["capture_s"], "hull_ms_median": cost.get("hull_ms_median"),
            "_coverage": cov, "_pointing": pt, "_cost": cost}


def evaluate_rig(rig_path: str | Path, *, objects=DEFAULT_OBJECTS, poses: int = 3,
                 seed: int = 0, samples: int = DEFAULT_SAMPLES, render: bool = False,
                 engine=None, coverage_height: float = DEFAULT_HEIGHT_M,
                 coverage_radius: float = DEFAULT_RADIUS_M,
                 calibration_root: str | Path | None = None) -> dict:
    """Evaluate one rig file.

    Parameters
    ----------
    rig_path : path
    objects : sequence of str
        Library objects (default :data:`~pwb.design.objects.DEFAULT_OBJECTS`).
    poses, seed : int
        Poses per object, drawn from ``seed`` (the same seed gives the same poses on any
        rig with the same desk).
    samples : int
        Metro samples per direction.
    render : bool
        Also the rendered pipeline (:mod:`pwb.design.rendered`), calibrated the way
        ``pwb run`` calibrates, into ``calibration_root``.
    engine : LocalEngine or RayEngine, optional
        Default a local pool.

    Returns
    -------
    dict
        JSON-able, plus ``_coverage`` / ``_pointing`` objects for the figures.
    """
    from pwb.design.engines import LocalEngine

    objects = check_names(objects)
    rig_path = Path(rig_path)
    flat = read_flat(rig_path)
    rig = rig_from_flat(flat)
    pose_sets = draw_poses(objects, poses, seed, rig.desk.half_extent)
    own = engine is None
    engine = engine or LocalEngine()
    try:
        floor = engine.map("floor", floor_tasks(flat, pose_sets, seed, samples,
                                                side_first=True), desc=f"floor {rig.name}")
        m = layout_metrics(flat, floor, objects, coverage_height=coverage_height,
                           coverage_radius=coverage_radius)
        out = {"rig": {"name": rig.name, "path": str(rig_path), "lights": rig.ceiling.count,
                       "positions": rig.ceiling.positions.tolist()},
               "objects": list(objects), "poses": poses, "seed": seed, "samples": samples,
               "poses_by_object": {n: [p.to_dict() for p in ps]
                                   for n, ps in pose_sets.items()},
               "floor_units": floor, **m}
        if render:
            from pwb.design.rendered import rendered_stage

            out["rendered"] = rendered_stage(flat, pose_sets, seed, engine,
                                             calibration_root, rig_path=rig_path)
    finally:
        if own:
            engine.close()
    return out
