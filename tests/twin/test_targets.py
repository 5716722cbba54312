"""Calibration targets: a rendered chessboard's corners land where its truth says."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pwb.types import LightState, Pose
from twin.scenario import Scenario, SceneState
from twin.targets import TargetSpec, rotation_ypr
from twin.world import TwinWorld

pytestmark = pytest.mark.render


def _corners(img, pattern):
    u8 = (np.clip(img / img.max(), 0, 1) * 255).astype(np.uint8)
    ok, c = cv2.findChessboardCorners(u8, pattern)
    assert ok, "chessboard not found"
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
    return cv2.cornerSubPix(u8, c, (5, 5), (-1, -1), crit).reshape(-1, 2)


def test_chessboard_corners_match_truth_in_both_cameras(rig):
    spec = TargetSpec("chessboard", (9, 6), 0.05, (0.55, 0.40))
    world = TwinWorld(Scenario.static(rig.path, targets={"b": spec}), realism=True, seed=2)
    on_glass = Pose(np.array([0.1, 0.05, 0.001]), rotation_ypr(0.3, 0, 0))
    tilted = Pose(np.array([0.0, 0.0, 0.35]), rotation_ypr(0, np.radians(-60), 0))
    for cam, pose, lights in [("under", on_glass, LightState(under=True)),
                              ("side", tilted, LightState(ceiling=(2,), side=True))]:
        img, truth = world.render_state(cam, SceneState(0, {}, {}, None, {"b": pose}), lights)
        (t,) = truth["targets"]
        pred = world.models[cam].project(np.array(t["corners_world"]))
        found = _corners(img, (8, 5))
        err = np.min(np.linalg.norm(found[:, None] - pred[None], axis=2), axis=1)
        assert len(found) == len(pred) == 40
        assert err.max() < 0.5 and err.mean() < 0.25, (cam, err.mean(), err.max())
