"""``scripts/gesture_light_study.py`` draws and counts the benchmark's poses, and its
shadow geometry is the light's central projection onto the glass (no renders here)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def study():
    name = "_gesture_light_study"
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts"
                                                  / "gesture_light_study.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_poses_are_the_benchmarks_draw(study):
    """The study's poses are bench_pointing's: its order, counts and render indices."""
    from twin.arm import random_arm_pose

    poses = study.draw_poses(7)
    sets = study.bp.SETS
    assert len(poses) == sum(n for _, _, n, _ in sets.values())
    assert [i for _, i, _ in poses] == list(range(1, len(poses) + 1))
    assert [p for p, _, _ in poses][:1] == [""]
    first_bent = next(i for i, (p, _, _) in enumerate(poses) if p == "bent_")
    assert first_bent == sets[""][2]
    rng = np.random.default_rng(7)
    ref = random_arm_pose(rng, bent=False, hand="point")
    assert np.array_equal(ref.shoulder, poses[0][2].shoulder) and ref.yaw == poses[0][2].yaw


def test_wanted_counts(study):
    """--quick takes the first poses of each set; counts never exceed the set's."""
    class A:
        n_straight, n_bent, n_flat, n_fist, quick = 500, 100, 60, 60, False
        sets = "straight,bent_"

    assert study.wanted(A) == {"": 320, "bent_": 100}
    A.quick = True
    assert study.wanted(A) == {"": 15, "bent_": 20}


def test_shadow_is_the_lights_projection(study):
    """A point on the glass is its own shadow; a point under the light falls straight down;
    a point halfway up is pushed away from the light's foot to twice its offset."""
    L = np.array([0.3, -0.5, 2.0])
    assert np.allclose(study._shadow(np.array([0.1, 0.2, 0.0]), L), [0.1, 0.2])
    assert np.allclose(study._shadow(np.array([0.3, -0.5, 1.2]), L), [0.3, -0.5])
    assert np.allclose(study._shadow(np.array([0.4, -0.5, 1.0]), L), [0.5, -0.5])
    assert study._inside(np.array([0.79, 0.59])) and not study._inside(np.array([0.0, -0.61]))
