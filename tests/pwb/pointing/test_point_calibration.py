"""Side-camera calibration on the twin: chessboards -> the side camera's model in the desk frame."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.calibration.side import (
    _grid_orders,
    calibrate_side,
    chessboard_corners,
    side_model_from,
    under_model_for,
)
from pwb.calibration.store import Section, load_calibration, update_section
from pwb.errors import ConfigError
from pwb.types import LightState


def test_chessboard_corners_match_the_twin_targets():
    from twin.targets import TargetSpec

    spec = TargetSpec("chessboard", (7, 5), 0.06, (0.54, 0.42))
    np.testing.assert_allclose(chessboard_corners((7, 5), 0.06), spec.corners_target())
    orders = _grid_orders((6, 4))
    assert len(orders) == 4 and all(sorted(o) == list(range(24)) for o in orders)


def test_under_model_seam(tmp_path, rig):
    nominal = rig.under_camera.model()
    m, src = under_model_for(tmp_path, nominal)
    assert src == "nominal" and m is nominal
    other = rig.side_camera.model()
    update_section(tmp_path, "under", Section({"model": other.to_dict()}))
    m, src = under_model_for(tmp_path, nominal)
    assert src == "calibration" and np.allclose(m.K, other.K)
    with pytest.raises(ConfigError, match="calibrate-side"):
        side_model_from(tmp_path)


@pytest.mark.render
def test_calibrate_side_from_rendered_boards(rig, tmp_path):
    """The CLI's procedure on the twin: ``pwb calibrate-side``'s own reading of the session
    (:func:`collect_views`, every frame: ~3 per pose, 63 side frames), then the fit.

    With one frame per pose (18 side frames) the rotation error is 0.34 degrees, over the
    bound; with the frames the CLI uses it is ~0.16 (measured when this was written).
    """
    from pwb.backends import open_backend
    from pwb.calibration.sessions import collect_views
    from twin.scenario import load_scenario

    spec = load_scenario("scenes/scenarios/calibrate_side.toml").targets["board"]
    inner = (spec.squares[0] - 1, spec.squares[1] - 1)
    with open_backend("twin:scenes/scenarios/calibrate_side.toml") as backend:
        intrinsic, pairs = collect_views(backend, inner)
        truth_under = backend.cameras["under"].model  # the twin's true cameras
        truth = backend.cameras["side"].model
    res = calibrate_side(intrinsic, pairs, chessboard_corners(spec.squares, spec.square),
                         inner, truth_under, rig.camera("side").model())
    assert res.ok, res.reason
    assert np.linalg.norm(res.model.center_world - truth.center_world) < 0.035
    R = res.model.T_world_cam[:3, :3].T @ truth.T_world_cam[:3, :3]
    assert np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))) < 0.3
    assert res.model.K[0, 0] == pytest.approx(truth.K[0, 0], rel=0.03)
    # a point on the desk lands within a pixel or two of where the true camera puts it
    pts = np.array([[0.0, -0.2, 0.2], [0.3, 0.0, 0.1], [-0.3, -0.4, 0.3]])
    assert np.abs(res.model.project(pts) - truth.project(pts)).max() < 2.0
    update_section(tmp_path, "side", res.section("nominal"), rig=rig.name)
    back = side_model_from(tmp_path)
    np.testing.assert_allclose(back.T_world_cam, res.model.T_world_cam)
    assert load_calibration(tmp_path).sections["side"].data["under_model_source"] == "nominal"


@pytest.mark.render
def test_board_detection_does_not_depend_on_earlier_opencv_work(rig):
    """The sector detector draws from OpenCV's per-thread random generator: this side frame
    (a board tilted before the side camera, pose 16 of the side calibration) was found in a
    fresh process and missed after other OpenCV work (the under-desk calibration tests), so
    the side calibration's result depended on test order. Found or not, its corners must be
    the same whatever state earlier OpenCV calls left the generator in."""
    import cv2

    from pwb.calibration.corners import find_chessboard, forget_searches
    from twin.scenario import Scenario, SceneState, load_scenario
    from twin.world import TwinWorld

    sc = load_scenario("scenes/scenarios/calibrate_side.toml")
    spec = sc.targets["board"]
    world = TwinWorld(Scenario.static(rig.path, targets={"b": spec}), rig, realism=True, seed=4)
    kf = sc.target_keys["board"][16]
    img, _ = world.render_state("side", SceneState(0.0, {}, {}, None, {"b": kf.value}),
                                LightState(ceiling=(0,), side=True), 16)
    inner = (spec.squares[0] - 1, spec.squares[1] - 1)
    fresh = find_chessboard(img, inner)
    assert fresh is not None
    for seed in (9, 13):  # states earlier OpenCV work may leave, under which it was missed
        forget_searches()  # the detector itself, not the memo of the first search
        cv2.setRNGSeed(seed)
        again = find_chessboard(img, inner)
        assert again is not None, f"board missed after cv2.setRNGSeed({seed})"
        np.testing.assert_array_equal(again, fresh)
    again[0] += 5.0  # the memo hands out copies: a caller's edit does not reach the next
    np.testing.assert_array_equal(find_chessboard(img, inner), fresh)
