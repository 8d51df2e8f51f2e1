"""The simulated platform: a linear model stepped exactly (ZOH) at the control rate.

It stands in for hardware: ``y = step(u_v)`` applies the voltages for one period
and returns the measured leg-length deviations (with optional Gaussian sensor
noise). ``leg_lengths_m`` gives the true lengths (neutral + deviation).

By default the plant IS the design model. :class:`PlantError` makes it differ from the
model the controller was designed on (input gain, stiffness, a constant voltage bias on
the motors), to test what eq. (10) promises: zero steady-state error on a real platform,
which never equals its model (issue 12).

The nonlinear plant (``plant: nonlinear`` profiles) has the same interface and keeps ``x`` in the
linear model's coordinates ([q1', q1, ...]: the legs' rates and length deviations), so that E x
are the true leg-length deviations either way:

- :class:`SimulatedPlant`: x+ = Phi x + Gam u + c; a model with an operating-point input u0
  (x' = A x + B (u - u0)) has c = -Gam u0 (plus any PlantError bias).
- :class:`NonlinearPlant`: the payload's rigid-body dynamics on six ball-screw legs with the
  legs' actual directions, saturation and end stops (:mod:`motioncue.stewart.physics`,
  compiled in :mod:`motioncue.stewart._plant_kernels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from motioncue.control.model import COORD_STATES, RATE_STATES, LinearModel
from motioncue.errors import MotioncueError
from motioncue.lti import zoh


def _measure(plant) -> np.ndarray:
    """``plant.y`` <- H x plus the sensor noise (either plant: the same sensors)."""
    np.dot(plant.H, plant.x, out=plant.y)
    if plant.noise > 0:
        plant.y += plant.rng.normal(0.0, plant.noise, plant.y.shape)
    return plant.y


@dataclass(frozen=True)
class PlantError:
    """How the simulated plant differs from the design model.

    Parameters
    ----------
    b_scale : float
        Factor on the whole input matrix B (motor gain; 1 = nominal).
    stiffness_scale : float
        Factor on A's acceleration rows (the stiffness and damping the motors fight; 1 = nominal).
    bias_v : (6,) tuple of float
        Constant voltage added to each motor's command by the plant (V), e.g. a drive offset.
    """

    b_scale: float = 1.0
    stiffness_scale: float = 1.0
    bias_v: tuple[float, ...] = field(default=(0.0,) * 6)

    KEYS = ("b_scale", "stiffness_scale", "bias_v") + tuple(f"bias_v_leg{i}" for i in range(1, 7))

    @property
    def nominal(self) -> bool:
        """True when the plant equals the model."""
        return self.b_scale == 1.0 and self.stiffness_scale == 1.0 and not any(self.bias_v)

    @classmethod
    def parse(cls, items: list[str] | tuple[str, ...]) -> "PlantError":
        """From ``KEY=VALUE`` strings (keys :attr:`KEYS`; ``bias_v`` adds to every leg, ``bias_v_legN`` to leg N).

        Raises
        ------
        MotioncueError
            An unknown key, a missing ``=``, a value that is not a finite number, or a scale <= 0.
        """
        b, k = 1.0, 1.0
        bias = np.zeros(6)
        for it in items:
            key, sep, val = str(it).partition("=")
            key = key.strip()
            if not sep:
                raise MotioncueError(f"--plant-error {it!r}: expected KEY=VALUE (keys: {', '.join(cls.KEYS)})")
            if key not in cls.KEYS:
                raise MotioncueError(f"--plant-error: unknown key {key!r} (keys: {', '.join(cls.KEYS)})")
            try:
                x = float(val)
            except ValueError:
                raise MotioncueError(f"--plant-error {key}: not a number: {val!r}") from None
            if not math.isfinite(x):
                raise MotioncueError(f"--plant-error {key}: must be finite, got {val!r}")
            if key in ("b_scale", "stiffness_scale") and x <= 0:
                raise MotioncueError(f"--plant-error {key}: must be > 0, got {x:g}")
            if key == "b_scale":
                b = x
            elif key == "stiffness_scale":
                k = x
            elif key == "bias_v":
                bias += x
            else:
                bias[int(key[-1]) - 1] += x
        return cls(b, k, tuple(float(v) for v in bias))

    def as_dict(self) -> dict:
        """JSON-ready: ``{"b_scale", "stiffness_scale", "bias_v"}``."""
        return {"b_scale": self.b_scale, "stiffness_scale": self.stiffness_scale, "bias_v": list(self.bias_v)}

    def apply(self, model: LinearModel) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the plant (SI): ``A`` with its acceleration rows scaled, ``B`` scaled."""
        A = model.A.copy()
        A[RATE_STATES] *= self.stiffness_scale
        return A, model.B * self.b_scale


class SimulatedPlant:
    """The plant ``x+ = Phi x + Gam u + c``, ``y = H x`` (+ noise), in SI.

    Parameters
    ----------
    Phi, Gam : arrays
        ZOH model of the plant at the control period.
    H, E : arrays
        Measured and tracked (leg-length) output matrices.
    neutral_lengths_m : (6,) array
        Leg lengths at the operating point (m).
    sensor_noise_m : float
        1-sigma Gaussian noise on the measured lengths (m).
    seed : int
        Noise seed.
    offset : (n,) array, optional
        ``c``: the state increment per period of a constant disturbance (``Gam @ bias_v``).
    """

    kind = "linear"

    def __init__(self, Phi: np.ndarray, Gam: np.ndarray, H: np.ndarray, E: np.ndarray, neutral_lengths_m: np.ndarray,
                 sensor_noise_m: float = 0.0, seed: int = 0, offset: np.ndarray | None = None):
        self.Phi, self.Gam, self.H, self.E = Phi, Gam, H, E
        self.neutral = np.asarray(neutral_lengths_m, float).copy()
        self.noise = float(sensor_noise_m)
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.x = np.zeros(Phi.shape[0])
        self._xn = np.zeros_like(self.x)
        self.y = np.zeros(H.shape[0])
        self.offset = np.zeros(Phi.shape[0]) if offset is None else np.ascontiguousarray(offset, float)
        self._stops = None

    def set_end_stops(self, shortest_m: float, longest_m: float) -> None:
        """Give the legs mechanical end stops at ``shortest_m`` / ``longest_m`` (m, joint to joint).

        The linear model knows no stroke: the paper's model is open-loop unstable (eigenvalues up
        to +1.31 1/s), so at 0 V (a measurement loss) its legs left the stroke within seconds and
        every later measurement was implausible, the service stuck at 0 V for good (found in the
        zenoh suite under load). A real leg stops at its end: a leg that a step takes past one is
        put on it with its outward speed zeroed (an inelastic stop), in the model's coordinates
        (q = P^-1 (L - L_neutral)). The plant stage, which stands in for hardware, has them; an
        in-process flight's plant does not, so that any command past the stroke shows as a limit
        violation instead of being absorbed.
        """
        P = self.E[:, COORD_STATES]
        self._stops = (float(shortest_m), float(longest_m), P, np.linalg.inv(P))

    def _end_stops(self) -> None:
        lo, hi, P, Pinv = self._stops
        L = self.neutral + P @ self.x[COORD_STATES]
        out_lo, out_hi = L < lo, L > hi
        if not (out_lo.any() or out_hi.any()):
            return
        Ld = P @ self.x[RATE_STATES]
        Ld[(out_lo & (Ld < 0)) | (out_hi & (Ld > 0))] = 0.0
        self.x[COORD_STATES] = Pinv @ (np.clip(L, lo, hi) - self.neutral)
        self.x[RATE_STATES] = Pinv @ Ld

    @classmethod
    def for_model(cls, model: LinearModel, T: float, neutral_lengths_m: np.ndarray, error: PlantError | None = None,
                  sensor_noise_m: float = 0.0, seed: int = 0) -> "SimulatedPlant":
        """The plant of ``model`` at period ``T`` (s), optionally differing from it by ``error``."""
        if error is None or error.nominal:
            Phi, Gam = zoh(model.A, model.B, T)
            off = None
        else:
            A, B = error.apply(model)
            Phi, Gam = zoh(A, B, T)
            off = Gam @ np.asarray(error.bias_v, float)
        if model.u0_v is not None:           # x' = A x + B (u - u0): a constant -Gam u0 per period
            off = (0.0 if off is None else off) - Gam @ np.asarray(model.u0_v, float)
        return cls(Phi, Gam, model.H, model.E, neutral_lengths_m, sensor_noise_m, seed, off)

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
        return _measure(self)

    def step(self, u_v: np.ndarray) -> np.ndarray:
        """Apply ``u_v`` (V) for one period; returns the new measured deviations (m)."""
        np.dot(self.Phi, self.x, out=self._xn)
        self._xn += self.Gam @ u_v
        self._xn += self.offset
        self.x, self._xn = self._xn, self.x
        if self._stops is not None:
            self._end_stops()
        return self.measure()

    @property
    def leg_lengths_m(self) -> np.ndarray:
        """True leg lengths (m, joint to joint)."""
        return self.neutral + self.E @ self.x

    @property
    def leg_rates_mps(self) -> np.ndarray:
        """True leg speeds (m/s)."""
        return self.E[:, COORD_STATES] @ self.x[RATE_STATES]


class NonlinearPlant:
    """The nonlinear platform (``plant: nonlinear``), stepped by RK4 with the voltages held over each period.

    Parameters
    ----------
    physical : motioncue.stewart.physics.PhysicalPlatform
        Geometry, composite body, drive, end stops and voltage limit.
    H, E : arrays
        Measured and tracked output matrices of the linear model built from ``physical``
        (identity on the length coordinates).
    neutral_lengths_m : (6,) array
        Leg lengths at the neutral pose (m): the origin of the measurements.
    dt_s : float
        The control period (s).
    sensor_noise_m, seed : leg-sensor noise (1-sigma, m) and its seed.
    """

    kind = "nonlinear"

    def __init__(self, physical, H: np.ndarray, E: np.ndarray, neutral_lengths_m: np.ndarray, dt_s: float,
                 sensor_noise_m: float = 0.0, seed: int = 0):
        from motioncue.stewart import _plant_kernels as pk
        from motioncue.stewart import physics as ph
        from motioncue.stewart.kinematics import Joints

        if not np.allclose(E[:, COORD_STATES], np.eye(6)) or np.any(E[:, RATE_STATES]):
            raise ValueError("the nonlinear plant needs a model whose coordinates are the leg lengths (P = I)")
        self.pp = physical
        self._ph, self._pk = ph, pk
        self.H, self.E = H, E
        self.neutral = np.asarray(neutral_lengths_m, float).copy()
        self.dt = float(dt_s)
        self.nsub = int(physical.substeps)
        F, Mj, cM, IM, scal, _ = physical.kernel_params()
        self.params = (F, Mj, cM, IM, scal, np.ascontiguousarray(self.neutral))
        self.work = pk.make_work()
        self.joints = Joints(physical.base_joints_m, physical.platform_joints_m)
        self.noise = float(sensor_noise_m)
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.s = ph.state_from_pose(physical.neutral_abs)
        self.x = np.zeros(12)
        self._xn = np.zeros(12)              # unused (the fused kernels' argument layout)
        self.Phi = np.zeros((12, 12))        # ditto
        self.Gam = np.zeros((12, 6))
        self.offset = np.zeros(12)
        self.y = np.zeros(H.shape[0])
        self._refresh()

    def _refresh(self) -> None:
        pk = self._pk
        w = self.work
        pk.nl_legs(self.s, self.params[0], self.params[1], w[0], w[1], w[2], w[3], w[7])
        self.x[RATE_STATES] = w[3]
        self.x[COORD_STATES] = w[2] - self.neutral

    def reset(self, x0: np.ndarray | None = None) -> None:
        """At the lengths and rates of linear-model state x0 (default neutral at rest)."""
        x0 = np.zeros(12) if x0 is None else np.asarray(x0, float)
        L = self.neutral + x0[COORD_STATES]
        pose, _, _ = self.joints.forward(L, self.pp.neutral_abs)
        J = self._ph.twist_jacobian(self.pp.base_joints_m, self.pp.platform_joints_m, pose)
        self.s[:] = self._ph.state_from_pose(pose, np.linalg.solve(J, x0[RATE_STATES]))
        self._refresh()
        self.rng = np.random.default_rng(self.seed)

    def state_for_lengths(self, lengths_m: np.ndarray) -> np.ndarray:
        """The linear-model state (deviations from neutral, at rest) of the legs at ``lengths_m`` (m)."""
        x = np.zeros(12)
        x[COORD_STATES] = np.asarray(lengths_m, float) - self.neutral
        return x

    def measure(self) -> np.ndarray:
        """The leg sensors now: length deviations from neutral (m), with the sensor noise."""
        return _measure(self)

    def kernel_args(self) -> tuple:
        """(True, s, dt, substeps, F, Mj, cM, IM, scal, Ln, work): the fused kernels' nonlinear-plant bundle."""
        return (True, self.s, self.dt, self.nsub, *self.params, self.work)

    def step(self, u_v: np.ndarray) -> np.ndarray:
        """Hold the motor voltages ``u_v`` (V) over one period (RK4 substeps); the leg measurement after it (m)."""
        self._pk.nl_plant_step(self.s, self.x, self.y, self.H, np.ascontiguousarray(u_v, dtype=float), self.dt,
                               self.nsub, *self.params, self.work)
        if self.noise > 0:
            self.y += self.rng.normal(0.0, self.noise, self.y.shape)
        return self.y

    @property
    def leg_lengths_m(self) -> np.ndarray:
        """The true leg lengths (m, joint to joint)."""
        return self.neutral + self.x[COORD_STATES]

    @property
    def leg_rates_mps(self) -> np.ndarray:
        """The true leg extension rates (m/s)."""
        return self.x[RATE_STATES].copy()

    @property
    def pose_abs(self) -> np.ndarray:
        """The payload's true pose (m, rad), from the physical state."""
        return np.concatenate([self.s[:3], self._ph.euler_from_quat(self.s[3:7])])


def linear_plant_bundle() -> tuple:
    """The fused kernels' nonlinear-plant argument for a linear plant: (False, dummies of the right types)."""
    from motioncue.stewart import _plant_kernels as pk

    return (False, np.zeros(13), 1e-3, 1, np.zeros((6, 3)), np.zeros((6, 3)), np.zeros(3), np.zeros((3, 3)),
            np.zeros(10), np.zeros(6), pk.make_work())
