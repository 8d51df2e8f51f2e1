"""Kalman observer of the platform's 12 states from noisy leg-length measurements.

Built on filterpy's :class:`filterpy.kalman.KalmanFilter` (F = Phi, B = Gamma,
H = measured rows of C). Process noise models an unknown leg acceleration of
standard deviation ``process_noise_accel_mps2`` entering through the acceleration
rows; measurement noise is ``measurement_noise_m`` per leg.

Two modes:
``filterpy``     the KalmanFilter's own predict()/update() every period;
``steady_state`` (default) the same filter's covariance recursion is iterated to
                 convergence once, and its steady-state gain then runs with
                 preallocated arrays (no per-step allocation; 1 kHz friendly).
After convergence both give the same estimates (tested).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from motioncue.control.model import RATE_STATES
from motioncue.lti import zoh


class KalmanObserver:
    """Predictor-corrector observer: ``x_hat = step(y_m, u_prev_v)``.

    ``step`` first predicts with the voltages applied over the last period, then
    corrects with the new measurement, and returns the filtered state estimate
    used by the controller in this period.
    """

    def __init__(self, Phi: np.ndarray, Gam: np.ndarray, H: np.ndarray, A: np.ndarray, T: float,
                 measurement_noise_m: float, process_noise_accel_mps2: float, mode: str = "steady_state"):
        n, m = Gam.shape
        p = H.shape[0]
        # acceleration disturbance enters where B does (odd rows hold accelerations)
        Bw = np.zeros((n, n // 2))
        Bw[RATE_STATES] = np.eye(n // 2)
        _, Gw = zoh(A, Bw, T)
        kf = KalmanFilter(dim_x=n, dim_z=p, dim_u=m)
        kf.F = Phi.copy()
        kf.B = Gam.copy()
        kf.H = H.copy()
        kf.R = np.eye(p) * measurement_noise_m ** 2
        kf.Q = Gw @ Gw.T * process_noise_accel_mps2 ** 2
        kf.P = np.eye(n) * 1e-2
        self.kf = kf
        self.mode = mode
        self.Phi, self.Gam, self.H = Phi, Gam, H
        # steady-state gain from filterpy's own recursion
        probe = KalmanFilter(dim_x=n, dim_z=p, dim_u=m)
        probe.F, probe.B, probe.H, probe.R, probe.Q = kf.F, kf.B, kf.H, kf.R, kf.Q
        probe.P = kf.P.copy()
        zero_z = np.zeros(p)
        Kprev = None
        for _ in range(200000):
            probe.predict()
            probe.update(zero_z)
            if Kprev is not None and np.max(np.abs(probe.K - Kprev)) <= 1e-12 * max(1.0, np.max(np.abs(probe.K))):
                break
            Kprev = probe.K.copy()
        self.L = probe.K.copy()
        self.P_ss = probe.P.copy()
        self.x = np.zeros(n)
        self._xp = np.zeros(n)
        self._innov = np.zeros(p)
        self._initialised = False

    def reset(self, x0: np.ndarray) -> None:
        """Set the state estimate to ``x0`` (SI state)."""
        self.x[:] = x0
        self.kf.x = x0.reshape(-1, 1).copy()
        self.kf.P = self.P_ss.copy()
        self._initialised = True

    def predict(self, u_prev_v: np.ndarray) -> np.ndarray:
        """Predict with ``u_prev_v`` (V) only: a period without a measurement of its own; returns the estimate."""
        if self.mode == "filterpy":
            self.kf.predict(u=u_prev_v.reshape(-1, 1))
            self.x[:] = self.kf.x[:, 0]
            return self.x
        self.x[:] = self._prior(u_prev_v)
        return self.x

    def _prior(self, u_prev_v: np.ndarray) -> np.ndarray:
        """The prediction Phi x + Gam u into ``_xp`` (steady-state mode)."""
        xp = self._xp
        np.dot(self.Phi, self.x, out=xp)
        xp += self.Gam @ u_prev_v
        return xp

    def delayed_gains(self, max_age: int) -> np.ndarray:
        """``Phi^a L`` for a = 0 .. max_age, shape (max_age + 1, n, p): the correction of a
        measurement ``a`` periods old, carried through the ``a`` predictions made since."""
        out = np.empty((max_age + 1,) + self.L.shape)
        out[0] = self.L
        for a in range(1, max_age + 1):
            out[a] = self.Phi @ out[a - 1]
        return out

    def step(self, y_m: np.ndarray, u_prev_v: np.ndarray) -> np.ndarray:
        """Predict with ``u_prev_v`` (V), correct with the measured deviations ``y_m`` (m); returns the estimate."""
        if self.mode == "filterpy":
            self.kf.predict(u=u_prev_v.reshape(-1, 1))
            self.kf.update(y_m.reshape(-1, 1))
            self.x[:] = self.kf.x[:, 0]
            return self.x
        xp = self._prior(u_prev_v)
        inn = self._innov
        np.dot(self.H, xp, out=inn)
        np.subtract(y_m, inn, out=inn)
        np.dot(self.L, inn, out=self.x)
        self.x += xp
        return self.x
