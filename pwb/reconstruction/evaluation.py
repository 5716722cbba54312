"""Reconstruction error by the Metro method: sampled surface distances between two meshes.

Stage: evaluation (benchmarks, ``pwb evaluate``). As Metro (Cignoni et al.) does, each
surface is sampled uniformly by area and every sample's distance to the *other surface*
(the exact closest point on its triangles, not a sample) is measured, in both directions.
The symmetric figures are: **maximum** (the Hausdorff distance), **mean** and **RMS** over
the samples of both directions pooled (equal counts each way). Candidate triangles for each
query come from a k-d tree over dense samples of the target; the distance is then exact
point-to-triangle distance (Ericson, *Real-Time Collision Detection* 5.1.5).

The paper aligns before measuring: centres of mass and principal axes (:func:`align_principal`).
A cross-check against MeshLab's Hausdorff filter (:func:`pymeshlab_hausdorff`) is provided.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pwb.errors import ConfigError

log = logging.getLogger(__name__)
#: Most samples per direction ``metro`` takes (memory: about 1 kB a sample with the tree).
MAX_SAMPLES = 5_000_000
#: A triangle with less area than this (m^2) is degenerate: no sample can fall on it.
DEGENERATE_AREA_M2 = 1e-14
MESH_SUFFIXES = (".ply", ".obj", ".stl", ".glb", ".gltf", ".off")


def load_mesh(path: str | Path, *, require_closed: bool = True):
    """Read and check a mesh for evaluation: a ``trimesh.Trimesh`` or a ConfigError.

    Checked: the file exists and parses as a triangle mesh (a text, empty, truncated or
    garbage file is refused, whatever trimesh raises); vertices finite; face indices inside
    the vertex list; degenerate (zero-area) triangles dropped with a warning, none left
    refused; with ``require_closed`` the surface must be closed (watertight), as a
    reconstructed solid is: an open or one-triangle mesh would be scored as if valid.
    """
    import trimesh

    path = Path(path)
    fix = "export a closed triangle mesh (PLY, OBJ, STL, glTF) of the object"
    if not path.is_file():
        raise ConfigError(path, "<file>", "does not exist", "give a mesh file path")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ConfigError(path, "<file>", f"has suffix {path.suffix!r}, not a mesh format",
                          f"give one of {', '.join(MESH_SUFFIXES)}")
    try:
        m = trimesh.load(path, force="mesh", process=False)
        v = np.asarray(getattr(m, "vertices", np.zeros((0, 3))), dtype=float)
        f = np.asarray(getattr(m, "faces", np.zeros((0, 3))))
    except Exception as e:  # trimesh raises anything for a bad file (ValueError, KeyError ...)
        raise ConfigError(path, "<mesh>", f"cannot be read as a mesh ({type(e).__name__}: "
                          f"{str(e)[:100]})", fix) from None
    if f.size == 0 or f.ndim != 2 or f.shape[1] != 3:
        raise ConfigError(path, "<mesh>", "has no triangles", fix)
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        raise ConfigError(path, "vertices", "has NaN or infinite coordinates", fix)
    if f.dtype.kind not in "iu" or f.min() < 0 or f.max() >= len(v):
        raise ConfigError(path, "faces", f"index vertices outside 0..{len(v) - 1} "
                          f"(found {f.min()}..{f.max()})", fix)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                axis=1)
    good = area > DEGENERATE_AREA_M2
    if not good.any():
        raise ConfigError(path, "faces", f"all {len(f)} triangles are degenerate (no area)", fix)
    if not good.all():
        log.warning("%s: dropped %d degenerate triangles of %d", path, int((~good).sum()),
                    len(f))
    mesh = trimesh.Trimesh(v, f[good], process=True)
    if require_closed and not mesh.is_watertight:
        raise ConfigError(path, "<mesh>", f"is not closed ({len(mesh.faces)} triangles with "
                          "open edges)", "give the closed surface of a solid, or pass "
                          "--allow-open to measure an open surface anyway")
    return mesh


def closest_points_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                                ) -> np.ndarray:
    """Closest point of triangle ``(a, b, c)`` to ``p``, row by row.

    Parameters
    ----------
    p, a, b, c : (N, 3) float

    Returns
    -------
    q : (N, 3) float64
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # degenerate triangles: see below
        return _closest_points(p, a, b, c)


def _closest_points(p, a, b, c):
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
    q = a + ab * v[:, None] + ac * w[:, None]  # interior (overwritten below where outside)
    done = np.zeros(len(p), bool)

    def put(mask, val):
        nonlocal done
        m = mask & ~done
        q[m] = val[m]
        done |= m

    put((d1 <= 0) & (d2 <= 0), a)
    put((d3 >= 0) & (d4 <= d3), b)
    put((d6 >= 0) & (d5 <= d6), c)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[:, None])
    put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[:, None])
    put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + (c - b) * t_bc[:, None])
    bad = ~np.isfinite(q).all(axis=1)  # degenerate triangles: nearest vertex
    if bad.any():
        dv = np.stack([np.linalg.norm(p[bad] - x[bad], axis=1) for x in (a, b, c)], axis=1)
        q[bad] = np.stack([a[bad], b[bad], c[bad]], axis=1)[np.arange(bad.sum()),
                                                            dv.argmin(axis=1)]
    return q


class SurfaceDistance:
    """Exact distances from points to one triangle mesh's surface.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    k : int
        Candidate triangles per query (from the k nearest of dense surface samples).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, k: int = 8,
                 n_index: int = 200_000, seed: int = 0):
        from scipy.spatial import cKDTree

        self.v = np.asarray(vertices, float)
        self.f = np.asarray(faces, np.int64)
        pts, fid = sample_surface(self.v, self.f, n_index, seed=seed)
        # triangle centroids too, so that every face (even a sliver) is a candidate
        cen = self.v[self.f].mean(axis=1)
        self._pts = np.concatenate([pts, cen])
        self._fid = np.concatenate([fid, np.arange(len(self.f))])
        self._tree = cKDTree(self._pts)
        self.k = k
        # each face's edge neighbours (-1 padded): a query beside an edge, where one face's
        # samples crowd out the other's, still gets the face across the edge
        import trimesh

        adj = trimesh.Trimesh(self.v, self.f, process=False).face_adjacency
        nb = np.full((len(self.f), 3), -1, np.int64)
        fill = np.zeros(len(self.f), np.int64)
        for f0, f1 in np.asarray(adj):
            if fill[f0] < 3:
                nb[f0, fill[f0]] = f1
                fill[f0] += 1
            if fill[f1] < 3:
                nb[f1, fill[f1]] = f0
                fill[f1] += 1
        self._nb = nb

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        """(N,) distances (m) of ``pts`` (N, 3) to the surface."""
        pts = np.asarray(pts, float)
        _, idx = self._tree.query(pts, k=self.k)
        near = self._fid[idx]
        cand = np.concatenate([near, self._nb[near].reshape(len(pts), -1)], axis=1)
        cand = np.sort(cand, axis=1)
        cand[:, 1:][cand[:, 1:] == cand[:, :-1]] = -1  # each face once per query
        rows, cols = np.nonzero(cand >= 0)  # row-major: rows sorted
        fj = cand[rows, cols]
        tri = self.v[self.f]
        d = np.empty(len(rows))
        for lo in range(0, len(rows), 1_000_000):  # bounded memory
            r, f = rows[lo:lo + 1_000_000], fj[lo:lo + 1_000_000]
            q = closest_points_on_triangles(pts[r], tri[f, 0], tri[f, 1], tri[f, 2])
            d[lo:lo + 1_000_000] = np.linalg.norm(pts[r] - q, axis=1)
        starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
        best = np.minimum.reduceat(d, starts)
        return best


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, *, seed: int = 0):
    """Uniform samples by area: ``(n, 3)`` points and ``(n,)`` face indices."""
    v = np.asarray(vertices, float)
    tri = v[np.asarray(faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    fid = rng.choice(len(tri), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    u, w = 1 - s, s * (1 - r2)
    x = s * r2
    t = tri[fid]
    return t[:, 0] * u[:, None] + t[:, 1] * w[:, None] + t[:, 2] * x[:, None], fid


@dataclass(frozen=True)
class MetroResult:
    """Symmetric surface distances (m) and the same in % of the object's diameter."""

    max_m: float
    mean_m: float
    rms_m: float
    max_pct: float
    mean_pct: float
    rms_pct: float
    diameter_m: float
    forward_mean_m: float  # reconstruction -> truth
    backward_mean_m: float  # truth -> reconstruction
    samples: int

    def to_dict(self) -> dict:
        return asdict(self)


def metro(rec, truth, *, diameter_m: float, samples: int = 100_000, seed: int = 0
          ) -> MetroResult:
    """Metro distances between two trimesh meshes (``samples`` per direction).

    Parameters
    ----------
    rec, truth : trimesh.Trimesh
        Same frame, metres.
    diameter_m : float
        The object's diameter (largest horizontal extent) for the percentages.
    """
    if not (isinstance(samples, int | np.integer) and 1 <= samples <= MAX_SAMPLES):
        raise ValueError(f"samples must be a whole number in 1..{MAX_SAMPLES}, got {samples!r}")
    if not (np.isfinite(diameter_m) and diameter_m > 0):
        raise ValueError(f"diameter_m must be a positive number, got {diameter_m!r}")
    pa, _ = sample_surface(rec.vertices, rec.faces, samples, seed=seed)
    pb, _ = sample_surface(truth.vertices, truth.faces, samples, seed=seed + 1)
    d_ab = SurfaceDistance(truth.vertices, truth.faces, seed=seed + 2)(pa)
    d_ba = SurfaceDistance(rec.vertices, rec.faces, seed=seed + 3)(pb)
    d = np.concatenate([d_ab, d_ba])
    mx, mean, rms = float(d.max()), float(d.mean()), float(np.sqrt(np.mean(d ** 2)))
    k = 100.0 / diameter_m
    return MetroResult(mx, mean, rms, mx * k, mean * k, rms * k, float(diameter_m),
                       float(d_ab.mean()), float(d_ba.mean()), int(samples))


def horizontal_diameter(mesh) -> float:
    """Largest horizontal extent (m): the greatest distance between two points of the mesh
    projected on the desk (its footprint's maximum Feret diameter; the diagonal of a square
    pyramid's base, the base diameter of a cone). Invariant to the pose's yaw."""
    from scipy.spatial import ConvexHull

    xy = np.asarray(mesh.vertices, float)[:, :2]
    h = xy[ConvexHull(xy).vertices]
    d = np.linalg.norm(h[:, None] - h[None], axis=2)
    return float(d.max())


def _principal_frame(mesh):
    com = np.asarray(mesh.center_mass, float)
    evals, evecs = np.linalg.eigh(np.asarray(mesh.moment_inertia, float))
    return com, evals, evecs


def align_principal(rec, truth, *, degenerate_rel: float = 0.05):
    """The paper's alignment: centres of mass, then principal axes, of ``rec`` onto ``truth``.

    The sign of each axis is chosen so that the rotation is the one nearest the identity
    (the reconstruction is already near the object). Axes whose inertia moments are within
    ``degenerate_rel`` of each other (a cone's or a square pyramid's horizontal axes) are
    undefined; there only the distinct axis is aligned (the smallest rotation doing so).

    Returns
    -------
    aligned : trimesh.Trimesh
        A transformed copy of ``rec``.
    T : (4, 4) float
        The transform applied.
    """
    c_r, e_r, V_r = _principal_frame(rec)
    c_t, e_t, V_t = _principal_frame(truth)
    scale = max(abs(e_t).max(), 1e-30)
    gaps = np.abs(np.diff(e_t)) / scale
    if np.all(gaps < degenerate_rel):  # isotropic: translation only
        R = np.eye(3)
    elif np.any(gaps < degenerate_rel):
        i = 2 if gaps[0] < degenerate_rel else 0  # the distinct axis
        a, b = V_r[:, i], V_t[:, i]
        if a @ b < 0:
            a = -a
        R = _rotation_between(a, b)
    else:
        best, R = -np.inf, np.eye(3)
        for sx in (1, -1):
            for sy in (1, -1):
                S = np.diag([sx, sy, sx * sy * np.linalg.det(V_t) * np.linalg.det(V_r)])
                cand = V_t @ S @ V_r.T
                if np.trace(cand) > best:
                    best, R = np.trace(cand), cand
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = c_t - R @ c_r
    out = rec.copy()
    out.apply_transform(T)
    return out, T


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def pymeshlab_hausdorff(rec, truth, *, samples: int = 100_000) -> dict:
    """MeshLab's Hausdorff filter both ways (vertices, edges and faces sampled), pooled.

    Returns
    -------
    dict with ``max_m``, ``mean_m``, ``rms_m`` (pooled as in :func:`metro`), and per
    direction ``forward`` / ``backward``.
    """
    try:
        import pymeshlab
    except ImportError as e:  # pragma: no cover - pinned dependency
        from pwb.errors import PwbError

        raise PwbError("the MeshLab cross-check needs pymeshlab: pip install pymeshlab") from e
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(rec.vertices, float), np.asarray(rec.faces, np.int32)))
    ms.add_mesh(pymeshlab.Mesh(np.asarray(truth.vertices, float),
                               np.asarray(truth.faces, np.int32)))
    out = {}
    for name, (a, b) in {"forward": (0, 1), "backward": (1, 0)}.items():
        r = ms.get_hausdorff_distance(sampledmesh=a, targetmesh=b, samplevert=True,
                                      sampleedge=True, sampleface=True, samplenum=samples,
                                      maxdist=pymeshlab.PercentageValue(100))
        out[name] = {"max_m": float(r["max"]), "mean_m": float(r["mean"]),
                     "rms_m": float(r["RMS"]), "n": int(r["n_samples"])}
    f, b = out["forward"], out["backward"]
    wf, wb = f["n"], b["n"]
    out["max_m"] = max(f["max_m"], b["max_m"])
    out["mean_m"] = (f["mean_m"] * wf + b["mean_m"] * wb) / (wf + wb)
    out["rms_m"] = float(np.sqrt((f["rms_m"] ** 2 * wf + b["rms_m"] ** 2 * wb) / (wf + wb)))
    return out
