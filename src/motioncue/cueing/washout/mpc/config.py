"""The MPC washout's YAML schema (config/washout/mpc.yaml): horizon, predictor, weights, limits, solver.

What each key does to the prediction model, the cost and the constraints: the package's docstring
(:mod:`motioncue.cueing.washout.mpc`) and docs/cueing.md.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from motioncue.config import Strict

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
CHANNELS = ("specific_force_x", "specific_force_y", "specific_force_z", "rate_roll", "rate_pitch", "rate_yaw")


class PerAxis(Strict):
    """One number per pose axis (m or rad based: x, y, z, roll, pitch, yaw).

    Parameters
    ----------
    x, y, z, roll, pitch, yaw : float
        The value for this pose axis (platform frame: x forward, y left, z up), in the section's
        unit per m (x, y, z) or per rad (roll, pitch, yaw).
    """

    x: float = Field(ge=0)
    y: float = Field(ge=0)
    z: float = Field(ge=0)
    roll: float = Field(ge=0)
    pitch: float = Field(ge=0)
    yaw: float = Field(ge=0)

    def array(self) -> np.ndarray:
        """The six values in AXES order."""
        return np.array([getattr(self, a) for a in AXES], float)


class PerAxisLimit(Strict):
    """A limit per pose axis; null takes the platform's own figure.

    Parameters
    ----------
    x, y, z, roll, pitch, yaw : float or None
        The limit for this pose axis in m (x, y, z) or rad (roll, pitch, yaw), per s or s^2 for
        velocity and acceleration; null: the platform's own along this axis.
    """

    x: float | None = Field(None, gt=0)
    y: float | None = Field(None, gt=0)
    z: float | None = Field(None, gt=0)
    roll: float | None = Field(None, gt=0)
    pitch: float | None = Field(None, gt=0)
    yaw: float | None = Field(None, gt=0)


class PerChannel(Strict):
    """One weight per perceived channel (dimensionless: errors are divided by the channel's threshold).

    Parameters
    ----------
    specific_force_x, specific_force_y, specific_force_z : float
        Weight of the perceived specific-force error along this axis (per threshold^2).
    rate_roll, rate_pitch, rate_yaw : float
        Weight of the perceived angular-rate error about this axis (per threshold^2).
    """

    specific_force_x: float = Field(ge=0)
    specific_force_y: float = Field(ge=0)
    specific_force_z: float = Field(ge=0)
    rate_roll: float = Field(ge=0)
    rate_pitch: float = Field(ge=0)
    rate_yaw: float = Field(ge=0)

    def array(self) -> np.ndarray:
        """The six weights in CHANNELS order."""
        return np.array([getattr(self, c) for c in CHANNELS], float)


class Adaptive(Strict):
    """Perceived-error weights relative to the motion the aircraft has had in each channel (causal).

    A false cue in a channel the aircraft has been quiet in is noticed against nothing; the same
    error in a channel with a large cue is a small part of it. With ``enabled`` each channel's
    perceived weight is multiplied by ``mean_c(m) / m_c``, ``m_c = max(r_c, floor)^exponent``, where
    ``r_c`` is the running RMS (exponential, ``time_constant_s``) of the aircraft's perceived signal
    over the past, in units of the channel's threshold: at rest every factor is 1 (the weights as
    configured). Only the past is used. The factors are updated with the leg rows'
    relinearisation (new values in the QP's P: OSQP refactors).

    Parameters
    ----------
    enabled : bool
        Scale the perceived weights by the factors above (false: the weights as configured).
    time_constant_s : float
        Time constant of the running mean square.
    floor : float
        Smallest RMS counted, in units of the channel's threshold (caps the factor of a quiet channel).
    exponent : float
        ``m_c = max(r_c, floor)^exponent``: 2 weighs each channel's error relative to its own cue as
        the nrmse does; smaller exponents flatten the factors (0: none).
    """

    enabled: bool = False
    time_constant_s: float = Field(30.0, gt=0)
    floor: float = Field(0.25, gt=0)
    exponent: float = Field(2.0, ge=0, le=2)


class Weights(Strict):
    """Cost weights: perceived error (per threshold^2), washout of pose and rate, acceleration, the change
    of acceleration between steps (smoothness: no chatter), slack.

    Parameters
    ----------
    slack : float
        Cost per unit violation of the softened leg, hold-voltage and tilt-rate rows.
    terminal_position : PerAxis or None
        Extra weight on the pose at the horizon's end (per m^2, rad^2): what the washout to neutral is
        worth beyond the horizon (a plan parked at its excursion bound has no room for the next cue);
        null: none.
    tracking : PerChannel or None
        Weight of the error of the cabin's own specific force and rates (before the vestibular
        models) against the aircraft's predicted ones (per threshold^2): the perceived error alone
        lets the plan answer an oscillation it cannot predict with a force of the wrong phase (the
        otolith's lag hides it within the horizon); null: none.
    """

    perceived: PerChannel
    position: PerAxis
    velocity: PerAxis
    acceleration: PerAxis
    acceleration_change: PerAxis
    slack: float = Field(1e4, gt=0)
    adaptive: Adaptive = Adaptive()
    terminal_position: PerAxis | None = None
    tracking: PerChannel | None = None


class Limits(Strict):
    """The MPC's own limits per axis (null: from the platform) and the tilt-rate limit (deg/s).

    Parameters
    ----------
    excursion_fraction : float
        Fraction of the platform's static reach along each axis the plan may use (excursion null).
    tilt_rate_deg_s : float
        Largest platform roll/pitch rate outside the band between rest and the aircraft's own rate
        (tilt): keep it below the rotation threshold.
    hold_voltage_fraction : float
        Fraction of the platform's static hold-voltage budget (|G (L - L_neutral)| per motor, a
        platform with a linear model) the plan's poses may need; the rest absorbs the leg rows'
        linearisation. Without a hold model: unused.
    """

    excursion: PerAxisLimit = PerAxisLimit()
    velocity: PerAxisLimit = PerAxisLimit()
    acceleration: PerAxisLimit = PerAxisLimit()
    excursion_fraction: float = Field(0.9, gt=0, le=1)
    tilt_rate_deg_s: float = Field(3.0, gt=0)
    hold_voltage_fraction: float = Field(0.95, gt=0, le=1)


class Predictor(Strict):
    """How the aircraft's motion is extrapolated over the horizon: held, decaying to zero, split, or looked ahead.

    Parameters
    ----------
    kind : str
        hold (the current aircraft motion over the whole horizon), decay (to zero), or split: the
        motion's slow part (a first-order low-pass of the past input, time constant
        ``lowpass_time_s``) held, the rest (current minus slow) decaying with ``decay_time_s``. A
        sustained force or rate is held, an oscillation or a jolt is not. lookahead: the aircraft's
        own flight model flown ahead from its current state with its controls held, where the source
        is JSBSim (:mod:`motioncue.cueing.lookahead`; the source forecasts at every solve); a solve
        without a forecast (another source, a failed forecast) predicts as split does (counted in
        ``forecast_misses``).
    lookahead_trust_s : float or None
        lookahead: how far ahead the forecast is trusted: at time t into the plan it weighs
        ``exp(-t / lookahead_trust_s)``, the split extrapolation the rest (the forecast holds the
        controls, the pilot does not); null: the forecast over the whole horizon.
    decay_time_s : float
        Time constant of the decay.
    lowpass_time_s : float
        split: time constant of the low-pass whose output is held.
    lead_s : float
        The platform's latency from the washout's command to the achieved motion (shaper, controller,
        plant): the plan's step k is compared with the aircraft predicted ``lead_s`` after it, by the
        same predictor (so it is still a forecast from the past, never the scenario's future).
    """

    kind: Literal["hold", "decay", "split", "lookahead"] = "hold"
    decay_time_s: float = Field(1.0, gt=0)
    lowpass_time_s: float = Field(2.0, gt=0)
    lead_s: float = Field(0.0, ge=0, le=0.2)
    lookahead_trust_s: float | None = Field(None, gt=0)


class Solver(Strict):
    """OSQP settings, the time budget of one solve (s; null: a quarter of the solve period), and how often (s) the
    leg constraints are linearised again about the current pose (new Jacobian values refactor the KKT).

    Parameters
    ----------
    max_iter : int
        OSQP's iteration limit per solve.
    eps_abs, eps_rel : float
        OSQP's absolute and relative tolerances.
    time_budget_s : float or None
        Largest time one solve may take in real time; null: a quarter of the solve period
        (``washout.BUDGET_FRACTION``). In real time OSQP stops so that the solve ends there
        (``timeouts``); offline solves run to their end (results do not depend on the machine's
        load).
    relinearize_s : float
        Linearise the leg rows about the current pose again after this long.
    polish : bool
        OSQP's solution polishing (one more factorisation per solve).
    accept_feasible : bool
        A solve that stops at ``max_iter`` or at the time budget with its constraints met (primal
        residual within ``eps_abs``) is applied, suboptimal, and counted in ``unfinished``; false:
        it is a failure (the fallback brake).
    """

    max_iter: int = Field(200, ge=1)
    eps_abs: float = Field(1e-3, gt=0)
    eps_rel: float = Field(1e-3, gt=0)
    time_budget_s: float | None = Field(None, gt=0)
    relinearize_s: float = Field(0.25, gt=0)
    polish: bool = True
    accept_feasible: bool = False


class MPCConfig(Strict):
    """A model-predictive washout YAML (config/washout/mpc.yaml).

    Parameters
    ----------
    algorithm : str
        mpc.
    g_mps2 : float
        Gravity in the specific-force model.
    perception : str or None
        The vestibular models' YAML; null: config/perception.yaml.
    specific_force_scale : float
        Scale on the aircraft's specific force (gravity removed) before it becomes the target.
    rate_scale : float
        Scale on the aircraft's angular rates.
    horizon_s : float
        Prediction horizon.
    step_s : float
        Length of the horizon's steps after the first (which is the solve period).
    solve_rate_hz : float
        QP solves per second.
    fallback_bandwidth_rad_s : float
        A failed or late solve brakes the plan to neutral at this bandwidth.
    gravity_exact : bool
        Add to the linear specific-force model (``-g pitch``, ``g roll``, nothing in z) the rest of the
        cabin's gravity at the current attitude (``R^T g e_z - g e_z`` minus its linear part: the
        ``-g (1 - cos)`` a tilt costs in heave, ``sin`` against the angle), held over the horizon and
        in the plan's own perceived state; false: the linear model alone.
    """

    algorithm: Literal["mpc"] = "mpc"
    g_mps2: float = Field(9.80665, gt=9.0, lt=10.5)
    perception: str | None = None
    specific_force_scale: float = Field(1.0, ge=0, le=2)
    rate_scale: float = Field(1.0, ge=0, le=2)
    horizon_s: float = Field(2.0, gt=0, le=10)
    step_s: float = Field(0.1, gt=0)
    solve_rate_hz: float = Field(40.0, gt=0)
    predictor: Predictor = Predictor()
    weights: Weights
    limits: Limits = Limits()
    solver: Solver = Solver()
    fallback_bandwidth_rad_s: float = Field(1.5, gt=0)
    gravity_exact: bool = False

    @model_validator(mode="after")
    def _horizon(self):
        if self.step_s >= self.horizon_s:
            raise ValueError(f"step_s must be < horizon_s, got {self.step_s} >= {self.horizon_s}")
        return self

    def lookahead_spec(self, dt_s: float) -> tuple[float, int] | None:
        """What the source must forecast for ``predictor.kind: lookahead`` at FDM period ``dt_s``: (how far
        in s: the horizon, the lead and one solve period, so a forecast still covers the next solve; every
        how many samples: the solve's); None for the other predictors."""
        if self.predictor.kind != "lookahead":
            return None
        from motioncue.cueing.washout.mpc.model import horizon

        every, T_solve, dts = horizon(self.solve_rate_hz, self.horizon_s, self.step_s, dt_s)
        return float(dts.sum()) + self.predictor.lead_s + T_solve, every
