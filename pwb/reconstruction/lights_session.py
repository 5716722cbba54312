"""A light-calibration session through a backend: the rod on each mark, seven shadows each.

Stage: calibration for reconstruction, the device side of :mod:`lights_calib`. The operator
(or the twin's ``calibrate_lights`` scenario) stands the calibration rod on one desk mark
after another. For each mark the session waits, under ceiling light 0, until the
under-desk image has changed from the last placement and then stands still (the rod is at
its new place and the hand has left), captures one checked shadow frame per ceiling light
(:func:`pwb.reconstruction.capture.capture_shadows`) and turns each into the rod's shadow
polygon on the desk, unsmoothed and unsimplified (the rod's shadow is a thin strip; its
round end carries the measurement). :func:`run_light_calibration` then fits every light.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.errors import PwbError
from pwb.reconstruction.capture import capture_shadows
from pwb.reconstruction.lights_calib import CalibrationRod, LightCalibration, calibrate_lights
from pwb.reconstruction.polygons import normalise_shadow, shadow_polygon
from pwb.types import CameraModel

log = logging.getLogger(__name__)

#: The default marks (m on the desk): a 3 x 3 grid, as in ``calibrate_lights.toml``.
DEFAULT_MARKS_XY = tuple((x, y) for y in (-0.18, 0.0, 0.18) for x in (-0.25, 0.0, 0.25))
#: A pixel has changed when it differs by more than this (0..1 image units).
CHANGE_LEVEL = 0.15
#: The image has moved on from the last placement when this fraction of pixels changed.
MOVED_FRACTION = 2e-3
#: ... and stands still when consecutive frames differ in fewer than this fraction.
STILL_FRACTION = 5e-4
#: Still frames in a row before a placement is captured.
STILL_FRAMES = 2


def changed_fraction(a: np.ndarray, b: np.ndarray, level: float = CHANGE_LEVEL) -> float:
    """Fraction of pixels where two (H, W) frames differ by more than ``level``."""
    return float(np.count_nonzero(np.abs(np.asarray(a, np.float32) - b) > level)) / a.size


def wait_for_new_placement(backend, reference: np.ndarray | None, *,
                           max_frames: int = 3000) -> None:
    """Read under-desk frames under ceiling light 0 until the image has moved on from
    ``reference`` (None: any image) and stood still for :data:`STILL_FRAMES` frames.

    Raises
    ------
    PwbError
        Nothing moved within ``max_frames`` frames.
    StopIteration
        The source ended.
    """
    backend.lights.set_ceiling(0)
    under = backend.cameras["under"]
    prev, still = None, 0
    for _ in range(max_frames):
        f, _info = under.read()  # the info is ground truth: never read here
        img = f.image
        if prev is not None:
            quiet = changed_fraction(prev, img) < STILL_FRACTION
            moved = reference is None or changed_fraction(reference, img) > MOVED_FRACTION
            still = still + 1 if (quiet and moved) else 0
            if still >= STILL_FRAMES:
                return
        prev = img
    raise PwbError(f"the rod did not move to a new place within {max_frames} frames; move it "
                   "to the next mark (or stop with fewer marks: --marks)")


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
    reference = None
    for j in range(marks):
        if on_mark is not None:
            on_mark(j)
        try:
            wait_for_new_placement(backend, reference)
            cap = capture_shadows(backend, cfg=cfg)
        except StopIteration:
            raise PwbError(f"the source ended after {j} of {marks} placements; use a longer "
                           "session or fewer --marks") from None
        if not cap.ok:
            raise PwbError(f"mark {j}: capture refused: {cap.reason}")
        regs, dropped = {}, {}
        for k, img in sorted(cap.frames.items()):
            v = shadow_polygon(normalise_shadow(img, cfg=poly_cfg), model, k, desk_z=desk_z,
                               tol_m=0.0, cfg=poly_cfg)
            flags = tuple(v.flags) + tuple(cap.flags.get(k, ()))
            if flags:
                dropped[k] = flags
            else:
                regs[k] = v.region_desk
        out.placements.append(regs)
        out.dropped.append(dropped)
        reference = cap.frames.get(0)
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
