"""Compiled twin of the light lines: a shadow arm's two light rays imaged in the side camera.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (checked by
``tests/pwb/pointing/test_kernels.py``). :func:`light_lines` is
:func:`pwb.pointing.triangulation.light_lines` (the readable definition) in one compiled
call: the knots on both rays, their projection (:func:`pwb.pointing.camera_kernels.project`)
and the interpolation between them (the two terms of each row of the interpolation
matrix, as :func:`pwb.pointing.line_kernels.knot_interp`), the same operations in the same
order. Models the compiled projection does not cover go to the reference.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pwb.config import POINTING, Pointing
from pwb.pointing import line_kernels
from pwb.pointing.camera_kernels import project
from pwb.pointing.line_kernels import _knot_interp, knot_interp
from pwb.pointing.observations import LightLines
from pwb.pointing.projection import model_consts
from pwb.pointing.triangulation import _line_tables
from pwb.pointing.triangulation import light_lines as _reference
from pwb.types import CameraModel


@njit(cache=True)
def _light_uv(L, O, F, tk, J, Wa, Wb, R, t, fx, fy, cx, cy, k):
    """(N, 4) samples ``(u_O, v_O, u_F, v_F)`` of the rays ``L + t (P - L)``, P = O, F."""
    nk = len(tk)
    knots = np.empty((2 * nk, 3))
    for r in range(2):
        P = O if r == 0 else F
        for j in range(nk):
            for c in range(3):
                knots[r * nk + j, c] = L[c] + tk[j] * (P[c] - L[c])
    uv = project(knots, R, t, fx, fy, cx, cy, k)
    uvk = np.empty((nk, 4))
    for j in range(nk):
        uvk[j, 0], uvk[j, 1] = uv[j, 0], uv[j, 1]
        uvk[j, 2], uvk[j, 3] = uv[nk + j, 0], uv[nk + j, 1]
    return _knot_interp(uvk, J, Wa, Wb)


def light_lines(origin_desk: np.ndarray, tip_desk: np.ndarray, light_world: np.ndarray,
                side_model: CameraModel, *, desk_z: float = 0.0,
                params: Pointing = POINTING) -> LightLines:
    """:func:`pwb.pointing.triangulation.light_lines`, compiled (same parameters and
    result)."""
    fast = model_consts(side_model)[8]
    if fast is None:
        return _reference(origin_desk, tip_desk, light_world, side_model, desk_z=desk_z,
                          params=params)
    L = np.asarray(light_world, np.float64)
    O = np.asarray(origin_desk, np.float64)
    F = np.asarray(tip_desk, np.float64)
    lz = float(L[2])
    t0 = max(0.0, (lz - desk_z - params.max_arm_height_m) / (lz - desk_z))
    t, tk, W = _line_tables(t0, params.line_samples)
    _, J, Wa, Wb = _sparse(W)
    fx, fy, cx, cy, k, R, tr = fast
    uv = _light_uv(L, O, F, tk, J, Wa, Wb, R, tr, fx, fy, cx, cy, k)
    return LightLines(L, O, F, t, uv[:, 0:2], uv[:, 2:4])


def _sparse(W: np.ndarray) -> tuple:
    """``knot_interp``'s per-matrix terms of ``W`` (made, and checked, once per matrix)."""
    entry = line_kernels._SPARSE.get(id(W))
    if entry is None or entry[0] is not W:
        knot_interp(W, np.zeros((W.shape[1], 1)))  # builds and checks the entry
        entry = line_kernels._SPARSE[id(W)]
    return entry

