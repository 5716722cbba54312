"""Compiled marching squares: the closed iso-lines of a sample grid framed by high samples.

Stage: reconstruction, the shadow borders' trace (:mod:`pwb.reconstruction.shadow_trace`;
issue 15). :func:`closed_lines` gives the lines that ``contourpy``'s serial generator gives
for ``LineType.Separate`` (corner mask on, linear interpolation, one chunk, no mask) on a
grid whose border samples all lie above the level (the trace pads its crop with lit
samples, so every line is closed and none meets the grid's border): the same lines, in the
same order, from the same first point, the same way round (the samples above the level on
the left), each closed by repeating its first point, with the same arithmetic, bit for bit
(tested against ``contourpy`` in ``tests/pwb/reconstruction/test_recon_contour.py``). It
has none of ``contourpy``'s per-call set-up (~0.1 ms, and a cache of the whole grid): one
pass over the grid finds where lines start, the rest visits only the cells the lines cross.

The rules it follows, on cells ``(i, j)`` (``1 <= i < nx``, ``1 <= j < ny``, corners
``NE = (i, j)``, ``NW = (i - 1, j)``, ``SE = (i, j - 1)``, ``SW = (i - 1, j - 1)``; a
sample is high when ``z > level``):

- a line starts in the cells where only ``NE`` is low (``E``: entered by its east edge,
  heading west), where only ``NE`` is high (``N``: entered by its north edge, heading
  south) and in the saddles, ``NW`` and ``SE`` high with a high centre (``E``) or ``NE``
  and ``SW`` high with a low centre (``N``); the centre is the mean of the four corners,
  ``0.25 (SW + SE + NW + NE)``;
- cells are taken in row-major order (``j``, then ``i``); a line is traced from the first
  of its starts; the other starts it passes in their own direction are dropped;
- each cell entered adds the crossing on its entry edge, ``frac = (z_r - level) /
  (z_r - z_l)``, ``x_l frac + x_r (1 - frac)`` (``l``, ``r``: the edge's sample on the
  line's left, on its right); the line turns left, right or goes straight by the far
  corners' levels (a saddle by its centre), until it enters its first cell again by the
  same edge.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def framed_above(z, level):
    """True where every border sample of ``z`` (ny, nx) lies above ``level`` (a NaN does
    not), as :func:`closed_lines` needs."""
    ny, nx = z.shape
    for i in range(nx):
        if not (z[0, i] > level and z[ny - 1, i] > level):
            return False
    for j in range(ny):
        if not (z[j, 0] > level and z[j, nx - 1] > level):
            return False
    return True


@njit(cache=True)
def closed_lines(z, level):
    """The closed iso-lines of ``z`` at ``level`` (see the module header).

    Parameters
    ----------
    z : (ny, nx) float64, C-contiguous
        Samples at ``x = column``, ``y = row``; every border sample above ``level``
        (:func:`framed_above`).
    level : float

    Returns
    -------
    pts : (P, 2) float64
        Every line's points ``(x, y)``, one line after another, each closed (its first
        point repeated at its end).
    starts : (L + 1,) int64
        Line ``k`` is ``pts[starts[k]:starts[k + 1]]``.
    finite : bool
        False where some sample is not finite: then nothing is traced (``pts`` and
        ``starts`` empty; ``contourpy`` masks such samples, the caller falls back to it).
    """
    ny, nx = z.shape
    zf = z.ravel()
    n = nx * ny
    high = np.empty(n, np.uint8)
    bad = np.uint8(0)
    for p in range(n):
        v = zf[p]
        high[p] = v > level
        bad |= not (abs(v) < np.inf)  # NaN or infinite
    if bad:
        return np.empty((0, 2)), np.zeros(1, np.int64), False
    # start flags per cell (index of its NE sample): 1 = E, 2 = N
    start = np.zeros(n, np.uint8)
    n_starts = 0
    n_cross = 0
    for j in range(1, ny):
        for i in range(1, nx):
            q = i + j * nx
            ne, nw, se, sw = high[q], high[q - 1], high[q - nx], high[q - nx - 1]
            if ne == nw and ne == se and ne == sw:
                continue  # no line crosses the cell
            n_cross += 1
            cfg = (nw << 3) | (ne << 2) | (sw << 1) | se
            if cfg == 4:  # only NE high
                start[q] = 2
            elif cfg == 11:  # only NE low
                start[q] = 1
            elif cfg == 6 or cfg == 9:  # saddles: by the centre
                mid = 0.25 * (zf[q - nx - 1] + zf[q - nx] + zf[q - 1] + zf[q])
                if cfg == 6 and not mid > level:
                    start[q] = 2
                elif cfg == 9 and mid > level:
                    start[q] = 1
            if start[q]:
                n_starts += 1
    cap = 2 * n_cross + n_starts + 8  # a cell entered at most twice
    pts = np.empty((cap, 2))
    starts = np.empty(n_starts + 1, np.int64)
    n_pts = 0
    n_lines = 0
    starts[0] = 0
    for q0 in range(n):
        s = start[q0]
        if s == 0:
            continue
        if s == 1:
            fwd0, left0 = -1, -nx
            lp = q0 - nx  # SE
        else:
            fwd0, left0 = -nx, 1
            lp = q0  # NE
        rp = lp - left0
        q, fwd, left = q0, fwd0, left0
        count = 0
        while True:
            z0, z1 = zf[lp], zf[rp]
            frac = (z1 - level) / (z1 - z0)
            if n_pts >= cap:
                cap *= 2
                grown = np.empty((cap, 2))
                grown[:n_pts] = pts[:n_pts]
                pts = grown
            xl, yl = np.float64(lp % nx), np.float64(lp // nx)
            xr, yr = np.float64(rp % nx), np.float64(rp // nx)
            pts[n_pts, 0] = xl * frac + xr * (1.0 - frac)
            pts[n_pts, 1] = yl * frac + yr * (1.0 - frac)
            n_pts += 1
            count += 1
            if q == q0 and fwd == fwd0 and left == left0 and count > 1:
                break
            ol, orr = lp + fwd, rp + fwd
            # 0: left, 1: right, 2: straight
            if high[ol] == 0:
                if high[orr] == 0:
                    turn = 0
                else:
                    mid = 0.25 * (zf[q - nx - 1] + zf[q - nx] + zf[q - 1] + zf[q])
                    turn = 1 if mid > level else 0
            elif high[orr] == 0:
                turn = 2
            else:
                turn = 1
            if not (q == q0 and fwd == fwd0 and left == left0):
                # the other starts of this line, passed in their own direction
                if (start[q] == 1 and fwd == -1 and left == -nx and turn == 1):
                    start[q] = 0
                elif (start[q] == 2 and fwd == -nx and left == 1 and turn == 0):
                    start[q] = 0
            if turn == 0:
                fwd, left = left, -fwd
                rp = ol
            elif turn == 1:
                fwd, left = -left, fwd
                lp = orr
            else:
                lp, rp = ol, orr
            q += fwd
        n_lines += 1
        starts[n_lines] = n_pts
    return pts[:n_pts], starts[:n_lines + 1], True
