"""Real cameras through OpenCV: a device, a stream, a video file, or a folder of photographs.

Frames are converted to the pipeline's format: (H, W) float32 in [0, 1], grey. The rig's
cameras are monochrome behind IR-pass filters; a colour source is converted to grey with
``cv2.cvtColor`` (``mono``), 8-bit frames are scaled by 1/255 and 16-bit ones by 1/65535.
What a source delivers is measured from its first frame (:class:`FrameFormat`: size,
channels, bit depth), not taken from the driver's properties.

Sources (:func:`source_kind`):

- ``device``: an index (``0`` is ``/dev/video0``) or a ``/dev/video*`` path. Camera
  controls (:class:`CameraControls`: resolution, frame rate, exposure, gain) are set
  through OpenCV's properties (V4L2 on Linux) and **read back**; what the device refused
  or changed is in :attr:`OpenCVCamera.controls`. Timestamps are the device's (the V4L2
  buffer time, ``CAP_PROP_POS_MSEC``) where it gives them on the monotonic clock, else the
  host's ``time.monotonic()`` at the grab (:attr:`OpenCVCamera.timestamp_source` says
  which). A device that stops delivering frames (unplugged, a USB reset) is reopened up to
  ``reconnect_tries`` times, its controls set again.
- ``stream``: a URL (``rtsp://``, ``http://``...): live, reconnected like a device.
- ``video``: a video file; timestamps from ``CAP_PROP_POS_MSEC``; it ends
  (``StopIteration``).
- ``images``: a folder of photographs (sorted by name) or a glob pattern; frame ``k`` is
  stamped ``k * period``; it ends. Photographs of another size than most of the series
  are skipped with a warning (:attr:`OpenCVCamera.skipped`); grey and colour files mix.
"""

from __future__ import annotations

import glob
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pwb.errors import BackendError
from pwb.types import Frame

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm",
                            ".pnm", ".webp"})


def source_kind(source: int | str) -> str:
    """``"device"``, ``"stream"``, ``"video"`` or ``"images"`` (see the module header)."""
    if isinstance(source, int) or str(source).isdigit():
        return "device"
    s = str(source)
    if s.startswith("/dev/"):
        return "device"
    if "://" in s:
        return "stream"
    if any(ch in s for ch in "*?[") or Path(s).is_dir():
        return "images"
    if Path(s).suffix.lower() in IMAGE_SUFFIXES:
        return "images"  # a single photograph
    return "video"


def image_files(source: str) -> list[Path]:
    """The photographs of an ``images`` source, sorted by name.

    Raises
    ------
    BackendError
        None found.
    """
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
    else:
        files = sorted(Path(f) for f in glob.glob(source)
                       if Path(f).suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BackendError(f"{source!r}: no photographs ({', '.join(sorted(IMAGE_SUFFIXES))}) "
                           "found; give a folder of them or a glob such as 'shots/*.png'")
    return files


@dataclass(frozen=True)
class FrameFormat:
    """What a source delivers, measured on a frame.

    Attributes
    ----------
    width, height : int
        Pixels.
    channels : int
        1 grey, 3 BGR, 4 BGRA.
    bit_depth : int
        8 or 16.
    """

    width: int
    height: int
    channels: int
    bit_depth: int

    @classmethod
    def of(cls, img: np.ndarray) -> FrameFormat:
        ch = 1 if img.ndim == 2 else int(img.shape[2])
        depth = {np.dtype(np.uint8): 8, np.dtype(np.uint16): 16}.get(img.dtype, 0)
        return cls(int(img.shape[1]), int(img.shape[0]), ch, depth)

    def describe(self) -> str:
        kind = {1: "grey", 3: "colour", 4: "colour+alpha"}.get(self.channels,
                                                               f"{self.channels}-channel")
        return f"{self.width}x{self.height} {kind} {self.bit_depth}-bit"


def to_float_grey(img: np.ndarray, fmt: FrameFormat, where: str) -> np.ndarray:
    """(H, W) float32 in [0, 1] from an OpenCV frame (grey, BGR or BGRA; 8 or 16 bit).

    Raises
    ------
    BackendError
        Another depth or channel count (the pipeline takes 8- and 16-bit grey or colour).
    """
    if fmt.bit_depth not in (8, 16) or fmt.channels not in (1, 3, 4):
        raise BackendError(f"{where}: delivers {img.dtype} frames with {fmt.channels} "
                           "channels; pwb takes 8- or 16-bit grey or colour: set the "
                           "camera's pixel format (e.g. GREY, Y16, YUYV, MJPG)")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    scale = 1.0 / (65535.0 if fmt.bit_depth == 16 else 255.0)
    return img.astype(np.float32) * np.float32(scale)


@dataclass(frozen=True)
class CameraControls:
    """Settings asked of a device; None leaves the device's own.

    Attributes
    ----------
    width, height : int or None
        Capture size (px).
    fps : float or None
        Frame rate (Hz).
    exposure : float or None
        In the device's units (V4L2: 100 us steps for ``exposure_absolute``; some drivers
        take log2 seconds, e.g. -6 = 1/64 s). Setting it switches auto exposure off.
    gain : float or None
        In the device's units.
    """

    width: int | None = None
    height: int | None = None
    fps: float | None = None
    exposure: float | None = None
    gain: float | None = None


@dataclass(frozen=True)
class ControlReadback:
    """One control after setting it: what was asked, what the device reports."""

    asked: float
    read: float
    accepted: bool  # the device took the set call
    supported: bool  # and reports the value asked (to 1 %)


_PROPS = {"width": cv2.CAP_PROP_FRAME_WIDTH, "height": cv2.CAP_PROP_FRAME_HEIGHT,
          "fps": cv2.CAP_PROP_FPS, "exposure": cv2.CAP_PROP_EXPOSURE,
          "gain": cv2.CAP_PROP_GAIN}
#: V4L2's auto-exposure menu: 1 manual, 3 aperture priority (OpenCV passes it through).
_V4L2_MANUAL_EXPOSURE = 1


def apply_controls(cap: cv2.VideoCapture, controls: CameraControls) -> dict[str, ControlReadback]:
    """Set each control the device is asked for and read it back (see :class:`CameraControls`)."""
    out: dict[str, ControlReadback] = {}
    if controls.exposure is not None:
        cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, _V4L2_MANUAL_EXPOSURE)
    for name, prop in _PROPS.items():
        want = getattr(controls, name)
        if want is None:
            continue
        ok = bool(cap.set(prop, float(want)))
        got = float(cap.get(prop))
        same = abs(got - want) <= 0.01 * max(abs(want), 1e-9) or (want == 0 and got == 0)
        out[name] = ControlReadback(float(want), got, ok, ok and same)
    return out


class OpenCVCamera:
    """Camera protocol over ``cv2.VideoCapture`` (or ``cv2.imread`` for photographs).

    Parameters
    ----------
    source : int or str
        See the module header.
    name : str
        ``"under"`` or ``"side"``.
    controls : CameraControls, optional
        Settings for a device or stream (ignored, with a note, for files).
    period : float
        Seconds between the frames of a folder of photographs.
    reconnect_tries : int
        Reopen attempts when a live source stops delivering (0 to fail at once).
    reconnect_wait_s : float
        Wait before the first attempt; doubled each attempt.
    live : bool, optional
        Override the source kind's liveness (a file played as if it were a stream).

    Attributes
    ----------
    format : FrameFormat
        What the source delivers (measured on its first frame).
    width, height : int
    controls : dict of str to ControlReadback
        Each control asked for, and what the device reports back.
    timestamp_source : str
        ``"device"``, ``"host"`` or ``"file"``.
    reconnects : int
        Times the source was reopened.
    skipped : list of str
        Photographs left out of an ``images`` source, and why.
    """

    def __init__(self, source: int | str, name: str, controls: CameraControls | None = None,
                 *, period: float = 1 / 30, reconnect_tries: int = 5,
                 reconnect_wait_s: float = 0.2, live: bool | None = None):
        self.name, self.source = name, source
        self.kind = source_kind(source)
        self._live = self.kind in ("device", "stream") if live is None else bool(live)
        self._want = controls or CameraControls()
        self._period = float(period)
        self._tries, self._wait = int(reconnect_tries), float(reconnect_wait_s)
        self.controls: dict[str, ControlReadback] = {}
        self.reconnects = 0
        self.index = 0
        self._last_t = -np.inf
        self._files: list[Path] = []
        self._cap: cv2.VideoCapture | None = None
        self._t0_host = time.monotonic()
        self.skipped: list[str] = []
        if self.kind == "images":
            first = self._open_images(image_files(str(source)))
        else:
            self._open()
            ok, first = self._cap.read()
            if not ok or first is None:
                self._cap.release()
                raise BackendError(f"camera {name!r}: {source!r} opened but gave no frame; "
                                   "check that it is not in use and delivers video")
        self.format = FrameFormat.of(first)
        to_float_grey(first, self.format, f"camera {name!r} ({source!r})")  # refuse early
        self.width, self.height = self.format.width, self.format.height
        self._pending = first  # the probe frame is the first one read
        self.timestamp_source = "file" if not self._live else "host"

    # --- opening ---------------------------------------------------------------------------

    def _open(self) -> None:
        src = int(self.source) if self.kind == "device" and str(self.source).isdigit() \
            else self.source
        self._cap = cv2.VideoCapture(src)
        if not self._cap.isOpened():
            hint = {"device": "check `ls /dev/video*`, the cable, and that no other program "
                              "uses it",
                    "stream": "check the URL and the network"}.get(
                self.kind, "check the path and that OpenCV can decode it")
            raise BackendError(f"camera {self.name!r}: cannot open {self.source!r}; {hint}")
        if self._live:
            self.controls = apply_controls(self._cap, self._want)
            for k, rb in self.controls.items():
                if not rb.supported:
                    log.warning("camera %r: %s asked %g, the device reports %g%s", self.name, k,
                                rb.asked, rb.read, "" if rb.accepted else " (not supported)")
        elif any(v is not None for v in vars(self._want).values()):
            log.info("camera %r: controls are for devices; %s is a file", self.name,
                     self.source)

    def _open_images(self, files: list[Path]) -> np.ndarray:
        """Keep the photographs of the series' size (the most common one); note the rest."""
        imgs = [self._imread(f) for f in files]
        sizes = [im.shape[:2] for im in imgs]
        size = max(set(sizes), key=sizes.count)
        self._files = [f for f, s in zip(files, sizes, strict=True) if s == size]
        for f, s in zip(files, sizes, strict=True):
            if s != size:
                self.skipped.append(f"{f.name}: {s[1]}x{s[0]}, the series is "
                                    f"{size[1]}x{size[0]}")
                log.warning("camera %r: skipping %s", self.name, self.skipped[-1])
        return imgs[sizes.index(size)]

    def _imread(self, path: Path) -> np.ndarray:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise BackendError(f"camera {self.name!r}: cannot read {path}; is it an image "
                               "OpenCV decodes?")
        return img

    def _reconnect(self) -> bool:
        """Reopen a live source; True when it delivers again with the same format."""
        wait = self._wait
        for attempt in range(1, self._tries + 1):
            log.warning("camera %r (%r): no frame; reconnecting (try %d of %d)", self.name,
                        self.source, attempt, self._tries)
            if self._cap is not None:
                self._cap.release()
            time.sleep(wait)
            wait *= 2
            try:
                self._open()
            except BackendError:
                continue
            ok, img = self._cap.read()
            if ok and img is not None:
                fmt = FrameFormat.of(img)
                if fmt != self.format:
                    raise BackendError(f"camera {self.name!r} came back delivering "
                                       f"{fmt.describe()}, it was {self.format.describe()}; "
                                       "check its settings, then reopen the backend")
                self.reconnects += 1
                self._pending = img
                return True
        return False

    # --- Camera protocol -------------------------------------------------------------------

    @property
    def live(self) -> bool:
        """True for a device or stream (host-clock timestamps), False for files."""
        return self._live

    def _grab(self) -> tuple[np.ndarray, float, str]:
        """The next native frame and its timestamp; StopIteration at a file's end."""
        if self.kind == "images":
            if self._pending is not None:
                img, self._pending = self._pending, None
            else:
                if self.index >= len(self._files):
                    raise StopIteration
                img = self._imread(self._files[self.index])
            return img, self.index * self._period, str(self._files[self.index])
        if self._pending is not None:
            img, self._pending = self._pending, None
            ok = True
        else:
            ok, img = self._cap.read()
        if not ok or img is None:
            if not self._live:
                raise StopIteration
            if not self._reconnect():
                raise BackendError(f"camera {self.name!r} ({self.source!r}) stopped "
                                   f"delivering frames and did not come back after "
                                   f"{self._tries} tries; check the cable, then reopen")
            img, self._pending = self._pending, None
        if not self._live:
            return img, self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1e3, ""
        host = time.monotonic()
        dev = self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1e3
        # a device stamp on the host's monotonic clock, at most 1 s old, is the exposure's
        if self.kind == "device" and 0.0 < host - dev < 1.0:
            self.timestamp_source = "device"
            return img, dev, ""
        return img, host, ""

    def read(self) -> tuple[Frame, dict]:
        img, t, path = self._grab()
        fmt = FrameFormat.of(img)
        same = fmt == self.format or (self.kind == "images" and (
            fmt.width, fmt.height, fmt.bit_depth) == (self.width, self.height,
                                                      self.format.bit_depth))
        if not same:  # (photographs may mix grey and colour files: both become grey)
            where = path or self.source
            raise BackendError(f"camera {self.name!r}: {where} is {fmt.describe()}, the source "
                               f"began {self.format.describe()}; give frames of one format")
        t = max(t, self._last_t + 1e-6)  # strictly increasing even if the clock stalls
        self._last_t = t
        frame = Frame(to_float_grey(img, fmt, f"camera {self.name!r}"), self.index, t,
                      self.name)
        self.index += 1
        return frame, ({"path": path} if path else {})

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
