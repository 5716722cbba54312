"""Sensor realism: off is the identity; distortion agrees with the OpenCV camera model."""

from __future__ import annotations

import numpy as np
import pytest

from twin.sensor import SensorModel, SensorOptions


def _model(rig, dist):
    return rig.under_camera.model(dist=np.asarray(dist, float))


def test_realism_off_is_the_identity(rig):
    img = np.random.default_rng(0).random((240, 320), dtype=np.float32)
    s = SensorModel(rig.sensor, _model(rig, rig.sensor.distortion), SensorOptions.off(), 0)
    out = s.apply(img, 0)
    assert np.array_equal(out, img) and out is not img


def test_distortion_moves_a_point_where_the_camera_model_puts_it(rig):
    dist = [-0.08, 0.02, 0.001, -0.001, 0.0]
    model = _model(rig, dist)
    opts = SensorOptions(distortion=True, exposure=False, vignetting=False, noise=False,
                         quantise=False)
    s = SensorModel(rig.sensor, model, opts, 0)
    pinhole = rig.under_camera.model()
    for p in [[0.5, 0.4, 0.0], [-0.6, -0.45, 0.0], [0.1, -0.2, 0.0]]:
        u0, v0 = pinhole.project(np.array([p]))[0]
        img = np.zeros((240, 320), np.float32)
        yy, xx = np.mgrid[0:240, 0:320]
        img += np.exp(-((xx - u0) ** 2 + (yy - v0) ** 2) / (2 * 1.5**2)).astype(np.float32)
        out = s.apply(img, 0)
        w = out / out.sum()
        found = np.array([(w * xx).sum(), (w * yy).sum()])
        want = model.project(np.array([p]))[0]
        assert np.linalg.norm(found - want) < 0.15, (found, want)


def test_noise_is_seeded_per_frame_and_quantised(rig):
    img = np.full((240, 320), 0.5, np.float32)
    s = SensorModel(rig.sensor, _model(rig, [0] * 5), SensorOptions.on(), seed=3)
    a, b, c = s.apply(img, 5), s.apply(img, 5), s.apply(img, 6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    levels = a * (2**rig.sensor.bit_depth - 1)
    assert np.allclose(levels, np.round(levels), atol=1e-4)
    # vignetting darkens the corners, noise has about the configured spread at mid-grey
    assert a[0, 0] < a[120, 160] + 0.05
    centre = a[100:140, 140:180]
    expect = np.sqrt(rig.sensor.shot_noise**2 * 0.5 + rig.sensor.read_noise**2)
    assert centre.std() == pytest.approx(np.hypot(expect, 1 / 255 / np.sqrt(12)), rel=0.35)
