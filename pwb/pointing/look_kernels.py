"""Compiled twin of one shadow arm's look along its light lines in the side view.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (the same results,
checked by ``tests/pwb/pointing/test_kernels.py``). :func:`look` is the common path of
:func:`pwb.pointing.side_view.look_along` (the readable definition, ``compiled=False``) in
one compiled call, made of the same compiled searches in the same order:

1. the crossing of the light's ray to the shadow's origin
   (:func:`pwb.pointing.line_kernels.first_crossing`), its ray parameter interpolated
   and its 3D point projected (:func:`pwb.pointing.camera_kernels.project`);
2. the fingertip where the ray to the shadow's tip last leaves the arm
   (:func:`~pwb.pointing.line_kernels.last_exit`, then
   :func:`~pwb.pointing.line_kernels.local_tip`), else the region's farthest point
   refined (:func:`~pwb.pointing.line_kernels.refine_tip`);
3. the upper arm's edges from the crossing toward the fingertip
   (:func:`pwb.pointing.kernels.edge_points`).

Where step 3 finds no edges (a bent arm, profiles cut by the border) the caller goes on
as the reference does (:func:`pwb.pointing.limb.limb_edges`, then the silhouette's own
axis). One call instead of a dozen small ones, each with its Python wrapper.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pwb.pointing.camera_kernels import project
from pwb.pointing.change_buffer import cached_table
from pwb.pointing.kernels import _arange, _edge_points
from pwb.pointing.line_kernels import _first_crossing_in, _last_exit_in, _local_tip, _refine_tip

#: ``edge_state`` of :func:`look`: no crossing (no edges searched), edges found, none found
NO_CROSSING, EDGES, NO_EDGES = 0, 1, 2


@njit(cache=True)
def look(img, line_o, line_f, t, L, O, R, tv, fx, fy, cx, cy, k, level, radius_px,
         ox, oy, rx, ry, offs, ts_tip, ts_region, ts_edge, ss_edge, r0, r1, c0, c1):
    """One shadow arm's side view (see the module header).

    Parameters
    ----------
    img : (H, W) float32
        The side change image.
    line_o, line_f : (N, 2) float64
        The light's rays to the shadow's origin and fingertip in side pixels.
    t : (N,) float64
        Their ray parameters.
    L, O : (3,) float64
        The light and the shadow's origin (world m).
    R, tv, fx, fy, cx, cy, k
        The side camera (:func:`pwb.pointing.projection.model_consts`' compiled set).
    level : float
        ``side_level``.
    radius_px : int
        ``side_tip_radius_px``.
    ox, oy, rx, ry : float
        The side region's origin and pixel-level farthest point.
    offs, ts_tip, ts_region : (M,) float64
        :func:`~pwb.pointing.line_kernels.refine_tip`'s lateral offsets and its steps
        along for the line's tip (reach 4 px) and for the region's (``4 + side_bridge_px``).
    ts_edge, ss_edge : (M,) float64
        :func:`~pwb.pointing.kernels.edge_points`' steps along and across.
    r0, r1, c0, c1 : int
        Rows ``[r0, r1)`` and columns ``[c0, c1)`` outside which ``img`` is 0: the lines'
        samples there are not computed (:func:`pwb.pointing.line_kernels._on_line`).

    Returns
    -------
    crossed, crossing_t, cu, cv, tx, ty, edge_state, left, right, ux, uy
        Whether the crossing was found, its parameter and image; the fingertip; the
        edges' state (:data:`EDGES` with the edge points and the axis direction).
    """
    n = len(t)
    crossed = False
    ct = cu = cv = 0.0
    idx = _first_crossing_in(img, line_o, level, 1.0, r0, r1, c0, c1)
    if idx >= 0:
        i = min(max(math.floor(idx), 0), n - 2)
        ct = t[i] + (idx - i) * (t[i + 1] - t[i])
        p = np.empty((1, 3))
        for c in range(3):
            p[0, c] = L[c] + ct * (O[c] - L[c])
        uv = project(p, R, tv, fx, fy, cx, cy, k)
        cu, cv = uv[0, 0], uv[0, 1]
        crossed = True
    fu, fv = (cu, cv) if crossed else (ox, oy)
    found = False
    tx = ty = 0.0
    e = _last_exit_in(img, line_f, level, r0, r1, c0, c1)
    if e >= 0:
        i = min(max(math.floor(e), 0), n - 2)
        nu = line_f[i, 0] + (e - i) * (line_f[i + 1, 0] - line_f[i, 0])
        nv = line_f[i, 1] + (e - i) * (line_f[i + 1, 1] - line_f[i, 1])
        bu, bv = _local_tip(img, round(nu), round(nv), fu, fv, level, radius_px)
        if bu >= 0:
            tx, ty = _refine_tip(img, fu, fv, float(bu), float(bv), level, offs, ts_tip,
                                 0.125, 2.0)
            found = True
    if not found:
        tx, ty = _refine_tip(img, ox, oy, rx, ry, level, offs, ts_region, 0.125, 2.0)
    state = NO_CROSSING
    left = np.empty((0, 2))
    right = np.empty((0, 2))
    ux = uy = 0.0
    if crossed:
        state = NO_EDGES
        dx, dy = tx - cu, ty - cv
        norm = math.sqrt(dx * dx + dy * dy)
        if not norm < 1e-9:
            el, er, ax, ay, ok = _edge_points(img, cu, cv, dx / norm, dy / norm, ts_edge,
                                              ss_edge, level, 2)
            if ok:
                state, left, right, ux, uy = EDGES, el, er, ax, ay
    return crossed, ct, cu, cv, tx, ty, state, left, right, ux, uy


def look_steps(params) -> tuple:
    """:func:`look`'s five sample grids for ``params`` (a :class:`pwb.config.Pointing`):
    ``offs, ts_tip, ts_region, ts_edge, ss_edge`` (read-only), made once per ``params``."""
    return cached_table(params, "look_steps", lambda: _look_steps(params))


def _look_steps(params) -> tuple:
    hw = float(params.side_axis_half_width_px)
    t0, t1 = params.side_axis_px
    return (_arange(-3.0, 3.0, 0.5), _arange(-4.0, 4.0, 0.125),
            _arange(-4.0 - params.side_bridge_px, 4.0 + params.side_bridge_px, 0.125),
            _arange(float(t0), float(t1), 1.5), _arange(-hw, hw, 0.5))


def box_bounds(img: np.ndarray, box: tuple[slice, slice] | None) -> tuple[int, int, int, int]:
    """:func:`look`'s ``r0, r1, c0, c1`` of a (rows, cols) ``box`` outside which ``img`` is
    0 (the whole image where None)."""
    if box is None:
        return 0, img.shape[0], 0, img.shape[1]
    rows, cols = box
    return rows.start, rows.stop, cols.start, cols.stop
