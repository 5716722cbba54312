"""The simulated world: a scenario played on the Mitsuba scene, frame by frame.

``TwinWorld.render(camera, t, weights, index)`` poses everything as the scenario says at
time ``t``, renders the camera with the emitters at the given output levels, applies the
sensor model, and returns the image with its ground truth (a plain dict, JSON-ready). The
truth goes beside the frame; the pipeline never sees it.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from pwb.rig import Rig, load_rig
from pwb.types import CameraModel, LightState, Pose
from twin.arm import ArmPose, arm_keypoints, arm_mesh, pointing_direction
from twin.objects import ObjectLibrary, check_placement, footprint, load_mesh, place_mesh
from twin.reflection import DiffuserModel, GlassToCamera
from twin.scenario import Scenario, SceneState
from twin.scene import SENSOR_ORTHO, SENSOR_SIDE, SENSOR_UNDER, TwinScene, ortho_raster_size
from twin.sensor import SensorModel, SensorOptions

log = logging.getLogger(__name__)

LIBRARY_DIR = Path(__file__).resolve().parent.parent / "scenes" / "objects"
#: A light at or below this output level is treated as off (not rendered).
LIGHT_OFF_LEVEL = 1e-4


class SceneMismatch(ValueError):
    """A scenario cannot be staged on a loaded scene (:meth:`TwinWorld.restaged`)."""


#: An object whose base is higher than this above the glass has no footprint (m).
CONTACT_HEIGHT_M = 2e-3


def _rings(region) -> list[list[np.ndarray]]:
    """Shapely (Multi)Polygon -> list of polygons, each [exterior (N, 2), *holes]."""
    polys = getattr(region, "geoms", [region])
    return [[np.asarray(p.exterior.coords)[:-1], *(np.asarray(h.coords)[:-1] for h in p.interiors)]
            for p in polys if not p.is_empty]


def footprint_mask(obj_truth: dict, model: CameraModel) -> np.ndarray:
    """Rasterise a truth object's contact footprint into a camera image.

    Parameters
    ----------
    obj_truth : dict
        One entry of ``truth["objects"]``.
    model : CameraModel
        The under-desk camera (``truth["camera_model"]``).

    Returns
    -------
    mask : (H, W) bool
        Pixels whose centre lies inside the footprint (holes excluded).
    """
    import cv2

    mask = np.zeros((model.height, model.width), np.uint8)
    for rings in obj_truth.get("footprint_desk", []):
        pts = [np.round(model.project(np.c_[np.asarray(r), np.zeros(len(r))]) * 16).astype(
            np.int32) for r in rings]
        cv2.fillPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def _pose_dict(pose) -> dict:
    return {"t": np.asarray(pose.t).tolist(), "R": np.asarray(pose.R).tolist(),
            "yaw": float(np.arctan2(pose.R[1, 0], pose.R[0, 0]))}


def _arm_dict(pose: ArmPose) -> dict:
    return {"shoulder": np.asarray(pose.shoulder).tolist(), "yaw": pose.yaw,
            "pitch": pose.pitch, "elbow": pose.elbow, "wrist_pitch": pose.wrist_pitch,
            "wrist_yaw": pose.wrist_yaw, "roll": getattr(pose, "roll", 0.0), "hand": pose.hand}


class TwinWorld:
    """A rig, a scenario and the loaded scene.

    Parameters
    ----------
    scenario : Scenario
    rig : Rig, optional
        Defaults to the scenario's rig file.
    realism : bool
        Sensor realism on (noise, vignetting, distortion, bit depth, exposure).
    seed : int
    """

    def truth_meshes(self) -> dict:
        """Each object's true mesh where the twin renders it: at its first placement in the
        scenario, lifted by ``OBJECT_LIFT_M`` as the render lifts it (world metres).

        Returns
        -------
        dict of str to (float, Pose, trimesh.Trimesh)
            id -> (scenario time of that placement, pose, placed mesh); objects never
            placed are left out.
        """
        from twin.scene import OBJECT_LIFT_M

        out = {}
        for oid, mesh in self.meshes.items():
            kf = next((k for k in self.scenario.object_keys[oid] if k.value is not None), None)
            if kf is None:
                continue
            m = mesh.copy()
            m.apply_transform(kf.value.matrix)
            m.apply_translation([0.0, 0.0, OBJECT_LIFT_M])
            out[oid] = (float(kf.t), kf.value, m)
        return out

    def __init__(self, scenario: Scenario, rig: Rig | None = None, *, realism: bool = True,
                 seed: int = 0, library_dir: Path | str = LIBRARY_DIR,
                 share: TwinWorld | None = None):
        self.scenario = scenario
        self.rig = rig or load_rig(scenario.rig_path)
        self.seed = int(seed)
        self.realism = bool(realism)
        lib = ObjectLibrary.load(library_dir)
        self.meshes = {}
        self.mesh_names = {}
        known = {} if share is None else {
            (share.mesh_names[k], json.dumps(share.scenario.object_specs.get(k, {}),
                                             sort_keys=True)): m
            for k, m in share.meshes.items()}
        for oid, mesh in scenario.objects.items():
            spec = scenario.object_specs.get(oid, {})
            m = known.get((mesh, json.dumps(spec, sort_keys=True)))
            if m is not None:
                pass  # the shared world's copy of the same mesh
            elif mesh in lib.names:
                m = lib.mesh(mesh)
            else:
                m = place_mesh(load_mesh(mesh), **spec)
            self.meshes[oid] = m
            self.mesh_names[oid] = mesh
            for kf in scenario.object_keys[oid]:
                if kf.value is not None:
                    check_placement(m, kf.value, self.rig.desk.half_extent, scenario.path,
                                    field=kf.where)
        topo = []
        for _ in scenario.arms:
            v, f = arm_mesh(ArmPose(shoulder=np.array([0.0, -0.75, 0.45])))
            topo.append((len(v), f))
        slots = {k: (np.asarray(m.vertices), np.asarray(m.faces)) for k, m in self.meshes.items()}
        if share is None:
            self.scene = TwinScene(self.rig, slots, topo, scenario.targets)
        else:
            why = share.scene.host_reason(self.rig, len(slots), topo, scenario.targets)
            if why is not None:
                raise SceneMismatch(f"scenario {scenario.path} cannot share the loaded scene "
                                    f"of {share.scenario.path}: {why}")
            self.scene = share.scene
            self.scene.rebind_objects(slots)
            for i in range(len(self.scene.arm_slots)):
                self.scene.set_arm_vertices(i, None)
            for tid in self.scene._target_keys:
                self.scene.set_target_pose(tid, None)
            self.scene.commit()
        opts = SensorOptions.on() if realism else SensorOptions.off()
        self.models: dict[str, CameraModel] = {}
        self.sensors: dict[str, SensorModel] = {}
        for name in ("under", "side"):
            spec = self.rig.camera(name)
            dist = (spec.distortion + self.rig.sensor.distortion) if realism else np.zeros(5)
            self.models[name] = spec.model(dist=dist)
            self.sensors[name] = SensorModel(self.rig.sensor, self.models[name], opts, seed)
        raster = ortho_raster_size(self.rig)
        if share is not None and share.realism == self.realism:  # both depend on rig, realism
            self.diffuser, self.glass_to_cam = share.diffuser, share.glass_to_cam
        else:
            self.diffuser = DiffuserModel(self.rig, (raster[1], raster[0]))
            self.glass_to_cam = GlassToCamera(self.rig, self.models["under"],
                                              (raster[1], raster[0]))
        # contact outline of each object in its own frame, moved with the pose per frame
        self._footprints_obj = {oid: _rings(footprint(m, Pose())) for oid, m in self.meshes.items()}
        self._posed_t: float | None = None
        self._state: SceneState | None = None

    def restaged(self, scenario: Scenario, *, realism: bool | None = None,
                 seed: int | None = None) -> TwinWorld:
        """A world playing ``scenario`` on this world's loaded scene (no Mitsuba reload).

        The scene's object slots take the scenario's objects (:meth:`TwinScene.rebind_objects
        <twin.scene.TwinScene.rebind_objects>`); the sensor models start from the seed as a
        fresh world's do, so the frames are those of ``TwinWorld(scenario, ...)``. This world
        must not render any more: the scene is the new world's now.

        Raises
        ------
        SceneMismatch
            ``scenario`` needs another scene: another rig, more objects than this scene has
            slots, other arms or target boards (the message says which).
        """
        return TwinWorld(scenario, self.rig,
                         realism=scenario.realism if realism is None else realism,
                         seed=scenario.seed if seed is None else seed, share=self)

    # -- posing ---------------------------------------------------------------------------
    def pose_at(self, t: float) -> SceneState:
        """Move every shape to the scenario's state at ``t`` (cached per time)."""
        if self._posed_t == t and self._state is not None:
            return self._state
        st = self.pose_state(self.scenario.state_at(t))
        self._posed_t = t
        return st

    def pose_state(self, st: SceneState) -> SceneState:
        """Move every shape to an explicit state (objects and arms missing from it are hidden).

        For programmatic scenes (benchmarks, tests): build the world on
        :meth:`Scenario.static` and pose it with states made in code.
        """
        for oid in self.scenario.objects:
            pose = st.objects.get(oid)
            self.scene.set_object_pose(oid, None if pose is None else pose.matrix)
        for i, aid in enumerate(self.scenario.arms):
            ap = st.arms.get(aid)
            self.scene.set_arm_vertices(i, None if ap is None else arm_mesh(ap)[0])
        for tid in self.scenario.targets:
            tp = st.targets.get(tid)
            self.scene.set_target_pose(tid, None if tp is None else tp.matrix)
        self.scene.commit()
        self._posed_t, self._state = None, st
        return st

    def weights(self, lights: LightState, level: float = 1.0) -> dict[str, float]:
        """Emitter levels for a light state, keyed like the scene (all settled)."""
        w = {k: (level if i in lights.ceiling else 0.0)
             for i, k in enumerate(self.scene.ceiling_keys)}
        w.update({k: level if lights.under else 0.0 for k in self.scene.under_keys})
        w["sidelight"] = level if lights.side else 0.0
        return w

    # -- rendering ------------------------------------------------------------------------
    def _seed(self, camera: str, index: int) -> int:
        return (self.seed * 1_000_003 + (1 if camera == "under" else 2) * 7_919 + index) \
            & 0x7FFFFFFF

    def reflection_image(self, under_weights: dict[str, float], seed: int) -> np.ndarray:
        """Under-lit view through the frosted glass, already in the camera's (distorted) image."""
        rad = None
        height = None
        for i, (key, w) in enumerate(sorted(under_weights.items())):
            out = self.scene.render_pass(SENSOR_ORTHO, key, seed * 31 + i, aov=True, glass=False)
            rad = out[..., 0] * w if rad is None else rad + out[..., 0] * w
            height = out[..., 3] - self.rig.desk.z
        glass = self.diffuser.glass_irradiance(rad, height)
        level = max(under_weights.values())
        return self.glass_to_cam(glass) - self.glass_to_cam.glow * np.float32(1.0 - level)

    def render(self, camera: str, t: float, weights: dict[str, float], index: int):
        """One frame of ``camera`` at scenario time ``t`` with emitter levels ``weights``.

        Returns
        -------
        image : (H, W) float32 in [0, 1]
        truth : dict
        """
        return self._render(camera, self.pose_at(t), weights, index)

    def render_state(self, camera: str, state: SceneState, weights: dict[str, float] | LightState,
                     index: int = 0):
        """One frame of an explicit :class:`SceneState` (see :meth:`pose_state`)."""
        if isinstance(weights, LightState):
            weights = self.weights(weights)
        return self._render(camera, self.pose_state(state), weights, index)

    def _render(self, camera: str, st: SceneState, weights: dict[str, float], index: int):
        seed = self._seed(camera, index)
        on = {k: w for k, w in weights.items() if w > LIGHT_OFF_LEVEL}
        under_w = {k: w for k, w in on.items() if k.startswith("under")}
        other_w = {k: w for k, w in on.items() if not k.startswith("under")}
        sensor = self.sensors[camera]
        if camera == "under":
            img = self.scene.render_lights(SENSOR_UNDER, other_w, seed) if other_w else None
            if img is not None:
                img = sensor.warp(img) if sensor.options.distortion else img
            if under_w:
                refl = self.reflection_image(under_w, seed)
                img = refl if img is None else img + refl
            if img is None:
                spec = self.rig.under_camera
                img = np.zeros((spec.height, spec.width), np.float32)
            image = sensor.apply(img, index, warped=True)
        elif camera == "side":
            img = self.scene.render_lights(SENSOR_SIDE, on, seed)
            image = sensor.apply(img, index)
        else:
            raise KeyError(f"no camera {camera!r}; the twin has 'under' and 'side'")
        return image, self.truth(camera, st, on, index)

    def _footprint_desk(self, oid: str, pose: Pose) -> list[list[list[float]]]:
        """Contact outline in desk metres: [[exterior, *holes], ...]; [] when lifted."""
        if pose.t[2] > CONTACT_HEIGHT_M:
            return []
        R2, t2 = pose.R[:2, :2], pose.t[:2]
        return [[(r @ R2.T + t2).tolist() for r in poly] for poly in self._footprints_obj[oid]]

    def truth(self, camera: str, st: SceneState, on: dict[str, float], index: int) -> dict:
        """Ground truth of one frame as a JSON-ready dict."""
        ceiling = sorted(int(k[4:]) for k in on if k.startswith("ceil"))
        under = any(k.startswith("under") for k in on)
        side = "sidelight" in on
        if camera == "side":
            kind = "side"
        elif under:
            kind = "reflection"
        elif ceiling:
            kind = "shadow"
        else:
            kind = "dark"
        objects = []
        for oid, pose in st.objects.items():
            if pose is not None:
                objects.append({"id": oid, "mesh": self.mesh_names[oid], "pose": _pose_dict(pose),
                                "footprint_desk": self._footprint_desk(oid, pose)})
        arms = []
        for aid, ap in st.arms.items():
            if ap is not None:
                kp = arm_keypoints(ap)
                arms.append({"id": aid, "pose": _arm_dict(ap),
                             "keypoints": {k: np.asarray(v).tolist() for k, v in kp.items()},
                             "direction": np.asarray(pointing_direction(ap)).tolist()})
        targets = []
        for tid, tp in st.targets.items():
            if tp is not None:
                spec = self.scenario.targets[tid]
                targets.append({"id": tid, "pattern": spec.pattern, "pose": _pose_dict(tp),
                                "squares": list(spec.squares), "square": spec.square,
                                "size": list(spec.size),
                                "corners_world": tp.apply(spec.corners_target()).tolist()})
        return {"t": st.t, "camera": camera, "index": index, "kind": kind, "targets": targets,
                "lights": {"ceiling": ceiling, "under": under, "side": side,
                           "levels": {k: float(v) for k, v in on.items()}},
                "camera_model": self.models[camera].to_dict(),
                "realism": self.realism, "seed": self.seed,
                "objects": objects, "arms": arms}
