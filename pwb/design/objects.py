"""The designer's object set and the poses it is evaluated in.

Stage: design, inputs. The meshes are the library's (``scenes/objects/library.toml``, read
here with trimesh: the design tool's own object set, never the live pipeline's input).
Poses are drawn per (seed, object, index) so that each is reproducible on its own: the
object stands anywhere its rotated footprint fits on the desk, at any yaw.
"""

from __future__ import annotations

import tomllib
import zlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pwb.env import REPO_ROOT
from pwb.errors import ConfigError
from pwb.types import Pose

LIBRARY = REPO_ROOT / "scenes" / "objects" / "library.toml"
#: The default object set (issue 13): the paper's cone and pyramid and six everyday shapes.
DEFAULT_OBJECTS = ("cone", "pyramid", "cylinder", "mug", "box", "l_block", "watering_can",
                   "doll")
#: The twin renders an object this far above the glass (``twin.scene.OBJECT_LIFT_M``); the
#: truth the rendered stage is scored against sits there too.
OBJECT_LIFT_M = 0.5e-3


@lru_cache(maxsize=1)
def library_entries(path: str = str(LIBRARY)) -> dict:
    """``[objects.NAME]`` tables of the library file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(p, "<file>", "not found",
                          "build it: python scenes/objects/build_library.py")
    return tomllib.loads(p.read_text())["objects"]


def check_names(names) -> tuple[str, ...]:
    """Validate object names against the library; ConfigError naming the known ones."""
    known = library_entries()
    names = tuple(names)
    if not names:
        raise ConfigError("--objects", "value", "is empty", "name at least one object")
    for n in names:
        if n not in known:
            raise ConfigError("--objects", n, "is not a library object",
                              "use one of: " + ", ".join(known))
    return names


@lru_cache(maxsize=32)
def object_mesh(name: str):
    """The library mesh of ``name`` in its object frame (base on z = 0). Cached: copy it."""
    import trimesh

    check_names([name])
    path = LIBRARY.parent / library_entries()[name]["file"]
    mesh = trimesh.load(path, process=False, force="mesh")
    return trimesh.Trimesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces),
                           process=False)


@dataclass(frozen=True)
class PoseSpec:
    """Where one object stands: desk position (m), yaw (rad) and its draw index."""

    x: float
    y: float
    yaw: float
    index: int

    @property
    def pose(self) -> Pose:
        return Pose.from_xy_yaw(self.x, self.y, self.yaw)

    def to_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "yaw_deg": float(np.degrees(self.yaw)),
                "index": self.index}


def _rng(seed: int, name: str, index: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(name.encode()), int(index)])


def draw_pose(name: str, index: int, seed: int, desk_half_xy: tuple[float, float],
              margin_m: float = 0.0) -> PoseSpec:
    """Pose ``index`` of object ``name``: uniform yaw, uniform position where the rotated
    footprint stays ``margin_m`` inside the desk.

    Raises
    ------
    ConfigError
        The object does not fit on the desk.
    """
    rng = _rng(seed, name, index)
    yaw = float(rng.uniform(0.0, 2 * np.pi))
    v = object_mesh(name).vertices[:, :2]
    c, s = np.cos(yaw), np.sin(yaw)
    rx = np.abs(v @ np.array([c, s]))
    ry = np.abs(v @ np.array([-s, c]))
    ex, ey = desk_half_xy[0] - margin_m - rx.max(), desk_half_xy[1] - margin_m - ry.max()
    if ex <= 0 or ey <= 0:
        raise ConfigError("--objects", name, "does not fit on the desk",
                          "use a larger desk or smaller objects")
    x, y = rng.uniform([-ex, -ey], [ex, ey])
    return PoseSpec(float(x), float(y), yaw, int(index))


def draw_poses(names, n: int, seed: int, desk_half_xy, margin_m: float = 0.0
               ) -> dict[str, list[PoseSpec]]:
    """``n`` poses per object (see :func:`draw_pose`); index offset lets a confirmation use
    poses a sweep never saw."""
    return {name: [draw_pose(name, i, seed, desk_half_xy, margin_m) for i in range(n)]
            for name in names}


def placed_mesh(name: str, pose: PoseSpec, lift_m: float = 0.0):
    """(trimesh) the object at ``pose``, its base ``lift_m`` above the glass."""
    m = object_mesh(name).copy()
    m.apply_transform(pose.pose.matrix)
    if lift_m:
        m.apply_translation([0.0, 0.0, lift_m])
    return m


def diameter_m(name: str) -> float:
    """The object's largest horizontal extent (m): Table 1's reference length."""
    from pwb.reconstruction.evaluation import horizontal_diameter

    return horizontal_diameter(object_mesh(name))
