"""Where the units of work run: a local process pool, or Ray.

Stage: design, execution. A unit is a pure function of its task (plain data: the rig's
flattened table, the object, the pose, the seed), named by kind in :data:`UNITS`; an
engine maps a kind over tasks and yields the results **in task order**, so a sweep gets
the same numbers, in the same order, from either engine.

- :class:`LocalEngine` (the default): ``concurrent.futures`` processes (spawned: no
  inherited drjit state), a progress bar on stderr. Each worker process keeps what it
  loaded (meshes, Mitsuba and its compiled kernels, each rig's scene:
  :class:`pwb.design.rendered.Stages`) between units.
- :class:`RayEngine`: the same units as Ray tasks on a cluster (``address``) or on a local
  instance started for the run; the rendered units go to Ray actors, each of which starts
  Mitsuba once, loads a rig's scene once and re-places the object in it for every unit
  sent to it.

:func:`warm_workers` starts an engine's workers before a timed run.
"""

from __future__ import annotations

import importlib
import logging
import os
from collections.abc import Iterable, Iterator

from pwb.errors import PwbError

log = logging.getLogger(__name__)

#: Unit kinds and the functions that run them (``module:function``).
UNITS = {
    "floor": "pwb.design.floor:floor_unit",
    "render": "pwb.design.rendered:render_unit",
    "calibrate": "pwb.design.rendered:calibrate_unit",
    "warm": "pwb.design.engines:warm_unit",
}
RAY_PIN = "ray==2.61.0"
#: One BLAS thread per worker: the workers are the parallelism.
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def unit_function(kind: str):
    """The function of unit ``kind``."""
    try:
        mod, fn = UNITS[kind].split(":")
    except KeyError:
        raise PwbError(f"unknown unit kind {kind!r}; one of {', '.join(UNITS)}") from None
    return getattr(importlib.import_module(mod), fn)


def run_unit(kind: str, task: dict) -> dict:
    """Run one unit (what every engine's workers call)."""
    return unit_function(kind)(task)


#: Units per Ray task at most, and tasks per worker aimed at: a floor unit takes 50-500 ms
#: on one core and a Ray task's round trip about 5 ms on a local instance (measured by
#: bench_design), so units go in batches (Ray's guidance for short tasks), small enough that
#: the workers stay evenly loaded and the progress bar moves.
MAX_UNITS_PER_TASK = 8
TASKS_PER_WORKER = 8


def unit_batches(n: int, workers: int) -> list[slice]:
    """Split ``n`` units into consecutive batches, one Ray task each.

    Parameters
    ----------
    n : int
        Units to run.
    workers : int
        Workers that run them.

    Returns
    -------
    list of slice
        Consecutive, covering ``range(n)`` in order; each at most
        :data:`MAX_UNITS_PER_TASK` long, about ``n / (workers * TASKS_PER_WORKER)``.
    """
    size = min(MAX_UNITS_PER_TASK, max(1, -(-n // (max(1, workers) * TASKS_PER_WORKER))))
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]


def run_units(kind: str, tasks: list[dict]) -> list[dict]:
    """Run a batch of units in order (one Ray task)."""
    return [run_unit(kind, t) for t in tasks]


def warm_unit(task: dict) -> dict:
    """Run ``task["task"]`` as a unit of ``task["kind"]`` (loading its code, caches and, for
    rendered units, the scene) and say which process ran it: ``{"pid": ...}``."""
    if task.get("kind"):
        run_unit(task["kind"], task["task"])
    return {"pid": os.getpid()}


def warm_workers(engine, kind: str | None = None, task: dict | None = None, *,
                 rounds: int = 5) -> list[int]:
    """Start every worker of ``engine`` and run one ``kind`` unit on each, before a timed
    run (what a cluster that is already up has done): process start-up, imports and the
    unit's first-call caches stay out of the timing.

    Returns
    -------
    list of int
        The process ids of the workers that ran a warm unit (``engine.workers`` of them
        unless they could not all be reached in ``rounds`` rounds of ``2 * workers`` units).
    """
    pids: set[int] = set()
    unit = {"kind": kind, "task": task}
    for _ in range(rounds):
        pids |= {r["pid"] for r in engine.map("warm", [unit] * (2 * engine.workers),
                                              desc="warm")}
        if len(pids) >= engine.workers:
            break
    return sorted(pids)


def _progress(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=not enabled, leave=False, unit="unit")


class _Engine:
    """What every engine shares: ``map`` over ``imap``, and use as a context manager."""

    def map(self, kind: str, tasks: Iterable[dict], desc: str = "") -> list[dict]:
        return list(self.imap(kind, tasks, desc))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalEngine(_Engine):
    """A pool of ``workers`` local processes (1: run in this process, no pool)."""

    name = "local"

    def __init__(self, workers: int | None = None, *, progress: bool = True):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.progress = progress
        self._pool = None

    def _get_pool(self):
        if self._pool is None and self.workers > 1:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            for v in _THREAD_VARS:
                os.environ.setdefault(v, "1")
            self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"))
        return self._pool

    def imap(self, kind: str, tasks: Iterable[dict], desc: str = "") -> Iterator[dict]:
        """Results of ``kind`` over ``tasks``, in order, as they finish."""
        tasks = list(tasks)
        bar = _progress(len(tasks), desc or kind, self.progress)
        try:
            pool = self._get_pool()
            if pool is None:
                for t in tasks:
                    r = run_unit(kind, t)
                    bar.update()
                    yield r
                return
            futs = [pool.submit(run_unit, kind, t) for t in tasks]
            for f in futs:
                r = f.result()
                bar.update()
                yield r
        finally:
            bar.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


def import_ray():
    """``ray``, or a PwbError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise PwbError(f"--engine ray needs Ray: pip install '{RAY_PIN}' (it is in "
                       "requirements.lock; bash scripts/setup.sh installs it)") from None
    return ray


class _RenderActor:
    """A Ray actor: one process that starts Mitsuba once and renders the units sent to it,
    loading each rig's scene once (its :class:`~pwb.design.rendered.Stages`) and
    re-placing the object in it for every later unit of that rig."""

    def __init__(self):
        from pwb.design.rendered import Stages
        from pwb.env import configure_llvm

        configure_llvm()
        import mitsuba  # noqa: F401  (started once, here)

        self.stages = Stages()

    def run(self, task: dict) -> dict:
        from pwb.design.rendered import render_unit

        return render_unit(task, self.stages)

    def info(self) -> dict:
        """This actor's process, whether Mitsuba is loaded in it and its scene loads
        (``loads``: scenes loaded, ``restaged``: units staged on a loaded one)."""
        import sys

        return {"pid": os.getpid(), "mitsuba": "mitsuba" in sys.modules,
                **self.stages.info()}


class RayEngine(_Engine):
    """Units as Ray tasks (rendered ones on actors).

    Parameters
    ----------
    address : str, optional
        An existing cluster (``ray://host:10001`` or ``auto``); default a local instance
        with ``workers`` CPUs, started here and stopped by :meth:`close`.
    workers : int, optional
        CPUs of the local instance, and the number of render actors.
    """

    name = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None, *,
                 progress: bool = True):
        self.ray = import_ray()
        self.progress = progress
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self._started = False
        env = {"env_vars": {v: "1" for v in _THREAD_VARS}}
        if not self.ray.is_initialized():
            kw = {"include_dashboard": False, "log_to_driver": False,
                  "runtime_env": env, "configure_logging": False}
            try:
                if address:
                    self.ray.init(address=address, **kw)
                else:
                    self.ray.init(num_cpus=self.workers, **kw)
                    self._started = True
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise PwbError(f"Ray did not start{f' at {address}' if address else ''}: {e}; "
                               "check --address (e.g. auto, or ray://HOST:10001) or run "
                               "without it for a local instance") from e
        if address:
            self.workers = max(1, int(self.ray.cluster_resources().get("CPU", 1)))
        self._remote = self.ray.remote(num_cpus=1)(run_units)
        self._actors = None

    def _render_actors(self):
        if self._actors is None:
            cls = self.ray.remote(num_cpus=1)(_RenderActor)
            self._actors = [cls.remote() for _ in range(self.workers)]
        return self._actors

    def imap(self, kind: str, tasks: Iterable[dict], desc: str = "") -> Iterator[dict]:
        tasks = list(tasks)
        bar = _progress(len(tasks), desc or kind, self.progress)
        try:
            if kind == "render":  # one task at a time, to actors that hold the scene
                actors = self._render_actors()
                refs = [actors[i % len(actors)].run.remote(t) for i, t in enumerate(tasks)]
            else:
                refs = [self._remote.remote(kind, tasks[b])
                        for b in unit_batches(len(tasks), self.workers)]
            for ref in refs:
                got = self.ray.get(ref)
                for r in ([got] if kind == "render" else got):
                    bar.update()
                    yield r
        finally:
            bar.close()

    def close(self) -> None:
        if self._actors:
            for a in self._actors:
                self.ray.kill(a)
            self._actors = None
        if self._started:
            self.ray.shutdown()
            self._started = False


def make_engine(name: str = "local", *, workers: int | None = None,
                address: str | None = None, progress: bool = True):
    """``"local"`` or ``"ray"`` (``address`` only for Ray)."""
    if name == "local":
        if address:
            raise PwbError("--address is for --engine ray; drop it or add --engine ray")
        return LocalEngine(workers, progress=progress)
    if name == "ray":
        return RayEngine(address, workers, progress=progress)
    raise PwbError(f"unknown engine {name!r}; use local or ray")
