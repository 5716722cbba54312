"""Tests of pwb.conformance on small in-test doubles (no twin, no drivers).

Every class below is a test double written for these tests only: a camera producing a fixed
image and light controllers that obey, or break, the LightController protocol.
"""

from __future__ import annotations

import numpy as np

from pwb.backends import Backend
from pwb.conformance import check_backend
from pwb.types import CameraModel, Frame, LightState

H, W = 12, 16


def make_model(name: str) -> CameraModel:
    K = np.array([[10.0, 0, (W - 1) / 2], [0, 10.0, (H - 1) / 2], [0, 0, 1]])
    return CameraModel(K, np.zeros(5), np.eye(4), W, H, name)


class _Camera:
    """Test double: a seeded noise camera; ``dtype`` and ``seeded`` let tests break it."""

    def __init__(self, name="under", seed=0, dtype=np.float32, seeded=True):
        self.name, self.width, self.height = name, W, H
        self.rng = np.random.default_rng(seed if seeded else None)
        self.dtype, self.k = dtype, 0

    def read(self):
        img = self.rng.uniform(0, 1, (H, W)).astype(self.dtype)
        frame = Frame(img, self.k, 0.1 * self.k, self.name)
        self.k += 1
        return frame, {}

    def close(self):
        pass


class _Lights:
    """Test double: a light controller; ``broken=True`` leaves the under lights on."""

    count = 3

    def __init__(self, broken=False):
        self.s, self.broken = LightState(), broken

    def set_ceiling(self, k):
        under = self.s.under if self.broken else False
        self.s = LightState(() if k is None else (k,), under, self.s.side)

    def set_under(self, on):
        self.s = LightState(() if on else self.s.ceiling, on, self.s.side)

    def set_side(self, on):
        self.s = LightState(self.s.ceiling, self.s.under, on)

    def state(self):
        return self.s

    def close(self):
        pass


def backend_fn(**camera_kw):
    lights_broken = camera_kw.pop("lights_broken", None)

    def open_fn(seed=None):
        lights = None if lights_broken is None else _Lights(lights_broken)
        return Backend({"under": _Camera(seed=seed or 0, **camera_kw)}, lights,
                       {"under": make_model("under")})

    return open_fn


def test_good_backend_with_lights_passes():
    report = check_backend(backend_fn(lights_broken=False))
    assert report.ok, str(report)
    assert report.frames_read == {"under": 5}


def test_broken_lights_are_reported():
    report = check_backend(backend_fn(lights_broken=True))
    assert not report.ok
    assert any("set_ceiling(0)" in p and "under" in p for p in report.problems)


def test_wrong_dtype_and_nondeterminism_are_reported():
    report = check_backend(backend_fn(dtype=np.float64, seeded=False))
    text = "\n".join(report.problems)
    assert "float64" in text and "different first frames" in text


def test_missing_under_camera_and_open_failure():
    def no_under(**kw):
        return Backend({"side": _Camera("side")}, None, {"side": make_model("side")})

    assert any("'under'" in p for p in check_backend(no_under, seed_kwarg=False).problems)

    def fails(**kw):
        raise RuntimeError("no device")

    (problem,) = check_backend(fails).problems
    assert "no device" in problem
