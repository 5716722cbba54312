"""Scenarios: timed events on the twin, as data (``scenes/scenarios/*.toml``).

A scenario names its rig, declares the objects and arms it uses, and lists events::

    name = "demo"
    rig = "../rigs/reference.toml"          # relative to the scenario file
    duration = 6.0                          # seconds
    seed = 0
    realism = true

    [[objects]]
    id = "cone1"
    mesh = "cone"                           # a library name or a mesh path

    [[arms]]
    id = "right"

    [[events]]
    t = 0.0
    lights = { ceiling = 0, side = true }   # or { under = true }, {} for all off

    [[events]]
    t = 0.0
    arm = "right"
    pose = { shoulder = [0.1, -0.75, 0.45], yaw = 0, pitch = -25, elbow = 0, hand = "point" }

    [[events]]
    t = 1.0
    object = "cone1"
    place = { x = 0.2, y = 0.1, yaw = 30 }  # appears (z optional: lifted above the glass)

    [[events]]
    t = 2.0
    object = "cone1"
    move = { x = 0.3, y = 0.1, yaw = 45 }   # linear from the previous keyframe

    [[events]]
    t = 3.0
    object = "cone1"
    remove = true

Arm ``pose`` keyframes interpolate linearly from the previous one (``jump = true`` to cut);
angles in files are degrees. The state at any time comes from :meth:`Scenario.state_at`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pwb import schema
from pwb.errors import ConfigError
from pwb.types import LightState, Pose
from twin.arm import ArmPose
from twin.targets import TargetSpec, rotation_ypr

_ARM_ANGLES = ("yaw", "pitch", "elbow", "wrist_pitch", "wrist_yaw", "roll")
_HANDS = ("point", "flat", "fist")


@dataclass(frozen=True)
class Keyframe:
    t: float
    kind: str  # "set" (appear / jump), "move" (interpolate from previous), "remove"
    value: object = None
    where: str = ""  # the event's field in the file, for error messages


@dataclass(frozen=True)
class SceneState:
    """What the world holds at one instant (ground truth, never shown to the pipeline)."""

    t: float
    objects: dict[str, Pose | None]
    arms: dict[str, ArmPose | None]
    lights: LightState | None
    targets: dict[str, Pose | None] = field(default_factory=dict)


@dataclass
class Scenario:
    """A parsed scenario file."""

    name: str
    path: Path
    rig_path: Path
    duration: float
    seed: int
    realism: bool
    objects: dict[str, str]  # id -> mesh (library name or resolved path)
    arms: list[str]
    object_keys: dict[str, list[Keyframe]] = field(default_factory=dict)
    arm_keys: dict[str, list[Keyframe]] = field(default_factory=dict)
    light_keys: list[tuple[float, LightState]] = field(default_factory=list)
    fps: float | None = None
    targets: dict[str, TargetSpec] = field(default_factory=dict)
    target_keys: dict[str, list[Keyframe]] = field(default_factory=dict)

    @classmethod
    def static(cls, rig_path: str | Path, objects: dict[str, str] | None = None,
               arms: list[str] | None = None, *, targets: dict[str, TargetSpec] | None = None,
               realism: bool = True, seed: int = 0, duration: float = 1.0) -> Scenario:
        """A scenario with object, arm and target slots but no events, posed from code.

        ``objects`` maps instance ids to library names or mesh paths.
        """
        objects = dict(objects or {})
        arms = list(arms or [])
        targets = dict(targets or {})
        return cls("static", Path("<code>"), Path(rig_path).resolve(), duration, seed, realism,
                   objects, arms, {k: [] for k in objects}, {k: [] for k in arms}, [], None,
                   targets, {k: [] for k in targets})

    def state_at(self, t: float) -> SceneState:
        objs = {oid: _interp(keys, t, _lerp_pose) for oid, keys in self.object_keys.items()}
        arms = {aid: _interp(keys, t, _lerp_arm) for aid, keys in self.arm_keys.items()}
        lights = None
        for tk, ls in self.light_keys:
            if tk <= t + 1e-12:
                lights = ls
        targets = {tid: _interp(keys, t, None) for tid, keys in self.target_keys.items()}
        return SceneState(t, objs, arms, lights, targets)


def _interp(keys: list[Keyframe], t: float, lerp):
    prev = None
    for i, k in enumerate(keys):
        if k.t > t + 1e-12:
            if prev is not None and k.kind == "move" and prev.kind != "remove":
                a = (t - prev.t) / max(k.t - prev.t, 1e-12)
                return lerp(prev.value, k.value, a)
            break
        prev = k
        del i
    if prev is None or prev.kind == "remove":
        return None
    return prev.value


def _lerp_pose(a: Pose, b: Pose, s: float) -> Pose:
    ya = math.atan2(a.R[1, 0], a.R[0, 0])
    yb = math.atan2(b.R[1, 0], b.R[0, 0])
    dy = (yb - ya + math.pi) % (2 * math.pi) - math.pi
    t = a.t + (b.t - a.t) * s
    return Pose.from_xy_yaw(t[0], t[1], ya + dy * s, t[2])


def _lerp_arm(a: ArmPose, b: ArmPose, s: float) -> ArmPose:
    kw = {n: getattr(a, n) + (getattr(b, n) - getattr(a, n)) * s for n in _ARM_ANGLES}
    kw["shoulder"] = np.asarray(a.shoulder) + (np.asarray(b.shoulder) - a.shoulder) * s
    return replace(a, hand=a.hand if s < 0.5 else b.hand, **kw)


def arm_pose_from_dict(d: dict, path, where: str) -> ArmPose:
    """An :class:`ArmPose` from a scenario table (angles in degrees)."""
    if not isinstance(d, dict):
        raise ConfigError(path, where, f"must be a table, got {d!r}",
                          "write pose = { shoulder = [x, y, z], yaw = 0, pitch = -20, ... }")
    sh = d.get("shoulder")
    if not (isinstance(sh, list) and len(sh) == 3):
        raise ConfigError(path, f"{where}.shoulder", f"must be [x, y, z] metres, got {sh!r}",
                          "e.g. shoulder = [0.1, -0.75, 0.45]")
    kw = {"shoulder": np.asarray(sh, float)}
    for n in _ARM_ANGLES:
        if n in d:
            v = d[n]
            if not isinstance(v, int | float):
                raise ConfigError(path, f"{where}.{n}", f"must be degrees, got {v!r}",
                                  "write a number")
            kw[n] = math.radians(v)
    hand = d.get("hand", "point")
    if hand not in _HANDS:
        raise ConfigError(path, f"{where}.hand", f"unknown hand shape {hand!r}",
                          f"use one of {', '.join(_HANDS)}")
    unknown = set(d) - set(_ARM_ANGLES) - {"shoulder", "hand"}
    if unknown:
        raise ConfigError(path, where, f"unknown keys {sorted(unknown)}",
                          f"allowed: shoulder, hand, {', '.join(_ARM_ANGLES)}")
    return ArmPose(hand=hand, **kw)


def _pose(d, path, where) -> Pose:
    if not isinstance(d, dict) or "x" not in d or "y" not in d:
        raise ConfigError(path, where, f"must be a table with x, y (m) and yaw (deg), got {d!r}",
                          "write e.g. { x = 0.2, y = 0.1, yaw = 30 }")
    for k in ("x", "y", "yaw", "z"):
        if k in d and not isinstance(d[k], int | float):
            raise ConfigError(path, f"{where}.{k}", f"must be a number, got {d[k]!r}",
                              "write a plain number")
    return Pose.from_xy_yaw(float(d["x"]), float(d["y"]), math.radians(d.get("yaw", 0.0)),
                            float(d.get("z", 0.0)))


def _target_pose(d, path, where) -> Pose:
    """Full 3D pose of a target: x, y, z (m), yaw, pitch, roll (deg, R = Rz Ry Rx)."""
    if not isinstance(d, dict):
        raise ConfigError(path, where, f"must be a table, got {d!r}",
                          "write { x = 0, y = 0, z = 0.001, yaw = 0, pitch = 0, roll = 0 }")
    for k, v in d.items():
        if k not in ("x", "y", "z", "yaw", "pitch", "roll") or not isinstance(v, int | float):
            raise ConfigError(path, f"{where}.{k}", f"unknown key or not a number: {v!r}",
                              "use x, y, z (m) and yaw, pitch, roll (deg)")
    R = rotation_ypr(*(math.radians(d.get(k, 0.0)) for k in ("yaw", "pitch", "roll")))
    return Pose(np.array([d.get("x", 0.0), d.get("y", 0.0), d.get("z", 0.0)], float), R)


def _lights(d, path, where) -> LightState:
    if not isinstance(d, dict):
        raise ConfigError(path, where, f"must be a table, got {d!r}",
                          "write lights = { ceiling = 0, side = true } or { under = true }")
    c = d.get("ceiling")
    ceiling = () if c is None else (c,) if isinstance(c, int) else tuple(c)
    ls = LightState(tuple(int(k) for k in ceiling), bool(d.get("under", False)),
                    bool(d.get("side", False)))
    if ls.under and ls.ceiling:
        raise ConfigError(path, where, "ceiling and under lights are never on together",
                          "switch one of them off (the paper's rule)")
    return ls


def load_scenario(path: str | Path) -> Scenario:
    """Parse and validate a scenario file (:class:`ConfigError` names file, field and fix)."""
    path = Path(path)
    data = schema.read_toml(path, kind="a scenario file",
                            example="scenes/scenarios/demo.toml")
    schema.check(data, schema.SCENARIO, path)
    rig_rel = data.get("rig", "../rigs/reference.toml")
    rig_path = (path.parent / rig_rel).resolve()
    if not rig_path.is_file():
        raise ConfigError(path, "rig", f"rig file {rig_rel!r} not found (looked at {rig_path})",
                          "give a path relative to the scenario, e.g. ../rigs/reference.toml")
    from pwb.rig import load_rig

    n_lights = load_rig(rig_path).ceiling.count
    duration = data.get("duration")
    if not isinstance(duration, int | float) or duration <= 0:
        raise ConfigError(path, "duration", f"must be a positive number of seconds, "
                          f"got {duration!r}", "add e.g. duration = 5.0")
    objects: dict[str, str] = {}
    for i, o in enumerate(data.get("objects", [])):
        if not isinstance(o, dict) or "id" not in o or "mesh" not in o:
            raise ConfigError(path, f"objects[{i}]", "needs id and mesh",
                              'write [[objects]] id = "cone1" mesh = "cone"')
        if o["id"] in objects:
            raise ConfigError(path, f"objects[{i}].id", f"duplicate id {o['id']!r}",
                              "give every object a unique id")
        mesh = str(o["mesh"])
        if any(mesh.endswith(e) for e in (".ply", ".obj", ".stl", ".glb", ".gltf")):
            mesh = str((path.parent / mesh).resolve())
            if not Path(mesh).is_file():
                raise ConfigError(path, f"objects[{i}].mesh", f"mesh file {o['mesh']!r} not "
                                  f"found (looked at {mesh})",
                                  "give a path relative to the scenario or a library name")
        objects[o["id"]] = mesh
    arms = []
    for i, a in enumerate(data.get("arms", [])):
        if not isinstance(a, dict) or "id" not in a:
            raise ConfigError(path, f"arms[{i}]", "needs an id", 'write [[arms]] id = "right"')
        arms.append(str(a["id"]))
    targets: dict[str, TargetSpec] = {}
    for i, tg in enumerate(data.get("targets", [])):
        if not isinstance(tg, dict) or "id" not in tg:
            raise ConfigError(path, f"targets[{i}]", "needs an id",
                              'write [[targets]] id = "board" pattern = "chessboard"')
        targets[str(tg["id"])] = TargetSpec.from_dict(tg, path, f"targets[{i}]")
    sc = Scenario(str(data.get("name", path.stem)), path, rig_path, float(duration),
                  int(data.get("seed", 0)), bool(data.get("realism", True)), objects, arms,
                  {k: [] for k in objects}, {k: [] for k in arms}, [],
                  float(data["fps"]) if "fps" in data else None, targets,
                  {k: [] for k in targets})
    events = data.get("events", [])
    order = sorted(range(len(events)), key=lambda i: float(events[i].get("t", 0.0))
                   if isinstance(events[i], dict) else 0.0)
    for i in order:
        _add_event(sc, events[i], path, f"events[{i}]")
    for k, (_, ls) in enumerate(sc.light_keys):
        bad = [c for c in ls.ceiling if c >= n_lights]
        if bad:
            raise ConfigError(path, "events[].lights.ceiling", f"light {bad[0]} does not exist "
                              f"(event {k} of the light events): the rig {rig_rel!r} has "
                              f"{n_lights} ceiling lights", f"use an index 0..{n_lights - 1}")
    return sc


def _add_event(sc: Scenario, e, path, where) -> None:
    if not isinstance(e, dict) or not isinstance(e.get("t"), int | float):
        raise ConfigError(path, f"{where}.t", "every event needs a time t in seconds",
                          "add t = 0.0")
    t = float(e["t"])
    if t < 0 or t > sc.duration:
        raise ConfigError(path, f"{where}.t", f"{t} lies outside [0, duration={sc.duration}]",
                          "move the event inside the scenario or extend duration")
    if "lights" in e:
        sc.light_keys.append((t, _lights(e["lights"], path, f"{where}.lights")))
    elif "object" in e:
        oid = e["object"]
        if oid not in sc.objects:
            raise ConfigError(path, f"{where}.object", f"unknown object {oid!r}",
                              f"declare it under [[objects]] (known: {sorted(sc.objects)})")
        keys = sc.object_keys[oid]
        if e.get("remove"):
            keys.append(Keyframe(t, "remove"))
        elif "place" in e:
            schema.check(e["place"], schema.OBJECT_POSE, path, f"{where}.place")
            keys.append(Keyframe(t, "set", _pose(e["place"], path, f"{where}.place"),
                                 f"{where}.place"))
        elif "move" in e:
            if not keys or keys[-1].kind == "remove":
                raise ConfigError(path, f"{where}.move", f"object {oid!r} is not on the desk",
                                  "place it first with place = {...}")
            keys.append(Keyframe(t, "move", _pose(e["move"], path, f"{where}.move"),
                                 f"{where}.move"))
        else:
            raise ConfigError(path, where, "an object event needs place, move or remove",
                              "add place = { x = 0, y = 0, yaw = 0 }")
    elif "target" in e:
        tid = e["target"]
        if tid not in sc.target_keys:
            raise ConfigError(path, f"{where}.target", f"unknown target {tid!r}",
                              f"declare it under [[targets]] (known: {sorted(sc.targets)})")
        if e.get("remove"):
            sc.target_keys[tid].append(Keyframe(t, "remove"))
        elif "place" in e:
            schema.check(e["place"], schema.TARGET_POSE, path, f"{where}.place")
            sc.target_keys[tid].append(Keyframe(t, "set", _target_pose(
                e["place"], path, f"{where}.place"), f"{where}.place"))
        else:
            raise ConfigError(path, where, "a target event needs place or remove",
                              "add place = { x = 0, y = 0, z = 0.001, yaw = 0 }")
    elif "arm" in e:
        aid = e["arm"]
        if aid not in sc.arm_keys:
            raise ConfigError(path, f"{where}.arm", f"unknown arm {aid!r}",
                              f"declare it under [[arms]] (known: {sc.arms})")
        keys = sc.arm_keys[aid]
        if e.get("remove"):
            keys.append(Keyframe(t, "remove"))
        elif "pose" in e:
            pose = arm_pose_from_dict(e["pose"], path, f"{where}.pose")
            kind = "set" if (e.get("jump") or not keys or keys[-1].kind == "remove") else "move"
            keys.append(Keyframe(t, kind, pose))
        else:
            raise ConfigError(path, where, "an arm event needs pose or remove",
                              "add pose = { shoulder = [0, -0.75, 0.45] }")
    else:
        raise ConfigError(path, where, "event has none of lights, object, arm, target",
                          "say what happens: lights = {...}, object = \"id\" or arm = \"id\"")
