"""Thin shadow features: gaps and holes a pixel wide keep their width and area.

Synthetic frames are box-filtered exactly (16 x 16 samples a pixel: the coverage a real
sensor integrates); the rendered ones come from the twin (realism on) and are held to the
exact shadows of the same mesh (central projection, no rendering).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from pwb.config import RECONSTRUCTION
from pwb.reconstruction.polygons import (
    normalise_shadow,
    shadow_contours,
    shadow_polygon,
)
from pwb.reconstruction.regions import rings_to_region


def _coverage(dark: shapely.Geometry, H=60, W=80, ss=16) -> np.ndarray:
    """Ratio image of a dark shape (pixel units, pixel centres at integers): 1 - the shape's
    share of each pixel's area."""
    v, u = np.mgrid[0:H * ss, 0:W * ss].astype(np.float64)
    u = (u + 0.5) / ss - 0.5
    v = (v + 0.5) / ss - 0.5
    inside = shapely.contains_xy(dark, u.ravel(), v.ravel()).reshape(u.shape)
    return 1.0 - inside.reshape(H, ss, W, ss).mean(axis=(1, 3))


def _traced(ratio, cfg=RECONSTRUCTION):
    c = shadow_contours(ratio, cfg=cfg)
    return rings_to_region(c.outer_img, c.holes_img)


@pytest.mark.parametrize("offset", [0.0, 0.25, 0.5, 0.75])
@pytest.mark.parametrize("angle", [0.0, 7.0, 31.0])
def test_one_pixel_gap_keeps_its_width(offset, angle):
    """Two dark blocks a pixel apart: the lit gap between them comes out one pixel wide
    (within 10 %) at any sub-pixel phase and slant; a blur of a pixel closes it."""
    from shapely import affinity

    left = box(20, 15, 40 + offset, 45)
    right = box(41 + offset, 15, 60, 45)
    dark = affinity.rotate(shapely.union(left, right), angle, origin=(40, 30))
    window = affinity.rotate(box(30, 20, 50, 40), angle, origin=(40, 30))
    ratio = _coverage(dark)
    lit_true = window.difference(dark).area
    got = _traced(ratio)
    lit = window.difference(got).area
    assert lit == pytest.approx(lit_true, rel=0.10)
    blurred = _traced(ratio, dataclasses.replace(RECONSTRUCTION, contour_smooth_px=1.0))
    assert window.difference(blurred).area < 0.5 * lit_true  # what the old blur did


@pytest.mark.parametrize("offset", [0.0, 0.3, 0.5])
def test_one_pixel_hole_keeps_its_area(offset):
    """A through-hole 1 x 6 px in a dark block: kept, its area within 10 % (read from the
    pixels' mass where the border's level crossing pulls in at the slot's ends)."""
    hole = box(30 + offset, 25 + offset, 31 + offset, 31 + offset)
    dark = box(15, 12, 55, 45).difference(hole)
    got = _traced(_coverage(dark))
    (poly,) = got.geoms
    assert len(poly.interiors) == 1
    assert Polygon(poly.interiors[0]).area == pytest.approx(hole.area, rel=0.10)


def test_thin_dark_stroke_is_kept():
    """A dark stroke a pixel wide (an ear or a tail) stays in the shadow at its width."""
    stroke = box(20, 29.3, 60, 30.3)
    got = _traced(_coverage(stroke))
    assert got.area == pytest.approx(stroke.area, rel=0.10)


def test_noise_specks_are_dropped():
    """Rings under ``min_ring_area_px`` (a fraction of a pixel: what the renderer's
    sampling noise makes at saddles, ~0.02 px^2 measured) are dropped; a real hole of one
    pixel^2 on a pixel is kept (one that straddles four pixels lights none of them past
    the level: below what a level can see)."""
    dark = box(15, 12, 55, 45).difference(box(29.5, 24.5, 30.5, 25.5))
    c = shadow_contours(_coverage(dark))
    assert len(c.holes_img) == 1
    assert Polygon(c.holes_img[0]).area == pytest.approx(1.0, rel=0.10)
    ratio = _coverage(box(15, 12, 55, 45))
    ratio[28, 40] = 0.55  # a pixel that a noise spike lifted almost to lit
    ratio[28, 41] = 0.52
    c = shadow_contours(ratio)
    assert len(c.outer_img) == 1 and not c.holes_img


def test_views_without_thin_features_keep_the_blurred_trace():
    """The detector behind :func:`shadow_polygon`'s choice: a round shadow and a square one
    (noise-free, any phase) carry nothing the 1 px blur loses, so their views keep round
    one's blurred trace (fewer vertices, the hull's convex fast path); a lit gap a pixel
    wide, a one-pixel hole and a dark stroke a pixel wide are found."""
    from shapely.geometry import Point

    from pwb.reconstruction.polygons import blurred_trace_cfg, has_thin_features

    smooth = blurred_trace_cfg()
    raw = dataclasses.replace(smooth, contour_smooth_px=0.0,
                              min_ring_area_px=RECONSTRUCTION.min_ring_area_px)
    thr = RECONSTRUCTION.thin_feature_px

    def thin(dark):
        ratio = _coverage(dark)
        return has_thin_features(shadow_contours(ratio, cfg=raw),
                                 shadow_contours(ratio, cfg=smooth), thr)

    assert not thin(Point(40.3, 30.2).buffer(12.0))
    assert not thin(box(22.25, 14.5, 57.5, 44.75))
    assert thin(shapely.union(box(20, 15, 40.5, 45), box(41.5, 15, 60, 45)))
    # (the detector traces the pixels linearly: a one-pixel hole exactly astride two
    # pixels leaves both at the level, seen by the fine trace only; any other phase is seen)
    assert thin(box(15, 12, 55, 45).difference(box(30.3, 25.3, 31.3, 31.3)))
    assert thin(shapely.union(box(15, 12, 40, 45), box(40, 29.3, 70, 30.3)))


# --- rendered frames of the organic test objects -------------------------------------------


@pytest.fixture(scope="module")
def organic(rig):
    from twin.objects import ObjectLibrary
    from twin.scenario import Scenario
    from twin.world import TwinWorld

    lib = ObjectLibrary.load("scenes/objects/organic")
    names = ["hand", "letter_a", "dog"]
    world = TwinWorld(Scenario.static(rig.path, {n: str(lib.path(n)) for n in names}), rig,
                      realism=True, seed=5)
    return world, lib, names


def _render(organic, name, pose, lights):
    from pwb.reconstruction.projection import mesh_shadow
    from pwb.types import LightState
    from twin.scenario import SceneState
    from twin.scene import OBJECT_LIFT_M

    world, lib, names = organic
    st = SceneState(0.0, {n: (pose if n == name else None) for n in names}, {}, None)
    mesh = lib.mesh(name).copy()
    mesh.apply_transform(pose.matrix)
    mesh.apply_translation([0.0, 0.0, OBJECT_LIFT_M])
    out = []
    for k in lights:
        img = world.render_state("under", st, LightState(ceiling=(k,)), k)[0]
        exact = mesh_shadow(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                            world.rig.ceiling.positions[k])
        sp = shadow_polygon(normalise_shadow(img), world.models["under"], k)
        out.append((exact, sp))
    return out


def _holes(region):
    return shapely.union_all([Polygon(h) for p in region.geoms for h in p.interiors])


def _gap_zone(exact, px):
    """The thin lit gaps of an exact shadow: the pieces a closing of 1.5 px fills that are
    more than half a pixel wide on average (not the slivers of a concave corner), grown by
    a pixel and kept inside the closing."""
    r = 1.5 * px
    closed = exact.buffer(r).buffer(-r)
    pieces = [g for g in getattr(closed.difference(exact), "geoms", [])
              if g.geom_type == "Polygon" and 2 * g.area / g.length > 0.5 * px]
    return shapely.MultiPolygon(pieces).buffer(px).intersection(closed)


@pytest.mark.render
def test_rendered_letter_hole_keeps_its_area(organic):
    """The A's counter, a through-hole, on rendered frames: its area within 10 % of the
    exact shadow's in every view."""
    from pwb.types import Pose

    px = 1.6 / 320
    for exact, sp in _render(organic, "letter_a", Pose.from_xy_yaw(0.02, -0.01, 0.4),
                             range(7)):
        assert sp.usable
        true = _holes(exact).area
        assert true > 20 * px * px
        assert _holes(sp.region_desk).area == pytest.approx(true, rel=0.10), sp.light


@pytest.mark.render
def test_rendered_finger_gaps_keep_their_area(organic):
    """The lit gaps between the hand's fingers, about a pixel wide, on rendered frames:
    their lit area within 10 % of the exact shadows' over the views that have them (one
    view alone scatters by up to ~20 %: the renderer's four samples a pixel quantise each
    border pixel's coverage to quarters)."""
    from pwb.types import Pose

    px = 1.6 / 320
    true = got = 0.0
    for exact, sp in _render(organic, "hand", Pose.from_xy_yaw(-0.02, 0.03, 1.1),
                             (0, 1, 2, 4, 5)):
        zone = _gap_zone(exact, px)
        t = zone.difference(exact).area
        assert t > 5 * px * px, sp.light
        true += t
        got += zone.difference(sp.region_desk).area
        assert got > 0
    assert got == pytest.approx(true, rel=0.10)


@pytest.mark.render
def test_rendered_dog_keeps_its_thin_parts(organic):
    """Legs, ears and tail: the shadow's parts under 3 px wide (what an opening of 1.5 px
    removes; pieces over 0.4 px wide on average) stay in the traced shadow: 85 % of their
    area over the views, 75 % in each (they are strips along the border, so its noise of
    ~0.14 px cuts a share of them)."""
    from pwb.types import Pose

    px = 1.6 / 320
    r = 1.5 * px
    total = kept = 0.0
    for exact, sp in _render(organic, "dog", Pose.from_xy_yaw(0.01, 0.02, 2.0), (2, 3, 4, 5)):
        thin = exact.difference(exact.buffer(-r).buffer(r))
        pieces = [t for t in getattr(thin, "geoms", [thin])
                  if t.area > 0.5 * px * px and 2 * t.area / t.length > 0.4 * px]
        t = shapely.union_all(pieces)
        assert t.area > 20 * px * px, sp.light
        k = t.intersection(sp.region_desk).area
        assert k >= 0.75 * t.area, (sp.light, k / t.area)
        total += t.area
        kept += k
    assert kept >= 0.85 * total


def test_containment_margin_moves_borders_out(rig):
    """``containment_margin_px`` moves the outer border out and the hole's in by that much
    (area change = perimeter x margin, ring by ring); the tolerance is set in pixels."""
    from pwb.reconstruction.polygons import pixel_footprint_m

    model = rig.under_camera.model()
    px = pixel_footprint_m(model)
    assert px == pytest.approx(1.6 / 320, rel=0.01)
    ratio = _coverage(box(15, 12, 55, 45).difference(box(28, 22, 40, 34)), H=240, W=320, ss=2)
    base = shadow_polygon(ratio, model, 0).region_desk
    cfg = dataclasses.replace(RECONSTRUCTION, containment_margin_px=0.2)
    grown = shadow_polygon(ratio, model, 0, cfg=cfg).region_desk
    (p0,), (p1,) = base.geoms, grown.geoms
    ext0, ext1 = Polygon(p0.exterior), Polygon(p1.exterior)
    assert ext1.area - ext0.area == pytest.approx(0.2 * px * ext0.length, rel=0.05)
    h0, h1 = Polygon(p0.interiors[0]), Polygon(p1.interiors[0])
    assert h0.area - h1.area == pytest.approx(0.2 * px * h0.length, rel=0.05)


def test_shallow_dents_filled_with_the_area_kept():
    """``fill_shallow_pockets``: a round border with noise dents comes out convex with its
    area; a deep notch (a gap) is kept."""
    from pwb.reconstruction.simplify import fill_shallow_pockets

    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    r = 20 + rng.normal(0, 0.1, t.size)
    noisy = Polygon(np.c_[r * np.cos(t), r * np.sin(t)])
    out = fill_shallow_pockets(noisy, 0.5)
    assert out.convex_hull.area == pytest.approx(out.area, rel=1e-9)
    assert out.area == pytest.approx(noisy.area, rel=1e-3)
    notched = noisy.difference(box(15, -0.5, 25, 0.5))
    kept = fill_shallow_pockets(notched, 0.5)
    assert kept.convex_hull.area - kept.area > 4.0  # the 5 x 1 notch is still there


def test_ring_smoothing_keeps_tips_and_round_borders():
    """``smooth_ring`` with ``keep_radius_px``: a spike a pixel wide keeps its tip where
    smoothing at 1 px alone pulls it in; a round border (radius 20 px) keeps its radius
    and its noise is cut as before."""
    from pwb.reconstruction.shadow_trace import smooth_ring

    spike = Polygon([(0, 0), (30, 0), (30, 10), (16, 10), (15.5, 18), (15, 10), (0, 10)])
    ring = np.asarray(spike.exterior.segmentize(0.25).coords)[:-1]
    tip_plain = smooth_ring(ring, 1.0)[:, 1].max()
    tip_kept = smooth_ring(ring, 1.0, keep_radius_px=2.0)[:, 1].max()
    assert 18.0 - tip_plain > 0.4  # what smoothing alone does to a spike
    assert 18.0 - tip_kept < 0.15  # (resampled every 0.25 px: the apex falls between)
    rng = np.random.default_rng(1)
    t = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    r = 20 + rng.normal(0, 0.12, t.size)
    noisy = np.c_[r * np.cos(t), r * np.sin(t)]
    out = smooth_ring(noisy, 1.0, keep_radius_px=2.0)
    radius = np.hypot(out[:, 0], out[:, 1])
    assert np.mean(radius) == pytest.approx(20.0, abs=0.02)
    assert np.std(radius) < 0.6 * 0.12


def test_thin_features_in_one_view_trace_every_view_fine(rig):
    """:func:`retrace_thin`: a capture whose one view has a lit gap a pixel wide traces its
    other views (a plain block, blurred on its own) fine as well; a capture of plain
    blocks keeps the blurred trace; :func:`next_view_cfg` skips the check once a view was
    traced fine."""
    from pwb.reconstruction.reconstruct import next_view_cfg, retrace_thin, shadow_views

    model = rig.under_camera.model()
    plain = _coverage(box(120, 90, 200, 150), H=240, W=320, ss=2)
    gap = _coverage(shapely.union(box(120, 90, 160.5, 150), box(161.5, 90, 200, 150)),
                    H=240, W=320, ss=2)
    views = shadow_views({0: plain, 1: plain}, model)
    assert [v.trace for v in views] == ["blurred", "blurred"]
    views = shadow_views({0: plain, 1: gap, 2: plain}, model)
    assert [v.trace for v in views] == ["fine", "fine", "fine"]
    assert next_view_cfg(views[1:2]).thin_feature_px is None
    assert next_view_cfg({}).thin_feature_px == RECONSTRUCTION.thin_feature_px
    again = retrace_thin(views, {0: plain, 1: gap, 2: plain}, model)
    assert again == views


def test_retrace_reuses_the_normalised_frames(rig, monkeypatch):
    """:func:`shadow_views` normalises each frame once: a blurred view traced again fine
    (:func:`retrace_thin`) reuses its normalised frame."""
    from pwb.reconstruction import reconstruct

    model = rig.under_camera.model()
    plain = _coverage(box(120, 90, 200, 150), H=240, W=320, ss=2)
    gap = _coverage(shapely.union(box(120, 90, 160.5, 150), box(161.5, 90, 200, 150)),
                    H=240, W=320, ss=2)
    seen = []
    real = reconstruct.normalise_boxed
    monkeypatch.setattr(reconstruct, "normalise_boxed",
                        lambda *a, **kw: (seen.append(1), real(*a, **kw))[1])
    views = reconstruct.shadow_views({0: plain, 1: gap, 2: plain}, model)
    assert [v.trace for v in views] == ["fine", "fine", "fine"]
    assert len(seen) == 3


def test_capture_views_traces_no_view_blurred_after_a_fine_one(rig, monkeypatch):
    """:func:`capture_views` makes the views the capture did not make yet in light order,
    each with :func:`next_view_cfg` of every view made before it: once one was traced
    fine, the next goes straight to the fine trace (no blurred trace, no check); the
    blurred view made while the lights settled is traced again from its kept normalised
    frame."""
    from pwb.reconstruction import reconstruct

    model = rig.under_camera.model()
    plain = _coverage(box(120, 90, 200, 150), H=240, W=320, ss=2)
    gap = _coverage(shapely.union(box(120, 90, 160.5, 150), box(161.5, 90, 200, 150)),
                    H=240, W=320, ss=2)
    frames = {0: plain, 1: gap, 2: plain}
    ratios: dict = {}
    views = {0: reconstruct.shadow_view(0, plain, model, ratios=ratios)}
    assert views[0].trace == "blurred" and set(ratios) == {0}
    traced, normalised = [], []
    real_poly, real_norm = reconstruct.shadow_polygon, reconstruct.normalise_boxed

    def poly(ratio, model_, light, **kw):
        traced.append((light, kw["cfg"].thin_feature_px))
        return real_poly(ratio, model_, light, **kw)

    monkeypatch.setattr(reconstruct, "shadow_polygon", poly)
    monkeypatch.setattr(reconstruct, "normalise_boxed",
                        lambda *a, **kw: (normalised.append(1), real_norm(*a, **kw))[1])
    _, made = reconstruct.capture_views(views, frames, model, rig.ceiling.positions,
                                        ratios=ratios)
    assert [v.trace for v in made] == ["fine", "fine", "fine"]
    assert traced == [(1, RECONSTRUCTION.thin_feature_px), (2, None), (0, None)]
    assert len(normalised) == 2  # lights 1 and 2; light 0's frame was kept


def test_contained_simplification_holds_the_exact_shadow(rig):
    """``simplify_contain``: on an exactly box-filtered ellipse with a hole (fine trace),
    the polygon leaves out about half as much of the true shadow as the area-keeping one
    (which cuts into every convex stretch), for a few hundredths of a pixel more excess."""
    from pwb.reconstruction.polygons import pixel_footprint_m, pixels_to_desk

    model = rig.under_camera.model()
    px = pixel_footprint_m(model)
    a = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    outer = np.column_stack([160.3 + 30 * np.cos(a), 120.2 + 18 * np.sin(a)])
    hole = np.column_stack([158.1 + 9 * np.cos(a), 121.4 + 5 * np.sin(a)])
    dark = Polygon(outer, [hole])
    ratio = _coverage(dark, H=240, W=320, ss=8)
    truth = Polygon(pixels_to_desk(outer, model), [pixels_to_desk(hole, model)])
    fine = dataclasses.replace(RECONSTRUCTION, thin_feature_px=None)
    missed, excess = [], []
    for on in (False, True):
        cfg = dataclasses.replace(fine, simplify_contain=on)
        (p,) = shadow_polygon(ratio, model, 0, cfg=cfg).region_desk.geoms
        assert len(p.interiors) == 1
        missed.append(truth.difference(p).area / truth.boundary.length / px)
        excess.append(p.difference(truth).area / truth.boundary.length / px)
    # mean depth (px) of the true shadow left out: 0.026 -> 0.014 (the rest is the trace's)
    assert missed[1] < 0.65 * missed[0]
    assert excess[1] < 0.06  # mean outward excess (px): 0.024 -> 0.036
