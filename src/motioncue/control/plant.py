"""The simulated platform: the linear model stepped exactly (ZOH) at the control rate.

It stands in for hardware: ``y = step(u_v)`` applies the voltages for one period
and returns the measured leg-length deviations (with optional Gaussian sensor
noise). ``leg_lengths_m`` gives the true lengths (neutral + deviation).
"""

from __future__ import annotations

import numpy as np

from motioncue.control.model import COORD_STATES, RATE_STATES


class SimulatedPlant:
    """The linear model stepped exactly (ZOH) at the control rate, standing in for hardware.

    Parameters
    ----------
    Phi, Gam : arrays
        The discrete model (x+ = Phi x + Gam u, u in V).
    H, E : arrays
        Measured and tracked output matrices (leg-length deviations, m).
    neutral_lengths_m : (6,) array
        Leg lengths at the operating point (m, joint to joint).
    sensor_noise_m : float
        1-sigma Gaussian noise on the measured lengths (m).
    seed : int
        Seed of the noise generator (reset restarts it).
    """
    def __init__(self, Phi: np.ndarray, Gam: np.ndarray, H: np.ndarray, E: np.ndarray, neutral_lengths_m: np.ndarray,
                 sensor_noise_m: float = 0.0, seed: int = 0):
        self.Phi, self.Gam, self.H, self.E = Phi, Gam, H, E
        self.neutral = np.asarray(neutral_lengths_m, float).copy()
        self.noise = float(sensor_noise_m)
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.x = np.zeros(Phi.shape[0])
        self._xn = np.zeros_like(self.x)
        self.y = np.zeros(H.shape[0])

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Set the state (SI; default: at neutral, at rest) and restart the noise generator."""
        self.x[:] = 0.0 if x0 is None else x0
        self.rng = np.random.default_rng(self.seed)

    def state_for_lengths(self, lengths_m: np.ndarray) -> np.ndarray:
        """Plant state at rest with the given true leg lengths (q = P^-1 (L - L_neutral))."""
        n = self.Phi.shape[0]
        x = np.zeros(n)
        x[COORD_STATES] = np.linalg.solve(self.E[:, COORD_STATES], np.asarray(lengths_m, float) - self.neutral)
        return x

    def measure(self) -> np.ndarray:
        """Measured leg-length deviations (m), with sensor noise."""
        np.dot(self.H, self.x, out=self.y)
        if self.noise > 0:
            self.y += self.rng.normal(0.0, self.noise, self.y.shape)
        return self.y

    def step(self, u_v: np.ndarray) -> np.ndarray:
        """Apply ``u_v`` (V) for one period; returns the new measured deviations (m)."""
        np.dot(self.Phi, self.x, out=self._xn)
        self._xn += self.Gam @ u_v
        self.x, self._xn = self._xn, self.x
        return self.measure()

    @property
    def leg_lengths_m(self) -> np.ndarray:
        """True leg lengths (m, joint to joint)."""
        return self.neutral + self.E @ self.x

    @property
    def leg_rates_mps(self) -> np.ndarray:
        """True leg speeds (m/s)."""
        return self.E[:, COORD_STATES] @ self.x[RATE_STATES]
