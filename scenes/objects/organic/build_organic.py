"""Build the organic test objects: meshes in ``scenes/objects/organic/*.ply`` and its
``library.toml``.

Run ``.venv/bin/python scenes/objects/organic/build_organic.py`` from the repository root.
These are the reconstruction's hard cases (thin shadow features, many-vertex polygons), not
desk tokens: a separate library so that recognition's object set stays as it is. Load them
with ``twin.objects.ObjectLibrary.load("scenes/objects/organic")``.

Every object is about 0.25 m in its largest extent, one watertight body, built by
manifold3d constructive solid geometry from capsules, ellipsoids, a swept tube and an
extruded outline, in the library's object frame (metres, base on z = 0, footprint centred
at x = y = 0, +z up; see ``scenes/objects/build_library.py``, whose helpers and canonical
output it uses, so a rebuild writes byte-identical files). What each one tests:

``dog``
    four legs with 3-4 cm gaps between them, two thin ears, a tail: gaps a pixel or two
    wide in the oblique lights' shadows, and thin tips.
``rabbit``
    a sitting body with two long thin upright ears a few cm apart and a round tail.
``hand``
    an open hand standing on its wrist, five fingers spread with gaps between them.
``figure``
    a standing figure, arms held away from the body and legs apart: holes in the shadow
    between arm and body and between the legs.
``torus_knot``
    a (2, 3) torus knot tube lying on the desk: a shadow with several holes.
``letter_a``
    an extruded capital A lying on its back: a through-hole (the A's counter).
"""

from __future__ import annotations

import sys
from pathlib import Path

import manifold3d as m3
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from build_library import (  # noqa: E402
    _capsule,
    _ellipsoid,
    _polygon_mm,
    _toml_str,
    canonical,
    check,
    to_trimesh,
)

OUT_DIR = Path(__file__).resolve().parent
SEG = 20  # around limbs
BODY_SEG = 40  # around bodies
MAX_FACES = 12000


def _union(parts) -> m3.Manifold:
    return m3.Manifold.batch_boolean(list(parts), m3.OpType.Add)


def dog() -> m3.Manifold:
    """Quadruped 0.25 m long (x), head on +x: legs, ears and a tail with gaps between."""
    parts = [_ellipsoid((0.0, 0.0, 0.105), (0.085, 0.038, 0.036), BODY_SEG)]
    for sx in (-1.0, 1.0):  # front (+x) and hind legs
        for sy in (-1.0, 1.0):
            top = (sx * 0.058, sy * 0.022, 0.10)
            foot = (sx * 0.062, sy * 0.026, 0.008)
            parts.append(_capsule(top, foot, 0.012, 0.008, SEG))
    parts.append(_capsule((0.07, 0.0, 0.12), (0.095, 0.0, 0.155), 0.018, 0.015, SEG))  # neck
    parts.append(_ellipsoid((0.108, 0.0, 0.165), (0.030, 0.022, 0.022), 28))  # head
    parts.append(_capsule((0.125, 0.0, 0.160), (0.125 + 0.03, 0.0, 0.152), 0.011, 0.008, SEG))
    for sy in (-1.0, 1.0):  # ears: thin, upright
        parts.append(_capsule((0.100, sy * 0.013, 0.180), (0.094, sy * 0.020, 0.215),
                              0.005, 0.003, 12))
    parts.append(_capsule((-0.08, 0.0, 0.115), (-0.115, 0.0, 0.175), 0.006, 0.004, 12))
    return _union(parts)


def rabbit() -> m3.Manifold:
    """Sitting rabbit about 0.25 m to its ear tips: two long ears a few cm apart."""
    parts = [_ellipsoid((0.0, 0.0, 0.06), (0.06, 0.05, 0.06), BODY_SEG)]
    parts.append(_ellipsoid((0.045, 0.0, 0.125), (0.035, 0.03, 0.032), 32))  # head
    for sy in (-1.0, 1.0):
        parts.append(_capsule((0.04, sy * 0.014, 0.15), (0.03, sy * 0.032, 0.245),
                              0.009, 0.006, SEG))
        parts.append(_capsule((0.02, sy * 0.035, 0.01), (0.075, sy * 0.03, 0.008),
                              0.012, 0.010, SEG))  # hind feet
        parts.append(_capsule((0.045, sy * 0.02, 0.06), (0.06, sy * 0.022, 0.008),
                              0.008, 0.007, SEG))  # fore legs
    parts.append(m3.Manifold.sphere(0.016, SEG).translate((-0.062, 0.0, 0.045)))  # tail
    return _union(parts)


def hand() -> m3.Manifold:
    """Open hand standing on its wrist (palm facing -y), fingers spread, about 0.24 m."""
    parts = [_capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.06), 0.028, 0.030, BODY_SEG)]  # wrist
    parts[0] = parts[0].scale((1.0, 0.6, 1.0))
    parts.append(_ellipsoid((0.0, 0.0, 0.10), (0.045, 0.016, 0.05), BODY_SEG))  # palm
    # fingers: (base x, base z, tip direction angle from +z in the x-z plane, length)
    for bx, bz, ang, length, r in ((-0.033, 0.13, 18, 0.070, 0.0085),
                                   (-0.012, 0.145, 6, 0.085, 0.009),
                                   (0.011, 0.145, -5, 0.090, 0.009),
                                   (0.032, 0.135, -16, 0.080, 0.0085)):
        a = np.radians(ang)
        tip = (bx - np.sin(a) * length, 0.0, bz + np.cos(a) * length)
        parts.append(_capsule((bx, 0.0, bz - 0.01), tip, r, r * 0.8, SEG))
    # thumb, out to +x
    parts.append(_capsule((0.035, -0.004, 0.08), (0.085, -0.01, 0.12), 0.011, 0.008, SEG))
    return _union(parts)


def figure() -> m3.Manifold:
    """Standing figure 0.25 m tall: legs apart, arms held out from the body."""
    parts = []
    for sx in (-1.0, 1.0):
        parts.append(_capsule((sx * 0.018, 0.0, 0.115), (sx * 0.04, 0.0, 0.01),
                              0.013, 0.010, SEG))  # legs
        parts.append(_capsule((sx * 0.04, 0.0, 0.008), (sx * 0.04, -0.025, 0.008),
                              0.009, 0.008, SEG))  # feet
        parts.append(_capsule((sx * 0.026, 0.0, 0.19), (sx * 0.085, 0.0, 0.12),
                              0.009, 0.007, SEG))  # arms out and down
    parts.append(_ellipsoid((0.0, 0.0, 0.155), (0.035, 0.022, 0.05), BODY_SEG))  # torso
    parts.append(m3.Manifold.sphere(0.024, 28).translate((0.0, 0.0, 0.226)))  # head
    return _union(parts)


def torus_knot(p: int = 2, q: int = 3, R: float = 0.075, r: float = 0.035,
               tube: float = 0.014, n: int = 240, m: int = 14) -> m3.Manifold:
    """A (p, q) torus knot tube (tube radius ``tube``) swept along the curve, lying flat.

    The tube is a mesh built directly (rings of ``m`` points on a rotation-minimising frame
    along ``n`` curve samples, the frame's twist spread over the loop so it closes).
    """
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rad = R + r * np.cos(q * t)
    c = np.stack([rad * np.cos(p * t), rad * np.sin(p * t), r * np.sin(q * t)], 1)
    tan = np.roll(c, -1, 0) - np.roll(c, 1, 0)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    normals = np.empty_like(c)
    nrm = np.cross(tan[0], [0.0, 0.0, 1.0])
    nrm /= np.linalg.norm(nrm)
    for i in range(n):  # parallel transport
        nrm = nrm - tan[i] * np.dot(nrm, tan[i])
        nrm /= np.linalg.norm(nrm)
        normals[i] = nrm
    # close the frame: rotate by the residual twist, spread along the loop
    end = normals[-1] - tan[0] * np.dot(normals[-1], tan[0])
    end /= np.linalg.norm(end)
    twist = np.arctan2(np.dot(np.cross(end, normals[0]), tan[0]), np.dot(end, normals[0]))
    binormals = np.cross(tan, normals)
    ang = twist * np.arange(n) / n
    nn = normals * np.cos(ang)[:, None] + binormals * np.sin(ang)[:, None]
    bb = np.cross(tan, nn)
    phi = np.linspace(0, 2 * np.pi, m, endpoint=False)
    v = (c[:, None, :] + tube * (np.cos(phi)[None, :, None] * nn[:, None, :]
                                 + np.sin(phi)[None, :, None] * bb[:, None, :])).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = i * m + j
    b = ((i + 1) % n) * m + j
    cc = ((i + 1) % n) * m + (j + 1) % m
    d = i * m + (j + 1) % m
    f = np.concatenate([np.stack([a, b, cc], -1).reshape(-1, 3),
                        np.stack([a, cc, d], -1).reshape(-1, 3)])
    solid = m3.Manifold(m3.Mesh64(np.ascontiguousarray(v), np.ascontiguousarray(
        f.astype(np.uint64))))
    if solid.volume() < 0 or solid.status() != m3.Error.NoError:
        solid = m3.Manifold(m3.Mesh64(np.ascontiguousarray(v), np.ascontiguousarray(
            f[:, ::-1].astype(np.uint64))))
    return solid


# A capital A (mm, counter-clockwise) with its triangular counter as a hole (clockwise).
A_OUTLINE_MM = [(0, 0), (55, 0), (78, 70), (172, 70), (195, 0), (250, 0), (152, 250),
                (98, 250)]
A_HOLE_MM = [(125, 190), (156, 110), (94, 110)]


def letter_a() -> m3.Manifold:
    """Capital A 0.25 x 0.25 m, 0.03 m thick, lying on its back: a triangular through-hole."""
    outline = m3.CrossSection([np.asarray(A_OUTLINE_MM, float) * 1e-3,
                               np.asarray(A_HOLE_MM, float) * 1e-3], m3.FillRule.EvenOdd)
    return outline.extrude(0.03).refine_to_length(0.02)


OBJECTS = {
    "dog": (dog, "quadruped 0.25 m long: four legs with gaps, two thin ears, a tail"),
    "rabbit": (rabbit, "sitting rabbit 0.25 m to its two long ears"),
    "hand": (hand, "open hand on its wrist, 0.24 m, five spread fingers"),
    "figure": (figure, "standing figure 0.25 m, arms held out, legs apart"),
    "torus_knot": (torus_knot, "(2, 3) torus knot tube 0.25 m across, lying flat"),
    "letter_a": (letter_a, "extruded capital A 0.25 m, 0.03 m thick, lying flat: a hole"),
}
_ = (_polygon_mm, canonical)  # the library's other helpers, for new objects


def library_toml(meshes) -> str:
    lines = [
        "# Organic test objects, written by scenes/objects/organic/build_organic.py: do not",
        "# edit by hand, rebuild. Object frame as scenes/objects/library.toml.",
        "",
    ]
    for name, (_, description) in OBJECTS.items():
        mesh = meshes[name]
        size = mesh.bounds[1] - mesh.bounds[0]
        lines += [f"[objects.{name}]", f"file = {_toml_str(name + '.ply')}",
                  f"description = {_toml_str(description)}", 'symmetry = "none"',
                  "size = [" + ", ".join(f"{s:.4f}" for s in size) + "]",
                  f"faces = {len(mesh.faces)}", ""]
    return "\n".join(lines)


def build(out_dir: Path = OUT_DIR) -> dict:
    """Build, check and write every organic object; returns ``{name: trimesh}``."""
    import build_library

    build_library.MAX_FACES = MAX_FACES
    meshes = {}
    for name, (fn, _) in OBJECTS.items():
        mesh = to_trimesh(fn())
        check(name, mesh)
        meshes[name] = mesh
    return build_library.write_library(meshes, out_dir, library_toml(meshes))


def main(argv=None) -> int:
    import build_library

    return build_library.run_cli(build, __doc__.splitlines()[0], OUT_DIR, argv)


if __name__ == "__main__":
    raise SystemExit(main())
