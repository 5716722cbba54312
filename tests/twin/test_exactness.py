"""Exactness of the twin against geometry, not against the renderer itself.

- a box's shadow from a known point light lies where central projection puts it (0.5 px);
- a 3D point projected with the CameraModel lands where Mitsuba renders it (0.2 px);
- switching a light changes only what it should.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from scipy.ndimage import label, map_coordinates
from scipy.spatial import ConvexHull

from pwb.env import import_mitsuba
from pwb.types import Pose
from twin.scene import OBJECT_LIFT_M, SENSOR_SIDE, SENSOR_UNDER, TwinScene, _sensor_dict

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def box_scene(rig):
    rig16 = dataclasses.replace(rig, render=dataclasses.replace(rig.render, spp=16))
    box = trimesh.load("scenes/objects/box.ply")
    return TwinScene(rig16, {"box": (box.vertices, box.faces)}), box


def _predicted_shadow_img(rig, box, pose: Pose, light: np.ndarray) -> np.ndarray:
    """(K, 2) image polygon of the box's shadow by central projection from ``light``."""
    v = pose.apply(box.vertices) + np.array([0, 0, OBJECT_LIFT_M])
    s = (light[2] - rig.desk.z) / (light[2] - v[:, 2])
    on_desk = light + (v - light) * s[:, None]
    hull = ConvexHull(on_desk[:, :2])
    pts = on_desk[hull.vertices]
    return rig.under_camera.model().project(pts)


@pytest.mark.parametrize("light_k,x,y,yaw", [(0, 0.15, 0.1, 25.0), (3, -0.3, -0.2, -40.0)])
def test_box_shadow_matches_central_projection(box_scene, rig, light_k, x, y, yaw):
    scene, box = box_scene
    pose = Pose.from_xy_yaw(x, y, np.radians(yaw))
    key = scene.ceiling_keys[light_k]
    scene.set_object_pose("box", None)
    scene.commit()
    empty = scene.render_lights(SENSOR_UNDER, {key: 1.0}, seed=1)
    scene.set_object_pose("box", pose.matrix)
    scene.commit()
    shadowed = scene.render_lights(SENSOR_UNDER, {key: 1.0}, seed=1)
    ratio = shadowed / np.maximum(empty, 1e-6)

    poly = _predicted_shadow_img(rig, box, pose, rig.ceiling.positions[light_k])
    centre = poly.mean(axis=0)
    offsets = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        edge = b - a
        if np.linalg.norm(edge) < 6:  # too short to sample away from the corners
            continue
        n = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
        if np.dot(n, (a + b) / 2 - centre) < 0:
            n = -n  # outward
        for t in np.linspace(0.25, 0.75, 6):
            p = a + t * edge
            s = np.linspace(-3, 3, 241)
            samples = p[None, :] + s[:, None] * n[None, :]
            prof = map_coordinates(ratio, [samples[:, 1], samples[:, 0]], order=1)
            # inside dark -> outside bright: first upward crossing of 0.5
            i = int(np.argmax(prof >= 0.5))
            assert prof[0] < 0.5 <= prof[i], "no shadow edge found near the predicted edge"
            f = (0.5 - prof[i - 1]) / (prof[i] - prof[i - 1])
            offsets.append(s[i - 1] + f * (s[i] - s[i - 1]))
    offsets = np.abs(np.array(offsets))
    assert len(offsets) >= 12
    assert offsets.max() < 0.5, f"shadow edges off by up to {offsets.max():.3f} px"


@pytest.mark.parametrize("camera", ["under", "side"])
def test_camera_model_projects_where_mitsuba_renders(rig, camera):
    mi = import_mitsuba()
    spec = rig.camera(camera)
    if camera == "under":
        pts = np.array([[0.1, -0.2, -0.3], [-0.2, 0.15, -0.5], [0.5, 0.3, -0.2]])
    else:
        pts = np.array([[0.1, -0.2, 0.3], [-0.3, 0.25, 0.15], [0.2, 0.1, 0.5]])
    d = {"type": "scene", "integrator": {"type": "direct"},
         "sensor": _sensor_dict(mi, spec, 64)}
    for i, p in enumerate(pts):
        d[f"s{i}"] = {"type": "sphere", "to_world": mi.ScalarTransform4f().translate(
            p.tolist()).scale(0.008), "emitter": {"type": "area", "radiance": 1.0}}
    img = np.array(mi.render(mi.load_dict(d, optimize=False)))[..., 0]
    labels, n = label(img > 0)
    assert n == len(pts)
    vv, uu = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    found = []
    for k in range(1, n + 1):
        w = np.where(labels == k, img, 0.0)
        found.append([(w * uu).sum() / w.sum(), (w * vv).sum() / w.sum()])
    pred = spec.model().project(pts)
    found = np.array(found)
    for p in pred:
        err = np.min(np.linalg.norm(found - p, axis=1))
        assert err < 0.2, f"{camera}: projected point {p} is {err:.3f} px from the render"


def test_switching_a_light_changes_only_what_it_should(box_scene):
    scene, _ = box_scene
    # lifted into the side light's beam, which starts 1 deg above horizontal at z = 6 cm
    scene.set_object_pose("box", Pose.from_xy_yaw(0.0, 0.0, 0.0, z=0.15).matrix)
    scene.commit()
    k0, k3 = scene.ceiling_keys[0], scene.ceiling_keys[3]
    under_0 = scene.render_lights(SENSOR_UNDER, {k0: 1.0}, seed=5)
    under_0_side = scene.render_lights(SENSOR_UNDER, {k0: 1.0, "sidelight": 1.0}, seed=5)
    under_3 = scene.render_lights(SENSOR_UNDER, {k3: 1.0}, seed=5)
    side_0 = scene.render_lights(SENSOR_SIDE, {k0: 1.0}, seed=5)
    side_0_side = scene.render_lights(SENSOR_SIDE, {k0: 1.0, "sidelight": 1.0}, seed=5)
    # the side spotlight never reaches the glass: the under-desk view is unchanged
    assert np.array_equal(under_0, under_0_side)
    # ... but it lights the object for the side camera
    assert (side_0_side - side_0).max() > 0.05
    # another ceiling light moves the shadow
    assert np.abs(under_3 - under_0).max() > 0.3
    # no light, no image
    dark = scene.render_lights(SENSOR_UNDER, {}, seed=5)
    assert not dark.any()
