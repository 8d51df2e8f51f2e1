"""The eigenstructure tracking controller: design (eqs. 8-26) and the 1 kHz run-time loop.

Design: :func:`design` builds the augmented plant, checks eq. (17), places the
requested eigenvalues with the configured eigenvector strategy, either in
continuous time or on the ZOH-discretised augmented plant with z = exp(lambda T),
and returns a :class:`Design` with both gains and a report.

Run time: :class:`TrackingController` is the transport-free step object:
``u = step(r_m, x_hat, ..., y_m)`` with the integral of eq. (11) on the MEASURED tracked
outputs (``z+ = z + T (r - y)``; the estimate only for outputs that are not measured),
voltage saturation and anti-windup. References are leg-length deviations from the
operating point (metres); states are in SI.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from motioncue.control import eigenstructure as es
from motioncue.lti import zoh
from motioncue.config import Strict, config_dir, load
from motioncue.errors import ConfigError, DesignError
from motioncue.control.sequencer import SafetyConfig
from motioncue.control.model import COORD_STATES, RATE_STATES, LinearModel, load_model


class AntiWindup(Strict):
    """controller.yaml ``anti_windup:``.

    Parameters
    ----------
    method : str
        none, clamp, backcalc, or direction_backcalc (direction-preserving desaturation
        u * min(1, Vmax / max|u_i|) plus back-calculation of the integrators).
    tracking_time_s : float
        Time constant of the back-calculation.
    """
    method: Literal["none", "clamp", "backcalc", "direction_backcalc"] = "direction_backcalc"
    tracking_time_s: float = Field(0.05, gt=0)


class Shaping(Strict):
    """controller.yaml ``reference_shaping:``: the leg references' speed and acceleration limits.

    Parameters
    ----------
    enabled : bool
        Shape the leg references (true) or hand the targets to the loop unshaped (false).
    max_speed_mps, max_accel_mps2 : float, optional
        Leg speed (m/s) and acceleration (m/s^2) caps; null takes the platform's.
    jerk_time_s : float
        Moving-average length of the jerk filter (s): acceleration ramps take this long.
    interpolate_targets : bool
        Join targets that arrive every few periods (the FDM rate) by ramps instead of steps.
    max_target_interval_s : float
        Longest gap between target samples still taken as the sampling interval (s).
    hold_guard : "references" or "targets"
        Keep the references themselves inside the hold-voltage set (default), or only the
        targets (a chasing reference may then pass the set's edge by its braking distance).
    """

    enabled: bool = True
    max_speed_mps: float | None = Field(None, gt=0)
    max_accel_mps2: float | None = Field(None, gt=0)
    jerk_time_s: float = Field(0.05, ge=0, le=1.0)
    interpolate_targets: bool = True
    max_target_interval_s: float = Field(0.03, gt=0, le=1.0)
    hold_guard: Literal["references", "targets"] = "references"


class ObserverCfg(Strict):
    """controller.yaml ``observer:``: the state estimator of the loop.

    Parameters
    ----------
    enabled : bool
        Estimate the state with the observer (true) or differentiate measurements (false).
    measurement_noise_m : float
        1-sigma noise of the leg-length sensors.
    process_noise_accel_mps2 : float
        1-sigma of the unmodelled leg acceleration.
    mode : str
        steady_state (fixed Kalman gain) or filterpy (the time-varying filter).
    """
    enabled: bool = True
    measurement_noise_m: float = Field(1e-4, gt=0)
    process_noise_accel_mps2: float = Field(0.01, gt=0)
    mode: Literal["steady_state", "filterpy"] = "steady_state"


class PlantCfg(Strict):
    """controller.yaml ``plant:``: the simulated platform.

    Parameters
    ----------
    sensor_noise_m : float
        1-sigma noise added to the simulated leg measurements.
    seed : int
        Seed of that noise.
    """
    sensor_noise_m: float = Field(0.0, ge=0)
    seed: int = 0


class ControllerConfig(Strict):
    """``config/controller.yaml``: the eigenstructure tracking controller and its run-time companions.

    Parameters
    ----------
    model : str or None
        The linear-model YAML, relative to this file's folder or absolute; null: the platform
        profile builds the model from its physical description (motioncue.rig).
    sample_rate_hz : float
        Control rate of the loop.
    design : str
        discrete (design on the ZOH-discretised plant) or continuous (reuse the
        continuous-time gain at the sample rate).
    eigenvector_strategy : str
        decoupled, desired or robust eigenvector choice.
    poles_per_output_rad_s : list of float or None
        The same closed-loop poles (rad/s, < 0) for every tracked output.
    eigenvalues_rad_s : list of [re, im] or None
        Every closed-loop eigenvalue (rad/s) instead of poles_per_output_rad_s.
    output_of : list of int or None
        The tracked output each eigenvalue belongs to.
    desired_eigenvectors : list of lists or None
        Desired eigenvectors for the desired strategy.
    voltage_limit_v : float
        Largest motor voltage ever commanded.
    feedforward : bool
        Model-inverse feedforward of the shaped reference (false: the paper's pure state
        feedback with integral action).
    realtime : mapping
        OS scheduling of the 1 kHz loop thread (the realtime.* keys).
    """
    model: str | None = "platform_model.yaml"
    sample_rate_hz: float = Field(1000.0, gt=0, le=100000)
    design: Literal["discrete", "continuous"] = "discrete"
    eigenvector_strategy: Literal["decoupled", "desired", "robust"] = "decoupled"
    poles_per_output_rad_s: list[float] | None = None
    eigenvalues_rad_s: list[tuple[float, float]] | None = None  # [re, im] pairs
    output_of: list[int] | None = None
    desired_eigenvectors: list[list[float]] | None = None
    voltage_limit_v: float = Field(12.0, gt=0)
    # Model-inverse feedforward of the shaped reference (2-DOF: the paper's eigenstructure
    # feedback acts on the deviation from the reference trajectory). false = the paper's
    # pure state feedback + integral structure.
    feedforward: bool = True
    anti_windup: AntiWindup = AntiWindup()
    reference_shaping: Shaping = Shaping()
    observer: ObserverCfg = ObserverCfg()
    plant: PlantCfg = PlantCfg()
    # OS scheduling of the service's 1 kHz loop: validated by the service (motioncue.rig.realtime_config),
    # not by the control design
    realtime: dict = Field(default_factory=dict)
    # the controller stage's safety policy (control.safety): watchdogs, fades, park
    safety: SafetyConfig = SafetyConfig()

    @field_validator("poles_per_output_rad_s")
    @classmethod
    def _stable(cls, v):
        if v is not None:
            if not v:
                raise ValueError("must list at least one pole")
            if any(p >= 0 for p in v):
                raise ValueError(f"poles must be < 0 (stable), got {v}")
        return v


def default_controller_path() -> Path:
    """The shipped config/controller.yaml."""
    return config_dir() / "controller.yaml"


def load_controller_config(path: str | Path | None = None) -> tuple[ControllerConfig, Path]:
    """Load and validate a controller YAML (default: the shipped one): (config, its path)."""
    p = Path(path) if path is not None else default_controller_path()
    return load(ControllerConfig, p, prefix="controller"), p


def requested_eigenvalues(cfg: ControllerConfig, q: int, n_aug: int, src: str = "") -> tuple[np.ndarray, list[int] | None]:
    """Continuous eigenvalues and their tracked outputs from the config."""
    if cfg.poles_per_output_rad_s is not None and cfg.eigenvalues_rad_s is not None:
        raise ConfigError(f"controller: give either poles_per_output_rad_s or eigenvalues_rad_s, not both ({src})")
    if cfg.poles_per_output_rad_s is not None:
        per = cfg.poles_per_output_rad_s
        if len(per) * q != n_aug:
            raise ConfigError(f"controller.poles_per_output_rad_s: {len(per)} poles x {q} outputs = {len(per) * q}, "
                              f"but the augmented plant has {n_aug} states ({src})")
        lams = np.array([p for _ in range(q) for p in per], dtype=complex)
        outs = [k for k in range(q) for _ in per]
        return lams, outs
    if cfg.eigenvalues_rad_s is None:
        raise ConfigError(f"controller: poles_per_output_rad_s or eigenvalues_rad_s is required ({src})")
    lams = np.array([complex(re, im) for re, im in cfg.eigenvalues_rad_s])
    return lams, cfg.output_of


@dataclass
class Design:
    """A controller design for one model, in SI (u in V, x in m and m/s, z in m s)."""

    model: LinearModel
    config: ControllerConfig
    T: float
    Phi: np.ndarray
    Gam: np.ndarray
    K_continuous: np.ndarray
    K_discrete: np.ndarray
    eig_requested: np.ndarray       # continuous (rad/s)
    eig_achieved: np.ndarray        # continuous equivalent of the running loop (rad/s)
    assignment: es.Assignment
    rank17: int
    source: str = ""                # the controller YAML it came from

    @property
    def K(self) -> np.ndarray:
        """The gain that runs at the sample rate."""
        return self.K_discrete if self.config.design == "discrete" else self.K_continuous

    @property
    def n(self) -> int:
        """Number of plant states."""
        return self.model.n

    @property
    def q(self) -> int:
        """Number of tracked outputs (legs)."""
        return self.model.E.shape[0]

    def discrete_closed_loop(self) -> tuple[np.ndarray, np.ndarray]:
        """(Acl, Bref) of the running discrete loop on the ZOH plant, state [x; z]."""
        Ad, Bd, Br = es.augment_discrete(self.Phi, self.Gam, self.model.E, self.T)
        return Ad + Bd @ self.K, Br

    def step_response(self, leg: int, amplitude_m: float = 1e-3, duration_s: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
        """Linear unsaturated response to a reference step on one tracked output: (w (N, q), u (N, m))."""
        Acl, Br = self.discrete_closed_loop()
        N = int(round(duration_s / self.T))
        r = np.zeros(self.q)
        r[leg] = amplitude_m
        xa = np.zeros(Acl.shape[0])
        W = np.empty((N, self.q))
        U = np.empty((N, self.model.m))
        E = self.model.E
        K = self.K
        bref = Br @ r
        for k in range(N):
            U[k] = K @ xa
            xa = Acl @ xa + bref
            W[k] = E @ xa[: self.n]
        return W, U

    def report(self) -> dict:
        """The design report (JSON-ready); K in the model file's units (V per file unit).

        ``robustness`` (control.analysis.robustness): the largest uniform scalings of B and of
        A's acceleration rows, each [low, high], for which the running discrete loop (plant,
        observer if enabled, integral on the measured lengths) stays stable.
        """
        from motioncue.control.analysis import robustness

        kappa = self.assignment.eigenvalue_conditions()
        order = np.lexsort((self.eig_requested.imag, self.eig_requested.real))
        W1, U1 = self.step_response(0, 1e-3, 4.0)
        peaks = []
        coupling = 0.0
        for k in range(self.q):
            W, U = self.step_response(k, 1e-3, 4.0) if k else (W1, U1)
            peaks.append(float(np.max(np.abs(U))))  # volts for a 1 mm step
            others = np.delete(np.abs(W), k, axis=1)
            coupling = max(coupling, float(others.max()) / 1e-3)
        s = self.model.length_scale_to_m
        Kc_file = self.model.gain_to_file_units(self.K_continuous)
        Kd_file = self.model.gain_to_file_units(self.K_discrete)
        return {
            "model": self.model.source,
            "model_length_unit": "mm" if s == 1e-3 else "m",
            "rank_eq17": int(self.rank17),
            "n_states": int(self.n),
            "n_augmented": int(self.n + self.q),
            "eigenvector_strategy": self.assignment.strategy,
            "design": self.config.design,
            "sample_rate_hz": float(1.0 / self.T),
            "eigenvalues_requested": [[float(l.real), float(l.imag)] for l in self.eig_requested[order]],
            "eigenvalues_achieved": [[float(l.real), float(l.imag)] for l in _sort(self.eig_achieved)],
            "cond_V": float(self.assignment.cond_V),
            "eigenvalue_condition_numbers": [float(x) for x in kappa[order]],
            "K_norm": float(np.linalg.norm(Kd_file, 2)),
            "K": Kc_file.tolist(),
            "K_discrete": Kd_file.tolist(),
            "K_units": "V per model-file state unit (mm, mm/s; z in mm s)",
            "peak_voltage_per_mm_step_v": peaks,
            "leg_coupling": coupling,
            "voltage_limit_v": float(self.config.voltage_limit_v),
            "robustness": robustness(self),
        }


def _sort(l: np.ndarray) -> np.ndarray:
    return l[np.lexsort((l.imag, l.real))]


def design(model: LinearModel | None = None, cfg: ControllerConfig | None = None, src: str = "") -> Design:
    """Design the tracking controller for ``model`` per ``cfg``."""
    model = model if model is not None else load_model()
    cfg = cfg if cfg is not None else load_controller_config()[0]
    A, B, E = model.A, model.B, model.E
    r17 = es.check_tracking_design(A, B, E)
    q = E.shape[0]
    N = model.n + q
    lams, outs = requested_eigenvalues(cfg, q, N, src)
    desired = np.asarray(cfg.desired_eigenvectors, float) if cfg.desired_eigenvectors is not None else None
    E_track = np.hstack([E, np.zeros((q, q))])
    Abar, Bbar, _ = es.augment(A, B, E)
    strat = cfg.eigenvector_strategy
    asg_c = es.assign(Abar, Bbar, lams, strategy=strat, output_of=outs, E_track=E_track, desired=desired)
    T = 1.0 / cfg.sample_rate_hz
    Phi, Gam = zoh(A, B, T)
    Ad, Bd, _ = es.augment_discrete(Phi, Gam, E, T)
    zs = np.exp(lams * T)
    if cfg.design == "discrete":
        asg_d = es.assign(Ad, Bd, zs, strategy=strat, output_of=outs, E_track=E_track, desired=desired, discrete=True)
        Kd = asg_d.K
        asg = asg_d
    else:
        Kd = asg_c.K
        asg = asg_c
    zcl = np.linalg.eigvals(Ad + Bd @ Kd)
    achieved = np.log(zcl.astype(complex)) / T
    if np.any(np.abs(zcl) >= 1.0):
        raise DesignError(f"the discrete closed loop at {cfg.sample_rate_hz} Hz is unstable (max |z| = {np.abs(zcl).max():.6f})")
    return Design(model=model, config=cfg, T=T, Phi=Phi, Gam=Gam, K_continuous=asg_c.K, K_discrete=Kd,
                  eig_requested=lams, eig_achieved=achieved, assignment=asg, rank17=r17, source=src)


def closed_form_gain(model: LinearModel, poles: tuple[float, float, float]) -> np.ndarray:
    """Unique gain when every leg has the same three poles (shared/reference/control.md).

    With (s - p1)(s - p2)(s - p3) = s^3 + a2 s^2 + a1 s + a0, M the stiffness block of A,
    B6 the acceleration rows of B and P the position block of E:
    Kv = -a2 B6^-1, Kq = -B6^-1 (M + a1 I), Kz = a0 B6^-1 P^-1. States [v1, q1, ...].
    """
    a = np.poly(poles)  # [1, a2, a1, a0]
    a2, a1, a0 = a[1], a[2], a[3]
    B6, M, P = model.B_accel, model.A_stiffness, model.P
    iB6 = np.linalg.inv(B6)
    K = np.zeros((6, 18))
    K1 = K[:, :12]                      # a view: the state-feedback block
    K1[:, RATE_STATES] = -a2 * iB6
    K1[:, COORD_STATES] = -iB6 @ (M + a1 * np.eye(6))
    K[:, 12:] = a0 * iB6 @ np.linalg.inv(P)
    return K


class TrackingController:
    """Discrete state feedback with integral action, saturation and anti-windup.

    ``step(r_m, x_hat, rd_mps, rdd_mps2, y_m)`` returns the six saturated motor voltages for
    the current period and advances the integrator z by T (r - y) (eq. 11) with y the
    MEASURED tracked outputs (leg lengths), corrected by back-calculation when the
    voltages saturate. ``r_m`` is the (already shaped) leg-length deviation reference in
    metres. Integrating the measured error, not ``E x_hat``, is what makes eq. (10) hold on
    a plant that differs from the model: in any steady state z is constant, so y = r,
    whatever the observer's estimate (whose bias a mismatched plant makes nonzero). The
    closed-loop eigenvalues are those of the design plus the observer's either way (the
    estimation error is autonomous; ``tests/control/test_integral.py``). Outputs that are
    not measured fall back to the estimate.

    With ``feedforward`` (and reference rates given) the law is the two-degree-of-freedom
    form u = u_ff + K1 (x_hat - x_ref) + K2 z, where x_ref = [P^-1 r', P^-1 r] interleaved
    and u_ff = B6^-1 (P^-1 r'' - M P^-1 r) is the voltage the model needs to follow the
    reference exactly. The closed-loop eigenstructure is unchanged (it governs the error);
    without rates it is exactly eq. (15).
    """

    def __init__(self, d: Design):
        self.d = d
        K = d.K
        n, q = d.n, d.q
        self.K1 = np.ascontiguousarray(K[:, :n])
        self.K2 = np.ascontiguousarray(K[:, n:])
        self.E = np.ascontiguousarray(d.model.E)
        self.T = d.T
        self.vmax = float(d.config.voltage_limit_v)
        self.method = d.config.anti_windup.method
        self.K2inv = np.linalg.pinv(self.K2)
        self.aw_gain = self.T / d.config.anti_windup.tracking_time_s
        self.z = np.zeros(q)
        self.u = np.zeros(d.model.m)
        self.u_raw = np.zeros(d.model.m)
        self._e = np.zeros(q)
        self.saturated = False
        m = d.model
        self.feedforward = bool(d.config.feedforward) and m.n == 2 * m.m and m.E.shape[0] == m.m \
            and np.all(m.E[:, RATE_STATES] == 0)
        if self.feedforward:
            self.Pinv = np.linalg.inv(m.P)
            self.B6inv = np.linalg.inv(m.B_accel)
            self.Mq = m.A_stiffness
            self.Mv = m.A_damping
        self.x_ref = np.zeros(n)
        self.u_ff = np.zeros(m.m)
        self._dx = np.zeros(n)
        #: row of the measurement vector that measures each tracked output (-1: not measured)
        self.track_in_y = np.array([m.measured.index(t) if t in m.measured else -1 for t in m.tracked], np.int64)
        # operating-point input (a physics-built model holds the weight with it): the law above
        # gives the deviation du; the applied voltage is u0 + du, and u_dev = u - u0 is what the
        # linear model (observer, linear plant) sees
        self.u0 = None if m.u0_v is None else np.asarray(m.u0_v, float).copy()
        self.u_dev = self.u if self.u0 is None else np.zeros(m.m)
        self._u0_args = (self.u0 is not None, self.u0 if self.u0 is not None else np.zeros(m.m), self.u_dev)
        self._args = None                 # the kernel's arguments, bound at the first step

    def reset(self, x_hat: np.ndarray | None = None, u0: np.ndarray | None = None) -> None:
        """Zero the integrator, or (bumpless) set it so that K1 x_hat + K2 z = u0."""
        if x_hat is not None and u0 is not None:
            self.z[:] = self.K2inv @ (u0 - self.K1 @ x_hat)
        else:
            self.z[:] = 0.0
        self.u[:] = 0.0
        if self.u0 is not None:
            self.u[:] = self.u0          # at rest the operating point's input is applied
            self.u_dev[:] = 0.0

    def step(self, r_m: np.ndarray, x_hat: np.ndarray, rd_mps: np.ndarray | None = None,
             rdd_mps2: np.ndarray | None = None, y_m: np.ndarray | None = None) -> np.ndarray:
        """One period.

        Parameters
        ----------
        r_m : (q,) array
            Shaped reference of the tracked outputs (m, deviations from neutral).
        x_hat : (n,) array
            State estimate (SI).
        rd_mps, rdd_mps2 : (q,) arrays, optional
            Reference rate (m/s) and acceleration (m/s^2): with both, the feedforward form.
        y_m : (p,) array, optional
            The measured outputs (m, deviations; rows of ``model.measured``). Without it the
            integral runs on ``E x_hat`` (the paper's simulation with the true state).
        """
        K = self._kernel()
        ff = self.feedforward and rd_mps is not None and rdd_mps2 is not None
        z = self._zq
        a = self._args[y_m is not None]
        self.saturated = K.controller_step(self.u, self.u_raw, self.z, x_hat, r_m, z if rd_mps is None else rd_mps,
                                           z if rdd_mps2 is None else rdd_mps2, z if y_m is None else y_m, ff, *a,
                                           *self._work, *self._u0_args)
        return self.u

    def _kernel(self):
        """control._kernels, with this controller's arguments bound (at the first step)."""
        from motioncue.control import _kernels as K

        if self._args is None:
            self._args = (self.kernel_args(K, measured=False), self.kernel_args(K))
            self._work = (np.zeros(self.K1.shape[1]), np.zeros(6), np.zeros(6))
            self._zq = np.zeros(self.z.shape[0])
        return K

    def kernel_args(self, K, measured: bool = True) -> tuple:
        """Gains and limits in :func:`motioncue.control._kernels.controller_step`'s order (after ``use_ff``);
        ``measured`` False: no output is measured (the integral runs on ``E x_hat``)."""
        z6 = np.zeros((6, 6))
        ff = self.feedforward
        track = self.track_in_y if measured else np.full_like(self.track_in_y, -1)
        return (self.Pinv if ff else z6, self.B6inv if ff else z6, self.Mq if ff else z6, self.Mv if ff else z6,
                self.K1, self.K2, np.ascontiguousarray(self.K2inv), self.E, track, self.vmax, self.T,
                K.AW_CODES[self.method], self.aw_gain)
