"""Build the desk-object library: meshes in ``scenes/objects/*.ply`` and ``library.toml``.

Run ``.venv/bin/python scenes/objects/build_library.py`` from the repository root. The
script is deterministic: shapes come from manifold3d constructive solid geometry, then
vertices and faces are put in a canonical order, so a rebuild writes byte-identical files.

Object frame (every mesh): metres, base resting on the glass (min z exactly 0), the
footprint centred at the origin in x, y (centre of the contact region's bounding box, or
the axis of symmetry), +z up. Meshes are watertight, outward-wound, one body, with
positive volume. PLY vertices are written as float64 so sizes such as the cone's 0.30 m
survive the file exactly (trimesh's own PLY writer stores float32).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

OUT_DIR = Path(__file__).resolve().parent
SEGMENTS = 96  # around smooth primary shapes (cone, cylinder, ring, bodies)
SMALL_SEGMENTS = 24  # around small parts (limbs, spout, handles)
MAX_FACES = 5000
CONTACT_Z = 1e-9  # a vertex this close to z = 0 belongs to the footprint
# Flat-faced objects are refined to edges of about this length (stays exactly planar), so
# every mesh has enough vertices for vertex-based ground-truth metrics (a 6-triangle
# pyramid gives a useless vertex-to-surface distance).
REFINE_LENGTH = 0.02
FLAT = ("pyramid", "box", "chiral_left", "l_block")


# --------------------------------------------------------------------------- primitives
def _capsule(a, b, r_a: float, r_b: float | None = None, segments: int = SMALL_SEGMENTS):
    """Convex hull of two spheres: a (tapered) capsule from point ``a`` to point ``b``."""
    r_b = r_a if r_b is None else r_b
    s_a = m3.Manifold.sphere(r_a, segments).translate(tuple(a))
    s_b = m3.Manifold.sphere(r_b, segments).translate(tuple(b))
    return m3.Manifold.batch_hull([s_a, s_b])


def _ellipsoid(centre, radii, segments: int = 32):
    return m3.Manifold.sphere(1.0, segments).scale(tuple(radii)).translate(tuple(centre))


def _align_z(direction) -> np.ndarray:
    """(3, 3) rotation taking +z onto the unit vector along ``direction``."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    axis = np.cross([0.0, 0.0, 1.0], d)
    s, c = np.linalg.norm(axis), d[2]
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def _place(m: m3.Manifold, R: np.ndarray, t) -> m3.Manifold:
    return m.transform(np.hstack([R, np.asarray(t, float).reshape(3, 1)]))


def _torus_xz(centre, major: float, minor: float) -> m3.Manifold:
    """Torus whose ring lies in the x-z plane (its hole looks along y), centred at ``centre``."""
    tube = m3.CrossSection.circle(minor, SMALL_SEGMENTS).translate((major, 0.0))
    torus = tube.revolve(SEGMENTS)  # ring in the x-y plane, axis +z
    return torus.rotate((90.0, 0.0, 0.0)).translate(tuple(centre))


def _polygon_mm(points_mm) -> m3.CrossSection:
    return m3.CrossSection([np.asarray(points_mm, float) * 1e-3])


# --------------------------------------------------------------------------- objects
def cone() -> m3.Manifold:
    """The paper's cone: base diameter 0.30 m, height 0.30 m."""
    return m3.CrossSection.circle(0.15, SEGMENTS).extrude(0.30, scale_top=(0.0, 0.0))


def pyramid() -> m3.Manifold:
    """The paper's square pyramid: base side 0.30 m, height 0.30 m."""
    base = m3.CrossSection.square((0.30, 0.30), center=True)
    return base.extrude(0.30, scale_top=(0.0, 0.0))


def box() -> m3.Manifold:
    """Box 0.12 (x) by 0.08 (y) by 0.05 (z) m."""
    return m3.Manifold.cube((0.12, 0.08, 0.05)).translate((-0.06, -0.04, 0.0))


def cylinder() -> m3.Manifold:
    """Cylinder, diameter 0.20 m, height 0.20 m."""
    return m3.CrossSection.circle(0.10, SEGMENTS).extrude(0.20)


def ring() -> m3.Manifold:
    """Flat ring: outer diameter 0.16 m, inner 0.08 m, height 0.02 m."""
    annulus = m3.CrossSection.circle(0.08, SEGMENTS) - m3.CrossSection.circle(0.04, SEGMENTS)
    return annulus.extrude(0.02)


# An "F" lying on its back: spine along x, its two bars pointing +y (mm, counter-clockwise).
F_OUTLINE_MM = [(0, 0), (120, 0), (120, 25), (72, 25), (72, 60), (50, 60), (50, 25),
                (25, 25), (25, 80), (0, 80)]


def chiral_left() -> m3.Manifold:
    """Extruded "F", 0.12 x 0.08 m, 0.03 m high; ``chiral_right`` is its mirror image."""
    return _polygon_mm(F_OUTLINE_MM).extrude(0.03)


L_OUTLINE_MM = [(0, 0), (140, 0), (140, 40), (45, 40), (45, 100), (0, 100)]


def l_block() -> m3.Manifold:
    """L-shaped block, 0.14 x 0.10 m footprint, arms 0.040 and 0.045 m wide, 0.06 m high."""
    return _polygon_mm(L_OUTLINE_MM).extrude(0.06)


def doll() -> m3.Manifold:
    """A doll about 0.25 m tall facing -y (the user), standing on two joined shoe soles."""
    parts = []
    soles = m3.CrossSection()
    for sx in (-1.0, 1.0):
        toe = m3.CrossSection.circle(0.021, 48).translate((sx * 0.022, -0.022))
        heel = m3.CrossSection.circle(0.016, 48).translate((sx * 0.020, 0.026))
        soles = soles + m3.CrossSection.batch_hull([toe, heel])
    bridge = m3.CrossSection.square((0.03, 0.03), center=True)  # joins the soles: one contour
    parts.append((soles + bridge).extrude(0.016))
    for sx in (-1.0, 1.0):
        parts.append(_capsule((sx * 0.019, 0.012, 0.02), (sx * 0.016, 0.0, 0.095), 0.015))
        parts.append(_capsule((sx * 0.034, 0.0, 0.168), (sx * 0.058, -0.012, 0.105), 0.011))
        parts.append(m3.Manifold.sphere(0.014, SMALL_SEGMENTS).translate(
            (sx * 0.060, -0.014, 0.098)))
    parts.append(_ellipsoid((0.0, 0.0, 0.135), (0.038, 0.027, 0.055)))
    parts.append(_capsule((0.0, 0.0, 0.17), (0.0, 0.0, 0.20), 0.012))
    parts.append(m3.Manifold.sphere(0.032, 32).translate((0.0, 0.0, 0.215)))
    parts.append(m3.Manifold.sphere(0.007, 16).translate((0.0, -0.031, 0.213)))  # nose
    return m3.Manifold.batch_boolean(parts, m3.OpType.Add)


def watering_can() -> m3.Manifold:
    """Oval-cylinder can (0.14 x 0.10 x 0.14 m) with a spout (+x) and a looped handle (-x)."""
    body = m3.CrossSection.circle(1.0, SEGMENTS).scale((0.07, 0.05)).extrude(0.14)
    root, tip = np.array([0.05, 0.0, 0.035]), np.array([0.165, 0.0, 0.19])
    spout = _capsule(root, tip, 0.013, 0.008)
    rose = m3.CrossSection.circle(0.018, SMALL_SEGMENTS).extrude(0.012)
    rose = _place(rose, _align_z(tip - root), tip)
    handle = _torus_xz((-0.07, 0.0, 0.09), 0.045, 0.009)
    return m3.Manifold.batch_boolean([body, spout, rose, handle], m3.OpType.Add)


def mug() -> m3.Manifold:
    """Open mug: diameter 0.09 m, height 0.10 m, 6 mm wall, 8 mm floor, handle on +x."""
    outer = m3.CrossSection.circle(0.045, SEGMENTS).extrude(0.10)
    cavity = m3.CrossSection.circle(0.039, SEGMENTS).extrude(0.10).translate((0, 0, 0.008))
    handle = _torus_xz((0.045, 0.0, 0.055), 0.030, 0.007)
    return (outer + handle) - cavity


# name -> (builder or mirror source, description, symmetry, fold, chiral pair)
OBJECTS = {
    "cone": (cone, "cone, base diameter 0.30 m, height 0.30 m (the paper's)", "rotational"),
    "pyramid": (pyramid, "square pyramid, base 0.30 m, height 0.30 m (the paper's)",
                "n-fold", 4),
    "box": (box, "box 0.12 x 0.08 x 0.05 m", "n-fold", 2),
    "cylinder": (cylinder, "cylinder, diameter 0.20 m, height 0.20 m", "rotational"),
    "ring": (ring, "flat ring, outer diameter 0.16 m, inner 0.08 m, height 0.02 m",
             "rotational"),
    "chiral_left": (chiral_left, "extruded F, 0.12 x 0.08 x 0.03 m", "none", None,
                    "chiral_right"),
    "chiral_right": ("chiral_left", "mirror image (x -> -x) of chiral_left", "none", None,
                     "chiral_left"),
    "l_block": (l_block, "L-shaped block, 0.14 x 0.10 x 0.06 m", "none"),
    "doll": (doll, "doll figure about 0.25 m tall on two shoe soles, facing -y", "none"),
    "watering_can": (watering_can, "oval watering can with spout (+x) and handle loop (-x), "
                     "about 0.2 m tall", "none"),
    "mug": (mug, "open mug, diameter 0.09 m, height 0.10 m, handle loop on +x", "none"),
}


# --------------------------------------------------------------------------- mesh output
def to_trimesh(m: m3.Manifold) -> trimesh.Trimesh:
    """Manifold -> trimesh in canonical order, base on z = 0, footprint centred at x, y = 0."""
    mesh64 = m.to_mesh64()
    v = np.asarray(mesh64.vert_properties, dtype=np.float64)[:, :3]
    f = np.asarray(mesh64.tri_verts, dtype=np.int64)
    v = v - [0.0, 0.0, v[:, 2].min()]
    contact = v[v[:, 2] <= CONTACT_Z, :2]
    centre = (contact.min(axis=0) + contact.max(axis=0)) / 2
    v[:, :2] -= np.where(np.abs(centre) < 1e-12, 0.0, centre)
    return canonical(v, f)


def canonical(v: np.ndarray, f: np.ndarray) -> trimesh.Trimesh:
    """Sort vertices (x, y, z) and faces (smallest index first, winding kept) for determinism."""
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    f = rank[f]
    f = np.array([np.roll(tri, -int(np.argmin(tri))) for tri in f])
    f = f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]
    return trimesh.Trimesh(v[order], f, process=False)


def mirror_x(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Exact mirror image ``x -> -x``, faces re-wound so the normals stay outward."""
    v = mesh.vertices * [-1.0, 1.0, 1.0]
    return canonical(v, mesh.faces[:, ::-1])


def write_ply(mesh: trimesh.Trimesh, path: Path) -> None:
    """Binary little-endian PLY with float64 vertices and int32 triangle indices."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment pwb object library, built by scenes/objects/build_library.py\n"
        f"element vertex {len(mesh.vertices)}\n"
        "property double x\nproperty double y\nproperty double z\n"
        f"element face {len(mesh.faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    faces = np.zeros(len(mesh.faces), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    faces["n"] = 3
    faces["idx"] = mesh.faces
    path.write_bytes(header.encode("ascii")
                     + np.ascontiguousarray(mesh.vertices, "<f8").tobytes() + faces.tobytes())


def check(name: str, mesh: trimesh.Trimesh) -> None:
    """Raise AssertionError naming the object when a library invariant is broken."""
    problems = []
    if not mesh.is_watertight:
        problems.append("not watertight")
    if not mesh.is_winding_consistent:
        problems.append("winding inconsistent")
    if not mesh.volume > 0:
        problems.append(f"volume {mesh.volume:.3g} <= 0")
    if mesh.body_count != 1:
        problems.append(f"{mesh.body_count} bodies")
    if mesh.vertices[:, 2].min() != 0.0:
        problems.append(f"min z {mesh.vertices[:, 2].min():.3g} != 0")
    if not 4 <= len(mesh.faces) <= MAX_FACES:
        problems.append(f"{len(mesh.faces)} faces")
    if problems:
        raise AssertionError(f"{name}: " + ", ".join(problems))


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def library_toml(meshes: dict[str, trimesh.Trimesh]) -> str:
    """The text of ``library.toml`` for the built meshes."""
    lines = [
        "# Desk-object library, written by scenes/objects/build_library.py: do not edit by",
        "# hand, rebuild. Object frame: metres, base on z = 0, footprint centred at x = y = 0,",
        "# +z up. symmetry: rotational (yaw undefined), n-fold (yaw defined modulo 2 pi / fold)",
        "# or none. size = bounding-box extents [x, y, z] in metres.",
        "",
    ]
    for name, spec in OBJECTS.items():
        _, description, symmetry, *rest = spec
        fold = rest[0] if rest else None
        pair = rest[1] if len(rest) > 1 else None
        mesh = meshes[name]
        size = mesh.bounds[1] - mesh.bounds[0]
        lines.append(f"[objects.{name}]")
        lines.append(f"file = {_toml_str(name + '.ply')}")
        lines.append(f"description = {_toml_str(description)}")
        lines.append(f"symmetry = {_toml_str(symmetry)}")
        if fold is not None:
            lines.append(f"fold = {fold}")
        if pair is not None:
            lines.append(f"chiral_pair = {_toml_str(pair)}")
        lines.append("size = [" + ", ".join(f"{s:.4f}" for s in size) + "]")
        lines.append(f"faces = {len(mesh.faces)}")
        lines.append("")
    return "\n".join(lines)


def build(out_dir: Path = OUT_DIR) -> dict[str, trimesh.Trimesh]:
    """Build, check and write every object; returns ``{name: mesh}``."""
    meshes: dict[str, trimesh.Trimesh] = {}
    for name, (source, *_) in OBJECTS.items():
        if isinstance(source, str):
            mesh = mirror_x(meshes[source])
        else:
            m = source()
            mesh = to_trimesh(m.refine_to_length(REFINE_LENGTH) if name in FLAT else m)
        check(name, mesh)
        meshes[name] = mesh
    return write_library(meshes, out_dir, library_toml(meshes))


def write_library(meshes: dict[str, trimesh.Trimesh], out_dir: Path, toml_text: str
                  ) -> dict[str, trimesh.Trimesh]:
    """Write each mesh as ``NAME.ply`` and the index as ``library.toml`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, mesh in meshes.items():
        write_ply(mesh, out_dir / f"{name}.ply")
    (out_dir / "library.toml").write_text(toml_text, encoding="utf-8")
    return meshes


def run_cli(build_fn, description: str, default_out: Path, argv=None) -> int:
    """``--out DIR``, build into it, print one line per mesh (faces, size, genus)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=default_out, help="output folder")
    args = parser.parse_args(argv)
    meshes = build_fn(args.out)
    for name, mesh in meshes.items():
        size = mesh.bounds[1] - mesh.bounds[0]
        print(f"{name:13s} {len(mesh.faces):6d} faces  size "
              + " x ".join(f"{s:.3f}" for s in size) + f" m  genus {(2 - mesh.euler_number) // 2}")
    print(f"wrote {len(meshes)} meshes and library.toml to {args.out}")
    return 0


def main(argv=None) -> int:
    return run_cli(build, __doc__.splitlines()[0], OUT_DIR, argv)


if __name__ == "__main__":
    raise SystemExit(main())
