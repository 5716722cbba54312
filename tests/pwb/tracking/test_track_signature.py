"""Radial signatures: rotation is a cyclic shift, mirrors stay distinct, size counts."""

from __future__ import annotations

import numpy as np
from synth_objects import densify, disc, f_shape, place, rect

from pwb.tracking.library import ObjectLibrary, footprint_fold, learn_model
from pwb.tracking.recognition import decide, rank
from pwb.tracking.signature import cyclic_costs, describe, radial_signature


def brute_signature(pts, centre, n=72, offset=0.0):
    """Every ray against every edge: the definition, O(N n)."""
    p = np.asarray(pts, float) - centre
    a = 2 * np.pi * np.arange(n) / n + offset
    d = np.stack([np.cos(a), np.sin(a)], 1)
    e = np.roll(p, -1, axis=0) - p
    pxe = p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]
    dxe = d[:, :1] * e[None, :, 1] - d[:, 1:] * e[None, :, 0]
    pxd = p[None, :, 0] * d[:, 1:] - p[None, :, 1] * d[:, :1]
    with np.errstate(divide="ignore", invalid="ignore"):
        r, s = pxe[None] / dxe, pxd / dxe
    return np.where((s >= 0) & (s < 1) & (r > 0), r, 0).max(1)


def test_fast_signature_equals_the_definition(rng):
    for poly in (f_shape(), f_shape()[::-1], disc(0.05), rect(0.12, 0.08)):
        pts = densify(poly, 0.004)
        pts = pts + rng.normal(0, 2e-4, pts.shape)
        c = describe(pts).centroid
        for off in (0.0, 0.031, 2.0):
            assert np.allclose(radial_signature(pts, c, offset=off),
                               brute_signature(pts, c, offset=off), atol=1e-12)


def test_rotation_is_a_cyclic_shift():
    kite = np.array([[-0.05, -0.02], [0.07, 0.0], [-0.03, 0.04], [-0.06, 0.01]])
    sig0 = describe(densify(kite)).signature
    sig1 = describe(densify(place(kite, 0.3, -0.1, np.radians(35)))).signature
    cost = cyclic_costs(sig1, sig0[None])[:, 0]
    assert int(np.argmin(cost)) == 7  # 35 degrees = 7 steps
    assert np.sqrt(max(cost.min(), 0.0)) < 1e-3  # the minimum is 0 to rounding (+-1e-18)


def test_mirror_shapes_stay_distinct_and_size_counts():
    f = densify(f_shape())
    mirror = f * [-1, 1]
    lib = ObjectLibrary()
    lib.add(learn_model("F", [describe(f)]))
    lib.add(learn_model("F_mirror", [describe(mirror[::-1])]))
    lib.add(learn_model("disc5", [describe(densify(disc(0.05)))]))
    lib.add(learn_model("disc6", [describe(densify(disc(0.06)))]))
    for k in range(6):
        yaw = k * 1.1
        m = decide(rank(describe(densify(place(f_shape(), 0.1, 0.2, yaw))), lib))
        assert m.name == "F"
        mm = decide(rank(describe(densify(place(f_shape() * [-1, 1], 0, 0, yaw))[::-1]), lib))
        assert mm.name == "F_mirror"
    assert decide(rank(describe(densify(disc(0.0505))), lib)).name == "disc5"
    assert decide(rank(describe(densify(disc(0.0605))), lib)).name == "disc6"
    # nothing like any of them: unknown, never forced into a class
    m = decide(rank(describe(densify(rect(0.2, 0.03))), lib))
    assert m.name is None and m.reason


def test_symmetry_of_footprints():
    assert footprint_fold(describe(densify(disc(0.05))).signature) == 0
    assert footprint_fold(describe(densify(rect(0.12, 0.08))).signature) == 2
    assert footprint_fold(describe(densify(rect(0.1, 0.1))).signature) == 4
    assert footprint_fold(describe(densify(f_shape())).signature) == 1


def test_library_round_trip(tmp_path):
    lib = ObjectLibrary()
    lib.add(learn_model("F", [describe(densify(f_shape()))]))
    path = lib.save(tmp_path / "objects.json")
    back = ObjectLibrary.load(path)
    a, b = lib.models["F"], back.models["F"]
    assert np.allclose(a.templates, b.templates, atol=1e-6) and a.fold == b.fold
    assert np.isclose(a.moment, b.moment) and np.allclose(a.ref_offset, b.ref_offset)
