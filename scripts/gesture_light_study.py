"""Which ceiling light should be the gesture light? Pointing accuracy with each of the seven.

Run: ``python scripts/gesture_light_study.py --seed N [--lights 0,1,6] [--sets bent_,straight]
[--n-straight 60] [--n-bent 100] [--quick] [--geometry] [--cache DIR] [--rig FILE]
[--out FILE]``.

The question (docs/pointing.md, "Limits", bent arms): does a gesture light other than the
reference rig's (``ceiling.gesture_light`` = 0, above and behind the user) fix the bent
arms' p95 tail? For each ceiling light ``k`` it does what ``benchmarks/bench_pointing.py``
does with light ``k`` in place of the rig's gesture light:

1. the side camera calibrated as the benchmark calibrates it (once; the light plays no
   part), the twin with realism on (``TwinWorld(..., realism=True, seed=11)``);
2. the empty-desk backgrounds rendered under light ``k`` (shadow frame: light ``k``
   alone; side frame: light ``k`` and the side spotlight);
3. the poses drawn from ``default_rng(seed)`` in the benchmark's order and counts
   (``bench_pointing.SETS``: 320 straight, 100 bent, 60 flat, 60 fist; each pose keeps
   its render index, so its sensor noise is the benchmark's), and the wanted sets' first
   ``--n-*`` poses rendered under light ``k``;
4. each set replayed by its own unfiltered :class:`pwb.pointing.PointingTracker` given
   the light's position ``rig.ceiling.positions[k]`` (as on hardware: the tracker knows
   the light from the rig, nothing else), and scored by ``bench_pointing.score``.

It prints one line per light and set (direction median / p95 in degrees, fingertip and
cursor median in cm, fraction answered, and the refusal reasons), and ``--out`` writes them
as JSON. ``--geometry`` prints, without rendering, what the desk and the arm's reach allow
under each light: the fraction of poses whose fingertip's shadow falls on the under
camera's view (the desk) and whose arm's shadow leaves it only through the front border
(where the pipeline looks for arms), the upper arm's shadow length on the desk, the share
of poses whose upper arm casts none there (forearm-only shadows, the bent arms' tail
class), where along the arm the shadow enters the desk, and the angle between the light's
ray and the upper arm (how across the light sees it).

``--cache DIR`` keeps each (light, seed, set) rendering as ``DIR/l{k}_{seed}_{set}.pkl``
in ``/tmp/pc/cache.py``'s format (under_model, side_model, light, bg_u, bg_s, desk_z, fps,
pairs) and reuses it on the next run, and the side calibration as
``DIR/calibration.pkl`` (1-3 minutes the first time); a render pair takes about 0.25 s on
one core, so 200 pairs and their replay take 2-3 minutes a light. ``--quick`` renders 20
bent and 15 straight poses. ``--rig`` replaces the reference rig (e.g. a file that
``extends`` it and lists more ``[ceiling_lights] positions``: candidate lights outside the
ring; cache such runs in their own folder, since the cache is keyed by light index).
``--out`` adds, per set, ``per_pose``: (pose number, arm source or refusal reason,
direction error). A study, not a benchmark: nothing under ``benchmarks/results`` is
written, and no rig file is changed. Results: docs/pointing.md,
"Which gesture light (session 11, branch i21-light)".
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

import bench_pointing as bp  # noqa: E402

HALF_DESK = (0.8, 0.6)  # the under camera's view is the desk (m, x and y half extents)


def parse() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=2024, help="pose seed (dev: 2024 555 3131 7117)")
    p.add_argument("--lights", default="0,1,2,3,4,5,6", help="ceiling lights to try")
    p.add_argument("--sets", default="straight,bent_",
                   help="sets to render: straight, bent_, flat_, fist_")
    p.add_argument("--n-straight", type=int, default=60)
    p.add_argument("--n-bent", type=int, default=100)
    p.add_argument("--n-flat", type=int, default=60)
    p.add_argument("--n-fist", type=int, default=60)
    p.add_argument("--quick", action="store_true", help="20 bent, 15 straight/flat/fist poses")
    p.add_argument("--geometry", action="store_true", help="no renders: what each light allows")
    p.add_argument("--cache", type=Path, default=None, help="keep / reuse renderings here")
    p.add_argument("--rig", type=Path, default=ROOT / "scenes" / "rigs" / "reference.toml",
                   help="rig file (default: the reference rig; another rig's ceiling "
                   "positions may add candidate lights, e.g. outside the ring)")
    p.add_argument("--out", type=Path, default=None, help="JSON of the figures")
    return p.parse_args()


def wanted(args) -> dict[str, int]:
    """Set prefix -> number of poses to render (the first of the benchmark's draw)."""
    n = {"": args.n_straight, "bent_": args.n_bent, "flat_": args.n_flat,
         "fist_": args.n_fist}
    if args.quick:
        n = {"": 15, "bent_": 20, "flat_": 15, "fist_": 15}
    names = [s if s != "straight" else "" for s in args.sets.split(",")]
    return {pre: min(n[pre], bp.SETS[pre][2]) for pre in names}


def draw_poses(seed: int) -> list[tuple[str, int, object]]:
    """(prefix, render index, pose) for every pose the benchmark draws from ``seed``."""
    from twin.arm import random_arm_pose

    rng = np.random.default_rng(seed)
    out, index = [], 1
    for prefix, (bent, hand, n_full, _) in bp.SETS.items():
        for _ in range(n_full):
            out.append((prefix, index, random_arm_pose(rng, bent=bent, hand=hand)))
            index += 1
    return out


def _shadow(p: np.ndarray, L: np.ndarray) -> np.ndarray:
    """(..., 2) desk points (x, y) of the light's shadows of world points ``p`` (..., 3)."""
    s = L[2] / (L[2] - p[..., 2])
    return (L + s[..., None] * (p - L))[..., :2]


def _inside(q: np.ndarray, margin: float = 0.0) -> np.ndarray:
    return (np.abs(q[..., 0]) < HALF_DESK[0] - margin) & (np.abs(q[..., 1]) < HALF_DESK[1]
                                                         - margin)


def geometry(rig, poses, sets: dict[str, int]) -> None:
    """Print, per light and set, what the desk and the arm's reach allow (no renders)."""
    from twin.arm import arm_keypoints, arm_mesh

    print("light position             set       tip_on_desk front_only upper_cm(med/p10) "
          "forearm_only entry_cm ray_upper_deg(med/p10)")
    t = np.linspace(0.0, 1.0, 60)[:, None]
    for k, L in enumerate(rig.ceiling.positions):
        for pre in sets:
            tip_in, front, up_len, up_ang, entry = [], [], [], [], []
            for p_, _, pose in poses:
                if p_ != pre:
                    continue
                kp = arm_keypoints(pose)
                sh, el, wr, tp = kp["shoulder"], kp["elbow"], kp["wrist"], kp["fingertip"]
                tip_in.append(bool(_inside(_shadow(tp, L), 0.01)))
                v = arm_mesh(pose)[0]
                sv = _shadow(v[v[:, 1] > sh[1] - 0.05], L)  # the arm, not the torso stub
                front.append(not (~_inside(sv) & (sv[:, 1] > -HALF_DESK[1])).any())
                us = _shadow(sh + t * (el - sh), L)
                m = _inside(us)
                seg = np.linalg.norm(np.diff(us, axis=0), axis=1)
                up_len.append(100 * seg[m[1:] & m[:-1]].sum())
                chain = np.concatenate([sh + t * (el - sh), el + t * (wr - el), wr + t * (tp - wr)])
                arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(chain, axis=0),
                                                                      axis=1))])
                ci = _inside(_shadow(chain, L))
                entry.append(100 * arc[np.argmax(ci)] if ci.any() else np.nan)
                u, r = el - sh, (sh + el) / 2 - L
                a = np.degrees(np.arccos(abs(u @ r) / np.linalg.norm(u) / np.linalg.norm(r)))
                up_ang.append(a)
            up_len, up_ang = np.array(up_len), np.array(up_ang)
            print(f"{k:5d} {str(np.round(L, 2) + 0.0):20s} {pre or 'straight':9s} "
                  f"{np.mean(tip_in):11.2f} {np.mean(front):10.2f} "
                  f"{np.median(up_len):7.1f}/{np.percentile(up_len, 10):5.1f} "
                  f"{np.mean(up_len < 2):12.2f} {np.nanmedian(entry):8.0f} "
                  f"{np.median(up_ang):13.1f}/{np.percentile(up_ang, 10):5.1f}")


def render_light(k: int, rig, cal_model, under_model, poses, sets, seed: int) -> dict:
    """The wanted sets rendered under ceiling light ``k`` as bench_pointing renders them."""
    from pwb.types import LightState
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path, arms=["a"]), rig, realism=True, seed=11)
    lu, ls = LightState(ceiling=(k,)), LightState(ceiling=(k,), side=True)
    empty = SceneState(0.0, {}, {}, None)
    bg_u, _ = world.render_state("under", empty, lu, 0)
    bg_s, _ = world.render_state("side", empty, ls, 0)
    pairs, done = [], {pre: 0 for pre in sets}
    for pre, index, pose in poses:
        if pre not in sets or done[pre] >= sets[pre]:
            continue
        st = SceneState(0.0, {}, {"a": pose}, None)
        iu, tr = world.render_state("under", st, lu, index)
        is_, _ = world.render_state("side", st, ls, index)
        kp = {n: np.asarray(v) for n, v in tr["arms"][0]["keypoints"].items()}
        pairs.append((pre, iu, is_, kp))
        done[pre] += 1
    return dict(under_model=under_model, side_model=cal_model, light=rig.ceiling.positions[k],
                bg_u=bg_u, bg_s=bg_s, pairs=pairs, desk_z=rig.desk.z, fps=rig.render.fps,
                seed=seed, gesture_light=k)


def replay(D: dict, light_world: np.ndarray) -> dict[str, dict]:
    """Per set: the benchmark's figures, refusal reasons and arm sources of one rendering,
    and ``per_pose``: (pose number in the set, arm source or refusal reason, direction
    error in degrees or None)."""
    from pwb.pointing.tracker import PointingTracker
    from pwb.types import Frame

    period = 1.0 / D["fps"]
    by_set: dict[str, list] = {}
    for p in D["pairs"]:
        by_set.setdefault(p[0], []).append(p)
    out = {}
    for pre, pairs in by_set.items():
        tr = PointingTracker(D["under_model"], D["side_model"], light_world, D["bg_u"],
                             D["bg_s"], filtered=False)
        tip_e, dir_e, cur_e, reasons, sources, per_pose = [], [], [], {}, {}, []
        for j, (_, iu, is_, kp) in enumerate(pairs):
            t = j * period
            tr.update(Frame(iu, j, t, "under"))
            (ray,) = tr.update(Frame(is_, j, t + period / 2, "side"))[:1]
            if not ray.ok:
                reasons[ray.reason] = reasons.get(ray.reason, 0) + 1
                per_pose.append((j, ray.reason, None))
                continue
            sources[ray.arm_source] = sources.get(ray.arm_source, 0) + 1
            tip, d, cur = bp.score(ray, kp, D["desk_z"])
            per_pose.append((j, ray.arm_source, d))
            tip_e.append(tip)
            dir_e.append(d)
            if cur is not None:
                cur_e.append(cur)
        fig: dict = {}
        bp.summarise(fig, "", tip_e, dir_e, cur_e, len(tip_e) / len(pairs))
        out[pre or "straight"] = dict(figures=fig, poses=len(pairs), refused=reasons,
                                      arm_source=sources, per_pose=per_pose)
    return out


def calibration(cache: Path | None):
    """(side CameraModel, under CameraModel): the benchmark's side calibration (no gesture
    light in it), kept in ``cache/calibration.pkl`` when a cache is given."""
    path = None if cache is None else cache / "calibration.pkl"
    if path is not None and path.exists():
        return pickle.load(open(path, "rb"))
    cal, under_model = bp.calibrate_side_camera()
    if not cal.ok:
        raise SystemExit(f"side calibration failed: {cal.reason}")
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        pickle.dump((cal.model, under_model), open(path, "wb"))
    return cal.model, under_model


def main() -> None:
    args = parse()
    from pwb.env import configure_llvm

    configure_llvm()
    from pwb.rig import load_rig

    rig = load_rig(args.rig)
    sets = wanted(args)
    poses = draw_poses(args.seed)
    if args.geometry:
        print(f"seed {args.seed}: geometry of every ceiling light (no renders)")
        geometry(rig, poses, sets)
        return
    lights = [int(k) for k in args.lights.split(",")]
    cal = None
    results = {}
    for k in lights:
        parts = []
        for pre, n in sets.items():
            path = (None if args.cache is None
                    else args.cache / f"l{k}_{args.seed}_{pre or 'straight_'}.pkl")
            D = pickle.load(open(path, "rb")) if path is not None and path.exists() else None
            if D is None or sum(p[0] == pre for p in D["pairs"]) < n:
                if cal is None:
                    cal, under_model = calibration(args.cache)
                t0 = time.perf_counter()
                D = render_light(k, rig, cal, under_model, poses, {pre: n}, args.seed)
                print(f"light {k} {pre or 'straight_'}: rendered {len(D['pairs'])} pairs in "
                      f"{time.perf_counter() - t0:.0f} s", flush=True)
                if path is not None:
                    path.parent.mkdir(parents=True, exist_ok=True)
                    pickle.dump(D, open(path, "wb"))
            parts.append(dict(D, pairs=[p for p in D["pairs"] if p[0] == pre][:n]))
        D = dict(parts[0], pairs=[p for d in parts for p in d["pairs"]])
        res = replay(D, rig.ceiling.positions[k])  # the rig's light, as on hardware
        results[k] = res
        for name, r in res.items():
            f = r["figures"]
            print(f"light {k} {str(np.round(rig.ceiling.positions[k], 2) + 0.0):20s} "
                  f"{name:9s} dir {f['direction_err_deg_median']:.2f}/"
                  f"{f['direction_err_deg_p95']:.2f}  tip {f['fingertip_err_cm_median']:.2f}"
                  f"  cursor {f['cursor_err_cm_median']:.2f}  answered "
                  f"{f['valid_fraction']:.3f}  n {r['poses']}  refused {r['refused']}  "
                  f"source {r['arm_source']}", flush=True)
    if args.out is not None:
        args.out.write_text(json.dumps({"seed": args.seed, "results": {
            str(k): {n: {kk: vv for kk, vv in r.items()} for n, r in res.items()}
            for k, res in results.items()}}, indent=1, default=float))


if __name__ == "__main__":
    main()
