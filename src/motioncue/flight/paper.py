"""The seed paper's three experiments (section 3, Figs. 4-9), in two modes.

Each run: pose -> inverse kinematics -> six leg-length references -> eigenstructure
controller -> simulated plant, starting at rest in the parked pose (all legs at
minimum length plus the park margin: the paper does not state its initial pose).

``paper``      linear, unsaturated, full-state feedback, reference steps (as the paper).
``saturated``  +-12 V with direction-preserving anti-windup, speed/acceleration-shaped
               references, the Kalman observer on leg-length measurements, and the
               target governed by the static workspace clamp (stroke, joints,
               clearance and the hold voltage the model needs at that pose).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncue.control.controller import Design, design
from motioncue.stewart.geometry import Platform
from motioncue.control.loop import ControlLoop
from motioncue.stewart.workspace import WorkspaceClamp

D2R = np.pi / 180.0


@dataclass(frozen=True)
class Experiment:
    """One of the seed paper's experiments: a target pose (absolute, m and rad) and its title."""
    name: str
    title: str
    pose_abs: tuple[float, float, float, float, float, float]   # x, y, z (m), roll, pitch, yaw (rad)


EXPERIMENTS = (
    Experiment("exp1_heave", "dz = 300 mm", (0.0, 0.0, 0.300, 0.0, 0.0, 0.0)),
    Experiment("exp2_pitch", "dz = 300 mm, pitch 30 deg", (0.0, 0.0, 0.300, 0.0, 30 * D2R, 0.0)),
    Experiment("exp3_combined", "dx = dy = 20 mm, dz = 300 mm, roll 10, pitch 20, yaw 30 deg",
               (0.020, 0.020, 0.300, 10 * D2R, 20 * D2R, 30 * D2R)),
)


def run_experiment(exp: Experiment, mode: str, d: Design, pl: Platform, duration_s: float | None = None,
                   log_every: int = 10) -> dict:
    """Run one experiment; returns metrics and the logged time series."""
    if mode == "paper":
        cfg = d.config.model_copy(update={"voltage_limit_v": float("inf")})
        dd = design(d.model, cfg)
        loop = ControlLoop(dd, pl, use_observer=False, shaping=False, sensor_noise_m=0.0)
        duration_s = duration_s or 8.0
        target_off = np.asarray(exp.pose_abs) - pl.neutral_abs
        governed_scale = 1.0
        limits: list[str] = []
    elif mode == "saturated":
        loop = ControlLoop(d, pl, sensor_noise_m=0.0)
        duration_s = duration_s or 25.0
        clamp = WorkspaceClamp(pl, d.T)
        target_off, limits, governed_scale = clamp.clamp_static(np.asarray(exp.pose_abs) - pl.neutral_abs)
    else:
        raise ValueError(f"unknown mode {mode!r}: expected 'paper' or 'saturated'")
    L_ik = pl.joints.lengths(np.asarray(exp.pose_abs)[None])[0]
    L_cmd = pl.joints.lengths((pl.neutral_abs + target_off)[None])[0]
    loop.reset(pl.parked_lengths_m)
    N = int(round(duration_s / loop.T))
    nlog = N // log_every + 1
    t_log = np.empty(nlog)
    L_log = np.empty((nlog, 6))
    R_log = np.empty((nlog, 6))
    U_log = np.empty((nlog, 6))
    peak_u = 0.0
    j = 0
    for k in range(N + 1):
        if k % log_every == 0:
            t_log[j] = k * loop.T
            L_log[j] = loop.plant.leg_lengths_m
            R_log[j] = loop.r + loop.neutral
            U_log[j] = loop.u
            j += 1
        if k == N:
            break
        u = loop.step(L_cmd)
        peak_u = max(peak_u, float(np.max(np.abs(u))))
    err = L_log - L_ik
    e0 = np.max(np.abs(err[0]))
    band = max(0.02 * e0, 1e-4)
    outside = np.flatnonzero(np.max(np.abs(err), axis=1) > band)
    settling = float(t_log[outside[-1] + 1]) if outside.size and outside[-1] + 1 < len(t_log) else (0.0 if not outside.size else float("nan"))
    return {
        "name": exp.name,
        "title": exp.title,
        "mode": mode,
        "pose_target": list(map(float, exp.pose_abs)),
        "pose_commanded": list(map(float, pl.neutral_abs + target_off)),
        "governed_fraction": float(governed_scale),
        "governing_limits": list(limits),
        "ik_lengths_m": L_ik.tolist(),
        "final_lengths_m": L_log[-1].tolist(),
        "max_abs_final_error_m": float(np.max(np.abs(err[-1]))),
        "max_abs_final_error_vs_commanded_m": float(np.max(np.abs(L_log[-1] - L_cmd))),
        "settling_time_s": settling,
        "peak_voltage_v": peak_u,
        "duration_s": float(duration_s),
        "_series": {"t_s": t_log, "L_m": L_log, "r_m": R_log, "u_v": U_log, "L_ik_m": L_ik},
    }


def plot_experiment(res: dict, out_dir: Path) -> list[str]:
    """Figures like the paper's: lengths converging to IK values, and length errors."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = res["_series"]
    t, L, Lik = s["t_s"], s["L_m"], s["L_ik_m"]
    base = f"{res['name']}_{res['mode']}"
    paths = []

    def figure(suffix: str, ylabel: str, title: str, draw) -> None:
        fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
        draw(ax)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{res['title']} [{res['mode']}]: {title}")
        ax.grid(alpha=0.3)
        ax.legend(ncol=3, fontsize=8)
        p = out_dir / f"{base}_{suffix}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p))

    def lengths(ax):
        for i in range(6):
            line, = ax.plot(t, L[:, i] * 1e3, label=f"leg {i + 1}")
            ax.axhline(Lik[i] * 1e3, color=line.get_color(), ls="--", lw=0.8)

    def errors(ax):
        for i in range(6):
            ax.plot(t, (L[:, i] - Lik[i]) * 1e3, label=f"leg {i + 1}")

    figure("lengths", "actuator length (mm)", "lengths (dashed: inverse kinematics)", lengths)
    figure("errors", "length error (mm)", "actuator length error", errors)
    return paths
