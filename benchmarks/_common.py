"""Shared plumbing of the benchmarks: arguments, timing, the results file and the table."""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def parse_args(name: str, description: str, extra=None) -> argparse.Namespace:
    """``--quick`` and ``--out`` (and what ``extra(parser)`` adds)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="reduced size (about a minute)")
    if extra is not None:
        extra(p)
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / f"{name}.json",
                   help=f"results file (default: benchmarks/results/{name}.json)")
    return p.parse_args()


def pin_one_core() -> int | None:
    """Restrict this process (and every thread it starts later) to one CPU; return it.

    Call it before importing drjit or manifold3d so that their thread pools see one core.
    Picks the last CPU the process may use; None where affinity cannot be set.
    """
    try:
        cpu = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return None
    return cpu


def calibrate_under(resolution):
    """The under-desk camera calibrated as ``pwb calibrate`` does it, on the twin's
    calibration scenario (chessboards on the glass) at ``resolution`` (width, height).

    Returns
    -------
    UnderCalibration
        ``.model`` is the calibrated CameraModel.
    """
    from pwb.backends import open_backend
    from pwb.calibration.sessions import read_all
    from pwb.calibration.under import calibrate_from_frames

    with open_backend(f"twin:{ROOT / 'scenes/scenarios/calibrate.toml'}", realism=True, seed=0,
                      resolution=resolution) as b:
        images = read_all(b.cameras["under"])
        nominal = b.nominal_models["under"]
    fit = calibrate_from_frames(images, nominal)
    if not fit.ok:
        raise SystemExit(f"under-desk calibration failed: {fit.reason}")
    return fit.calibration


def calibrate_side_camera():
    """The side camera calibrated as ``pwb calibrate-side`` does it, on the twin's
    ``calibrate_side.toml`` (boards seen by both cameras).

    Returns
    -------
    (result, nominal_under) : (SideCalibration, CameraModel)
        ``result.model`` is the calibrated side CameraModel.
    """
    from pwb.backends import open_backend
    from pwb.calibration.sessions import collect_views
    from pwb.calibration.side import calibrate_side, chessboard_corners

    url = f"twin:{ROOT / 'scenes' / 'scenarios' / 'calibrate_side.toml'}"
    with open_backend(url) as b:
        intr, pairs = collect_views(b, (6, 4))
        res = calibrate_side(intr, pairs, chessboard_corners((7, 5), 0.06), (6, 4),
                             b.nominal_models["under"], b.nominal_models["side"])
        return res, b.nominal_models["under"]


def time_ms(fn, repeats: int) -> np.ndarray:
    """Run ``fn`` ``repeats`` times, return each run's wall time in milliseconds."""
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = (time.perf_counter() - t0) * 1e3
    return out


# --- the reference workload ------------------------------------------------------------------
#: What ``ref_ms`` times, for the results' meta.
REFERENCE_WORK = (
    "one fixed piece of work, the same on every machine: on a fixed synthetic 320x240 "
    "8-bit frame (a vignetted lit level, a disc, an ellipse with a hole and a bar in "
    "shadow, Gaussian noise of seed 0) OpenCV GaussianBlur 5x5 + threshold + findContours"
    " (RETR_CCOMP, CHAIN_APPROX_NONE), then one manifold3d boolean (a 48-segment sphere "
    "minus a cube, evaluated), all of it REF_LOOPS = 8 times in a row (about 15 ms on an "
    "idle core: as long as the timed work, so that a shared machine's preemptions hit it "
    "alike; a 2 ms workload often runs within one time slice untouched); ref_ms is the "
    "median wall time of its runs: 21 at the start and 21 at the end of the benchmark, "
    "and (where the benchmark does it) 3 between every two timed repeats, so that it sees"
    " the load the timings saw. Every timing figure NAME is reported also as NAME_per_ref"
    " = NAME / ref_ms (microsecond figures converted to ms first): comparable across "
    "machines where milliseconds are not.")


def _reference_frame() -> np.ndarray:
    v, u = np.mgrid[0:240, 0:320].astype(np.float64)
    img = 0.8 - 0.25 * ((u - 160) ** 2 + (v - 120) ** 2) / 200.0 ** 2
    img[(u - 100) ** 2 + (v - 90) ** 2 < 35 ** 2] = 0.15
    ell = ((u - 220) / 50) ** 2 + ((v - 150) / 30) ** 2
    img[(ell < 1) & (ell > 0.3)] = 0.15
    img[200:215, 40:280] = 0.15
    img += np.random.default_rng(0).normal(0, 0.02, img.shape)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


#: Passes of the reference work per timed run (see :data:`REFERENCE_WORK`).
REF_LOOPS = 8


def reference_samples(repeats: int = 41) -> np.ndarray:
    """Time the reference workload (:data:`REFERENCE_WORK`) ``repeats`` times, in ms."""
    import cv2
    import manifold3d as m3

    frame = _reference_frame()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # the reference is single-threaded wherever it runs

    def work():
        for _ in range(REF_LOOPS):
            b = cv2.GaussianBlur(frame, (5, 5), 1.0)
            _, t = cv2.threshold(b, 100, 255, cv2.THRESH_BINARY_INV)
            cv2.findContours(t, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
            s = m3.Manifold.sphere(0.1, 48) - m3.Manifold.cube((0.1, 0.1, 0.1))
            s.num_tri()

    try:
        for _ in range(3):
            work()
        return time_ms(work, repeats)
    finally:
        cv2.setNumThreads(threads)


class Reference:
    """``ref_ms`` of one benchmark run: call :meth:`sample` at the start and the end."""

    def __init__(self) -> None:
        self.samples: list[float] = []

    def sample(self, repeats: int = 21) -> float:
        s = reference_samples(repeats)
        self.samples.extend(s.tolist())
        return float(np.median(s))

    def between(self) -> None:
        """A few reference runs between two timed repeats: on a shared machine the load
        changes within a run, and ``ref_ms`` should see the load the timings saw."""
        self.sample(3)

    @property
    def ms(self) -> float:
        return float(np.median(self.samples))

    def add_to(self, figures: dict, meta: dict) -> None:
        """Put ``ref_ms`` and every timing's ``_per_ref`` in ``figures``; the definition
        and the samples' spread in ``meta``."""
        if len(self.samples) < 42:
            self.sample()
        figures["ref_ms"] = self.ms
        add_per_ref(figures)
        meta["ref_ms"] = {"definition": REFERENCE_WORK, "n": len(self.samples),
                          "p10": float(np.percentile(self.samples, 10)),
                          "p90": float(np.percentile(self.samples, 90))}


def _is_timing(key: str) -> str | None:
    parts = key.split("_")
    for unit in ("ms", "us"):
        if unit in parts and key != "ref_ms" and not key.endswith("_per_ref"):
            return unit
    return None


def add_per_ref(figures: dict) -> dict:
    """Add ``NAME_per_ref`` (the figure over ``figures["ref_ms"]``) after every timing
    figure (a key with an ``ms`` or ``us`` word); keeps the figures' order."""
    ref = figures["ref_ms"]
    out = {}
    for k, v in figures.items():
        out[k] = v
        unit = _is_timing(k)
        if unit and isinstance(v, (int, float)) and f"{k}_per_ref" not in figures:
            out[f"{k}_per_ref"] = (v / 1000.0 if unit == "us" else v) / ref
    figures.clear()
    figures.update(out)
    return figures


def write_results(path: Path, figures: dict, meta: dict) -> None:
    """Write ``{"figures": ..., "meta": ...}`` atomically and print a short table."""
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "load_average_at_end": [round(x, 2) for x in os.getloadavg()], **meta}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump({"figures": figures, "meta": meta}, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)
    width = max(len(k) for k in figures)
    print(f"{'figure':<{width}}  value")
    for k, v in figures.items():
        print(f"{k:<{width}}  {v:.3f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    print(f"wrote {path}")
