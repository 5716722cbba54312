"""Shadow polygons: normalisation, sub-pixel contours, outer vs hole borders, desk mapping."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.reconstruction.polygons import (
    lit_level,
    normalise_shadow,
    outside_is_lit,
    shadow_contours,
    shadow_polygon,
)
from pwb.rig import load_rig


def _lit(H=240, W=320):
    v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    r2 = ((u - W / 2) ** 2 + (v - H / 2) ** 2) / (W * W / 4 + H * H / 4)
    return (0.7 * (1 - 0.4 * r2)).astype(np.float32)


def _square_with_hole(H=240, W=320, outer=(100, 60, 200, 160), hole=(130, 90, 170, 130),
                      ss=8):
    """Box-filtered ratio image: a dark square with a lit square hole (pixel-exact areas)."""
    v, u = np.mgrid[0:H * ss, 0:W * ss].astype(np.float64)
    u = (u + 0.5) / ss - 0.5
    v = (v + 0.5) / ss - 0.5

    def inside(b):
        return (u >= b[0]) & (u < b[2]) & (v >= b[1]) & (v < b[3])

    dark = inside(outer) & ~inside(hole)
    return 1.0 - dark.reshape(H, ss, W, ss).mean(axis=(1, 3))


def test_lit_level_ignores_shadows():
    lit = _lit()
    img = lit * _square_with_hole()
    est = lit_level(img)
    assert np.max(np.abs(est / lit - 1)) < 0.01


def test_normalise_with_background_is_a_division():
    lit = _lit()
    img = lit * 0.25
    assert np.allclose(normalise_shadow(img, lit), 0.25, atol=1e-6)


def test_contours_outer_and_hole_sub_pixel():
    c = shadow_contours(_square_with_hole(outer=(100.3, 60.6, 200.2, 160.1)))
    assert len(c.outer_img) == 1 and len(c.holes_img) == 1
    assert not c.touches_border and c.top_row_px == 0
    ring = c.outer_img[0]
    # the half-level crossing of a box-filtered step sits on the true edge (read along the
    # edges' middle: the smoothing along the border rounds a square corner by ~0.2 px); the
    # cubic between pixel samples errs by up to 0.1 px with the edge's phase, and the image's
    # 1/8 px coverage steps put the edge at 200.25 where it is asked at 200.2
    mid_v = ring[np.abs(ring[:, 1] - 110) < 30]
    mid_u = ring[np.abs(ring[:, 0] - 150) < 30]
    assert abs(mid_v[:, 0].min() - 100.3) < 0.15 and abs(mid_v[:, 0].max() - 200.2) < 0.15
    assert abs(mid_u[:, 1].min() - 60.6) < 0.15 and abs(mid_u[:, 1].max() - 160.1) < 0.15


def test_outside_probe_tells_borders_apart():
    ratio = _square_with_hole()
    c = shadow_contours(ratio)
    assert outside_is_lit(ratio, c.outer_img[0])
    assert not outside_is_lit(ratio, c.holes_img[0])
    # orientation does not matter
    assert outside_is_lit(ratio, c.outer_img[0][::-1])


def test_polygon_on_desk_has_the_hole(rig):
    model = rig.under_camera.model()
    sp = shadow_polygon(_square_with_hole(), model, 0, tol_m=1e-3)
    assert sp.usable
    (poly,) = sp.region_desk.geoms
    assert len(poly.interiors) == 1
    px = 1.6 / 320  # metres per pixel on the desk
    assert poly.area == pytest.approx((100 * 100 - 40 * 40) * px * px, rel=0.02)
    from pwb.reconstruction.polygons import region_rings
    from pwb.reconstruction.shadow_trace import _signed_area

    ((ext, holes),) = region_rings(sp.region_desk)
    assert _signed_area(ext) > 0 and _signed_area(holes[0]) < 0  # outer CCW, hole CW


def test_border_cut_and_empty_flags(rig):
    model = rig.under_camera.model()
    cut = shadow_polygon(_square_with_hole(outer=(-5, 60, 80, 160), hole=(0, 0, 0, 0)), model, 1)
    assert "cut_by_desk_edge" in cut.flags and not cut.usable
    empty = shadow_polygon(np.ones((240, 320)), model, 2)
    assert "empty" in empty.flags
    speck = shadow_polygon(_square_with_hole(outer=(100, 100, 102, 102), hole=(0, 0, 0, 0)),
                           model, 3)
    assert not speck.usable


def test_distortion_is_undone(rig):
    """A rig with lens distortion maps the same desk square to the same polygon."""
    from dataclasses import replace

    dist = np.array([-0.05, 0.01, 0, 0, 0])
    m0 = rig.under_camera.model()
    m1 = replace(m0, dist=dist)
    # where the distorted camera images the corners of a desk square
    sq = np.array([[-0.2, -0.1, 0], [0.2, -0.1, 0], [0.2, 0.2, 0], [-0.2, 0.2, 0]])
    uv = m1.project(sq)
    back = m1.unproject_to_plane(uv, 0.0)
    assert np.allclose(back, sq, atol=1e-6)


def test_reference_rig_loads():
    assert load_rig("scenes/rigs/reference.toml").ceiling.count == 7


def test_batched_desk_mapping_matches_the_camera_model(rig):
    """The polygons' looked-up unprojection is the camera model's: within 2 um on the desk
    for a lens like the reference's (the look-up's documented error), exact off the map."""
    from dataclasses import replace

    from pwb.reconstruction.desk_map import _img_to_desk
    from pwb.reconstruction.polygons import pixels_to_desk

    model = replace(rig.under_camera.model(), dist=np.array([-0.05, 0.012, 1e-3, -5e-4, 0]))
    rng = np.random.default_rng(3)
    rings = [rng.uniform([-1.5, -1.5], [320.5, 240.5], (n, 2)) for n in (5, 400, 3)]
    got = _img_to_desk(rings, model, 0.01)
    assert [len(g) for g in got] == [5, 400, 3]
    for r, g in zip(rings, got, strict=True):
        assert np.abs(g - model.unproject_to_plane(r, 0.01)[:, :2]).max() < 2e-6
    far = np.array([[-40.0, 10.0], [100.0, 300.0], [12.25, 7.5]])  # two beyond the map's rim
    exact = model.unproject_to_plane(far, 0.01)[:, :2]
    got = pixels_to_desk(far, model, 0.01)
    assert np.allclose(got[:2], exact[:2], rtol=0, atol=1e-12)
    assert np.abs(got[2] - exact[2]).max() < 2e-6


def test_lit_level_with_a_large_shadow():
    """More than half the blocks in shadow: the fit sums the kept blocks directly."""
    lit = _lit()
    img = lit * _square_with_hole(outer=(20, 20, 300, 200), hole=(0, 0, 0, 0))
    img[:, 300:] = lit[:, 300:]
    est = lit_level(img)
    assert np.max(np.abs(est[:, 305:] / lit[:, 305:] - 1)) < 0.05


def test_simplification_keeps_each_rings_area():
    """Douglas-Peucker cuts inside round borders; the offset gives each ring its area back
    (the outer border's and the hole's separately), with no more vertices."""
    from shapely.geometry import Point
    from shapely.geometry import Polygon as P

    from pwb.reconstruction.polygons import as_multipolygon, simplify_region

    for outer_r, hole_r in ((0.05, 0.02), (0.03, 0.012)):
        ann = Point(0, 0).buffer(outer_r, 256).difference(Point(0, 0).buffer(hole_r, 256))
        plain = ann.simplify(1.5e-3, preserve_topology=False)
        got = simplify_region(as_multipolygon(ann), 1.5e-3, 1e-6).geoms[0]
        for ring_got, ring_plain, ring_true in ((got.exterior, plain.exterior, ann.exterior),
                                                (got.interiors[0], plain.interiors[0],
                                                 ann.interiors[0])):
            a_true = P(ring_true).area
            assert abs(P(ring_got).area / a_true - 1) < 5e-3
            assert P(ring_plain).area / a_true - 1 < -5e-3  # what plain DP loses
            assert len(ring_got.coords) <= len(ring_plain.coords)


def test_offsets_of_every_ring_at_once_match_ring_by_ring():
    """Several holes: the vectorised offset (one shapely call a step) gives the rings the
    ring-by-ring reference gives, to the bit, with and without a margin."""
    from shapely.geometry import Point
    from shapely.geometry import Polygon as P

    from pwb.reconstruction.simplify import _offset_rings_all, _offset_rings_each

    rng = np.random.default_rng(3)
    base = Point(0, 0).buffer(0.08, 128)
    for x, y, r in ((-0.04, 0, 0.015), (0.03, 0.02, 0.012), (0.02, -0.04, 0.01),
                    (0.045, -0.01, 0.0004)):  # the last: too small to offset
        base = base.difference(Point(x, y).buffer(r, 64))
    noisy = P(base.exterior.coords[:-1] + rng.normal(0, 2e-4, (len(base.exterior.coords) - 1, 2)),
              list(base.interiors))
    assert noisy.is_valid and len(noisy.interiors) == 4
    simple = noisy.simplify(1.5e-3, preserve_topology=True)
    for margin in (0.0, 5e-4):
        e_ref, h_ref = _offset_rings_each(simple, noisy, 1.5e-3 + margin, margin)
        e_all, h_all = _offset_rings_all(simple, noisy, 1.5e-3 + margin, margin)
        assert e_all.wkb == e_ref.wkb
        assert [h.wkb for h in h_all] == [h.wkb for h in h_ref]
        assert e_all.wkb != simple.exterior.wkb  # the outer border did move


def test_refitted_simplification_follows_the_border_not_its_noise():
    """A noisy round border: with Douglas-Peucker's vertices moved to the corners of the
    spans' least-squares lines the polygon lies closer to the true circle than through the
    noisy samples it keeps, with the same vertex count (a mitre may bevel one) and a valid
    polygon (holes too)."""
    import shapely
    from shapely.geometry import Polygon as P

    from pwb.reconstruction.polygons import as_multipolygon, simplify_region

    rng = np.random.default_rng(3)
    a = np.linspace(0, 2 * np.pi, 400, endpoint=False)

    def ring(r, sign):
        rr = r + rng.normal(0, 0.6e-3, len(a))
        return np.column_stack([rr * np.cos(sign * a), rr * np.sin(sign * a)])

    noisy = P(ring(0.05, 1), [ring(0.02, -1)])
    kw = dict(tol_m=1.5e-3, min_area_m2=1e-6)
    plain = simplify_region(as_multipolygon(noisy), **kw).geoms[0]
    fitted = simplify_region(as_multipolygon(noisy), **kw, refit=True).geoms[0]
    assert fitted.is_valid and len(fitted.interiors) == 1
    for r_true, got, ref in ((0.05, fitted.exterior, plain.exterior),
                             (0.02, fitted.interiors[0], plain.interiors[0])):
        assert abs(len(got.coords) - len(ref.coords)) <= 1  # a mitre may bevel
        t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
        true_pts = shapely.points(r_true * np.cos(t), r_true * np.sin(t))
        err = [shapely.distance(true_pts, g).mean() for g in (got, ref)]
        assert err[0] < 0.8 * err[1]


def test_containing_simplification_holds_the_border():
    """``contain=True``: each span's line moved out until it holds the border (outer rings
    out, holes in), so the polygon contains the ring it simplifies (where plain
    Douglas-Peucker and the area-keeping offset both cut inside a round border), with the
    same vertex count and an outward excess of a fraction of the tolerance; an ellipse
    (varying curvature, both orientations of the hole) as well as circles."""
    import shapely
    from shapely.geometry import Polygon as P

    from pwb.reconstruction.polygons import as_multipolygon, simplify_region

    a = np.linspace(0.013, 2 * np.pi + 0.013, 600, endpoint=False)
    tol = 1.5e-3
    for (rx, ry), (hx, hy), hole_dir in (((0.05, 0.05), (0.02, 0.02), -1),
                                         ((0.06, 0.035), (0.015, 0.01), 1)):
        outer = np.column_stack([rx * np.cos(a) + 1e-4, ry * np.sin(a)])
        hole = np.column_stack([hx * np.cos(hole_dir * a) + 3e-4, hy * np.sin(hole_dir * a)])
        poly = P(outer, [hole])
        kept = simplify_region(as_multipolygon(poly), tol, 1e-6, refit=True).geoms[0]
        got = simplify_region(as_multipolygon(poly), tol, 1e-6, contain=True).geoms[0]
        assert got.is_valid and len(got.interiors) == 1
        assert poly.difference(kept).area > 1e-4 * poly.area  # the area-keeping cuts in
        assert poly.difference(got).area < 1e-7 * poly.area  # the containing one does not
        assert abs(len(got.exterior.coords) - len(kept.exterior.coords)) <= 1
        d = shapely.distance(shapely.points(np.asarray(got.exterior.coords)), poly.exterior)
        assert d.max() < tol
        assert (got.area - poly.area) / poly.exterior.length < 0.5 * tol
