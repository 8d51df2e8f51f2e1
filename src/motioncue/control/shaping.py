"""Leg-reference shaping at the control rate: speed, acceleration and voltage limited.

The tracking loop of an open-loop-unstable platform with +-12 V motors diverges when
asked for moves it cannot deliver (shared/reference/control.md). The shaper turns any
target sequence into leg references (deviations from the neutral lengths) with

- per-leg speed |r'| <= ``max_speed_mps``;
- per-leg acceleration |r''| <= ``max_accel_mps2`` (a mechanical cap);
- an acceleration VOLTAGE budget: the voltage the model needs to produce the reference
  acceleration, ``|M_acc r''|_inf`` with ``M_acc = (P B6)^-1``, never exceeds
  ``accel_voltage_v``. On the paper's model a heave acceleration costs 25x less voltage
  than a single-leg one, so coordinated directions move fast and expensive ones slowly;
- a hard stroke guard: every leg can always stop inside ``bounds_m`` braking at
  ``guaranteed_accel_mps2`` (chosen so that ANY combination of such braking fits the
  voltage budget), so the references never leave the stroke whatever the targets do;
- a soft hold-voltage guard: the commanded speed towards the boundary of the holdable
  set ``|G r|_inf <= hold_voltage_v`` follows a braking curve, so references do not
  overshoot into poses the motors cannot hold.

Coordination: all legs cover the same fraction of their remaining distance, and the
acceleration beyond what the guard needs is scaled as one vector, so the pose moves
along the requested direction. Fixed-size numpy operations on preallocated arrays.
"""

from __future__ import annotations

import numpy as np


class ReferenceShaper:
    """Shapes leg targets into references the platform can follow (docs/controller.md).

    Parameters
    ----------
    max_speed_mps, max_accel_mps2 : float
        Per-leg speed (m/s) and acceleration (m/s^2) caps.
    dt_s : float
        Control period (s).
    initial_m : (6,) array
        Initial reference (m, in the shaper's coordinates).
    accel_voltage_map : (6, 6) array, optional
        Motor voltages per leg acceleration (V per m/s^2): accelerations are limited by voltage.
    accel_voltage_v : float
        The voltage budget for accelerating the legs (V).
    guaranteed_accel_mps2 : float, optional
        An acceleration box that always fits the budget (the braking the stroke guard relies on).
    bounds_m : (float, float), optional
        Stroke bounds of the reference (m, shaper coordinates): it brakes to stay inside.
    hold_gain : (6, 6) array, optional
        Static voltage per leg deviation (V/m): references never need more than ``hold_voltage_v``.
    hold_voltage_v : float
        The hold-voltage guard (V).
    """
    def __init__(self, max_speed_mps: float, max_accel_mps2: float, dt_s: float, initial_m: np.ndarray,
                 accel_voltage_map: np.ndarray | None = None, accel_voltage_v: float = np.inf,
                 guaranteed_accel_mps2: float | None = None, bounds_m: tuple[float, float] | None = None,
                 hold_gain: np.ndarray | None = None, hold_voltage_v: float = np.inf):
        if not (max_speed_mps > 0 and max_accel_mps2 > 0 and dt_s > 0):
            raise ValueError(f"shaper limits must be > 0, got speed {max_speed_mps}, accel {max_accel_mps2}, dt {dt_s}")
        self.vmax = float(max_speed_mps)
        self.amax = float(max_accel_mps2)
        self.dt = float(dt_s)
        self.Macc = None if accel_voltage_map is None else np.ascontiguousarray(accel_voltage_map, float)
        self.vbudget = float(accel_voltage_v)
        ag = guaranteed_accel_mps2 if guaranteed_accel_mps2 is not None else max_accel_mps2
        if self.Macc is not None and np.isfinite(self.vbudget):
            ag = min(ag, self.vbudget / float(np.abs(self.Macc).sum(axis=1).max()))
        self.ag = float(min(ag, self.amax))
        if not self.ag > 0:
            raise ValueError(f"guaranteed_accel_mps2 must be > 0, got {self.ag}")
        self.bounds = bounds_m
        self.G = None if hold_gain is None else np.ascontiguousarray(hold_gain, float)
        self.hold_v = float(hold_voltage_v)
        if self.G is not None:
            self._G1 = np.abs(self.G).sum(axis=1)   # max rate of change of (G r)_i per unit leg speed
        self.r = np.array(initial_m, dtype=float)
        self.rd = np.zeros_like(self.r)
        self.rdd = np.zeros_like(self.r)
        n = self.r.shape
        self._e, self._v, self._tmp, self._ae, self._w, self._ds = (np.empty(n) for _ in range(6))

    def reset(self, initial_m: np.ndarray, speed_mps: np.ndarray | None = None) -> None:
        """Restart at ``initial_m`` (m) with leg speeds ``speed_mps`` (m/s, default at rest)."""
        self.r[:] = initial_m
        self.rd[:] = 0.0 if speed_mps is None else speed_mps
        self.rdd[:] = 0.0

    def _curve(self, dist: np.ndarray, a: float | np.ndarray, out: np.ndarray) -> np.ndarray:
        """Largest speed that stops within ``dist`` at deceleration ``a`` (discrete, <= dist/T)."""
        T = self.dt
        d = np.maximum(dist, 0.0)
        np.multiply(d, 2.0 * a, out=out)
        out += (0.5 * a * T) ** 2
        np.sqrt(out, out=out)
        out -= 0.5 * a * T
        np.minimum(out, d / T, out=out)
        return out

    def step(self, target_m: np.ndarray) -> np.ndarray:
        """Advance one period towards ``target_m``; returns the shaped reference (reused array)."""
        T = self.dt
        e, v, tmp, ae, w, ds = self._e, self._v, self._tmp, self._ae, self._w, self._ds
        np.subtract(target_m, self.r, out=e)
        np.abs(e, out=ae)
        emax = float(ae.max())
        if emax > 1e-12:
            a_dir = self.amax
            if self.Macc is not None:
                cost = float(np.abs(self.Macc @ e).max()) / emax   # V per (m/s^2) of max-leg acceleration
                if cost > 0:
                    a_dir = min(a_dir, self.vbudget / cost)
            self._curve(ae, a_dir, v)
            np.minimum(v, self.vmax, out=v)
            big = ae > 1e-12
            s = float(np.min(v[big] / ae[big]))            # common fraction: legs arrive together
            np.multiply(e, s, out=v)
            if self.G is not None:
                self._soft_hold(v, a_dir)
        else:
            v[:] = 0.0
        # hard stroke guard: the braking each leg needs now (never more than ag * T)
        ds[:] = 0.0
        if self.bounds is not None:
            lo, hi = self.bounds
            self._curve(hi - self.r, self.ag, w)
            np.minimum(ds, w - self.rd, out=ds)
            self._curve(self.r - lo, self.ag, w)
            np.maximum(ds, -w - self.rd, out=ds)
        base = self.rd + ds
        np.subtract(v, base, out=tmp)                        # the rest of the desired change
        c = 1.0
        dmax = float(np.abs(tmp).max())
        if dmax > 0:
            # per-leg cap on the total change
            room = self.amax * T - np.abs(ds)
            with np.errstate(divide="ignore", invalid="ignore"):
                lim = np.where(np.abs(tmp) > 0, np.maximum(room, 0.0) / np.abs(tmp), np.inf)
            c = min(c, float(lim.min()))
            if self.Macc is not None and np.isfinite(self.vbudget):
                alpha = self.Macc @ ds / T
                beta = self.Macc @ tmp / T
                B = self.vbudget
                with np.errstate(divide="ignore", invalid="ignore"):
                    cm = np.where(beta > 0, (B - alpha) / beta, np.where(beta < 0, (B + alpha) / -beta, np.inf))
                c = min(c, float(np.maximum(cm, 0.0).min()))
        np.multiply(tmp, max(c, 0.0), out=tmp)
        np.add(base, tmp, out=v)
        if self.bounds is not None:
            lo, hi = self.bounds
            self._curve(hi - self.r, self.ag, w)
            over = v > w
            self._curve(self.r - lo, self.ag, w)
            under = v < -w
            if over.any() or under.any():                    # rare: fall back to the guard alone
                v[:] = base
        np.subtract(v, self.rd, out=self.rdd)
        self.rdd /= T
        self.rd[:] = v
        self.r += v * T
        return self.r

    def _soft_hold(self, v: np.ndarray, a_dir: float) -> None:
        """Scale the speed command so |G r| approaches its limit on a braking curve."""
        g = self.G @ self.r
        gd = self.G @ v
        T = self.dt
        worst = 1.0
        for sign in (1.0, -1.0):
            dist = self.hold_v - sign * g                  # distance to the boundary, volts
            rate = sign * gd                               # approach rate, volts per second
            decel = a_dir * self._G1                       # volts/s^2 available for braking (approx.)
            allow = np.sqrt(2.0 * decel * np.maximum(dist, 0.0) + (0.5 * decel * T) ** 2) - 0.5 * decel * T
            allow = np.minimum(allow, np.maximum(dist, 0.0) / T)
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = np.where(rate > allow, allow / rate, 1.0)
            worst = min(worst, float(np.min(frac)))
        if worst < 1.0:
            v *= max(worst, 0.0)
