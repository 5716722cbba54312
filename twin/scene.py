"""The workbench as one Mitsuba scene, built once from a rig and updated per frame.

The scene holds the frosted glass, the seven (or however many the rig has) ceiling point
lights, the two under-desk illuminators, the side spotlight, one mesh shape per object slot
and per arm, and three sensors: the under-desk camera (0), the side camera (1) and an
orthographic view of the glass from below (2) used by the reflection model
(:mod:`twin.reflection`). Objects and arms move by rewriting their vertex positions through
``mi.traverse`` + ``params.update()``, so kernels compile once and are reused; a slot can
take another object (:meth:`TwinScene.rebind_objects`: its face and vertex buffers replaced,
of any size), so one loaded scene stages every scenario of its rig (:meth:`TwinWorld.restaged
<twin.world.TwinWorld.restaged>`).

Lights are switched by ``sampling_weight`` *and* intensity. Each light that is on is
rendered in its own pass and the passes are summed (rendering is linear in the emitters),
which keeps shadow frames free of light-selection noise and lets a light that is still
settling contribute with its partial output.
"""

from __future__ import annotations

import logging

import numpy as np

from pwb.env import import_mitsuba
from pwb.rig import Rig
from pwb.types import CameraModel

log = logging.getLogger(__name__)

#: Rendered objects float this far above the glass (m), so that shadow rays leaving the
#: glass never graze an object's base face (self-intersection). 0.5 mm is 0.1 px at 5 mm/px.
OBJECT_LIFT_M = 5e-4
#: Where hidden shapes are parked: far below the under-desk camera, outside every view.
PARK_Z_M = -1.0e3
OBJECT_ALBEDO = 0.8
ARM_ALBEDO = 0.6

SENSOR_UNDER, SENSOR_SIDE, SENSOR_ORTHO = 0, 1, 2


def _mi():
    return import_mitsuba()


def _sensor_dict(mi, spec, spp: int) -> dict:
    return {
        "type": "perspective",
        "fov_axis": "x",
        "fov": float(spec.fov_x_deg),
        "near_clip": 0.01,
        "far_clip": 100.0,
        "to_world": mi.ScalarTransform4f().look_at(
            origin=spec.position.tolist(), target=spec.target.tolist(), up=spec.up.tolist()),
        "film": {"type": "hdrfilm", "width": int(spec.width), "height": int(spec.height),
                 "rfilter": {"type": "box"}, "pixel_format": "luminance"},
        "sampler": {"type": "stratified", "sample_count": int(spp)},
    }


def rig_key(rig: Rig) -> str:
    """Every field of a rig but its name and file, as one string: two rigs render alike
    when their keys are equal."""
    import dataclasses
    import json

    d = dataclasses.asdict(rig)
    d.pop("name", None), d.pop("path", None)
    return json.dumps(d, sort_keys=True, default=lambda a: np.asarray(a).tolist())


def ortho_raster_size(rig: Rig) -> tuple[int, int]:
    """(width, height) of the desk raster: the under camera's pitch over the glass."""
    return rig.under_camera.width, rig.under_camera.height


class TwinScene:
    """The loaded Mitsuba scene of one rig with a fixed set of object and arm slots.

    Parameters
    ----------
    rig : Rig
    object_meshes : dict of str to (vertices (N, 3) float, faces (M, 3) int)
        One entry per object slot, in the object's own frame (base on z = 0).
    arm_faces : list of (M, 3) int
        Face arrays of each arm slot (their topology is fixed, only vertices move).
    arm_vertex_counts : list of int
    """

    #: Scenes loaded in this process (``mi.load_dict`` calls), for tests and benchmarks.
    loads = 0

    def __init__(self, rig: Rig, object_meshes: dict[str, tuple[np.ndarray, np.ndarray]],
                 arm_topology: list[tuple[int, np.ndarray]] | None = None,
                 targets: dict | None = None):
        mi = _mi()
        self.mi = mi
        self.rig = rig
        self.object_ids = list(object_meshes)
        self.object_slots = len(self.object_ids)
        self._object_verts = {k: np.asarray(v, np.float64) for k, (v, _) in object_meshes.items()}
        self._object_faces = {k: np.asarray(f, np.uint32) for k, (_, f) in object_meshes.items()}
        arm_topology = arm_topology or []
        self._rig_key = rig_key(rig)
        self._arm_topology = [(int(nv), np.asarray(f)) for nv, f in arm_topology]
        self._targets = dict(targets or {})
        TwinScene.loads += 1
        spp = rig.render.spp
        d: dict = {"type": "scene", "integrator": {"type": "direct", "emitter_samples": 1,
                                                     "bsdf_samples": 0}}
        d["s0_under"] = _sensor_dict(mi, rig.under_camera, spp)
        d["s1_side"] = _sensor_dict(mi, rig.side_camera, spp)
        w, h = ortho_raster_size(rig)
        hx = rig.desk.width / 2
        d["s2_ortho"] = {
            "type": "orthographic",
            "near_clip": 0.01, "far_clip": 100.0,
            "to_world": mi.ScalarTransform4f().look_at(
                origin=[0, 0, rig.desk.z - 1.0], target=[0, 0, rig.desk.z], up=[0, -1, 0])
            @ mi.ScalarTransform4f().scale([hx, hx, 1.0]),
            "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"},
                     "pixel_format": "luminance"},
            "sampler": {"type": "stratified", "sample_count": int(rig.render.reflection_spp)},
        }
        self._glass_T = (mi.ScalarTransform4f().translate([0, 0, rig.desk.z])
                         @ mi.ScalarTransform4f().scale([hx, rig.desk.depth / 2, 1.0]))
        d["glass"] = {
            "type": "rectangle",
            "to_world": self._glass_T,
            "bsdf": {"type": "principledthin", "diff_trans": float(rig.desk.diff_trans),
                     "base_color": {"type": "uniform", "value": float(rig.desk.transmittance)},
                     "roughness": 1.0, "spec_trans": 0.0},
        }
        self.ceiling_keys = []
        for k, p in enumerate(rig.ceiling.positions):
            key = f"ceil{k:02d}"
            d[key] = {"type": "point", "position": p.tolist(),
                      "intensity": {"type": "uniform", "value": float(rig.ceiling.intensity)}}
            self.ceiling_keys.append(key)
        self.under_keys = []
        for k, p in enumerate(rig.under_light_positions):
            key = f"under{k:02d}"
            d[key] = {"type": "point", "position": p.tolist(),
                      "intensity": {"type": "uniform", "value": float(rig.under_light_intensity)}}
            self.under_keys.append(key)
        sl = rig.side_light
        d["sidelight"] = {
            "type": "spot",
            "to_world": mi.ScalarTransform4f().look_at(origin=sl.position.tolist(),
                                                       target=sl.target.tolist(), up=[0, 0, 1]),
            "cutoff_angle": float(sl.cutoff_deg), "beam_width": float(sl.beam_width_deg),
            "intensity": {"type": "uniform", "value": float(sl.intensity)},
        }
        self._light_intensity = {k: float(rig.ceiling.intensity) for k in self.ceiling_keys}
        self._light_intensity.update({k: float(rig.under_light_intensity)
                                      for k in self.under_keys})
        self._light_intensity["sidelight"] = float(sl.intensity)
        obj_bsdf = {"type": "diffuse", "reflectance": {"type": "uniform", "value": OBJECT_ALBEDO}}
        arm_bsdf = {"type": "diffuse", "reflectance": {"type": "uniform", "value": ARM_ALBEDO}}
        self._shape_keys: dict[str, str] = {}
        for i, oid in enumerate(self.object_ids):
            v, f = object_meshes[oid]
            key = f"obj{i:03d}"
            d[key] = self._mesh(mi, key, v, f, obj_bsdf)
            self._shape_keys[oid] = key
        self.arm_slots = []
        for i, (nv, faces) in enumerate(arm_topology):
            key = f"arm{i:02d}"
            d[key] = self._mesh(mi, key, np.zeros((nv, 3)), faces, arm_bsdf)
            self.arm_slots.append(key)
        self._target_keys: dict[str, str] = {}
        self._target_size: dict[str, tuple[float, float]] = {}
        for i, (tid, spec) in enumerate((targets or {}).items()):
            key = f"tgt{i:02d}"
            tex = spec.texture()
            d[key] = {
                "type": "rectangle",
                "to_world": mi.ScalarTransform4f().translate([0, 0, PARK_Z_M]),
                "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {
                    "type": "bitmap", "bitmap": mi.Bitmap(tex[..., None]),
                    "filter_type": "nearest", "raw": True}}},
            }
            self._target_keys[tid] = key
            self._target_size[tid] = spec.size
        self.scene = mi.load_dict(d, optimize=False)
        self.params = mi.traverse(self.scene)
        self._aov = mi.load_dict({"type": "aov", "aovs": "pp:position",
                                  "integrator": {"type": "direct", "emitter_samples": 1,
                                                 "bsdf_samples": 0}})
        for oid in self.object_ids:
            self.set_object_pose(oid, None)
        for i in range(len(self.arm_slots)):
            self.set_arm_vertices(i, None)
        self._glass_visible = True
        self.params.update()

    # -- geometry -----------------------------------------------------------------------
    @staticmethod
    def _mesh(mi, name: str, vertices: np.ndarray, faces: np.ndarray, bsdf: dict):
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(bsdf)
        mesh = mi.Mesh(name, len(vertices), len(faces), props=props)
        p = mi.traverse(mesh)
        p["vertex_positions"] = mi.Float(np.asarray(vertices, np.float32).ravel())
        p["faces"] = mi.UInt32(np.asarray(faces, np.uint32).ravel())
        p.update()
        return mesh

    def rebind_objects(self, object_meshes: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        """Give the object slots other objects, in the loaded scene (no reload).

        The ``k``-th object of ``object_meshes`` takes slot ``k``: its faces and vertex
        buffers are replaced (their sizes may change; Mitsuba rebuilds the slot's
        acceleration structure on :meth:`commit`), and it starts hidden, as a fresh scene's
        objects do. Slots beyond the objects given stay hidden. A slot whose mesh is
        unchanged keeps its buffers.

        Parameters
        ----------
        object_meshes : dict of str to (vertices (N, 3) float, faces (M, 3) int)
            As the constructor takes them; at most as many as the scene has slots.

        Raises
        ------
        ValueError
            More objects than slots (load a new scene for them).
        """
        slots = [f"obj{i:03d}" for i in range(self.object_slots)]
        if len(object_meshes) > len(slots):
            raise ValueError(f"{len(object_meshes)} objects, the loaded scene has "
                             f"{len(slots)} object slots; load a new scene for them")
        old = {self._shape_keys[oid]: self._object_faces[oid] for oid in self.object_ids}
        self.object_ids = list(object_meshes)
        self._shape_keys, self._object_verts, self._object_faces = {}, {}, {}
        for key, (oid, (v, f)) in zip(slots, object_meshes.items(), strict=False):
            faces = np.asarray(f, np.uint32)
            self._shape_keys[oid] = key
            self._object_verts[oid] = np.asarray(v, np.float64)
            self._object_faces[oid] = faces
            if not np.array_equal(old.get(key), faces):
                self.params[f"{key}.faces"] = self.mi.UInt32(faces.ravel())
            self.set_object_pose(oid, None)
        for key in slots[len(object_meshes):]:
            self._park_slot(key)

    def _park_slot(self, key: str) -> None:
        n = self.params[f"{key}.vertex_positions"].shape[0] // 3
        self._set_vertices(key, np.zeros((n, 3)) + np.array([0.0, 0.0, PARK_Z_M]))

    def host_reason(self, rig: Rig, n_objects: int, arm_topology: list, targets: dict
                    ) -> str | None:
        """Why this loaded scene cannot stage another scenario (None: it can).

        It can when the rig is the same (every field), the scenario has at most as many
        objects as the scene has object slots, the same arms and the same target boards.
        """
        if rig_key(rig) != self._rig_key:
            return "another rig (every rig field must be the same)"
        if n_objects > self.object_slots:
            return f"{n_objects} objects, the loaded scene has {self.object_slots} slots"
        if len(arm_topology) != len(self.arm_slots) or any(
                nv != self._arm_topology[i][0] or not np.array_equal(f, self._arm_topology[i][1])
                for i, (nv, f) in enumerate(arm_topology)):
            return "other arms"
        if dict(targets or {}) != self._targets:
            return "other target boards"
        return None

    def _set_vertices(self, key: str, verts_world: np.ndarray) -> None:
        self.params[f"{key}.vertex_positions"] = self.mi.Float(
            np.asarray(verts_world, np.float32).ravel())

    def set_object_pose(self, object_id: str, T_world_obj: np.ndarray | None) -> None:
        """Place an object slot by a (4, 4) pose, or hide it with None (call :meth:`commit`)."""
        v = self._object_verts[object_id]
        if T_world_obj is None:
            vw = v + np.array([0.0, 0.0, PARK_Z_M])
        else:
            T = np.asarray(T_world_obj, float)
            vw = v @ T[:3, :3].T + T[:3, 3] + np.array([0.0, 0.0, OBJECT_LIFT_M])
        self._set_vertices(self._shape_keys[object_id], vw)

    def set_arm_vertices(self, slot: int, verts_world: np.ndarray | None) -> None:
        """Set an arm slot's (N, 3) world vertices, or hide it with None."""
        key = self.arm_slots[slot]
        n = self.params[f"{key}.vertex_positions"].shape[0] // 3
        if verts_world is None:
            verts_world = np.zeros((n, 3)) + np.array([0.0, 0.0, PARK_Z_M])
        self._set_vertices(key, verts_world)

    def set_target_pose(self, target_id: str, T_world_target: np.ndarray | None) -> None:
        """Place a target board by a (4, 4) pose of its centre, or hide it with None."""
        mi = self.mi
        key = self._target_keys[target_id]
        if T_world_target is None:
            T = mi.ScalarTransform4f().translate([0, 0, PARK_Z_M])
        else:
            w, h = self._target_size[target_id]
            T = mi.ScalarTransform4f(np.asarray(T_world_target, float).tolist()) \
                @ mi.ScalarTransform4f().scale([w / 2, h / 2, 1.0])
        self.params[f"{key}.to_world"] = mi.Transform4f(T)

    def _set_glass_visible(self, visible: bool) -> None:
        if visible == self._glass_visible:
            return
        mi = self.mi
        T = self._glass_T if visible else (
            mi.ScalarTransform4f().translate([0, 0, PARK_Z_M]) @ self._glass_T)
        self.params["glass.to_world"] = mi.Transform4f(T)
        self._glass_visible = visible

    def commit(self) -> None:
        """Push pending geometry changes to Mitsuba."""
        self.params.update()

    # -- lights -------------------------------------------------------------------------
    def _only_light(self, key: str | None) -> None:
        """Switch every emitter off except ``key`` (weight and intensity both)."""
        for k, full in self._light_intensity.items():
            on = k == key
            self.params[f"{k}.sampling_weight"] = 1.0 if on else 0.0
            self.params[f"{k}.intensity.value"] = full if on else 0.0

    # -- rendering ----------------------------------------------------------------------
    def render_pass(self, sensor: int, light_key: str, seed: int, *, aov: bool = False,
                    glass: bool = True) -> np.ndarray:
        """Render one sensor with one emitter on.

        Returns
        -------
        image : (H, W) float32, or (H, W, 4) float32 ``[Y, x, y, z]`` when ``aov``.
        """
        self._only_light(light_key)
        self._set_glass_visible(glass)
        self.params.update()
        mi = self.mi
        img = mi.render(self.scene, sensor=sensor, seed=int(seed) & 0x7FFFFFFF,
                        integrator=self._aov if aov else None)
        arr = np.array(img, dtype=np.float32)
        return arr if aov else arr[..., 0]

    def render_lights(self, sensor: int, weights: dict[str, float], seed: int) -> np.ndarray:
        """Sum of one pass per emitter with non-zero weight (H, W) float32; black if none."""
        spec = self.rig.under_camera if sensor == SENSOR_UNDER else self.rig.side_camera
        out = np.zeros((spec.height, spec.width), np.float32)
        for i, (key, w) in enumerate(sorted(weights.items())):
            if w > 0:
                out += np.float32(w) * self.render_pass(sensor, key, seed * 7919 + i)
        return out

    def camera_model(self, name: str) -> CameraModel:
        """The exact pinhole model of Mitsuba's sensor ``name`` (``"under"``/``"side"``)."""
        return self.rig.camera(name).model(dist=np.zeros(5))
