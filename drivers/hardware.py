"""The hardware backend: OpenCV cameras and the serial light controller.

URL grammar (``cv:`` then comma-separated ``key=value``; only ``under`` is required)::

    cv:under=SOURCE[,side=SOURCE][,lights=PYSERIAL_URL][,rig=RIG.toml|none]
      [,CAM.fps=HZ][,CAM.exposure=V][,CAM.gain=V][,CAM.size=WxH]      CAM: under or side

SOURCE is a device index (``0``) or path (``/dev/video2``), a stream URL, a video file, a
folder of photographs or a glob of them (quote it in the shell; see
:mod:`drivers.opencv_camera`). ``lights`` is any pyserial URL. ``rig=none`` opens the
cameras bare (no rig, no nominal models: for lens calibration of a camera not yet in a
rig).

**The camera model is checked against the frames delivered.** A device is asked for the
rig's resolution (or ``CAM.size``); whatever the source then delivers (measured on its
first frame) must be the rig camera's size, or the same aspect ratio at another scale, in
which case the nominal model is scaled exactly (focal length and principal point; the
distortion terms are in normalised coordinates and stay). Any other size is refused at
open, naming both sizes. Colour sources are converted to grey; 8- and 16-bit frames are
taken, other depths refused (:func:`drivers.opencv_camera.to_float_grey`).

Opened by ``pwb.backends.open_backend`` through the ``cv`` entry point.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from pwb.backends import Backend
from pwb.errors import BackendError
from pwb.rig import load_rig
from pwb.types import CameraModel

log = logging.getLogger(__name__)

DEFAULT_RIG = "scenes/rigs/reference.toml"
_CAMERAS = ("under", "side")
_CAMERA_KEYS = ("fps", "exposure", "gain", "size")
_EXAMPLE = "cv:under=0,side=1,lights=/dev/ttyACM0,rig=scenes/rigs/x.toml,under.fps=60"


def parse_hardware_url(arg: str) -> dict[str, str]:
    """``"under=0,side=1"`` -> ``{"under": "0", "side": "1"}``; errors name the fix."""
    out = {}
    for part in filter(None, arg.split(",")):
        key, sep, value = part.partition("=")
        cam, dot, setting = key.partition(".")
        known = key in (*_CAMERAS, "lights", "rig") or (
            dot and cam in _CAMERAS and setting in _CAMERA_KEYS)
        if not sep or not known or not value:
            raise BackendError(f"cv: cannot read {part!r}; write {_EXAMPLE} (camera settings: "
                               f"{', '.join('CAM.' + k for k in _CAMERA_KEYS)})")
        out[key] = value
    if "under" not in out:
        raise BackendError("cv: the under-desk camera is required, e.g. cv:under=0")
    return out


def _number(spec: dict, key: str) -> float | None:
    if key not in spec:
        return None
    try:
        return float(spec[key])
    except ValueError:
        raise BackendError(f"cv: {key}={spec[key]!r} is not a number") from None


def camera_controls(spec: dict, name: str, rig_size: tuple[int, int] | None):
    """The :class:`~drivers.opencv_camera.CameraControls` a URL asks of camera ``name``."""
    from drivers.opencv_camera import CameraControls

    size = rig_size
    if f"{name}.size" in spec:
        try:
            w, h = (int(v) for v in spec[f"{name}.size"].lower().split("x"))
        except ValueError:
            raise BackendError(f"cv: {name}.size={spec[f'{name}.size']!r} is not WxH, e.g. "
                               "640x480") from None
        size = (w, h)
    return CameraControls(size[0] if size else None, size[1] if size else None,
                          _number(spec, f"{name}.fps"), _number(spec, f"{name}.exposure"),
                          _number(spec, f"{name}.gain"))


def scaled_model(model: CameraModel, width: int, height: int) -> CameraModel:
    """``model`` for frames of ``width x height`` when that is an exact rescale, else refuse.

    Raises
    ------
    BackendError
        Another aspect ratio: naming the model's size and the frames'.
    """
    if (width, height) == (model.width, model.height):
        return model
    s = width / model.width
    if abs(height / model.height - s) > 1e-9:
        raise BackendError(
            f"camera {model.name!r} delivers {width}x{height} frames, its model (the rig) is "
            f"{model.width}x{model.height}, another aspect ratio: set the rig camera's "
            f"resolution to {width}x{height} (and calibrate it), or the camera's to "
            f"{model.width}x{model.height} (cv:...,{model.name}.size="
            f"{model.width}x{model.height})")
    K = model.K.copy()
    K[0, 0] *= s
    K[1, 1] *= s
    K[0, 2] = (K[0, 2] + 0.5) * s - 0.5  # pixel-centre convention
    K[1, 2] = (K[1, 2] + 0.5) * s - 0.5
    log.info("camera %r: frames %dx%d, model %dx%d scaled by %g", model.name, width, height,
             model.width, model.height, s)
    return CameraModel(K, np.asarray(model.dist, float).copy(), model.T_world_cam.copy(),
                       width, height, model.name)


def open_hardware_backend(arg: str, **options) -> Backend:
    """Open real cameras (and the light controller when ``lights`` is given)."""
    from drivers.opencv_camera import OpenCVCamera
    from drivers.serial_lights import SerialLightController

    unknown = set(options) - {"seed"}
    if unknown:
        raise BackendError(f"cv: options {sorted(unknown)} are for the twin; hardware takes none")
    spec = parse_hardware_url(arg)
    bare = spec.get("rig", "").lower() == "none"
    rig = None if bare else load_rig(spec.get("rig", DEFAULT_RIG))
    if bare and "lights" in spec:
        raise BackendError("cv: lights need a rig (the number of ceiling lights); drop "
                           "rig=none or the lights")
    period = 1.0 / (rig.render.fps if rig is not None else 30.0)
    cams, models = {}, {}
    try:
        for name in _CAMERAS:
            if name not in spec:
                continue
            cam_spec = rig.camera(name) if rig is not None else None
            size = (cam_spec.width, cam_spec.height) if cam_spec is not None else None
            cam = OpenCVCamera(spec[name], name, camera_controls(spec, name, size),
                               period=period)
            cams[name] = cam
            if cam_spec is not None:
                models[name] = scaled_model(cam_spec.model(), cam.width, cam.height)
        lights = (SerialLightController(spec["lights"], count=rig.ceiling.count)
                  if "lights" in spec else None)
    except BaseException:
        for c in cams.values():
            c.close()
        raise
    live = all(c.live for c in cams.values())  # device frames are stamped on the host clock
    return Backend(cams, lights, models, url=f"cv:{arg}", rig=rig, frame_period=period,
                   clock=time.monotonic if live else None,
                   frame_latency_s=2 * period if live else 0.0)
