"""Leg-reference shaping at the control rate: synchronised, jerk-limited and voltage-aware.

The tracking loop of an open-loop-unstable platform with +-12 V motors diverges when
asked for moves it cannot deliver (shared/reference/control.md), and a reference whose
acceleration switches at the rate the targets arrive makes the feedforward voltage
switch with it (issue 18: a +-3.6 V square wave at 120 Hz). :class:`ReferenceShaper`
turns any target sequence (leg-length deviations from the neutral lengths, metres) into
references r, r', r'' in three stages, every period T:

1. **Target interpolation.** Targets that arrive every few periods (the FDM's 120 Hz
   against the 1 kHz loop) are joined by straight ramps: when a new sample arrives the
   interpolated target moves from where it is to the sample over the estimated sample
   interval (one interval of delay, 8.3 ms at 120 Hz), instead of stepping.
2. **Vector tracker** (state w, w'). All legs move towards the (interpolated) target
   along the straight line, with a common time scale:

   - speed: every leg |w'_i| <= ``max_speed_mps``;
   - acceleration: every leg |w''_i| <= ``max_accel_mps2`` and the acceleration VOLTAGE
     ``|M_acc w''|_inf`` (``M_acc = (P B6)^-1``, the voltage the model needs to accelerate
     the legs) <= ``accel_voltage_v``. Along a direction e the usable acceleration is
     ``a(e) = min(max_accel, accel_voltage_v |e|_inf / |M_acc e|_inf)``: heave is ~25x
     cheaper than one leg alone on the paper's model, so coordinated moves are fast and
     expensive ones slow;
   - braking: the speed towards the target never exceeds the exact discrete stopping
     speed of the remaining distance at a(e) (:func:`stop_speed`), so a move from rest
     lands on its target in finite time, exactly, without overshoot;
   - safe set: targets are first brought into S = {stroke box} n {|G r|_inf <= hold}
     (clipped to the stroke, then scaled towards neutral until the static hold voltage
     fits). S is convex, so a straight move between two points of S stays in S. For
     moving targets a guard keeps the invariant "braking along the current velocity at
     a(u) stops inside S" (:meth:`ReferenceShaper._stop_point`); a candidate velocity
     that would break it is blended towards that braking step, which keeps the stop
     point where it was.
3. **Jerk filter**: r is the moving average of w over the last N = ``jerk_time_s / T``
   periods (r', r'' the averages of w', w''). An average of points of a convex set stays
   in it and an average of points on a segment stays on it, so r inherits every
   property above (speed, acceleration and its voltage, S, the straight line, no
   overshoot, all legs finishing together) and gains a jerk limit: |r'''| <= 2 a / (N T),
   i.e. a per-period change of the acceleration voltage of at most
   2 ``accel_voltage_v`` / N (0.144 V with the defaults). A 50 ms window also has exact
   nulls at every multiple of 20 Hz, the FDM's 120 Hz among them.

``ruckig`` (jerk-limited, time- and phase-synchronised multi-axis trajectories) was
evaluated for stage 2 and is used as the tests' time-optimality oracle, not here: see
docs/controller.md ("Why not ruckig").

One period is :func:`motioncue.control._kernels.shaper_step` on this object's arrays; its
numpy specification is tests/_support/reference.py (tests/control/test_kernels.py).
"""

from __future__ import annotations

import math

import numpy as np

from motioncue.control.tolerances import TOL_M as _TOL_M
from motioncue.control.tolerances import TOL_V as _TOL_V


def stop_speed(d: float, a: float, T: float) -> float:
    """Largest speed from which a discrete move stops within exactly ``d``.

    Speeds change by at most ``a T`` per period and the position advances by ``T`` times
    the period's speed. From speed s the shortest stop covers ``D(s) = T ((n+1) s -
    a T n (n+1) / 2)`` with ``n = floor(s / (a T))`` (:func:`stop_distance`); this is its
    inverse, so ``stop_speed(d - T s) >= s - a T`` on the curve (decelerating by ``a`` is
    always enough) and the last period lands exactly on the target.

    Parameters
    ----------
    d : float
        Remaining distance (m), >= 0.
    a : float
        Deceleration available (m/s^2), > 0.
    T : float
        Period (s).
    """
    if d <= 0.0:
        return 0.0
    aT2 = a * T * T
    n = math.floor((math.sqrt(1.0 + 8.0 * d / aT2) - 1.0) * 0.5)
    return (d / T + a * T * n * (n + 1) * 0.5) / (n + 1)


def stop_distance(s: float, a: float, T: float) -> float:
    """Shortest distance (m) covered from speed ``s`` (m/s, this period included) braking at ``a``."""
    if s <= 0.0:
        return 0.0
    n = math.floor(s / (a * T))
    return T * ((n + 1) * s - a * T * n * (n + 1) * 0.5)


class ReferenceShaper:
    """Synchronised jerk-limited leg references (module docstring).

    Parameters
    ----------
    max_speed_mps : float
        Per-leg speed limit (m/s).
    max_accel_mps2 : float
        Per-leg acceleration limit (m/s^2).
    dt_s : float
        Control period T (s).
    initial_m : (6,) array
        Initial reference (leg-length deviations, m).
    accel_voltage_map : (6, 6) array, optional
        ``M_acc``: volts per (m/s^2) of leg acceleration.
    accel_voltage_v : float
        Voltage budget for accelerating the references (V).
    bounds_m : (lo, hi), optional
        Stroke box of the references (m, deviations; the same for every leg).
    hold_gain : (6, 6) array, optional
        ``G``: static hold voltage per metre of leg deviation (V/m).
    hold_voltage_v : float
        Hold-voltage limit of the safe set (V).
    jerk_time_s : float
        Length of the jerk filter's moving average (s); 0 or less than one period: none.
    interpolate : bool
        Join targets that arrive every few periods by ramps (stage 1).
    max_interval_s : float
        Longest gap between two target samples taken as a sampling interval (s); a target
        that changes after a longer pause is a new move, ramped over the last interval.
    hold_guard : "references" or "targets"
        ``references`` (default): the guard keeps the references themselves inside the
        hold-voltage set, also while following moving targets; ``targets``: only the targets
        are brought into it (the guard keeps the stroke), so a reference chasing a target
        along the set's edge may pass it by its braking distance (docs/controller.md).
    speed_voltage_map : (6, 6) array, optional
        ``S``: volts per (m/s) of steady leg rate (back-EMF of a physics-built model). With it
        the acceleration budget bounds each leg's ``M_acc w'' + S w'`` (acceleration and speed
        share ``accel_voltage_v``); None: acceleration only (the paper's model has no back-EMF).
    """

    def __init__(self, max_speed_mps: float, max_accel_mps2: float, dt_s: float, initial_m: np.ndarray,
                 accel_voltage_map: np.ndarray | None = None, accel_voltage_v: float = np.inf,
                 bounds_m: tuple[float, float] | None = None, hold_gain: np.ndarray | None = None,
                 hold_voltage_v: float = np.inf, jerk_time_s: float = 0.05, interpolate: bool = True,
                 max_interval_s: float = 0.03, hold_guard: str = "references",
                 speed_voltage_map: np.ndarray | None = None):
        if not (max_speed_mps > 0 and max_accel_mps2 > 0 and dt_s > 0):
            raise ValueError(f"shaper limits must be > 0, got speed {max_speed_mps}, accel {max_accel_mps2}, dt {dt_s}")
        if not accel_voltage_v > 0:
            raise ValueError(f"accel_voltage_v must be > 0, got {accel_voltage_v}")
        if bounds_m is not None and not bounds_m[0] < bounds_m[1]:
            raise ValueError(f"bounds_m must be (lo, hi) with lo < hi, got {bounds_m}")
        self.vmax = float(max_speed_mps)
        self.amax = float(max_accel_mps2)
        self.dt = float(dt_s)
        self.Macc = None if accel_voltage_map is None else np.ascontiguousarray(accel_voltage_map, float)
        self.S = None if speed_voltage_map is None else np.ascontiguousarray(speed_voltage_map, float)
        self.vbudget = float(accel_voltage_v)
        self.bounds = None if bounds_m is None else (float(bounds_m[0]), float(bounds_m[1]))
        self.G = None if hold_gain is None else np.ascontiguousarray(hold_gain, float)
        self.hold_v = float(hold_voltage_v)
        if hold_guard not in ("references", "targets"):
            raise ValueError(f"hold_guard must be 'references' or 'targets', got {hold_guard!r}")
        self.guard_hold = hold_guard == "references"
        self.n_jerk = max(1, int(round(jerk_time_s / self.dt))) if jerk_time_s > 0 else 1
        self.interpolate = bool(interpolate)
        self.n_interval_max = max(1.0, float(max_interval_s) / self.dt)
        n = np.asarray(initial_m, float).shape[0]
        self.r = np.zeros(n)
        self.rd = np.zeros(n)
        self.rdd = np.zeros(n)
        self.w = np.zeros(n)              # tracker position (before the jerk filter)
        self.wd = np.zeros(n)             # tracker velocity applied over the last period
        self.W = np.zeros((self.n_jerk, n))     # ring buffers of w, w', w'' (jerk filter)
        self.Wd = np.zeros((self.n_jerk, n))
        self.Wdd = np.zeros((self.n_jerk, n))
        self.g = np.zeros(n)              # interpolated target
        self.g_from = np.zeros(n)         # ramp start
        self.last_in = np.zeros(n)        # last target sample received
        # [ring index, ramp position (periods), periods since the last sample, sample interval
        #  estimate (periods, 0: unknown), samples seen (0, 1, 2+)]
        self.istate = np.zeros(5)
        self._work = None                 # the kernel's scratch rows
        self._kernel = None               # (kernel, state, args), bound at the first step
        self.reset(initial_m)

    # ------------------------------------------------------------------ state
    def reset(self, initial_m: np.ndarray) -> None:
        """At rest at ``initial_m`` (m); the target interpolation forgets its samples."""
        x = np.asarray(initial_m, float)
        for a in (self.r, self.w, self.g, self.g_from, self.last_in):
            a[:] = x
        for a in (self.rd, self.rdd, self.wd):
            a[:] = 0.0
        self.W[:] = x
        self.Wd[:] = 0.0
        self.Wdd[:] = 0.0
        self.istate[:] = 0.0

    # ------------------------------------------------------------------ helpers
    def accel_along(self, u: np.ndarray) -> float:
        """Usable acceleration (m/s^2 of the largest leg) along direction ``u`` (any scale)."""
        un = float(np.abs(u).max())
        a = self.amax
        if self.Macc is not None and un > 0:
            cost = float(np.abs(self.Macc @ u).max()) / un
            if cost > 0 and self.vbudget / cost < a:
                a = self.vbudget / cost
        return a

    def in_safe_set(self, p: np.ndarray, hold: bool = True) -> bool:
        """Is ``p`` (m) inside the stroke box and (``hold``) the hold-voltage set, with rounding tolerance?"""
        if self.bounds is not None:
            lo, hi = self.bounds
            if float(p.min()) < lo - _TOL_M or float(p.max()) > hi + _TOL_M:
                return False
        if hold and self.G is not None and float(np.abs(self.G @ p).max()) > self.hold_v + _TOL_V:
            return False
        return True

    def project(self, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``x`` brought into the safe set: clipped to the stroke box, then scaled towards neutral."""
        out[:] = x
        if self.bounds is not None:
            np.clip(out, self.bounds[0], self.bounds[1], out=out)
        if self.G is not None:
            hv = float(np.abs(self.G @ out).max())
            if hv > self.hold_v:
                out *= self.hold_v / hv
        return out

    # ------------------------------------------------------------------ step
    def kernel_state(self) -> tuple:
        """The state arrays in :func:`motioncue.control._kernels.shaper_step`'s order (updated in place)."""
        if self._work is None:
            self._work = np.zeros((4, self.r.shape[0]))
        return (self.r, self.rd, self.rdd, self.w, self.wd, self.W, self.Wd, self.Wdd, self.g, self.g_from,
                self.last_in, self.istate, self._work)

    def kernel_args(self) -> tuple:
        """The limits in :func:`motioncue.control._kernels.shaper_step`'s order."""
        z6 = np.zeros((6, 6))
        lo, hi = self.bounds if self.bounds is not None else (0.0, 0.0)
        return (self.vmax, self.amax, self.dt, self.Macc is not None, self.Macc if self.Macc is not None else z6,
                self.vbudget, self.bounds is not None, lo, hi, self.G is not None, self.G if self.G is not None else z6,
                self.hold_v, self.interpolate, self.n_interval_max, self.guard_hold, self.S is not None,
                self.S if self.S is not None else z6)

    def step(self, target_m: np.ndarray) -> np.ndarray:
        """Advance one period towards ``target_m`` (m); returns the shaped reference (reused array)."""
        if self._kernel is None:
            from motioncue.control._kernels import shaper_step

            self._kernel = (shaper_step, self.kernel_state(), self.kernel_args())
        k, st, args = self._kernel
        k(*st, np.ascontiguousarray(target_m, float), *args)
        return self.r
