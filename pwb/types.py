"""Core value types shared by every stage: frames, camera models, light states.

Coordinate conventions, written down once
-----------------------------------------
- **World (desk) frame** ``*_world`` / ``*_desk``: metres, origin at the desk centre, x to the
  user's right, y away from the user, z up; the glass surface is the plane z = desk.z.
- **Camera frame** ``*_cam``: OpenCV convention, x right in the image, y down, z forward along
  the optical axis, metres.
- **Image** ``*_img``: pixels as ``(u, v)`` = (column, row) floats, OpenCV convention: the
  *centre* of the top-left pixel is (0, 0), so a film pixel ``[i, i+1)`` has centre ``i``.
  Arrays indexed ``image[row, col]`` keep ``(row, col)`` apart from ``(u, v)``.
- ``T_a_b`` is a (4, 4) rigid transform mapping points in frame b to frame a:
  ``p_a = T_a_b @ p_b``. So ``T_world_cam`` holds the camera pose in the world.
- Angles are radians in code; rig files use degrees for readability and are converted once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One image from one camera.

    Attributes
    ----------
    image : (H, W) float32
        Linear sensor value, 0 = black, 1 = full scale (clipped). Drivers convert their
        native integer formats to this.
    index : int
        Exposure counter of this camera, starting at 0. Consecutive reads give consecutive
        indices unless the reader fell behind a free-running camera: a jump is the number
        of frames dropped.
    timestamp : float
        Exposure time in seconds on the backend's clock (monotonic, increasing).
    camera : str
        Which camera took it: ``"under"`` or ``"side"``.
    """

    image: np.ndarray
    index: int
    timestamp: float
    camera: str

    @property
    def shape(self) -> tuple[int, int]:
        return self.image.shape  # type: ignore[return-value]


@dataclass(frozen=True)
class LightState:
    """Which IR lights are on.

    Attributes
    ----------
    ceiling : tuple of int
        Indices of the ceiling lights that are on (the pipeline switches one at a time).
    under : bool
        Under-desk illuminators on.
    side : bool
        Side camera's spotlight on.
    """

    ceiling: tuple[int, ...] = ()
    under: bool = False
    side: bool = False

    def to_dict(self) -> dict:
        return {"ceiling": list(self.ceiling), "under": self.under, "side": self.side}

    @classmethod
    def from_dict(cls, d: dict) -> LightState:
        return cls(tuple(int(k) for k in d.get("ceiling", ())), bool(d.get("under", False)),
                   bool(d.get("side", False)))


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with OpenCV lens distortion.

    Projection (OpenCV): ``p_cam = T_cam_world @ p_world``, ``x = X/Z, y = Y/Z``, distort
    ``(x, y)`` with ``dist = (k1, k2, p1, p2, k3)``, then ``u = fx*x + cx, v = fy*y + cy``.

    Attributes
    ----------
    K : (3, 3) float64
        Intrinsics in pixels (pixel-centre convention, see module header).
    dist : (5,) float64
        OpenCV distortion ``k1 k2 p1 p2 k3``.
    T_world_cam : (4, 4) float64
        Camera pose in the world frame (OpenCV camera axes).
    width, height : int
        Image size in pixels.
    """

    K: np.ndarray
    dist: np.ndarray
    T_world_cam: np.ndarray
    width: int
    height: int
    name: str = "camera"

    @property
    def T_cam_world(self) -> np.ndarray:
        """(4, 4) inverse of ``T_world_cam``."""
        R = self.T_world_cam[:3, :3]
        t = self.T_world_cam[:3, 3]
        T = np.eye(4)
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ t
        return T

    @property
    def center_world(self) -> np.ndarray:
        """(3,) camera centre in world metres."""
        return self.T_world_cam[:3, 3].copy()

    def project(self, pts_world: np.ndarray, *, distort: bool = True) -> np.ndarray:
        """Project world points to pixels.

        Parameters
        ----------
        pts_world : (N, 3) float
            Points in world metres; they must lie in front of the camera (Z > 0).

        Returns
        -------
        pts_img : (N, 2) float64
            ``(u, v)`` pixels.
        """
        pts_world = np.asarray(pts_world, dtype=np.float64).reshape(-1, 3)
        T = self.T_cam_world
        pts_cam = pts_world @ T[:3, :3].T + T[:3, 3]
        x = pts_cam[:, 0] / pts_cam[:, 2]
        y = pts_cam[:, 1] / pts_cam[:, 2]
        if distort and np.any(self.dist):
            x, y = distort_normalized(x, y, self.dist)
        u = self.K[0, 0] * x + self.K[0, 1] * y + self.K[0, 2]
        v = self.K[1, 1] * y + self.K[1, 2]
        return np.stack([u, v], axis=1)

    def rays(self, pts_img: np.ndarray, *, undistort: bool = True) -> np.ndarray:
        """Unit ray directions in the world for pixels.

        Parameters
        ----------
        pts_img : (N, 2) float
            ``(u, v)`` pixels.

        Returns
        -------
        dirs_world : (N, 3) float64
            Unit vectors from ``center_world`` through each pixel.
        """
        pts_img = np.asarray(pts_img, dtype=np.float64).reshape(-1, 2)
        y = (pts_img[:, 1] - self.K[1, 2]) / self.K[1, 1]
        x = (pts_img[:, 0] - self.K[0, 2] - self.K[0, 1] * y) / self.K[0, 0]
        if undistort and np.any(self.dist):
            x, y = undistort_normalized(x, y, self.dist)
        d_cam = np.stack([x, y, np.ones_like(x)], axis=1)
        d_world = d_cam @ self.T_world_cam[:3, :3].T
        return d_world / np.linalg.norm(d_world, axis=1, keepdims=True)

    def unproject_to_plane(self, pts_img: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Intersect pixel rays with the horizontal plane ``Z_world = z``.

        Returns
        -------
        pts_world : (N, 3) float64
        """
        d = self.rays(pts_img)
        c = self.center_world
        s = (z - c[2]) / d[:, 2]
        return c + d * s[:, None]

    def to_dict(self) -> dict:
        return {"name": self.name, "K": self.K.tolist(), "dist": self.dist.tolist(),
                "T_world_cam": self.T_world_cam.tolist(), "width": self.width,
                "height": self.height}

    @classmethod
    def from_dict(cls, d: dict) -> CameraModel:
        return cls(np.asarray(d["K"], float), np.asarray(d["dist"], float),
                   np.asarray(d["T_world_cam"], float), int(d["width"]), int(d["height"]),
                   d.get("name", "camera"))


def distort_normalized(x: np.ndarray, y: np.ndarray, dist: np.ndarray):
    """Apply OpenCV's radial-tangential model to normalised coordinates (x, y)."""
    k1, k2, p1, p2, k3 = (list(dist) + [0.0] * 5)[:5]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


def undistort_normalized(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray, iters: int = 20):
    """Invert :func:`distort_normalized` by fixed-point iteration (as OpenCV does)."""
    x, y = xd.copy(), yd.copy()
    for _ in range(iters):
        xx, yy = distort_normalized(x, y, dist)
        x = x - (xx - xd)
        y = y - (yy - yd)
    return x, y


@dataclass(frozen=True)
class Pose:
    """A rigid placement of an object: ``p_world = R @ p_obj + t``.

    Attributes
    ----------
    t : (3,) float
        Translation in metres.
    R : (3, 3) float
        Rotation matrix.
    """

    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))

    @classmethod
    def from_xy_yaw(cls, x: float, y: float, yaw: float, z: float = 0.0) -> Pose:
        """Pose on the desk: position (m) and rotation ``yaw`` (rad) about +z."""
        c, s = np.cos(yaw), np.sin(yaw)
        return cls(np.array([x, y, z], float), np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]))

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform."""
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T

    def apply(self, pts: np.ndarray) -> np.ndarray:
        """(N, 3) object points to world."""
        return np.asarray(pts, float) @ self.R.T + self.t
