"""Export of a reconstructed hull: PLY, OBJ, STL and glTF through trimesh, plus a JSON report.

Stage: reconstruction output. Faces are coloured by their normal as in the paper (the unit
normal as an RGB vector, ``rgb = 255 (n + 1) / 2``). Colours travel as face colours in PLY,
as per-vertex colours of an unshared copy in OBJ and glTF (every face its own three
vertices, so a face keeps one colour); STL has no colour. Beside the meshes a JSON file
records the lights used, the image resolution, the timings and whatever else the caller
adds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pwb.errors import ConfigError
from pwb.recording import atomic_write_bytes

FORMATS = {"ply": "ply", "obj": "obj", "stl": "stl", "gltf": "glb", "glb": "glb"}


def normal_colours(mesh) -> np.ndarray:
    """(F, 4) uint8 RGBA face colours from the face normals."""
    n = np.asarray(mesh.face_normals, float)
    rgb = np.clip(np.round((n + 1.0) * 0.5 * 255), 0, 255).astype(np.uint8)
    return np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)


def coloured(mesh):
    """A copy of ``mesh`` with face colours by normal."""
    m = mesh.copy()
    m.visual.face_colors = normal_colours(mesh)
    return m


def _unshared(mesh):
    """Every face with its own vertices, vertex colours = its face colour."""
    import trimesh

    cols = normal_colours(mesh)
    v = np.asarray(mesh.vertices)[np.asarray(mesh.faces).ravel()]
    f = np.arange(len(v)).reshape(-1, 3)
    return trimesh.Trimesh(v, f, vertex_colors=np.repeat(cols, 3, axis=0), process=False)


def export_mesh(mesh, out_dir: str | Path, *, stem: str = "hull",
                formats: tuple[str, ...] = ("ply", "obj", "stl", "gltf"),
                report: dict | None = None) -> dict[str, Path]:
    """Write the hull in each format and a JSON report beside it.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        World metres.
    out_dir : str or Path
        Created if missing.
    formats : tuple of str
        Any of ``ply``, ``obj``, ``stl``, ``gltf`` (written as binary ``.glb``).
    report : dict, optional
        JSON-ready facts (lights used, resolution, timings, errors, ...).

    Returns
    -------
    paths : dict of str to Path
        Format -> file written; ``"json"`` for the report.
    """
    for fmt in formats:  # all checked before anything is written
        if fmt not in FORMATS:
            raise ConfigError("--formats", fmt, "is not a mesh format pwb writes",
                              f"choose from {', '.join(sorted(FORMATS))}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for fmt in formats:
        ext = FORMATS[fmt]
        path = out / f"{stem}.{ext}"
        m = coloured(mesh) if fmt in ("ply", "stl") else _unshared(mesh)
        data = m.export(file_type=ext)
        atomic_write_bytes(path, data if isinstance(data, bytes) else data.encode())
        paths[fmt] = path
    rep = {"mesh": {k: p.name for k, p in paths.items()},
           "faces": int(len(mesh.faces)), "vertices": int(len(mesh.vertices)),
           "watertight": bool(mesh.is_watertight), "volume_m3": float(mesh.volume),
           "bounds_m": np.asarray(mesh.bounds).tolist(), **(report or {})}
    jpath = out / f"{stem}.json"
    atomic_write_bytes(jpath, (json.dumps(rep, indent=2) + "\n").encode())
    paths["json"] = jpath
    return paths
