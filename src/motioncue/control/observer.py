"""Kalman observer of the platform's 12 states from noisy leg-length measurements.

The filter of filterpy's :class:`filterpy.kalman.KalmanFilter` (F = Phi, B = Gamma,
H = measured rows of C). Process noise models an unknown leg acceleration of
standard deviation ``process_noise_accel_mps2`` entering through the acceleration
rows; measurement noise is ``measurement_noise_m`` per leg.

Two modes:
``filterpy``     the KalmanFilter's own predict()/update() every period;
``steady_state`` (default) the fixed point of that filter's covariance recursion
                 (the discrete algebraic Riccati equation, solved once), whose
                 gain then runs with preallocated arrays (no per-step allocation;
                 1 kHz friendly).
The gain equals filterpy's recursion iterated to convergence, and after convergence both
modes give the same estimates (tests/control/test_controller_runtime.py).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from motioncue.control.model import RATE_STATES
from motioncue.errors import DesignError
from motioncue.lti import zoh


def steady_state_gain(Phi: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, P): the steady-state Kalman gain and posterior covariance of x+ = Phi x + w, y = H x + v.

    The prior covariance P- solves the filter's DARE; K = P- H^T (H P- H^T + R)^-1 and the
    posterior P = (I - K H) P-, the values a predict/update recursion converges to.
    """
    Pm = scipy.linalg.solve_discrete_are(Phi.T, H.T, Q, R)
    K = np.linalg.solve(H @ Pm @ H.T + R, H @ Pm).T
    return K, (np.eye(Phi.shape[0]) - K @ H) @ Pm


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
        R = np.eye(p) * measurement_noise_m ** 2
        Q = Gw @ Gw.T * process_noise_accel_mps2 ** 2
        self.mode = mode
        self.Phi, self.Gam, self.H = Phi, Gam, H
        try:
            self.L, self.P_ss = steady_state_gain(Phi, H, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise DesignError(f"observer: no steady-state Kalman gain for measurement_noise_m = "
                              f"{measurement_noise_m!r}, process_noise_accel_mps2 = {process_noise_accel_mps2!r} "
                              f"({exc})") from None
        self.kf = None
        if mode == "filterpy":
            # imported here: filterpy pulls in scipy.stats, 2 s of a stage's start-up
            from filterpy.kalman import KalmanFilter

            kf = KalmanFilter(dim_x=n, dim_z=p, dim_u=m)
            kf.F, kf.B, kf.H, kf.R, kf.Q = Phi.copy(), Gam.copy(), H.copy(), R, Q
            kf.P = self.P_ss.copy()
            self.kf = kf
        self.x = np.zeros(n)
        self._xp = np.zeros(n)
        self._innov = np.zeros(p)
        self._initialised = False

    def reset(self, x0: np.ndarray) -> None:
        """Set the state estimate to ``x0`` (SI state)."""
        self.x[:] = x0
        if self.kf is not None:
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
