"""A real camera through ``cv2.VideoCapture`` (a device index, or a video file), as a Camera.

Frames are converted to the pipeline's format: (H, W) float32 in [0, 1], grey (the rig's
cameras are monochrome behind IR-pass filters; a colour device is converted with
``cv2.cvtColor``). Timestamps come from ``time.monotonic()`` when the frame is grabbed for
a live device, and from the file's ``CAP_PROP_POS_MSEC`` for a video file.
"""

from __future__ import annotations

import logging
import time

import cv2
import numpy as np

from pwb.errors import BackendError
from pwb.types import Frame

log = logging.getLogger(__name__)


class OpenCVCamera:
    """Camera protocol over ``cv2.VideoCapture``.

    Parameters
    ----------
    source : int or str
        Device index (``0`` is ``/dev/video0``) or a video file path.
    name : str
        ``"under"`` or ``"side"``.
    size : (width, height), optional
        Requested capture size for a device (checked against what it delivers).
    """

    def __init__(self, source: int | str, name: str, size: tuple[int, int] | None = None):
        self.name, self.source = name, source
        self._cap = cv2.VideoCapture(source)
        if not self._cap.isOpened():
            hint = ("check `ls /dev/video*`, the cable, and that no other program uses it"
                    if isinstance(source, int) else "check the path and that OpenCV can decode it")
            raise BackendError(f"camera {name!r}: cannot open {source!r}; {hint}")
        self._is_file = not isinstance(source, int)
        if size is not None and not self._is_file:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        self.width = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if size is not None and (self.width, self.height) != tuple(size):
            raise BackendError(f"camera {name!r} delivers {self.width}x{self.height}, the rig "
                               f"expects {size[0]}x{size[1]}; set the rig's resolution to match")
        self.index = 0
        self._last_t = -np.inf

    @property
    def live(self) -> bool:
        """True for a device (timestamps from ``time.monotonic()``), False for a file."""
        return not self._is_file

    def read(self):
        ok, img = self._cap.read()
        if not ok or img is None:
            if self._is_file:
                raise StopIteration
            raise BackendError(f"camera {self.name!r} ({self.source!r}) stopped delivering "
                               "frames; check the cable, then reopen the backend")
        if self._is_file:
            t = self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1e3
        else:
            t = time.monotonic()
        t = max(t, self._last_t + 1e-6)  # strictly increasing even if the clock stalls
        self._last_t = t
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        scale = 1.0 / (65535.0 if img.dtype == np.uint16 else 255.0)
        frame = Frame(img.astype(np.float32) * np.float32(scale), self.index, t, self.name)
        self.index += 1
        return frame, {}

    def close(self) -> None:
        self._cap.release()
