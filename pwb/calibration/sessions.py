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
    :func:`pwb.calibration.under.calibrate_from_frames`). Where the folder holds the
    under-desk camera's lens (``pwb calibrate-lens --camera under``) it is held and the
    boards fit only the desk pose."""
    from pwb.calibration.lens import load_lens
    from pwb.calibration.under import calibrate_from_frames, save_under
    from pwb.locks import check_writable

    check_writable(out, "calibration")  # before the session, not after it
    with open_for_calibration(url, resolution, seed) as backend:
        if backend.lights is not None:
            backend.lights.set_under(True)
        images = read_all(backend.cameras["under"])
        nominal = backend.nominal_models["under"]
        rig = getattr(backend.rig, "name", "")
    lens = load_lens(out, "under", nominal.width, nominal.height)
    fit = calibrate_from_frames(images, nominal, lens=lens)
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
    lens_source: str = ""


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
    from pwb.calibration.lens import load_lens, save_lens
    from pwb.calibration.side import calibrate_side, chessboard_corners
    from pwb.calibration.store import update_section
    from pwb.locks import check_writable

    check_writable(out, "calibration")  # before the session, not after it
    inner = (squares[0] - 1, squares[1] - 1)
    with open_backend(url) as backend:
        from pwb.calibration.side import under_model_for

        under_model, source = under_model_for(out, backend.nominal_models["under"])
        nominal_side = backend.nominal_models["side"]
        lens = load_lens(out, "side", nominal_side.width, nominal_side.height)
        intrinsic, pairs = collect_views(backend, inner)
        result = calibrate_side(intrinsic, pairs, chessboard_corners(squares, square),
                                inner, under_model, nominal_side, lens=lens)
        rig_name = getattr(backend.rig, "name", "")
    if not result.ok:
        kept = ""
        if lens is None and result.lens is not None:  # the fitted lens outlives the pose
            save_lens(out, "side", result.lens, rig=rig_name, source=url)
            kept = (f"; the lens fitted from the tilted views was kept (section 'lens_side' "
                    f"of {out}): the next `pwb calibrate-side` reuses it")
        raise PwbError(f"side calibration failed: {result.reason}{kept}")
    sec = result.section(source)
    sec.data["lens_source"] = "calibration (pwb calibrate-lens)" if lens is not None \
        else "fitted from the tilted views"
    path = update_section(out, "side", sec, rig=rig_name)
    return SideSession(result, source, path, sec.data["lens_source"])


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
    from pwb.locks import check_writable
    from pwb.reconstruction.lights_calib import CalibrationRod
    from pwb.reconstruction.lights_session import DEFAULT_MARKS_XY, run_light_calibration

    check_writable(out, "calibration")  # before the session, not after it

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


# --- a camera's lens ----------------------------------------------------------------------

#: Schemes of a backend URL (anything else given to ``calibrate-lens`` is a ``cv:`` source).
_URL_SCHEMES = ("cv:", "twin:", "replay:")


def lens_source_url(source: str) -> str:
    """A backend URL for ``pwb calibrate-lens SOURCE``.

    A URL (``cv:...``, ``twin:...``, ``replay:...``) is used as is; anything else (a device
    index or path, a video file, a folder or glob of photographs) becomes the bare camera
    ``cv:under=SOURCE,rig=none``.
    """
    if source.startswith(_URL_SCHEMES):
        return source
    if "," in source:
        raise ConfigError("SOURCE", "value", f"{source!r} holds a comma, which the cv: URL "
                          "grammar splits on", "rename the folder or file without commas")
    return f"cv:under={source},rig=none"


@dataclass(frozen=True)
class LensSession:
    """A finished lens calibration: the fit, where it was written, what was read."""

    lens: object  # pwb.calibration.lens.LensCalibration
    path: Path | None
    frames_read: int
    url: str


def collect_lens_views(camera, inner: tuple[int, int], *, every: int = 1,
                       max_views: int = 60, live_frames: int = 40,
                       live_interval_s: float = 0.5, min_move: float = 0.02,
                       on_view: Callable[[int, bool], None] | None = None):
    """Read a camera and search its frames for the board.

    A finite source (photographs, a video) is read to its end (every ``every``-th frame
    searched); a live one for ``live_frames`` frames ``live_interval_s`` apart (the
    operator moves the board between them). A found board that moved less than
    ``min_move`` of the image diagonal since the last kept one is a duplicate and skipped
    (a video dwells on each pose).

    Returns
    -------
    (views, size, frames_read) : (list of LensView, (W, H), int)
    """
    import time

    from pwb.calibration.lens import detect_views

    views: list = []
    last = None
    read = 0
    diag = float(np.hypot(camera.width, camera.height))
    live = bool(getattr(camera, "live", False))
    while len(views) < max_views and (not live or read < live_frames):
        try:
            frame, info = camera.read()
        except StopIteration:
            break
        read += 1
        if (read - 1) % every:
            continue
        label = Path(info["path"]).name if info.get("path") else f"frame {frame.index}"
        (v,) = detect_views([frame.image], inner, [label])
        if v.corners_img is not None and last is not None and \
                np.mean(np.linalg.norm(v.corners_img - last, axis=1)) < min_move * diag:
            continue
        if v.corners_img is not None:
            last = v.corners_img
        if v.corners_img is not None or not live:
            views.append(v)
        if on_view is not None:
            on_view(read, v.corners_img is not None)
        if live:
            time.sleep(live_interval_s)
    return views, (camera.width, camera.height), read


def calibrate_lens_session(source: str, out: str | Path | None = DEFAULT_CALIBRATION, *,
                           camera: str = "under", inner: tuple[int, int] = (9, 6),
                           square: float = 0.025, every: int = 1, max_views: int = 60,
                           live_frames: int = 40, live_interval_s: float = 0.5,
                           on_view: Callable[[int, bool], None] | None = None
                           ) -> LensSession:
    """Calibrate one camera's lens from chessboard views (:mod:`pwb.calibration.lens`) and
    write the folder's ``lens_<camera>`` section (``out=None``: write nothing).

    Parameters
    ----------
    source : str
        A backend URL, or a device, video file, folder or glob (:func:`lens_source_url`).
    camera : str
        The rig camera the lens belongs to (``under`` or ``side``); with a bare source it
        names the section only.
    inner : (cols, rows)
        The board's inner corners, as OpenCV counts them.
    square : float
        Square side (m).

    Raises
    ------
    PwbError
        The source cannot be opened, or the fit is refused (with what to do).
    """
    from pwb.backends import open_backend
    from pwb.calibration.lens import fit_lens, save_lens
    from pwb.locks import check_writable

    if out is not None:
        check_writable(out, "calibration")  # before the session, not after it
    url = lens_source_url(source)
    bare = url != source
    with open_backend(url) as backend:
        name = "under" if bare else camera
        cam = backend.cameras.get(name)
        if cam is None:
            raise BackendError(f"{url}: no {name!r} camera; name one of "
                               f"{sorted(backend.cameras)} with --camera")
        views, size, read = collect_lens_views(
            cam, inner, every=every, max_views=max_views, live_frames=live_frames,
            live_interval_s=live_interval_s, on_view=on_view)
        rig = getattr(backend.rig, "name", "") if backend.rig is not None else ""
    if not views:
        raise PwbError(f"{source}: no frames were read")
    lens = fit_lens(views, inner, square, size)
    path = save_lens(out, camera, lens, rig=rig, source=source) if out is not None else None
    return LensSession(lens, path, read, url)
