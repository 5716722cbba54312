"""The rig: geometry of desk, cameras and lights, read from a TOML file.

A rig file (``scenes/rigs/*.toml``) is the single source of truth for geometry; the twin
builds its Mitsuba scene from it and the pipeline reads its nominal values (which
calibration later refines). Every field is validated on load and a bad one raises
:class:`~pwb.errors.ConfigError` naming the file, the field and the fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pwb import schema
from pwb.errors import ConfigError
from pwb.types import CameraModel


@dataclass(frozen=True)
class Desk:
    width: float
    depth: float
    z: float
    diff_trans: float
    transmittance: float
    backscatter: float

    @property
    def half_extent(self) -> tuple[float, float]:
        return self.width / 2, self.depth / 2

    def contains_xy(self, x: float, y: float, margin: float = 0.0) -> bool:
        hx, hy = self.half_extent
        return abs(x) <= hx - margin and abs(y) <= hy - margin


@dataclass(frozen=True)
class CameraSpec:
    """A camera as the rig file gives it (look-at form)."""

    name: str
    position: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_x_deg: float
    width: int
    height: int
    distortion: np.ndarray

    def model(self, dist: np.ndarray | None = None) -> CameraModel:
        """The exact pinhole :class:`CameraModel` of this camera (Mitsuba's perspective sensor).

        ``fx = fy = (W / 2) / tan(fov_x / 2)``, principal point at the film centre, which in
        the pixel-centre convention is ``((W - 1) / 2, (H - 1) / 2)``.
        """
        T = look_at_T_world_cam(self.position, self.target, self.up)
        f = (self.width / 2) / math.tan(math.radians(self.fov_x_deg) / 2)
        K = np.array([[f, 0, (self.width - 1) / 2], [0, f, (self.height - 1) / 2], [0, 0, 1.0]])
        d = self.distortion if dist is None else np.asarray(dist, float)
        return CameraModel(K, np.asarray(d, float).copy(), T, self.width, self.height, self.name)


@dataclass(frozen=True)
class SpotLight:
    position: np.ndarray
    target: np.ndarray
    cutoff_deg: float
    beam_width_deg: float
    intensity: float


@dataclass(frozen=True)
class CeilingLights:
    positions: np.ndarray  # (L, 3) metres
    intensity: float
    settle_s: float
    gesture_light: int

    @property
    def count(self) -> int:
        return len(self.positions)


@dataclass(frozen=True)
class SensorRealism:
    exposure: float
    read_noise: float
    shot_noise: float
    vignetting: float
    bit_depth: int
    distortion: np.ndarray


@dataclass(frozen=True)
class RenderSettings:
    spp: int
    reflection_spp: int
    reflection_bands: int
    fps: float


@dataclass(frozen=True)
class Rig:
    """Everything geometric about one workbench. Built by :func:`load_rig`."""

    name: str
    path: str
    desk: Desk
    under_camera: CameraSpec
    side_camera: CameraSpec
    side_light: SpotLight
    under_light_positions: np.ndarray  # (2, 3)
    under_light_intensity: float
    ceiling: CeilingLights
    sensor: SensorRealism
    render: RenderSettings

    def camera(self, name: str) -> CameraSpec:
        if name == "under":
            return self.under_camera
        if name == "side":
            return self.side_camera
        raise KeyError(f"no camera {name!r}; the rig has 'under' and 'side'")

    def with_resolution(self, width: int, height: int) -> Rig:
        """The same rig with the under-desk camera at another resolution (same field of view)."""
        from dataclasses import replace

        return replace(self, under_camera=replace(self.under_camera, width=width, height=height))


def parse_resolution(text: str | None) -> tuple[int, int] | None:
    """``"640x480"`` -> ``(640, 480)``; None for an empty value; ConfigError naming the fix."""
    if not text:
        return None
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ConfigError("--resolution", "value", f"{text!r} is not WxH",
                          "write e.g. --resolution 640x480") from None
    return w, h


def look_at_T_world_cam(position, target, up) -> np.ndarray:
    """(4, 4) camera pose in OpenCV axes from a look-at triple.

    z_cam points at the target, y_cam is ``-up`` projected orthogonal to it (image down),
    x_cam = y_cam x z_cam (image right). Equals Mitsuba's ``look_at`` with x and y negated.
    """
    p = np.asarray(position, float)
    z = np.asarray(target, float) - p
    z /= np.linalg.norm(z)
    up = np.asarray(up, float)
    left = np.cross(up, z)
    left /= np.linalg.norm(left)
    new_up = np.cross(z, left)
    T = np.eye(4)
    T[:3, 0] = -left
    T[:3, 1] = -new_up
    T[:3, 2] = z
    T[:3, 3] = p
    return T


class _Reader:
    """Typed access into a parsed TOML table with errors that name the field."""

    def __init__(self, data: dict, path: Path):
        self.data, self.path = data, path

    def table(self, name: str) -> dict:
        t = self.data.get(name)
        if not isinstance(t, dict):
            raise ConfigError(self.path, f"[{name}]", "table is missing",
                              f"add a [{name}] table; see scenes/rigs/reference.toml")
        return t

    def num(self, table: str, key: str, *, positive=False, nonneg=False, lo=None, hi=None,
            default=None) -> float:
        t = self.table(table)
        if key not in t:
            if default is not None:
                return float(default)
            raise ConfigError(self.path, f"[{table}].{key}", "is missing",
                              f"add `{key} = <number>` to [{table}]")
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(self.path, f"[{table}].{key}", f"must be a number, got {v!r}",
                              "write a plain number such as 1.0")
        if positive and v <= 0:
            raise ConfigError(self.path, f"[{table}].{key}", f"must be > 0, got {v}",
                              "use a positive value")
        if nonneg and v < 0:
            raise ConfigError(self.path, f"[{table}].{key}", f"must be >= 0, got {v}",
                              "use zero or a positive value")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ConfigError(self.path, f"[{table}].{key}", f"must lie in [{lo}, {hi}], got {v}",
                              f"choose a value between {lo} and {hi}")
        return float(v)

    def vec(self, table: str, key: str, n: int, default=None) -> np.ndarray:
        t = self.table(table)
        v = t.get(key, default)
        ok = isinstance(v, list) and len(v) == n and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        if not ok:
            raise ConfigError(self.path, f"[{table}].{key}",
                              f"must be a list of {n} numbers, got {v!r}",
                              f"write it as [{', '.join(['0.0'] * n)}]")
        return np.asarray(v, float)

    def points(self, table: str, key: str) -> np.ndarray:
        t = self.table(table)
        v = t.get(key)
        ok = isinstance(v, list) and len(v) > 0 and all(
            isinstance(p, list) and len(p) == 3 and all(isinstance(x, int | float) for x in p)
            for p in v)
        if not ok:
            raise ConfigError(self.path, f"[{table}].{key}",
                              f"must be a non-empty list of [x, y, z] points, got {v!r}",
                              "write it as [[x, y, z], ...] in metres")
        return np.asarray(v, float)


def _camera(r: _Reader, table: str, name: str) -> CameraSpec:
    res = r.vec(table, "resolution", 2)
    if np.any(res < 8) or np.any(res != np.round(res)):
        raise ConfigError(r.path, f"[{table}].resolution", f"must be two integers >= 8, got {res}",
                          "write it as [320, 240]")
    spec = CameraSpec(name, r.vec(table, "position", 3), r.vec(table, "target", 3),
                      r.vec(table, "up", 3), r.num(table, "fov_x", lo=1.0, hi=170.0),
                      int(res[0]), int(res[1]),
                      r.vec(table, "distortion", 5, default=[0.0] * 5))
    fwd = spec.target - spec.position
    if np.linalg.norm(fwd) < 1e-9 or np.linalg.norm(np.cross(fwd, spec.up)) < 1e-9:
        raise ConfigError(r.path, f"[{table}].up", "is parallel to the viewing direction "
                          "(or target equals position)", "choose an up vector across the view")
    return spec


def ring_positions(count: int, radius: float, height: float, start_deg: float) -> np.ndarray:
    """(count, 3) points evenly spaced on a horizontal ring centred over the desk."""
    a = np.radians(start_deg) + 2 * np.pi * np.arange(count) / count
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(count, height)], axis=1)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read_toml(path: Path, depth: int = 0) -> dict:
    """Parse a rig file, following ``extends = "other.toml"`` (relative to the file)."""
    data = schema.read_toml(path, kind="a rig file", example="scenes/rigs/reference.toml")
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(path, "extends", f"must be a file name, got {base!r}",
                          'write extends = "reference.toml"')
    if depth > 8:
        raise ConfigError(path, "extends", "chain is longer than 8 files (a cycle?)",
                          "point extends at a rig that does not extend this one")
    base_path = path.parent / str(base)
    if not base_path.is_file():
        raise ConfigError(path, "extends", f"base rig {base!r} not found (looked at {base_path})",
                          "give a path relative to this file, e.g. extends = \"reference.toml\"")
    return _merge(_read_toml(base_path, depth + 1), data)


def load_rig(path: str | Path) -> Rig:
    """Read and validate a rig file.

    A rig may start from another with ``extends = "reference.toml"`` and override only the
    tables and keys it names (a new light layout, another resolution).

    Raises
    ------
    ConfigError
        The file is missing, not TOML, or a field is absent or out of range.
    """
    path = Path(path)
    data = _read_toml(path)
    schema.check(data, schema.RIG, path)
    r = _Reader(data, path)
    desk = Desk(r.num("desk", "width", positive=True), r.num("desk", "depth", positive=True),
                r.num("desk", "z", default=0.0), r.num("desk", "diff_trans", lo=0.0, hi=2.0),
                r.num("desk", "transmittance", lo=0.0, hi=1.0),
                r.num("desk", "backscatter", lo=0.0, hi=1.0, default=0.03))
    under = _camera(r, "under_camera", "under")
    side = _camera(r, "side_camera", "side")
    if under.position[2] >= desk.z:
        raise ConfigError(path, "[under_camera].position", "must lie below the glass (z < desk.z)",
                          "put the camera under the desk, e.g. [0, 0, -1]")
    sl = SpotLight(r.vec("side_light", "position", 3), r.vec("side_light", "target", 3),
                   r.num("side_light", "cutoff_angle", lo=1.0, hi=89.0),
                   r.num("side_light", "beam_width", lo=0.5, hi=89.0),
                   r.num("side_light", "intensity", nonneg=True))
    ul_pos = r.points("under_lights", "positions")
    if np.any(ul_pos[:, 2] >= desk.z):
        raise ConfigError(path, "[under_lights].positions", "every illuminator must lie below "
                          "the glass", "give z < desk.z for each")
    c = r.table("ceiling_lights")
    if "positions" in c:
        cpos = r.points("ceiling_lights", "positions")
    else:
        count = r.num("ceiling_lights", "count", lo=1, hi=256)
        if count != int(count):
            raise ConfigError(path, "[ceiling_lights].count", f"must be an integer, got {count}",
                              "write a whole number such as 7")
        cpos = ring_positions(int(count), r.num("ceiling_lights", "radius", positive=True),
                              r.num("ceiling_lights", "height", positive=True),
                              r.num("ceiling_lights", "start_angle", default=-90.0))
    if np.any(cpos[:, 2] <= desk.z):
        raise ConfigError(path, "[ceiling_lights]", "every ceiling light must lie above the glass",
                          "give heights above desk.z")
    gl = r.num("ceiling_lights", "gesture_light", lo=0, hi=len(cpos) - 1, default=0)
    ceiling = CeilingLights(cpos, r.num("ceiling_lights", "intensity", positive=True),
                            r.num("ceiling_lights", "settle_s", nonneg=True, default=0.0), int(gl))
    sensor = SensorRealism(r.num("sensor", "exposure", positive=True),
                           r.num("sensor", "read_noise", nonneg=True),
                           r.num("sensor", "shot_noise", nonneg=True),
                           r.num("sensor", "vignetting", lo=0.0, hi=0.95),
                           int(r.num("sensor", "bit_depth", lo=1, hi=16)),
                           r.vec("sensor", "realism_distortion", 5, default=[0.0] * 5))
    render = RenderSettings(int(r.num("render", "spp", lo=1, hi=4096)),
                            int(r.num("render", "reflection_spp", lo=1, hi=4096)),
                            int(r.num("render", "reflection_bands", lo=2, hi=64)),
                            r.num("render", "fps", positive=True))
    return Rig(str(data.get("name", path.stem)), str(path), desk, under, side, sl, ul_pos,
               r.num("under_lights", "intensity", nonneg=True), ceiling, sensor, render)
