"""Compiled pruning for the polyhedral visual hull's kernels
(:mod:`pwb.reconstruction.pvh_kernels`).

Stage: reconstruction, the hull's intersection (issue 15). Two ways to look at fewer ring
edges without changing what is found: each face plane's own top (:func:`face_tops`, where
its strip leaves another view's cone's box: the strip's lines and candidate edges end
there), and boxes of runs of consecutive ring edges (:func:`_edge_blocks`), tested before
their edges.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Consecutive ring edges per box in :func:`_edge_blocks`.
_BLOCK = 8


@njit(cache=True)
def _edge_blocks(ea, eb, vs):
    """Boxes of runs of ``_BLOCK`` consecutive ring edges within each view (a ring's edges
    lie close together): block ``k`` of view ``h`` (``bs[h] <= k < bs[h + 1]``) holds the
    edges from ``vs[h] + (k - bs[h]) * _BLOCK``; ``bb[k]`` is (x0, x1, y0, y1)."""
    nv = len(vs) - 1
    bs = np.zeros(nv + 1, np.int64)
    for h in range(nv):
        bs[h + 1] = bs[h] + (vs[h + 1] - vs[h] + _BLOCK - 1) // _BLOCK
    bb = np.empty((bs[nv], 4))
    for h in range(nv):
        for k in range(bs[h], bs[h + 1]):
            q0 = vs[h] + (k - bs[h]) * _BLOCK
            x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
            for q in range(q0, min(q0 + _BLOCK, vs[h + 1])):
                x0 = min(x0, ea[q, 0], eb[q, 0])
                x1 = max(x1, ea[q, 0], eb[q, 0])
                y0 = min(y0, ea[q, 1], eb[q, 1])
                y1 = max(y1, ea[q, 1], eb[q, 1])
            bb[k, 0], bb[k, 1], bb[k, 2], bb[k, 3] = x0, x1, y0, y1
    return bs, bb


@njit(cache=True)
def _inside_blocks(px, py, ea, eb, vs, h, bs, bb):
    """:func:`_inside_view` of view ``h``, skipping the blocks (:func:`_edge_blocks`) that
    lie wholly above or wholly at or below ``py`` (none of their edges can count)."""
    inside = False
    for k in range(bs[h], bs[h + 1]):
        if bb[k, 3] <= py or bb[k, 2] > py:
            continue
        q0 = vs[h] + (k - bs[h]) * _BLOCK
        for q in range(q0, min(q0 + _BLOCK, vs[h + 1])):
            ax, ay, bx, by = ea[q, 0], ea[q, 1], eb[q, 0], eb[q, 1]
            if (ay > py) != (by > py):
                xc = ax + (py - ay) * (bx - ax) / (by - ay)
                if px < xc:
                    inside = not inside
    return inside


@njit(cache=True)
def _below(f0a, f1a, f0b, f1b, H):
    """The lowest ``u`` in ``[0, H]`` from which both ``f0a + f1a u`` and ``f0b + f1b u``
    stay negative up to ``H``; ``H`` where there is none."""
    lo, hi = 0.0, np.inf
    for f0, f1 in ((f0a, f1a), (f0b, f1b)):
        if f1 == 0.0:
            if f0 >= 0.0:
                return H
        elif f1 < 0.0:
            lo = max(lo, -f0 / f1)
        else:
            hi = min(hi, -f0 / f1)
    if hi < H or lo >= H:
        return H
    return lo


@njit(cache=True)
def face_tops(lights, view, ea, eb, vs, desk_z, ztop, margin):
    """Per face plane, a height (m) its part of the hull stays below: ``ztop``, or lower
    where the face's strip leaves, above some height, the box of another view's cone's
    horizontal section (each shadow's box scaled about its light's foot), plus ``margin``.

    A face's strip at height ``z`` is its ring edge's segment scaled about its own light's
    foot; both it and a section's box bounds are linear in ``z``: the height above which
    the segment lies wholly on the far side of one of the box's four sides is where two
    linear functions turn negative (:func:`_below`). Rows 0 and 1 (desk, top) keep ``ztop``.
    """
    M = len(view)
    nv = len(vs) - 1
    box = np.empty((nv, 4))
    for h in range(nv):
        box[h, 0], box[h, 1] = np.inf, np.inf
        box[h, 2], box[h, 3] = -np.inf, -np.inf
        for q in range(vs[h], vs[h + 1]):
            box[h, 0] = min(box[h, 0], ea[q, 0])
            box[h, 1] = min(box[h, 1], ea[q, 1])
            box[h, 2] = max(box[h, 2], ea[q, 0])
            box[h, 3] = max(box[h, 3], ea[q, 1])
    H = ztop - desk_z
    zt = np.full(M, ztop)
    for e in range(2, M):
        i = view[e]
        Li = lights[i]
        ki = 1.0 / (Li[2] - desk_z)
        best = H
        for h in range(nv):
            if h == i or vs[h + 1] <= vs[h]:
                continue
            Lh = lights[h]
            kh = 1.0 / (Lh[2] - desk_z)
            for ax in range(2):
                pa, pb = ea[e, ax], eb[e, ax]
                sa, sb = (Li[ax] - pa) * ki, (Li[ax] - pb) * ki  # strip ends' slopes
                lo, hi = box[h, ax], box[h, ax + 2]
                slo, shi = (Lh[ax] - lo) * kh, (Lh[ax] - hi) * kh
                # both ends below the box's low side: p + s u - (lo + slo u) < 0
                best = min(best, _below(pa - lo, sa - slo, pb - lo, sb - slo, H))
                # both ends above its high side: (hi + shi u) - (p + s u) < 0
                best = min(best, _below(hi - pa, shi - sa, hi - pb, shi - sb, H))
        zt[e] = min(ztop, desk_z + best + margin)
    return zt
