"""Metro distances against known answers; the alignment; the MeshLab cross-check."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from pwb.reconstruction.evaluation import (
    SurfaceDistance,
    align_principal,
    closest_points_on_triangles,
    horizontal_diameter,
    metro,
    pymeshlab_hausdorff,
)


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box((0.2, 0.1, 0.05))


def test_closest_points_match_brute_force(rng):
    tri = rng.normal(size=(3, 3))
    p = rng.normal(size=(2000, 3)) * 2
    q = closest_points_on_triangles(p, *(np.repeat(t[None], len(p), 0) for t in tri))
    # brute force: dense barycentric grid
    s = np.linspace(0, 1, 301)
    a, b = np.meshgrid(s, s)
    m = a + b <= 1
    grid = tri[0] + a[m][:, None] * (tri[1] - tri[0]) + b[m][:, None] * (tri[2] - tri[0])
    d_bf = np.min(np.linalg.norm(p[:200, None] - grid[None], axis=2), axis=1)
    d = np.linalg.norm(p[:200] - q[:200], axis=1)
    assert np.all(d <= d_bf + 1e-12) and np.max(d_bf - d) < 5e-3


def test_surface_distance_is_exact_for_known_points(box):
    sd = SurfaceDistance(box.vertices, box.faces)
    pts = np.array([[0.0, 0.0, 0.125], [0.3, 0.0, 0.0], [0.2, 0.15, 0.075], [0.0, 0.0, 0.0]])
    want = [0.1, 0.2, np.sqrt(0.1 ** 2 + 0.1 ** 2 + 0.05 ** 2), 0.025]
    assert np.allclose(sd(pts), want, atol=1e-12)


def test_shift_by_one_millimetre(box):
    shifted = box.copy()
    shifted.apply_translation([0.001, 0, 0])
    r = metro(shifted, box, diameter_m=0.2, samples=20_000)
    assert r.max_m == pytest.approx(0.001, abs=2e-5)
    # only the faces facing +-x move along their normal; the rest slide in their plane
    area_x = 2 * 0.1 * 0.05
    frac = area_x / box.area
    assert r.mean_m == pytest.approx(0.001 * frac, rel=0.1)
    assert r.max_pct == pytest.approx(0.5, abs=0.01)


def test_identical_meshes_have_zero_error(box):
    r = metro(box, box.copy(), diameter_m=0.2, samples=5_000)
    assert r.max_m < 1e-12


def test_alignment_undoes_a_rigid_motion():
    from twin.objects import ObjectLibrary

    m = ObjectLibrary.load().mesh("l_block")
    T = trimesh.transformations.rotation_matrix(0.2, [0, 0, 1])
    T[:3, 3] = [0.01, -0.02, 0.003]
    moved = m.copy()
    moved.apply_transform(T)
    back, _ = align_principal(moved, m)
    assert np.allclose(back.vertices, m.vertices, atol=1e-9)


def test_diameter_is_the_largest_horizontal_extent():
    from twin.objects import ObjectLibrary

    lib = ObjectLibrary.load()
    assert horizontal_diameter(lib.mesh("cone")) == pytest.approx(0.3, abs=1e-3)
    assert horizontal_diameter(lib.mesh("pyramid")) == pytest.approx(0.3 * np.sqrt(2), abs=1e-3)


def test_agrees_with_pymeshlab(box):
    shifted = box.copy()
    shifted.apply_translation([0.001, 0.0005, 0])
    ours = metro(shifted, box, diameter_m=0.2, samples=20_000)
    ml = pymeshlab_hausdorff(shifted, box, samples=20_000)
    assert ours.max_m == pytest.approx(ml["max_m"], rel=0.02)
    # MeshLab also samples edges and vertices, which weigh heavily on a 12-face box
    assert 0.8 < ours.mean_m / ml["mean_m"] < 1.25
