"""The per-frame fast paths give what the plain computations give; the stage clock profiles.

Real synthetic frames (``synth_objects``) through the real tracker; no doubles.
"""

from __future__ import annotations

import numpy as np
from synth_objects import calibration, f_shape, frame, place, rect

from pwb.segmentation.contours import complex_moments
from pwb.segmentation.normalise import _percentile_below, _percentile_inplace
from pwb.stageclock import StageClock
from pwb.tracking.library import ObjectLibrary, learn_model
from pwb.tracking.signature import MOMENT_ORDERS, describe, describe_all
from pwb.tracking.tracker import ObjectTracker
from pwb.types import Frame


def _ring(rng, n, r0=0.05):
    a = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = r0 * rng.uniform(0.6, 1.4, n)
    return np.c_[r * np.cos(a), r * np.sin(a)] + rng.normal(size=2) * 0.3


def test_percentile_below_matches_the_sorted_percentile():
    # the frame check's dark test, without sorting, against the partitioning one it replaced
    rng = np.random.default_rng(1)
    for it in range(2000):
        x = (rng.random(int(rng.integers(1, 120))) * rng.choice([0.01, 0.03, 1.0])).astype(
            (np.float32, np.float64)[it % 2])
        if it % 3 == 0:
            x[rng.random(len(x)) < 0.5] = 0.02
        p = _percentile_inplace(x.copy(), 99.0)
        for limit in (0.02, p, float(np.nextafter(p, 1.0)), float(x.max())):
            assert _percentile_below(x.reshape(1, -1), 99.0, limit) == (p < limit)


def test_describe_all_is_describe_per_region_and_moments_match():
    rng = np.random.default_rng(2)
    regions = []
    for k in range(12):
        outer = _ring(rng, int(rng.integers(6, 200)))
        t = np.linspace(0, 6.2, 20)
        holes = (outer.mean(axis=0) + 0.01 * np.c_[np.cos(t), np.sin(t)],) if k % 3 == 0 else ()
        regions.append((outer[::-1] if k % 2 else outer, holes))
    batch = describe_all(regions)
    for (outer, holes), s in zip(regions, batch, strict=True):
        one = describe(outer, holes)
        assert one.area == s.area and np.array_equal(one.centroid, s.centroid)
        assert np.array_equal(one.moments, s.moments)
        ref = complex_moments([outer, *holes], s.centroid, MOMENT_ORDERS)
        assert np.abs(s.moments - ref).max() <= 1e-12 * np.abs(ref).max()


def test_stage_clock_names_every_stage_of_a_tracked_frame(rng):
    cal = calibration()
    lib = ObjectLibrary()
    probe = ObjectTracker(cal, lib)
    for name, poly in {"F": f_shape(), "bar": rect(0.12, 0.05)}.items():
        views = [probe.shapes(frame(cal, [place(poly, x, y, yaw)], rng=rng))[1][0]
                 for x, y, yaw in [(0, 0, 0), (0.3, 0.2, 1.0)]]
        lib.add(learn_model(name, views))
    clock = StageClock()
    tracker = ObjectTracker(cal, lib, clock=clock)
    scene = [place(f_shape(), -0.2, 0.1, 0.4), place(rect(0.12, 0.05), 0.25, -0.1, 1.1)]
    for i in range(12):
        out = tracker.update(Frame(frame(cal, scene, rng=rng), i, i / 30, "under"))
    assert sorted(t.name for t in out.tracks) == ["F", "bar"]
    summary = clock.summary()
    assert len(clock.frames) == 12
    for stage in ("check", "normalise", "blobs", "contours", "describe", "associate",
                  "recognition", "pose", "filters", "tracks", "total"):
        assert stage in summary and summary[stage]["median_ms"] >= 0.0
