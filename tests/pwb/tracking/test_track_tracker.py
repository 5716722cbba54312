"""The tracker on synthetic frames: recognition, pose, association, occlusion, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from synth_objects import calibration, f_shape, frame, place, rect

from pwb.errors import ConfigError
from pwb.tracking.library import ObjectLibrary, learn_model
from pwb.tracking.tracker import ObjectTracker
from pwb.types import Frame

SHAPES = {"F": f_shape(), "bar": rect(0.12, 0.05), "square": rect(0.09, 0.09)}


@pytest.fixture(scope="module")
def setup():
    cal = calibration()
    lib = ObjectLibrary()
    probe = ObjectTracker(cal, lib)
    rng = np.random.default_rng(0)
    for name, poly in SHAPES.items():
        views = []
        for x, y, yaw in [(0, 0, 0), (0.3, 0.2, 1.0), (-0.3, -0.2, 2.0)]:
            _, shapes = probe.shapes(frame(cal, [place(poly, x, y, yaw)], rng=rng))
            views.append(shapes[0])
        lib.add(learn_model(name, views))
    return cal, lib


def _run(tracker, cal, scenes, rng, t0=0):
    out = None
    for i, polys in enumerate(scenes):
        img = frame(cal, polys, rng=rng) if polys is not None else None
        out = tracker.update(Frame(img, t0 + i, (t0 + i) / 30, "under"))
    return out


def test_recognises_with_pose(setup, rng):
    cal, lib = setup
    tr = ObjectTracker(cal, lib)
    scene = [place(SHAPES["F"], 0.21, -0.13, 0.7), place(SHAPES["bar"], -0.4, 0.25, 2.0)]
    out = _run(tr, cal, [scene] * 4, rng)
    by = {t.name: t for t in out.tracks}
    assert set(by) == {"F", "bar"}
    assert np.hypot(*(by["F"].position - [0.21, -0.13])) < 1e-3
    assert abs(by["F"].angle - 0.7) < np.radians(1)
    assert abs((by["bar"].angle - 2.0 + np.pi / 2) % np.pi - np.pi / 2) < np.radians(1)


def test_stability_gates_recognition(setup, rng):
    cal, lib = setup
    tr = ObjectTracker(cal, lib)
    out = _run(tr, cal, [[place(SHAPES["F"], 0, 0, 0.3)]], rng)
    assert out.tracks and out.tracks[0].name is None  # one frame: not settled yet
    # a dimming, growing reflection (being set down) never settles
    for i, lvl in enumerate([0.3, 0.4, 0.5, 0.6]):
        out = tr.update(Frame(frame(cal, [place(SHAPES["F"], 0, 0, 0.3)], level=lvl, rng=rng),
                              10 + i, (10 + i) / 30, "under"))
    assert out.tracks[0].name is None
    out = _run(tr, cal, [[place(SHAPES["F"], 0, 0, 0.3)]] * 3, rng, t0=20)
    assert out.tracks[0].name == "F"


def test_ids_persist_through_motion_and_a_missing_blob(setup, rng):
    cal, lib = setup
    tr = ObjectTracker(cal, lib)
    scenes = []
    for i in range(40):
        x = -0.3 + 0.016 * i  # 0.48 m/s at 30 fps
        a = [place(SHAPES["F"], x, -0.15, 0.02 * i), place(SHAPES["square"], -x, 0.15, 0.4)]
        scenes.append(a if not 20 <= i < 24 else a[1:])  # the F vanishes for 4 frames
    ids = {}
    for i, polys in enumerate(scenes):
        out = tr.update(Frame(frame(cal, polys, rng=rng), i, i / 30, "under"))
        for t in out.tracks:
            if t.name:
                ids.setdefault(t.name, set()).add(t.id)
    assert ids["F"] and len(ids["F"]) == 1 and len(ids["square"]) == 1
    f = next(t for t in out.tracks if t.name == "F")
    assert np.hypot(*(f.position - [-0.3 + 0.016 * 39, -0.15])) < 3e-3


def test_flagged_frames_keep_tracks(setup, rng):
    cal, lib = setup
    tr = ObjectTracker(cal, lib)
    scene = [place(SHAPES["bar"], 0.1, 0.1, 0.2)]
    _run(tr, cal, [scene] * 4, rng)
    h, w = cal.shape
    bad = [np.zeros((h, w), np.float32), np.ones((h, w), np.float32),
           np.zeros((h, w // 2), np.float32), np.zeros((h, w), np.uint8),
           np.full((h, w, 3), 0.1, np.float32), None]
    for k, img in enumerate(bad):
        out = tr.update(Frame(img, 10 + k, (10 + k) / 30, "under"))
        assert out.flagged and out.reason
        assert [t.name for t in out.tracks] == ["bar"]
    out = _run(tr, cal, [scene], rng, t0=30)
    assert not out.flagged and [t.name for t in out.tracks] == ["bar"]


def test_unknown_shape_is_not_forced(setup, rng):
    cal, lib = setup
    tr = ObjectTracker(cal, lib)
    out = _run(tr, cal, [[place(rect(0.25, 0.03), 0, 0, 0.5)]] * 5, rng)
    assert len(out.tracks) == 1 and out.tracks[0].name is None


def test_online_refinement_adds_uncertain_views(setup, rng):
    cal, lib = setup
    lib2 = ObjectLibrary({n: type(m)(**{**m.__dict__, "templates": m.templates.copy()})
                          for n, m in lib.models.items()})
    tr = ObjectTracker(cal, lib2)
    # a slightly different F (a worn print): within acceptance, not certain
    worn = f_shape() * [1.07, 1.0]
    n0 = len(lib2.models["F"].templates)
    _run(tr, cal, [[place(worn, 0.0, 0.0, 0.5)]] * 5, rng)
    assert len(lib2.models["F"].templates) > n0


def test_missing_calibration_says_what_to_do(tmp_path):
    from pwb.calibration.under import load_under

    with pytest.raises(ConfigError, match="pwb calibrate"):
        load_under(tmp_path, 320, 240)
