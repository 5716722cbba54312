"""Tests of twin/objects.py and the committed object library (scenes/objects)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import shapely
import trimesh
from shapely import affinity
from shapely.geometry import LineString, Polygon

from pwb.errors import ConfigError
from pwb.types import Pose
from twin.objects import (
    MeshWarning,
    ObjectLibrary,
    UnknownObjectError,
    check_placement,
    footprint,
    load_mesh,
)

LIBRARY = ObjectLibrary.load("scenes/objects")
TET = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
TET_FACES = "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


@pytest.fixture(scope="module")
def lib() -> ObjectLibrary:
    return LIBRARY


# --------------------------------------------------------------------------- the library
def test_library_lists_the_required_objects(lib):
    required = {"cone", "pyramid", "box", "cylinder", "ring", "chiral_left", "chiral_right",
                "doll", "watering_can", "l_block"}
    assert required <= set(lib.names)


@pytest.mark.parametrize("name", LIBRARY.names)
def test_library_mesh_is_a_closed_solid_on_the_glass(lib, name):
    mesh = lib.mesh(name)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert mesh.body_count == 1
    assert abs(mesh.vertices[:, 2].min()) <= 1e-9
    assert 100 <= len(mesh.faces) <= 5000
    region = footprint(mesh, Pose())
    assert region.area > 1e-4  # it stands on a real base
    x0, y0, x1, y1 = region.bounds
    assert abs(x0 + x1) / 2 < 1e-6 and abs(y0 + y1) / 2 < 1e-6  # footprint centred


@pytest.mark.parametrize("name", ["cone", "pyramid"])
def test_paper_shapes_have_exact_dimensions(lib, name):
    bounds = lib.mesh(name).bounds
    np.testing.assert_allclose(bounds, [[-0.15, -0.15, 0.0], [0.15, 0.15, 0.30]], atol=1e-9)


@pytest.mark.parametrize("name, size", [("box", (0.12, 0.08, 0.05)),
                                        ("cylinder", (0.20, 0.20, 0.20)),
                                        ("ring", (0.16, 0.16, 0.02)),
                                        ("chiral_left", (0.12, 0.08, 0.03)),
                                        ("l_block", (0.14, 0.10, 0.06))])
def test_simple_shapes_have_their_sizes(lib, name, size):
    bounds = lib.mesh(name).bounds
    np.testing.assert_allclose(bounds[1] - bounds[0], size, atol=1e-9)


def test_library_metadata(lib):
    assert lib.info("cone")["symmetry"] == "rotational"
    assert lib.info("pyramid")["symmetry"] == "n-fold" and lib.info("pyramid")["fold"] == 4
    assert lib.info("chiral_left")["chiral_pair"] == "chiral_right"
    assert lib.info("chiral_right")["chiral_pair"] == "chiral_left"
    assert lib.info("cone")["file"] == "cone.ply"
    lib.info("cone")["file"] = "changed"  # a copy: the library is unchanged
    assert lib.info("cone")["file"] == "cone.ply"


def test_mesh_is_cached_but_returned_as_a_copy(lib):
    a = lib.mesh("box")
    a.vertices += 1.0
    assert lib.mesh("box").vertices[:, 2].min() == 0.0


def test_unknown_object_lists_known_names(lib):
    with pytest.raises(UnknownObjectError, match="cone") as info:
        lib.mesh("teapot")
    assert isinstance(info.value, ConfigError) and isinstance(info.value, KeyError)
    assert "teapot" in str(info.value)


def test_chiral_pair_are_exact_mirror_images(lib):
    left, right = lib.mesh("chiral_left"), lib.mesh("chiral_right")
    mirrored = np.unique(np.round(left.vertices * [-1, 1, 1], 12), axis=0)
    np.testing.assert_allclose(mirrored, np.unique(np.round(right.vertices, 12), axis=0))
    fl, fr = footprint(left, Pose()), footprint(right, Pose())
    assert affinity.scale(fl, -1, 1, origin=(0, 0)).symmetric_difference(fr).area < 1e-9


def test_chiral_pair_are_not_rotations_of_each_other(lib):
    fl = footprint(lib.mesh("chiral_left"), Pose())
    fr = footprint(lib.mesh("chiral_right"), Pose())
    cl, cr = fl.centroid, fr.centroid
    fr = affinity.translate(fr, cl.x - cr.x, cl.y - cr.y)
    best = max(_iou(fl, affinity.rotate(fr, a, origin=cl)) for a in range(0, 360, 2))
    assert best < 0.9


def test_ring_footprint_has_a_hole(lib):
    region = footprint(lib.mesh("ring"), Pose.from_xy_yaw(0.2, -0.1, 0.7))
    assert isinstance(region, Polygon) and len(region.interiors) == 1
    hole = Polygon(region.interiors[0])
    assert hole.area == pytest.approx(np.pi * 0.04**2, rel=0.01)
    assert region.area == pytest.approx(np.pi * (0.08**2 - 0.04**2), rel=0.01)


def test_footprints_are_told_apart_by_a_radial_signature(lib):
    sig = {n: _radial_signature(footprint(lib.mesh(n), Pose())) for n in lib.names}
    for i, a in enumerate(lib.names):
        for b in lib.names[i + 1:]:
            dist = min(np.sqrt(np.mean((np.roll(sig[a], k) - sig[b]) ** 2)) for k in range(72))
            assert dist > 0.003, f"{a} and {b} have near-identical footprints ({dist:.4f} m)"


# --------------------------------------------------------------------------- footprint
def test_footprint_follows_the_pose(lib):
    box = lib.mesh("box")
    region = footprint(box, Pose.from_xy_yaw(0.3, 0.1, np.pi / 2))
    assert region.area == pytest.approx(0.12 * 0.08, rel=1e-6)
    np.testing.assert_allclose(region.bounds, [0.26, 0.04, 0.34, 0.16], atol=1e-6)


def test_footprint_of_a_floating_object_is_empty(lib):
    assert footprint(lib.mesh("box"), Pose.from_xy_yaw(0, 0, 0, z=0.01)).is_empty


def test_doll_stands_on_one_connected_sole(lib):
    region = footprint(lib.mesh("doll"), Pose())
    assert isinstance(region, Polygon) and 0.07 < region.bounds[2] - region.bounds[0] < 0.12


# --------------------------------------------------------------------------- load_mesh
@pytest.mark.parametrize("ext", ["obj", "stl", "glb", "ply"])
def test_load_mesh_formats_round_trip(lib, tmp_path, ext):
    cone = lib.mesh("cone")
    path = tmp_path / f"cone.{ext}"
    cone.export(path)
    mesh = load_mesh(path, need_volume=True)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(cone.volume, rel=1e-5)


def test_gltf_scene_is_concatenated(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box((1, 1, 1)),
                       transform=trimesh.transformations.translation_matrix([2, 0, 0]))
    scene.add_geometry(trimesh.creation.icosphere())
    scene.export(tmp_path / "two.glb")
    mesh = load_mesh(tmp_path / "two.glb")
    np.testing.assert_allclose(mesh.bounds, [[-1, -1, -1], [2.5, 1, 1]], atol=1e-6)
    assert mesh.body_count == 2


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found") as info:
        load_mesh(tmp_path / "nope.ply")
    assert info.value.field == "<mesh>" and "nope.ply" in info.value.path


@pytest.mark.parametrize("name, text, problem", [
    ("empty.obj", "", "no faces"),
    ("points.obj", TET, "no faces"),
    ("empty.ply", "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y"
                  "\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices"
                  "\nend_header\n", "no faces"),
    ("garbage.ply", "this is not a mesh\n", "cannot read"),
    ("mesh.xyz", TET, "unsupported"),
    ("nan.obj", TET.replace("v 0 1 0", "v 0 nan 0") + TET_FACES, "NaN or infinite"),
])
def test_unusable_mesh_files(tmp_path, name, text, problem):
    (tmp_path / name).write_text(text)
    with pytest.raises(ConfigError, match=problem) as info:
        load_mesh(tmp_path / name)
    assert name in str(info.value) and "Fix:" in str(info.value)


def test_open_mesh_warns_or_refuses(tmp_path):
    path = tmp_path / "open.obj"
    path.write_text(TET + TET_FACES.rsplit("f", 1)[0])  # a tetrahedron missing a face
    with pytest.warns(MeshWarning, match="open.obj: the mesh is not watertight.*Fix:"):
        mesh = load_mesh(path)
    assert len(mesh.faces) == 3
    with pytest.raises(ConfigError, match="not watertight"):
        load_mesh(path, need_volume=True)


def test_closed_mesh_loads_without_warning(tmp_path):
    (tmp_path / "tet.obj").write_text(TET + TET_FACES)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_mesh(tmp_path / "tet.obj", need_volume=True).volume == pytest.approx(1 / 6)


def test_inside_out_mesh_is_inverted_with_a_warning(tmp_path):
    faces = "f 1 2 3\nf 1 4 2\nf 1 3 4\nf 2 4 3\n"
    (tmp_path / "inv.obj").write_text(TET + faces)
    with pytest.warns(MeshWarning, match="inside-out"):
        assert load_mesh(tmp_path / "inv.obj").volume == pytest.approx(1 / 6)


# --------------------------------------------------------------------------- library.toml
def _write_library(tmp_path, toml: str):
    (tmp_path / "tet.obj").write_text(TET + TET_FACES)
    (tmp_path / "library.toml").write_text(toml)
    return tmp_path


@pytest.mark.parametrize("toml, field", [
    ('[objects.tet]\ndescription = "no file"\n', "[objects.tet].file"),
    ('[objects.tet]\nfile = "gone.obj"\n', "[objects.tet].file"),
    ('[objects.tet]\nfile = "tet.obj"\nsymmetry = "spherical"\n', "[objects.tet].symmetry"),
    ('[objects.tet]\nfile = "tet.obj"\nsymmetry = "n-fold"\n', "[objects.tet].fold"),
    ('[objects.tet]\nfile = "tet.obj"\nchiral_pair = "tut"\n', "[objects.tet].chiral_pair"),
    ('[things.tet]\nfile = "tet.obj"\n', "[objects]"),
    ('[objects.tet\nfile = "tet.obj"\n', "<toml>"),
])
def test_malformed_library_toml(tmp_path, toml, field):
    folder = _write_library(tmp_path, toml)
    with pytest.raises(ConfigError) as info:
        ObjectLibrary.load(folder)
    assert info.value.field == field
    assert info.value.path.endswith("library.toml") and "Fix:" in str(info.value)


def test_small_library_loads(tmp_path):
    folder = _write_library(tmp_path, '[objects.tet]\nfile = "tet.obj"\nsymmetry = "n-fold"\n'
                                      'fold = 3\nnote = "kept"\n')
    lib = ObjectLibrary.load(folder)
    assert lib.names == ("tet",) and "tet" in lib and len(lib) == 1
    assert lib.info("tet")["note"] == "kept"
    assert lib.mesh("tet").volume == pytest.approx(1 / 6)


def test_missing_library_toml(tmp_path):
    with pytest.raises(ConfigError, match="library.toml"):
        ObjectLibrary.load(tmp_path)


# --------------------------------------------------------------------------- placement
def test_placement_on_the_desk_is_accepted(lib):
    check_placement(lib.mesh("cone"), Pose.from_xy_yaw(0.5, 0.3, 1.0))


def test_placement_through_the_glass(lib):
    with pytest.raises(ConfigError, match="through the glass.*Fix: raise it by 0.0100"):
        check_placement(lib.mesh("box"), Pose.from_xy_yaw(0, 0, 0, z=-0.01), path="s.toml")
    tip_over = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])[:3, :3]
    tipped = Pose(np.zeros(3), tip_over)
    with pytest.raises(ConfigError, match="through the glass"):
        check_placement(lib.mesh("box"), tipped)


def test_placement_outside_the_desk(lib):
    with pytest.raises(ConfigError, match="outside the desk.*toward the desk centre") as info:
        check_placement(lib.mesh("cone"), Pose.from_xy_yaw(0.75, 0, 0), path="scene.toml",
                        field="[[objects]][0].pose")
    assert info.value.path == "scene.toml" and info.value.field == "[[objects]][0].pose"
    with pytest.raises(ConfigError, match="outside the desk"):
        check_placement(lib.mesh("box"), Pose.from_xy_yaw(0, 0.3, 0), desk_half_extent=(0.5, 0.3))


# --------------------------------------------------------------------------- helpers
def _iou(a, b) -> float:
    return a.intersection(b).area / a.union(b).area


def _radial_signature(region, n: int = 72) -> np.ndarray:
    """(n,) distance (m) from the centroid to the farthest outline point in n directions."""
    c = np.array(region.centroid.coords[0])
    out = np.zeros(n)
    for k, th in enumerate(2 * np.pi * np.arange(n) / n):
        ray = LineString([c, c + np.array([np.cos(th), np.sin(th)])])
        hit = shapely.get_coordinates(ray.intersection(region.exterior))
        out[k] = np.linalg.norm(hit - c, axis=1).max() if len(hit) else 0.0
    return out
