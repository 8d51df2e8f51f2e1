"""What reaches the pilot of each motion effect: sinusoidal effect offsets through the whole chain.

Like an OMCT (ICAO 9625 Attachment F), but entering where the effects enter: a sinusoidal
pose offset on one platform axis is added to the washout's target (the aircraft at rest, so
the washout itself outputs nothing) and flown through the same in-process chain as
``motioncue fly --fast`` (:func:`motioncue.flight.inprocess.fly`): workspace clamp,
inverse kinematics, reference shaper, tracking controller and plant. The plant's leg lengths
at 1 kHz are turned back into the platform pose by forward kinematics and the fundamental of
the achieved axis is fitted in steady state; its ratio to the commanded offset is the
chain's gain at that frequency.

The fit is :func:`motioncue.flight.omct.fundamental`'s. :class:`StillAircraft` (a motion source
with FlightDynamics' interface that can also carry effect inputs, next to omct's
``SampledMotion``) and :class:`SineOffset` (an effect source) feed ``fly`` without JSBSim; an
OMCT of the effects' entry point can use them as they are.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from motioncue.cueing.effects import AXES, EFFECT_NAMES, EVENT_EFFECTS
from motioncue.flight.omct import fundamental

#: seconds to settle before measuring, and to measure (whole periods are used)
SETTLE_S = 3.0
MEASURE_S = 2.0
FADE_S = 1.0


class StillAircraft:
    """A motion source with :class:`~motioncue.cueing.fdm.FlightDynamics`' interface: an aircraft at rest.

    Parameters
    ----------
    duration_s : float
        Length of the run (s).
    dt_s : float
        Sample period (s).
    g_mps2 : float
        Gravity (m/s^2): the pilot's specific force is (0, 0, -g) in body axes.
    name : str
        Reported as the scenario's name.
    effect_inputs : callable, optional
        ``effect_inputs(k, t_s) -> EffectInputs`` of sample k: the samples then carry them
        (``state.effects``), so that effects can be driven without JSBSim.
    """

    def __init__(self, duration_s: float, dt_s: float = 1.0 / 120.0, g_mps2: float = 9.80665, name: str = "at rest",
                 effect_inputs=None):
        from motioncue.cueing.fdm import AircraftState, Scenario

        self.effect_inputs = effect_inputs
        self.scenario = Scenario(name, Path("-"), "aircraft at rest (effect response)", "synthetic")
        self.dt_s = float(dt_s)
        self.end_time_s = float(duration_s)
        self.g = float(g_mps2)
        self.state = AircraftState()
        self._k = 0

    def reset(self) -> None:
        """Back to t = 0."""
        self._k = 0

    def step(self):
        """The next sample (the same resting state each time), or None after ``duration_s``."""
        t = self._k * self.dt_s
        if t > self.end_time_s + 1e-9:
            return None
        s = self.state
        s.t_s = t
        s.f_pilot_body_mps2[:] = (0.0, 0.0, -self.g)
        s.omega_body_rad_s[:] = 0.0
        s.on_ground = True
        if self.effect_inputs is not None:
            s.effects = self.effect_inputs(self._k, t)
        self._k += 1
        return s

    def close(self) -> None:
        """Nothing to release."""


class SineOffset:
    """An effect source: ``amplitude * sin(2 pi f t)`` on one pose axis, faded in over ``fade_s``.

    Parameters
    ----------
    axis : int
        Pose axis 0..5 (x, y, z, roll, pitch, yaw).
    amplitude : float
        Offset amplitude (m or rad).
    frequency_hz : float
    dt_s : float
        FDM period (s).
    fade_s : float
        A C1 ramp of the amplitude from 0 (no start transient).
    """

    needs_inputs = False
    names = ("sine",)

    def __init__(self, axis: int, amplitude: float, frequency_hz: float, dt_s: float, fade_s: float = FADE_S):
        self.axis, self.amplitude, self.f = int(axis), float(amplitude), float(frequency_hz)
        self.dt_s, self.fade_s = float(dt_s), float(fade_s)
        self.offset = np.zeros(6)
        self.k = 0

    def reset(self) -> None:
        """Back to t = 0."""
        self.k = 0
        self.offset[:] = 0.0

    def value(self, t_s: np.ndarray | float):
        """The offset on the axis at times ``t_s`` (s)."""
        t = np.asarray(t_s, float)
        x = np.clip(t / self.fade_s, 0.0, 1.0) if self.fade_s > 0 else np.ones_like(t)
        return self.amplitude * x * x * (3.0 - 2.0 * x) * np.sin(2.0 * math.pi * self.f * t)

    def step(self, _inputs=None) -> np.ndarray:
        """This period's offset (m, rad; platform frame)."""
        self.offset[:] = 0.0
        self.offset[self.axis] = float(self.value(self.k * self.dt_s))
        self.k += 1
        return self.offset


def chain_response(d, pl, axis: int, frequency_hz: float, offset_amplitude: float, *, settle_s: float = SETTLE_S,
                   measure_s: float = MEASURE_S, washout=None, dt_s: float = 1.0 / 120.0) -> dict:
    """Gain and phase of the chain from an effect offset on ``axis`` to the platform's achieved pose.

    Parameters
    ----------
    d : Design
        The controller design (its model is also the simulated plant).
    pl : Platform
        Geometry and limits.
    axis : int
        Pose axis 0..5.
    frequency_hz : float
    offset_amplitude : float
        Commanded offset amplitude (m or rad).
    settle_s, measure_s : float
        Settling time before, and length of, the fitted window (rounded to whole periods).
    washout : optional
        The washout (default: config/washout/classical.yaml); at rest it outputs nothing.
    dt_s : float
        FDM period (s).

    Returns
    -------
    dict
        ``gain`` (achieved / commanded fundamental), ``phase_deg``, ``commanded`` and
        ``achieved`` amplitudes (m or rad), ``clamp_events``, ``limit_violations``.
    """
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import count_limit_violations, fly

    period = 1.0 / frequency_hz
    settle = math.ceil(max(settle_s, FADE_S + 2 * period) / period) * period
    measure = max(2, math.ceil(measure_s / period)) * period
    src = SineOffset(axis, offset_amplitude, frequency_hz, dt_s)
    wo = washout if washout is not None else make_washout(load_washout_config(), dt_s)
    res = fly(StillAircraft(settle + measure + 2 * dt_s, dt_s), wo, d, pl, effects=src)
    tc = res.t[0] + np.arange(1, len(res.leg_true_ctrl) + 1) * res.T_ctrl
    win = (tc >= settle) & (tc <= settle + measure)
    poses, _ = pl.joints.forward_batch(res.leg_true_ctrl[win], pl.neutral_abs)
    w = 2.0 * math.pi * frequency_hz
    ach, _ = fundamental(tc[win], poses[:, axis] - pl.neutral_abs[axis], w)
    cmd, _ = fundamental(tc[win], src.value(tc[win]), w)
    g = ach / cmd
    viol = count_limit_violations(res, pl, d.config.voltage_limit_v)
    return {"gain": abs(g), "phase_deg": math.degrees(math.atan2(g.imag, g.real)), "commanded": abs(cmd),
            "achieved": abs(ach), "clamp_events": int(sum(1 for x in res.clamp_limits if x)),
            "limit_violations": int(viol["total"])}


def effect_frequencies(eff) -> list[float]:
    """The frequencies reported for an effect: its band's centre and the edges f0 -+ bandwidth / 2 (Hz)."""
    f0, b = eff.frequency_hz, eff.bandwidth_hz
    return [max(f0 - b / 2, 0.25), f0, f0 + b / 2]


def effects_response(effects_cfg, d, pl, *, frequencies=None, **kw) -> list[dict]:
    """Per effect, per axis with an amplitude, per frequency: the acceleration that reaches the pilot.

    The commanded acceleration amplitude is the effect's at intensity 1 (a sine of the
    configured RMS for noise effects, i.e. sqrt(2) x RMS; the configured peak for event
    effects), times its gain; the arriving amplitude is that times the chain's gain at the
    frequency (:func:`chain_response`, run with the matching offset amplitude
    ``a / (2 pi f)^2``).

    Parameters
    ----------
    effects_cfg : EffectsConfig
    d, pl : the rig (design and platform)
    frequencies : dict, optional
        effect name -> list of Hz (default :func:`effect_frequencies`).
    **kw
        Passed on to :func:`chain_response`.
    """
    rows = []
    for name in EFFECT_NAMES:
        eff = effects_cfg.effect(name)
        if eff is None:
            continue
        fs = (frequencies or {}).get(name) or effect_frequencies(eff)
        for a, ax in enumerate(AXES):
            amp = getattr(eff.amplitude, ax) * eff.gain
            if amp <= 0:
                continue
            acc = amp if name in EVENT_EFFECTS else math.sqrt(2.0) * amp
            for f in fs:
                w = 2.0 * math.pi * f
                r = chain_response(d, pl, a, f, acc / (w * w), **kw)
                rows.append({"effect": name, "axis": ax, "enabled": bool(eff.enabled), "frequency_hz": float(f),
                             "unit": "m/s^2" if a < 3 else "rad/s^2", "commanded_accel": acc,
                             "arriving_accel": acc * r["gain"], **r})
    return rows
