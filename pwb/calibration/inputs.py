"""What the pipeline is calibrated with: camera models and light positions, and their source.

Stage: calibration, selection. Every command and benchmark that runs the pipeline asks this
module which models to use, so that they all choose alike:

- the under-desk camera: the calibration folder's ``under`` model (``pwb calibrate``), else
  the backend's nominal model (also where the folder's was made at another resolution);
- the side camera: the folder's ``side`` section (``pwb calibrate-side``), else nominal;
- the ceiling lights: the folder's ``lights`` section (``pwb calibrate-lights``), else the
  rig's nominal positions; a section measured on another rig, or for another number of
  lights, is refused (:func:`light_positions`) or, in the live loop, replaced by the
  nominal positions with a word (:func:`live_light_positions`).

Each choice comes back with a ``source`` string saying where it came from, which the
commands print and write into their reports.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pwb.calibration.side import side_model_from, under_model_for
from pwb.calibration.store import load_calibration
from pwb.errors import ConfigError
from pwb.types import CameraModel

log = logging.getLogger(__name__)


def _has_calibration(folder: str | Path | None) -> bool:
    return folder is not None and (Path(folder) / "calibration.json").is_file()


def camera_models(folder: str | Path | None, backend, *,
                  report: Callable[[str], None] | None = None
                  ) -> tuple[CameraModel, CameraModel | None, str]:
    """Under-desk and side camera models: the calibration folder's, else the backend's
    nominal ones (also where a calibration was made at another resolution).

    Parameters
    ----------
    folder : path or None
        Calibration folder (may lack sections, or not exist).
    backend : pwb.backends.Backend
        Opened backend; its under-desk camera's size and its nominal models are read.
    report : callable(str), optional
        Where a note on a fallback goes (default: a logging warning).

    Returns
    -------
    (under, side, source) : (CameraModel, CameraModel or None, str)
    """
    report = report or log.warning
    cam = backend.cameras["under"]
    under, src = under_model_for(folder, backend.nominal_models["under"])
    if (under.width, under.height) != (cam.width, cam.height):
        report(f"note: the calibration's under-desk model is {under.width}x{under.height}, the "
               f"camera {cam.width}x{cam.height}: using the nominal model (run `pwb calibrate` "
               "at this resolution)")
        under, src = backend.nominal_models["under"], "nominal"
    side = backend.nominal_models.get("side")
    side_src = "nominal"
    if _has_calibration(folder):
        try:
            side, side_src = side_model_from(folder), "calibration"
        except ConfigError:  # no side section: the nominal side camera
            pass
    return under, side, f"under: {src}, side: {side_src}"


def light_positions(folder: str | Path | None, rig) -> tuple[np.ndarray, str]:
    """Ceiling-light positions: the calibration folder's ``lights`` section, else nominal.

    Returns
    -------
    (positions, source) : ((L, 3) float, str)
        World positions (m) of the rig's L ceiling lights.

    Raises
    ------
    ConfigError
        The section was measured on another rig, or holds another number of lights.
    """
    if _has_calibration(folder):
        sec = load_calibration(folder).sections.get("lights")
        if sec is not None and "positions" in sec.data:
            pos = np.asarray(sec.data["positions"], float)
            made_for = sec.data.get("rig")
            if made_for is not None and made_for != rig.name:
                raise ConfigError(Path(folder) / "calibration.json", "sections.lights",
                                  f"was measured on rig {made_for!r}, this is {rig.name!r}",
                                  "run `pwb calibrate-lights` on this rig")
            if pos.shape != rig.ceiling.positions.shape:
                raise ConfigError(Path(folder) / "calibration.json", "sections.lights",
                                  f"holds {len(pos)} lights, the rig has {rig.ceiling.count}",
                                  "run `pwb calibrate-lights` again for this rig")
            return pos, f"{Path(folder) / 'calibration.json'} (pwb calibrate-lights)"
    return rig.ceiling.positions, "rig nominal (no lights calibration)"


def live_light_positions(folder: str | Path | None, rig, *,
                         report: Callable[[str], None] | None = None
                         ) -> tuple[np.ndarray, str]:
    """:func:`light_positions` for the live loop: another rig's section is not fatal.

    The nominal lights work, less well; the refusal is reported and they are used.
    """
    try:
        return light_positions(folder, rig)
    except ConfigError as e:
        (report or log.warning)(f"pwb run: {e}; using the rig's nominal light positions")
        return rig.ceiling.positions, "rig nominal (the calibration's lights are another rig's)"
