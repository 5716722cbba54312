"""Sub-pixel border localisation from the pixels' partial areas across the border.

Stage: reconstruction, inside the fine shadow trace (:mod:`pwb.reconstruction.shadow_trace`).
A box-filtered pixel holds the lit share of its area, so the column sums of a window of
pixels across a hard shadow edge are the lit areas under the edge in each column, whatever
the edge's phase in the pixel (the partial area effect, Trujillo-Pino et al. 2013). A level
crossing interpolated between pixel samples is not: between a part-lit pixel and a
saturated neighbour it lands up to ~0.1 px off the edge by its phase (measured on exact
box-filtered shadows of the twin's organic set: 10 % of the hand's border more than
0.09 px off, and the hull missing 0.63 % of the hand's volume from that alone; with the
partial areas 0.22 %). Each traced border point is moved onto the edge that the partial
areas of a window of pixels across it give (:func:`refine_ring_by_mass`), where that window
reaches full shadow and full light (an isolated edge); at gaps, strokes and tips a pixel or
two wide it does not and the traced crossing stays.
"""

from __future__ import annotations

import numpy as np


def _pae_offsets_ref(img: np.ndarray, cu: np.ndarray, cv: np.ndarray, xv: np.ndarray,
                     m: int, saturated: float) -> tuple[np.ndarray, np.ndarray]:
    """Partial-area edge of a mostly horizontal border around pixel ``(cu, cv)``: in the
    largest window of ``(2 j + 1) x 3`` pixels (``j = m .. 1``) whose end rows are full
    light and full shadow, ``y = a + b x + c x^2`` from its three column sums, evaluated
    at ``xv`` (the point's offset from the pixel centre along u). Returns (y offset from
    the pixel centre, valid). The readable definition of the compiled twin the trace
    runs, :func:`pwb.reconstruction.mass_kernels.pae_offsets`."""
    H, W = img.shape
    rows = cv[:, None] + np.arange(-m, m + 1)[None, :]
    cols = cu[:, None] + np.arange(-1, 2)[None, :]
    inside = ((rows[:, 0] >= 0) & (rows[:, -1] < H) & (cols[:, 0] >= 0) & (cols[:, -1] < W))
    np.clip(rows, 0, H - 1, out=rows)
    np.clip(cols, 0, W - 1, out=cols)
    win = img[rows[:, :, None], cols[:, None, :]].astype(np.float64)  # (N, 2m+1, 3)
    # the levels of full shadow and full light around this border, from every saturated
    # pixel of its windows: the mass reads them over up to 3.5 px on each side, where a
    # level off by 1 % (the lit-level fit, the dark pixels' clipped read noise) would
    # move the edge by 0.035 px
    dark_px = win[win < 0.3 * saturated]
    lit_px = win[win > 1.0 - 0.3 * saturated]
    dark = float(dark_px.mean()) if dark_px.size else 0.0
    lit = float(lit_px.mean()) if lit_px.size else 1.0
    y = np.zeros(len(cu))
    done = ~inside
    ok = np.zeros(len(cu), bool)
    csum = np.cumsum(win, axis=1)
    for j in range(m, 0, -1):  # the largest window that holds only this edge
        top, bot = win[:, m - j, :], win[:, m + j, :]
        i_lo = (top.sum(axis=1) > 1.5).astype(np.float64)  # lit above the edge (smaller v)
        i_hi = 1.0 - i_lo
        good = ~done & (np.abs(top - i_lo[:, None]).max(axis=1) < saturated) & (
            np.abs(bot - i_hi[:, None]).max(axis=1) < saturated)
        if not good.any():
            continue
        S = csum[good, m + j, :] - (csum[good, m - j - 1, :] if j < m else 0.0)
        lo = dark + (lit - dark) * i_lo[good, None]  # the level above the edge
        hi = dark + (lit - dark) * i_hi[good, None]
        F = (S - (j + 0.5) * (lo + hi)) / (lo - hi)
        c = 0.5 * (F[:, 2] + F[:, 0] - 2.0 * F[:, 1])
        b = 0.5 * (F[:, 2] - F[:, 0])
        a = F[:, 1] - c / 12.0
        x = xv[good]
        y[good] = a + b * x + c * x * x
        ok |= good
        done |= good
    return y, ok


def refine_ring_by_mass(ratio: np.ndarray, ring: np.ndarray, *, half_px: float = 3.0,
                        saturated: float = 0.15, max_shift_px: float = 0.35) -> np.ndarray:
    """Move each point of a traced border onto the edge its pixels' partial areas give.

    At each point, in a window of ``3 x (2 half_px + 1)`` pixels across the border (the
    window's long side along the image axis nearest the border's normal), the three
    column sums of the normalised image give the lit area under the edge in each column,
    and from them the parabola ``y = a + b x + c x^2`` that the edge follows (the partial
    area effect: Trujillo-Pino et al., "Accurate subpixel edge location based on partial
    area effect", Image and Vision Computing 31, 2013): exact for a box-filtered straight
    or uniformly curved edge, where the level crossing interpolated between pixel samples
    lands up to ~0.1 px off depending on the edge's phase. The point moves along that
    axis onto the parabola. Where the window's end rows are not in full shadow and full
    light (another border within it: a gap, a stroke, a tip a pixel or two wide) or the
    move exceeds ``max_shift_px``, the traced crossing stays.

    Parameters
    ----------
    ratio : (H, W) float
        Normalised shadow image (0 in full shadow, 1 lit), as traced.
    ring : (N, 2) float
        Closed traced border in pixels ``(u, v)``, either orientation.
    half_px : float
        Half the window's long side (whole pixels): 3 holds an edge at 45 degrees.
    saturated : float
        How close to 0 and 1 the window's end rows must be.
    max_shift_px : float
        Points the partial areas would move farther than this stay.

    Returns
    -------
    (N, 2) float64
    """
    ring = np.asarray(ring, np.float64)
    m = int(round(half_px))
    if len(ring) < 3 or m < 1:
        return ring
    from pwb.reconstruction.mass_kernels import refine_by_mass

    return refine_by_mass(np.asarray(ratio), np.ascontiguousarray(ring), m, float(saturated),
                          float(max_shift_px))


def _refine_ring_by_mass_ref(ratio: np.ndarray, ring: np.ndarray, *, half_px: float = 3.0,
                             saturated: float = 0.15, max_shift_px: float = 0.35
                             ) -> np.ndarray:
    """The readable definition of :func:`refine_ring_by_mass` (numpy; the trace runs its
    compiled twin :func:`pwb.reconstruction.mass_kernels.refine_by_mass`)."""
    ring = np.asarray(ring, np.float64)
    m = int(round(half_px))
    if len(ring) < 3 or m < 1:
        return ring
    img = np.asarray(ratio)
    tangent = np.roll(ring, -1, axis=0) - np.roll(ring, 1, axis=0)
    horiz = np.abs(tangent[:, 0]) >= np.abs(tangent[:, 1])  # border along u: edge y(x)
    out = ring.copy()
    for sel, (iu, iv), im in ((horiz, (0, 1), img), (~horiz, (1, 0), img.T)):
        if not sel.any():
            continue
        p = ring[sel]
        cu = np.rint(p[:, iu]).astype(np.intp)
        cv = np.rint(p[:, iv]).astype(np.intp)
        y, ok = _pae_offsets_ref(im, cu, cv, p[:, iu] - cu, m, float(saturated))
        new = cv + y
        ok = ok & (np.abs(new - p[:, iv]) <= max_shift_px)
        idx = np.flatnonzero(sel)[ok]
        out[idx, iv] = new[ok]
    return out
