"""The compiled twins (pwb.pointing.*kernels) give their reference functions' results.

Real inputs: rendered frame pairs of straight, bent, flat-hand and fist arms go through
the tracker; every call it makes to a twin is recorded and replayed through the reference
function (numpy / OpenCV), which must agree to float rounding.
"""

from __future__ import annotations

import numpy as np
import pytest

from pwb.pointing import (
    arm_axis,
    border,
    hand_kernels,
    kernels,
    limb,
    line_kernels,
    one_arm,
    plane_kernels,
)
from pwb.pointing import shadow_view as shv
from pwb.pointing import side_view as sv
from pwb.pointing import tracker as trk
from pwb.pointing import triangulation as tri
from pwb.pointing.change_buffer import ChangeBuffer, grown_box
from pwb.pointing.tracker import PointingTracker
from pwb.types import Frame, LightState

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def calls(rig):
    """{twin name: [(args, kwargs, result), ...]} recorded on a tracker run."""
    from twin.arm import random_arm_pose
    from twin.scenario import Scenario, SceneState
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path, arms=["a"]), rig, realism=True, seed=5)
    k = rig.ceiling.gesture_light
    lu, ls = LightState(ceiling=(k,)), LightState(ceiling=(k,), side=True)
    empty = SceneState(0.0, {}, {}, None)
    bg_u, _ = world.render_state("under", empty, lu, 0)
    bg_s, _ = world.render_state("side", empty, ls, 0)
    tracker = PointingTracker(world.models["under"], world.models["side"],
                              rig.ceiling.positions[k], bg_u, bg_s, filtered=True)
    rec: dict = {}
    patches = [(sv, "edge_points"), (sv, "limb_edges"), (sv, "_first_crossing"),
               (sv, "_last_exit"), (sv, "_local_tip"), (sv, "_refine_tip"),
               (shv, "limb_edges"), (border, "_contour_arm_tip"),
               (tri, "_axis_point"), (shv, "far_end_fingers"), (one_arm, "hand_width"),
               (one_arm, "fist_corner"), (trk, "light_lines"), (tri, "_cut_compiled")]
    mp = pytest.MonkeyPatch()
    for mod, name in patches:
        fn = getattr(mod, name)
        key = f"{mod.__name__.split('.')[-1]}.{name}"

        def spy(*a, _fn=fn, _key=key, **kw):
            out = _fn(*a, **kw)
            a = tuple(x.copy() if isinstance(x, np.ndarray) else x for x in a)
            rec.setdefault(_key, []).append((a, kw, out))
            return out

        mp.setattr(mod, name, spy)
    # the side view's look along the light lines in one compiled call (look_kernels),
    # and step by step (the reference, whose compiled steps are recorded above)
    look_along = sv.look_along

    def look_spy(regions, lines, side_model, **kw):
        out = look_along(regions, lines, side_model, **kw)
        ref = look_along(regions, lines, side_model, **{**kw, "compiled": False})
        rec.setdefault("look_kernels.look", []).append((out, ref))
        return out

    mp.setattr(sv, "look_along", look_spy)
    rng = np.random.default_rng(15)
    poses = ([random_arm_pose(rng) for _ in range(2)]
             + [random_arm_pose(rng, bent=True) for _ in range(2)]
             + [random_arm_pose(rng, hand=h) for h in ("flat", "fist")])
    try:
        for i, pose in enumerate(poses):
            st = SceneState(0.0, {}, {"a": pose}, None)
            iu, _ = world.render_state("under", st, lu, i + 1)
            is_, _ = world.render_state("side", st, ls, i + 1)
            rec.setdefault("frames", []).append((iu, is_))
            tracker.update(Frame(iu, i, i / 30, "under"))
            tracker.update(Frame(is_, i, i / 30 + 1 / 60, "side"))
        # the compiled cut (tri_kernels.cut) runs the axis point's kernel itself: its
        # calls replayed through the step-by-step cut, which makes them through
        # _axis_point (recorded, and checked against the numpy reference below)
        for a, kw, _ in list(rec.get("triangulation._cut_compiled", [])):
            tri._cut_reference(*a, **kw)
    finally:
        mp.undo()
    rec["backgrounds"] = (tracker.inv_under, tracker.side_background)
    return rec


REFERENCES = {
    "side_view.edge_points": arm_axis.edge_points,
    "side_view.limb_edges": limb.limb_edges,
    "shadow_view.limb_edges": limb.limb_edges,
    "side_view._first_crossing": sv.first_crossing,
    "side_view._last_exit": sv.last_exit,
    "side_view._local_tip": sv.local_tip,
    "side_view._refine_tip": border.refine_tip,
    "border._contour_arm_tip": lambda *a: _contour_arm_tip_reference(*a),
    "triangulation._axis_point": lambda *a: _axis_point_reference(*a),
    "shadow_view.far_end_fingers": limb.far_end_fingers,
    "one_arm.hand_width": limb.hand_width,
    "one_arm.fist_corner": limb.fist_corner,
    "tracker.light_lines": tri.light_lines,
}


def _axis_point_reference(*args):
    """The triangulation's upper-arm point on the axis plane step by step (numpy rays,
    the reference plane fit :func:`pwb.pointing.arm_axis.axis_plane`), against its one
    compiled call (:func:`pwb.pointing.tri_kernels.axis_point_of`)."""
    from pwb.pointing import tri_kernels

    mp = pytest.MonkeyPatch()
    mp.setattr(tri_kernels, "axis_plane", arm_axis.axis_plane)
    try:
        return tri_kernels._axis_point_numpy(*args)
    finally:
        mp.undo()


def _contour_arm_tip_reference(pts, axis, line, prof, level, lo, hi, min_area, min_seg, join,
                               change, offs, ts, step):
    """analyze_border's fused contour call step by step: border_runs_in,
    contour_arm_reference, then refine_tip (numpy) of the farthest point from the middle."""
    from pwb.pointing.region_kernels import ARM, border_runs_in

    runs, spans = border_runs_in(line, prof, level, lo, hi)
    state, area, s0, s1, k = border.contour_arm_reference(pts, axis, runs, spans, min_area,
                                                         min_seg, join)
    tx = ty = 0.0
    if state == ARM:
        mid = 0.5 * (s0 + s1)
        origin = np.array([mid, 0.0] if axis == 1 else [0.0, mid])
        tx, ty = border.refine_tip(change, origin, pts[k].astype(np.float64), level,
                                   reach_px=-float(ts[0]), step_px=step)
    return state, area, s0, s1, k, tx, ty


#: Called only where the first search fails (the side view's edges, its fingertip).
FALLBACKS = {"side_view.limb_edges", "side_view._refine_tip"}


def _same(a, b, tol):
    if a is None or b is None:
        return a is None and b is None
    if hasattr(a, "tip_img") and hasattr(a, "t"):  # LightLines
        a, b = (a.t, a.origin_img, a.tip_img), (b.t, b.origin_img, b.tip_img)
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y, tol) for x, y in zip(a, b, strict=True))
    if isinstance(a, (bool, np.bool_)):
        return bool(a) == bool(b)
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.allclose(a, b, rtol=0, atol=tol)


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_twin_gives_the_reference_result(calls, name):
    if name in FALLBACKS and not calls.get(name):
        pytest.skip(f"{name} is a fallback the tracker did not need on these frames")
    assert calls.get(name), f"the tracker never called {name} on these frames"
    found = 0
    for a, kw, out in calls[name]:
        ref = REFERENCES[name](*a, **kw)
        # pixels (1e-4 px) or unit normals: float rounding, near-threshold samples aside
        assert _same(out, ref, 1e-4), (name, out, ref)
        found += out is not None and not (isinstance(out, tuple) and out[0] is None
                                          and out[1] is None)
    assert found, f"{name} never found anything on these frames"


def test_compiled_projection_is_opencvs(rig, rng):
    import cv2

    from pwb.pointing.projection import (
        camera_rays,
        model_consts,
        project_points,
        unproject_desk,
    )
    from twin.scenario import Scenario
    from twin.world import TwinWorld

    world = TwinWorld(Scenario.static(rig.path), rig, realism=False, seed=0)
    for model in world.models.values():
        _, rvec, tvec, K, dist, _, _, c, fast = model_consts(model)
        assert fast is not None
        uv = rng.uniform((0, 0), (model.width - 1, model.height - 1), (200, 2))
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, dist, None, None, None,
                                 (3, 20, 1e-12)).reshape(-1, 2)
        d = np.column_stack([xy, np.ones(len(xy))]) @ model.T_world_cam[:3, :3].T
        d /= np.linalg.norm(d, axis=1)[:, None]
        assert np.allclose(camera_rays(model, uv), d, rtol=0, atol=1e-12)
        pts = c + d * rng.uniform(0.3, 3.0, (len(d), 1))
        ref, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, tvec, K, dist)
        assert np.allclose(project_points(model, pts), ref.reshape(-1, 2), rtol=0, atol=1e-9)
        # the desk points compiled with their rays: the numpy formula's values exactly
        r = camera_rays(model, uv)
        assert np.array_equal(unproject_desk(model, uv, 0.01),
                              c + r * ((0.01 - c[2]) / r[:, 2])[:, None])


def test_change_images_built_in_place_are_the_reference(rng):
    from pwb.config import POINTING

    img = rng.random((40, 50)).astype(np.float32)
    bg = (rng.random((40, 50)) * 0.3).astype(np.float32)
    box = (slice(5, 30), slice(0, 44))
    out = np.zeros_like(img)
    kernels.side_change_into(out, img, bg, box, POINTING.side_full_level)
    assert np.array_equal(out[box], sv.side_change(img[box], bg[box]))
    assert not out[:5].any() and not out[30:].any()
    inv = shv.shadow_reference(bg + 0.2)
    inv[10, :7] = 0.0  # unusable pixels (inside the box): change 0 there
    us = shv._usable(inv)
    kernels.shadow_change_into(out, img, inv, box)
    assert np.array_equal(out[box], us[box] - img[box] * inv[box])


def test_knot_interpolation_is_the_matrix_product(rng):
    t, tk, W = tri._line_tables(0.25, 101)
    uvk = rng.random((len(tk), 4)) * 300
    assert np.allclose(line_kernels.knot_interp(W, uvk), W @ uvk, rtol=0, atol=1e-9)


def test_axis_plane_twin_falls_back_where_the_closed_form_does_not_apply():
    # rays all along one line: the moment matrix has a repeated zero eigenvalue
    d = np.tile([[0.0, 0.0, 1.0]], (6, 1))
    n = plane_kernels.axis_plane(np.zeros(3), d, d, np.array([1.0, 0.0, 0.0]))
    assert n.shape == (3,) and np.all(np.isfinite(n))


def test_contour_scan_is_opencvs_area_and_the_border_points(rng):
    import cv2

    mask = np.zeros((60, 80), np.uint8)
    for _ in range(6):
        cv2.circle(mask, tuple(int(v) for v in rng.integers(0, 60, 2)), int(rng.integers(3, 15)),
                   255, -1)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    assert contours
    for c in contours:
        pts = c.reshape(-1, 2)
        for axis in (0, 1):
            area, n_on, lo, hi = line_kernels.contour_scan(pts, axis)
            assert area == cv2.contourArea(c)
            on = pts[pts[:, axis] == 0, 1 - axis]
            assert n_on == len(on)
            if len(on):
                assert (lo, hi) == (on.min(), on.max())
        d = (pts[:, 0] - 3.5) ** 2 + (pts[:, 1] - 0.0) ** 2
        assert line_kernels.farthest(pts, 3.5, 0.0) == int(np.argmax(d))


def test_row_closing_is_opencvs(rng):
    import cv2

    rows = rng.random((200, 41)) > 0.45
    for r in (1, 2, 4):
        ref = cv2.morphologyEx(rows.astype(np.uint8), cv2.MORPH_CLOSE,
                               np.ones((1, 2 * r + 1), np.uint8)).astype(bool)
        out = np.empty(41, bool)
        for i, row in enumerate(rows):
            hand_kernels._close_row(row, r, out)
            assert np.array_equal(out, ref[i]), (r, i)


def test_hand_twins_on_a_drawn_hand():
    import cv2

    # a fist-like blob and a flat hand with fingers: the far end, its width and the corner
    img = np.zeros((120, 160), np.float32)
    cv2.rectangle(img, (0, 50), (90, 66), 1.0, -1)
    for k, ln in enumerate((22, 30, 27, 20)):
        cv2.rectangle(img, (90, 44 + 7 * k), (90 + ln, 48 + 7 * k), 1.0, -1)
    img = cv2.GaussianBlur(img, (5, 5), 1.0)
    kw = dict(back_px=(4.0, 20.0), half_width_px=25.0, max_shift_px=18.0, min_width_px=8.0)
    for tip in ((119.0, 58.5), (112.0, 65.0), (100.0, 52.0)):
        a = hand_kernels.far_end_tips(img, np.array(tip), np.array([1.0, 0.05]), 0.5, **kw)
        b = limb.far_end_tips(img, np.array(tip), np.array([1.0, 0.05]), 0.5, **kw)
        assert _same(a, b, 1e-6), (tip, a, b)
    for p in ((60.0, 58.0), (100.0, 55.0)):
        assert hand_kernels.hand_width(img, np.array(p), np.array([1.0, 0.1]), 0.5, 20.0) == (
            limb.hand_width(img, np.array(p), np.array([1.0, 0.1]), 0.5, 20.0))
    a = hand_kernels.fist_corner(img, np.array([115.0, 60.0]), np.array([1.0, 0.0]), 0.5,
                                 radius_px=14.0, round_px=2.0)
    b = limb.fist_corner(img, np.array([115.0, 60.0]), np.array([1.0, 0.0]), 0.5,
                         radius_px=14.0, round_px=2.0)
    assert a is not None and _same(a, b, 1e-9)
    a = hand_kernels.fist_corner(img, np.array([115.0, 60.0]), np.array([1.0, 0.0]), 0.5,
                                 radius_px=14.0, round_px=2.0, upper=True)
    b = limb.fist_corner(img, np.array([115.0, 60.0]), np.array([1.0, 0.0]), 0.5,
                         radius_px=14.0, round_px=2.0, upper=True)
    assert a is not None and _same(a, b, 1e-9) and a[1] < 60.0


def test_mask_box_is_opencvs_bounding_rect(rng):
    import cv2

    for shape in ((240, 320), (37, 64), (30, 45)):  # the last: OpenCV's own (W % 8)
        for _ in range(20):
            mask = np.zeros(shape, np.uint8)
            for _ in range(int(rng.integers(0, 4))):
                y, x = (int(rng.integers(0, s)) for s in shape)
                mask[y:y + int(rng.integers(1, 9)), x:x + int(rng.integers(1, 9))] = 255
            assert line_kernels.mask_box(mask) == cv2.boundingRect(mask)


def test_look_kernel_is_the_step_by_step_look(calls):
    """look_kernels.look (one compiled call) gives look_along's SideArm exactly."""
    assert calls.get("look_kernels.look"), "the tracker never looked along a light line"
    edges = 0
    for out, ref in calls["look_kernels.look"]:
        for f in ("origin_img", "tip_img", "crossing_t", "crossing_img", "axis_left_img",
                  "axis_right_img", "axis_dir_img"):
            a, b = getattr(out, f), getattr(ref, f)
            assert (a is None) == (b is None), f
            assert a is None or np.array_equal(np.asarray(a), np.asarray(b)), (f, a, b)
        edges += out.axis_left_img is not None
    assert edges, "no edges found on these frames"


def test_compiled_regions_are_opencvs(calls):
    """The views' regions by region_kernels (one read of the frame, mask and change inside
    the box, buffers re-zeroed only outside the new box) are OpenCV's over the whole frame,
    frame after frame in reused buffers."""
    inv, bg = calls["backgrounds"]
    bufs = {c: (ChangeBuffer(), ChangeBuffer()) for c in (True, False)}
    frames = calls["frames"]
    for iu, is_ in frames + frames[::-1]:  # boxes growing and shrinking
        out = {}
        for c in (True, False):
            u = shv.analyze_shadow(iu, inv, buffer=bufs[c][0], compiled=c)
            s = sv.analyze_side(is_, bg, refine_tips=False, buffer=bufs[c][1], compiled=c)
            out[c] = (u, s, u.change.copy(), s.change.copy())
        for a, b in zip(out[True][:2], out[False][:2], strict=True):
            assert (a.merged, a.untouched, a.reason) == (b.merged, b.untouched, b.reason)
            assert len(a.arms) == len(b.arms)
            for x, y in zip(a.arms, b.arms, strict=True):
                assert np.array_equal(x.origin_img, y.origin_img)
                assert np.array_equal(x.tip_img, y.tip_img) and x.area_px == y.area_px
        assert np.array_equal(out[True][2], out[False][2])
        assert np.array_equal(out[True][3], out[False][3])


def test_threshold_box_and_fills_are_the_reference(rng):
    import cv2

    from pwb.config import POINTING
    from pwb.pointing import region_kernels as rk

    for shape in ((240, 320), (37, 64), (30, 45)):
        for _ in range(20):
            img = rng.random(shape).astype(np.float32)
            thr = np.full(shape, -1.0, np.float32)
            for _ in range(int(rng.integers(0, 4))):
                y, x = (int(rng.integers(0, n)) for n in shape)
                thr[y:y + int(rng.integers(1, 9)), x:x + int(rng.integers(1, 9))] = 2.0
            for above, cmp in ((False, cv2.CMP_LT), (True, cv2.CMP_GT)):
                t = thr if not above else 1.0 - thr
                assert rk.threshold_box(img, t, above) == cv2.boundingRect(
                    cv2.compare(img, t, cmp))
    img = rng.random((40, 50)).astype(np.float32)
    bg = (rng.random((40, 50)) * 0.3).astype(np.float32)
    inv = shv.shadow_reference(bg + 0.2)
    inv[10, :7] = 0.0
    thr = (rng.random((40, 50)) * 0.8).astype(np.float32)
    buf = ChangeBuffer()
    for box in ((slice(5, 30), slice(0, 44)), (slice(0, 12), slice(20, 50)),
                (slice(0, 0), slice(0, 0)), (slice(8, 40), slice(3, 9))):
        for fill, ref_change, cmp in (
                (lambda b, box=box: rk.shadow_fill(img, inv, thr, box, b),
                 shv._usable(inv) - img * inv, cv2.CMP_LT),
                (lambda b, box=box: rk.side_fill(img, bg, thr, box, POINTING.side_full_level,
                                                b),
                 sv.side_change(img, bg), cv2.CMP_GT)):
            for b in (buf, None):
                change, mask = fill(b)
                want_c = np.zeros_like(img)
                want_c[box] = ref_change[box]
                want_m = np.zeros(img.shape, np.uint8)
                want_m[box] = cv2.compare(img, thr, cmp)[box]
                assert np.array_equal(change, want_c) and np.array_equal(mask, want_m)


def test_border_runs_are_the_reference(rng):
    from pwb.pointing.region_kernels import border_runs

    for _ in range(300):
        n = int(rng.integers(1, 120))
        line = ((rng.random(n) < rng.random()) * 255).astype(np.uint8)
        # quantised: equal neighbours (a zero step) as well as ordinary ones
        prof = (np.round(rng.random(n) * 8) / 8).astype(np.float32)
        for level in (0.5, 0.35, 0.125):
            runs = border._runs(line)
            assert border_runs(line, prof, level) == (
                runs, [border._refine_run(prof, s, e, level) for s, e in runs])
    col = np.zeros((30, 5), np.uint8)  # a column of a mask (strided), as the side view's
    col[3:9, 0] = col[20:, 0] = 255
    prof = np.linspace(0, 1, 150, dtype=np.float32).reshape(30, 5)
    runs = border._runs(col[:, 0])
    assert runs == [(3, 8), (20, 29)]
    assert border_runs(col[:, 0], prof[:, 0], 0.5) == (
        runs, [border._refine_run(prof[:, 0], s, e, 0.5) for s, e in runs])


def test_border_runs_in_a_stretch_are_the_whole_lines(rng):
    """border_runs_in reads only [lo, hi) of lines 0 outside it: the whole lines' runs and
    spans (the sub-pixel ends read a pixel beyond each run: at the stretch's ends, 0)."""
    from pwb.pointing.region_kernels import border_runs, border_runs_in

    for _ in range(300):
        n = int(rng.integers(1, 120))
        lo = int(rng.integers(0, n))
        hi = int(rng.integers(lo, n + 1))
        line = np.zeros(n, np.uint8)
        prof = np.zeros(n, np.float32)
        line[lo:hi] = (rng.random(hi - lo) < rng.random()) * 255
        prof[lo:hi] = np.round(rng.random(hi - lo) * 8) / 8
        for level in (0.5, 0.125):
            runs, spans = border_runs(line, prof, level)
            assert border_runs_in(line, prof, level, lo, hi) == (
                [list(r) for r in runs], [list(s) for s in spans])


def test_regions_in_one_call_are_box_then_fill(rng):
    """shadow_regions / side_regions (box, grown box and fill in one compiled call) are
    threshold_box, grown_box and shadow_fill / side_fill one after another, in reused
    buffers too."""
    from pwb.config import POINTING
    from pwb.pointing import region_kernels as rk

    bufs = [ChangeBuffer() for _ in range(4)]
    for shape in ((60, 80), (37, 64)):
        bg = (rng.random(shape) * 0.3).astype(np.float32)
        inv = shv.shadow_reference(bg + 0.2)
        for _ in range(15):
            img = rng.random(shape).astype(np.float32)
            thr = np.full(shape, -1.0, np.float32)
            for _ in range(int(rng.integers(0, 4))):
                y, x = (int(rng.integers(0, n)) for n in shape)
                thr[y:y + int(rng.integers(1, 9)), x:x + int(rng.integers(1, 9))] = 2.0
            m = int(rng.integers(0, 9))
            for above in (False, True):
                t = thr if not above else 1.0 - thr
                box = rk.threshold_box(img, t, above)
                roi = grown_box(box, m, shape)
                b_one, b_two = (bufs[:2] if above else bufs[2:])
                if above:
                    got = rk.side_regions(img, bg, t, m, POINTING.side_full_level, b_one)
                    want = rk.side_fill(img, bg, t, roi, POINTING.side_full_level, b_two)
                else:
                    got = rk.shadow_regions(img, inv, t, m, b_one)
                    want = rk.shadow_fill(img, inv, t, roi, b_two)
                assert got[0] == box and got[1] == roi
                assert np.array_equal(got[2], want[0]) and np.array_equal(got[3], want[1])


def test_line_searches_in_a_box_are_the_whole_images(rng):
    """The first crossing and last exit along a line of an image 0 outside a box, the
    samples off the box not computed, are those of the whole image."""
    from pwb.pointing.line_kernels import (
        _first_crossing,
        _first_crossing_in,
        _last_exit,
        _last_exit_in,
    )

    for _ in range(200):
        img = np.zeros((40, 60), np.float32)
        r0, c0 = int(rng.integers(0, 35)), int(rng.integers(0, 55))
        r1, c1 = int(rng.integers(r0, 41)), int(rng.integers(c0, 61))
        img[r0:r1, c0:c1] = np.round(rng.random((r1 - r0, c1 - c0)) * 4) / 4
        a, b = rng.uniform(-5, 65, 2), rng.uniform(-5, 65, 2)
        a[1], b[1] = rng.uniform(-5, 45, 2)
        line = np.linspace(a, b, int(rng.integers(2, 300)))
        for level in (0.5, 0.2):
            assert _first_crossing_in(img, line, level, 1.0, r0, r1, c0, c1) == (
                _first_crossing(img, line, level, 1.0))
            assert _last_exit_in(img, line, level, r0, r1, c0, c1) == _last_exit(
                img, line, level)


def test_row_closing_is_dilation_then_erosion(rng):
    from pwb.pointing.hand_kernels import _close_row

    for _ in range(300):
        ns, r = int(rng.integers(0, 50)), int(rng.integers(0, 7))
        above = rng.random(ns) < rng.random()
        out = np.zeros(ns, np.bool_)
        _close_row(above, r, out)
        win = [range(max(j - r, 0), min(j + r + 1, ns)) for j in range(ns)]
        dil = [any(above[q] for q in w) for w in win]
        assert out.tolist() == [all(dil[q] for q in w) for w in win]


def test_contour_arm_is_the_step_by_step_reference(rng):
    """region_kernels.contour_arm (one call per traced contour: pixel count, the border
    runs it touches, its farthest point) gives border.contour_arm_reference's answer on
    random masks touching the top row or the left column, small and merged regions too."""
    import cv2

    from pwb.pointing.kernels import _arange
    from pwb.pointing.line_kernels import refine_tip
    from pwb.pointing.region_kernels import ARM, border_runs_in, contour_arm, contour_arm_tip

    states = set()
    for _ in range(150):
        h, w = (int(v) for v in rng.integers(8, 40, 2))
        mask = np.zeros((h, w), np.uint8)
        for _ in range(int(rng.integers(1, 5))):
            x, y = int(rng.integers(0, w)), int(rng.integers(0, h // 2))
            cv2.ellipse(mask, (x, y), (int(rng.integers(1, 9)), int(rng.integers(1, 12))),
                        float(rng.uniform(0, 180)), 0, 360, 255, -1)
        change = np.where(mask > 0, 0.9, 0.1).astype(np.float32)
        change += rng.uniform(-0.05, 0.05, change.shape).astype(np.float32)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        for axis, line, prof in ((1, mask[0], change[0]), (0, mask[:, 0], change[:, 0])):
            n = len(line)
            lo, hi = sorted(int(v) for v in rng.integers(0, n + 1, 2))
            if rng.random() < 0.5:
                lo, hi = 0, n
            # the runs of the stretch [lo, hi) (lines that are 0 outside it, as the views')
            line, prof = line.copy(), prof.copy()
            line[:lo], line[hi:], prof[:lo], prof[hi:] = 0, 0, 0, 0
            runs, spans = border_runs_in(line, prof, 0.5, lo, hi)
            for c in contours:
                pts = c.reshape(-1, 2)
                for min_area, min_seg, join in ((int(rng.integers(1, 60)),
                                                 float(rng.uniform(0, 6)), bool(j))
                                                for j in (False, True)):
                    got = contour_arm(pts, axis, line, prof, 0.5, lo, hi, min_area, min_seg,
                                      join)
                    ref = border.contour_arm_reference(pts, axis, runs, spans, min_area,
                                                       min_seg, join)
                    assert tuple(got) == tuple(ref)
                    # with the fingertip refined in the same call: refine_tip's (compiled)
                    # answer bit for bit
                    reach = float(rng.choice([4.0, 6.0]))
                    offs, ts = _arange(-3.0, 3.0, 0.5), _arange(-reach, reach, 0.125)
                    fused = contour_arm_tip(pts, axis, line, prof, 0.5, lo, hi, min_area,
                                            min_seg, join, change, offs, ts, 0.125)
                    assert tuple(fused[:5]) == tuple(got)
                    if got[0] == ARM:
                        mid = 0.5 * (got[2] + got[3])
                        o = np.array([mid, 0.0] if axis == 1 else [0.0, mid])
                        tip = refine_tip(change, o, pts[got[4]].astype(np.float64), 0.5,
                                         reach_px=reach)
                        assert fused[5:] == tuple(tip.tolist())
                    else:
                        assert fused[5:] == (0.0, 0.0)
                    states.add(got[0])
    assert states == {0, 1, 2, 3}, "every state met"


def test_limb_edges_given_the_box_are_the_whole_images(rng):
    """limb_edges on an image 0 outside a box, told the box (its profiles off the box or
    off the image not sampled), gives exactly the result it gives unbounded: drawn limbs
    (a bar, its end bent), searched from along them with stretches that run out of the
    silhouette, the box and the image."""
    import cv2

    found = 0
    for _ in range(150):
        img = np.zeros((120, 160), np.float32)
        a = rng.uniform((-10.0, 10.0), (30.0, 110.0))
        e = rng.uniform((40.0, 20.0), (150.0, 100.0))
        if rng.random() < 0.5:  # level, from the left border (a side view's arm)
            a[0], e[1] = rng.uniform(-10.0, 2.0), a[1] + rng.uniform(-3.0, 3.0)
        b = e + rng.uniform(-40.0, 40.0, 2)
        w = int(rng.integers(6, 30))
        cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in e), 1.0, w)
        cv2.line(img, tuple(int(v) for v in e), tuple(int(v) for v in b), 1.0, w)
        img = cv2.GaussianBlur(img, (5, 5), 1.0)
        ys, xs = np.nonzero(img)
        if not len(ys):
            continue
        box = (slice(int(ys.min()), int(ys.max()) + 1), slice(int(xs.min()), int(xs.max()) + 1))
        # along the bar, or back along it off the image (an arm enters at its border)
        d = rng.choice([-1.0, 1.0]) * (e - a) + rng.normal(0.0, 3.0, 2)
        start = a + rng.uniform(-0.2, 0.6) * (e - a)
        for hw, t1, straight in ((20.0, 80.0, 1.0), (40.0, 160.0, 2.0), (25.0, 200.0, 1.0)):
            whole = kernels.limb_edges(img, start, d, 0.5, t_range=(0.0, t1),
                                       half_width_px=hw, straight_px=straight)
            boxed = kernels.limb_edges(img, start, d, 0.5, t_range=(0.0, t1),
                                       half_width_px=hw, straight_px=straight, box=box)
            assert (whole is None) == (boxed is None)
            if whole is not None:
                found += 1
                for u, v in zip(whole, boxed, strict=True):
                    assert np.array_equal(u, v)
    assert found > 50  # the searches found limbs (the comparison is not of Nones only)


def test_triangulation_cut_is_the_step_by_step_cut(calls):
    """Every compiled cut of the shadow plane the tracker made (tri_kernels.cut) is the
    step by step cut's, every float the same; None hands over to the reference."""
    made = 0
    for a, kw, out in calls["triangulation._cut_compiled"]:
        if out is None:
            continue
        assert repr(out) == repr(tri._cut_reference(*a, **kw))
        made += out[0] == ""
    assert made
