"""A flat hand's middle finger in its shadow: which side its thumb is on, its finger's line.

Stage: pointing, 2D hand model in the shadow (issue 16, point 3). A flat hand's pointing
tip is its middle fingertip (``docs/pointing.md``). In the shadow the four fingers' ends
lie within a centimetre of each other along the hand's axis, and a rolled hand's higher
fingers cast their shadows farther (the light is above and behind the user): in a third of
the poses the farthest finger end near the fingers' centreline is the ring's or the
index's, 1.5-2.3 cm beside the middle one. Across the hand the fingers keep their order
and their fractions of the span under any roll (a projection is affine over a hand), so
the middle finger's line is found from the span instead: the four fingers' span, measured
4-7 cm behind the far end (:func:`pwb.pointing.limb.far_end_tips`), is centred between
the middle and the ring finger; the middle finger's axis lies ``index_frac`` of the span
from that centre toward the index, the thumb's side. The thumb of a flat hand stands out
beside the palm, 2-6 cm off its edge, behind the fingers: :func:`thumb_side` finds which
side it is on (handedness and the palm's side are not assumed). The tip is then the far
end of that line's finger (:func:`line_exit`, called by
:func:`pwb.pointing.limb.far_end_fingers` with its ``index_frac``).

The twin's hand (``twin.arm.FINGERS``): fingers' axes at 0, 2.0, 3.9 and 5.6 cm across
(the little and ring fingers splayed a little outward), radii 0.75-0.88 cm, so 4-7 cm
behind the middle fingertip the span runs from -0.85 to about 6.9 cm and its centre lies
0.9 cm from the middle finger's axis (0.11 of the span). Adult hands: the middle finger
sits on the third metacarpal, just on the index side of the hand's middle (from memory of
anatomy; not measured here).
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def hand_profiles(img: np.ndarray, tip: np.ndarray, d: np.ndarray, level: float,
                  ts: np.ndarray, ss: np.ndarray, gap_px: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Profiles across a hand: samples at ``tip + t d + s perp`` (``perp = (-d[1], d[0])``)
    for every ``t`` in ``ts`` (rows) and ``s`` in ``ss`` (columns, 0.5 px apart), bilinear.

    Returns
    -------
    inside : (len(ts), len(ss)) bool
        The sample lies in the image.
    prof : (len(ts), len(ss)) float64
        The samples (outside the image: the nearest border pixel's).
    above : (len(ts), len(ss)) bool
        Inside and above ``level``.
    bridged : (len(ts), len(ss)) bool
        ``above`` closed along each profile over gaps of up to ``gap_px`` (a flat hand's
        fingers), not beyond: another part of the arm may lie beside.
    """
    h, w = img.shape
    X = tip[0] + ts[:, None] * d[0] + ss[None] * -d[1]
    Y = tip[1] + ts[:, None] * d[1] + ss[None] * d[0]
    inside = (X >= 0) & (X <= w - 1) & (Y >= 0) & (Y <= h - 1)
    prof = cv2.remap(img, X.astype(np.float32), Y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    above = (prof > level) & inside
    k = 2 * max(1, int(round(gap_px / 0.5))) + 1
    bridged = cv2.morphologyEx(above.astype(np.uint8), cv2.MORPH_CLOSE,
                               np.ones((1, k), np.uint8)).astype(bool)
    return inside, prof, above, bridged


def thumb_side(img: np.ndarray, tip: np.ndarray, d: np.ndarray, level: float, *,
               back_px: tuple[float, float], half_width_px: float, width_px: float,
               gap_px: float = 2.0, reach_frac: float = 0.8, min_samples: int = 8,
               step_px: float = 1.0) -> int:
    """Which side of the hand's centreline its thumb lies on: +1, -1 (along ``(-d[1],
    d[0])`` or against it), or 0 where neither side shows a thumb alone.

    Profiles across the hand from ``back_px[0]`` to ``back_px[1]`` behind ``tip`` (its
    centreline's foot, along ``-d``) find the hand's run (the one nearest the centreline,
    across gaps of up to ``gap_px``) and count the samples above ``level`` beside it, on
    either side, beyond a gap of more than ``gap_px`` and within ``reach_frac * width_px``
    of its edge: a flat hand's thumb, apart from the palm.

    Parameters
    ----------
    img : (H, W) float32
        Normalised change image.
    tip, d : (2,) float
        The centreline's point at the far end and its unit direction (toward the fingers).
    width_px : float
        The fingers' span (px).
    min_samples : int
        A side counts as the thumb's where at least this many samples (0.5 px apart)
        lie beside the hand on it and at most a quarter as many on the other.

    Returns
    -------
    side : int
    """
    ts = -np.arange(back_px[0], back_px[1] + 1e-9, step_px)
    ss = np.arange(-half_width_px, half_width_px + 1e-9, 0.5)
    ns = len(ss)
    _, _, above, bridged = hand_profiles(img, tip, d, level, ts, ss, gap_px)
    idx = np.arange(ns)
    mid = ns // 2
    reach = reach_frac * width_px
    left = right = 0
    for r in range(len(ts)):
        row = bridged[r]
        if not row.any():
            continue
        jc = int(np.argmin(np.where(row, np.abs(idx - mid), ns)))
        jl = jc
        while jl > 0 and row[jl - 1]:
            jl -= 1
        jr = jc
        while jr < ns - 1 and row[jr + 1]:
            jr += 1
        s_l, s_r = ss[jl], ss[jr]
        left += int(np.count_nonzero(above[r] & (ss < s_l - gap_px) & (ss >= s_l - reach)))
        right += int(np.count_nonzero(above[r] & (ss > s_r + gap_px) & (ss <= s_r + reach)))
    need = min_samples
    if right >= need and left <= 0.25 * right:
        return 1
    if left >= need and right <= 0.25 * left:
        return -1
    return 0


def line_exits(img: np.ndarray, tip: np.ndarray, d: np.ndarray, level: float,
               offs: np.ndarray, ks: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each line ``tip + k d + off (-d[1], d[0])`` (``off`` in ``offs``, px; ``k`` in
    ``ks``, px, 0.25 px apart) sampled bilinearly, and its last exit: a gap between two
    fingers is crossed, not taken for the end.

    Returns
    -------
    vals : (len(offs), len(ks)) float64
        The samples, -1 outside the image.
    kk : (len(offs),) float64
        The last exit, in samples along ``ks`` (interpolated to the level).
    ok : (len(offs),) bool
        The line starts on the hand and its exit lies inside the image and ``ks``.
    """
    h, w = img.shape
    X = (tip[0] + ks * d[0])[None, :] + (offs * -d[1])[:, None]  # (lines, samples)
    Y = (tip[1] + ks * d[1])[None, :] + (offs * d[0])[:, None]
    vals = cv2.remap(img, X.astype(np.float32), Y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    vals[(X < 0) | (X > w - 1) | (Y < 0) | (Y > h - 1)] = -1.0
    above = vals > level
    n_k = vals.shape[1]
    last = n_k - 1 - np.argmax(above[:, ::-1], axis=1)
    rows = np.arange(len(offs))
    nxt = np.minimum(last + 1, n_k - 1)
    ok = above[:, 0] & (last + 1 < n_k) & (vals[rows, nxt] >= 0)
    a_v, b_v = vals[rows, last], vals[rows, nxt]
    return vals, last + (a_v - level) / np.maximum(a_v - b_v, 1e-9), ok


def line_exit(img: np.ndarray, tip: np.ndarray, d: np.ndarray, level: float, *,
              offset_px: float, half_band_px: float, ks: np.ndarray
              ) -> tuple[float, float] | None:
    """The farthest exit along ``d`` over lines parallel to the centreline within
    ``half_band_px`` of ``offset_px`` across it: ``(k, offset)`` (px along ``d`` from
    ``tip``, px across along ``(-d[1], d[0])``), the line nearest ``offset_px`` among those
    within half a pixel of the farthest; None where no line starts on the hand and leaves
    it inside the image and the sampled stretch ``ks`` (px along ``d``, 0.25 px apart)."""
    offs = offset_px + np.arange(-half_band_px, half_band_px + 1e-9, 0.5)
    _, kk, ok = line_exits(img, tip, d, level, offs, ks)
    if not ok.any():
        return None
    k_max = float(kk[ok].max())
    cand = np.flatnonzero(ok & (kk >= k_max - 2.0))
    i = int(cand[np.argmin(np.abs(offs[cand] - offset_px))])
    return float(ks[0] + 0.25 * kk[i]), float(offs[i])


def middle_offset(side: int, width_px: float, index_frac: float) -> float:
    """The middle finger's axis across the centreline (px): ``index_frac`` of the span
    toward the thumb's ``side`` (:func:`thumb_side`)."""
    return float(side) * index_frac * width_px if math.isfinite(width_px) else 0.0
