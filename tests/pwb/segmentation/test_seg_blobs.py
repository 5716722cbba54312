"""Segmentation: normalisation, frame checks, blobs, per-blob Otsu, sub-pixel contours."""

from __future__ import annotations

import cv2
import numpy as np

from pwb.segmentation.blobs import border_zone, find_blobs, otsu_split
from pwb.segmentation.contours import (
    complex_moments,
    polygon_area_centroid,
    refine_contour,
    refine_contours,
)
from pwb.segmentation.normalise import Normaliser, check_frame, normalise

H, W = 120, 160


def disc_image(cx, cy, r, level=0.8, ss=8):
    yy, xx = np.mgrid[0:H * ss, 0:W * ss] / ss - (0.5 - 0.5 / ss)
    big = ((xx - cx) ** 2 + (yy - cy) ** 2 < r * r).astype(np.float32)
    return big.reshape(H, ss, W, ss).mean(axis=(1, 3)) * level


def test_normalise_maps_background_to_0_and_white_to_1():
    bg = np.linspace(0.01, 0.05, W, dtype=np.float32)[None].repeat(H, 0)
    white = bg + np.linspace(0.5, 0.9, H, dtype=np.float32)[:, None]
    img = bg + 0.5 * (white - bg)
    before = img.copy()
    n = normalise(img, bg, white)
    assert np.allclose(n, 0.5, atol=1e-5)
    assert np.array_equal(img, before)  # input untouched
    assert np.allclose(Normaliser(bg, white)(white), 1.0, atol=1e-5)


def test_outside_active_area_reads_zero():
    bg = np.zeros((H, W), np.float32)
    white = np.full((H, W), 0.8, np.float32)
    white[:, :5] = 0.01  # beyond the glass
    n = Normaliser(bg, white)(np.full((H, W), 0.5, np.float32))
    assert np.all(n[:, :5] == 0) and np.allclose(n[:, 5:], 0.625)


def test_check_frame_flags_bad_input():
    ok = np.full((H, W), 0.1, np.float32)
    assert check_frame(ok, (H, W)).ok
    assert not check_frame(ok[:, :-1], (H, W)).ok
    assert "dtype" in check_frame((ok * 255).astype(np.uint8), (H, W)).reason
    assert not check_frame(np.zeros((H, W), np.float32), (H, W)).ok
    assert "saturated" in check_frame(np.ones((H, W), np.float32), (H, W)).reason
    assert not check_frame(np.full((H, W, 3), 0.1, np.float32), (H, W)).ok
    bad = ok.copy()
    bad[0, 0] = np.nan
    assert not check_frame(bad, (H, W)).ok
    assert not check_frame([[0.1]], (H, W)).ok


def test_subpixel_contour_recovers_a_disc():
    img = disc_image(70.37, 55.81, 20.3)
    m = (img > 0.3).astype(np.uint8)
    (c,), _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    p = refine_contour(img, c.reshape(-1, 2), 0.4)
    r = np.hypot(p[:, 0] - 70.37, p[:, 1] - 55.81)
    assert abs(r.mean() - 20.3) < 0.02 and r.std() < 0.08
    a, cen = polygon_area_centroid(p)
    assert np.allclose(cen, [70.37, 55.81], atol=0.02)
    assert abs(abs(a) - np.pi * 20.3**2) / (np.pi * 20.3**2) < 0.005


def test_blobs_centroid_holes_and_border_flag():
    img = disc_image(50.2, 60.6, 18) - disc_image(50.2, 60.6, 8) + disc_image(150, 60, 15)
    zone = border_zone(np.ones((H, W), bool))
    blobs = find_blobs(img.astype(np.float32), min_area_px=20, zone=zone, threshold=0.3)
    assert len(blobs) == 2
    ring = min(blobs, key=lambda b: b.bbox[0])
    cut = max(blobs, key=lambda b: b.bbox[0])
    assert len(ring.holes_img) == 1 and not ring.cut
    assert cut.cut  # runs off the right border
    _, c = polygon_area_centroid(ring.outer_img)
    assert np.allclose(c, [50.2, 60.6], atol=0.03)


def test_per_blob_otsu_drops_a_reflection_halo():
    obj = disc_image(80, 60, 12, level=0.8)
    yy, xx = np.mgrid[0:H, 0:W]
    halo = 0.4 * np.exp(-((xx - 100) ** 2 + (yy - 60) ** 2) / (2 * 14.0**2))  # a hand glow
    img = (obj + np.where(obj > 0.7, 0, halo)).astype(np.float32)
    blobs = find_blobs(img, min_area_px=20, threshold=0.3)
    assert len(blobs) == 1
    b = blobs[0]
    assert b.threshold > 0.3  # the blob's own Otsu threshold was used
    _, c = polygon_area_centroid(b.outer_img)
    assert np.hypot(c[0] - 80, c[1] - 60) < 0.5


def test_otsu_split_two_classes():
    rng = np.random.default_rng(0)
    v = np.r_[np.full(300, 0.35), np.full(500, 0.8)] + rng.normal(0, 0.01, 800)
    t, dim, bright, frac = otsu_split(v, 0.3, float(v.max()))
    assert 0.37 < t < 0.78 and abs(frac - 0.375) < 0.01 and dim < 0.6 * bright


def test_complex_moments_rotate_with_the_shape():
    sq = np.array([[-2.0, -1], [2, -1], [2, 1], [-2, 1]])
    th = 0.3
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    m0 = complex_moments([sq], np.zeros(2), ((2, 0), (1, 1)))
    m1 = complex_moments([sq @ R.T], np.zeros(2), ((2, 0), (1, 1)))
    assert np.isclose(m0[1].real, 8 * (16 + 4) / 12)  # polar moment of a 4x2 rectangle
    assert np.isclose(np.angle(m1[0]) - np.angle(m0[0]), 2 * th)


def test_refine_contours_batched_equals_one_by_one():
    img = disc_image(50.2, 60.6, 18) - disc_image(50.2, 60.6, 8) + disc_image(120, 50, 15, 0.6)
    m = (img > 0.25).astype(np.uint8)
    cs, hier = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    holes = [bool(h[3] != -1) for h in hier[0]]
    levels = [0.4 if c[:, 0, 0].max() < 100 else 0.3 for c in cs]
    batched = refine_contours(img, [c.reshape(-1, 2) for c in cs], levels, holes)
    for c, lv, h, b in zip(cs, levels, holes, batched, strict=True):
        one = refine_contour(img, c.reshape(-1, 2), lv, hole=h)
        assert one.shape == b.shape and np.allclose(one, b, rtol=0, atol=1e-9)
    assert refine_contours(img, [], [], []) == []


def test_check_frame_percentile_leaves_the_image_alone():
    img = np.linspace(0, 1, H * W, dtype=np.float32).reshape(H, W)
    before = img.copy()
    assert check_frame(img, (H, W)).ok
    assert np.array_equal(img, before)
    tiny = np.full((1, 1), 0.5, np.float32)
    assert check_frame(tiny, (1, 1)).ok and tiny[0, 0] == 0.5
