"""The shadow-polygon stage's compiled twins (pwb.reconstruction.kernels) give their
reference functions' results.

Real inputs: rendered shadow frames of the cone (the blurred trace and its thin check), the
dog (thin legs and tail: the fine trace) and the letter A (a hole) go through
:func:`shadow_views`; every call it makes to a twin is recorded and replayed through the
reference (numpy / scipy / GEOS), which must agree: the same decisions, the same figures
to float rounding.
"""

from __future__ import annotations

import numpy as np
import pytest

from pwb.reconstruction import (
    border_mass,
    desk_map,
    polygons,
    shadow_ratio,
    shadow_trace,
    simplify,
    trace_ref,
)
from pwb.reconstruction.reconstruct import shadow_views

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def frames(rig):
    """{name: {light: frame}} of the cone (four lights), the dog and the letter A (a hole;
    two lights each), and the camera."""
    from pwb.types import LightState, Pose
    from twin.objects import ObjectLibrary
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    lib = ObjectLibrary.load("scenes/objects/organic")
    objects = {"cone": "cone", "dog": str(lib.path("dog")),
               "letter_a": str(lib.path("letter_a"))}
    world = TwinWorld(Scenario.static(rig.path, objects), rig, realism=True, seed=3)
    out = {}
    for name, pose, lights in (("cone", Pose.from_xy_yaw(0.02, -0.01, 0.3), (0, 2, 4, 6)),
                               ("dog", Pose.from_xy_yaw(-0.01, 0.02, 1.9), (1, 5)),
                               ("letter_a", Pose.from_xy_yaw(0.01, 0.0, 0.6), (3, 6))):
        st = SceneState(0.0, {n: (pose if n == name else None) for n in objects}, {}, None)
        out[name] = {k: world.render_state("under", st, LightState(ceiling=(k,)), k)[0]
                     for k in lights}
    return out, world.models["under"]


@pytest.fixture(scope="module")
def calls(frames):
    """{twin name: [(args, result), ...]} recorded on shadow_views of both captures."""
    imgs, model = frames
    rec: dict = {}
    patches = [(polygons, "_border_distance_exceeds"), (shadow_trace, "_outside_is_lit"),
               (desk_map, "pixels_to_desk"), (shadow_trace, "refine_ring_by_mass"),
               (shadow_trace, "smooth_ring"), (simplify, "_refit_polygon"),
               (shadow_trace, "_contour_lines")]
    mp = pytest.MonkeyPatch()
    for mod, name in patches:
        fn = getattr(mod, name)

        def spy(*a, _fn=fn, _key=name, **kw):
            out = _fn(*a, **kw)
            rec.setdefault(_key, []).append((tuple(x.copy() if isinstance(x, np.ndarray)
                                                   else x for x in a), kw, out))
            return out

        mp.setattr(mod, name, spy)
    views = {}
    try:
        for name, fr in imgs.items():
            views[name] = shadow_views(fr, model)
    finally:
        mp.undo()
    return rec, views


def test_both_traces_ran(calls):
    _, views = calls
    assert {v.trace for v in views["cone"]} == {"blurred"}
    assert {v.trace for v in views["dog"]} == {"fine"}
    assert any(p.interiors for v in views["letter_a"] for p in v.region_desk.geoms)


def test_border_distance_matches_the_kd_tree_and_geos(calls):
    """Recorded thin checks, and each pair again with one trace moved by 0.6-1.5 px (some
    vertex then lies beyond ``thin_px``, or not), decide as the reference does."""
    rec, _ = calls
    got = rec["_border_distance_exceeds"]
    assert got
    seen = set()
    for (a, b, thin), _kw, out in got:
        assert out == polygons._border_distance_exceeds_ref(a, b, thin)
        seen.add(out)
        for shift in (0.6, 0.9, 1.1, 1.5):
            moved = shadow_trace.ShadowContours([r + [shift, 0.0] for r in b.outer_img],
                                                [r + [shift, 0.0] for r in b.holes_img],
                                                b.touches_border, b.top_row_px)
            want = polygons._border_distance_exceeds_ref(a, moved, thin)
            assert polygons._border_distance_exceeds(a, moved, thin) == want
            seen.add(want)
    assert seen == {True, False}


def test_outside_probe_matches_numpy(calls):
    """The compiled probe's median equals numpy's (to 1e-12) on every recorded ring, outer
    borders and holes, traced at 1 and 3 samples a pixel."""
    from pwb.reconstruction.kernels import outside_median

    rec, _ = calls
    got = rec["_outside_is_lit"]
    assert {out for *_, out in got} == {True, False}
    for (ratio, ring, area, level, probe), _kw, out in got:
        want = trace_ref._outside_median_ref(ratio, ring, area, probe)
        sign = 1.0 if area >= 0 else -1.0
        med = outside_median(np.asarray(ratio, np.float64), np.ascontiguousarray(ring),
                             sign * probe, shadow_trace._PROBES)
        assert med == pytest.approx(want, abs=1e-12)
        assert out == trace_ref._outside_is_lit_ref(ratio, ring, area, level, probe)


def test_desk_lookup_matches_numpy(calls, frames):
    """Every recorded look-up, and pixels beyond the map's rim (the exact path), equal the
    numpy reference."""
    rec, _ = calls
    _, model = frames
    got = rec["pixels_to_desk"]
    assert got
    for (pts, *rest), _kw, out in got:
        np.testing.assert_allclose(out, desk_map._pixels_to_desk_ref(pts, *rest), rtol=0,
                                   atol=1e-12)
    rim = np.array([[-5.0, 10.0], [100.0, 100.0], [model.width + 3.0, 50.0]])
    np.testing.assert_allclose(desk_map.pixels_to_desk(rim, model),
                               desk_map._pixels_to_desk_ref(rim, model), rtol=0, atol=1e-12)


def test_normalise_matches_numpy(frames):
    """The compiled fit (its coefficients to 1e-9 relative) and division (lit level
    evaluated per pixel, clip, box) equal numpy's :func:`lit_level` path to float32
    rounding, with the same box; a frame too dark to fit takes the numpy path."""
    from pwb.config import RECONSTRUCTION

    imgs, _ = frames
    for fr in imgs.values():
        for img in fr.values():
            img = np.asarray(img, np.float32)
            np.testing.assert_allclose(shadow_ratio._lit_coef(img, RECONSTRUCTION),
                                       shadow_ratio._lit_coef_ref(img, RECONSTRUCTION),
                                       rtol=1e-9, atol=1e-12)
            ratio, box = shadow_ratio.normalise_boxed(img)
            want, want_box = shadow_ratio._normalise_boxed_ref(img)
            np.testing.assert_allclose(ratio, want, rtol=0, atol=2e-6)
            assert box == want_box
            assert not box.empty
    lit = np.ones((40, 60), np.float32)
    ratio, box = shadow_ratio.normalise_boxed(lit)
    assert box.empty and box.top_row_px == 0
    dark = np.zeros((40, 60), np.float32)
    dark[:8, :8] = 0.9  # one lit corner: too few blocks for the fit
    assert shadow_ratio._lit_coef(dark, RECONSTRUCTION) is None
    assert shadow_ratio._lit_coef_ref(dark, RECONSTRUCTION) is None
    ratio, box = shadow_ratio.normalise_boxed(dark)
    want, want_box = shadow_ratio._normalise_boxed_ref(dark)
    np.testing.assert_array_equal(ratio, want)
    assert box == want_box


def test_upsample_matches_numpy_bit_for_bit(frames):
    """The compiled cubic upsampling equals the numpy one exactly, on the dog's normalised
    crops (the fine trace's input) and on odd shapes (one row, two by two)."""
    imgs, _ = frames
    z = [shadow_ratio.normalise_boxed(img) for img in imgs["dog"].values()]
    crops = [r[b.rows[0]:b.rows[1], b.cols[0]:b.cols[1]].astype(np.float64) for r, b in z]
    rng = np.random.default_rng(4)
    crops += [rng.random((1, 7)), rng.random((2, 2)), rng.random((9, 4))]
    from pwb.reconstruction.kernels import upsample_cubic_padded

    for crop in crops:
        for s in (2, 3):
            ref = trace_ref._upsample_cubic_ref(crop, s)
            np.testing.assert_array_equal(shadow_trace.upsample_cubic(crop, s), ref)
            framed = np.ones((ref.shape[0] + 2, ref.shape[1] + 2))  # as the trace pads it
            framed[1:-1, 1:-1] = ref
            np.testing.assert_array_equal(
                upsample_cubic_padded(crop, shadow_trace._keys_weights(s)), framed)


def test_contour_lines_match_contourpy_bit_for_bit(calls):
    """Every grid the traces marched (blurred, detector and fine; outer borders and holes)
    gives contourpy's lines exactly: the same lines, order, first points and direction."""
    rec, _ = calls
    got = rec["_contour_lines"]
    assert len(got) >= 8
    for (z, level), _kw, out in got:
        ref = shadow_trace._contour_lines_ref(z, level)
        assert len(out) == len(ref)
        for a, b in zip(out, ref, strict=True):
            np.testing.assert_array_equal(a, b)


def test_partial_area_refinement_matches_numpy(calls):
    """The fine trace's partial-area refinement (the dog's and the letter A's borders, both
    axes): the compiled twin moves the same points as the numpy reference, to the same
    place, and moves most of them."""
    rec, _ = calls
    assert len(rec["refine_ring_by_mass"]) >= 4
    moved = total = 0
    for (ratio, ring), kw, out in rec["refine_ring_by_mass"]:
        ref = border_mass._refine_ring_by_mass_ref(ratio, ring, **kw)
        np.testing.assert_allclose(out, ref, atol=1e-9)
        moved += int((np.abs(ref - ring).max(axis=1) > 0).sum())
        total += len(ring)
    assert moved > 0.5 * total  # most border points have an isolated edge


def test_ring_smoothing_matches_scipy(calls):
    """Every border the traces smoothed (tips kept, rings with holes): the compiled
    resampling and Gaussians give scipy's ring, point for point."""
    rec, _ = calls
    assert len(rec["smooth_ring"]) >= 4
    for (ring, sigma), kw, out in rec["smooth_ring"]:
        ref = trace_ref._smooth_ring_ref(ring, sigma, **kw)
        assert out.shape == ref.shape
        np.testing.assert_allclose(out, ref, atol=1e-9)


def test_refit_matches_numpy(calls):
    """Every polygon the simplification refitted (the letter A's hole among them): the
    compiled refit (:mod:`pwb.reconstruction.simplify_kernels`) gives the numpy
    reference's vertices, the same fall-backs, to float rounding."""
    import shapely

    rec, _ = calls
    assert len(rec["_refit_polygon"]) >= 4
    assert any(len(a[0].interiors) for a, _, _ in rec["_refit_polygon"])
    for args, kw, out in rec["_refit_polygon"]:
        ref = simplify._refit_polygon_ref(*args, **kw)
        assert (out is args[0]) == (ref is args[0])
        np.testing.assert_allclose(shapely.get_coordinates(out), shapely.get_coordinates(ref),
                                   rtol=0, atol=1e-12)


def test_kept_vertices_match_numpy():
    """The compiled search for Douglas-Peucker's kept vertices gives the numpy reference's
    indices and failures: on a ring, with a sample sharing a kept vertex's x (earlier and
    later in the ring), a vertex off the ring, a vertex kept twice, too few vertices."""
    from pwb.reconstruction.simplify_kernels import _kept

    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0, 2 * np.pi, 400))
    ring = np.column_stack([np.cos(t), np.sin(t)]) * 0.05
    idx = np.sort(rng.choice(400, 30, replace=False))
    cases = [(ring, ring[idx])]
    for j in (0, 399):  # another sample with a kept vertex's x, before or after it
        r2 = ring.copy()
        r2[j, 0] = ring[idx[5], 0]
        cases.append((r2, ring[idx]))
    off = ring[idx].copy()
    off[3, 1] += 1e-9
    twice = ring[idx].copy()
    twice[4] = twice[3]
    cases += [(ring, off), (ring, twice), (ring, ring[idx[:2]])]
    for orig, simple in cases:
        ref = simplify._kept_indices(orig, simple)
        out = np.empty(len(simple), np.int64)
        ok = _kept(orig, simple, out)
        assert ok == (ref is not None)
        if ok:
            np.testing.assert_array_equal(out, ref)
    assert simplify._kept_indices(*cases[0]) is not None
