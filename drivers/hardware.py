"""The hardware backend: OpenCV cameras and the serial light controller.

URL: ``cv:under=0,side=1,lights=/dev/ttyACM0,rig=scenes/rigs/reference.toml`` — each key
optional but ``under``. A camera is a device index or a video file; ``lights`` any pyserial
URL. Opened by ``pwb.backends.open_backend`` through the ``cv`` entry point.
"""

from __future__ import annotations

import time

from pwb.backends import Backend
from pwb.errors import BackendError
from pwb.rig import load_rig

DEFAULT_RIG = "scenes/rigs/reference.toml"


def parse_hardware_url(arg: str) -> dict[str, str]:
    """``"under=0,side=1"`` -> ``{"under": "0", "side": "1"}``; errors name the fix."""
    out = {}
    for part in filter(None, arg.split(",")):
        key, sep, value = part.partition("=")
        if not sep or key not in ("under", "side", "lights", "rig") or not value:
            raise BackendError(f"cv: cannot read {part!r}; write "
                               "cv:under=0,side=1,lights=/dev/ttyACM0,rig=scenes/rigs/x.toml")
        out[key] = value
    if "under" not in out:
        raise BackendError("cv: the under-desk camera is required, e.g. cv:under=0")
    return out


def _source(value: str) -> int | str:
    return int(value) if value.isdigit() else value


def open_hardware_backend(arg: str, **options) -> Backend:
    """Open real cameras (and the light controller when ``lights`` is given)."""
    from drivers.opencv_camera import OpenCVCamera
    from drivers.serial_lights import SerialLightController

    unknown = set(options) - {"seed"}
    if unknown:
        raise BackendError(f"cv: options {sorted(unknown)} are for the twin; hardware takes none")
    spec = parse_hardware_url(arg)
    rig = load_rig(spec.get("rig", DEFAULT_RIG))
    cams, models = {}, {}
    try:
        for name in ("under", "side"):
            if name in spec:
                cam_spec = rig.camera(name)
                src = _source(spec[name])
                size = None if isinstance(src, str) else (cam_spec.width, cam_spec.height)
                cams[name] = OpenCVCamera(src, name, size)
                models[name] = cam_spec.model()
        lights = (SerialLightController(spec["lights"], count=rig.ceiling.count)
                  if "lights" in spec else None)
    except BaseException:
        for c in cams.values():
            c.close()
        raise
    live = all(c.live for c in cams.values())  # device frames are stamped on the host clock
    period = 1.0 / rig.render.fps
    return Backend(cams, lights, models, url=f"cv:{arg}", rig=rig, frame_period=period,
                   clock=time.monotonic if live else None,
                   frame_latency_s=2 * period if live else 0.0)
