"""Shadow capture through the light-controller protocol: each ceiling light in turn.

Stage: reconstruction, first step (paper section 7: about a second to capture). For each
light: switch it on (``LightController.set_ceiling(k)``, which turns the others off), wait
for it to settle, grab a frame, check it, switch the next one. Waiting is by reading and
discarding frames: a frame counts as settled when its exposure time is later than the
switch plus ``settle_s`` and the margin (and the backend's frame latency: frames in flight).
The switch time is the backend's clock right after the command returned; a backend without
a clock has it guessed (no earlier than the newest exposure seen before it, ``t_seen``),
and then the first frame after a switch is always discarded as well.

Every kept frame is checked:

- **dark** (99th percentile below ``FrameChecks.dark_p99``): the light is burnt out or
  unplugged; reported, and that view is dropped (the hull may still have enough views);
- **arm in view**: a shadow touches the image's top row (the desk's front edge, where the
  user stands, paper section 6); the frame is retaken up to ``Reconstruction.arm_retries``
  times, after which the capture is refused with the reason.

With ``side=True`` the side spotlight is on and, after each light's under-desk frame, the
side camera is read until it too delivers a settled frame; the frame kept per light feeds
the side silhouette (:mod:`pwb.reconstruction.side`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pwb.backends import Backend
from pwb.config import FRAME_CHECKS, RECONSTRUCTION, FrameChecks, Reconstruction
from pwb.errors import BackendError
from pwb.reconstruction.polygons import normalise_shadow

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameReport:
    """What happened to one light's frame."""

    light: int
    status: str  # "ok", "dark", "arm_in_view"
    index: int
    timestamp: float
    p99: float
    attempts: int
    discarded: int


@dataclass
class ShadowCapture:
    """Frames of one capture and what the checks found.

    Attributes
    ----------
    frames : dict of int to (H, W) float32
        Shadow frame per ceiling light (dark ones included, flagged).
    side_frames : dict of int to (H, W) float32
        Side-camera frame per light (empty unless ``side=True``).
    reports : list of FrameReport
    flags : dict of int to tuple of str
        Per-light problems (``"dark"``); these views must be dropped.
    ok : bool
        False when the capture was refused (``reason`` says why and what to do).
    reason : str
    duration_s : float
        Backend time from the first switch to the last frame kept.
    """

    frames: dict[int, np.ndarray] = field(default_factory=dict)
    side_frames: dict[int, np.ndarray] = field(default_factory=dict)
    reports: list[FrameReport] = field(default_factory=list)
    flags: dict[int, tuple[str, ...]] = field(default_factory=dict)
    ok: bool = True
    reason: str = ""
    duration_s: float = 0.0
    wall_s: float = 0.0
    #: Frames read per camera (discarded, retaken and kept), e.g. ``{"under": 7, ...}``.
    exposures: dict[str, int] = field(default_factory=dict)
    #: Each light's switch time on the frames' timebase (s).
    switch_t: dict[int, float] = field(default_factory=dict)
    #: Wall time (s) of ``on_frame`` per light (see :func:`capture_shadows`).
    work_s: dict[int, float] = field(default_factory=dict)
    #: Exposure time of the last frame read (s, the frames' timebase).
    t_end: float = 0.0

    @property
    def dark_lights(self) -> list[int]:
        return [r.light for r in self.reports if r.status == "dark"]

    def overlap_excess_s(self) -> float:
        """Of the work done on each view while the next light settled (:attr:`work_s`),
        what ran past that light's kept frame (s): on hardware the cameras' clock runs on
        meanwhile. The last light's work comes after the capture and is not counted."""
        excess = 0.0
        kept = {r.light: r.timestamp for r in self.reports}
        order = [r.light for r in self.reports]
        for k, nxt in zip(order, order[1:], strict=False):
            gap = kept[nxt] - self.switch_t.get(nxt, kept[nxt])
            excess += max(0.0, self.work_s.get(k, 0.0) - gap)
        return excess


def is_dark(image: np.ndarray, checks: FrameChecks = FRAME_CHECKS) -> tuple[bool, float]:
    """A frame whose 99th percentile is below ``checks.dark_p99``: (dark?, p99)."""
    p99 = float(np.percentile(np.asarray(image)[::2, ::2], 99))
    return p99 < checks.dark_p99, p99


def arm_in_view(image: np.ndarray, *, cfg: Reconstruction = RECONSTRUCTION) -> bool:
    """A shadow touches the image's top row (the desk's front edge): an arm is over the desk.

    Parameters
    ----------
    image : (H, W) float
        A shadow frame (one ceiling light on).
    """
    top = normalise_shadow(image, cfg=cfg)[0]
    return int(np.count_nonzero(top < cfg.shadow_level)) >= cfg.arm_border_px


def settle_wait_s(backend: Backend, settle_s: float | None = None, *,
                  cfg: Reconstruction = RECONSTRUCTION) -> float:
    """How long after a switch (s, on the frames' timebase) a frame counts as settled.

    Where the settle time was measured on this rig's frames (``backend.settle_s``, from
    ``pwb doctor --backend``): that figure plus the config's margin (it already holds the
    frames' latency). Otherwise the light's ramp (``settle_s``, default the rig's
    ``ceiling_lights.settle_s``), the margin, and the backend's frame latency (frames
    stamped later than their exposure began, a device's buffering, wait that much longer).
    An explicit ``settle_s`` wins over both.
    """
    measured = getattr(backend, "settle_s", None)
    if settle_s is None and measured is not None:
        return float(measured) + cfg.settle_margin_s
    if settle_s is None:
        rig = backend.rig
        settle_s = float(rig.ceiling.settle_s) if rig is not None else 0.1
    return settle_s + cfg.settle_margin_s + float(backend.frame_latency_s)


def _averaged(image: np.ndarray, read, cam, n: int) -> np.ndarray:
    """``image`` averaged with the camera's next ``n - 1`` frames (``read(cam)``), float32;
    ``image`` itself for ``n <= 1``. The light is settled: the frames differ by their noise
    only, which the mean cuts by ``sqrt(n)``."""
    if n <= 1:
        return image
    acc = np.asarray(image, np.float32).copy()
    for _ in range(n - 1):
        acc += np.asarray(read(cam).image, np.float32)
    acc /= np.float32(n)
    return acc


def capture_shadows(backend: Backend, *, lights: list[int] | None = None, side: bool = False,
                    settle_s: float | None = None, max_frames_per_light: int = 30,
                    cfg: Reconstruction = RECONSTRUCTION, checks: FrameChecks = FRAME_CHECKS,
                    on_frame: Callable[[int, np.ndarray, np.ndarray | None], None] | None = None
                    ) -> ShadowCapture:
    """Switch each ceiling light on in turn and grab one settled, checked frame (the mean
    of ``cfg.frames_averaged`` consecutive settled frames).

    Each camera is read until it delivers a frame exposed ``settle_wait_s`` after the switch
    (the under-desk camera first, then the side camera); the next light is switched as soon
    as both have one. Where the backend has a clock (``backend.clock``: the switch time is
    known on the frames' timebase, ``frame_latency_s`` covers frames in flight) the first
    such frame is kept; without one the switch time is a guess and the first frame after it
    is always discarded.

    Parameters
    ----------
    backend : Backend
        Needs ``cameras["under"]`` and a light controller (``cameras["side"]`` for
        ``side=True``).
    lights : list of int, optional
        Which lights (default all of ``backend.lights.count``).
    settle_s : float, optional
        Ramp time of a switched light; default the rig's ``ceiling_lights.settle_s``.
    max_frames_per_light : int
        Give up on a light whose frames never settle after this many reads.
    on_frame : callable, optional
        ``on_frame(k, image, side_image)`` for each light's kept frames, called right after
        the next light was switched (the last one's after the loop): work on a view while
        the next light settles. Its wall time per light is ``ShadowCapture.work_s``.

    Returns
    -------
    ShadowCapture
        ``ok=False`` with the reason when refused (arm in view, source ended).

    Raises
    ------
    BackendError
        The backend has no light controller (a replay cannot switch lights).
    """
    ctl = backend.lights
    if ctl is None:
        raise BackendError(f"{backend.url or 'this backend'} cannot switch lights; capture "
                           "needs a live backend (twin:... or hardware)")
    under = backend.cameras.get("under")
    if under is None:
        raise BackendError(f"{backend.url or 'this backend'} has no under-desk camera; the "
                           "shadows are captured by it: open a backend that has one")
    side_cam = backend.cameras.get("side") if side else None
    if side and side_cam is None:
        raise BackendError("side=True needs a side camera and this backend has none: open "
                           "one with a side camera, or capture without the side silhouette")
    wait = settle_wait_s(backend, settle_s, cfg=cfg)
    lights = list(range(ctl.count)) if lights is None else list(lights)
    if not lights:
        raise ValueError("capture_shadows: lights is empty; name at least one ceiling light "
                         "(or pass None for all)")
    out = ShadowCapture()
    t_wall = time.perf_counter()
    t_seen = -np.inf
    t_first = None
    t_last = 0.0
    clocked = backend.clock is not None
    pending = None  # (light, image, side image) for on_frame, once the next light is on

    def read(cam):
        nonlocal t_seen
        f, _info = cam.read()  # info is ground truth: never read here
        t_seen = max(t_seen, f.timestamp)
        out.exposures[cam.name] = out.exposures.get(cam.name, 0) + 1
        return f

    def settled_frame(cam, k, t_switch, discarded):
        """The first frame of ``cam`` exposed ``wait`` after ``t_switch`` (and, without a
        clock, not the first one read); (frame, frames discarded) or (None, n)."""
        while True:
            f = read(cam)
            if f.timestamp > t_switch + wait and (clocked or discarded > 0):
                return f, discarded
            discarded += 1
            if discarded > max_frames_per_light:
                out.ok, out.reason = False, (
                    f"light {k}: frames never settled after {discarded} reads; check "
                    "the controller and the rig's ceiling_lights.settle_s")
                return None, discarded

    def run_pending():
        nonlocal pending
        if pending is not None and on_frame is not None:
            t0 = time.perf_counter()
            on_frame(*pending)
            out.work_s[pending[0]] = time.perf_counter() - t0
        pending = None

    try:
        if side_cam is not None:
            ctl.set_side(True)
        if not clocked:  # pre-roll: learn the backend's clock before the first switch
            read(under)
            if side_cam is not None:
                read(side_cam)
        for k in lights:
            ctl.set_ceiling(k)
            # when the switch happened, on the cameras' timebase: the backend's clock right
            # after the controller returned (a serial controller returns on its reply); a
            # backend without one: one frame period after the last frame seen, since the
            # command goes out after that frame was read
            t_switch = (float(backend.clock()) if clocked
                        else t_seen + (backend.frame_period or 0.0))
            t_first = t_switch if t_first is None else t_first
            out.switch_t[k] = t_switch
            run_pending()
            discarded, attempts = 0, 0
            while True:
                f, discarded = settled_frame(under, k, t_switch, discarded)
                if f is None:
                    return out
                attempts += 1
                if arm_in_view(f.image, cfg=cfg) and not is_dark(f.image, checks)[0]:
                    if attempts <= cfg.arm_retries:
                        log.info("light %d: an arm is in view, retaking", k)
                        continue
                    out.reports.append(FrameReport(k, "arm_in_view", f.index, f.timestamp,
                                                   float(np.percentile(f.image, 99)), attempts,
                                                   discarded))
                    out.ok, out.reason = False, (
                        f"light {k}: a shadow touches the desk's front edge in {attempts} "
                        "frames (an arm over the desk, or an object at the front edge); "
                        "ask the user to step back, then capture again")
                    return out
                frame = f
                break
            image = _averaged(frame.image, read, under, cfg.frames_averaged)
            side_frame = None
            if side_cam is not None:
                side_frame, discarded = settled_frame(side_cam, k, t_switch, discarded)
                if side_frame is None:
                    return out
            dark, p99 = is_dark(image, checks)
            status = "dark" if dark else "ok"
            if dark:
                log.warning("light %d gives a dark frame (p99 %.4f): burnt out?", k, p99)
                out.flags[k] = ("dark",)
            out.reports.append(FrameReport(k, status, frame.index, frame.timestamp, p99, attempts,
                                           discarded))
            out.frames[k] = image
            if side_frame is not None:
                out.side_frames[k] = side_frame.image
            t_last = max(frame.timestamp, side_frame.timestamp if side_frame is not None
                         else frame.timestamp)
            pending = (k, image, None if side_frame is None else side_frame.image)
        run_pending()
    except StopIteration:
        out.ok, out.reason = False, ("the source ended during the capture; use a longer "
                                     "scenario or a live backend")
        return out
    finally:
        ctl.set_ceiling(None)
        if side_cam is not None:
            ctl.set_side(False)
        out.wall_s = time.perf_counter() - t_wall
        out.t_end = float(t_seen) if np.isfinite(t_seen) else 0.0
    out.duration_s = float(t_last - (t_first if t_first is not None else 0.0))
    return out
