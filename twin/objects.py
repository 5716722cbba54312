"""Desk objects for the twin: mesh loading with validation, the object library, placement.

Stage: scene construction and ground truth (nothing here is read by ``pwb``). Meshes load
through trimesh from OBJ, PLY, STL, glTF or GLB; a glTF scene is flattened into one mesh
with its node transforms applied. Every problem a user can fix raises
:class:`~pwb.errors.ConfigError` naming the file, the field (``<mesh>`` for the mesh
itself) and the fix; a mesh that is not watertight only warns (:class:`MeshWarning`) unless
the caller needs its volume.

Object frame (library convention, ``scenes/objects/library.toml``): metres, base resting on
z = 0, footprint centred at x = y = 0, +z up. A :class:`~pwb.types.Pose` places it in the
world: ``p_world = R @ p_obj + t``.
"""

from __future__ import annotations

import copy
import tomllib
import warnings
from pathlib import Path

import numpy as np
import shapely
import trimesh
from shapely.geometry import MultiPolygon, Polygon

from pwb.errors import ConfigError
from pwb.types import Pose

#: Every surface-mesh format this trimesh reads (OBJ, PLY, STL, OFF, glTF/GLB; more where
#: its optional loaders are installed), by suffix; point clouds (XYZ) are not surfaces.
MESH_SUFFIXES = {f".{t}": t for t in sorted(trimesh.exchange.load.mesh_formats())
                 if t not in ("xyz", "stl_ascii")}
#: Length units a scenario may state for a mesh file, in metres.
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
#: Where a scenario's mesh has its object frame: ``"file"`` (the file's own origin and
#: axes, +z up; the file's z = 0 rests on the glass) or ``"base_centre"`` (moved so that its
#: lowest point is at z = 0 and its footprint's bounding box is centred at x = y = 0, the
#: library's convention).
ORIGINS = ("file", "base_centre")
SYMMETRIES = ("none", "rotational", "n-fold")
DEFAULT_LIBRARY_DIR = Path(__file__).resolve().parents[1] / "scenes" / "objects"

# Tolerances, with their reasons.
# A placed mesh may dip this far below the glass (m): float round-off of R @ p + t on a
# base at exactly z = 0, far below anything a camera resolves (a pixel is ~1 mm).
PLACEMENT_TOL = 1e-6
# Default height of the contact band (m): the under-desk camera sees an object as touching
# where it is within a few millimetres of the diffuser.
CONTACT_Z_MAX = 0.002
# Projected triangles smaller than this (m^2) are vertical walls seen edge-on: dropped so
# the union of the contact band does not carry zero-area slivers.
MIN_TRIANGLE_AREA = 1e-14
# Morphological closing radius (m) for that union: seals the round-off cracks left where a
# band triangle's vertex sits on a neighbour's edge (T-junctions from clipping), 1000 times
# below a camera pixel, so real holes (a ring's, 0.08 m) stay.
FOOTPRINT_CLOSE = 1e-6


class MeshWarning(UserWarning):
    """A mesh loaded but is unfit for some uses (not watertight, inside-out)."""


class UnknownObjectError(ConfigError, KeyError):
    """An object name that is not in the library (a ConfigError that is also a KeyError)."""

    __str__ = Exception.__str__  # KeyError would quote the whole message


def load_mesh(path, *, need_volume: bool = False) -> trimesh.Trimesh:
    """Load a triangle mesh and check that it is usable.

    Parameters
    ----------
    path : str or Path
        Any mesh format trimesh reads (:data:`MESH_SUFFIXES`: OBJ, PLY, STL, OFF, glTF/GLB,
        ...). A scene (several nodes or primitives) is concatenated into one mesh, node
        transforms applied.
    need_volume : bool
        The caller needs a closed solid (volume, inside tests, booleans): a mesh that is
        not watertight or not consistently wound raises instead of warning.

    Returns
    -------
    mesh : trimesh.Trimesh
        Geometry only: coincident vertices merged, materials and texture coordinates
        dropped (the twin assigns its own IR materials). Vertices ``(n, 3) float64`` in the
        file's units, faces ``(m, 3) int64``. An inside-out closed mesh is inverted (with a
        :class:`MeshWarning`) so its volume is positive.

    Raises
    ------
    ConfigError
        Missing file, unsupported or unreadable format, no faces, non-finite vertices; and,
        with ``need_volume``, a mesh that is not a closed, consistently wound surface.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(path, "<mesh>", "file not found",
                          "check the path (relative paths are taken from the working folder) "
                          "or rebuild the library: python scenes/objects/build_library.py")
    file_type = MESH_SUFFIXES.get(path.suffix.lower())
    if file_type is None:
        raise ConfigError(path, "<mesh>", f"unsupported mesh format '{path.suffix}'",
                          "convert it to one of " + ", ".join(MESH_SUFFIXES))
    try:
        loaded = trimesh.load(path, file_type=file_type, process=False)
    except Exception as exc:  # trimesh raises many kinds on a corrupt file
        raise ConfigError(path, "<mesh>", f"cannot read it as {file_type}: "
                          f"{type(exc).__name__}: {exc}",
                          "re-export it from your modelling tool as binary PLY or GLB") from exc
    vertices, faces = _triangles(loaded)
    if len(faces) == 0:
        raise ConfigError(path, "<mesh>", "the mesh has no faces (empty or points only)",
                          "export the object's surface as triangles, not an empty scene or "
                          "a point cloud")
    if not np.all(np.isfinite(vertices)):
        bad = int(np.sum(~np.all(np.isfinite(vertices), axis=1)))
        raise ConfigError(path, "<mesh>", f"{bad} vertices are NaN or infinite",
                          "repair the mesh (e.g. remove broken vertices) and export again")
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    return _check_closed(mesh, path, need_volume)


def place_mesh(mesh: trimesh.Trimesh, *, units: str = "m", origin: str = "file"
               ) -> trimesh.Trimesh:
    """A loaded mesh in metres and in its object frame, as a scenario states them.

    Parameters
    ----------
    units : str
        The file's length unit, a key of :data:`UNITS_M` (``"mm"`` scales by 0.001).
    origin : {"file", "base_centre"}
        See :data:`ORIGINS`.

    Returns
    -------
    trimesh.Trimesh
        A copy (the input is left alone).
    """
    if units not in UNITS_M:
        raise ValueError(f"unknown units {units!r}; use one of {', '.join(UNITS_M)}")
    if origin not in ORIGINS:
        raise ValueError(f"unknown origin {origin!r}; use one of {', '.join(ORIGINS)}")
    out = mesh.copy()
    if UNITS_M[units] != 1.0:
        out.apply_scale(UNITS_M[units])
    if origin == "base_centre":
        v = out.vertices
        z0 = v[:, 2].min()
        base = v[v[:, 2] <= z0 + CONTACT_Z_MAX, :2]
        c = (base.min(axis=0) + base.max(axis=0)) / 2
        out.apply_translation([-c[0], -c[1], -z0])
    return out


def _triangles(loaded) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(n, 3)`` and faces ``(m, 3)`` of what trimesh loaded (mesh, scene, points)."""
    if isinstance(loaded, trimesh.Scene):
        parts = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    elif isinstance(loaded, trimesh.Trimesh):
        parts = [loaded]
    else:  # PointCloud, Path: no surface
        parts = []
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    vertices = np.vstack([np.asarray(p.vertices, np.float64) for p in parts])
    faces = np.vstack([np.asarray(p.faces, np.int64) + o
                       for p, o in zip(parts, offsets, strict=True)])
    return vertices, faces


def _check_closed(mesh: trimesh.Trimesh, path: Path, need_volume: bool) -> trimesh.Trimesh:
    problem = None
    if not mesh.is_watertight:
        problem = "the mesh is not watertight (it has holes or non-manifold edges)"
    elif not mesh.is_winding_consistent:
        problem = "the mesh's faces are not consistently wound"
    if problem is not None:
        fix = ("close the holes and make the normals consistent (e.g. trimesh "
               "fill_holes/fix_normals, or Blender's 3D-Print toolbox) and export again")
        if need_volume:
            raise ConfigError(path, "<mesh>", problem + "; its volume is undefined", fix)
        warnings.warn(f"{path}: {problem}. Shadows render, but volume-based ground truth "
                      f"will be wrong. Fix: {fix}", MeshWarning, stacklevel=3)
        return mesh
    if mesh.volume < 0:
        warnings.warn(f"{path}: the mesh is inside-out (negative volume); inverted it. "
                      "Fix: flip the normals in the source file", MeshWarning, stacklevel=3)
        mesh.invert()
    return mesh


class ObjectLibrary:
    """The desk objects listed in a ``library.toml``.

    Each entry ``[objects.NAME]`` has ``file`` (a mesh beside the TOML file), and
    optionally ``description``, ``symmetry`` (``"none"``, ``"rotational"`` or
    ``"n-fold"`` with an integer ``fold``), ``chiral_pair`` (the name of its mirror
    image) and any further keys, which :meth:`info` returns untouched.

    Use :meth:`load`; meshes are read on first use and cached.
    """

    def __init__(self, toml_path: Path, entries: dict[str, dict]):
        self.toml_path = Path(toml_path)
        self.dir = self.toml_path.parent
        self._entries = entries
        self._meshes: dict[str, trimesh.Trimesh] = {}

    @classmethod
    def load(cls, dir=DEFAULT_LIBRARY_DIR) -> ObjectLibrary:
        """Read and validate ``<dir>/library.toml``.

        Parameters
        ----------
        dir : str or Path
            The library folder. A relative path that does not exist from the working
            folder is taken from the repository root, so ``"scenes/objects"`` works anywhere.

        Raises
        ------
        ConfigError
            No library.toml, TOML syntax error, or a malformed entry (the field is named).
        """
        folder = Path(dir)
        if not folder.is_absolute() and not folder.exists():
            folder = DEFAULT_LIBRARY_DIR.parents[1] / folder
        toml_path = folder / "library.toml"
        if not toml_path.is_file():
            raise ConfigError(toml_path, "<file>", "not found",
                              "pass the folder holding library.toml, or build it: "
                              "python scenes/objects/build_library.py")
        try:
            data = tomllib.loads(toml_path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(toml_path, "<toml>", f"not valid TOML: {exc}",
                              "fix the syntax at the position given") from exc
        return cls(toml_path, _validate_entries(toml_path, data))

    @property
    def names(self) -> tuple[str, ...]:
        """Object names in file order."""
        return tuple(self._entries)

    def __contains__(self, name: str) -> bool:
        return name in self._entries

    def __len__(self) -> int:
        return len(self._entries)

    def path(self, name: str) -> Path:
        """The mesh file of ``name``."""
        return self.dir / self._entry(name)["file"]

    def info(self, name: str) -> dict:
        """A copy of the TOML entry of ``name`` (``file``, ``description``, ``symmetry`` ...)."""
        return copy.deepcopy(self._entry(name))

    def mesh(self, name: str) -> trimesh.Trimesh:
        """The mesh of ``name`` in its object frame; a copy, so callers may modify it.

        Raises
        ------
        UnknownObjectError
            ``name`` is not in the library (the message lists the known names).
        ConfigError
            The mesh file is unusable (see :func:`load_mesh`; library meshes must be closed).
        """
        if name not in self._meshes:
            self._meshes[name] = load_mesh(self.path(name), need_volume=True)
        return self._meshes[name].copy()

    def _entry(self, name: str) -> dict:
        if name not in self._entries:
            raise UnknownObjectError(self.toml_path, f"[objects.{name}]", "no such object",
                                     "use one of: " + ", ".join(self._entries))
        return self._entries[name]


def _validate_entries(toml_path: Path, data: dict) -> dict[str, dict]:
    objects = data.get("objects")
    if not isinstance(objects, dict) or not objects:
        raise ConfigError(toml_path, "[objects]", "missing or empty",
                          "add one table per object: [objects.NAME] with file = \"NAME.ply\"")
    for name, entry in objects.items():
        where = f"[objects.{name}]"
        if not isinstance(entry, dict):
            raise ConfigError(toml_path, where, "must be a table",
                              f"write it as {where} followed by file = \"{name}.ply\"")
        file = entry.get("file")
        if not isinstance(file, str) or not file:
            raise ConfigError(toml_path, f"{where}.file", "missing or not a string",
                              f"add file = \"{name}.ply\" (a mesh beside library.toml)")
        if not (toml_path.parent / file).is_file():
            raise ConfigError(toml_path, f"{where}.file", f"'{file}' not found beside it",
                              "fix the name or rebuild: python scenes/objects/build_library.py")
        symmetry = entry.get("symmetry", "none")
        if symmetry not in SYMMETRIES:
            raise ConfigError(toml_path, f"{where}.symmetry", f"unknown value {symmetry!r}",
                              "use one of " + ", ".join(map(repr, SYMMETRIES)))
        fold = entry.get("fold")
        if symmetry == "n-fold" and not (isinstance(fold, int) and fold >= 2):
            raise ConfigError(toml_path, f"{where}.fold", f"must be an integer >= 2, got "
                              f"{fold!r}", "give the rotational order, e.g. fold = 4")
        pair = entry.get("chiral_pair")
        if pair is not None and pair not in objects:
            raise ConfigError(toml_path, f"{where}.chiral_pair", f"unknown object {pair!r}",
                              "name another object of this library, or remove the key")
    return dict(objects)


def check_placement(mesh: trimesh.Trimesh, pose: Pose, desk_half_extent=(0.8, 0.6),
                    path="<placement>", *, field: str = "pose") -> None:
    """Check that a placed object rests on or above the glass and inside the desk.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object in its object frame (metres).
    pose : Pose
        ``p_world = pose.R @ p_obj + pose.t``.
    desk_half_extent : (2,) float
        Half width and half depth of the desk (m); the glass spans ``|x| <= hx``,
        ``|y| <= hy`` at z = 0.
    path, field : str
        Where the pose came from, for the error message (a scenario file and its field).

    Raises
    ------
    ConfigError
        The placed mesh goes below z = 0 (through the glass) or beyond the desk in x or y.
    """
    pts_world = pose.apply(mesh.vertices)
    z_min = float(pts_world[:, 2].min())
    if z_min < -PLACEMENT_TOL:
        raise ConfigError(path, field, f"the placed object reaches z = {z_min:.4f} m, "
                          "through the glass", f"raise it by {-z_min:.4f} m (a library object "
                          "rests on the glass at z = 0 when rotated about +z only)")
    hx, hy = float(desk_half_extent[0]), float(desk_half_extent[1])
    lo, hi = pts_world[:, :2].min(axis=0), pts_world[:, :2].max(axis=0)
    over = np.maximum(np.maximum(-hx - lo[0], hi[0] - hx), np.maximum(-hy - lo[1], hi[1] - hy))
    if over > PLACEMENT_TOL:
        raise ConfigError(path, field, f"the placed object spans x [{lo[0]:.3f}, {hi[0]:.3f}] "
                          f"y [{lo[1]:.3f}, {hi[1]:.3f}] m, outside the desk "
                          f"(|x| <= {hx}, |y| <= {hy})",
                          f"move it at least {over:.3f} m toward the desk centre")


def footprint(mesh: trimesh.Trimesh, pose: Pose, z_max: float = CONTACT_Z_MAX):
    """Contact region of a placed object: what lies within ``z_max`` of the glass, seen from below.

    The placed mesh is clipped to the band ``z <= z_max`` (world), and the union of the
    remaining triangles projected onto z = 0 is returned. For a flat-bottomed object this
    is its base outline; a ring gives a polygon with a hole.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Object-frame mesh (metres).
    pose : Pose
        Its placement, ``p_world = R @ p_obj + t``.
    z_max : float
        Height of the contact band above the glass (m).

    Returns
    -------
    region : shapely Polygon or MultiPolygon
        World x, y in metres; a MultiPolygon when the contact falls apart in several pieces,
        an empty Polygon when nothing is within ``z_max`` of the glass.
    """
    placed = trimesh.Trimesh(pose.apply(mesh.vertices), mesh.faces, process=False)
    if placed.vertices[:, 2].min() > z_max:
        return Polygon()
    band = trimesh.intersections.slice_mesh_plane(placed, plane_normal=[0.0, 0.0, -1.0],
                                                  plane_origin=[0.0, 0.0, z_max], cap=False)
    tris_xy = band.triangles[:, :, :2]
    e1, e2 = tris_xy[:, 1] - tris_xy[:, 0], tris_xy[:, 2] - tris_xy[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    polys = shapely.polygons(tris_xy[area > MIN_TRIANGLE_AREA])
    if len(polys) == 0:
        return Polygon()
    region = shapely.union_all(polys)
    region = region.buffer(FOOTPRINT_CLOSE, join_style="mitre").buffer(
        -FOOTPRINT_CLOSE, join_style="mitre").simplify(FOOTPRINT_CLOSE / 10)
    parts = [g for g in getattr(region, "geoms", [region]) if isinstance(g, Polygon)]
    parts = [p for p in parts if not p.is_empty]
    if len(parts) == 1:
        return parts[0]
    return MultiPolygon(parts) if parts else Polygon()
