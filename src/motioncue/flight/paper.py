"""The seed paper's three experiments (section 3, Figs. 4-9), in two modes.

Each run: pose -> inverse kinematics -> six leg-length references -> eigenstructure
controller -> simulated plant, from rest. Experiment 1 starts parked (all legs at
minimum length plus the park margin) and goes to dz = 300 mm, the neutral pose; as the
paper says, that pose "will serve as the initial condition" of experiments 2 and 3, so
they start at neutral (``start_parked=True``: parked like experiment 1).

``paper``      linear, unsaturated, full-state feedback, reference steps (as the paper).
``saturated``  +-12 V with direction-preserving anti-windup, shaped references, the Kalman
               observer on leg-length measurements, and the target governed by the static
               workspace clamp (stroke, joints, clearance and the hold voltage the model
               needs at that pose).

``plant_error`` runs either mode on a plant that differs from the design model
(:class:`motioncue.control.plant.PlantError`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncue.control.controller import Design, design
from motioncue.control.plant import PlantError
from motioncue.stewart.geometry import Platform
from motioncue.control.loop import ControlLoop
from motioncue.stewart.workspace import WorkspaceClamp

D2R = np.pi / 180.0


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments.

    Attributes
    ----------
    name, title : str
    pose_abs : 6-tuple
        Target pose of M in F: x, y, z (m), roll, pitch, yaw (rad).
    start : "parked" or "neutral"
        Where it starts by default.
    """

    name: str
    title: str
    pose_abs: tuple[float, float, float, float, float, float]
    start: str = "neutral"


EXPERIMENTS = (
    Experiment("exp1_heave", "dz = 300 mm", (0.0, 0.0, 0.300, 0.0, 0.0, 0.0), start="parked"),
    Experiment("exp2_pitch", "dz = 300 mm, pitch 30 deg", (0.0, 0.0, 0.300, 0.0, 30 * D2R, 0.0)),
    Experiment("exp3_combined", "dx = dy = 20 mm, dz = 300 mm, roll 10, pitch 20, yaw 30 deg",
               (0.020, 0.020, 0.300, 10 * D2R, 20 * D2R, 30 * D2R)),
)

#: default durations (s) per mode
DURATION_S = {"paper": 8.0, "saturated": 25.0}


def _loop_and_target(exp: Experiment, mode: str, d: Design, pl: Platform, plant_error: PlantError | None,
                     physical) -> tuple[ControlLoop, np.ndarray, list[str], float]:
    """The mode's control loop and commanded pose offset, with the limits and fraction that governed it."""
    if mode == "paper":
        cfg = d.config.model_copy(update={"voltage_limit_v": float("inf")})
        dd = design(d.model, cfg)
        loop = ControlLoop(dd, pl, use_observer=False, shaping=False, sensor_noise_m=0.0, plant_error=plant_error,
                           physical=physical)
        return loop, np.asarray(exp.pose_abs) - pl.neutral_abs, [], 1.0
    if mode == "saturated":
        loop = ControlLoop(d, pl, sensor_noise_m=0.0, plant_error=plant_error, physical=physical)
        clamp = WorkspaceClamp(pl, d.T)
        target_off, limits, governed_scale = clamp.clamp_static(np.asarray(exp.pose_abs) - pl.neutral_abs)
        return loop, target_off, limits, governed_scale
    raise ValueError(f"unknown mode {mode!r}: expected 'paper' or 'saturated'")


@dataclass
class _Log:
    """What a run logged: every ``log_every`` periods' time, lengths, references and voltages, and the peak."""

    t: np.ndarray
    L: np.ndarray
    R: np.ndarray
    U: np.ndarray
    peak_u: float = 0.0
    R_full: np.ndarray | None = None
    U_full: np.ndarray | None = None


def _simulate(loop: ControlLoop, L_cmd: np.ndarray, N: int, log_every: int, keep_full_rate: bool) -> _Log:
    """Step the loop N periods towards ``L_cmd``, logging every ``log_every`` (and every period if asked)."""
    nlog = N // log_every + 1
    log = _Log(np.empty(nlog), np.empty((nlog, 6)), np.empty((nlog, 6)), np.empty((nlog, 6)))
    if keep_full_rate:
        log.R_full = np.empty((N, 6))
        log.U_full = np.empty((N, 6))
    j = 0
    for k in range(N + 1):
        if k % log_every == 0:
            log.t[j] = k * loop.T
            log.L[j] = loop.plant.leg_lengths_m
            log.R[j] = loop.r + loop.neutral
            log.U[j] = loop.u
            j += 1
        if k == N:
            break
        u = loop.step(L_cmd)
        if keep_full_rate:
            log.R_full[k] = loop.r + loop.neutral
            log.U_full[k] = u
        log.peak_u = max(log.peak_u, float(np.max(np.abs(u))))
    return log


def _settling_time(t_log: np.ndarray, err: np.ndarray) -> float:
    """When the length errors last enter the 2 % band of the first error (1e-4 m at least); NaN if never."""
    e0 = np.max(np.abs(err[0]))
    band = max(0.02 * e0, 1e-4)
    outside = np.flatnonzero(np.max(np.abs(err), axis=1) > band)
    return float(t_log[outside[-1] + 1]) if outside.size and outside[-1] + 1 < len(t_log) else (0.0 if not outside.size else float("nan"))


def run_experiment(exp: Experiment, mode: str, d: Design, pl: Platform, duration_s: float | None = None,
                   log_every: int = 10, plant_error: PlantError | None = None, start_parked: bool = False,
                   keep_full_rate: bool = False, physical=None) -> dict:
    """Run one experiment; returns metrics and the logged time series.

    Parameters
    ----------
    exp : Experiment
    mode : "paper" or "saturated"
    d : Design
    pl : Platform
    duration_s : float, optional
        Default :data:`DURATION_S` of the mode.
    log_every : int
        Log every this many control periods (the ``_series`` arrays).
    plant_error : PlantError, optional
        The plant differs from the design model.
    start_parked : bool
        Start every experiment parked (default: experiment 1 parked, 2 and 3 at neutral).
    keep_full_rate : bool
        Also return the shaped references and voltages of every period (``_series["r_full_m"]``,
        ``["u_full_v"]``).
    physical : PhysicalPlatform, optional
        Simulate the nonlinear plant of this physical description (``plant: nonlinear`` profiles).
    """
    loop, target_off, limits, governed_scale = _loop_and_target(exp, mode, d, pl, plant_error, physical)
    duration_s = duration_s or DURATION_S[mode]
    start = "parked" if start_parked else exp.start
    L0 = pl.parked_lengths_m if start == "parked" else pl.neutral_lengths_m
    L_ik = pl.joints.lengths(np.asarray(exp.pose_abs)[None])[0]
    L_cmd = pl.joints.lengths((pl.neutral_abs + target_off)[None])[0]
    loop.reset(L0)
    log = _simulate(loop, L_cmd, int(round(duration_s / loop.T)), log_every, keep_full_rate)
    err = log.L - L_ik
    series = {"t_s": log.t, "L_m": log.L, "r_m": log.R, "u_v": log.U, "L_ik_m": L_ik, "L_cmd_m": L_cmd}
    if keep_full_rate:
        series.update(r_full_m=log.R_full, u_full_v=log.U_full, L0_m=L0)
    return {
        "name": exp.name,
        "title": exp.title,
        "mode": mode,
        "start": start,
        "pose_target": list(map(float, exp.pose_abs)),
        "pose_commanded": list(map(float, pl.neutral_abs + target_off)),
        "governed_fraction": float(governed_scale),
        "governing_limits": list(limits),
        "ik_lengths_m": L_ik.tolist(),
        "final_lengths_m": log.L[-1].tolist(),
        "max_abs_final_error_m": float(np.max(np.abs(err[-1]))),
        "max_abs_final_error_vs_commanded_m": float(np.max(np.abs(log.L[-1] - L_cmd))),
        "settling_time_s": _settling_time(log.t, err),
        "peak_voltage_v": log.peak_u,
        "duration_s": float(duration_s),
        "plant_error": (plant_error or PlantError()).as_dict(),
        "_series": series,
    }


def plot_experiment(res: dict, out_dir: Path, voltage_limit_v: float = 12.0) -> list[str]:
    """Figures like the paper's Figs. 4-9, and one of the voltages.

    ``..._lengths.png``: the six actuator lengths with the IK values (dashed) and, when the
    saturated run governed the target, the governed target it converges to (dotted);
    ``..._errors.png``: the length errors (vs the governed target when governed);
    ``..._voltages.png``: the six motor voltages against the limit.
    """
    from motioncue.flight.plots import pyplot, save_figure

    plt = pyplot()

    s = res["_series"]
    t, L, Lik, Lcmd, U = s["t_s"], s["L_m"], s["L_ik_m"], s["L_cmd_m"], s["u_v"]
    governed = res["governed_fraction"] < 1.0
    base = f"{res['name']}_{res['mode']}"
    paths = []

    def figure(suffix: str, ylabel: str, what: str, draw) -> None:
        fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
        draw(ax)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        fig.suptitle(f"{res['title']}\n[{res['mode']}, from {res['start']}] {what}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(ncol=4, fontsize=7)
        p = out_dir / f"{base}_{suffix}.png"
        paths.append(save_figure(fig, p, 110))

    def lengths(ax):
        for i in range(6):
            line, = ax.plot(t, L[:, i] * 1e3, label=f"leg {i + 1}")
            ax.axhline(Lik[i] * 1e3, color=line.get_color(), ls="--", lw=0.8)
            if governed:
                ax.axhline(Lcmd[i] * 1e3, color=line.get_color(), ls=":", lw=1.2)
        ax.plot([], [], "k--", lw=0.8, label="inverse kinematics")
        if governed:
            ax.plot([], [], "k:", lw=1.2, label=f"governed target ({res['governed_fraction']:.1%} of the pose)")

    def errors(ax):
        ref = Lcmd if governed else Lik
        for i in range(6):
            ax.plot(t, (L[:, i] - ref[i]) * 1e3, label=f"leg {i + 1}")

    def volts(ax):
        for i in range(6):
            ax.plot(t, U[:, i], lw=0.9, label=f"u{i + 1}")
        if res["mode"] == "saturated" or np.max(np.abs(U)) > voltage_limit_v:
            ax.axhline(voltage_limit_v, color="r", lw=1.0, label=f"limit ±{voltage_limit_v:g} V")
            ax.axhline(-voltage_limit_v, color="r", lw=1.0)

    what = "actuator lengths (dashed: inverse kinematics" + ("; dotted: governed target)" if governed else ")")
    figure("lengths", "actuator length (mm)", what, lengths)
    figure("errors", "length error (mm)",
           "length error vs the governed target (the IK pose cannot be held at the voltage limit)" if governed
           else "actuator length error", errors)
    figure("voltages", "motor voltage (V)", f"motor voltages (peak {res['peak_voltage_v']:.2f} V)", volts)
    return paths
