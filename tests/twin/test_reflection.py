"""The frosted-glass reflection model: sharp on the glass, dimmer and blurrier when lifted."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from pwb.types import Pose
from twin.reflection import DiffuserModel, GlassToCamera, _kernel
from twin.scene import SENSOR_ORTHO, TwinScene


@pytest.mark.parametrize("h", [0.004, 0.02, 0.1])
def test_kernel_holds_the_flux_inside_the_grid(h):
    k = _kernel(h, 0.005, (480, 640))
    r_max = 0.5 * 480 * 0.005
    assert k.sum() == pytest.approx(1 - h * h / (r_max**2 + h * h), rel=1e-6)
    # radially symmetric about the origin of the wrapped grid
    assert k[0, 5] == pytest.approx(k[5, 0], rel=1e-9) == pytest.approx(k[0, -5], rel=1e-9)


def test_band_weights_split_between_neighbours(rig):
    dm = DiffuserModel(rig, (240, 320))
    h = np.array([[0.0, dm.heights[3], 0.5 * (dm.heights[3] + dm.heights[4]), 1.0]])
    lo, w_hi, valid = dm.band_weights(h)
    assert lo[0, 0] == 0 and w_hi[0, 0] == 0
    assert lo[0, 1] == 3 and w_hi[0, 1] == pytest.approx(0.0)
    assert lo[0, 2] == 3 and 0 < w_hi[0, 2] < 1
    assert not valid[0, 3]


@pytest.mark.render
def test_lifted_object_is_dimmer_and_blurrier(rig):
    box = trimesh.load("scenes/objects/box.ply")
    scene = TwinScene(rig, {"box": (box.vertices, box.faces)})
    dm = DiffuserModel(rig, (240, 320))
    to_cam = GlassToCamera(rig, rig.under_camera.model(), (240, 320))
    peaks, widths = [], []
    for z in (0.0, 0.01, 0.03, 0.08):
        scene.set_object_pose("box", Pose.from_xy_yaw(0.0, 0.0, 0.0, z=z).matrix)
        scene.commit()
        rad = sum(scene.render_pass(SENSOR_ORTHO, k, 1, aov=True, glass=False)
                  for k in scene.under_keys)
        out = scene.render_pass(SENSOR_ORTHO, scene.under_keys[0], 1, aov=True, glass=False)
        img = to_cam(dm.glass_irradiance(rad[..., 0], out[..., 3])) - to_cam.glow
        row = img[120, :]
        peaks.append(row.max())
        # 10-90 % rise on the box's left edge (box spans x in [-0.06, 0.06] -> cols 148..172)
        left = row[100:161] / row.max()
        widths.append(np.argmax(left >= 0.9) - np.argmax(left >= 0.1))
    assert widths[0] <= 1, f"an object on the glass is sharp, got a {widths[0]} px edge"
    assert all(a > b for a, b in zip(peaks, peaks[1:], strict=False)), peaks
    assert all(a <= b for a, b in zip(widths, widths[1:], strict=False)), widths
    assert widths[-1] >= 6 and peaks[-1] < 0.5 * peaks[0]
