"""Cue quality: vestibular models on aircraft and simulator motion, and per-axis metrics.

Otolith and semicircular-canal models (parameters in config/perception.yaml) run on
(a) the aircraft's specific force and angular rate at the pilot's head, expressed in the
cabin axes (x fwd, y left, z up), and (b) the platform's ACHIEVED motion: the pose from
forward kinematics of the simulated plant's leg lengths (so controller lag counts),
differentiated to the head's specific force and the cabin's angular rate. Specific
force enters as its deviation from the resting 1 g (f - g e_z, cabin axes), so a tilt
shows up as the x/y gravity component it creates.

Metrics per axis: RMS error and correlation of the perceived signals, false cues
(simulator perceived above threshold while the aircraft's is below it, or of opposite
sign), and missed cues (the reverse).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from motioncue.config import Strict, config_dir, merge_layers, read_layer, validate
from motioncue.lti import siso_response
from motioncue.stewart.kinematics import R_platform2base

F_AXES = ("x", "y", "z")
W_AXES = ("roll", "pitch", "yaw")


class Otolith(Strict):
    """Otolith model K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1)) on the specific force, per axis.

    Parameters
    ----------
    K : float
        Static gain.
    tau_a_s : float
        Lead time constant.
    tau_L_s : float
        Long lag time constant.
    tau_S_s : float
        Short lag time constant.
    """
    K: float = Field(gt=0)
    tau_a_s: float = Field(gt=0)
    tau_L_s: float = Field(gt=0)
    tau_S_s: float = Field(gt=0)


class CanalL(Strict):
    """Long time constant of the semicircular canals per axis.

    Parameters
    ----------
    roll, pitch, yaw : float
        Long time constant tau_L of the canal model about this axis.
    """
    roll: float = Field(gt=0)
    pitch: float = Field(gt=0)
    yaw: float = Field(gt=0)


class Canal(Strict):
    """Semicircular canals tau_a tau_L s^2 / ((tau_a s + 1)(tau_L s + 1)(tau_S s + 1)) on the angular rate.

    Parameters
    ----------
    tau_a_s : float
        Adaptation time constant.
    tau_S_s : float
        Short time constant.
    """
    tau_a_s: float = Field(gt=0)
    tau_S_s: float = Field(gt=0)
    tau_L_s: CanalL


class FThr(Strict):
    """Perception thresholds of specific force per platform axis.

    Parameters
    ----------
    x, y, z : float
        Smallest perceived specific force change along this axis.
    """
    x: float = Field(gt=0)
    y: float = Field(gt=0)
    z: float = Field(gt=0)


class WThr(Strict):
    """Perception thresholds of angular rate per axis.

    Parameters
    ----------
    roll, pitch, yaw : float
        Smallest perceived angular rate about this axis.
    """
    roll: float = Field(gt=0)
    pitch: float = Field(gt=0)
    yaw: float = Field(gt=0)


class PerceptionConfig(Strict):
    """``config/perception.yaml``: vestibular models and thresholds that score the cues.

    Parameters
    ----------
    head_position_m : 3 floats
        The pilot's head in the platform frame M: lever arm for the simulator's specific force.
    """
    otolith: Otolith
    canal: Canal
    threshold_specific_force_mps2: FThr
    threshold_rate_deg_s: WThr
    head_position_m: tuple[float, float, float] = (0.0, 0.0, 0.8)


def load_perception(path: str | Path | None = None) -> PerceptionConfig:
    """Load and validate a perception YAML: the shipped config/perception.yaml, with ``path``'s keys
    over it (a profile's file holds only what differs); errors name the key and the file that set it."""
    default = config_dir() / "perception.yaml"
    layers = [read_layer(default)]
    if path is not None and Path(path).resolve() != default.resolve():
        layers.append(read_layer(path))
    data, origins = merge_layers(layers)
    return validate(PerceptionConfig, data, path or default, prefix="perception", origins=origins)


def otolith_tf(c: Otolith):
    """The otolith model's transfer function (num, den) in s, specific force -> perceived."""
    return [c.K * c.tau_a_s, c.K], np.polymul([c.tau_L_s, 1.0], [c.tau_S_s, 1.0])


def canal_tf(c: Canal, axis: str):
    """The canal model's transfer function (num, den) for ``axis`` (roll, pitch, yaw), rate -> perceived."""
    tl = getattr(c.tau_L_s, axis)
    return [c.tau_a_s * tl, 0.0, 0.0], np.polymul(np.polymul([c.tau_a_s, 1.0], [tl, 1.0]), [c.tau_S_s, 1.0])


def _filter(tf, u: np.ndarray, dt: float) -> np.ndarray:
    return siso_response(tf[0], tf[1], u, dt)


def perceive(cfg: PerceptionConfig, df_mps2: np.ndarray, omega_rad_s: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Perceived specific-force deviation (N, 3) and angular rate (N, 3) for sampled inputs."""
    pf = np.column_stack([_filter(otolith_tf(cfg.otolith), df_mps2[:, i], dt) for i in range(3)])
    pw = np.column_stack([_filter(canal_tf(cfg.canal, ax), omega_rad_s[:, i], dt) for i, ax in enumerate(W_AXES)])
    return pf, pw


def simulator_motion(poses_abs: np.ndarray, dt: float, head_m: np.ndarray, g: float) -> tuple[np.ndarray, np.ndarray]:
    """Cabin-axis specific-force deviation and angular rate of a sampled platform pose trajectory.

    Central differences of the head position (twice) and of the attitude matrix.
    """
    P = np.asarray(poses_abs, float)
    R = R_platform2base(P[:, 3], P[:, 4], P[:, 5])
    head = P[:, :3] + R @ np.asarray(head_m, float)
    acc = np.zeros_like(head)
    acc[1:-1] = (head[2:] - 2 * head[1:-1] + head[:-2]) / dt ** 2
    f_base = acc + np.array([0.0, 0.0, g])
    f_cabin = np.einsum("nji,nj->ni", R, f_base)       # R^T f
    df = f_cabin - np.array([0.0, 0.0, g])
    w = np.zeros_like(head)
    dR = np.zeros_like(R)
    dR[1:-1] = (R[2:] - R[:-2]) / (2 * dt)
    Om = np.einsum("nji,njk->nik", R, dR)               # R^T R' = [omega]x in the moving frame
    w[:, 0] = 0.5 * (Om[:, 2, 1] - Om[:, 1, 2])
    w[:, 1] = 0.5 * (Om[:, 0, 2] - Om[:, 2, 0])
    w[:, 2] = 0.5 * (Om[:, 1, 0] - Om[:, 0, 1])
    return df, w


def axis_metrics(ac: np.ndarray, sim: np.ndarray, thr: float) -> dict:
    """Cue-quality figures of one channel: perceived aircraft ``ac`` vs simulator ``sim`` with threshold ``thr``."""
    err = sim - ac
    sa, ss = np.std(ac), np.std(sim)
    corr = float(np.corrcoef(ac, sim)[0, 1]) if sa > 1e-12 and ss > 1e-12 else float("nan")
    above_s, above_a = np.abs(sim) > thr, np.abs(ac) > thr
    false = above_s & (~above_a | (np.sign(sim) != np.sign(ac)))
    missed = above_a & ~above_s
    return {"rms_error": float(np.sqrt(np.mean(err ** 2))), "correlation": corr,
            "false_cue_fraction": float(np.mean(false)), "missed_cue_fraction": float(np.mean(missed)),
            "false_cue_samples": int(np.sum(false)), "aircraft_rms": float(np.sqrt(np.mean(ac ** 2))),
            "simulator_rms": float(np.sqrt(np.mean(sim ** 2))), "threshold": float(thr)}


def cue_quality(cfg: PerceptionConfig, t: np.ndarray, ac_df: np.ndarray, ac_w: np.ndarray,
                sim_poses_abs: np.ndarray, g: float, sim_t: np.ndarray | None = None) -> tuple[dict, dict]:
    """Per-axis metrics and the perceived series (for plots).

    ``sim_poses_abs`` are sampled at ``sim_t`` (default: ``t``); when given at another
    rate (the 1 kHz plant) the simulator's motion is differentiated there and resampled
    at ``t``.
    """
    dt = float(np.median(np.diff(t)))
    if sim_t is None:
        sim_df, sim_w = simulator_motion(sim_poses_abs, dt, np.asarray(cfg.head_position_m), g)
    else:
        dts = float(np.median(np.diff(sim_t)))
        df_c, w_c = simulator_motion(sim_poses_abs, dts, np.asarray(cfg.head_position_m), g)
        sim_df = np.column_stack([np.interp(t, sim_t[1:-1], df_c[1:-1, i]) for i in range(3)])
        sim_w = np.column_stack([np.interp(t, sim_t[1:-1], w_c[1:-1, i]) for i in range(3)])
    pa_f, pa_w = perceive(cfg, ac_df, ac_w, dt)
    ps_f, ps_w = perceive(cfg, sim_df, sim_w, dt)
    out = {}
    for i, ax in enumerate(F_AXES):
        m = axis_metrics(pa_f[:, i], ps_f[:, i], getattr(cfg.threshold_specific_force_mps2, ax))
        m["unit"] = "m/s^2"
        out[f"specific_force_{ax}"] = m
    for i, ax in enumerate(W_AXES):
        m = axis_metrics(pa_w[:, i], ps_w[:, i], np.deg2rad(getattr(cfg.threshold_rate_deg_s, ax)))
        m["unit"] = "rad/s"
        out[f"rate_{ax}"] = m
    series = {"aircraft_df": ac_df, "aircraft_w": ac_w, "sim_df": sim_df, "sim_w": sim_w,
              "perc_ac_f": pa_f, "perc_ac_w": pa_w, "perc_sim_f": ps_f, "perc_sim_w": ps_w}
    return out, series
