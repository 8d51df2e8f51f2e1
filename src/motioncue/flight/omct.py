"""``motioncue omct``: the Objective Motion Cueing Test (ICAO 9625, Attachment F), in simulation.

The OMCT measures the frequency response of the WHOLE motion-cueing chain: here the washout,
the workspace clamp, inverse kinematics, the reference shaper, the tracking controller and
the simulated plant, observed through forward kinematics of the plant's leg lengths at the
pilot's head (``head_position_m`` of config/perception.yaml). Sinusoidal aircraft motion
(no JSBSim) enters the washout's input at the FDM rate; the same in-process chain as
``motioncue fly --fast`` runs it (:func:`motioncue.pipeline.fly` on a synthetic motion
source); gain and phase of the fundamental are fitted in steady state.

Ten tests (docs/omct.md: definitions, sources, what is unverified), in aircraft body axes
(x fwd, y right, z down) for input and output alike:

- direct: ``pitch``, ``roll``, ``yaw`` (simulator rotation / aircraft rotation), ``surge``,
  ``sway``, ``heave`` (simulator specific force / aircraft specific force, deviations from
  the resting 1 g);
- cross-coupling: ``pitch_to_surge``, ``roll_to_sway`` (simulator specific force per
  aircraft rotation, (m/s^2)/rad), ``surge_to_pitch``, ``sway_to_roll`` (simulator rotation
  per aircraft specific force, rad/(m/s^2)).

Rotation tests rotate the aircraft about the pilot's head with its specific force held at
the trimmed 1 g (in flight, lift and thrust rotate with the aircraft); specific-force tests
add a sinusoid to one axis of it with no rotation. Twelve frequencies 10^(k/5 - 1) rad/s,
k = 0..11 (0.100 ... 15.85 rad/s). Input amplitude: the standard's amplitudes were not found
in any source available here, so each input clears its perception threshold (config/
perception.yaml) by :data:`AMPLITUDE_OVER_THRESHOLD`: angular-rate amplitude for rotations,
specific-force amplitude for translations, the same at every frequency.
"""

from __future__ import annotations

import math
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncue.cueing.fdm import FDM_DT_S
from motioncue.flight.plots import pyplot, save_figure
from motioncue.flight.selection import select_platform, select_washouts
from motioncue.flight.workers import completed, progress_bar

FREQUENCIES_RAD_S = tuple(10.0 ** (k / 5.0 - 1.0) for k in range(12))
DT_FDM_S = FDM_DT_S             # the shipped scenarios' FDM step (1/120 s)
AMPLITUDE_OVER_THRESHOLD = 1.25  # input amplitude / perception threshold
SETTLE_MIN_S = 30.0             # at least this long (and one period) before measuring
MEASURE_MIN_S = 2.0             # measure at least two periods and at least this long
BODY_SIGN = np.array([1.0, -1.0, -1.0])   # cabin axes (x fwd, y left, z up) <-> body axes (z down)
AXIS_ROT = ("roll", "pitch", "yaw")
AXIS_F = ("x", "y", "z")


@dataclass(frozen=True)
class OmctTest:
    """One OMCT test: a sinusoidal input on one aircraft axis, one simulator output.

    Attributes
    ----------
    name : str
        Test name (``pitch``, ``surge_to_pitch``, ...).
    input_kind, output_kind : str
        ``"rotation"`` (angle, rad) or ``"specific_force"`` (deviation from 1 g, m/s^2).
    input_axis, output_axis : int
        Body axis 0, 1, 2 (x/roll, y/pitch, z/yaw; body axes x fwd, y right, z down).
    """

    name: str
    input_kind: str
    input_axis: int
    output_kind: str
    output_axis: int

    def label(self, kind: str, axis: int, who: str) -> str:
        """``who.<axis>_rad`` (rotation) or ``who.f_<axis>_mps2`` (specific force), body axes."""
        return f"{who}.{AXIS_ROT[axis]}_rad" if kind == "rotation" else f"{who}.f_{AXIS_F[axis]}_mps2"

    @property
    def input(self) -> str:
        """The JSON ``input`` label, e.g. ``aircraft.pitch_rad``."""
        return self.label(self.input_kind, self.input_axis, "aircraft")

    @property
    def output(self) -> str:
        """The JSON ``output`` label, e.g. ``simulator.f_x_mps2``."""
        return self.label(self.output_kind, self.output_axis, "simulator")

    @property
    def gain_unit(self) -> str:
        """Unit of the gain: ``1``, ``(m/s^2)/rad`` or ``rad/(m/s^2)``."""
        if self.input_kind == self.output_kind:
            return "1"
        return "(m/s^2)/rad" if self.input_kind == "rotation" else "rad/(m/s^2)"


TESTS = (
    OmctTest("pitch", "rotation", 1, "rotation", 1),
    OmctTest("roll", "rotation", 0, "rotation", 0),
    OmctTest("yaw", "rotation", 2, "rotation", 2),
    OmctTest("surge", "specific_force", 0, "specific_force", 0),
    OmctTest("sway", "specific_force", 1, "specific_force", 1),
    OmctTest("heave", "specific_force", 2, "specific_force", 2),
    OmctTest("pitch_to_surge", "rotation", 1, "specific_force", 0),
    OmctTest("roll_to_sway", "rotation", 0, "specific_force", 1),
    OmctTest("surge_to_pitch", "specific_force", 0, "rotation", 1),
    OmctTest("sway_to_roll", "specific_force", 1, "rotation", 0),
)
TEST_NAMES = tuple(t.name for t in TESTS)


def input_amplitude(test: OmctTest, perception) -> float:
    """Input amplitude: rad/s of angular rate (rotation) or m/s^2 of specific force.

    Parameters
    ----------
    test : OmctTest
    perception : PerceptionConfig
        Its thresholds (rate in deg/s, specific force in m/s^2) set the amplitude.
    """
    if test.input_kind == "rotation":
        thr = math.radians(getattr(perception.threshold_rate_deg_s, AXIS_ROT[test.input_axis]))
    else:
        thr = getattr(perception.threshold_specific_force_mps2, AXIS_F[test.input_axis])
    return AMPLITUDE_OVER_THRESHOLD * thr


def schedule(w_rad_s: float, settle_min_s: float = SETTLE_MIN_S, measure_min_s: float = MEASURE_MIN_S):
    """(settle_s, measure_s, fade_s) for one frequency: whole periods, the input faded in over fade_s."""
    period = 2 * math.pi / w_rad_s
    settle = math.ceil(max(settle_min_s, period) / period - 1e-9) * period
    measure = max(2, math.ceil(measure_min_s / period - 1e-9)) * period
    return settle, measure, 0.5 * settle


class SampledMotion:
    """A motion source with :class:`~motioncue.fdm.FlightDynamics`' interface, from arrays.

    Parameters
    ----------
    name : str
        Reported as the scenario name.
    f_pilot_body_mps2, omega_body_rad_s : (N, 3) arrays
        Specific force at the pilot (body axes, gravity included: at rest f_z = -g) and
        body angular rate, sampled every ``dt_s`` from t = 0.
    dt_s : float
        Sample period (s).
    """

    def __init__(self, name: str, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray, dt_s: float):
        from motioncue.cueing.fdm import AircraftState, Scenario

        self.scenario = Scenario(name, Path("-"), "synthetic OMCT input", "omct")
        self.f = np.asarray(f_pilot_body_mps2, float)
        self.w = np.asarray(omega_body_rad_s, float)
        self.dt_s = float(dt_s)
        self.end_time_s = (len(self.f) - 1) * self.dt_s
        self.state = AircraftState()
        self._k = 0

    def reset(self) -> None:
        """Back to the first sample."""
        self._k = 0

    def step(self):
        """The next sample (an :class:`~motioncue.cueing.fdm.AircraftState`, reused), or None at the end."""
        k = self._k
        if k >= len(self.f):
            return None
        s = self.state
        s.t_s = k * self.dt_s
        s.f_pilot_body_mps2[:] = self.f[k]
        s.omega_body_rad_s[:] = self.w[k]
        s.on_ground = False
        self._k = k + 1
        return s

    def close(self) -> None:
        """Nothing to release."""


def input_signals(test: OmctTest, w_rad_s: float, amplitude: float, n: int, dt_s: float, fade_s: float, g: float):
    """Aircraft motion for one test and frequency: (t, f_body (n, 3), omega_body (n, 3), u).

    ``u`` is the input signal itself on ``t``: the angular RATE about the test axis
    (rotation tests, its angle being amplitude/w sin(w t) once faded in) or the
    specific-force deviation on the test axis.
    """
    t = np.arange(n) * dt_s
    x = np.clip(t / fade_s, 0.0, 1.0)
    ramp = 0.5 * (1.0 - np.cos(np.pi * x))
    dramp = np.where(t < fade_s, 0.5 * np.pi / fade_s * np.sin(np.pi * x), 0.0)
    f = np.zeros((n, 3))
    f[:, 2] = -g
    om = np.zeros((n, 3))
    if test.input_kind == "rotation":
        a_angle = amplitude / w_rad_s
        u = a_angle * (dramp * np.sin(w_rad_s * t) + ramp * w_rad_s * np.cos(w_rad_s * t))
        om[:, test.input_axis] = u
    else:
        u = amplitude * ramp * np.sin(w_rad_s * t)
        f[:, test.input_axis] += u
    return t, f, om, u


def fundamental(t: np.ndarray, y: np.ndarray, w_rad_s: float) -> tuple[complex, float]:
    """Least-squares phasor Y of y(t) ~ c + Re(Y e^{j w t}); also the residual RMS."""
    A = np.column_stack([np.ones_like(t), np.cos(w_rad_s * t), np.sin(w_rad_s * t)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    return complex(coef[1], -coef[2]), float(np.sqrt(np.mean(resid ** 2)))


def relative_uncertainty(t: np.ndarray, y: np.ndarray, w_rad_s: float) -> float | None:
    """Half the difference of the phasors fitted on the two halves of the window, over |Y|.

    A steady-state fundamental is the same in both halves; noise, a transient that has not
    died out or a drifting limit make them differ. For white noise of RMS sigma this is, on
    average, 1.25 sigma sqrt(2 / n) / |Y| (a Rayleigh mean), the 1-sigma error of the fit.
    ``None`` when the fundamental is 0.
    """
    Y, _ = fundamental(t, y, w_rad_s)
    if abs(Y) == 0:
        return None
    half = t < 0.5 * (t[0] + t[-1])
    Y1, _ = fundamental(t[half], y[half], w_rad_s)
    Y2, _ = fundamental(t[~half], y[~half], w_rad_s)
    return abs(Y1 - Y2) / (2 * abs(Y))


def _output_signal(test: OmctTest, df_cabin: np.ndarray, w_cabin: np.ndarray) -> np.ndarray:
    """The test's output signal in body axes: rate (rotation) or specific-force deviation."""
    i = test.output_axis
    src = w_cabin if test.output_kind == "rotation" else df_cabin
    return BODY_SIGN[i] * src[:, i]


def _phasor_as(kind: str, Y: complex, w: float) -> complex:
    """Rate phasors of rotations become angle phasors (divide by j w); forces stay."""
    return Y / (1j * w) if kind == "rotation" else Y


@dataclass(frozen=True)
class _Job:
    test: str
    k: int
    w: float
    platform_spec: str | None
    washout_path: str
    settle_min_s: float
    measure_min_s: float
    amplitude_scale: float


def _run_one(job: _Job) -> dict:
    """Worker: one test at one frequency through the whole chain; phasors and limit flags."""
    from motioncue.cueing.perception import load_perception, simulator_motion
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import count_limit_violations, fly

    test = TESTS[TEST_NAMES.index(job.test)]
    rig = select_platform(job.platform_spec)
    d, pl = rig.design, rig.platform
    wcfg = load_washout_config(job.washout_path)
    pcfg = load_perception(rig.perception_path)
    g = wcfg.g_mps2
    w = job.w
    dt = DT_FDM_S
    settle, measure, fade = schedule(w, job.settle_min_s, job.measure_min_s)
    n = math.ceil((settle + measure) / dt) + 2
    amp = input_amplitude(test, pcfg) * job.amplitude_scale
    t, f, om, u = input_signals(test, w, amp, n, dt, fade, g)
    res = fly(SampledMotion(f"omct_{test.name}", f, om, dt), make_washout(wcfg, dt, pl), d, pl, **rig.fly_kwargs())
    t_end = settle + measure
    head = np.asarray(pcfg.head_position_m, float)
    # commanded: the clamped pose at the FDM rate (what IK and the controller are asked for)
    win = (res.t >= settle - 1e-9) & (res.t < t_end - 1e-9)
    ki = np.flatnonzero(win)
    k0, k1 = max(ki[0] - 1, 0), min(ki[-1] + 2, len(res.t))
    df_c, w_c = simulator_motion(pl.neutral_abs + res.pose_cmd[k0:k1], dt, head, g)
    sl = slice(ki[0] - k0, ki[-1] - k0 + 1)
    y_cmd = _output_signal(test, df_c, w_c)[sl]
    Y_cmd, _ = fundamental(res.t[ki], y_cmd, w)
    # achieved: forward kinematics of the plant's legs at the control rate
    tc = res.t[0] + np.arange(1, len(res.leg_true_ctrl) + 1) * res.T_ctrl
    ci = np.flatnonzero((tc >= settle - 1e-9) & (tc < t_end - 1e-9))
    c0, c1 = max(ci[0] - 1, 0), min(ci[-1] + 2, len(tc))
    idx = np.clip(np.searchsorted(res.t, tc[c0:c1]), 0, len(res.t) - 1)
    poses, fk_res = pl.joints.forward_batch(res.leg_true_ctrl[c0:c1], pl.neutral_abs + res.pose_cmd[idx], tol_m=1e-13)
    df_a, w_a = simulator_motion(poses, res.T_ctrl, head, g)
    y_ach = _output_signal(test, df_a, w_a)[ci[0] - c0: ci[-1] - c0 + 1]
    Y_ach, resid = fundamental(tc[ci], y_ach, w)
    U, _ = fundamental(t[ki], u[ki], w)
    Uc = _phasor_as(test.input_kind, U, w)
    H_ach = _phasor_as(test.output_kind, Y_ach, w) / Uc
    H_cmd = _phasor_as(test.output_kind, Y_cmd, w) / Uc
    # limits that acted in the measurement window: workspace clamp, voltage saturation
    limits = sorted({name for lim in (res.clamp_limits[i] for i in ki) if lim for name in lim.split("|")})
    vmax = d.config.voltage_limit_v
    if np.any(np.abs(res.u_ctrl[ci]) >= vmax * (1 - 1e-9)):
        limits.append("voltage_saturation")
    limits += shaper_limits(d, pl, res.t[ki], res.leg_target[ki], w)
    viol = count_limit_violations(res, pl, vmax)
    return {"test": job.test, "k": job.k, "w": w, "H": H_ach, "H_cmd": H_cmd, "limits": limits,
            "distortion": resid / abs(Y_ach) if abs(Y_ach) > 0 else None,
            "uncertainty": relative_uncertainty(tc[ci], y_ach, w),
            "limit_violations": viol["total"],
            "amplitude": amp, "settle_s": settle, "measure_s": measure, "fk_max_residual_m": float(np.max(fk_res)),
            "wall_time_s": res.wall_time_s}


def shaper_limits(d, pl, t: np.ndarray, leg_target_m: np.ndarray, w_rad_s: float) -> list[str]:
    """Reference-shaper limits the sinusoid asks to exceed: ``shaper_speed``, ``shaper_accel``.

    The shaper (:mod:`motioncue.shaping`) turns the leg targets into references within the
    leg speed, leg acceleration and acceleration-voltage budget; it moves in time-optimal
    steps, so it is never idle, but as long as the fundamental of the targets needs less
    speed and acceleration than it allows, the references follow. This reports where the
    fundamental's peak speed ``w |L|``, acceleration ``w^2 |L|`` (per leg) or acceleration
    voltage ``|M_acc a(t)|_inf`` (over a period) is beyond the shaper's limits.
    """
    from motioncue.control.loop import make_shaper

    sp = d.config.reference_shaping
    sh = make_shaper(pl, d.T, pl.neutral_lengths_m, sp.max_speed_mps, sp.max_accel_mps2)
    L = np.array([fundamental(t, leg_target_m[:, i], w_rad_s)[0] for i in range(leg_target_m.shape[1])])
    out = []
    if np.max(np.abs(L)) * w_rad_s > sh.vmax:
        out.append("shaper_speed")
    th = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    acc = np.real(-(w_rad_s ** 2) * L[None, :] * np.exp(1j * th)[:, None])      # (64, 6) leg accelerations
    over_v = sh.Macc is not None and np.isfinite(sh.vbudget) and np.max(np.abs(acc @ sh.Macc.T)) > sh.vbudget
    if np.max(np.abs(acc)) > sh.amax or over_v:
        out.append("shaper_accel")
    return out


def _unwrap_deg(phase_rad: np.ndarray) -> np.ndarray:
    p = np.unwrap(phase_rad)
    p -= 2 * np.pi * np.round(p[0] / (2 * np.pi))
    return np.rad2deg(p)


def controller_bandwidth_rad_s(d) -> float:
    """The slowest requested closed-loop pole of the leg loops (rad/s): the loop's bandwidth."""
    return float(min(abs(p) for p in d.config.poles_per_output_rad_s))


@dataclass(frozen=True)
class _Plan:
    """A checked OMCT run: the tests, the rig and washout chosen, one job per test and frequency."""

    names: list[str]
    rig: object
    wo: object
    jobs: list[_Job]


def _plan(platform: str | None, washout: str | Path | None, tests, frequencies, settle_min_s: float,
          measure_min_s: float, amplitude_scale: float) -> _Plan:
    """Check the selection (ConfigError naming what is wrong); the jobs, longest first."""
    from motioncue.errors import ConfigError

    names = list(TEST_NAMES) if tests is None else list(tests)
    if not names:
        raise ConfigError("--test: empty selection (give at least one test, or none for all ten)")
    for nm in names:
        if nm not in TEST_NAMES:
            raise ConfigError(f"--test: unknown OMCT test {nm!r}: tests are {', '.join(TEST_NAMES)}")
    freqs = list(FREQUENCIES_RAD_S if frequencies is None else frequencies)
    if not freqs or any(not (f > 0 and math.isfinite(f)) for f in freqs):
        raise ConfigError(f"frequencies must be a non-empty list of positive rad/s, got {freqs}")
    rig = select_platform(platform)
    choice = rig.choice
    wo = select_washouts(None if washout is None else [washout], platforms=[choice.spec])[0].for_platform(choice.spec)
    if not (amplitude_scale > 0 and math.isfinite(amplitude_scale)):
        raise ConfigError(f"amplitude scale must be a positive number, got {amplitude_scale}")
    jobs = [_Job(nm, k, float(w), choice.spec, wo.path, settle_min_s, measure_min_s, float(amplitude_scale))
            for nm in names for k, w in enumerate(freqs)]
    jobs.sort(key=lambda j: -j.w ** -1)       # longest (lowest frequency) first
    return _Plan(names, rig, wo, jobs)


def _test_result(nm: str, out: list[dict]) -> dict:
    """One test's entry of omct.json from its runs at every frequency."""
    test = TESTS[TEST_NAMES.index(nm)]
    rs = sorted((r for r in out if r["test"] == nm), key=lambda r: r["k"])
    H = np.array([r["H"] for r in rs])
    Hc = np.array([r["H_cmd"] for r in rs])
    ratio = H / np.where(Hc == 0, np.nan, Hc)
    lag = -_unwrap_deg(np.angle(ratio))
    return {
        "name": nm, "input": test.input, "output": test.output, "gain_unit": test.gain_unit,
        "input_amplitude": rs[0]["amplitude"],
        "input_amplitude_unit": "rad/s (angular rate)" if test.input_kind == "rotation" else "m/s^2",
        "frequencies_rad_s": [r["w"] for r in rs],
        "gain": np.abs(H).tolist(), "phase_deg": _unwrap_deg(np.angle(H)).tolist(),
        "limits_hit": [bool(r["limits"]) for r in rs], "limits": [r["limits"] for r in rs],
        "commanded_gain": np.abs(Hc).tolist(), "commanded_phase_deg": _unwrap_deg(np.angle(Hc)).tolist(),
        "platform_gain": np.abs(ratio).tolist(), "extra_phase_lag_deg": lag.tolist(),
        "distortion": [r["distortion"] for r in rs], "uncertainty": [r["uncertainty"] for r in rs],
        "limit_violations": [r["limit_violations"] for r in rs],
        "fk_max_residual_m": max(r["fk_max_residual_m"] for r in rs),
    }


def _write(final: Path, report: dict, plots: bool, t0: float) -> dict:
    """Write omct.json (and the Bode figures) into ``final`` atomically; the report, cleaned."""
    from motioncue.io import atomic_write_json, staged_dir

    results = report["tests"]
    with staged_dir(final) as stage:
        files = [str(final / "omct.json")]
        if plots:
            figs = [bode_figure(stage, r, report) for r in results] + [overview_figure(stage, results, report)]
            files += [str(final / Path(p).name) for p in figs]
        report["wall_time_s"] = time.perf_counter() - t0
        report["files"] = files
        atomic_write_json(stage / "omct.json", _clean(report))
    return _clean(report)


def run_omct(platform: str | None = None, washout: str | Path | None = None, out_dir: str | Path = "out/omct", *,
             tests=None, frequencies=None, workers: int | None = None, progress: bool = False, plots: bool = True,
             settle_min_s: float = SETTLE_MIN_S, measure_min_s: float = MEASURE_MIN_S,
             amplitude_scale: float = 1.0) -> dict:
    """Run the OMCT tests; write omct.json and the Bode figures into ``out_dir``.

    Parameters
    ----------
    platform : str, optional
        Platform specification (:func:`~motioncue.flight.selection.select_platform`).
    washout : path, optional
        Washout YAML (default: config/washout/classical.yaml).
    out_dir : path
        Output folder, written atomically.
    tests : list of str, optional
        Test names (default: all ten, :data:`TEST_NAMES`).
    frequencies : list of float, optional
        Frequencies in rad/s (default: the twelve of :data:`FREQUENCIES_RAD_S`).
    workers : int, optional
        Worker processes (default: one per core).
    progress : bool
        Progress bar on a terminal.
    plots : bool
        Write one Bode figure per test and the overview.
    settle_min_s, measure_min_s : float
        Settling time before the measurement window, and its least length (s).
    amplitude_scale : float
        Multiplies every input amplitude (1.0: the amplitude rule of the module docstring).

    Returns
    -------
    dict
        omct.json: ``tests`` (each {name, input, output, frequencies_rad_s, gain,
        phase_deg, limits_hit, ...}), the platform, washout and settings.
    """
    t0 = time.perf_counter()
    plan = _plan(platform, washout, tests, frequencies, settle_min_s, measure_min_s, amplitude_scale)
    rig, wo, jobs = plan.rig, plan.wo, plan.jobs
    choice, d = rig.choice, rig.design
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    bar = progress_bar(progress, len(jobs), "run")
    try:
        out = [r for _, r in completed(_run_one, jobs, n_workers, bar)]
    finally:
        if bar is not None:
            bar.close()
    results = [_test_result(nm, out) for nm in plan.names]
    report = {"platform": choice.name, "platform_source": choice.source, "washout": wo.name, "washout_config": wo.path,
              "fdm_rate_hz": 1.0 / DT_FDM_S, "control_rate_hz": 1.0 / d.T,
              "controller_bandwidth_rad_s": controller_bandwidth_rad_s(d),
              "amplitude_rule": f"{AMPLITUDE_OVER_THRESHOLD} x the perception threshold of the input axis "
                                "(config/perception.yaml): angular rate for rotations, specific force for translations",
              "amplitude_scale": amplitude_scale, "head_position_m": list(load_perception_head(rig.perception_path)),
              "settle_min_s": settle_min_s, "measure_min_s": measure_min_s, "workers": n_workers, "tests": results}
    return _write(Path(out_dir), report, plots, t0)


def load_perception_head(path: str | None = None) -> np.ndarray:
    """The pilot's head in the platform frame (m), from a perception YAML (default config/perception.yaml)."""
    from motioncue.cueing.perception import load_perception

    return np.asarray(load_perception(path).head_position_m, float)


def _clean(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.floating):
        return _clean(float(x))
    return x


def _bode_axes(ax_g, ax_p, r: dict, commanded: bool = True) -> None:
    w = np.array(r["frequencies_rad_s"])
    hit = np.array(r["limits_hit"], bool)
    ax_g.loglog(w, r["gain"], "o-", ms=4, label="achieved (FK of the plant)")
    ax_p.semilogx(w, r["phase_deg"], "o-", ms=4)
    if commanded:
        ax_g.loglog(w, r["commanded_gain"], "s--", ms=3, lw=0.9, label="commanded (washout + clamp)")
        ax_p.semilogx(w, r["commanded_phase_deg"], "s--", ms=3, lw=0.9)
    if hit.any():
        ax_g.loglog(w[hit], np.array(r["gain"])[hit], "x", color="red", ms=9, mew=2, label="a limit acted")
        ax_p.semilogx(w[hit], np.array(r["phase_deg"])[hit], "x", color="red", ms=9, mew=2)
    unc = np.array([np.inf if u is None else u for u in r.get("uncertainty", [0.0] * len(w))]) > 0.05
    if unc.any():
        ax_g.loglog(w[unc], np.array(r["gain"])[unc], "o", mfc="none", mec="0.4", ms=11, label="fit uncertainty > 5 %")
        ax_p.semilogx(w[unc], np.array(r["phase_deg"])[unc], "o", mfc="none", mec="0.4", ms=11)
    for a in (ax_g, ax_p):
        a.grid(alpha=0.3, which="both")


def bode_figure(out: Path, r: dict, report: dict) -> str:
    """omct_<test>.png: gain, phase and the platform's extra phase lag against frequency."""
    plt = pyplot()
    fig, (ag, ap, al) = plt.subplots(3, 1, figsize=(7, 8.5), sharex=True, constrained_layout=True)
    _bode_axes(ag, ap, r)
    w = np.array(r["frequencies_rad_s"])
    al.semilogx(w, r["extra_phase_lag_deg"], "o-", ms=4, color="tab:purple")
    al.axvline(report["controller_bandwidth_rad_s"], color="0.5", ls=":", lw=1)
    al.grid(alpha=0.3, which="both")
    ag.set_ylabel(f"gain ({r['gain_unit']})")
    ap.set_ylabel("phase (deg)")
    al.set_ylabel("extra lag of IK +\ncontroller + plant (deg)")
    al.set_xlabel("frequency (rad/s)")
    ag.legend(fontsize=8)
    ag.set_title(f"OMCT {r['name']}: {r['output']} / {r['input']}\n{report['platform']} with {report['washout']}; "
                 f"input {r['input_amplitude']:.3g} {r['input_amplitude_unit']}", fontsize=10)
    p = Path(out) / f"omct_{re.sub(r'[^A-Za-z0-9_]+', '_', r['name'])}.png"
    return save_figure(fig, p, 100)


def overview_figure(out: Path, results: list[dict], report: dict) -> str:
    """omct_overview.png: every test's gain and phase, direct tests above, cross-couplings below."""
    plt = pyplot()
    direct = [r for r in results if "_to_" not in r["name"]]
    cross = [r for r in results if "_to_" in r["name"]]
    ncol = max(len(direct), len(cross), 1)
    nrow = 2 * (bool(direct) + bool(cross))
    fig, axs = plt.subplots(nrow, ncol, figsize=(2.9 * ncol, 2.3 * nrow), constrained_layout=True, squeeze=False)
    row = 0
    for group in (direct, cross):
        if not group:
            continue
        for c in range(ncol):
            if c >= len(group):
                axs[row, c].axis("off")
                axs[row + 1, c].axis("off")
                continue
            r = group[c]
            _bode_axes(axs[row, c], axs[row + 1, c], r)
            axs[row, c].set_title(f"{r['name']} ({r['gain_unit']})", fontsize=9)
            axs[row + 1, c].set_xlabel("rad/s", fontsize=8)
        axs[row, 0].set_ylabel("gain")
        axs[row + 1, 0].set_ylabel("phase (deg)")
        row += 2
    axs[0, 0].legend(fontsize=6)
    fig.suptitle(f"OMCT, {report['platform']} with {report['washout']}: achieved (solid) and commanded (dashed)")
    p = Path(out) / "omct_overview.png"
    return save_figure(fig, p, 90)


__all__ = [
    "FREQUENCIES_RAD_S",
    "TESTS",
    "TEST_NAMES",
    "OmctTest",
    "SampledMotion",
    "controller_bandwidth_rad_s",
    "fundamental",
    "input_amplitude",
    "input_signals",
    "relative_uncertainty",
    "run_omct",
    "schedule",
    "shaper_limits",
]
