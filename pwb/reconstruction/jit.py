"""Compile the reconstruction's kernels (the shadow polygons', the visual hull's) ahead of
the first capture.

Stage: reconstruction, speed (issue 15). The compiled twins in
:mod:`pwb.reconstruction.kernels` are compiled by numba on their first call and cached in
``__pycache__`` beside their module (``cache=True``); :func:`warm_up` pays the compilation
from ``scripts/setup.sh`` (or ``python -m pwb.reconstruction.jit``) instead of the first
capture. It runs every kernel once on small inputs of the types the stage passes (float32
frames, float64 rings and desk maps, read-only bases).
"""

from __future__ import annotations

import time

import numpy as np


def warm_up() -> float:
    """Compile (or load from the cache) every reconstruction kernel; returns the seconds."""
    from pwb.reconstruction import kernels as k

    t0 = time.perf_counter()
    ring = np.array([[2.0, 2.0], [6.0, 2.0], [6.0, 6.0], [2.0, 6.0]])
    k.any_point_farther(ring, ring + 0.5, np.array([1, 2, 3, 0], np.int64), 1.0)
    img = np.ones((12, 16), np.float32)
    img[4:8, 4:8] = 0.1
    Ut = np.ones((3, 16), np.float32)
    Ut.flags.writeable = False
    k.normalise_into(img, np.full((12, 3), 1.0 / 3.0, np.float32), Ut, 0.03, 0.5,
                     np.empty_like(img))
    k.outside_median(img.astype(np.float64), ring, 1.5, 64)
    from pwb.reconstruction.shadow_ratio import _lit_design_t, _lit_gram

    At, G = _lit_design_t(48, 64, 8, 4), _lit_gram(48, 64, 8, 4)  # read-only, as cached
    k.lit_fit(np.linspace(0.5, 1.0, 48), 6, 8, At, G, 0.95, 0.8, 4)
    from pwb.reconstruction.shadow_trace import _keys_weights

    k.upsample_cubic(np.ones((5, 6)), _keys_weights(3))
    k.upsample_cubic_padded(np.ones((5, 6)), _keys_weights(3))
    from pwb.reconstruction.contour_kernels import closed_lines, framed_above

    framed = np.ones((6, 7))
    framed[2:4, 2:5] = 0.2
    framed_above(framed, 0.5)
    closed_lines(framed, 0.5)
    m = np.zeros((16, 20, 2))
    m.flags.writeable = False  # as _desk_map caches it
    k.desk_lookup(m, ring, 2, np.empty_like(ring))
    from pwb.reconstruction.border_mass import refine_ring_by_mass
    from pwb.reconstruction.shadow_trace import smooth_ring

    a = np.linspace(0.0, 6.2, 40)
    circle = 6.0 * np.stack([np.cos(a), np.sin(a)], axis=1)
    smooth_ring(circle, 1.0, keep_radius_px=2.0)
    from pwb.reconstruction.ring_kernels import ring_prep

    ring_prep(np.vstack([circle, circle[:1]]), 3, 0.5, 0.5)
    for im in (img, img.astype(np.float64)):  # both axes' layouts (the image and its .T)
        refine_ring_by_mass(im, ring + 1.0)
    from pwb.reconstruction.simplify_kernels import refit_rings

    sq = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0], [0.0, 2.0]])
    refit_rings(sq, np.array([0, 6]), sq[[0, 2, 4, 5]], np.array([0, 4]), 0.1)
    from pwb.reconstruction.contain import contained_rings

    contained_rings([circle], [np.arange(0, 40, 5)], [1.0], k_noise=1.0, corr_m=1.0,
                    max_move_m=0.5)
    from pwb.reconstruction.pvh import warm_up as pvh_warm_up

    pvh_warm_up()  # the visual hull's kernels (pvh_kernels, pvh_mesh_kernels)
    return time.perf_counter() - t0


if __name__ == "__main__":
    import sys

    sys.stdout.write(f"reconstruction kernels ready in {warm_up():.1f} s\n")
