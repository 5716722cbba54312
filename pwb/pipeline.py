"""The live workbench: one loop that switches modes by itself, drives the lights and streams.

Stage: the whole pipeline (the one module that imports every stage). Each iteration:

1. the mode machine (:mod:`pwb.modes`) says which lights to have on; a change is sent to
   the light controller and frames exposed before the lights settled are discarded;
2. GESTURE: the under-desk shadow frame and the side frame go to the pointing tracker
   (:mod:`pwb.pointing`), and the shadow frame is searched for a shadow that touches no
   border (an object on the desk); OBJECT: the under-lit frame goes to the object tracker
   (:mod:`pwb.tracking`), which reports tracks and new objects, and the virtual button is
   tested for a hand's reflection; CAPTURE: the shadow capture and the visual hull
   (:mod:`pwb.reconstruction`) run, the mesh is written as glTF and announced;
3. what was seen goes out as TUIO (:mod:`pwb.output`), ``set`` only for what changed.

Ground truth never enters: the loop reads ``frame`` and drops ``info`` (a recorder, when
asked, writes it beside the frames untouched).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pwb.backends import Backend
from pwb.config import PIPELINE, TUIO_OUTPUT
from pwb.errors import BackendError, FrameError
from pwb.modes import DeskRect, Mode, ModeMachine, Observation
from pwb.output.sessions import SessionIds
from pwb.output.tuio import Pointer3D, TuioBlob, TuioCursor, TuioEncoder, TuioObject, encode_mesh
from pwb.types import Frame, LightState

log = logging.getLogger(__name__)


@dataclass
class RunStats:
    """What a run saw, for the session report (plain data, JSON-ready via ``summary``)."""

    frames: dict[str, int] = field(default_factory=lambda: {"under": 0, "side": 0})
    discarded_settling: int = 0
    dropped: int = 0
    repeated: int = 0
    bad_frames: int = 0
    reconnects: int = 0
    rays_ok: int = 0
    rays_failed: dict[str, int] = field(default_factory=dict)
    objects: dict[int, dict] = field(default_factory=dict)
    meshes: list[dict] = field(default_factory=list)
    stage_ms: dict[str, list[float]] = field(default_factory=dict)
    latency_ms: list[float] = field(default_factory=list)
    t_first: float | None = None
    t_last: float = 0.0

    def time(self, stage: str, ms: float) -> None:
        self.stage_ms.setdefault(stage, []).append(ms)

    def summary(self) -> dict:
        def pct(v):
            a = np.asarray(v, float)
            return {"n": int(a.size), "median": float(np.median(a)) if a.size else None,
                    "p95": float(np.percentile(a, 95)) if a.size else None}

        return {"frames": self.frames, "discarded_settling": self.discarded_settling,
                "dropped": self.dropped, "repeated": self.repeated,
                "bad_frames": self.bad_frames, "reconnects": self.reconnects,
                "rays": {"ok": self.rays_ok, "failed": self.rays_failed},
                "objects": list(self.objects.values()), "meshes": self.meshes,
                "stage_ms": {k: pct(v) for k, v in self.stage_ms.items()},
                "frame_to_datagram_ms": pct(self.latency_ms),
                "backend_time_s": (self.t_last - self.t_first) if self.t_first is not None
                else 0.0}


class Workbench:
    """The live loop over one backend.

    Parameters
    ----------
    backend : Backend
        Opened; needs a light controller (the loop switches modes) and both cameras.
    tracker : pwb.tracking.tracker.ObjectTracker
    pointer : pwb.pointing.tracker.PointingTracker
    shadow_background : (H, W) float
        The under-desk view of the empty desk under the gesture light.
    lights_world : (L, 3) float
        Ceiling light positions (calibrated where a ``lights`` section exists).
    side_model : CameraModel
    transport : pwb.output.transport.UdpTransport
    out_dir : Path
        Where meshes and the session report go.
    reopen : callable, optional
        ``reopen() -> Backend`` to reconnect after the backend fails.
    status : callable, optional
        ``status(workbench, frame)`` after every frame (the CLI's live status line).
    lights_now : LightState, optional
        The lights as start-up left them (settled), so the first frame is not discarded.
    view : pwb.view.server.LiveFeed, optional
        The live view (``pwb run --view``): ``view.frame(t, mode, tuio, latency_ms)`` after
        each frame's datagrams are sent, ``view.mesh(s_id, path)`` per mesh announced.
    """

    def __init__(self, backend: Backend, tracker, pointer, shadow_background: np.ndarray,
                 lights_world: np.ndarray, side_model, transport, out_dir: str | Path, *,
                 reopen=None, status=None, lights_now: LightState | None = None, view=None):
        self.backend, self.tracker, self.pointer = backend, tracker, pointer
        rig = backend.rig
        self.rig = rig
        self.machine = ModeMachine.from_rig(rig)
        limit = getattr(transport, "max_datagram_bytes", None)
        self.encoder = TuioEncoder.from_rig(rig, settings=TUIO_OUTPUT if limit is None else
                                            replace(TUIO_OUTPUT, max_datagram_bytes=int(limit)))
        self.sessions = SessionIds()
        self.transport, self.out_dir = transport, Path(out_dir)
        self.lights_world = np.asarray(lights_world, float)
        self.side_model = side_model
        self.reopen, self.status, self.view = reopen, status, view
        self.stats = RunStats()
        lib = tracker.library
        # stable ids kept in the library file; an old file without them: alphabetical
        self.class_ids = dict(getattr(lib, "class_ids", None) or
                              {n: i for i, n in enumerate(lib.names)})
        # at half resolution: the test looks for regions of 25 cm^2 or more, not edges
        bg = np.asarray(shadow_background, np.float32)[::2, ::2]
        self._inv_shadow_bg = np.where(bg > PIPELINE.lit_min, 1.0 / np.maximum(bg, 1e-6), 0.0
                                       ).astype(np.float32)
        self._lights: LightState | None = lights_now
        self.light_gain: float | None = None
        self.maintenance = None  # pwb.maintenance.Maintenance, set by pwb.startup.start
        self._settle_until = -np.inf
        self._last_t: dict[str, float] = {}
        self._last_index: dict[str, int] = {}
        self._named: set[int] = set()
        self._button_px: tuple[slice, slice] | None = None
        self._button: DeskRect | None = None
        self._stop = False
        self._failures_in_a_row = 0
        self.button_level = 0.0  # fraction of the button's pixels showing a hand

    # -- devices ---------------------------------------------------------------------------
    def _apply_lights(self, want: LightState) -> None:
        ctl = self.backend.lights
        try:
            health = getattr(ctl, "check", None)  # a serial controller's keep-alive fault
            if health is not None:
                health()
            if want == self._lights:
                return
            if want.under:
                ctl.set_under(True)
            else:
                ctl.set_under(False)
                ctl.set_ceiling(want.ceiling[0] if want.ceiling else None)
            ctl.set_side(want.side)
        except BackendError as e:  # the light controller is gone: reopen, switch again
            self._reconnect(e)
            return
        self._lights = want
        settle = self.backend.settle_s  # measured by pwb doctor, else the rig's guess
        self._settle_until = (self.stats.t_last + PIPELINE.settle_margin_s
                              + (self.rig.ceiling.settle_s if settle is None else settle))

    def _read(self, name: str) -> Frame | None:
        """The next usable frame of one camera; None for a bad, repeated or settling frame.

        StopIteration ends the run; a failing backend is reopened where possible.
        """
        try:
            frame, info = self.backend.cameras[name].read()
        except FrameError as e:
            self.stats.bad_frames += 1
            log.warning("bad frame from %s skipped: %s", name, e)
            return None
        except BackendError as e:
            self._reconnect(e)
            return None
        del info  # ground truth: never read by the pipeline
        self._failures_in_a_row = 0
        last_t = self._last_t.get(name)
        if last_t is not None and frame.timestamp <= last_t:
            self.stats.repeated += 1
            return None
        last_i = self._last_index.get(name)
        if last_i is not None and frame.index > last_i + 1:
            self.stats.dropped += frame.index - last_i - 1
        self._last_t[name], self._last_index[name] = frame.timestamp, frame.index
        self.stats.frames[name] = self.stats.frames.get(name, 0) + 1
        if self.stats.t_first is None:
            self.stats.t_first = frame.timestamp
        self.stats.t_last = max(self.stats.t_last, frame.timestamp)
        if frame.timestamp < self._settle_until:
            self.stats.discarded_settling += 1
            return None
        return frame

    def _reconnect(self, err: Exception) -> None:
        """Reopen the backend after a failure; give up (end the run) after
        ``PIPELINE.max_reconnects`` failures in a row without a good frame between them
        (a long run survives any number of separate unplugs)."""
        log.error("backend failed: %s", err)
        self._failures_in_a_row += 1
        if self.reopen is None or self._failures_in_a_row > PIPELINE.max_reconnects:
            raise StopIteration from err
        for attempt in range(PIPELINE.max_reconnects):
            time.sleep(PIPELINE.reconnect_wait_s * (attempt + 1))
            try:
                settle = self.backend.settle_s
                self.backend.close()
                self.backend = self.reopen()
                if self.backend.settle_s is None:  # the measured timing is the rig's
                    self.backend.settle_s = settle
                self.stats.reconnects += 1
                self._lights = None
                log.info("backend reconnected (%d)", self.stats.reconnects)
                return
            except BackendError as e:
                log.error("reconnect %d failed: %s", attempt + 1, e)
        raise StopIteration from err

    # -- one iteration per mode -----------------------------------------------------------
    def step(self) -> None:
        """One loop iteration. Raises StopIteration at the end of the source."""
        cmd = self.machine.command()
        if cmd.mode is Mode.CAPTURE:
            if self.view is not None:
                self.view.frame(self.stats.t_last, cmd.mode.value, None)
            self._capture()
            return
        self._apply_lights(cmd.lights)
        frame = self._read("under")
        if frame is None:
            return
        if cmd.mode is Mode.GESTURE:
            side = self._read("side")  # the side camera runs half a frame behind
            t_avail = time.perf_counter()
            obs, tuio = self._gesture(frame, side)
        else:
            t_avail = time.perf_counter()
            obs, tuio = self._object(frame)
        t0 = time.perf_counter()
        self.machine.update(obs)
        datagrams = self.encoder.update(frame.timestamp, wall_time_s=time.time(), **tuio)
        self.stats.time("encode", (time.perf_counter() - t0) * 1e3)
        self.transport.send(datagrams)
        self.stats.latency_ms.append((time.perf_counter() - t_avail) * 1e3)
        if self.view is not None:
            self.view.frame(frame.timestamp, self.machine.mode.value, tuio,
                            self.stats.latency_ms[-1])
        if self.status is not None:
            self.status(self, frame)

    def _gesture(self, frame_u: Frame, frame_s: Frame | None):
        t0 = time.perf_counter()
        rays = list(self.pointer.update(frame_u))
        if frame_s is not None:
            rays += self.pointer.update(frame_s)
        t1 = time.perf_counter()
        touching, detached = self._shadow_regions(frame_u.image)
        self.stats.time("pointing", (t1 - t0) * 1e3)
        self.stats.time("shadow_regions", (time.perf_counter() - t1) * 1e3)
        cursors, pointers = [], []
        # one session per arm (per user): the tracker's arm id, else the ray's slot
        rays_now = self.pointer.rays
        key = {k: (r.arm_id if r.arm_id > 0 else ("slot", k)) for k, r in enumerate(rays_now)}
        ok = [k for k, r in enumerate(rays_now) if r.ok]
        on_desk = [k for k in ok if rays_now[k].cursor_desk is not None
                   and self.rig.desk.contains_xy(*rays_now[k].cursor_desk[:2])]
        p_ids = self.sessions.assign("p3d", [key[k] for k in ok])
        c_ids = self.sessions.assign("2Dcur", [key[k] for k in on_desk])
        for k in ok:
            r = rays_now[k]
            pointers.append(Pointer3D(p_ids[key[k]], r.fingertip_world, r.direction_world))
            if key[k] in c_ids:
                cursors.append(TuioCursor(c_ids[key[k]], float(r.cursor_desk[0]),
                                          float(r.cursor_desk[1])))
        for r in rays:
            if r.ok:
                self.stats.rays_ok += 1
            else:
                self.stats.rays_failed[r.reason] = self.stats.rays_failed.get(r.reason, 0) + 1
        obs = Observation(frame_u.timestamp, arm_touching_border=touching,
                          detached_shadow=detached)
        self.sessions.assign("2Dobj", [])
        self.sessions.assign("2Dblb", [])
        return obs, {"objects": [], "blobs": [], "cursors": cursors, "pointers": pointers}

    def _shadow_regions(self, image: np.ndarray) -> tuple[bool, bool]:
        """(a shadow touches the image border, a shadow touches none) in a shadow frame."""
        import cv2

        ratio = image[::2, ::2] * self._inv_shadow_bg
        mask = ((ratio < PIPELINE.shadow_level) & (self._inv_shadow_bg > 0)).astype(np.uint8)
        n, lab, st, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        h, w = mask.shape
        touching = detached = False
        for i in range(1, n):
            x, y, bw, bh, area = st[i]
            if area * 4 < PIPELINE.min_shadow_px:
                continue
            if x == 0 or y == 0 or x + bw == w or y + bh == h:
                touching = True
            else:
                detached = True
        return touching, detached

    def _object(self, frame: Frame):
        t0 = time.perf_counter()
        out = self.tracker.update(frame)
        self.stats.time("objects", (time.perf_counter() - t0) * 1e3)
        if self.maintenance is not None:
            self.maintenance.under_frame(frame.image, frame.timestamp)  # a bumped camera?
        new_object = None
        objects, blobs = [], []
        outlines = None  # desk outlines of this frame's blobs, when a track needs them
        cal = self.tracker.cal
        shown = [tr for tr in out.tracks if not tr.missed]
        o_ids = self.sessions.assign("2Dobj", [tr.id for tr in shown if tr.name is not None])
        b_ids = self.sessions.assign("2Dblb", [tr.id for tr in shown if tr.name is None])
        self.sessions.assign("2Dcur", [])
        self.sessions.assign("p3d", [])
        for tr in shown:
            x, y = float(tr.position[0]), float(tr.position[1])
            if tr.name is not None:
                sid = o_ids[tr.id]
                objects.append(TuioObject(sid, self.class_ids.get(tr.name, -1), x, y,
                                          float(tr.angle or 0.0)))
                seen = self.stats.objects.setdefault(tr.id, {
                    "session_id": sid, "track": tr.id, "name": tr.name,
                    "first_t": frame.timestamp})
                seen.update(last_t=frame.timestamp, last_xy=[x, y], name=tr.name,
                            session_id=sid)
                if tr.id not in self._named and tr.stable:
                    self._named.add(tr.id)
                    outlines = outlines or self._blob_outlines(out.blobs)
                    new_object = self._footprint_rect(outlines, tr.position)
            else:
                outlines = outlines or self._blob_outlines(out.blobs)
                r = self._footprint_rect(outlines, tr.position)
                w, h = r.x1 - r.x0, r.y1 - r.y0
                blobs.append(TuioBlob(b_ids[tr.id], x, y, 0.0, w, h, w * h))
        button = self.machine.button
        if button is not self._button:
            self._button = button
            self._button_px = None if button is None else self._rect_px(button, cal)
        hand = False
        if self._button_px is not None:
            nz = self.tracker.normaliser
            sl = self._button_px
            norm = (frame.image[sl] - nz.background[sl]) * nz.inv_range[sl]
            self.button_level = float(np.mean(norm > PIPELINE.hand_level)) if norm.size else 0.0
            hand = self.button_level > PIPELINE.hand_fraction
        present = sum(1 for tr in out.tracks if not tr.missed)
        obs = Observation(frame.timestamp, objects_present=present, new_object=new_object,
                          hand_over_button=hand)
        return obs, {"objects": objects, "blobs": blobs, "cursors": [], "pointers": []}

    def _blob_outlines(self, blobs) -> list[np.ndarray]:
        """Each blob's outer contour in desk metres, (N, 2) each: mapped once per frame."""
        return [self.tracker.cal.img_to_desk(b.outer_img) for b in blobs]

    @staticmethod
    def _footprint_rect(outlines_desk: list[np.ndarray], position) -> DeskRect:
        """Bounding rectangle of the blob outline nearest ``position`` (desk metres)."""
        best, best_d = None, np.inf
        for pts in outlines_desk:
            d = np.hypot(*(pts.mean(axis=0) - position))
            if d < best_d:
                best, best_d = pts, d
        if best is None:
            x, y = position
            return DeskRect(x - 0.05, y - 0.05, x + 0.05, y + 0.05)
        lo, hi = best.min(axis=0), best.max(axis=0)
        return DeskRect(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @staticmethod
    def _rect_px(rect: DeskRect, cal) -> tuple[slice, slice]:
        corners = cal.desk_to_img(np.array([[rect.x0, rect.y0], [rect.x1, rect.y1],
                                            [rect.x0, rect.y1], [rect.x1, rect.y0]]))
        u0, v0 = np.floor(corners.min(axis=0)).astype(int)
        u1, v1 = np.ceil(corners.max(axis=0)).astype(int)
        h, w = cal.model.height, cal.model.width
        return slice(max(v0, 0), min(v1 + 1, h)), slice(max(u0, 0), min(u1 + 1, w))

    def _capture(self) -> None:
        """The 3D capture; each view's polygon made while the next light settles."""
        from pwb.reconstruction.capture import ShadowCapture, capture_shadows
        from pwb.reconstruction.export import export_mesh
        from pwb.reconstruction.reconstruct import capture_views, next_view_cfg, shadow_view

        t0 = time.perf_counter()
        self._lights = None  # the capture switches the lights itself
        model, desk_z = self.tracker.cal.model, self.rig.desk.z
        views, ratios = {}, {}  # made while the lights settle; their normalised frames

        def on_frame(k, image, _side_image):
            views[k] = shadow_view(k, image, model, desk_z=desk_z, cfg=next_view_cfg(views),
                                   ratios=ratios)

        try:
            cap = capture_shadows(self.backend, side=True, on_frame=on_frame)
        except BackendError as e:  # a device failed mid-capture: reopen, report, go on
            self._reconnect(e)
            cap = ShadowCapture(ok=False, reason=f"a device failed during the capture ({e}); "
                                "reconnected: press the button again")
        t_captured = time.perf_counter()
        if self.maintenance is not None and cap.ok:
            self.maintenance.after_capture(cap, max((r.timestamp for r in cap.reports),
                                                    default=self.stats.t_last))
        self.stats.t_last = t_now = max(self.stats.t_last, cap.t_end)
        self._last_t.clear()
        self._last_index.clear()
        entry = {"t": t_now, "ok": False, "frames_kept": len(cap.frames), "exposures":
                 dict(cap.exposures), "overlap_excess_ms": 1e3 * cap.overlap_excess_s()}
        if not cap.ok:
            entry["reason"] = cap.reason
            log.warning("capture refused: %s", cap.reason)
        else:
            result, _views = capture_views(
                views, cap.frames, model, self.lights_world, work_s=cap.work_s, ratios=ratios,
                side_frames=list(cap.side_frames.values()) or None, side_model=self.side_model,
                desk_z=desk_z, flags=cap.flags)
            if result.ok:
                sid = self._captured_object()
                paths = export_mesh(result.mesh, self.out_dir / "meshes", stem=f"object_{sid}",
                                    formats=("gltf",), report={
                                        "lights_used": list(result.views_used),
                                        "timings_ms": result.timings_ms,
                                        "capture_s": cap.duration_s})
                self.transport.send([encode_mesh(sid, str(paths["gltf"].resolve()))])
                if self.view is not None:
                    self.view.mesh(sid, paths["gltf"].resolve())
                entry.update(ok=True, session_id=sid, path=str(paths["gltf"]),
                             hull_ms=float(result.timings_ms.get("total", 0.0)),
                             faces=int(len(result.mesh.faces)),
                             volume_m3=float(result.mesh.volume))
                log.info("reconstructed object %d: %s", sid, paths["gltf"])
            else:
                entry["reason"] = result.reason
                log.warning("reconstruction refused: %s", result.reason)
        # the last frame read -> the announcement (last view, side cone, hull, export, send)
        last = cap.reports[-1].light if cap.reports else None
        entry["after_capture_ms"] = 1e3 * (time.perf_counter() - t_captured
                                           + cap.work_s.get(last, 0.0))
        self.stats.meshes.append(entry)
        self.stats.time("capture_and_hull", (time.perf_counter() - t0) * 1e3)
        self.machine.update(Observation(t_now, capture_done=True))

    def _captured_object(self) -> int:
        """The session id of the object whose button was pressed (nearest the button)."""
        button = self.machine.button
        best, best_d = 0, np.inf
        for o in self.stats.objects.values():
            if button is None or "last_xy" not in o:
                continue
            d = np.hypot(o["last_xy"][0] - button.center[0], o["last_xy"][1] - button.center[1])
            if d < best_d:
                best, best_d = o["session_id"], d
        return best

    # -- the loop ---------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the loop to end after the current iteration (signal handlers call this)."""
        self._stop = True

    def say_goodbye(self) -> None:
        """Send an empty ``alive`` for every profile, so clients drop every session (idempotent)."""
        if getattr(self, "_said_goodbye", False):
            return
        self._said_goodbye = True
        try:
            self.transport.send(self.encoder.shutdown())
        except Exception as e:  # the report matters more than the last datagram
            log.warning("could not send the final empty alive: %s", e)

    def run(self, max_frames: int | None = None) -> dict:
        """Iterate until the source ends, :meth:`stop`, or ``max_frames`` under-desk frames."""
        try:
            while not self._stop:
                if max_frames is not None and self.stats.frames["under"] >= max_frames:
                    break
                self.step()
        except StopIteration:
            log.info("source ended")
        return self.report()

    def report(self) -> dict:
        """The session report: what was seen, mode changes, per-stage latency, transport."""
        rep = self.stats.summary()
        rep["transitions"] = [{"t": tr.t, "from": tr.from_mode.value, "to": tr.to_mode.value,
                               "reason": tr.reason} for tr in self.machine.transitions]
        rep["mode"] = self.machine.mode.value
        rep["transport"] = {f"{h}:{p}": vars(s) for (h, p), s in self.transport.stats.items()}
        rep.update(tuio=self.encoder.report(), light_gain=self.light_gain)
        if self.maintenance is not None:
            rep["maintenance"] = self.maintenance.report()
        return rep

