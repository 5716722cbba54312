"""Sub-pixel border localisation from partial areas (:mod:`pwb.reconstruction.border_mass`)
on exactly box-filtered shadows (supersampled coverage, no renderer: the edge is known)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from pwb.config import RECONSTRUCTION
from pwb.reconstruction.shadow_trace import shadow_contours

S = 12  # supersampling of the coverage per axis


def _raster(poly, size=48):
    off = (np.arange(S) + 0.5) / S - 0.5
    uu, vv = np.meshgrid(np.arange(size), np.arange(size))
    acc = np.zeros((size, size))
    for du in off:
        for dv in off:
            acc += shapely.contains_xy(poly, uu + du, vv + dv)
    return 1.0 - acc / S ** 2  # normalised: 0 in shadow, 1 lit


def _signed_dev(ring, poly, corner_px=2.0):
    """Signed distance of the ring's points to the true border (> 0: inside it), of the
    points farther than ``corner_px`` from any corner of ``poly`` (a box-filtered corner
    rounds: its level set is not the corner)."""
    pts = shapely.points(ring)
    corners = shapely.points(np.asarray(poly.exterior.coords)) if len(
        poly.exterior.coords) < 10 else shapely.points(np.empty((0, 2)))
    keep = np.ones(len(ring), bool)
    for c in corners:
        keep &= shapely.distance(pts, c) > corner_px
    d = shapely.distance(pts, poly.exterior)
    return np.where(shapely.contains(poly, pts), d, -d)[keep]


def _square(rng):
    ang = rng.uniform(0, np.pi / 2)
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    c = 24 + rng.uniform(-0.5, 0.5, 2)
    return Polygon(c + np.array([[-9, -9], [9, -9], [9, 9], [-9, 9]]) @ R.T)


@pytest.mark.parametrize("shape", ["square", "disc"])
def test_partial_areas_put_the_border_on_the_edge(shape):
    rng = np.random.default_rng(3)
    fine = dataclasses.replace(RECONSTRUCTION, ring_smooth_px=0.0, thin_feature_px=None)
    devs = {0.0: [], 3.0: []}
    for _ in range(3):
        poly = _square(rng) if shape == "square" else Point(
            *(24 + rng.uniform(-0.5, 0.5, 2))).buffer(8.0, 256)
        img = _raster(poly)
        for m in devs:
            c = shadow_contours(img, cfg=dataclasses.replace(fine, border_mass_px=m))
            devs[m].append(_signed_dev(c.outer_img[0], poly))
    crossing, mass = (np.abs(np.concatenate(devs[m])) for m in (0.0, 3.0))
    # the interpolated level crossing lands up to ~0.1 px off, by the edge's phase
    assert np.quantile(crossing, 0.9) > 0.05
    assert np.quantile(mass, 0.9) < 0.015
    assert abs(np.concatenate(devs[3.0]).mean()) < 0.005  # no bias in or out


@pytest.mark.parametrize("x0", [23.1, 23.4, 23.75])
def test_a_gap_a_pixel_wide_keeps_its_width(x0):
    """A lit gap 1.1 px wide between two shadows at any phase: the windows that hold both
    of its borders are refused (their ends are not full light and full shadow), the rest
    measure each border alone; the gap's width stays within 10 %."""
    w = 1.1
    a = Polygon([(10, 10), (x0, 10), (x0, 38), (10, 38)])
    b = Polygon([(x0 + w, 10), (38, 10), (38, 38), (x0 + w, 38)])
    img = _raster(a.union(b))
    c = shadow_contours(img, cfg=dataclasses.replace(
        RECONSTRUCTION, ring_smooth_px=0.0, thin_feature_px=None, border_mass_px=3.0))
    assert len(c.outer_img) == 2
    mid = [r[(r[:, 1] > 15) & (r[:, 1] < 33)] for r in c.outer_img]
    left, right = sorted(mid, key=lambda r: r[:, 0].mean())
    width = np.median(right[right[:, 0] < x0 + 3, 0]) - np.median(left[left[:, 0] > x0 - 3, 0])
    assert abs(width - w) < 0.1 * w
