"""Motion effects: runway rumble, touchdown bumps, buffets, gear kicks, engine vibration.

A transport-free generator: ``offset = EffectsGenerator(cfg, dt_s).step(inputs)`` once per
FDM period, from the FDM's :class:`~motioncue.cueing.fdm.EffectInputs`, returns the effects'
pose offset ``[x, y, z, roll, pitch, yaw]`` (m, rad; platform frame, x fwd, y left, z up),
which the chain ADDS to the washout's pose target before the workspace clamp (the clamp
still guarantees every limit). docs/effects.md gives each effect's model and sources.

Every effect is one or more *channels* (effect x axis): an excitation ``u`` drives a
band-pass filter on the axis' displacement,

    D(s) = k s^2 / (s^2 + 2 zeta w0 s + w0^2)^3,   w0 = 2 pi frequency_hz,
    zeta = bandwidth_hz / (2 frequency_hz)  (the -3 dB width of each of the three sections),

discretised exactly with a zero-order hold on the FDM samples. Its acceleration
``s^2 D(s)`` is a band-pass peaking near ``frequency_hz`` (+4 / -2 slopes); the
displacement and velocity have no DC part, so an effect always returns to neutral and
never drifts, and the relative degree 4 makes the commanded acceleration continuous.
``k`` normalises each channel so that its ``amplitude`` means what it says:

- noise effects (rumble, buffets, engine): unit-variance Gaussian white noise (seeded,
  one independent stream per effect) scaled by the effect's *intensity* in [0, 1] gives an
  RMS acceleration of ``gain * amplitude`` at intensity 1 (m/s^2 for x, y, z; rad/s^2 for
  roll, pitch, yaw; computed from the filter's discrete Lyapunov equation);
- event effects (touchdown bump, gear kick): a one-period pulse of height ``intensity``
  gives a peak acceleration of ``gain * amplitude * intensity``.

Intensities (each clipped to [0, 1]):

- runway_rumble: ``roughness * sqrt(ground speed / reference_speed) * (gears on the ground / 3)``
  (an ISO 8608 road profile of slope -2 seen at ground speed v is a white velocity input whose
  level grows as v: through the oleo resonance the RMS acceleration grows as sqrt(v));
- touchdown_bump: per gear, at its weight-on-wheels rising edge after at least
  ``min_airborne_s`` off the ground: ``compression velocity at contact / reference_sink_rate``;
  heave up for every gear, nose gear pitches nose up, main gears nose down, a left main rolls
  right and a right main left;
- stall_buffet: ``(alpha - (alpha_stall - onset_margin)) / onset_margin`` above
  ``min_airspeed``: zero below the onset angle, full at the stall angle (rising as speed falls
  in a decelerating approach to stall, because alpha rises);
- flap_buffet: ``flap position * qbar / reference_qbar``; spoiler_buffet: the same with
  ground spoiler + speedbrake positions;
- gear_kick: a pulse when the gear starts to move (``unlock_fraction``) and when it reaches
  a stop (1, extension down-lock: heave up; retraction up-lock: heave down);
- engine_vibration (off by default): ``max(rpm / reference_rpm, n2 / reference_n2_pct)``.

Deterministic: the noise comes from ``numpy.random.PCG64`` seeded by ``(seed, effect
index)``, one row per period whatever the intensity, so a run is reproducible and one
effect's settings never change another's noise. Causal: the output at period k depends on
inputs up to k only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from pydantic import Field, model_validator

from motioncue.config import Strict, config_dir, load_yaml, validate
from motioncue.cueing.fdm import GEAR_SLOTS, EffectInputs
from motioncue.errors import ConfigError
from motioncue.lti import zoh

#: the effects, in the order of summary.json and of :attr:`EffectsGenerator.parts`
EFFECT_NAMES = ("runway_rumble", "touchdown_bump", "stall_buffet", "flap_buffet", "spoiler_buffet", "gear_kick",
                "engine_vibration")
#: event effects (a pulse per event; amplitude = peak acceleration); the others are noise (amplitude = RMS)
EVENT_EFFECTS = ("touchdown_bump", "gear_kick")
#: pose axes of an effect's amplitude, in pose order
AXES = ("x", "y", "z", "roll", "pitch", "yaw")
#: largest allowed amplitude: translational (m/s^2) and rotational (rad/s^2) acceleration
MAX_LINEAR_MPS2 = 3.0
MAX_ANGULAR_RAD_S2 = 10.0
MAX_GAIN = 2.0
MAX_FREQUENCY_HZ = 30.0
#: touchdown bump: direction of each gear's push per axis (nose, left main, right main);
#: z up for all, nose gear pitches nose up (platform pitch < 0: y left), mains nose down, left main rolls right
GEAR_SIGNS = {"z": (1.0, 1.0, 1.0), "pitch": (-1.0, 1.0, 1.0), "roll": (0.0, 1.0, -1.0),
              "x": (1.0, 1.0, 1.0), "y": (0.0, 1.0, -1.0), "yaw": (0.0, 1.0, -1.0)}
_NOISE_BLOCK = 256          # noise rows drawn at a time (fixed: the stream is then a function of the step only)
_RING_FRACTION = 0.01       # an effect stays "active" until its impulse response (displacement and
                            # acceleration) stays below 1 % of its peak


class Amplitude(Strict):
    """Per-axis acceleration of an effect at intensity 1 and gain 1: m/s^2 (x, y, z), rad/s^2 (roll, pitch, yaw).

    RMS for noise effects, peak for event effects (touchdown_bump, gear_kick).
    """

    x: float = Field(0.0, ge=0, le=MAX_LINEAR_MPS2)
    y: float = Field(0.0, ge=0, le=MAX_LINEAR_MPS2)
    z: float = Field(0.0, ge=0, le=MAX_LINEAR_MPS2)
    roll: float = Field(0.0, ge=0, le=MAX_ANGULAR_RAD_S2)
    pitch: float = Field(0.0, ge=0, le=MAX_ANGULAR_RAD_S2)
    yaw: float = Field(0.0, ge=0, le=MAX_ANGULAR_RAD_S2)


class Effect(Strict):
    """What every effect has: enable, gain, frequency band (Hz) and per-axis amplitude."""

    enabled: bool = True
    gain: float = Field(1.0, ge=0, le=MAX_GAIN)
    frequency_hz: float = Field(gt=0.5, le=MAX_FREQUENCY_HZ)
    bandwidth_hz: float = Field(gt=0)
    amplitude: Amplitude

    @model_validator(mode="after")
    def _band(self):
        if self.bandwidth_hz > 2.0 * self.frequency_hz:
            raise ValueError(f"bandwidth_hz {self.bandwidth_hz} must be <= 2 x frequency_hz ({2 * self.frequency_hz}): "
                             "each filter section's damping ratio bandwidth / (2 frequency) must not exceed 1")
        return self


class RunwayRumble(Effect):
    """Runway rumble: on the ground, rising with ground speed (m/s) and the runway's roughness."""

    reference_speed_mps: float = Field(gt=0)


class TouchdownBump(Effect):
    """Touchdown bump per gear: contact compression velocity (m/s) for full intensity, debounce (s)."""

    reference_sink_rate_mps: float = Field(gt=0)
    min_airborne_s: float = Field(0.5, ge=0)


class StallBuffet(Effect):
    """Approach-to-stall buffet from angle of attack against the stall angle (deg), above an airspeed (m/s)."""

    alpha_stall_deg: float | None = Field(None, gt=0, lt=45)
    alpha_stall_default_deg: float = Field(gt=0, lt=45)
    onset_margin_deg: float = Field(gt=0, lt=20)
    min_airspeed_mps: float = Field(gt=0)


class SurfaceBuffet(Effect):
    """Flap or spoiler/speedbrake buffet: deflection times dynamic pressure over a reference (Pa)."""

    reference_qbar_pa: float = Field(gt=0)


class GearKick(Effect):
    """Gear extension/retraction kick: a pulse at unlock (this fraction of full) and at the stop (full)."""

    unlock_fraction: float = Field(0.5, ge=0, le=1)


class EngineVibration(Effect):
    """Engine vibration from engine 0's speed: rpm (piston) or N2 (%, turbine) for full intensity."""

    enabled: bool = False
    reference_rpm: float = Field(gt=0)
    reference_n2_pct: float = Field(gt=0)


class Runway(Strict):
    """The runway: roughness 0 (smooth) .. 1 (maximum; FAA Part 60 checks rumble at 0.5 and 1)."""

    roughness: float = Field(0.5, ge=0, le=1)


class EffectsConfig(Strict):
    """config/effects.yaml: noise seed, runway, and one optional section per effect (absent: no such effect)."""

    seed: int = Field(0, ge=0, lt=2 ** 63)
    runway: Runway = Runway()
    runway_rumble: RunwayRumble | None = None
    touchdown_bump: TouchdownBump | None = None
    stall_buffet: StallBuffet | None = None
    flap_buffet: SurfaceBuffet | None = None
    spoiler_buffet: SurfaceBuffet | None = None
    gear_kick: GearKick | None = None
    engine_vibration: EngineVibration | None = None

    def effect(self, name: str) -> Effect | None:
        """The section of effect ``name`` (None when absent)."""
        return getattr(self, name)


def default_effects_path() -> Path:
    """The shipped effects file (config/effects.yaml)."""
    return config_dir() / "effects.yaml"


def load_effects_config(path: str | Path | None = None, data: dict | None = None) -> EffectsConfig:
    """Validate an effects YAML (or an already-parsed mapping); errors name key and file.

    Parameters
    ----------
    path : str or Path, optional
        The YAML (default config/effects.yaml); named in errors also when ``data`` is given.
    data : dict, optional
        An already-parsed document (live retuning).
    """
    p = Path(path) if path is not None else default_effects_path()
    if data is None:
        data = load_yaml(p)
    if not isinstance(data, dict):
        raise ConfigError(f"effects: the top level must be a mapping, got {type(data).__name__} ({p})")
    return validate(EffectsConfig, data, p, prefix="effects")


# ---------------------------------------------------------------- filters
def band_filter(frequency_hz: float, bandwidth_hz: float, dt_s: float):
    """The continuous band filter D(s) = s^2 / (s^2 + 2 zeta w0 s + w0^2)^3 as a cascade, and its ZOH discretisation.

    Parameters
    ----------
    frequency_hz, bandwidth_hz : float
        Centre frequency and each section's -3 dB bandwidth (Hz).
    dt_s : float
        Sample period (s).

    Returns
    -------
    A, B, Ad, Bd, c_disp, c_acc : arrays
        States ``[q1, q1', q2, q2', q3, q3']`` (q1'' = -w0^2 q1 - 2 zeta w0 q1' + u, q2 driven by
        q1', q3 by q2'); displacement ``c_disp @ x = q3``, acceleration ``c_acc @ x = q3''``
        exactly (no feed-through: the relative degree is 4).
    """
    w0 = 2.0 * math.pi * frequency_hz
    z = bandwidth_hz / (2.0 * frequency_hz)
    A = np.zeros((6, 6))
    for s in range(3):
        i = 2 * s
        A[i, i + 1] = 1.0
        A[i + 1, i] = -w0 * w0
        A[i + 1, i + 1] = -2.0 * z * w0
        if s > 0:
            A[i + 1, i - 1] = 1.0       # driven by the previous section's rate
    B = np.zeros((6, 1))
    B[1, 0] = 1.0
    Ad, Bd = zoh(A, B, dt_s)
    c_disp = np.zeros(6)
    c_disp[4] = 1.0
    c_acc = A[5].copy()
    return A, B, Ad, Bd[:, 0], c_disp, c_acc


def _noise_scale(Ad, Bd, c_acc) -> float:
    """1 / RMS acceleration of the filter driven by unit-variance white noise held over each period."""
    P = sla.solve_discrete_lyapunov(Ad, np.outer(Bd, Bd))
    # the output is read after the update (x_{k+1}), whose covariance is the stationary P
    return 1.0 / math.sqrt(float(c_acc @ P @ c_acc))


def _impulse(Ad, Bd, c, n: int) -> np.ndarray:
    """Output ``c @ x`` after each of ``n`` updates, for a unit one-period pulse at the first."""
    x = Bd.copy()
    out = np.empty(n)
    for k in range(n):
        out[k] = c @ x
        x = Ad @ x
    return out


class _Filter:
    """One channel's filter (ZOH-discretised band filter) with its normalisation and ring-down time."""

    def __init__(self, eff: Effect, dt_s: float, event: bool):
        A, B, Ad, Bd, c_disp, c_acc = band_filter(eff.frequency_hz, eff.bandwidth_hz, dt_s)
        z = eff.bandwidth_hz / (2.0 * eff.frequency_hz)
        n = int(math.ceil(40.0 / (z * 2 * math.pi * eff.frequency_hz) / dt_s)) + 8
        acc = _impulse(Ad, Bd, c_acc, n)
        if event:
            k = 1.0 / float(np.max(np.abs(acc)))
            # a positive push starts with a positive acceleration lobe
            first = acc[np.flatnonzero(np.abs(acc) > 0.05 * np.max(np.abs(acc)))[0]]
            k *= math.copysign(1.0, first)
        else:
            k = _noise_scale(Ad, Bd, c_acc)
        disp = _impulse(Ad, Bd, c_disp, n)
        self.ring_steps = 1 + max(int(np.flatnonzero(np.abs(r) >= _RING_FRACTION * np.max(np.abs(r)))[-1])
                                  for r in (acc, disp))
        self.Ad, self.Bd = Ad, Bd * k
        self.c_disp, self.c_acc = c_disp, c_acc


# ---------------------------------------------------------------- the generator
class EffectsGenerator:
    """Transport-free effects stage: ``offset = step(inputs)`` per FDM period, ``reset()``.

    Parameters
    ----------
    cfg : EffectsConfig
        Validated configuration (:func:`load_effects_config`).
    dt_s : float
        FDM period (s); every effect's frequency must be at most a quarter of the rate.
    source : str
        Where ``cfg`` came from, named in errors.

    Attributes
    ----------
    offset : (6,) array
        The last step's total pose offset (m, rad; platform frame), the array returned by step.
    parts : (7, 6) array
        Each effect's contribution to it (rows in :data:`EFFECT_NAMES` order).
    active : (7,) bool array
        Whether each effect was active in the last step (excited, or still ringing down).
    intensity : (7,) array
        Each effect's intensity in the last step (events: the largest pulse).
    events : list of (step, effect, detail, intensity)
        Touchdowns (detail: gear slot) and gear kicks (detail: unlock / downlock / uplock).
    """

    needs_inputs = True

    def __init__(self, cfg: EffectsConfig, dt_s: float, source: str = "config/effects.yaml"):
        self.cfg = cfg
        self.dt_s = float(dt_s)
        rate = 1.0 / self.dt_s
        ne = len(EFFECT_NAMES)
        ch_eff, ch_axis, ch_amp, filters = [], [], [], []
        self.ring_steps = np.zeros(ne, np.int64)
        self.enabled = np.zeros(ne, bool)
        for e, name in enumerate(EFFECT_NAMES):
            eff = cfg.effect(name)
            if eff is None or not eff.enabled:
                continue
            if eff.frequency_hz > 0.25 * rate + 1e-9:
                raise ConfigError(f"effects.{name}.frequency_hz: {eff.frequency_hz} Hz is above a quarter of the "
                                  f"FDM rate ({0.25 * rate:g} Hz) ({source})")
            self.enabled[e] = True
            f = _Filter(eff, self.dt_s, name in EVENT_EFFECTS)
            self.ring_steps[e] = f.ring_steps
            for a, ax in enumerate(AXES):
                amp = getattr(eff.amplitude, ax)
                if amp > 0:
                    ch_eff.append(e)
                    ch_axis.append(a)
                    ch_amp.append(eff.gain * amp)
                    filters.append(f)
        self.n_channels = len(ch_eff)
        self.ch_effect = np.array(ch_eff, np.int64)
        self.ch_axis = np.array(ch_axis, np.int64)
        self.ch_amp = np.array(ch_amp, float)
        self.Ad = np.ascontiguousarray(np.array([f.Ad for f in filters]).reshape(-1, 6, 6))
        self.Bd = np.ascontiguousarray(np.array([f.Bd for f in filters]).reshape(-1, 6))
        self.c_disp = np.ascontiguousarray(np.array([f.c_disp for f in filters]).reshape(-1, 6))
        self.c_acc = np.ascontiguousarray(np.array([f.c_acc for f in filters]).reshape(-1, 6))
        self.gear_sign = np.ascontiguousarray(np.array([GEAR_SIGNS[AXES[a]] for a in ch_axis], float).reshape(-1, 3))
        self._noise_ch = [np.flatnonzero(self.ch_effect == e) for e in range(ne)]
        self.params = self._params()
        self.offset = np.zeros(6)
        self.parts = np.zeros((ne, 6))
        self.active = np.zeros(ne, bool)
        self.intensity = np.zeros(ne)
        self._row = np.zeros((1, EffectInputs.SIZE))
        self._xn = np.zeros(6)
        self._noise_effects = [e for e in range(ne) if e not in (1, 5) and len(self._noise_ch[e])]
        # one period's buffers (step): offset, parts, active, intensity, pulses, noise tape
        self._one = (np.zeros((1, 6)), np.zeros((1, ne, 6)), np.zeros((1, ne), bool), np.zeros((1, ne)),
                     np.zeros((1, 5)), np.zeros((ne, 1, 6)), np.zeros((1, 6)))
        self.reset()

    def _params(self) -> np.ndarray:
        """The kernel's parameter vector (cueing._kernels.EFX_* layout)."""
        from motioncue.cueing import _kernels as K

        c = self.cfg
        p = np.zeros(13)
        p[K.EFX_ROUGHNESS] = c.runway.roughness
        p[K.EFX_RUMBLE_REF] = c.runway_rumble.reference_speed_mps if c.runway_rumble else 1.0
        td = c.touchdown_bump
        p[K.EFX_TD_REF] = td.reference_sink_rate_mps if td else 1.0
        p[K.EFX_MIN_AIR] = int(round(td.min_airborne_s / self.dt_s)) if td else 0
        sb = c.stall_buffet
        p[K.EFX_STALL_CFG] = math.radians(sb.alpha_stall_deg) if sb and sb.alpha_stall_deg is not None else -1.0
        p[K.EFX_STALL_DEFAULT] = math.radians(sb.alpha_stall_default_deg) if sb else 1.0
        p[K.EFX_STALL_MARGIN] = math.radians(sb.onset_margin_deg) if sb else 1.0
        p[K.EFX_STALL_VMIN] = sb.min_airspeed_mps if sb else 0.0
        p[K.EFX_FLAP_Q] = c.flap_buffet.reference_qbar_pa if c.flap_buffet else 1.0
        p[K.EFX_SPOILER_Q] = c.spoiler_buffet.reference_qbar_pa if c.spoiler_buffet else 1.0
        p[K.EFX_UNLOCK] = c.gear_kick.unlock_fraction if c.gear_kick else 0.0
        p[K.EFX_RPM_REF] = c.engine_vibration.reference_rpm if c.engine_vibration else 1.0
        p[K.EFX_N2_REF] = c.engine_vibration.reference_n2_pct if c.engine_vibration else 1.0
        return p

    # ------------------------------------------------------------ state
    def reset(self) -> None:
        """Filters at rest, noise streams and event detectors restarted."""
        from motioncue.cueing._kernels import EFX_DET_SIZE

        ne = len(EFFECT_NAMES)
        self.x = np.zeros((self.n_channels, 6))
        self.k = 0
        self.last_excited = np.full(ne, -(1 << 40), np.int64)
        self._rngs = [np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.cfg.seed, e])))
                      for e in range(ne)]
        self._noise = [np.empty((0, 6)) for _ in EFFECT_NAMES]
        self._noise_i = [0] * ne
        self.det = np.zeros(EFX_DET_SIZE)
        self.det[11] = 1.0                     # excite
        self.offset[:] = 0.0
        self.parts[:] = 0.0
        self.active[:] = False
        self.intensity[:] = 0.0
        self.events: list[tuple[int, str, str, float]] = []

    @property
    def excite(self) -> bool:
        """False: inputs no longer excite the filters (a retune lets this generator ring down)."""
        return bool(self.det[11])

    @excite.setter
    def excite(self, on: bool) -> None:
        """Switch the excitation on or off (the filters keep ringing)."""
        self.det[11] = 1.0 if on else 0.0

    def adopt_events(self, other: "EffectsGenerator") -> None:
        """Continue ``other``'s event detectors (weight on wheels, gear motion) and step count: used by a retune."""
        self.k = other.k
        self.det[:11] = other.det[:11]

    def acceleration(self) -> np.ndarray:
        """The effects' commanded acceleration now, per pose axis (m/s^2, rad/s^2): exact, from the filter states.

        The second derivative of the continuous filters' displacement at the last sample
        (``c_acc @ x`` per channel, summed per axis).
        """
        acc = np.zeros(6)
        if self.n_channels:
            np.add.at(acc, self.ch_axis, np.einsum("ij,ij->i", self.c_acc, self.x))
        return acc

    def quiet(self) -> bool:
        """True when every filter state is below 1e-15 (nothing left to ring down)."""
        return not self.x.size or float(np.max(np.abs(self.x))) < 1e-15

    def _noise_tape(self, m: int) -> np.ndarray:
        """(7, m, 6) noise rows for the next ``m`` periods; drawn in fixed blocks, so independent of ``m``."""
        tape = np.zeros((len(EFFECT_NAMES), m, 6))
        for e in self._noise_effects:
            j = 0
            while j < m:
                i = self._noise_i[e]
                buf = self._noise[e]
                if i >= len(buf):
                    buf = self._noise[e] = self._rngs[e].standard_normal((_NOISE_BLOCK, 6))
                    i = 0
                n = min(m - j, len(buf) - i)
                tape[e, j:j + n] = buf[i:i + n]
                self._noise_i[e] = i + n
                j += n
        return tape

    def _record_events(self, pulses: np.ndarray, rows: np.ndarray, k0: int) -> None:
        for i in np.flatnonzero(np.any(pulses[:, :4] != 0.0, axis=1)):
            for g, slot in enumerate(GEAR_SLOTS):
                if pulses[i, g] > 0.0:
                    self.events.append((k0 + int(i), "touchdown_bump", slot, float(pulses[i, g])))
            if pulses[i, 4] == 1.0:
                self.events.append((k0 + int(i), "gear_kick", "unlock", abs(float(pulses[i, 3]))))
            elif pulses[i, 4] == 2.0:
                self.events.append((k0 + int(i), "gear_kick", "downlock" if rows[i, 9] >= 0.5 else "uplock", 1.0))

    # ------------------------------------------------------------ many periods
    def run(self, rows: np.ndarray, acc_out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                               np.ndarray]:
        """Step through ``m`` periods at once: EffectInputs rows (m, 18) in wire order.

        Parameters
        ----------
        rows : (m, 18) array
            :meth:`EffectInputs.to_array` of each period.
        acc_out : (m, 6) array, optional
            Filled with :meth:`acceleration` after each period.

        Returns
        -------
        offsets (m, 6), parts (m, 7, 6), active (m, 7) bool, intensity (m, 7)
            Per period as :attr:`offset`, :attr:`parts`, :attr:`active`, :attr:`intensity` after its step.
        """
        rows = np.ascontiguousarray(rows, float)
        m = rows.shape[0]
        ne = len(EFFECT_NAMES)
        offs, parts = np.zeros((m, 6)), np.zeros((m, ne, 6))
        act, inten = np.zeros((m, ne), bool), np.zeros((m, ne))
        from motioncue.cueing._kernels import effects_run

        pulses = np.zeros((m, 5))
        acc = np.zeros((m, 6)) if acc_out is None else acc_out
        k0 = self.k
        self.k = effects_run(rows, self._noise_tape(m), k0, self.enabled, self.params, self.ch_effect, self.ch_axis,
                             self.ch_amp, self.gear_sign, self.Ad, self.Bd, self.c_disp, self.c_acc, self.x, self._xn,
                             self.ring_steps, self.last_excited, self.det, offs, parts, act, inten, pulses, acc)
        self._record_events(pulses, rows, k0)
        if m:
            self.offset[:], self.parts[:], self.active[:], self.intensity[:] = offs[-1], parts[-1], act[-1], inten[-1]
        return offs, parts, act, inten

    # ------------------------------------------------------------ one period
    def step(self, inputs: EffectInputs) -> np.ndarray:
        """One FDM period: the effects' pose offset (m, rad; platform frame), a view reused between steps.

        Parameters
        ----------
        inputs : EffectInputs
            This sample's FDM inputs (SI).
        """
        from motioncue.cueing._kernels import effects_run

        inputs.to_array(self._row[0])
        offs, parts, act, inten, pulses, tape, acc = self._one
        for e in self._noise_effects:          # this period's noise rows (the same blocks as run())
            i = self._noise_i[e]
            if i >= len(self._noise[e]):
                self._noise[e] = self._rngs[e].standard_normal((_NOISE_BLOCK, 6))
                i = 0
            tape[e, 0] = self._noise[e][i]
            self._noise_i[e] = i + 1
        k0 = self.k
        self.k = effects_run(self._row, tape, k0, self.enabled, self.params, self.ch_effect, self.ch_axis, self.ch_amp,
                             self.gear_sign, self.Ad, self.Bd, self.c_disp, self.c_acc, self.x, self._xn,
                             self.ring_steps, self.last_excited, self.det, offs, parts, act, inten, pulses, acc)
        pl = pulses[0]
        if pl[0] or pl[1] or pl[2] or pl[3]:
            self._record_events(pulses, self._row, k0)
        self.offset[:], self.parts[:], self.active[:], self.intensity[:] = offs[0], parts[0], act[0], inten[0]
        return self.offset


class RetunableEffects:
    """An effects generator whose configuration can be replaced while running, without a jump.

    ``retune(cfg)`` stops exciting the current generator and lets its filters ring down
    (their output decays to nothing on its own) while a new generator of ``cfg`` takes over
    the excitation, continuing the event detectors. Validation is the caller's job.

    Parameters
    ----------
    cfg : EffectsConfig
    dt_s : float
        FDM period (s).
    """

    needs_inputs = True

    def __init__(self, cfg: EffectsConfig, dt_s: float):
        self.dt_s = float(dt_s)
        self.cfg = cfg
        self.active_gen = EffectsGenerator(cfg, dt_s)
        self.ringing: list[EffectsGenerator] = []
        self.offset = np.zeros(6)
        self.parts = np.zeros((len(EFFECT_NAMES), 6))
        self.active = np.zeros(len(EFFECT_NAMES), bool)
        self.intensity = np.zeros(len(EFFECT_NAMES))
        self.retunes = 0

    @property
    def events(self) -> list:
        """The events of the generator in charge (see :class:`EffectsGenerator`)."""
        return self.active_gen.events

    def reset(self) -> None:
        """Back to rest: the current configuration's generator restarted, nothing ringing."""
        self.active_gen.reset()
        self.ringing = []
        self.offset[:] = 0.0

    def retune(self, cfg: EffectsConfig, source: str = "config/effects") -> None:
        """Switch to ``cfg``: the old generator rings down unexcited, the new one takes over."""
        new = EffectsGenerator(cfg, self.dt_s, source)
        new.adopt_events(self.active_gen)
        self.active_gen.excite = False
        self.ringing.append(self.active_gen)
        self.active_gen = new
        self.cfg = cfg
        self.retunes += 1

    def step(self, inputs: EffectInputs) -> np.ndarray:
        """The summed offset of the generator in charge and those ringing down (see :meth:`EffectsGenerator.step`)."""
        g = self.active_gen
        self.offset[:] = g.step(inputs)
        self.parts[:] = g.parts
        self.active[:] = g.active
        self.intensity[:] = g.intensity
        keep = []
        for old in self.ringing:
            self.offset += old.step(inputs)
            self.parts += old.parts
            self.active |= old.active
            if not old.quiet():
                keep.append(old)
        self.ringing = keep
        return self.offset


def add_effect(pose: np.ndarray, effect: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out = pose + effect`` per axis, keeping ``pose``'s exact value (also -0.0) where the effect is 0.

    Mirrors the fused kernel (flight._fused.cue_chunk): with every effect zero the clamp's
    request is bit for bit the washout's pose, so runs without effects are unchanged.
    """
    for i in range(6):
        out[i] = pose[i] + effect[i] if effect[i] != 0.0 else pose[i]
    return out


__all__ = ["AXES", "EFFECT_NAMES", "EVENT_EFFECTS", "EffectsConfig", "EffectsGenerator", "RetunableEffects",
           "add_effect", "band_filter", "default_effects_path", "load_effects_config"]
