"""The twin behind the device seam: conformance, determinism, truth beside frames, settling."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.backends import open_backend
from pwb.conformance import check_backend

pytestmark = pytest.mark.render
TINY = "twin:tests/data/tiny.toml"


def test_twin_backend_is_conformant():
    report = check_backend(TINY, n_frames=4)
    assert report.ok, str(report)


def test_same_seed_same_frames_bit_for_bit_and_seed_matters():
    def frames(seed):
        with open_backend(TINY, seed=seed) as b:
            return [b.cameras[c].read()[0].image for c in ("under", "side") for _ in range(2)]

    a, b, c = frames(3), frames(3), frames(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])  # realism on: the noise follows the seed


def test_truth_travels_beside_the_frame():
    with open_backend(TINY) as b:
        frame, truth = b.cameras["under"].read()
        assert truth["kind"] == "shadow" and truth["lights"]["ceiling"] == [0]
        (arm,) = truth["arms"]
        assert set(arm["keypoints"]) >= {"shoulder", "elbow", "wrist", "fingertip"}
        assert np.linalg.norm(arm["direction"]) == pytest.approx(1.0)
        assert truth["camera_model"]["K"] == b.nominal_models["under"].K.tolist()
        # the frame itself carries only the image, index, time and camera
        assert set(vars(frame)) == {"image", "index", "timestamp", "camera"}
        for _ in range(5):
            frame, truth = b.cameras["under"].read()
        assert truth["kind"] == "reflection" and truth["objects"][0]["mesh"] == "cone"


def test_a_switched_light_settles_over_the_rig_time():
    with open_backend(TINY, realism=False) as b:
        cam, lights = b.cameras["under"], b.lights
        lights.set_ceiling(None)
        f0, _ = cam.read()
        assert f0.image.max() == 0.0  # nothing on
        lights.set_ceiling(2)
        settle = b.rig.ceiling.settle_s
        assert 0 < settle < b.frame_period
        f1, t1 = cam.read()  # exposed one period later: fully on
        assert t1["lights"]["levels"]["ceil02"] == pytest.approx(1.0)
        assert lights.state().ceiling == (2,) and not lights.state().under
        lights.set_under(True)
        assert lights.state().ceiling == () and lights.state().under


def test_unknown_backend_lists_the_known_ones():
    from pwb.errors import BackendError

    with pytest.raises(BackendError, match="twin:"):
        open_backend("camera:0")
    with pytest.raises(BackendError, match="scenario"):
        open_backend("twin:nope.toml")


def test_truth_footprint_mask_matches_the_reflection(rig):
    from pwb.types import LightState, Pose
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld, footprint_mask

    world = TwinWorld(Scenario.static(rig.path, {"r": "ring"}), realism=False)
    st = SceneState(0.0, {"r": Pose.from_xy_yaw(0.1, -0.1, 0.3)}, {}, None)
    img, truth = world.render_state("under", st, LightState(under=True))
    (obj,) = truth["objects"]
    assert len(obj["footprint_desk"]) == 1 and len(obj["footprint_desk"][0]) == 2  # hole
    mask = footprint_mask(obj, world.models["under"])
    bright = img > 0.3 * img.max()  # lighting is uneven across the ring
    iou = (mask & bright).sum() / (mask | bright).sum()
    assert iou > 0.9, iou
