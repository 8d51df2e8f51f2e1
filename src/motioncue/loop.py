"""The 1 kHz platform loop in one object: shaper -> observer -> controller -> plant.

:class:`ControlLoop` is what the controller node and the in-process pipeline
run: ``u = step(target_lengths_m)`` per control period. The plant is optional
(hardware supplies measurements instead: ``step(target, y_measured)``).
"""

from __future__ import annotations

import numpy as np

from .controller import Design, TrackingController
from .geometry import Platform
from .observer import KalmanObserver
from .plant import SimulatedPlant
from .shaping import ReferenceShaper


def make_shaper(platform: Platform, dt_s: float, origin_m: np.ndarray, max_speed_mps: float | None = None,
                max_accel_mps2: float | None = None) -> ReferenceShaper:
    """The platform's reference shaper, in coordinates relative to ``origin_m`` (neutral lengths or zeros)."""
    lo, hi = platform.stroke_bounds(with_margin=True)
    origin = np.asarray(origin_m, float)
    return ReferenceShaper(max_speed_mps or platform.leg_max_speed_mps, max_accel_mps2 or platform.leg_max_accel_mps2,
                           dt_s, np.zeros(6), accel_voltage_map=platform.accel_voltage_map,
                           accel_voltage_v=platform.accel_voltage_v,
                           guaranteed_accel_mps2=platform.guaranteed_accel_mps2 or None,
                           bounds_m=(lo - float(origin.min()), hi - float(origin.max())),
                           hold_gain=platform.hold_gain, hold_voltage_v=platform.hold_voltage_limit_v)


class ControlLoop:
    def __init__(self, d: Design, platform: Platform, *, use_observer: bool | None = None,
                 shaping: bool | None = None, sensor_noise_m: float | None = None, simulate_plant: bool = True):
        cfg = d.config
        self.d = d
        self.pl = platform
        self.T = d.T
        self.neutral = platform.neutral_lengths_m.copy()
        self.ctrl = TrackingController(d)
        use_observer = cfg.observer.enabled if use_observer is None else use_observer
        self.shaping = cfg.reference_shaping.enabled if shaping is None else shaping
        sp = cfg.reference_shaping
        self.shaper = make_shaper(platform, d.T, self.neutral, sp.max_speed_mps, sp.max_accel_mps2)
        self.observer = (KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, cfg.observer.measurement_noise_m,
                                        cfg.observer.process_noise_accel_mps2, cfg.observer.mode)
                         if use_observer else None)
        noise = cfg.plant.sensor_noise_m if sensor_noise_m is None else sensor_noise_m
        self.plant = (SimulatedPlant(d.Phi, d.Gam, d.model.H, d.model.E, self.neutral, noise, cfg.plant.seed)
                      if simulate_plant else None)
        self.u = np.zeros(d.model.m)
        self.r = np.zeros(6)
        self._target_dev = np.zeros(6)
        self.k = 0

    def reset(self, lengths_m: np.ndarray | None = None) -> None:
        """Start at rest with the given true leg lengths (default: parked)."""
        L = self.pl.parked_lengths_m if lengths_m is None else np.asarray(lengths_m, float)
        x0 = np.zeros(self.d.n)
        x0[1::2] = np.linalg.solve(self.d.model.E[:, 1::2], L - self.neutral)
        if self.plant is not None:
            self.plant.reset(x0)
        if self.observer is not None:
            self.observer.reset(x0)
        # bumpless start: integrator holds the static voltage of the initial pose
        u_hold = -np.linalg.pinv(self.d.model.B) @ (self.d.model.A @ x0)
        if self.ctrl.feedforward and self.shaping:
            self.ctrl.reset()             # the feedforward supplies the hold voltage; z starts at 0
        else:
            self.ctrl.reset(x0, u_hold)   # K1 x0 + K2 z = u_hold
        self.u[:] = 0.0
        self.shaper.reset(L - self.neutral)
        self.r[:] = L - self.neutral
        self.k = 0

    @property
    def measured_lengths_m(self) -> np.ndarray:
        return self.neutral + (self.plant.y if self.plant is not None else 0.0)

    def state_estimate(self, y_dev: np.ndarray) -> np.ndarray:
        if self.observer is not None:
            return self.observer.step(y_dev, self.u)
        return self.plant.x  # full-state feedback (the paper's simulation)

    def step(self, target_lengths_m: np.ndarray, y_measured_m: np.ndarray | None = None) -> np.ndarray:
        """One control period: returns the voltages applied over it."""
        np.subtract(target_lengths_m, self.neutral, out=self._target_dev)
        if self.shaping:
            r = self.shaper.step(self._target_dev)
            rd, rdd = self.shaper.rd, self.shaper.rdd
        else:
            r, rd, rdd = self._target_dev, None, None
        self.r[:] = r
        if y_measured_m is not None:
            y = np.asarray(y_measured_m, float) - self.neutral
        else:
            y = self.plant.measure()
        xh = self.state_estimate(y)
        u = self.ctrl.step(self.r, xh, rd, rdd)
        self.u[:] = u
        if self.plant is not None:
            self.plant.step(self.u)
        self.k += 1
        return self.u
