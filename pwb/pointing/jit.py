"""Compile the pointing loop's kernels ahead of their first frame.

Stage: pointing, speed (issue 15). The compiled twins (:mod:`pwb.pointing.kernels`,
:mod:`~pwb.pointing.line_kernels`, :mod:`~pwb.pointing.plane_kernels`,
:mod:`~pwb.pointing.camera_kernels`, :mod:`~pwb.pointing.hand_kernels`,
:mod:`~pwb.pointing.light_kernels`, :mod:`~pwb.pointing.fist_kernels`,
:mod:`~pwb.pointing.region_kernels`, :mod:`~pwb.pointing.look_kernels`,
:mod:`~pwb.pointing.overlap_kernels`,
:func:`pwb.pointing.finger.mass_direction`, :func:`pwb.pointing.shoulder.turn_direction`) are
compiled by numba on their first call and cached in ``__pycache__`` beside their
modules (``cache=True``); later processes load them in a fraction of a second. A fresh
checkout would pay the compilation (several seconds) in its first frame pair:
:func:`warm_up` pays it instead, from ``scripts/setup.sh`` (or ``python -m
pwb.pointing.jit``). It runs every kernel once on small inputs of the types the tracker
passes (float32 images, float64 points, read-only sample grids).
"""

from __future__ import annotations

import time

import numpy as np


def warm_up() -> float:
    """Compile (or load from the cache) every pointing kernel; returns the seconds taken."""
    from pwb.pointing import camera_kernels as ck
    from pwb.pointing import finger as fg
    from pwb.pointing import fist_kernels as fk
    from pwb.pointing import hand_kernels as hk
    from pwb.pointing import kernels as k
    from pwb.pointing import line_kernels as lk
    from pwb.pointing import plane_kernels as pk
    from pwb.pointing import region_kernels as rk
    from pwb.pointing import tri_kernels as tk

    t0 = time.perf_counter()
    img = np.zeros((24, 32), np.float32)
    img[8:16, :20] = 1.0
    p, d = np.array([2.0, 12.0]), np.array([1.0, 0.0])
    k.edge_points(img, p, d, 0.5, t_range=(0.0, 9.0), half_width_px=6.0)
    fg.mass_direction(img, np.array([12.0, 12.0]), 3.0)
    k.limb_edges(img, p, d, 0.5, t_range=(0.0, 9.0), half_width_px=6.0)
    box = (slice(4, 20), slice(0, 24))
    out = np.zeros_like(img)
    k.side_change_into(out, img, img * 0.5, box, 0.12)
    k.shadow_change_into(out, img, img, box)
    for above in (False, True):
        rk.threshold_box(img, img * 0.5, above)
    from pwb.pointing.change_buffer import ChangeBuffer

    buf = ChangeBuffer()
    for b in (box, (slice(2, 10), slice(3, 30))):  # a second box: the last one re-zeroed
        rk.shadow_fill(img, img, img * 0.5, b, buf)
        rk.side_fill(img, img * 0.5, img, b, 0.12, buf)
    rk.shadow_fill(img, img, img * 0.5, box)
    for b in (buf, None):  # the views' one call: box, grown box and fill
        rk.shadow_regions(img, img, img * 0.5, 6, b)
        rk.side_regions(img, img * 0.5, img, 8, 0.12, b)
    m = (img > 0.5).astype(np.uint8) * np.uint8(255)
    rk.border_runs(m[12], img[12], 0.5)  # a row
    rk.border_runs(m[:, 3], img[:, 3], 0.5)  # a column (strided)
    rk.border_runs_in(m[:, 3], img[:, 3], 0.5, 2, 20)
    line = np.column_stack([np.linspace(1.0, 30.0, 40), np.full(40, 12.0)])
    lk.first_crossing(img, line, 0.5)
    lk.last_exit(img, line, 0.5)
    lk.local_tip(img, np.array([19.0, 12.0]), p, 0.5)
    lk.refine_tip(img, p, np.array([19.0, 12.0]), 0.5)
    lk.mask_box(np.zeros((4, 16), np.uint8))
    c = np.array([[0, 0], [0, 5], [5, 5], [5, 0]], np.int32)
    lk.contour_scan(c, 1)
    lk.farthest(c, 2.5, 0.0)
    from pwb.config import POINTING

    for axis, on, prof in ((1, m[12], img[12]), (0, m[:, 3], img[:, 3])):  # row, column
        rk.contour_arm(c, axis, on, prof, 0.5, 2, 20, POINTING.min_area_px,
                       POINTING.min_segment_px, axis == 0)
        rk.contour_arm_tip(c, axis, on, prof, 0.5, 2, 20, POINTING.min_area_px,
                           POINTING.min_segment_px, axis == 0, img, lk._arange(-3.0, 3.0, 0.5),
                           lk._arange(-4.0, 4.0, 0.125), 0.125)
    W = np.eye(4)[[0, 1, 1, 2, 3]] * 1.0
    W.flags.writeable = False
    lk.knot_interp(W, np.ones((4, 4)))
    rays = np.array([[0.0, 0.1, 1.0], [0.1, 0.0, 1.0], [0.1, 0.1, 1.0], [0.0, 0.2, 1.0]])
    pk.axis_plane(np.zeros(3), rays, rays[::-1].copy(), np.array([0.0, 0.0, 1.0]))
    kk = np.zeros(5)
    ck.project(rays, np.eye(3), np.zeros(3), 100.0, 100.0, 16.0, 12.0, kk)
    ck.rays(line, 100.0, 100.0, 16.0, 12.0, kk, np.eye(3), 20, 1e-12)
    ck.desk_points(line, 100.0, 100.0, 16.0, 12.0, kk, np.eye(3), 20, 1e-12, np.zeros(3),
                   0.0)
    edges = line[:5].copy()
    tk.axis_point(edges, edges + 1.0, 2.0, 12.0, 19.0, 12.0, 100.0, 100.0, 16.0, 12.0, kk,
                  np.eye(3), 20, 1e-12, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.1, 0.0, 0.0, 0.1, 0.0,
                  0.5, 0.05)
    tk.light_axis_plane(rays, rays[::-1].copy(), 0.0, 0.0, 2.0, 0.1, 0.0, 0.0)
    for crossing in (False, True):  # the triangulation's cut (its arguments' types)
        tk.cut(0.0, 0.0, 2.0, 0.1, 0.0, 0.0, 0.3, 0.1, 0.0, crossing, 0.1, crossing, edges,
               edges + 1.0, 2.0, 12.0, 19.0, 12.0, 1.0, 12.0, 100.0, 100.0, 16.0, 12.0, kk,
               np.eye(3), 20, 1e-12, 0.0, 0.0, 0.0, 0.05, 0.1, 0.0)
    tip = np.array([19.5, 12.0])
    hk.far_end_fingers(img, tip, d, 0.5, back_px=(2.0, 6.0), half_width_px=6.0,
                       max_shift_px=4.0, min_width_px=2.0, index_frac=0.11,
                       thumb_back_px=(3.0, 8.0))
    hk.hand_width(img, tip, d, 0.5, 6.0)
    hk.fist_corner(img, tip, d, 0.5, radius_px=4.0, round_px=1.0)
    fk.front_slope(img, tip, d, 0.5, 0.01)
    from pwb.pointing.shoulder import turn_direction

    turn_direction(img, np.array([10.0, 12.0]), d, 0.5, min_turn=0.17, max_px=20.0)
    _light_lines_warm_up()
    _look_warm_up(img)
    from pwb.pointing import overlap_kernels as ok

    pts = np.column_stack([np.arange(6.0) * 2.0, np.zeros(6)])
    ok.consensus_line(pts, np.ones(6), 1.0)
    ok.median_nearest(pts, pts[:2])
    return time.perf_counter() - t0


def _look_warm_up(img: np.ndarray) -> None:
    """:func:`pwb.pointing.look_kernels.look` with the types
    :func:`pwb.pointing.side_view.look_along` passes (the light lines as column slices of
    one array, read-only sample grids)."""
    from pwb.pointing.kernels import _arange
    from pwb.pointing.look_kernels import look

    uv = np.zeros((40, 4))
    uv[:, 0] = uv[:, 2] = np.linspace(1.0, 30.0, 40)
    uv[:, 1], uv[:, 3] = 12.0, 11.0
    t = np.linspace(0.2, 1.0, 40)
    t.flags.writeable = False
    a = _arange(-3.0, 3.0, 0.5)
    look(img, uv[:, 0:2], uv[:, 2:4], t, np.array([0.0, 0.0, 2.0]), np.array([0.1, 0.0, 0.0]),
         np.eye(3), np.array([0.0, 0.0, 3.0]), 100.0, 100.0, 16.0, 12.0, np.zeros(5), 0.5, 6,
         2.0, 12.0, 19.0, 12.0, a, a, a, a, a, 0, img.shape[0], 0, img.shape[1])


def _light_lines_warm_up() -> None:
    """:func:`pwb.pointing.light_kernels.light_lines` on a small camera."""
    from pwb.pointing.light_kernels import _light_uv

    tk = np.linspace(0.2, 1.0, 5)
    tk.flags.writeable = False  # as _line_tables makes it
    J = np.array([0, 1, 2, 3], np.int64)
    w = np.full(4, 0.5)
    _light_uv(np.array([0.0, 0.0, 2.0]), np.array([0.1, 0.0, 0.0]), np.array([0.3, 0.1, 0.0]),
              tk, J, w, w, np.eye(3), np.array([0.0, 0.0, 3.0]), 100.0, 100.0, 16.0, 12.0,
              np.zeros(5))


if __name__ == "__main__":
    import sys

    sys.stdout.write(f"pointing kernels ready in {warm_up():.1f} s\n")
