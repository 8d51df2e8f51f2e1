"""The MPC's platform constraints: per-axis limits, and the leg rows linearised about the plan's pose.

The legs' lengths and speeds, and the static hold voltage ``|G (L - L_neutral)|`` of a platform
with a linear model (linear in the leg lengths), enter the QP through the analytic IK Jacobian
``dL/dp`` (``pl.joints.jacobian``) at the current pose, updated every ``solver.relinearize_s``.
"""

from __future__ import annotations

import numpy as np

from motioncue.cueing.washout.mpc.config import AXES, Limits
from motioncue.stewart.geometry import Platform


def platform_axis_limits(pl: Platform) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(excursion, velocity, acceleration) per pose axis the platform allows alone (m, rad based).

    Excursion: the smaller side of the static reach along each axis (the clamp's search);
    velocity and acceleration: the leg speed / acceleration limit over the largest leg rate per
    unit axis rate at neutral (the IK Jacobian); where the platform has a voltage budget for
    accelerating (its linear model's acceleration-voltage map), the acceleration that budget buys
    along the axis alone, if smaller.
    """
    from motioncue.stewart.workspace import WorkspaceClamp

    clamp = WorkspaceClamp(pl, 1.0)
    exc = np.empty(6)
    for i in range(6):
        r = []
        for sgn in (1.0, -1.0):
            req = np.zeros(6)
            req[i] = sgn * (0.5 if i < 3 else 1.0)
            off, _, _ = clamp.clamp_static(req)
            r.append(abs(off[i]))
        exc[i] = min(r)
    J = leg_jacobian(pl, np.zeros(6))
    per = np.abs(J).max(axis=0)
    acc = pl.leg_max_accel_mps2 / per
    if pl.accel_voltage_map is not None and np.isfinite(pl.accel_voltage_v):
        # what the voltage budget for accelerating buys along each axis alone (V per axis acceleration)
        volts = np.abs(pl.accel_voltage_map @ J).max(axis=0)
        acc = np.minimum(acc, pl.accel_voltage_v / volts)
    return exc, pl.leg_max_speed_mps / per, acc


def leg_jacobian(pl: Platform, pose_offset: np.ndarray) -> np.ndarray:
    """dL/dp (6 x 6): leg lengths (m) per pose-offset coordinate at ``pose_offset`` (the kinematics' analytic one)."""
    return pl.joints.jacobian(pl.neutral_abs + np.asarray(pose_offset, float))


def axis_limits(lim: Limits, pl: Platform, horizon_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan's (excursion, velocity, acceleration) per pose axis: the configured ones, null the
    platform's own (:func:`platform_axis_limits`; the excursion times ``excursion_fraction``)."""
    exc_pl, vel_pl, acc_pl = platform_axis_limits(pl)
    pick = lambda given, own: np.array([own[i] if getattr(given, a) is None else getattr(given, a)  # noqa: E731
                                        for i, a in enumerate(AXES)])
    p_max = pick(lim.excursion, exc_pl * lim.excursion_fraction)
    a_max = pick(lim.acceleration, acc_pl)
    # stoppable: from any rate inside the bound the plan can brake to rest within half the horizon
    # and within the excursion (so the terminal zero-rate row is always feasible)
    v_max = np.minimum(pick(lim.velocity, vel_pl), np.minimum(0.5 * a_max * horizon_s, np.sqrt(a_max * p_max)))
    return p_max, v_max, a_max


class LegLinearisation:
    """The leg rows about the plan's current pose ``p0``: lengths ``L(p) ~ off + J p`` within the stroke
    (with its margin), speeds ``J v`` within the leg speed and, where the platform has a linear model,
    the hold voltage ``|G (L - L_neutral)|`` within ``hold_voltage_fraction`` of its budget.

    Parameters
    ----------
    pl : Platform
        Geometry and limits.
    hold_voltage_fraction : float
        Fraction of the static hold-voltage budget the plan's poses may need.
    """

    def __init__(self, pl: Platform, hold_voltage_fraction: float):
        self.pl = pl
        self.L_lo, self.L_hi = pl.stroke_bounds(with_margin=True)
        self.leg_speed = pl.leg_max_speed_mps
        self.has_hold = pl.hold_gain is not None
        self.hold_voltage_fraction = hold_voltage_fraction
        self.J: np.ndarray | None = None        # None: not linearised yet (after a reset)

    def update(self, p0: np.ndarray) -> None:
        """Linearise about the pose offset ``p0``: ``J`` and ``off`` (m)."""
        self.J = leg_jacobian(self.pl, p0)
        L0 = self.pl.joints.lengths((self.pl.neutral_abs + p0)[None])[0]
        self.off = L0 - self.J @ p0

    def stroke(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds on ``J p`` (m): the stroke less the linearisation's offset."""
        return self.L_lo - self.off, self.L_hi - self.off

    def hold(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(G J, lower, upper): the hold voltages ``G J p`` (V) between the bounds."""
        G = self.pl.hold_gain
        c = G @ (self.off - self.pl.neutral_lengths_m)
        lim = self.hold_voltage_fraction * self.pl.hold_voltage_limit_v
        return G @ self.J, -lim - c, lim - c
