"""The one chessboard corner finder of every calibration (lens, under-desk, side camera).

Stage: calibration, detection. The board is counted in **inner corners**, as OpenCV counts
them: a board of 10 x 7 squares has 9 x 6 inner corners (OpenCV's sample series
``left*.jpg`` is such a board).

Procedure, on the frame at its own resolution (a full frame is never enlarged):

1. the classic ``cv2.findChessboardCorners`` (adaptive threshold: fast, ~20 ms on a
   640 x 480 photograph, and sure on a sharp, evenly lit board); where it finds nothing,
   ``cv2.findChessboardCornersSB`` (the sector-based detector: robust to blur, noise and
   low contrast) with the settings of :data:`SB_FLAGS` in turn. Small frames (under
   :data:`SMALL_FRAME_PX` on the long side) are first searched enlarged 2x by the sector
   detector with its accuracy refinement: the twin's 320 x 240 side camera sees a board
   lying on the glass with squares of a few pixels, whose corners that places best
   (median error 0.08 px against 0.14 px at 1x on the twin's side views);
2. ``cv2.cornerSubPix`` with a window sized to the board as imaged, corner by corner: a
   half-width of a third of the corner's own distance to its nearest neighbour (2..11 px),
   so that a tilted board's near corners get the wider window their larger squares allow
   and its far corners the narrow one theirs need (on OpenCV's sample series this lowers
   the held-out reprojection error against a third of the board's smallest spacing for
   every corner: 0.191 -> 0.190 px left, 0.192 -> 0.188 px right, ``docs/hardware.md``);
   the sector detector's own sub-pixel
   corners are kept where that window would be under :data:`REFINE_MIN_HALF_WINDOW`
   (on small squares they are the better ones). A fixed window can reach past a
   board's outer squares (often cut narrower than the others) to its edge: OpenCV's
   sample calibration (half-width 11, a 23 x 23 px window), on its own ``left*.jpg``
   series, drags 15 corners at the ends of rows, in 4 views, by 0.7-6.2 px (2.4 px mean
   error against a model fitted on the other views, 0.2 px for this window's corners),
   which raises its focal length by 0.5 % (``docs/hardware.md``, lens calibration).

The corner order is the detector's (row by row); callers that need a particular order
(a board seen mirrored from below, a 180-degree turn) choose it themselves.

Determinism: the sector detector draws from OpenCV's random generator (``cv::theRNG()``,
one per thread, shared by every OpenCV call in it), so on a marginal frame whether it finds
the board depended on what OpenCV had done before in the process (a twin side frame was
found in a fresh process and missed after the under-desk calibration tests). Each sector
search therefore starts from OpenCV's start-up state (:data:`SB_RNG_SEED`): a frame gives
the same corners in any order, in any thread. Side effect: the calling thread's OpenCV
generator is left re-seeded (``cv2.setRNGSeed``); nothing in pwb relies on it.

Memo: a calibration searches the same frame more than once (the side calibration's
session keeps the frames that show a board, then fits from them; the lens fit measures
their sharpness), so the last :data:`MEMO_FRAMES` results are kept, keyed by the frame's
content (a BLAKE2 digest of its 8-bit image, well under a millisecond against the
detector's tens), and a repeated search returns a copy of the first one's corners.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import cv2
import numpy as np

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
#: Searches remembered (module header, "Memo").
MEMO_FRAMES = 64
_memo: OrderedDict = OrderedDict()
_memo_lock = threading.Lock()
#: Half-width of the sub-pixel window as a fraction of the smallest corner spacing.
WINDOW_FRACTION = 1.0 / 3.0
WINDOW_MIN, WINDOW_MAX = 2, 11
#: The sector detector's corners are refined only where the window would be at least this
#: half-width (px): on smaller squares its own sub-pixel corners are the better ones.
REFINE_MIN_HALF_WINDOW = 3
#: Frames smaller than this (long side, px) are searched again at 2x when nothing is found
#: at 1x (a 320 x 240 camera images a board lying on the glass with squares of a few px).
SMALL_FRAME_PX = 640
#: The sector detector's settings, tried in turn: normalised (real photographs), plain
#: (dim, already stretched frames), exhaustive with accuracy (the slow, thorough search).
SB_FLAGS = (cv2.CALIB_CB_NORMALIZE_IMAGE, 0, cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
#: OpenCV's generator is re-seeded with this before each sector search; OpenCV maps 0 to
#: its start-up state (0xFFFFFFFF), so results are those of a fresh process.
SB_RNG_SEED = 0


def to_u8(image: np.ndarray) -> np.ndarray:
    """An 8-bit grey image for OpenCV's detectors.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        ``uint8`` is kept as is (colour converted to grey); float (0..1 or any range) and
        ``uint16`` are scaled so that the 99.5th percentile maps to 255.

    Returns
    -------
    (H, W) uint8
    """
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.dtype == np.uint8:
        return img
    f = img.astype(np.float32)
    hi = float(np.percentile(f, 99.5))
    return (np.clip(f / max(hi, 1e-6), 0, 1) * 255).astype(np.uint8)


def corner_spacing(corners_img: np.ndarray, inner: tuple[int, int]) -> float:
    """Smallest distance (px) between neighbouring corners of a found board.

    Parameters
    ----------
    corners_img : (N, 2) float
        Row by row, ``inner = (cols, rows)``.
    """
    return float(local_spacing(corners_img, inner).min())


def local_spacing(corners_img: np.ndarray, inner: tuple[int, int]) -> np.ndarray:
    """Each corner's distance (px) to its nearest neighbour along a row or column.

    Parameters
    ----------
    corners_img : (N, 2) float
        Row by row, ``inner = (cols, rows)``.

    Returns
    -------
    (N,) float64
    """
    cols, rows = inner
    g = np.asarray(corners_img, float).reshape(rows, cols, 2)
    s = np.full((rows, cols), np.inf)
    if cols > 1:
        dx = np.linalg.norm(np.diff(g, axis=1), axis=2)
        s[:, :-1] = np.minimum(s[:, :-1], dx)
        s[:, 1:] = np.minimum(s[:, 1:], dx)
    if rows > 1:
        dy = np.linalg.norm(np.diff(g, axis=0), axis=2)
        s[:-1, :] = np.minimum(s[:-1, :], dy)
        s[1:, :] = np.minimum(s[1:, :], dy)
    return s.ravel()


def refine(u8: np.ndarray, corners_img: np.ndarray, inner: tuple[int, int]) -> np.ndarray:
    """Sub-pixel corners, each with a window sized to the squares around it (see the module
    header): a half-width of :data:`WINDOW_FRACTION` of the corner's own spacing to its
    nearest neighbour, clipped to ``WINDOW_MIN..WINDOW_MAX``."""
    c = np.asarray(corners_img, np.float32).reshape(-1, 2)
    w = np.clip(np.floor(local_spacing(c, inner) * WINDOW_FRACTION), WINDOW_MIN,
                WINDOW_MAX).astype(int)
    out = c.astype(np.float64)
    for half in np.unique(w):  # one cornerSubPix call per window size
        k = np.flatnonzero(w == half)
        sub = cv2.cornerSubPix(u8, c[k].reshape(-1, 1, 2).copy(), (int(half), int(half)),
                               (-1, -1), _SUBPIX)
        out[k] = sub.reshape(-1, 2)
    return out


def find_chessboard(image: np.ndarray, inner: tuple[int, int], *,
                    fast: bool = False) -> np.ndarray | None:
    """Sub-pixel inner corners of a chessboard in a frame, or None.

    Parameters
    ----------
    image : (H, W) float or uint8/uint16, or (H, W, 3) colour
        The frame (see :func:`to_u8`).
    inner : (cols, rows)
        Inner corners per row and per column, as OpenCV counts them (a 10 x 7-square board
        is ``(9, 6)``).
    fast : bool
        Reject frames without a board quickly (the classic detector's fast check, and no
        exhaustive sector search).

    Returns
    -------
    corners_img : (cols * rows, 2) float64 or None
        ``(u, v)`` pixel centres, row by row in the detector's order.
    """
    u8 = to_u8(image)
    if int(u8.max()) - int(u8.min()) < 16:
        return None  # blank frame: nothing to find
    key = (hashlib.blake2b(np.ascontiguousarray(u8).data, digest_size=16).digest(),
           u8.shape, tuple(inner), bool(fast))
    with _memo_lock:
        if key in _memo:
            _memo.move_to_end(key)
            c = _memo[key]
            return None if c is None else c.copy()
    c = _search(u8, inner, fast)
    with _memo_lock:
        _memo[key] = None if c is None else c.copy()
        while len(_memo) > MEMO_FRAMES:
            _memo.popitem(last=False)
    return c


def forget_searches() -> None:
    """Empty the memo of searches (module header, "Memo"): the next search of any frame
    runs the detectors again."""
    with _memo_lock:
        _memo.clear()


def _search(u8: np.ndarray, inner: tuple[int, int], fast: bool) -> np.ndarray | None:
    """The detectors in turn on an 8-bit frame (module header, steps 1-2)."""
    small = max(u8.shape) < SMALL_FRAME_PX
    if small:  # tiny squares: the sector detector at 2x places their corners best
        c = _find_small(u8, inner)
        if c is not None:
            return c
    finders = [_classic, *(_sector(f) for f in (SB_FLAGS[:2] if fast else SB_FLAGS))]
    for find in finders:
        c, refine_always = find(u8, inner, fast)
        if c is not None:
            return _refined(u8, c, inner, refine_always)
    return None


def _classic(u8, inner, fast):
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, c = cv2.findChessboardCorners(u8, inner,
                                      flags=flags | (cv2.CALIB_CB_FAST_CHECK if fast else 0))
    return (c if ok else None), True  # its corners are pixel-rough: always refined


def _sector(sb_flags):
    def find(u8, inner, fast):
        ok, c = _sector_search(u8, inner, sb_flags)
        return (c if ok else None), False
    return find


def _sector_search(u8: np.ndarray, inner: tuple[int, int], flags: int):
    """``cv2.findChessboardCornersSB`` from a fixed generator state (see the module header).

    Returns
    -------
    (ok, corners) : (bool, (N, 1, 2) float32 or None)
        As OpenCV returns them.
    """
    cv2.setRNGSeed(SB_RNG_SEED)
    return cv2.findChessboardCornersSB(u8, inner, flags=flags)


def _refined(u8, c, inner, always: bool) -> np.ndarray:
    """``refine`` where the squares are large enough for it (or ``always``)."""
    c = np.asarray(c, np.float64).reshape(-1, 2)
    if always or corner_spacing(c, inner) * WINDOW_FRACTION >= REFINE_MIN_HALF_WINDOW:
        return refine(u8, c, inner)
    return c


def _find_small(u8: np.ndarray, inner: tuple[int, int]) -> np.ndarray | None:
    """Small frames only (under :data:`SMALL_FRAME_PX` on the long side): the sector
    detector on the frame enlarged 2x, corners mapped back (pixel centres:
    ``(u + 0.5) / 2 - 0.5``) and refined at 1x where the squares are large enough."""
    if max(u8.shape) >= SMALL_FRAME_PX:
        return None
    big = cv2.resize(u8, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
    ok, c = _sector_search(big, inner, cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if not ok:
        return None
    c = (c.reshape(-1, 2).astype(np.float64) + 0.5) / 2 - 0.5
    return _refined(u8, c, inner, False)


def sharpness_px(image: np.ndarray, inner: tuple[int, int], corners_img: np.ndarray) -> float:
    """Mean width (px) of the board's black-white edges (``cv2.estimateChessboardSharpness``).

    A focused board images its edges ~2-3 px wide; motion blur or defocus widens them.
    NaN where OpenCV cannot measure it.
    """
    u8 = to_u8(image)
    try:
        s, _ = cv2.estimateChessboardSharpness(
            u8, inner, np.asarray(corners_img, np.float32).reshape(-1, 1, 2))
    except cv2.error:
        return float("nan")
    return float(s[0])
