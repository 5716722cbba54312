"""The compiled marching squares (pwb.reconstruction.contour_kernels) give contourpy's
lines bit for bit, and the trace falls back to contourpy where the compiled tracer does
not apply (a grid not framed above the level, a sample not finite).

Inputs: random grids framed by high samples, with saddles both ways and samples equal to
the level (quantised), and a cubic-upsampled synthetic shadow with two holes, an island
and a one-sample-wide gap, as the trace pads it. No renders: the rendered frames' grids
are checked in test_recon_kernels.
"""

from __future__ import annotations

import numpy as np
import pytest

from pwb.reconstruction import shadow_trace
from pwb.reconstruction.contour_kernels import closed_lines, framed_above


def _assert_same(got, ref):
    assert len(got) == len(ref)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)


def _framed(z):
    z = z.copy()
    z[0, :] = z[-1, :] = 1.0
    z[:, 0] = z[:, -1] = 1.0
    return z


def test_random_grids_match_contourpy():
    rng = np.random.default_rng(11)
    n_saddles = 0
    for k in range(200):
        z = rng.uniform(0.0, 1.0, (int(rng.integers(3, 24)), int(rng.integers(3, 24))))
        if k % 2:
            z = np.round(z * 4.0) / 4.0  # samples on the level, flat runs
        z = _framed(z)
        hi = z > 0.5
        n_saddles += int(np.sum(hi[1:, 1:] & hi[:-1, :-1] & ~hi[1:, :-1] & ~hi[:-1, 1:]))
        assert framed_above(z, 0.5)
        _assert_same(shadow_trace._contour_lines(z, 0.5), shadow_trace._contour_lines_ref(z, 0.5))
    assert n_saddles > 50


def test_upsampled_shadow_matches_contourpy():
    from pwb.reconstruction.kernels import upsample_cubic_padded

    v, u = np.mgrid[0:40, 0:50].astype(float)
    img = np.full((40, 50), 1.0)
    img[(u - 25) ** 2 / 300 + (v - 20) ** 2 / 150 < 1] = 0.05  # a shadow
    img[(u - 18) ** 2 + (v - 20) ** 2 < 9] = 0.95  # two holes
    img[(u - 32) ** 2 + (v - 18) ** 2 < 5] = 0.9
    img[(u - 18) ** 2 + (v - 20) ** 2 < 1.5] = 0.1  # an island in a hole
    img[:, 40] = 0.95  # a gap one pixel wide
    padded = upsample_cubic_padded(np.ascontiguousarray(img), shadow_trace._keys_weights(3))
    lines = shadow_trace._contour_lines(padded, 0.5)
    assert len(lines) >= 5
    assert all(np.array_equal(a[0], a[-1]) for a in lines)  # closed, as contourpy gives them
    _assert_same(lines, shadow_trace._contour_lines_ref(padded, 0.5))


@pytest.mark.parametrize("spoil", ["border_low", "nan_inside", "inf_inside", "nan_border"])
def test_falls_back_to_contourpy(spoil):
    rng = np.random.default_rng(3)
    z = _framed(rng.uniform(0.0, 1.0, (12, 15)))
    if spoil == "border_low":
        z[0, 4:9] = 0.1  # a line that meets the grid's border: open, contourpy traces it
    elif spoil == "nan_inside":
        z[5, 6] = np.nan
    elif spoil == "inf_inside":
        z[5, 6] = np.inf
    else:
        z[0, 3] = np.nan
    if spoil in ("border_low", "nan_border"):
        assert not framed_above(z, 0.5)
    else:
        assert framed_above(z, 0.5)
        assert not closed_lines(z, 0.5)[2]  # told not finite: nothing traced
    got = shadow_trace._contour_lines(z, 0.5)
    ref = shadow_trace._contour_lines_ref(z, 0.5)
    _assert_same(got, ref)
    assert got
