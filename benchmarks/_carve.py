"""The reconstruction's peer: voxel carving from the same shadow frames, camera and lights.

What a user without pwb would write with well-kept libraries: a regular voxel grid over
the working volume, each voxel centre projected from every light onto the desk
(central projection), the desk point into the calibrated under-desk camera
(``CameraModel.project``, lens distortion included) and looked up in that light's
silhouette (the nearest pixel of the shadow mask: normalised frame below the shadow level,
from the same normalisation as pwb's, ``normalise_shadow``); a voxel stays if every view
sees it in shadow. The surface is scikit-image's marching cubes at level 0.5 over the
occupancy grid (padded so that it closes), in world metres.

Working volume: the bounding box on the desk of the intersection of the views' shadow
regions (what every silhouette allows), grown by two voxels, from the desk up to
``Z_MAX_M``. The carve walks it slice by slice (memory stays flat) and projects only the
voxels every earlier view kept.
"""

from __future__ import annotations

import numpy as np

#: Top of the working volume (m): above every test object (the tallest is 0.3 m).
Z_MAX_M = 0.35


def working_box(regions) -> tuple[np.ndarray, np.ndarray]:
    """``(lo_xy, hi_xy)`` of the intersection of the shadow regions (world metres)."""
    import shapely

    inter = shapely.intersection_all(list(regions))
    x0, y0, x1, y1 = inter.bounds
    return np.array([x0, y0]), np.array([x1, y1])


def carve(masks: dict[int, np.ndarray], model, lights: np.ndarray, lo_xy, hi_xy,
          voxel_m: float, z_max: float = Z_MAX_M):
    """Occupancy of the voxels whose centres every light's silhouette holds.

    Parameters
    ----------
    masks : dict of int to (H, W) bool
        Shadow mask per light.
    model : CameraModel
        The calibrated under-desk camera.
    lights : (L, 3) float
        Calibrated light positions.
    voxel_m : float

    Returns
    -------
    occ : (nz, ny, nx) bool
    origin : (3,) float
        World position of voxel ``[0, 0, 0]``'s centre.
    """
    lo = np.asarray(lo_xy, float) - 2 * voxel_m
    hi = np.asarray(hi_xy, float) + 2 * voxel_m
    xs = np.arange(lo[0], hi[0] + voxel_m / 2, voxel_m)
    ys = np.arange(lo[1], hi[1] + voxel_m / 2, voxel_m)
    zs = np.arange(voxel_m / 2, z_max, voxel_m)
    X, Y = np.meshgrid(xs, ys)
    X, Y = X.ravel(), Y.ravel()
    occ = np.zeros((len(zs), len(ys), len(xs)), bool)
    H, W = next(iter(masks.values())).shape
    for iz, z in enumerate(zs):
        keep = np.ones(len(X), bool)
        idx = np.arange(len(X))
        for k, mask in masks.items():
            L = lights[k]
            s = L[2] / (L[2] - z)
            px = L[0] + (X[idx] - L[0]) * s
            py = L[1] + (Y[idx] - L[1]) * s
            uv = model.project(np.column_stack([px, py, np.zeros(len(idx))]))
            u = np.rint(uv[:, 0]).astype(np.intp)
            v = np.rint(uv[:, 1]).astype(np.intp)
            ok = (u >= 0) & (u < W) & (v >= 0) & (v < H)
            ok[ok] = mask[v[ok], u[ok]]
            idx = idx[ok]
            if len(idx) == 0:
                break
        keep[:] = False
        keep[idx] = True
        occ[iz] = keep.reshape(len(ys), len(xs))
        if not keep.any() and iz > 0 and not occ[iz - 1].any():
            break
    return occ, np.array([xs[0], ys[0], zs[0]])


def carve_mesh(frames: dict[int, np.ndarray], model, lights: np.ndarray, regions,
               voxel_m: float, shadow_level: float = 0.5):
    """Voxel carving and marching cubes: the peer's mesh (trimesh, world metres)."""
    import trimesh
    from skimage.measure import marching_cubes

    from pwb.reconstruction.shadow_ratio import normalise_shadow

    masks = {k: normalise_shadow(img) < shadow_level for k, img in frames.items()}
    lo, hi = working_box(regions)
    occ, origin = carve(masks, model, np.asarray(lights, float), lo, hi, voxel_m)
    # pad below with the desk's own slice (a voxel layer under z = 0 is the object's
    # base continued: the mesh then closes at the desk), elsewhere with empty space
    pad = np.zeros(tuple(n + 2 for n in occ.shape), np.float32)
    pad[1:-1, 1:-1, 1:-1] = occ
    verts, faces, _, _ = marching_cubes(pad, 0.5, spacing=(voxel_m,) * 3)
    # (z, y, x) voxel index space -> world (x, y, z); the padding moved it by one voxel
    v = verts[:, ::-1] - voxel_m + origin
    v[:, 2] = np.maximum(v[:, 2], 0.0)
    return trimesh.Trimesh(v, faces, process=True), int(occ.sum())
