"""The search over rig fields: grid, random or TPE; trials saved as they finish; resume.

Stage: design. Trial ``i``'s parameters are a pure function of the spec and, for TPE, of
the trials before its batch (the sampler is rebuilt for each batch from the saved trials,
seeded by the spec's seed and the batch's index): the same spec gives the same trials on
any engine, and an interrupted sweep rerun with the same ``--out`` asks the same
parameters again, finds them in ``trials.jsonl`` and redoes nothing.

Outputs in ``--out``: ``trials.jsonl`` (one line a finished trial), ``sweep.json`` (the
spec's digest, the base's figures), ``best.json`` / ``best.md`` (the best layouts),
``rigs/best_K.toml`` (each ``extends`` the base), ``pareto.png`` (error against lights).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import os
from pathlib import Path

import numpy as np

from pwb.design.evaluate import floor_tasks, layout_metrics
from pwb.design.layout import overrides_for
from pwb.design.objects import draw_poses
from pwb.design.rigfile import merge, read_flat, rig_from_flat, write_rig
from pwb.design.spec import SweepSpec
from pwb.errors import ConfigError, PwbError
from pwb.recording import atomic_write_bytes, atomic_write_json

log = logging.getLogger(__name__)

TRIALS_FILE = "trials.jsonl"
#: Random trials before TPE models (fixed, so that raising ``trials`` extends a sweep).
TPE_STARTUP = 10
#: What TPE is told for a trial that could not be scored (no pose reconstructed).
UNSCORED = 1e3


def spec_digest(spec: SweepSpec) -> str:
    """What a resumed sweep must share with the one in ``--out``: every field of the spec
    but ``trials`` (raising it extends a sweep: the trials before are the same)."""
    import tomllib

    data = tomllib.loads(spec.path.read_text())
    data.pop("trials", None)
    blob = json.dumps(data, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


# --- parameters ---------------------------------------------------------------------------

def _encode(v):
    return json.dumps(list(v)) if isinstance(v, tuple | list) else v


def _decode(v):
    return tuple(json.loads(v)) if isinstance(v, str) and v.startswith("[") else v


def grid_params(spec: SweepSpec) -> list[dict]:
    names = [d.name for d in spec.dims]
    return [dict(zip(names, vals, strict=True))
            for vals in itertools.product(*(d.grid() for d in spec.dims))]


def random_params(spec: SweepSpec, i: int) -> dict:
    rng = np.random.default_rng([spec.seed, i])
    out = {}
    for d in spec.dims:
        if d.choices is not None:
            out[d.name] = d.choices[int(rng.integers(len(d.choices)))]
        elif d.step:
            g = d.grid()
            out[d.name] = g[int(rng.integers(len(g)))]
        elif d.integer:
            out[d.name] = int(rng.integers(int(d.lo), int(d.hi) + 1))
        else:
            out[d.name] = float(rng.uniform(d.lo, d.hi))
    return out


def _distributions(spec: SweepSpec) -> dict:
    import optuna

    dist = {}
    for d in spec.dims:
        if d.choices is not None:
            dist[d.name] = optuna.distributions.CategoricalDistribution(
                [_encode(c) for c in d.choices])
        elif d.integer:
            dist[d.name] = optuna.distributions.IntDistribution(
                int(d.lo), int(d.hi), step=int(d.step or 1))
        else:
            dist[d.name] = optuna.distributions.FloatDistribution(d.lo, d.hi, step=d.step)
    return dist


def _constraints_of(rec: dict) -> dict[str, float]:
    """A trial's constraint values for optuna (<= 0: met)."""
    return {k: float(v) for k, v in rec.get("violations", {}).items()} or {"none": 0.0}


def tpe_params(spec: SweepSpec, done: list[dict], batch_index: int, n: int) -> list[dict]:
    """``n`` parameter sets from a TPE sampler told ``done`` (in trial order)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dist = _distributions(spec)
    sampler = optuna.samplers.TPESampler(
        seed=spec.seed * 7919 + batch_index, n_startup_trials=TPE_STARTUP,
        multivariate=True)
    study = optuna.create_study(sampler=sampler, direction="minimize")
    for rec in done:
        value = rec.get("value")
        study.add_trial(optuna.trial.create_trial(
            params={k: _encode(v) for k, v in rec["params"].items()}, distributions=dist,
            value=UNSCORED if value is None else float(value),
            constraints=_constraints_of(rec)))
    out = []
    for _ in range(n):
        t = study.ask(dist)
        out.append({k: _decode(v) for k, v in t.params.items()})
    return out


# --- one trial ----------------------------------------------------------------------------

def violations(spec: SweepSpec, m: dict, base: dict) -> dict:
    """How far a trial is from each constraint (> 0: violated); ``"base"`` bounds are the
    base rig's own figures."""
    c, v = spec.constraints, {}
    if "lights_max" in c:
        v["lights_max"] = max(0.0, m["lights"] - c["lights_max"])
    if "lights_min" in c:
        v["lights_min"] = max(0.0, c["lights_min"] - m["lights"])
    for k, key in (("coverage_min_pct", "coverage_pct"),
                   ("reconstructed_min_pct", "reconstructed_pct"),
                   ("pointing_min_pct", "pointing_pct")):
        if k in c and m.get(key) is not None:
            want = base[key] if c[k] == "base" else c[k]
            v[k] = max(0.0, want - m[key] - 1e-9)
    return v


def _public(m: dict) -> dict:
    out = {k: v for k, v in m.items() if not k.startswith("_") and k != "per_object"}
    out["per_object"] = {n: {k: e[k] for k in ("mean_pct", "n_ok", "n", "values")}
                         for n, e in m["per_object"].items()}
    return out


def _prepare(spec, base_flat, i, params):
    """(record-so-far, flat rig or None): invalid and light-count-infeasible trials are
    recorded without evaluation."""
    rec = {"trial": i, "params": {k: list(v) if isinstance(v, tuple) else v
                                  for k, v in params.items()}}
    try:
        over = overrides_for(params, base_flat)
        flat = merge(base_flat, over)
        rig = rig_from_flat(flat)
    except (ConfigError, PwbError) as e:
        rec.update(status="invalid", reason=str(e), value=None, feasible=False,
                   violations={"invalid": 1.0})
        return rec, None
    rec["overrides"] = over
    rec["lights"] = int(rig.ceiling.count)
    v = violations(spec, {"lights": rec["lights"]}, {})
    if any(x > 0 for x in v.values()):
        rec.update(status="skipped", reason="outside the light-count constraint",
                   value=None, feasible=False, violations=v)
        return rec, None
    return rec, flat


def _finish(spec, rec, flat, results, base):
    m = layout_metrics(flat, results, spec.objects, coverage_height=spec.coverage_height,
                       coverage_radius=spec.coverage_radius)
    v = violations(spec, m, base)
    value = m.get(spec.objective)
    rec.update(status="done", metrics=_public(m), violations=v,
               feasible=value is not None and not any(x > 0 for x in v.values()),
               value=None if value is None else float(value))
    return rec


# --- the sweep ----------------------------------------------------------------------------

def load_trials(out: Path) -> dict[int, dict]:
    """Finished trials of ``out/trials.jsonl`` by id (a torn last line is dropped)."""
    p = out / TRIALS_FILE
    done: dict[int, dict] = {}
    if not p.is_file():
        return done
    good = 0
    with open(p, "rb") as f:
        for line in f:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                break
            done[int(rec["trial"])] = rec
            good += len(line)
    if good != p.stat().st_size:  # a line cut by a kill: keep what parsed
        with open(p, "rb+") as f:
            f.truncate(good)
    return done


def _append(out: Path, rec: dict) -> None:
    with open(out / TRIALS_FILE, "a") as f:
        f.write(json.dumps(rec) + "\n")
        f.flush()
        os.fsync(f.fileno())


def run_sweep(spec: SweepSpec, out: str | Path, engine, *, report=None,
              max_trials: int | None = None) -> dict:
    """Run (or resume) a sweep into ``out``.

    Parameters
    ----------
    engine : LocalEngine or RayEngine
    report : callable(str), optional
        Progress lines (one per finished trial).
    max_trials : int, optional
        Stop after this many trials in total (to interrupt on purpose; resume later).

    Returns
    -------
    dict
        ``trials`` (all records by id), ``base`` (the base rig's metrics), ``ran`` (ids
        evaluated now).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = report or log.info
    meta_path = out / "sweep.json"
    digest = spec_digest(spec)
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text())
        if meta.get("spec_digest") != digest:
            raise ConfigError(out, "sweep.json", f"holds a sweep of another spec "
                              f"({meta.get('spec')})", "use a new --out, or the same spec")
    base_flat = read_flat(spec.base)
    base_rig = rig_from_flat(base_flat)
    poses = draw_poses(spec.objects, spec.poses, spec.eval_seed, base_rig.desk.half_extent)
    done = load_trials(out)
    if meta_path.is_file() and "base" in meta:
        base_m = meta["base"]
    else:
        res = engine.map("floor", floor_tasks(base_flat, poses, spec.eval_seed, spec.samples),
                         desc="base rig")
        base_m = _public(layout_metrics(base_flat, res, spec.objects,
                                        coverage_height=spec.coverage_height,
                                        coverage_radius=spec.coverage_radius))
        atomic_write_json(meta_path, {"spec": str(spec.path), "spec_digest": digest,
                                      "base_rig": str(spec.base), "base": base_m,
                                      "engine": engine.name})
    n_total = spec.trials
    grid = grid_params(spec) if spec.method == "grid" else None
    if grid is not None:
        n_total = min(n_total, len(grid))
    if max_trials is not None:
        n_total = min(n_total, max_trials)
    ran = []
    for b0 in range(0, n_total, spec.batch):
        ids = list(range(b0, min(b0 + spec.batch, n_total)))
        if spec.method == "grid":
            plist = [grid[i] for i in ids]
        elif spec.method == "random":
            plist = [random_params(spec, i) for i in ids]
        else:
            if all(i in done for i in ids):
                continue
            plist = tpe_params(spec, [done[i] for i in sorted(done) if i < b0],
                               b0 // spec.batch, len(ids))
        todo = []
        for i, params in zip(ids, plist, strict=True):
            if i in done:
                if done[i]["params"] != json.loads(json.dumps(params)):
                    raise ConfigError(out / TRIALS_FILE, f"trial {i}", "was run with other "
                                      "parameters than this spec gives now",
                                      "use a new --out for a changed spec")
                continue
            rec, flat = _prepare(spec, base_flat, i, params)
            if flat is None:
                _append(out, rec)
                done[i] = rec
                ran.append(i)
                continue
            todo.append((rec, flat))
        tasks, spans = [], []
        for _rec, flat in todo:
            t = floor_tasks(flat, poses, spec.eval_seed, spec.samples)
            spans.append((len(tasks), len(tasks) + len(t)))
            tasks.extend(t)
        it = engine.imap("floor", tasks, desc=f"trials {ids[0]}-{ids[-1]}")
        for (rec, flat), (a, b) in zip(todo, spans, strict=True):
            results = [next(it) for _ in range(b - a)]
            rec = _finish(spec, rec, flat, results, base_m)
            _append(out, rec)
            done[rec["trial"]] = rec
            ran.append(rec["trial"])
            v = rec["value"]
            report(f"trial {rec['trial']}: {spec.objective} "
                   f"{'-' if v is None else f'{v:.3f}'} lights {rec['lights']} coverage "
                   f"{rec['metrics']['coverage_pct']:.1f} % "
                   f"{'feasible' if rec['feasible'] else 'infeasible'}")
    return {"trials": done, "base": base_m, "ran": ran}


def _num(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def best_trials(trials: dict, k: int = 10) -> list[dict]:
    """The ``k`` best feasible trials, best first (ties: fewer lights, lower id)."""
    ok = [r for r in trials.values() if r.get("feasible") and r.get("value") is not None]
    return sorted(ok, key=lambda r: (r["value"], r["lights"], r["trial"]))[:k]


def pareto_front(trials: dict) -> list[dict]:
    """Trials not beaten on both error and light count, among those that meet every
    constraint but the light-count ones."""
    cands = [r for r in trials.values() if r.get("status") == "done" and r["value"] is not None
             and not any(x > 0 for k, x in r["violations"].items()
                         if k not in ("lights_max", "lights_min"))]
    front = []
    for r in sorted(cands, key=lambda r: (r["lights"], r["value"])):
        if not front or r["value"] < front[-1]["value"]:
            front.append(r)
    return front


def write_outputs(spec: SweepSpec, out: str | Path, state: dict, top: int = 5) -> dict:
    """best.json, best.md, rigs/best_K.toml and pareto.png from a finished sweep."""
    from pwb.design.figures import plot_pareto

    out = Path(out)
    best = best_trials(state["trials"], top)
    base = state["base"]
    rows, files = [], []
    for k, r in enumerate(best, 1):
        path = write_rig(out / "rigs" / f"best_{k}.toml", spec.base, r["overrides"],
                         name=f"{spec.name}_best_{k}",
                         header=f"Found by pwb design sweep {spec.path.name}, trial "
                                f"{r['trial']}: {spec.objective} {r['value']:.3f} (base "
                                f"{_num(base.get(spec.objective))})")
        files.append(str(path))
        m = r["metrics"]
        rows.append({"rank": k, "trial": r["trial"], "value": r["value"],
                     "lights": r["lights"], "coverage_pct": m["coverage_pct"],
                     "pointing_pct": m["pointing_pct"],
                     "reconstructed_pct": m["reconstructed_pct"], "params": r["params"],
                     "rig": str(path)})
    front = pareto_front(state["trials"])
    plot_pareto(front, list(state["trials"].values()), base, spec.objective,
                out / "pareto.png")
    bv = base.get(spec.objective)
    lines = [f"# Sweep {spec.name}: best layouts ({spec.objective}, lower is better)", "",
             f"Base rig {spec.base.name}: {spec.objective} {_num(bv)}, coverage "
             f"{base['coverage_pct']:.1f} %, {base['lights']} lights", "",
             "| rank | trial | value | vs base | lights | coverage % | pointing % | "
             "reconstructed % | params |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rel = 100 * (r["value"] / bv - 1) if bv else float("nan")
        lines.append(f"| {r['rank']} | {r['trial']} | {r['value']:.3f} | {rel:+.1f} % | "
                     f"{r['lights']} | {r['coverage_pct']:.1f} | {r['pointing_pct']:.1f} | "
                     f"{r['reconstructed_pct']:.0f} | {json.dumps(r['params'])} |")
    atomic_write_bytes(out / "best.md", ("\n".join(lines) + "\n").encode())
    summary = {"spec": str(spec.path), "objective": spec.objective, "base": base,
               "best": rows, "pareto": [{"trial": r["trial"], "lights": r["lights"],
                                         "value": r["value"]} for r in front],
               "trials": len(state["trials"])}
    atomic_write_json(out / "best.json", summary)
    return summary
