"""What a platform's linear model says it can do: modes, hold voltages, authority and reach.

The figures of ``motioncue model`` (docs/platforms.md), each "along one axis alone, the others
at neutral", at the neutral pose and at rest:

- ``modes``: the eigenvalues of A as {frequency_hz, damping_ratio} (one entry per real
  eigenvalue and per complex pair; an unstable real mode has damping ratio -1).
- ``hold_voltage_v``: the peak motor voltage that holds a standard offset (10 mm of surge or
  sway, 100 mm of heave, 1 deg of roll, pitch or yaw; ``neutral``: the operating point
  itself). Exact nonlinear statics for a physics-built platform, the linear model's static
  gain for the paper's.
- ``accel_authority``: the largest acceleration (m/s^2, rad/s^2) the voltage limit buys along
  the axis from rest at neutral, u = u0 + B6^-1 P^-1 J e_k a within +-Vmax, the smaller of
  the two directions; ``accel_authority_range`` gives both ([negative, positive]).
- ``velocity_authority``: the steady speed (m/s, rad/s) at which back-EMF and friction use the
  voltage limit (null for a model without velocity terms), likewise with its range.
- ``reach``: [low, high] offset (m, rad) inside the stroke, joint-angle and clearance limits
  (with the clamp's margins).
"""

from __future__ import annotations

import numpy as np

from motioncue.control.model import LinearModel
from motioncue.stewart.geometry import Platform

AXES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
#: the offsets whose hold voltage is reported (m, rad)
HOLD_OFFSETS = {"surge": 0.010, "sway": 0.010, "heave": 0.100, "roll": np.deg2rad(1.0), "pitch": np.deg2rad(1.0),
                "yaw": np.deg2rad(1.0)}


def modes(A: np.ndarray) -> list[dict]:
    """Eigenvalues of A as {frequency_hz, damping_ratio, eigenvalue}, sorted by frequency."""
    lam = np.linalg.eigvals(A)
    out = []
    for l in lam:
        if l.imag < -1e-12 * max(1.0, abs(l)):
            continue                                   # the conjugate's twin
        w = abs(l)
        out.append({"frequency_hz": float(w / (2 * np.pi)), "damping_ratio": float(-l.real / w) if w > 0 else 0.0,
                    "eigenvalue": [float(l.real), float(abs(l.imag))]})
    return sorted(out, key=lambda m: (m["frequency_hz"], m["damping_ratio"]))


def _largest(w: np.ndarray, u0: np.ndarray, vmax: float) -> float:
    """Largest s >= 0 with |u0 + s w|_inf <= vmax (inf if w = 0)."""
    s = np.inf
    for wi, ui in zip(w, u0):
        if wi > 0:
            s = min(s, (vmax - ui) / wi)
        elif wi < 0:
            s = min(s, (vmax + ui) / -wi)
    return float(max(s, 0.0))


def axis_voltages(model: LinearModel, pl: Platform) -> tuple[np.ndarray, np.ndarray | None]:
    """(V per unit acceleration, V per unit steady speed or None) along each pose axis: (6, 6) columns."""
    J = pl.joints.jacobian(pl.neutral_abs)          # leg lengths per pose offset
    Pinv_J = np.linalg.solve(model.P, J)            # coordinates per pose offset
    per_acc = np.linalg.solve(model.B_accel, Pinv_J)
    D = model.A_damping
    per_speed = np.linalg.solve(model.B_accel, -D @ Pinv_J) if np.any(D) else None
    return per_acc, per_speed


def authority(model: LinearModel, pl: Platform, vmax: float) -> dict:
    """accel_authority(_range) and velocity_authority(_range) per axis (see the module docstring)."""
    u0 = model.u0_v if model.u0_v is not None else np.zeros(model.m)
    per_acc, per_speed = axis_voltages(model, pl)
    acc, acc_rng, vel, vel_rng = {}, {}, {}, {}
    for k, ax in enumerate(AXES):
        hi, lo = _largest(per_acc[:, k], u0, vmax), _largest(-per_acc[:, k], u0, vmax)
        acc[ax], acc_rng[ax] = min(hi, lo), [-lo, hi]
        if per_speed is None:
            vel[ax], vel_rng[ax] = None, [None, None]
        else:
            hi, lo = _largest(per_speed[:, k], u0, vmax), _largest(-per_speed[:, k], u0, vmax)
            vel[ax], vel_rng[ax] = min(hi, lo), [-lo, hi]
    return {"accel_authority": acc, "accel_authority_range": acc_rng, "velocity_authority": vel,
            "velocity_authority_range": vel_rng}


def hold_voltages(model: LinearModel, pl: Platform, physical=None) -> dict:
    """Peak voltage that holds each standard offset at rest (``neutral``: the operating point), V."""
    from motioncue.stewart import physics as ph

    out = {"neutral": float(np.abs(model.u0_v).max()) if model.u0_v is not None else 0.0}
    for k, ax in enumerate(AXES):
        pose = pl.neutral_abs.copy()
        pose[k] += HOLD_OFFSETS[ax]
        if physical is not None:
            out[ax] = float(np.abs(ph.hold_voltages(physical, pose)).max())
        else:
            out[ax] = float(pl.hold_voltages(pose[None])[0])
    return out


def reach(pl: Platform, tol: float = 1e-7) -> dict:
    """[low, high] offset along each axis alone inside the kinematic limits (with margins), m or rad."""
    out = {}
    for k, ax in enumerate(AXES):
        ends = []
        for sgn in (-1.0, 1.0):
            lo, hi = 0.0, 0.5 if k < 3 else np.deg2rad(60.0)

            def ok(s):
                p = pl.neutral_abs.copy()
                p[k] += sgn * s
                c = pl.check(p[None], with_margin=True)
                return not (c["stroke"][0] or c["joint_angle"][0] or c["leg_clearance"][0] or c["nonfinite"][0])

            if ok(hi):
                ends.append(sgn * hi)
                continue
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            ends.append(sgn * lo)
        out[ax] = [float(ends[0]), float(ends[1])]
    return out


def model_report(model: LinearModel, pl: Platform, vmax: float, physical=None) -> dict:
    """Everything above in one JSON-ready mapping (plus the drive constants of a physical platform)."""
    rep = {"modes": modes(model.A), "hold_voltage_v": hold_voltages(model, pl, physical),
           "hold_offsets": {k: float(v) for k, v in HOLD_OFFSETS.items()}, **authority(model, pl, vmax),
           "reach": reach(pl), "voltage_limit_v": float(vmax)}
    if physical is not None:
        rep["physics"] = {"moving_mass_kg": physical.mass_kg, "cg_m": physical.cg_M_m.tolist(),
                          "inertia_cg_kg_m2": physical.inertia_cg_M.tolist(),
                          "force_per_volt_n_per_v": physical.ku_n_per_v,
                          "damping_n_s_per_m": physical.damping_n_s_per_m,
                          "reflected_mass_kg": physical.reflected_mass_kg,
                          "screw_rad_per_m": physical.screw_rad_per_m,
                          "neutral_leg_force_n": (physical.ku_n_per_v * model.u0_v).tolist()
                          if model.u0_v is not None else [0.0] * 6}
    return rep
