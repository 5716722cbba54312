"""Accuracy on the twin at a reduced size: 50 placements, the benchmark's bounds.

Calibration through the calibration scenario, the library learned from renders, then
random placements set down over 5 frames (benchmarks/bench_objects.py, whose functions
this reuses so that test and benchmark measure the same thing).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

pytestmark = [pytest.mark.render, pytest.mark.slow]


@pytest.fixture(scope="module")
def bench():
    from tests_paths import BENCH_DIR

    sys.path.insert(0, str(BENCH_DIR))
    import bench_objects

    return bench_objects


def test_accuracy_reduced(rig, bench):
    from pwb.env import configure_llvm

    configure_llvm()
    from pwb.tracking.tracker import ObjectTracker
    from pwb.types import LightState
    from twin.scenario import Scenario
    from twin.world import TwinWorld

    light = LightState(under=True)
    cal = bench.calibrate_under((320, 240))
    assert cal.source == "chessboard" and cal.rms_px < 0.3
    world = TwinWorld(Scenario.static(rig.path, {n: n for n in bench.NAMES}, arms=["right"]),
                      rig, realism=True, seed=11)
    lib = bench.learn_library(world, ObjectTracker, cal, bench.NAMES, light)
    folds = {n: bench.footprint_fold(world.meshes[n]) for n in bench.NAMES}
    assert folds["cone"] == 0 and folds["box"] == 2 and folds["pyramid"] == 4
    assert folds["chiral_left"] == 1
    acc = bench.accuracy(world, cal, lib, folds, np.random.default_rng(21), 50, light)
    assert acc["correct"] / acc["total"] >= 0.98, acc["wrong_by_name"]
    assert acc["false"] == 0
    assert np.median(acc["pos"]) <= 1.0 and np.percentile(acc["pos"], 95) <= 3.0
    assert np.median(acc["ang"]) <= 1.0 and np.percentile(acc["ang"], 95) <= 3.0
