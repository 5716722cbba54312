"""Kalman and 1-euro filters: constant motion tracked, prediction ahead, gaps restart."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.pointing.filters import ConstantVelocityKalman, OneEuroFilter


def test_kalman_tracks_constant_velocity_and_predicts(rng):
    f = ConstantVelocityKalman(accel=10.0, meas_sigma=0.5)
    v = np.array([30.0, -12.0])
    # irregular, asynchronous timestamps (two cameras half a frame apart)
    ts = np.cumsum(rng.uniform(0.01, 0.03, 120))
    for t in ts:
        f.update(v * t + rng.normal(0, 0.5, 2), t)
    np.testing.assert_allclose(f.v, v, atol=1.5)
    ahead = ts[-1] + 0.1
    np.testing.assert_allclose(f.predict(ahead), v * ahead, atol=0.6)


def test_kalman_update_and_predict_list_are_the_vector_formulas(rng):
    """The update per coordinate in Python floats is numpy's vector update exactly, and
    predict_list is predict divided by the scale, as floats."""
    f = ConstantVelocityKalman(accel=3.0, meas_sigma=0.4)
    x = v = None
    t_prev = 0.0
    for t in np.cumsum(rng.uniform(0.01, 0.03, 40)):
        z = rng.normal(0, 1.0, 4)
        if x is None:
            x, v = z.copy(), np.zeros(4)
            p = (f.r, 0.0, 0.0, 1e6 * f.r)
        else:
            dt = float(t) - t_prev
            p00, p01, p10, p11 = p
            a00 = p00 + dt * p10 + dt * (p01 + dt * p11) + f.q * (dt**3 / 3)
            a01 = p01 + dt * p11 + f.q * (dt**2 / 2)
            a10 = p10 + dt * p11 + f.q * (dt**2 / 2)
            a11 = p11 + f.q * dt
            k0, k1 = a00 / (a00 + f.r), a10 / (a00 + f.r)
            xp = x + v * dt
            x, v = xp + k0 * (z - xp), v + k1 * (z - xp)
            p = (a00 - k0 * a00, a01 - k0 * a01, a10 - k1 * a00, a11 - k1 * a01)
        assert np.array_equal(f.update(z, t), x) and np.array_equal(f.v, v)
        t_prev = float(t)
        assert f.predict_list(t + 0.02, 7.0) == (f.predict(t + 0.02) / 7.0).tolist()
    assert ConstantVelocityKalman(1.0, 1.0).predict_list(0.0) is None


def test_kalman_smooths_noise(rng):
    f = ConstantVelocityKalman(accel=1.0, meas_sigma=1.0)
    out = [f.update(np.array([5.0]) + rng.normal(0, 1.0, 1), 0.033 * i)[0] for i in range(200)]
    assert np.std(out[100:]) < 0.5


def test_kalman_restarts_after_a_gap_and_ignores_old_data():
    f = ConstantVelocityKalman(accel=1.0, meas_sigma=0.1, max_gap_s=0.2)
    assert f.predict(0.0) is None and not f.ready
    f.update(np.array([0.0]), 0.0)
    f.update(np.array([1.0]), 0.1)
    np.testing.assert_allclose(f.update(np.array([0.5]), 0.05), f.x)  # older: ignored
    np.testing.assert_allclose(f.update(np.array([50.0]), 1.0), [50.0])  # gap: restart
    assert f.v[0] == 0.0


def test_one_euro_follows_fast_motion_and_smooths_rest(rng):
    f = OneEuroFilter(min_cutoff=1.0, beta=0.5)
    rest = [f.update(np.array([1.0]) + rng.normal(0, 0.05, 1), i / 60)[0] for i in range(120)]
    assert np.std(rest[60:]) < 0.03
    for i in range(120, 180):
        y = f.update(np.array([1.0 + (i - 120) * 0.1]), i / 60)[0]
    assert y == pytest.approx(1.0 + 59 * 0.1, abs=0.5)
