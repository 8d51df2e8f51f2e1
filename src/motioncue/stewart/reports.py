"""What `motioncue ik` and `motioncue fk` report: poses to leg lengths with every reachability check, and back.

Plain JSON-able dicts (the commands' ``--json`` contract); the commands only read their input and print.
"""

from __future__ import annotations

import numpy as np

from motioncue.stewart.geometry import Platform
from motioncue.stewart.limits import KINEMATIC_LIMITS

#: the columns of a poses CSV (offsets from neutral, or absolute with ``absolute``), SI
POSE_COLUMNS = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad")


def ik_results(pl: Platform, P: np.ndarray, absolute: bool) -> list[dict]:
    """One result per pose of ``P`` (n x 6; offsets from neutral unless ``absolute``): lengths (None for a
    pose with a non-finite value), reachability and the violated kinematic limits, the hold voltage."""
    P_abs = P if absolute else P + pl.neutral_abs
    L = pl.joints.lengths(P_abs)
    checks = pl.check(P_abs, with_margin=False)
    hold = pl.hold_voltages(P_abs)
    results = []
    for i in range(len(P)):
        viol = [k for k, v in checks.items() if v[i] and k in KINEMATIC_LIMITS]
        finite = bool(np.all(np.isfinite(P[i])))
        results.append({"pose": [float(x) for x in P[i]], "pose_abs": [float(x) for x in P_abs[i]],
                        "lengths_m": [float(x) for x in L[i]] if finite else [None] * 6,
                        "reachable": not viol, "violations": viol,
                        "hold_voltage_v": float(hold[i]) if finite else None,
                        "holdable": bool(finite and not checks["hold_voltage"][i])})
    return results


def fk_report(pl: Platform, lengths_m) -> dict:
    """The pose of six leg lengths (Newton-Raphson from neutral): offset and absolute, residual, iterations,
    the twist Jacobian's conditioning, reachability and the hold voltage."""
    lengths_m = np.asarray(lengths_m, float)
    pose_abs, res, it = pl.joints.forward(lengths_m, pl.neutral_abs)
    Js = pl.joints.twist_jacobian(pose_abs, pl.cfg.platform_radius_m)
    sv = np.linalg.svd(Js, compute_uv=False)
    checks = pl.check(pose_abs[None], with_margin=False)
    viol = [k for k, v in checks.items() if v[0] and k in KINEMATIC_LIMITS]
    return {"lengths_m": [float(x) for x in lengths_m], "pose": (pose_abs - pl.neutral_abs).tolist(),
            "pose_abs": pose_abs.tolist(), "residual_m": res, "iterations": it,
            "jacobian_cond": float(sv[0] / sv[-1]), "jacobian_sigma_min": float(sv[-1]),
            "near_singular": bool(sv[-1] / sv[0] < 1e-3), "reachable": not viol, "violations": viol,
            "hold_voltage_v": float(pl.hold_voltages(pose_abs[None])[0]),
            "holdable": not bool(checks["hold_voltage"][0])}
