"""Sweeps: the same trials on the local pool and on a real local Ray instance; resume
after a killed sweep; the outputs a designer reads."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pwb.design.engines import LocalEngine
from pwb.design.spec import load_spec
from pwb.design.sweep import load_trials, run_sweep, write_outputs

ROOT = Path(__file__).resolve().parents[3]
REF = ROOT / "scenes" / "rigs" / "reference.toml"


def _spec(tmp_path, method="tpe", trials=4, batch=2, name="spec.toml"):
    p = tmp_path / name
    p.write_text(f'''
base = "{REF}"
method = "{method}"
trials = {trials}
batch = {batch}
seed = 3
[evaluate]
objects = ["cone", "box"]
poses = 1
samples = 500
[constraints]
lights_max = 8
coverage_min_pct = "base"
[space]
"ceiling_lights.count" = [6, 7, 8, 9]
"ceiling_lights.radius" = {{ min = 0.8, max = 1.4 }}
"ring2.count" = {{ min = 0, max = 1 }}
''')
    return load_spec(p)


@pytest.fixture(scope="module")
def ray_engine():
    """One real local Ray instance (2 CPUs) for the module."""
    from pwb.design.engines import RayEngine

    eng = RayEngine(workers=2, progress=False)
    yield eng
    eng.close()


def _comparable(rec):
    out = {k: rec.get(k) for k in ("trial", "params", "value", "feasible", "status",
                                   "lights", "violations")}
    m = dict(rec.get("metrics") or {})
    m.pop("hull_ms_median", None)  # a timing
    out["metrics"] = m
    return out


@pytest.mark.slow
def test_local_pool_and_ray_give_the_same_sweep(tmp_path, ray_engine):
    spec = _spec(tmp_path)
    a = run_sweep(spec, tmp_path / "local", LocalEngine(1, progress=False))
    b = run_sweep(spec, tmp_path / "ray", ray_engine)
    assert sorted(a["trials"]) == sorted(b["trials"]) == [0, 1, 2, 3]
    for i in a["trials"]:
        assert _comparable(a["trials"][i]) == _comparable(b["trials"][i])
    # a trial with 9 lights is outside lights_max: recorded, not evaluated
    skipped = [r for r in a["trials"].values() if r["status"] == "skipped"]
    assert all(r["lights"] > 8 and r["value"] is None for r in skipped)


@pytest.mark.slow
def test_warm_workers_reaches_every_ray_worker(ray_engine):
    """What a benchmark runs before its timing: a unit on each worker, both processes up."""
    from pwb.design.engines import warm_workers

    pids = warm_workers(ray_engine)
    assert len(pids) == 2 and len(set(pids)) == 2


@pytest.mark.slow
@pytest.mark.render
def test_ray_renders_on_actors_that_load_the_scene_once(tmp_path, ray_engine):
    """The rendered stage's actors: one process each, Mitsuba started once, the rig's scene
    loaded once per actor and the object re-placed in it for each later unit; the results
    are those of the local (in-process) engine."""
    from test_design_rendered import _scores, render_tasks

    actors = ray_engine._render_actors()
    assert len(actors) == 2
    info = ray_engine.ray.get([a.info.remote() for a in actors])
    assert all(i["mitsuba"] for i in info) and info[0]["pid"] != info[1]["pid"]
    tasks = render_tasks(tmp_path, [("cone", 0.1, 0.05, 10.0), ("box", 0.2, -0.1, 30.0),
                                    ("pyramid", -0.15, -0.1, 40.0),
                                    ("cylinder", -0.3, 0.2, 0.0)])
    on_ray = ray_engine.map("render", tasks)
    info = ray_engine.ray.get([a.info.remote() for a in actors])
    assert [(i["loads"], i["restaged"]) for i in info] == [(1, 1), (1, 1)]
    local = LocalEngine(1, progress=False).map("render", tasks)
    assert [_scores(r) for r in on_ray] == [_scores(r) for r in local]


@pytest.mark.slow
def test_killed_sweep_resumes_without_redoing_a_trial(tmp_path):
    spec = _spec(tmp_path, method="random", trials=5, batch=1)
    out = tmp_path / "sweep"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "pwb", "design", "sweep", str(spec.path),
                             "--out", str(out), "--no-confirm", "--workers", "1",
                             "--no-progress"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    trials = out / "trials.jsonl"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if trials.is_file() and trials.read_text().count("\n") >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = trials.read_bytes()
    done_before = set(load_trials(out))
    assert 2 <= len(done_before) < 5, "the sweep should have been killed midway"
    with open(trials, "ab") as f:  # as if the kill had cut a line in half
        f.write(b'{"trial": 4, "par')
    state = run_sweep(spec, out, LocalEngine(1, progress=False))
    assert not set(state["ran"]) & done_before
    assert sorted(state["trials"]) == [0, 1, 2, 3, 4]
    assert trials.read_bytes().startswith(before)
    again = run_sweep(spec, out, LocalEngine(1, progress=False))
    assert again["ran"] == []
    summary = write_outputs(spec, out, again)
    assert (out / "pareto.png").stat().st_size > 1000
    assert "| rank |" in (out / "best.md").read_text()
    for row in summary["best"]:
        from pwb.rig import load_rig

        assert load_rig(row["rig"]).ceiling.count <= 8


def test_a_changed_spec_does_not_resume_into_the_old_folder(tmp_path):
    from pwb.errors import ConfigError

    spec = _spec(tmp_path, method="random", trials=1, batch=1)
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"spec": "other", "spec_digest": "x"}))
    with pytest.raises(ConfigError, match="another spec"):
        run_sweep(spec, out, LocalEngine(1, progress=False))


def test_raising_trials_extends_a_finished_sweep(tmp_path):
    out = tmp_path / "sweep"
    first = run_sweep(_spec(tmp_path, method="random", trials=1, batch=1), out,
                      LocalEngine(1, progress=False))
    assert first["ran"] == [0]
    more = run_sweep(_spec(tmp_path, method="random", trials=2, batch=1), out,
                     LocalEngine(1, progress=False))
    assert more["ran"] == [1] and sorted(more["trials"]) == [0, 1]


@pytest.mark.parametrize("n,workers", [(0, 2), (1, 2), (3, 2), (40, 1), (40, 2), (41, 2),
                                       (1000, 16)])
def test_ray_tasks_carry_consecutive_batches_of_units(n, workers):
    """RayEngine's batches: every unit once, in order, at most MAX_UNITS_PER_TASK a task,
    and enough tasks that every worker gets some while there are units to share."""
    from pwb.design.engines import MAX_UNITS_PER_TASK, unit_batches

    batches = unit_batches(n, workers)
    assert [i for b in batches for i in range(n)[b]] == list(range(n))
    assert all(0 < b.stop - b.start <= MAX_UNITS_PER_TASK for b in batches)
    assert len(batches) >= min(n, workers)
