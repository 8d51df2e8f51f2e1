"""Leg-reference shaping: speed- and acceleration-limited references at the control rate.

The tracking loop of an open-loop-unstable platform with +-12 V motors diverges
when asked for steps it cannot deliver (shared/reference/control.md). The shaper
turns any target sequence into a reference r(t) with |r'| <= max_speed and
|r''| <= max_accel per leg, approaching the target on a braking curve so that it
never passes a target that lies inside the stroke. Speeds are scaled together
(every leg covers the same fraction of its remaining distance per step), so the
legs arrive together and the pose moves along the requested direction.
"""

from __future__ import annotations

import numpy as np


class ReferenceShaper:
    """Second-order rate limiter for six (or n) leg references.

    Parameters
    ----------
    max_speed_mps, max_accel_mps2 : per-leg limits (> 0).
    dt_s : step (the control period).
    initial_m : initial reference (and zero initial speed).
    """

    def __init__(self, max_speed_mps: float, max_accel_mps2: float, dt_s: float, initial_m: np.ndarray):
        if not (max_speed_mps > 0 and max_accel_mps2 > 0 and dt_s > 0):
            raise ValueError(f"shaper limits must be > 0, got speed {max_speed_mps}, accel {max_accel_mps2}, dt {dt_s}")
        self.vmax = float(max_speed_mps)
        self.amax = float(max_accel_mps2)
        self.dt = float(dt_s)
        self.r = np.array(initial_m, dtype=float)
        self.rd = np.zeros_like(self.r)
        self._e = np.empty_like(self.r)
        self._v = np.empty_like(self.r)
        self._tmp = np.empty_like(self.r)

    def reset(self, initial_m: np.ndarray, speed_mps: np.ndarray | None = None) -> None:
        self.r[:] = initial_m
        self.rd[:] = 0.0 if speed_mps is None else speed_mps

    def step(self, target_m: np.ndarray) -> np.ndarray:
        """Advance one period towards ``target_m``; returns the shaped reference (a view)."""
        a, T = self.amax, self.dt
        e, v, tmp = self._e, self._v, self._tmp
        np.subtract(target_m, self.r, out=e)
        ae = np.abs(e)
        # braking-curve speed, discrete-time corrected: reach the target with |a| <= amax
        np.multiply(ae, 2.0 * a, out=v)
        v += (0.5 * a * T) ** 2
        np.sqrt(v, out=v)
        v -= 0.5 * a * T
        np.minimum(v, self.vmax, out=v)
        np.minimum(v, ae / T, out=v)
        # common fraction of the remaining distance for every leg (coordinated arrival)
        big = ae > 1e-12
        if np.any(big):
            s = float(np.min(v[big] / ae[big]))
            np.multiply(e, s, out=v)
        else:
            v[:] = 0.0
        # acceleration limit per leg (keeps each leg's braking always feasible)
        np.subtract(v, self.rd, out=tmp)
        np.clip(tmp, -a * T, a * T, out=tmp)
        self.rd += tmp
        self.r += self.rd * T
        return self.r
