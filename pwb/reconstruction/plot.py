"""A picture of one reconstruction: the shadows it came from and the hull it gave.

Stage: reconstruction output, for people. The top row shows each light's shadow frame as
the under-desk camera delivered it, with the shadow polygon the pipeline extracted drawn
back into the image (desk polygon -> camera model -> pixels): where the outline hugs the
shadow, the imaging stage did its job. The bottom row shows the hull with its faces
coloured by their normal (as the paper's figures and :mod:`pwb.reconstruction.export` do),
beside the true mesh when there is one (the twin). Drawn on matplotlib's Agg canvas, never
through pyplot's global state; the PNG is written atomically.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from pwb.reconstruction.polygons import ShadowPolygon, region_rings
from pwb.recording import atomic_write_bytes
from pwb.types import CameraModel

DPI = 100


def _rings_img(view: ShadowPolygon, model: CameraModel, desk_z: float) -> list[np.ndarray]:
    """The view's polygon borders (outer and holes) as closed (N + 1, 2) pixel rings."""
    out = []
    for ext, holes in region_rings(view.region_desk):
        for ring in (ext, *holes):
            pts = np.column_stack([ring, np.full(len(ring), desk_z)])
            uv = model.project(pts)
            out.append(np.vstack([uv, uv[:1]]))
    return out


ELEV_DEG, AZIM_DEG = 22.0, -60.0
_LIGHT_DIR = np.array([-0.4, -0.6, 0.7]) / np.linalg.norm([-0.4, -0.6, 0.7])


def _eye_dir() -> np.ndarray:
    """(3,) unit vector from the scene towards matplotlib's camera at the view angles."""
    e, a = np.radians(ELEV_DEG), np.radians(AZIM_DEG)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def grey_shading(mesh) -> np.ndarray:
    """(F, 4) float RGBA: Lambertian grey under a fixed light, so that faces read apart."""
    lam = np.clip(np.asarray(mesh.face_normals) @ _LIGHT_DIR, 0.0, 1.0)
    g = 0.35 + 0.55 * lam
    return np.column_stack([g, g, g, np.ones_like(g)])


def _draw_mesh(ax, mesh, colours: np.ndarray, lim: tuple[np.ndarray, float]) -> None:
    """Faces facing the camera only: matplotlib sorts polygons by depth, not pixels, so
    culling the back faces is what keeps a far face from being painted over a near one."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    front = np.asarray(mesh.face_normals) @ _eye_dir() > 0
    tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[front]]
    ax.add_collection3d(Poly3DCollection(tris, facecolors=colours[front],
                                         edgecolors=(0, 0, 0, 0.15), linewidths=0.2))
    centre, half = lim
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=ELEV_DEG, azim=AZIM_DEG)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)


def plot_reconstruction(frames: dict[int, np.ndarray], views: list[ShadowPolygon],
                        model: CameraModel, hull, out_png: str | os.PathLike, *,
                        truth=None, desk_z: float = 0.0, title: str = "") -> Path:
    """Draw the shadows (with their polygons) and the hull into a PNG.

    Parameters
    ----------
    frames : dict of int to (H, W) float
        Each light's shadow frame, 0..1, as captured.
    views : list of ShadowPolygon
        The polygons extracted from them (dropped views are drawn in red, with why).
    model : CameraModel
        The under-desk camera the polygons were mapped through.
    hull : trimesh.Trimesh
        The reconstruction, world metres.
    out_png : path
        Where to write; parent folders are created.
    truth : trimesh.Trimesh, optional
        The true mesh in the same frame (grey, beside the hull).
    title : str
        A line over the figure (the object, its errors).

    Returns
    -------
    Path
        ``out_png``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from pwb.reconstruction.export import normal_colours

    by_light = {v.light: v for v in views}
    lights = sorted(frames)
    n = max(len(lights), 1)
    fig = Figure(figsize=(max(2.0 * n, 8.0), 6.2), dpi=DPI)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, n, height_ratios=(1, 2.3), hspace=0.12, wspace=0.05,
                            left=0.02, right=0.98, top=0.9 if title else 0.95, bottom=0.03)
    for i, k in enumerate(lights):
        ax = fig.add_subplot(grid[0, i])
        ax.imshow(np.asarray(frames[k]), cmap="gray", vmin=0.0, vmax=1.0)
        v = by_light.get(k)
        colour, label = "#00c0ff", f"light {k}"
        if v is not None and not v.usable:
            colour, label = "#ff3030", f"light {k}: {', '.join(v.flags)}"
        if v is not None:
            for ring in _rings_img(v, model, desk_z):
                ax.plot(ring[:, 0], ring[:, 1], color=colour, lw=0.8)
        ax.set_title(label, fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    meshes = [("true mesh", truth)] if truth is not None else []
    meshes.append((f"hull: {len(hull.faces)} faces, faces coloured by normal", hull))
    both = np.vstack([np.asarray(m.vertices) for _, m in meshes])
    lo, hi = both.min(axis=0), both.max(axis=0)
    lim = (0.5 * (lo + hi), 0.55 * float((hi - lo).max()))
    bottom = grid[1, :].subgridspec(1, len(meshes), wspace=0.05)
    for j, (label, mesh) in enumerate(meshes):
        ax = fig.add_subplot(bottom[0, j], projection="3d")
        colours = normal_colours(mesh) / 255.0 if mesh is hull else grey_shading(mesh)
        _draw_mesh(ax, mesh, colours, lim)
        ax.set_title(label, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out, buf.getvalue())
    return out
