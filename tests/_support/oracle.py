"""Independent oracles for the platform's limits, written from the YAML and the paper only.

Nothing here calls motioncue's kinematics, geometry or kernels: joints from eqs. (1)-(4),
the rotation as the explicit product Rz(yaw) Ry(pitch) Rx(roll), joint cones as angles
(arccos), leg-leg clearance as the smallest of five exact candidates (common perpendicular, four
endpoint-to-segment distances), and the hold voltage from the linear model's static equations solved as one
linear system. The safety tests judge the clamp and the chain by these numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def rot(roll, pitch, yaw) -> np.ndarray:
    """Rz(yaw) @ Ry(pitch) @ Rx(roll) for arrays of angles: (N, 3, 3), written as matrix products."""
    roll, pitch, yaw = (np.atleast_1d(np.asarray(a, float)) for a in (roll, pitch, yaw))
    n = len(roll)
    Rx = np.zeros((n, 3, 3)); Ry = np.zeros((n, 3, 3)); Rz = np.zeros((n, 3, 3))
    c, s = np.cos(roll), np.sin(roll)
    Rx[:, 0, 0] = 1; Rx[:, 1, 1] = c; Rx[:, 1, 2] = -s; Rx[:, 2, 1] = s; Rx[:, 2, 2] = c
    c, s = np.cos(pitch), np.sin(pitch)
    Ry[:, 1, 1] = 1; Ry[:, 0, 0] = c; Ry[:, 0, 2] = s; Ry[:, 2, 0] = -s; Ry[:, 2, 2] = c
    c, s = np.cos(yaw), np.sin(yaw)
    Rz[:, 2, 2] = 1; Rz[:, 0, 0] = c; Rz[:, 0, 1] = -s; Rz[:, 1, 0] = s; Rz[:, 1, 1] = c
    return Rz @ Ry @ Rx


def joints_from_yaml(rf, rm, lf_deg, lm_deg):
    """Base joints F_i (in F) and platform joints M_i (in M), eqs. (1)-(4), leg by leg."""
    lf, lm = math.radians(lf_deg), math.radians(lm_deg)
    F, M = [], []
    for i in range(1, 7):
        if i % 2:
            af, am = math.radians(60) * i - lf, math.radians(60) * (i - 1) + lm
        else:
            af, am = math.radians(60) * (i - 1) + lf, math.radians(60) * i - lm
        F.append([rf * math.cos(af), rf * math.sin(af), 0.0])
        M.append([rm * math.cos(am), rm * math.sin(am), 0.0])
    return np.array(F), np.array(M)


def static_hold_gain(A, B, E) -> np.ndarray:
    """G with u = G dL holding a tracked-output deviation dL at rest: solve A x + B u = 0, E x = dL."""
    n, m = B.shape
    q = E.shape[0]
    S = np.block([[A, B], [E, np.zeros((q, m))]])
    rhs = np.vstack([np.zeros((n, q)), np.eye(q)])
    sol = np.linalg.solve(S, rhs)
    return sol[n:]


def _point_seg_dist(p, a, b):
    """Distance from points p to segments [a, b] (all (..., 3))."""
    d = b - a
    t = np.clip(np.sum((p - a) * d, -1) / np.maximum(np.sum(d * d, -1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * d), axis=-1)


def segment_distance(p0, p1, q0, q1):
    """Minimum distance between segments [p0, p1] and [q0, q1] (all (..., 3)).

    The squared distance is a convex quadratic on the parameter square [0, 1]^2: its minimum is
    the lines' common perpendicular if that lies inside both segments, else on the square's
    boundary, i.e. one of the four endpoint-to-segment distances. Taking the smallest of those
    five candidates is exact, and shares nothing with the clipping logic under test.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, b, e = np.sum(d1 * d1, -1), np.sum(d1 * d2, -1), np.sum(d2 * d2, -1)
    c, f = np.sum(d1 * r, -1), np.sum(d2 * r, -1)
    den = a * e - b * b
    ok = den > 1e-12 * a * e
    dd = np.where(ok, den, 1.0)
    s = (b * f - c * e) / dd
    t = (a * f - b * c) / dd
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    perp = np.linalg.norm((p0 + s[..., None] * d1) - (q0 + t[..., None] * d2), axis=-1)
    cands = [np.where(inside, perp, np.inf), _point_seg_dist(p0, q0, q1), _point_seg_dist(p1, q0, q1),
             _point_seg_dist(q0, p0, p1), _point_seg_dist(q1, p0, p1)]
    return np.min(np.stack(cands), axis=0)


@dataclass
class Oracle:
    """The platform's static limits, from the geometry YAML values and the linear model."""

    F: np.ndarray
    M: np.ndarray
    neutral: np.ndarray
    L_neutral: np.ndarray
    n_base: np.ndarray        # neutral leg directions in F
    n_plat: np.ndarray        # neutral leg directions in M
    leg_min: float
    leg_max: float
    stroke_margin: float
    base_max_rad: float
    plat_max_rad: float
    angle_margin_rad: float
    leg_diameter: float
    clearance_margin: float
    G: np.ndarray | None
    voltage_limit_v: float
    hold_fraction: float
    leg_max_speed_mps: float

    @classmethod
    def of(cls, platform, model=None, voltage_limit_v: float = 12.0) -> "Oracle":
        """From a Platform's validated YAML values (``platform.cfg``) only, and the model's A, B, E."""
        c = platform.cfg
        F, M = joints_from_yaml(c.base_radius_m, c.platform_radius_m, c.lambda_f_deg, c.lambda_m_deg)
        neutral = np.array(c.neutral_pose, float)
        V = neutral[None, :3] + (rot(*neutral[3:])[0] @ M.T).T - F
        Ln = np.linalg.norm(V, axis=1)
        nb = V / Ln[:, None]
        npl = (rot(*neutral[3:])[0].T @ nb.T).T
        G = None if model is None else static_hold_gain(model.A, model.B, model.E)
        return cls(F, M, neutral, Ln, nb, npl, c.leg_min_length_m, c.leg_max_length_m, c.stroke_margin_m,
                   math.radians(c.base_joint_max_angle_deg), math.radians(c.platform_joint_max_angle_deg),
                   math.radians(c.joint_angle_margin_deg), c.leg_diameter_m, c.leg_clearance_margin_m, G,
                   float(voltage_limit_v), c.hold_voltage_fraction,
                   float(c.leg_max_speed_mps if c.leg_max_speed_mps is not None else 0.05))

    # ---- per-pose quantities ----
    def legs(self, P_abs):
        P = np.atleast_2d(np.asarray(P_abs, float))
        R = rot(P[:, 3], P[:, 4], P[:, 5])
        top = P[:, None, :3] + np.einsum("nij,kj->nki", R, self.M)
        return top, top - self.F[None], R

    def lengths(self, P_abs):
        return np.linalg.norm(self.legs(P_abs)[1], axis=2)

    def slacks(self, P_abs, with_margin: bool = True, only: str | None = None) -> dict[str, np.ndarray]:
        """Per pose, how far inside each static limit it is (negative: violated); units m, rad, m, V.

        ``only``: compute just that limit (the clearance search is the expensive one)."""
        P = np.atleast_2d(np.asarray(P_abs, float))
        top, V, R = self.legs(P)
        L = np.linalg.norm(V, axis=2)
        sm = self.stroke_margin if with_margin else 0.0
        stroke = np.minimum(L - (self.leg_min + sm), (self.leg_max - sm) - L).min(axis=1)
        n = V / L[..., None]
        am = self.angle_margin_rad if with_margin else 0.0
        ang_b = np.arccos(np.clip(np.sum(n * self.n_base[None], 2), -1, 1))
        n_in_M = np.einsum("nji,nkj->nki", R, n)          # R^T n: the leg direction in the platform frame
        ang_p = np.arccos(np.clip(np.sum(n_in_M * self.n_plat[None], 2), -1, 1))
        joint = np.minimum(((self.base_max_rad - am) - ang_b).min(1), ((self.plat_max_rad - am) - ang_p).min(1))
        if only in (None, "leg_clearance"):
            pairs = [(i, j) for i in range(6) for j in range(i + 1, 6)]
            i, j = np.array(pairs).T
            Fb = np.broadcast_to(self.F, top.shape)
            dist = segment_distance(Fb[:, i], top[:, i], Fb[:, j], top[:, j])
        need = self.leg_diameter + (self.clearance_margin if with_margin else 0.0)
        out = {"stroke": stroke, "joint_angle": joint}
        if only in (None, "leg_clearance"):
            out["leg_clearance"] = dist.min(1) - need
        if self.G is not None:
            hv = np.abs((L - self.L_neutral) @ self.G.T).max(1)
            lim = self.voltage_limit_v * (self.hold_fraction if with_margin else 1.0)
            out["hold_voltage"] = lim - hv
        return out if only is None else {only: out[only]}

    def violations(self, P_abs, with_margin: bool = False, tol: float = 0.0) -> dict[str, np.ndarray]:
        """Boolean per limit: True where the pose is outside it by more than ``tol``."""
        return {k: v < -tol for k, v in self.slacks(P_abs, with_margin).items()}

    def hold_voltage(self, P_abs):
        L = self.lengths(P_abs)
        return np.abs((L - self.L_neutral) @ self.G.T).max(1)
