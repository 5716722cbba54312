"""The reconstruction picture: shadows with their polygons drawn back, hull beside truth."""

from __future__ import annotations

import cv2
import numpy as np

from pwb.reconstruction.hull import visual_hull
from pwb.reconstruction.plot import _rings_img, plot_reconstruction
from pwb.reconstruction.polygons import ShadowPolygon
from pwb.reconstruction.projection import mesh_shadow


def _box():
    import trimesh

    m = trimesh.creation.box((0.12, 0.08, 0.05))
    m.apply_translation([0.02, -0.01, 0.025])
    return m


def test_polygons_are_drawn_where_the_camera_sees_them(rig):
    model = rig.under_camera.model()
    box = _box()
    L = rig.ceiling.positions[0]
    view = ShadowPolygon(mesh_shadow(box.vertices, box.faces, L), 0)
    (ring,) = _rings_img(view, model, 0.0)
    assert np.allclose(ring[0], ring[-1])  # closed for drawing
    ext = np.asarray(view.region_desk.geoms[0].exterior.coords)[0]
    assert np.allclose(ring[0], model.project(np.r_[ext, 0.0][None])[0])


def test_plot_writes_a_png_with_a_dropped_view(rig, tmp_path):
    model = rig.under_camera.model()
    box = _box()
    lights = rig.ceiling.positions
    views = [ShadowPolygon(mesh_shadow(box.vertices, box.faces, L), k)
             for k, L in enumerate(lights)]
    views[3] = ShadowPolygon(views[3].region_desk, 3, ("cut_by_desk_edge",))
    res = visual_hull(views, lights)
    assert res.ok
    frames = {k: np.full((model.height, model.width), 0.6) for k in range(len(lights))}
    out = plot_reconstruction(frames, views, model, res.mesh, tmp_path / "sub" / "p.png",
                              truth=box, title="box")
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 400 and img.shape[1] > 1000
    assert not list((tmp_path / "sub").glob("*.tmp"))  # written atomically, nothing left
    # the dropped view's outline is red (its title is black): strongly red pixels exist
    b, g, r = img[..., 0].astype(int), img[..., 1].astype(int), img[..., 2].astype(int)
    assert np.any((r > 200) & (g < 90) & (b < 90))


def test_one_view_with_truth_draws(rig, tmp_path):
    model = rig.under_camera.model()
    box = _box()
    L = rig.ceiling.positions[0]
    view = ShadowPolygon(mesh_shadow(box.vertices, box.faces, L), 0)
    frames = {0: np.full((model.height, model.width), 0.6)}
    out = plot_reconstruction(frames, [view], model, box, tmp_path / "one.png", truth=box)
    assert cv2.imread(str(out)) is not None
