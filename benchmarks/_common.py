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


def parse_args(name: str, description: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="reduced size (about a minute)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / f"{name}.json",
                   help="results file (default: benchmarks/results/%(default)s)")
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
