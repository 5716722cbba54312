"""Calibration sessions played through a backend: under-desk, side camera and lights.

Stage: calibration, driving. Each function opens a backend by URL (the twin playing a
calibration scenario, a recording, or hardware), reads the session's frames, fits, and
writes its section of the calibration folder atomically. The command line
(``pwb calibrate``, ``pwb calibrate-side``, ``pwb calibrate-lights``) and the first-run
calibration (:mod:`pwb.calibration.first_run`) both call these; nothing here prints.

A fit that fails raises :class:`~pwb.errors.PwbError` with the reason; nothing is written.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pwb.errors import BackendError, ConfigError, PwbError

log = logging.getLogger(__name__)

DEFAULT_CALIBRATION = Path("calibration")
DEFAULT_UNDER_SCENARIO = "scenes/scenarios/calibrate.toml"
DEFAULT_SIDE_SCENARIO = "scenes/scenarios/calibrate_side.toml"
DEFAULT_LIGHTS_SCENARIO = "scenes/scenarios/calibrate_lights.toml"


def open_for_calibration(url: str, resolution: tuple[int, int] | None = None, seed: int = 0):
    """Open ``url`` for a calibration session (on the twin: seeded, with sensor realism)."""
    from pwb.backends import open_backend

    opts: dict = {"seed": seed}
    if resolution:
        opts["resolution"] = resolution
    if url.startswith("twin:"):
        opts["realism"] = True
    return open_backend(url, **opts)


def read_all(camera, limit: int = 10_000) -> list[np.ndarray]:
    """Every frame image of a finite camera (a scenario, a recording) until it ends.

    Returns
    -------
    images : list of (H, W) arrays
        In the order read; the info (truth) beside each frame is never read.
    """
    out = []
    for _ in range(limit):
        try:
            frame, _info = camera.read()
        except StopIteration:
            break
        out.append(frame.image)
    return out


# --- under-desk ---------------------------------------------------------------------------

@dataclass(frozen=True)
class UnderSession:
    """A finished under-desk calibration: the fit, where it was written, frame counts."""

    calibration: object  # pwb.calibration.under.UnderCalibration
    counts: dict
    path: Path


def calibrate_under_session(url: str = f"twin:{DEFAULT_UNDER_SCENARIO}",
                            out: str | Path = DEFAULT_CALIBRATION, *,
                            resolution: tuple[int, int] | None = None,
                            seed: int = 0) -> UnderSession:
    """Play the under-desk calibration (empty desk, white card, chessboards on the glass)
    and write the folder's ``under`` section (see
    :func:`pwb.calibration.under.calibrate_from_frames`)."""
    from pwb.calibration.under import calibrate_from_frames, save_under

    with open_for_calibration(url, resolution, seed) as backend:
        if backend.lights is not None:
            backend.lights.set_under(True)
        images = read_all(backend.cameras["under"])
        nominal = backend.nominal_models["under"]
        rig = getattr(backend.rig, "name", "")
    fit = calibrate_from_frames(images, nominal)
    if not fit.ok:
        raise PwbError(f"calibration failed: {fit.reason} (frames: {fit.counts})")
    path = save_under(out, fit.calibration, rig)
    return UnderSession(fit.calibration, fit.counts, path)


# --- side camera --------------------------------------------------------------------------

def parse_squares(text: str) -> tuple[int, int]:
    """``"7x5"`` -> ``(7, 5)``: a chessboard's squares, columns by rows."""
    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError("--squares", "value", f"{text!r} is not COLSxROWS",
                          "write e.g. --squares 7x5") from None
    return c, r


def collect_views(backend, inner: tuple[int, int], *, every: int = 1):
    """Read a calibration session: side views, and (reflection, side) pairs on the glass.

    Only every ``every``-th frame of a camera is searched for the board (a placement lasts
    several frames; the search is the slow part).

    Returns
    -------
    intrinsic : list of (H, W) float32
        Side frames in which the board was found.
    pairs : list of ((H, W), (H', W'))
        Each under-desk reflection frame with the board, with the next side frame that
        shows the board.
    """
    from pwb.calibration.side import detect_corners

    intrinsic, pairs = [], []
    pending = None
    k = -1
    under, side = backend.cameras["under"], backend.cameras.get("side")
    if side is None:
        raise BackendError("this backend has no side camera; open one that has")
    while True:
        try:
            fu, _ = under.read()
            lu = backend.lights.state() if backend.lights is not None else None
            fs, _ = side.read()
            ls = backend.lights.state() if backend.lights is not None else None
        except StopIteration:
            break
        k += 1
        if k % every:
            continue
        if lu is None or lu.under:
            if detect_corners(fu.image, inner) is not None:
                pending = fu.image
        if (ls is None or (ls.ceiling and not ls.under)) and \
                detect_corners(fs.image, inner) is not None:
            intrinsic.append(fs.image)
            if pending is not None:
                pairs.append((pending, fs.image))
                pending = None
    return intrinsic, pairs


@dataclass(frozen=True)
class SideSession:
    """A finished side calibration: the fit, the under model's source, where it was written."""

    result: object  # pwb.calibration.side.SideCalibration
    under_source: str
    path: Path


def calibrate_side_session(url: str = f"twin:{DEFAULT_SIDE_SCENARIO}",
                           out: str | Path = DEFAULT_CALIBRATION, *,
                           squares: tuple[int, int] = (7, 5),
                           square: float = 0.06) -> SideSession:
    """Play the side calibration (boards before the side camera, then on the glass seen by
    both cameras) and write the folder's ``side`` section (:mod:`pwb.calibration.side`).

    Parameters
    ----------
    squares : (int, int)
        The chessboard's squares, columns by rows (its inner corners are one fewer each).
    square : float
        Side of one square (m).
    """
    from pwb.backends import open_backend
    from pwb.calibration.side import calibrate_side, chessboard_corners
    from pwb.calibration.store import update_section

    inner = (squares[0] - 1, squares[1] - 1)
    with open_backend(url) as backend:
        from pwb.calibration.side import under_model_for

        under_model, source = under_model_for(out, backend.nominal_models["under"])
        intrinsic, pairs = collect_views(backend, inner)
        result = calibrate_side(intrinsic, pairs, chessboard_corners(squares, square),
                                inner, under_model, backend.nominal_models["side"])
        rig_name = getattr(backend.rig, "name", "")
    if not result.ok:
        raise PwbError(f"side calibration failed: {result.reason}")
    path = update_section(out, "side", result.section(source), rig=rig_name)
    return SideSession(result, source, path)


# --- ceiling lights -----------------------------------------------------------------------

@dataclass(frozen=True)
class LightsSession:
    """A light calibration: the fit, the rod session, the rig, where it was written (None
    where the fit failed and nothing was written)."""

    calibration: object  # pwb.reconstruction.lights_calib.LightCalibration
    session: object  # pwb.reconstruction.lights_session.RodSession
    rig: object
    path: Path | None


def calibrate_lights_session(url: str = f"twin:{DEFAULT_LIGHTS_SCENARIO}",
                             out: str | Path = DEFAULT_CALIBRATION, *,
                             marks_xy: list[tuple[float, float]] | None = None,
                             n_recover: int | None = None,
                             rod=None,
                             on_mark: Callable[[int], None] | None = None,
                             report: Callable[[str], None] | None = None) -> LightsSession:
    """Play a rod session (:mod:`pwb.reconstruction.lights_session`), fit every ceiling
    light and, where the fit holds, write the folder's ``lights`` section.

    Parameters
    ----------
    marks_xy : list of (x, y), optional
        The rod's marks on the desk in order (m); default the twin scenario's 3 x 3 grid.
    n_recover : int, optional
        Instead of marks: this many placements whose bases are found from the shadows.
    rod : CalibrationRod, optional
        The rod (default 0.5 m tall, 1 cm radius).
    on_mark : callable(int), optional
        Called before each placement (to prompt the operator).
    report : callable(str), optional
        Where notes go (default: logging).

    Returns
    -------
    LightsSession
        ``path`` is None where ``calibration.ok`` is False (nothing was written).
    """
    from pwb.backends import open_backend
    from pwb.calibration.inputs import camera_models
    from pwb.calibration.store import Section, update_section
    from pwb.reconstruction.lights_calib import CalibrationRod
    from pwb.reconstruction.lights_session import DEFAULT_MARKS_XY, run_light_calibration

    if marks_xy is None and n_recover is None:
        marks_xy = list(DEFAULT_MARKS_XY)
    rod = rod or CalibrationRod(0.5, 0.01)
    with open_backend(url) as backend:
        if backend.lights is None:
            raise PwbError(f"{url}: this backend cannot switch lights; calibrate on a "
                           "live backend (twin:... or hardware)")
        model, _side, model_source = camera_models(out, backend, report=report)  # size checked
        from pwb.bringup import use_light_timing

        use_light_timing(backend, out)  # the settle time pwb doctor measured, if any
        cal, session = run_light_calibration(backend, model, marks_xy=marks_xy,
                                             marks=n_recover, rod=rod, on_mark=on_mark)
        rig = backend.rig
    if not cal.ok:
        return LightsSession(cal, session, rig, None)
    nominal = rig.ceiling.positions
    sec = Section({"positions": cal.positions.tolist(), "nominal": nominal.tolist(),
                   "rig": rig.name,
                   "shift_m": cal.shift_m.tolist(), "residual_m": cal.residual_m.tolist(),
                   "rod": {"height_m": rod.height_m, "radius_m": rod.radius_m},
                   "marks_xy": None if marks_xy is None else [list(m) for m in marks_xy],
                   "placements": len(session.placements),
                   "views_dropped": [{str(k): list(v) for k, v in d.items()}
                                     for d in session.dropped],
                   "under_model_source": model_source, "source": url})
    path = update_section(out, "lights", sec, rig=rig.name)
    return LightsSession(cal, session, rig, path)
