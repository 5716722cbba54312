"""Change images' buffers and boxes: where each view computes its change image.

Stage: pointing, the image primitives' memory (split from :mod:`pwb.pointing.border`).
Each view computes its normalised change image only inside the box of its change mask
grown by a margin (:func:`roi_of`, :func:`grown_box`), into a frame-sized buffer reused
from frame to frame whose outside is kept zero (:class:`ChangeBuffer`,
:func:`zeros_outside`); :func:`cached_table` keeps a table made once per camera (keyed by what
it is and by the identity of its reference array).
"""

from __future__ import annotations

import numpy as np

from pwb.pointing.line_kernels import mask_box as _mask_box

__all__ = ["ROI_MARGIN_PX", "ChangeBuffer", "cached_table", "grown_box", "roi_of",
           "zeros_outside"]


def roi_of(mask: np.ndarray, margin: int) -> tuple[slice, slice]:
    """(rows, cols) slices of the mask's bounding box grown by ``margin`` (clipped).

    Every crossing of the edge level lies next to a mask pixel, so a change image
    computed inside this box and 0 outside gives the same sub-pixel edges as a full one.
    """
    return grown_box(_mask_box(mask), margin, mask.shape)  # cv2.boundingRect, compiled


#: Margin (px) of the change image's box around the mask: the sub-pixel refinements read
#: up to ~4 px beyond an edge (the fingertip's lateral profile).
ROI_MARGIN_PX = 6


class ChangeBuffer:
    """A change image reused frame after frame: 0 everywhere but the box last handed out.

    Zeroing a whole (H, W) float32 frame per image (``np.zeros`` is a memset once the
    allocator reuses heap memory) costs more than the analysis inside the arm's box; a
    buffer re-zeroes only the previous box. Each :meth:`take` overwrites what the last one
    returned, so one buffer serves one stream of frames whose change images are not kept
    (:class:`pwb.pointing.tracker.PointingTracker` keeps none).
    """

    def __init__(self, dtype=np.float32) -> None:
        self.dtype = np.dtype(dtype)
        self._img: np.ndarray | None = None
        self._box: tuple[slice, slice] | None = None
        #: a second buffer of the same stream: the mask (uint8), :meth:`mask_buffer`
        self._mask: ChangeBuffer | None = None

    def take(self, shape: tuple[int, int], box: tuple[slice, slice]) -> np.ndarray:
        """(H, W) ``dtype``, 0 outside ``box`` (inside: stale, for the caller to
        overwrite)."""
        img = self._img
        if img is None or img.shape != tuple(shape):
            img = self._img = np.zeros(shape, self.dtype)
        elif self._box is not None:
            img[self._box] = 0
        self._box = box
        return img

    def mask_buffer(self) -> ChangeBuffer:
        """The uint8 buffer of this stream's masks (beside its change images, kept as
        long, overwritten as they are)."""
        if self._mask is None:
            self._mask = ChangeBuffer(np.uint8)
        return self._mask

    def swap(self, shape: tuple[int, int], box: tuple[slice, slice]
             ) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        """As :meth:`take` but nothing zeroed: the image and the previous box
        ``(r0, r1, c0, c1)``, 0 everywhere outside it, for a kernel that zeroes what of
        it lies outside ``box`` and fills ``box`` (:mod:`pwb.pointing.region_kernels`)."""
        img, prev = self.current(shape)
        self._box = box
        return img, prev

    def current(self, shape: tuple[int, int]
                ) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        """:meth:`swap` before the box is known: the image and the previous box, the box
        then told by :meth:`filled`."""
        img = self._img
        prev = self._box
        if img is None or img.shape != tuple(shape):
            img = self._img = np.zeros(shape, self.dtype)
            prev = self._box = None
        if prev is None:
            return img, (0, 0, 0, 0)
        return img, (prev[0].start, prev[0].stop, prev[1].start, prev[1].stop)

    def filled(self, box: tuple[slice, slice]) -> None:
        """The box the image from :meth:`current` was filled on (0 outside it)."""
        self._box = box


def zeros_outside(shape: tuple[int, int], box: tuple[slice, slice],
                  buffer: ChangeBuffer | None) -> np.ndarray:
    """An (H, W) float32 image that is 0 outside ``box``: from ``buffer``, else new."""
    if buffer is None:
        return np.zeros(shape, np.float32)
    return buffer.take(shape, box)


def grown_box(box: tuple[int, int, int, int], margin: int, shape: tuple[int, int]
              ) -> tuple[slice, slice]:
    """:func:`roi_of` of a mask whose bounding box is ``box`` ``(x, y, w, h)``."""
    x, y, w, h = box
    if w == 0 or h == 0:
        return slice(0, 0), slice(0, 0)
    H, W = shape
    return (slice(max(y - margin, 0), min(y + h + margin, H)),
            slice(max(x - margin, 0), min(x + w + margin, W)))


def cached_table(ref: np.ndarray, what, make):
    """A per-camera table derived from ``ref`` (by ``make()``), rebuilt when another array
    comes.

    The cache keeps ``ref`` itself (compared by identity), so a freed array's id cannot be
    mistaken for it; ``what`` names the table (any hashable).
    """
    entry = _CACHE.get(what)
    if entry is None or entry[0] is not ref:
        entry = _CACHE[what] = (ref, make())
    return entry[1]


_CACHE: dict = {}
