"""The 1 kHz platform loop in one object: shaper -> observer -> controller -> plant.

:class:`ControlLoop` is what the controller node and the in-process pipeline
run: ``u = step(target_lengths_m)`` per control period. The plant is optional
(hardware supplies measurements instead: ``step(target, y_measured)``).
"""

from __future__ import annotations

import numpy as np

from motioncue.control.controller import Design, TrackingController
from motioncue.control.model import COORD_STATES
from motioncue.stewart.geometry import Platform
from motioncue.control.observer import KalmanObserver
from motioncue.control.plant import NonlinearPlant, PlantError, SimulatedPlant, linear_plant_bundle
from motioncue.control.shaping import ReferenceShaper


def make_shaper(platform: Platform, dt_s: float, origin_m: np.ndarray, max_speed_mps: float | None = None,
                max_accel_mps2: float | None = None, *, jerk_time_s: float = 0.05, interpolate: bool = True,
                max_interval_s: float = 0.03, hold_guard: str = "references") -> ReferenceShaper:
    """The platform's reference shaper, in coordinates relative to ``origin_m`` (neutral lengths or zeros).

    Parameters
    ----------
    platform : Platform
        Speed/acceleration caps, stroke (with margin), hold gain and limit, acceleration-voltage map and budget.
    dt_s : float
        Control period (s).
    origin_m : (6,) array
        Leg lengths the references are deviations from (m).
    max_speed_mps, max_accel_mps2 : float, optional
        Override the platform's caps (m/s, m/s^2).
    jerk_time_s, interpolate, max_interval_s, hold_guard
        As :class:`~motioncue.control.shaping.ReferenceShaper`.
    """
    lo, hi = platform.stroke_bounds(with_margin=True)
    origin = np.asarray(origin_m, float)
    return ReferenceShaper(max_speed_mps or platform.leg_max_speed_mps, max_accel_mps2 or platform.leg_max_accel_mps2,
                           dt_s, np.zeros(6), accel_voltage_map=platform.accel_voltage_map,
                           accel_voltage_v=platform.accel_voltage_v,
                           bounds_m=(lo - float(origin.min()), hi - float(origin.max())),
                           hold_gain=platform.hold_gain, hold_voltage_v=platform.hold_voltage_limit_v,
                           jerk_time_s=jerk_time_s, interpolate=interpolate, max_interval_s=max_interval_s,
                           hold_guard=hold_guard, speed_voltage_map=platform.speed_voltage_map)


def periods_through(t_fdm_s, dt_fdm_s: float, T_s: float):
    """Control periods done by the end of the FDM period stamped ``t_fdm_s`` (cumulative, from t = 0).

    The one schedule from FDM samples to control periods: the in-process chain and the
    controller stage in lockstep run ``periods_through(t) - periods done`` periods on each
    sample's target. An array of stamps gives an int64 array (same half-to-even rounding).
    """
    if isinstance(t_fdm_s, np.ndarray):
        return np.rint((t_fdm_s + dt_fdm_s) / T_s).astype(np.int64)
    return int(round((t_fdm_s + dt_fdm_s) / T_s))


class ControlLoop:
    """Shaper, observer, controller and (optionally) the simulated plant, stepped once per period.

    Parameters
    ----------
    d : Design
        The controller design (and its config: observer, shaping, plant noise).
    platform : Platform
        Neutral/parked lengths and the shaper's limits.
    use_observer, shaping : bool, optional
        Override the config (None: as configured). Without the observer the controller
        uses the simulated plant's true state (the paper's simulation).
    sensor_noise_m : float, optional
        Override the simulated plant's sensor noise (m, 1-sigma).
    simulate_plant : bool
        False: hardware (or the plant stage) supplies the measurements to :meth:`step`.
    plant_error : PlantError, optional
        Make the simulated plant differ from the design model (issue 12).
    physical : motioncue.stewart.physics.PhysicalPlatform, optional
        With it the simulated plant is the nonlinear one (``plant: nonlinear`` profiles);
        without it, the linear model stepped exactly.
    """

    MAX_MEASUREMENT_AGE = 32     # periods: an older measurement corrects nothing

    def __init__(self, d: Design, platform: Platform, *, use_observer: bool | None = None,
                 shaping: bool | None = None, sensor_noise_m: float | None = None, simulate_plant: bool = True,
                 plant_error: PlantError | None = None, physical=None):
        cfg = d.config
        self.d = d
        self.pl = platform
        self.T = d.T
        self.neutral = platform.neutral_lengths_m.copy()
        self.ctrl = TrackingController(d)
        use_observer = cfg.observer.enabled if use_observer is None else use_observer
        self.shaping = cfg.reference_shaping.enabled if shaping is None else shaping
        sp = cfg.reference_shaping
        self.shaper = make_shaper(platform, d.T, self.neutral, sp.max_speed_mps, sp.max_accel_mps2,
                                  jerk_time_s=sp.jerk_time_s, interpolate=sp.interpolate_targets,
                                  max_interval_s=sp.max_target_interval_s, hold_guard=sp.hold_guard)
        self.observer = (KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, cfg.observer.measurement_noise_m,
                                        cfg.observer.process_noise_accel_mps2, cfg.observer.mode)
                         if use_observer else None)
        noise = cfg.plant.sensor_noise_m if sensor_noise_m is None else sensor_noise_m
        self.plant_error = plant_error
        self.plant = None
        if simulate_plant and physical is not None:
            if plant_error is not None and not plant_error.nominal:
                raise ValueError("plant_error applies to the linear plant; the nonlinear plant is its own physics")
            self.plant = NonlinearPlant(physical, d.model.H, d.model.E, self.neutral, d.T, noise, cfg.plant.seed)
        elif simulate_plant:
            self.plant = SimulatedPlant.for_model(d.model, d.T, self.neutral, plant_error, noise, cfg.plant.seed)
        self.u = np.zeros(d.model.m)
        # what the observer (and a linear plant) see: u, or u - u0 with an operating-point input
        self._u_obs = self.u if self.ctrl.u0 is None else self.ctrl.u_dev
        self.r = np.zeros(6)
        self._target_dev = np.zeros(6)
        self._y_last = np.zeros(6)
        self._y_pred = np.zeros(6)      # the observer's predicted leg deviations (late or missing measurements)
        # late measurements: the last MAX_MEASUREMENT_AGE + 1 predictions and the carried gains
        self._priors = self._L_late = None
        if self.observer is not None:
            n_x = self.observer.x.shape[0]
            self._priors = np.zeros((self.MAX_MEASUREMENT_AGE + 1, n_x))
            self._L_late = self.observer.delayed_gains(self.MAX_MEASUREMENT_AGE)
            self._inn_late, self._dx_late = np.zeros(6), np.zeros(n_x)
            self._ring_dx = np.zeros((self.MAX_MEASUREMENT_AGE + 1, n_x))
        self.k = 0
        self._setup_kernels()

    def _setup_kernels(self) -> None:
        from motioncue.control import _kernels as K

        self.K = K
        c = self.ctrl
        self._sh_state = self.shaper.kernel_state()
        self._sh_args = self.shaper.kernel_args()
        self._ctrl_args = (c.feedforward,) + c.kernel_args(K)
        self._xr = np.zeros(self.d.n)
        self._qv = np.zeros(6)
        self._t6 = np.zeros(6)
        self._zeros6 = np.zeros(6)
        self._u0_args = (c.u0 is not None, c.u0 if c.u0 is not None else np.zeros(self.d.model.m), self._u_obs)
        self._fast_obs = self.observer is not None and self.observer.mode == "steady_state"

    def reset(self, lengths_m: np.ndarray | None = None, keep_plant: bool = False) -> None:
        """Start at rest with the given true leg lengths (default: parked); ``keep_plant``: the estimator,
        controller and shaper only, the simulated plant moves on as it is (a restart on measured legs)."""
        L = self.pl.parked_lengths_m if lengths_m is None else np.asarray(lengths_m, float)
        x0 = np.zeros(self.d.n)
        x0[COORD_STATES] = np.linalg.solve(self.d.model.P, L - self.neutral)
        if self.plant is not None and not keep_plant:
            self.plant.reset(x0)
            self.plant.measure()
        if self.observer is not None:
            self.observer.reset(x0)
        # bumpless start: integrator holds the static voltage of the initial pose
        u_hold = -np.linalg.pinv(self.d.model.B) @ (self.d.model.A @ x0)
        if self.ctrl.feedforward and self.shaping:
            self.ctrl.reset()             # the feedforward supplies the hold voltage; z starts at 0
        else:
            self.ctrl.reset(x0, u_hold)   # K1 x0 + K2 z = u_hold
        self.u[:] = 0.0 if self.ctrl.u0 is None else self.ctrl.u0
        self.shaper.reset(L - self.neutral)
        self.r[:] = L - self.neutral
        self.k = 0

    @property
    def measured_lengths_m(self) -> np.ndarray:
        """The latest measured leg lengths (m, joint to joint)."""
        return self.neutral + (self.plant.y if self.plant is not None else self._y_last)

    @property
    def fusable(self) -> bool:
        """Can whole runs of periods go through one compiled call (control._kernels.run_periods / flight._fused.control_chunk)?

        Yes with shaping, the steady-state observer and a simulated noise-free plant.
        """
        p = self.plant
        return self.shaping and self._fast_obs and p is not None and p.noise == 0.0

    def fused_args(self) -> tuple:
        """The loop's state and matrices in the order control._kernels.run_periods / flight._fused.control_chunk take them."""
        o, c, p = self.observer, self.ctrl, self.plant
        return (self.neutral, self._sh_state, self._sh_args,
                (o.x, o._xp, o._innov), (o.Phi, o.Gam, o.H, o.L), (c.u, c.u_raw, c.z), self._ctrl_args,
                (self._xr, self._qv, self._t6), (p.x, p._xn, p.y), (p.Phi, p.Gam, p.H, p.offset), self.u, self.r, p.E,
                self._u0_args, self._nl_bundle())

    def _nl_bundle(self) -> tuple:
        if getattr(self, "_nl", None) is None:
            p = self.plant
            self._nl = p.kernel_args() if p is not None and p.kind == "nonlinear" else linear_plant_bundle()
        return self._nl

    def after_fused(self, n: int, saturated: bool) -> None:
        """Bookkeeping after ``n`` periods ran in a compiled call."""
        self.ctrl.saturated = bool(saturated)
        self._y_last = self.plant.y
        self.k += n

    def run_periods(self, target_lengths_m: np.ndarray, n: int, r_log: np.ndarray, u_log: np.ndarray,
                    l_log: np.ndarray, j0: int, m_log: np.ndarray | None = None) -> None:
        """``n`` periods on one target, logging rows j0.. of r_log/u_log/l_log (lengths, volts, plant lengths).

        One compiled call when the configuration allows it (:attr:`fusable`); otherwise
        ``step`` n times. Both give the same numbers. ``m_log`` (optional) receives the
        measured lengths after each period (the plant's, with its sensor noise); the fused
        path is noise-free, so there they equal the plant lengths.
        """
        if not self.fusable:
            p = self.plant
            for k in range(n):
                self.step(target_lengths_m)
                r_log[j0 + k] = self.r + self.neutral
                u_log[j0 + k] = self.u
                l_log[j0 + k] = p.leg_lengths_m
                if m_log is not None:
                    m_log[j0 + k] = self.measured_lengths_m
            return
        np.subtract(target_lengths_m, self.neutral, out=self._target_dev)
        a = self.fused_args()
        sat = self.K.run_periods(n, self._target_dev, a, r_log, u_log, l_log, j0)
        self.after_fused(n, sat)
        if m_log is not None:
            m_log[j0:j0 + n] = l_log[j0:j0 + n]

    def _step_compiled(self, target_lengths_m: np.ndarray, y_measured_m: np.ndarray | None,
                       age: int | None = 0) -> np.ndarray:
        K = self.K
        np.subtract(target_lengths_m, self.neutral, out=self._target_dev)
        sh = self.shaper
        if self.shaping:
            K.shaper_step(*self._sh_state, self._target_dev, *self._sh_args)
            self.r[:] = sh.r
            rd, rdd, ff = sh.rd, sh.rdd, True
        else:
            self.r[:] = self._target_dev
            rd, rdd, ff = self._zeros6, self._zeros6, False
        if y_measured_m is not None:
            y = self._y_last
            np.subtract(y_measured_m, self.neutral, out=y)
        elif self.plant is not None:
            y = self.plant.y
            self._y_last = y
        else:
            y = self._y_last              # none new (age None): only predicted
        if self.observer is not None:
            if age != 0:
                xh = self.state_estimate(y, age)
                y = self._y_pred
                np.dot(self.observer.H, xh, out=y)
            elif self._fast_obs:
                o = self.observer
                K.observer_step(o.x, o._xp, o._innov, o.Phi, o.Gam, o.H, o.L, y, self._u_obs)
                xh = o.x
                self._remember_prior()
            else:
                xh = self.state_estimate(y, 0)
        else:
            xh = self.plant.x
        c = self.ctrl
        a = self._ctrl_args
        c.saturated = K.controller_step(c.u, c.u_raw, c.z, xh, self.r, rd, rdd, y, a[0] and ff, *a[1:], self._xr,
                                        self._qv, self._t6, *self._u0_args)
        self.u[:] = c.u
        p = self.plant
        if p is not None:
            if p.kind == "nonlinear":
                p.step(self.u)
            else:
                K.plant_step(p.x, p._xn, p.y, p.Phi, p.Gam, p.H, p.offset, self.u)
                if p.noise > 0:
                    p.y += p.rng.normal(0.0, p.noise, p.y.shape)
        self.k += 1
        return self.u

    def state_estimate(self, y_dev: np.ndarray, age: int | None = 0) -> np.ndarray:
        """The state estimate for measured deviations ``y_dev`` (m): the observer's, or the plant's true state without one.

        ``age``: how many periods older ``y_dev`` is than the measurement after the last period's
        voltages (0: it is that one; None: no new measurement this period).
        """
        if self.observer is None:
            return self.plant.x  # full-state feedback (the paper's simulation)
        o = self.observer
        if age == 0:
            xh = o.step(y_dev, self._u_obs)
            self._remember_prior()
        else:
            xh = o.predict(self._u_obs)
            if age is not None:
                self._correct_delayed(y_dev, age)
            # this period's state given every measurement so far (all of them of earlier periods)
            self._remember_prior(o.x)
        return xh

    def _remember_prior(self, x: np.ndarray | None = None) -> None:
        """Keep this period's prior: the estimate of this period's state from the measurements of
        earlier periods (what its measurement, arriving late, is compared with); default the
        observer's prediction."""
        if self._priors is not None:
            self._priors[self.k % len(self._priors)] = self.observer._xp if x is None else x

    def _correct_delayed(self, y_dev: np.ndarray, age: int) -> None:
        """Correct the estimate with a measurement ``age`` (>= 1) periods late: its innovation
        against the prior kept for its period, through the gain carried to now (Phi^age L).

        The priors kept for the periods since (whose measurements are still to come) get the same
        correction carried to each of them (Phi^b L, b periods later), so that each later
        measurement is compared with a prior that knows this one: the result is the on-time
        filter's, delayed. Without that, a steady delay of d periods counted every error d times
        over, and the loop went unstable from d = 4 on the full-size platform (the bang-bang
        +-320 V seen in real time when the plant stage fell behind).
        """
        if self._priors is None or age > self.MAX_MEASUREMENT_AGE or age > self.k or self.observer.mode == "filterpy":
            return
        o = self.observer
        n = len(self._priors)
        j = self.k - age                      # the measured period
        prior = self._priors[j % n]
        inn = self._inn_late
        np.dot(o.H, prior, out=inn)
        np.subtract(y_dev, inn, out=inn)
        np.dot(self._L_late[age], inn, out=self._dx_late)
        o.x += self._dx_late
        if age > 1:
            dx = self._ring_dx[:age - 1]
            np.dot(self._L_late[1:age], inn, out=dx)      # periods j+1 .. k-1
            a0 = (j + 1) % n
            first = min(age - 1, n - a0)
            self._priors[a0:a0 + first] += dx[:first]
            if first < age - 1:
                self._priors[:age - 1 - first] += dx[first:]

    def step(self, target_lengths_m: np.ndarray, y_measured_m: np.ndarray | None = None,
             age: int | None = 0) -> np.ndarray:
        """One control period: returns the voltages applied over it.

        ``age`` (real time): how many periods older ``y_measured_m`` is than the measurement
        after the last period's voltages (0: it answers them; None: no new measurement arrived).
        A late measurement corrects the estimate through the prediction made for its own
        period (:meth:`_correct_delayed`), none leaves the observer predicting; in both cases
        the integral acts on the estimate's leg lengths. Correcting with a measurement one
        period old as if it were new reads, on a leg at 0.15 m/s, a 0.15 mm error as a velocity
        error of 0.15 m/s (the voltage jumps that real time showed on the full-size platform).
        """
        return self._step_compiled(target_lengths_m, y_measured_m, age)
