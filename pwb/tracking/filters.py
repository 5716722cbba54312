"""Constant-velocity Kalman filters for track position and orientation.

Stage: tracking, smoothing. Each coordinate (desk x, desk y, angle) is its own 2-state
filter ``(p, v)`` with white-acceleration process noise: predict
``p += v dt``, ``P += [[dt^4/4, dt^3/2], [dt^3/2, dt^2]] q^2``, then update with a
measurement of ``p``. Written with plain floats: a 2x2 filter is faster so than with
numpy, and there is one per track and coordinate on the per-frame path.
"""

from __future__ import annotations

import math


class CV1D:
    """One coordinate's constant-velocity Kalman filter.

    Parameters
    ----------
    p0 : float
        First measurement.
    meas_sigma : float
        Measurement noise (same unit as ``p``).
    accel_sigma : float
        Acceleration noise (unit / s^2).
    v_sigma0 : float
        Initial velocity uncertainty (unit / s).
    """

    __slots__ = ("p", "v", "P00", "P01", "P11", "r", "q")

    def __init__(self, p0: float, meas_sigma: float, accel_sigma: float,
                 v_sigma0: float = 1.0):
        self.p, self.v = float(p0), 0.0
        self.r = meas_sigma * meas_sigma
        self.q = accel_sigma * accel_sigma
        self.P00, self.P01, self.P11 = self.r, 0.0, v_sigma0 * v_sigma0

    def predict(self, dt: float) -> float:
        """Advance by ``dt`` seconds; return the predicted ``p``."""
        if dt > 0:
            q, dt2 = self.q, dt * dt
            self.p += self.v * dt
            self.P00 += dt * (2 * self.P01 + dt * self.P11) + q * dt2 * dt2 / 4
            self.P01 += dt * self.P11 + q * dt2 * dt / 2
            self.P11 += q * dt2
        return self.p

    def update(self, z: float) -> float:
        """Fuse a measurement of ``p``; return the filtered ``p``."""
        s = self.P00 + self.r
        k0, k1 = self.P00 / s, self.P01 / s
        y = z - self.p
        self.p += k0 * y
        self.v += k1 * y
        self.P11 -= k1 * self.P01
        self.P01 -= k0 * self.P01
        self.P00 -= k0 * self.P00
        return self.p


class PoseFilter:
    """Filtered desk position (m) and angle (rad, modulo ``period``) of one track."""

    __slots__ = ("x", "y", "a", "period", "meas_rad", "ang_accel")

    def __init__(self, xy, *, meas_m: float, meas_rad: float, accel: float, ang_accel: float):
        self.x = CV1D(xy[0], meas_m, accel)
        self.y = CV1D(xy[1], meas_m, accel)
        self.a: CV1D | None = None
        self.period = 2 * math.pi
        self.meas_rad, self.ang_accel = meas_rad, ang_accel

    def predict(self, dt: float) -> tuple[float, float]:
        return self.x.predict(dt), self.y.predict(dt)

    def predict_angle(self, dt: float) -> None:
        if self.a is not None:
            self.a.predict(dt)

    def update(self, xy) -> None:
        self.x.update(xy[0])
        self.y.update(xy[1])

    def update_angle(self, angle: float, period: float) -> None:
        """Fuse an angle measured modulo ``period``: unwrapped next to the prediction."""
        if self.a is None or period != self.period:
            self.a = CV1D(angle, self.meas_rad, self.ang_accel, 3.0)
            self.period = period
            return
        p = self.a.p
        z = angle + period * round((p - angle) / period)
        self.a.update(z)

    def clear_angle(self) -> None:
        self.a = None

    def angle(self) -> float | None:
        return None if self.a is None else self.a.p % self.period
