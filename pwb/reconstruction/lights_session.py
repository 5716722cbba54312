"""A light-calibration session through a backend: the rod on each mark, seven shadows each.

Stage: calibration for reconstruction, the device side of :mod:`lights_calib`. The operator
(or the twin's ``calibrate_lights`` scenario) stands the calibration rod on one desk mark
after another. For each mark the session waits, under ceiling light 0 (the next where it is
dark), until the under-desk image shows a shadow, has changed from the last placement and
then stands still for :data:`STILL_S` (the rod is at its new place and the hand has left),
captures one checked shadow frame per ceiling light
(:func:`pwb.reconstruction.capture.capture_shadows`), checks the rod did not move meanwhile,
and turns each into the rod's shadow
polygon on the desk, unsmoothed and unsimplified (the rod's shadow is a thin strip; its
round end carries the measurement). :func:`run_light_calibration` then fits every light.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pwb.config import FRAME_CHECKS, RECONSTRUCTION, FrameChecks, Reconstruction
from pwb.errors import PwbError
from pwb.reconstruction.capture import capture_shadows, is_dark, settle_wait_s
from pwb.reconstruction.lights_calib import CalibrationRod, LightCalibration, calibrate_lights
from pwb.reconstruction.polygons import normalise_shadow, shadow_polygon
from pwb.reconstruction.shadow_ratio import normalise_boxed
from pwb.types import CameraModel

log = logging.getLogger(__name__)

#: The default marks (m on the desk): a 3 x 3 grid, as in ``calibrate_lights.toml``.
DEFAULT_MARKS_XY = tuple((x, y) for y in (-0.18, 0.0, 0.18) for x in (-0.25, 0.0, 0.25))
#: A 4 x 4 block has changed when its mean differs by more than this (0..1 image units).
CHANGE_LEVEL = 0.1
#: The image has moved on from the last placement when this fraction of pixels changed.
MOVED_FRACTION = 2e-3
#: ... and stands still when consecutive frames differ in fewer than this fraction.
STILL_FRACTION = 5e-4
#: How long (s, on the frames' timestamps) the image must stand still before a capture:
#: long enough that a hand setting the rod down has let go.
STILL_S = 0.3
#: A placement needs a shadow on the desk: at least this fraction of the pixels below the
#: shadow level (the rod's shadow covers ~1 % at 320x240).
MIN_SHADOW_FRACTION = 1e-3


def changed_fraction(a: np.ndarray, b: np.ndarray, level: float = CHANGE_LEVEL,
                     block_px: int = 4) -> float:
    """Fraction of ``block_px``-square blocks whose mean differs by more than ``level``
    between two (H, W) frames (block means: the sensor's noise averages out)."""
    import cv2

    a = np.asarray(a, np.float32)
    h, w = a.shape[0] // block_px, a.shape[1] // block_px
    if h == 0 or w == 0:
        raise ValueError(f"frames of {a.shape} are smaller than one {block_px}-px block")
    ma = cv2.resize(a[:h * block_px, :w * block_px], (w, h), interpolation=cv2.INTER_AREA)
    mb = cv2.resize(np.asarray(b, np.float32)[:h * block_px, :w * block_px], (w, h),
                    interpolation=cv2.INTER_AREA)
    return float(np.count_nonzero(np.abs(ma - mb) > level)) / ma.size


def shadow_fraction(image: np.ndarray, cfg: Reconstruction = RECONSTRUCTION) -> float:
    """Fraction of the frame in shadow (below ``cfg.shadow_level`` of its lit level)."""
    ratio = normalise_shadow(image, cfg=cfg)
    return float(np.count_nonzero(ratio < cfg.shadow_level)) / ratio.size


def wait_for_new_placement(backend, reference: np.ndarray | None, *, light: int = 0,
                           max_frames: int = 3000, cfg: Reconstruction = RECONSTRUCTION,
                           checks: FrameChecks = FRAME_CHECKS) -> tuple[np.ndarray, int]:
    """Wait under one ceiling light until the rod stands still at a new place.

    The light is switched on and its ramp waited out (as the capture does), then frames are
    read until one has a shadow on the desk, differs from ``reference`` (the last
    placement's frame under the same light; None for the first), and the image then stays
    unchanged for :data:`STILL_S` seconds. A light whose settled frames are dark (burnt out)
    is left for the next one.

    Returns
    -------
    (still_frame, light) : ((H, W) float32, int)
        The last still frame, and the light it was taken under.

    Raises
    ------
    PwbError
        Nothing new stood still within ``max_frames`` frames, or every light is dark.
    StopIteration
        The source ended.
    """
    ctl, under = backend.lights, backend.cameras["under"]
    wait = settle_wait_s(backend, cfg=cfg)
    period = backend.frame_period or 0.0
    tried = 0
    while tried < ctl.count:
        ctl.set_ceiling(light)
        t_on = float(backend.clock()) if backend.clock is not None else None
        prev, prev_t, still_since, seen_settled = None, 0.0, None, 0
        for _ in range(max_frames):
            f, _info = under.read()  # the info is ground truth: never read here
            if t_on is None:
                t_on = f.timestamp + period
            if f.timestamp <= t_on + wait:
                continue  # the light is still coming up
            img = f.image
            seen_settled += 1
            if seen_settled == 1 and is_dark(img, checks)[0]:
                log.warning("light %d gives dark frames (burnt out?); waiting under the next",
                            light)
                break
            new = (reference is None or changed_fraction(reference, img) > MOVED_FRACTION)
            quiet = prev is not None and changed_fraction(prev, img) < STILL_FRACTION
            if new and quiet and shadow_fraction(img, cfg) >= MIN_SHADOW_FRACTION:
                still_since = prev_t if still_since is None else still_since
                if f.timestamp - still_since >= STILL_S:
                    return img, light
            else:
                still_since = None
            prev, prev_t = img, f.timestamp
        else:
            raise PwbError(f"the rod did not stand still at a new place within {max_frames} "
                           "frames; move it to the next mark and let go (or give fewer "
                           "--marks)")
        light, tried = (light + 1) % ctl.count, tried + 1
        reference = None  # a reference under another light does not compare
    raise PwbError("every ceiling light gives dark frames; check the lamps and the "
                   "controller")


@dataclass
class RodSession:
    """What a session captured.

    Attributes
    ----------
    placements : list of dict of int to shapely MultiPolygon
        Per mark, the rod's shadow on the desk from every usable light.
    dropped : list of dict of int to tuple of str
        Per mark, the views left out and why (cut by the desk's edge, dark, ...).
    """

    placements: list
    dropped: list


def capture_rod_session(backend, model: CameraModel, marks: int, *,
                        on_mark: Callable[[int], None] | None = None,
                        cfg: Reconstruction = RECONSTRUCTION) -> RodSession:
    """Capture the rod's seven shadows at each of ``marks`` placements.

    Parameters
    ----------
    backend : Backend
        A live backend (a light controller and the under-desk camera).
    model : CameraModel
        The under-desk camera (calibrated or nominal).
    on_mark : callable, optional
        Called with the mark's index before waiting for it (to prompt the operator).

    Raises
    ------
    PwbError
        A capture was refused (an arm in view, the source ended) or nothing moved.
    """
    poly_cfg = dataclasses.replace(cfg, contour_smooth_px=0.0)  # a thin strip: no blur
    desk_z = backend.rig.desk.z if backend.rig is not None else 0.0
    out = RodSession([], [])
    reference, light = None, 0
    for j in range(marks):
        if on_mark is not None:
            on_mark(j)
        for _attempt in range(3):
            try:
                still, light = wait_for_new_placement(backend, reference, light=light, cfg=cfg)
                cap = capture_shadows(backend, cfg=cfg)
            except StopIteration:
                raise PwbError(f"the source ended after {j} of {marks} placements; use a "
                               "longer session or fewer --marks") from None
            if not cap.ok:
                raise PwbError(f"mark {j}: capture refused: {cap.reason}")
            # the rod must not have moved while the lights went round
            after = cap.frames.get(light)
            if after is not None and changed_fraction(still, after) < MOVED_FRACTION:
                break
            log.warning("mark %d: the image changed during the capture; capturing again", j)
        else:
            raise PwbError(f"mark {j}: the rod kept moving during the capture; stand it on "
                           "the mark and let go")
        regs, dropped = {}, {}
        for k, img in sorted(cap.frames.items()):
            ratio, box = normalise_boxed(img, cfg=poly_cfg)
            v = shadow_polygon(ratio, model, k, desk_z=desk_z, tol_m=0.0, cfg=poly_cfg,
                               box=box)
            flags = tuple(v.flags) + tuple(cap.flags.get(k, ()))
            if flags:
                dropped[k] = flags
            else:
                regs[k] = v.region_desk
        out.placements.append(regs)
        out.dropped.append(dropped)
        reference = cap.frames.get(light)
        log.info("mark %d: %d shadows (%d dropped)", j, len(regs), len(dropped))
    return out


def run_light_calibration(backend, model: CameraModel, *,
                          marks_xy: list | None = DEFAULT_MARKS_XY, marks: int | None = None,
                          rod: CalibrationRod | None = None,
                          on_mark: Callable[[int], None] | None = None,
                          cfg: Reconstruction = RECONSTRUCTION
                          ) -> tuple[LightCalibration, RodSession]:
    """Capture a rod session and fit every ceiling light.

    Parameters
    ----------
    marks_xy : list of (2,) float or None
        The marks the rod stands on, in order (desk metres); None: the bases are recovered
        from the shadows (then ``marks`` says how many placements; weaker, ~1.5 cm).
    rod : CalibrationRod, optional
        Default the 0.5 m x 1 cm rod of ``scenes/meshes/calibration_rod.ply``.
    """
    rod = CalibrationRod() if rod is None else rod
    if backend.rig is None:
        raise PwbError("light calibration needs the rig's nominal lights; open a backend "
                       "with a rig (twin:..., or cv:...,rig=FILE)")
    n = len(marks_xy) if marks_xy is not None else int(marks or 0)
    if n < 2:
        raise PwbError(f"light calibration needs 2 or more rod placements, got {n}; give "
                       "more --marks")
    session = capture_rod_session(backend, model, n, on_mark=on_mark, cfg=cfg)
    cal = calibrate_lights(session.placements, rod, backend.rig.ceiling.positions,
                           bases_xy=None if marks_xy is None else list(marks_xy),
                           desk_z=backend.rig.desk.z)
    return cal, session
