"""Filters for the gesture loop: a constant-velocity Kalman filter on a point vector.

Stage: pointing, filtering. The two cameras are not synchronised (the twin's side camera
exposes half a frame after the under-desk camera), so each camera's 2D measurements are
filtered on their own clock, each update at its frame's timestamp, and both filters are
then predicted to one common time, ahead by the pipeline's measured latency, before
triangulation (the paper's suggestion: asynchronous filters, one camera's constraint at a
time).

Model, per coordinate (all coordinates share it, so one 2x2 covariance serves them all):
state ``(x, v)``, ``x' = x + v dt``; white acceleration of spectral density ``q`` gives
``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``; measurement ``z = x + noise`` of variance ``r``.
"""

from __future__ import annotations

import numpy as np


class ConstantVelocityKalman:
    """Constant-velocity Kalman filter of a vector of independent coordinates.

    Parameters
    ----------
    accel : float
        White-acceleration spectral density ``q`` (units^2 / s^3).
    meas_sigma : float
        Measurement noise standard deviation (units).
    max_gap_s : float
        A measurement arriving longer than this after the last restarts the filter.
    """

    def __init__(self, accel: float, meas_sigma: float, max_gap_s: float = 0.25):
        self.q = float(accel)
        self.r = float(meas_sigma) ** 2
        self.max_gap_s = float(max_gap_s)
        self.t: float | None = None
        self._xl: list[float] | None = None  # x and v as lists of floats
        self._vl: list[float] | None = None
        self._p = (0.0, 0.0, 0.0, 0.0)  # the shared 2x2 covariance, row-major

    @property
    def P(self) -> np.ndarray:
        """(2, 2) the covariance of ``(x, v)``, shared by all coordinates."""
        return np.array(self._p).reshape(2, 2)

    @property
    def x(self) -> np.ndarray | None:
        """(D,) the filtered state (a new array), None before the first update."""
        return None if self._xl is None else np.array(self._xl, np.float64)

    @property
    def v(self) -> np.ndarray | None:
        """(D,) its velocity (a new array), None before the first update."""
        return None if self._vl is None else np.array(self._vl, np.float64)

    def reset(self) -> None:
        self.t = self._xl = self._vl = None

    @property
    def ready(self) -> bool:
        return self._xl is not None

    def update(self, z: np.ndarray, t: float) -> np.ndarray:
        """Fuse measurement ``z`` (D,) taken at time ``t`` (s); returns the filtered (D,).

        Measurements must come in time order; one older than the state is ignored (the
        state is returned unchanged).
        """
        self.update_list(np.asarray(z, np.float64).ravel().tolist(), t)
        return self.x

    def update_list(self, z: list[float], t: float) -> None:
        """:meth:`update` with ``z`` a list of floats, returning nothing (the same state)."""
        if (self._xl is None or len(self._xl) != len(z)
                or t - self.t > self.max_gap_s):
            self.t, self._xl, self._vl = float(t), list(z), [0.0] * len(z)
            self._p = (self.r, 0.0, 0.0, 1e6 * self.r)
            return
        dt = float(t) - self.t
        if dt < 0:
            return
        # P = F P F^T + Q and the gain, in closed form (2x2)
        p00, p01, p10, p11 = self._p
        q = self.q
        a00 = p00 + dt * p10 + dt * (p01 + dt * p11) + q * (dt**3 / 3)
        a01 = p01 + dt * p11 + q * (dt**2 / 2)
        a10 = p10 + dt * p11 + q * (dt**2 / 2)
        a11 = p11 + q * dt
        S = a00 + self.r
        k0, k1 = a00 / S, a10 / S
        # per coordinate, as Python floats (the same IEEE operations as numpy's on the
        # vectors, without their per-call cost on a handful of values):
        # x = x + v dt; y = z - x; x += k0 y; v += k1 y
        xs, vs = [], []
        for xi, vi, zi in zip(self._xl, self._vl, z, strict=True):
            xi = xi + vi * dt
            yi = zi - xi
            xs.append(xi + k0 * yi)
            vs.append(vi + k1 * yi)
        self._xl, self._vl = xs, vs  # (the arrays x and v made only when asked for)
        self._p = (a00 - k0 * a00, a01 - k0 * a01, a10 - k1 * a00, a11 - k1 * a01)
        self.t = float(t)

    def predict(self, t: float) -> np.ndarray | None:
        """State extrapolated to time ``t`` (no update); None before the first update."""
        if self._xl is None:
            return None
        return self.x + self.v * (float(t) - self.t)

    def predict_list(self, t: float, scale: float = 1.0) -> list[float] | None:
        """``predict(t) / scale`` as a list of floats (the same operations per
        coordinate, without numpy's cost on a handful of values); None before the first
        update."""
        xl = self._xl
        if xl is None:
            return None
        dt = float(t) - self.t
        vl = self._vl
        if len(xl) == 4:  # a shadow's desk points (the tracker predicts several a frame)
            x0, x1, x2, x3 = xl
            v0, v1, v2, v3 = vl
            return [(x0 + v0 * dt) / scale, (x1 + v1 * dt) / scale, (x2 + v2 * dt) / scale,
                    (x3 + v3 * dt) / scale]
        return [(x + v * dt) / scale for x, v in zip(xl, vl, strict=True)]


class OneEuroFilter:
    """The 1-euro filter (Casiez et al. 2012) on a vector: low lag when fast, smooth when slow.

    Parameters
    ----------
    min_cutoff : float
        Cutoff (Hz) at rest.
    beta : float
        Cutoff increase per unit of speed.
    d_cutoff : float
        Cutoff (Hz) of the speed estimate.
    """

    def __init__(self, min_cutoff: float = 1.0, beta: float = 0.01, d_cutoff: float = 1.0):
        self.min_cutoff, self.beta, self.d_cutoff = float(min_cutoff), float(beta), float(d_cutoff)
        self.t: float | None = None
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None

    @staticmethod
    def _alpha(cutoff: np.ndarray | float, dt: float):
        tau = 1.0 / (2 * np.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def update(self, z: np.ndarray, t: float) -> np.ndarray:
        """Filter measurement ``z`` (D,) at time ``t`` (s); returns the filtered (D,)."""
        z = np.asarray(z, np.float64).ravel()
        if self.x is None or self.x.shape != z.shape or t <= self.t:
            if self.x is None or self.x.shape != z.shape:
                self.t, self.x, self.dx = float(t), z.copy(), np.zeros_like(z)
            return self.x.copy()
        dt = float(t) - self.t
        dz = (z - self.x) / dt
        a_d = self._alpha(self.d_cutoff, dt)
        self.dx = a_d * dz + (1 - a_d) * self.dx
        a = self._alpha(self.min_cutoff + self.beta * np.abs(self.dx), dt)
        self.x = a * z + (1 - a) * self.x
        self.t = float(t)
        return self.x.copy()
