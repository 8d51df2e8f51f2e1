"""Inverse and forward kinematics of the 6-6 Stewart platform (seed paper, section 2.1).

Frames (docs/conventions.md): base frame F at the centre of the base joint circle,
x_F pointing between base joints 1 and 6, z_F up, y_F = z_F x x_F (left); platform
frame M likewise on the platform joint circle. A pose is
``[x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad]``: the position of M's origin in F
and ``R_platform2base = Rz(yaw) Ry(pitch) Rx(roll)`` (intrinsic z-y'-x'', i.e. roll
about x, pitch about y, yaw about z). Eq. (7) of the paper prints this matrix with
the labels phi and psi swapped: ``eq7_matrix(phi=a, theta=t, psi=b) ==
R_platform2base(roll=b, pitch=t, yaw=a)`` (tested).

Joint positions follow eqs. (1)-(4); leg vectors eq. (5)-(6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motioncue.errors import KinematicsError


def joint_angles(lambda_f_rad: float, lambda_m_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Angles Lambda_f_i, Lambda_m_i of eqs. (3)-(4) for i = 1..6 (radians)."""
    i = np.arange(1, 7)
    s = np.deg2rad(60.0)
    odd = i % 2 == 1
    Lf = np.where(odd, s * i - lambda_f_rad, s * (i - 1) + lambda_f_rad)
    Lm = np.where(odd, s * (i - 1) + lambda_m_rad, s * i - lambda_m_rad)
    return Lf, Lm


def joints(base_radius_m: float, platform_radius_m: float, lambda_f_rad: float, lambda_m_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Base joints {F_i}^F and platform joints {M_i}^M (6 x 3, metres), eqs. (1)-(2)."""
    Lf, Lm = joint_angles(lambda_f_rad, lambda_m_rad)
    F = np.stack([base_radius_m * np.cos(Lf), base_radius_m * np.sin(Lf), np.zeros(6)], axis=1)
    M = np.stack([platform_radius_m * np.cos(Lm), platform_radius_m * np.sin(Lm), np.zeros(6)], axis=1)
    return F, M


def R_platform2base(roll: np.ndarray | float, pitch: np.ndarray | float, yaw: np.ndarray | float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll); broadcasts over arrays, returns (..., 3, 3)."""
    roll, pitch, yaw = np.broadcast_arrays(np.asarray(roll, float), np.asarray(pitch, float), np.asarray(yaw, float))
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    R = np.empty(roll.shape + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def eq7_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """The matrix [T^MF] exactly as printed in eq. (7) of the paper (labels as printed)."""
    c, s = np.cos, np.sin
    return np.array([
        [c(phi) * c(theta), c(phi) * s(theta) * s(psi) - s(phi) * c(psi), c(phi) * s(theta) * c(psi) + s(phi) * s(psi)],
        [s(phi) * c(theta), s(phi) * s(theta) * s(psi) + c(phi) * c(psi), s(phi) * s(theta) * c(psi) - c(phi) * s(psi)],
        [-s(theta), c(theta) * s(psi), c(theta) * c(psi)],
    ])


def euler_from_R(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`R_platform2base` for |pitch| < 90 deg: (..., 3) [roll, pitch, yaw]."""
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


@dataclass(frozen=True)
class Joints:
    """Joint positions of one platform: ``base_joints_m`` in F, ``platform_joints_m`` in M (6 x 3)."""

    base_joints_m: np.ndarray
    platform_joints_m: np.ndarray

    def leg_vectors(self, poses_abs: np.ndarray) -> np.ndarray:
        """Leg vectors {V_i}^F = {M}^F + R {M_i}^M - {F_i}^F for poses (N, 6) -> (N, 6, 3)."""
        P = np.atleast_2d(np.asarray(poses_abs, dtype=float))
        R = R_platform2base(P[:, 3], P[:, 4], P[:, 5])
        return P[:, None, :3] + np.einsum("nij,kj->nki", R, self.platform_joints_m) - self.base_joints_m[None]

    def lengths(self, poses_abs: np.ndarray) -> np.ndarray:
        """Leg lengths |V_i| (N, 6) in metres for absolute poses (N, 6); eqs. (5)-(6).

        Compiled (``stewart._kernels.lengths_batch``, one pass over the poses, no temporaries):
        ~10x the vectorised numpy of :meth:`lengths_reference`, which stays the readable
        specification and the test oracle.
        """
        from motioncue.stewart._kernels import lengths_batch

        P = np.ascontiguousarray(np.atleast_2d(np.asarray(poses_abs, dtype=float)))
        if P.ndim != 2 or P.shape[1] != 6:
            raise KinematicsError(f"poses must have shape (N, 6) [x, y, z, roll, pitch, yaw], got {P.shape}")
        out = np.empty(P.shape)
        lengths_batch(P, self._F, self._M, out)
        return out

    @property
    def _F(self) -> np.ndarray:
        return np.ascontiguousarray(self.base_joints_m, dtype=float)

    @property
    def _M(self) -> np.ndarray:
        return np.ascontiguousarray(self.platform_joints_m, dtype=float)

    def lengths_reference(self, poses_abs: np.ndarray) -> np.ndarray:
        """:meth:`lengths` in vectorised numpy: the 6 x 3 joint coordinates enter as broadcast
        (N, 6) arrays, without 3x3 matrix products (platform joints lie in z_M = 0)."""
        P = np.atleast_2d(np.asarray(poses_abs, dtype=float))
        x, y, z = P[:, 0:1], P[:, 1:2], P[:, 2:3]
        r, p, w = P[:, 3:4], P[:, 4:5], P[:, 5:6]
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(w), np.sin(w)
        mx, my = self.platform_joints_m[:, 0], self.platform_joints_m[:, 1]
        fx, fy = self.base_joints_m[:, 0], self.base_joints_m[:, 1]
        # platform joints lie in the M plane (z_M = 0): only R's first two columns matter
        vx = x + (cy * cp) * mx + (cy * sp * sr - sy * cr) * my - fx
        vy = y + (sy * cp) * mx + (sy * sp * sr + cy * cr) * my - fy
        vz = z + (-sp) * mx + (cp * sr) * my
        return np.sqrt(vx * vx + vy * vy + vz * vz)

    def jacobian(self, pose_abs: np.ndarray) -> np.ndarray:
        """d(leg lengths)/d(pose) (6 x 6) at one absolute pose, pose = [x, y, z, roll, pitch, yaw]."""
        return self.jacobians(np.asarray(pose_abs, float)[None])[0]

    def jacobians(self, poses_abs: np.ndarray) -> np.ndarray:
        """Batch of d(lengths)/d(pose): (N, 6, 6)."""
        P = np.atleast_2d(np.asarray(poses_abs, dtype=float))
        r, p, w = P[:, 3], P[:, 4], P[:, 5]
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(w), np.sin(w)
        Rx = np.zeros((len(P), 3, 3)); Ry = np.zeros_like(Rx); Rz = np.zeros_like(Rx)
        Rx[:, 0, 0] = 1; Rx[:, 1, 1] = cr; Rx[:, 1, 2] = -sr; Rx[:, 2, 1] = sr; Rx[:, 2, 2] = cr
        Ry[:, 1, 1] = 1; Ry[:, 0, 0] = cp; Ry[:, 0, 2] = sp; Ry[:, 2, 0] = -sp; Ry[:, 2, 2] = cp
        Rz[:, 2, 2] = 1; Rz[:, 0, 0] = cy; Rz[:, 0, 1] = -sy; Rz[:, 1, 0] = sy; Rz[:, 1, 1] = cy
        dRx = np.zeros_like(Rx); dRy = np.zeros_like(Rx); dRz = np.zeros_like(Rx)
        dRx[:, 1, 1] = -sr; dRx[:, 1, 2] = -cr; dRx[:, 2, 1] = cr; dRx[:, 2, 2] = -sr
        dRy[:, 0, 0] = -sp; dRy[:, 0, 2] = cp; dRy[:, 2, 0] = -cp; dRy[:, 2, 2] = -sp
        dRz[:, 0, 0] = -sy; dRz[:, 0, 1] = -cy; dRz[:, 1, 0] = cy; dRz[:, 1, 1] = -sy
        dR = [Rz @ Ry @ dRx, Rz @ dRy @ Rx, dRz @ Ry @ Rx]
        V = self.leg_vectors(P)  # (N, 6, 3)
        L = np.linalg.norm(V, axis=2)
        n = V / L[..., None]
        J = np.empty((len(P), 6, 6))
        J[:, :, :3] = n
        for k in range(3):
            dM = np.einsum("nij,kj->nki", dR[k], self.platform_joints_m)
            J[:, :, 3 + k] = np.sum(n * dM, axis=2)
        return J

    def twist_jacobian(self, pose_abs: np.ndarray, length_scale_m: float) -> np.ndarray:
        """Leg rates per platform twist [v (m/s), omega (rad/s) * length_scale]: rows [n_i, (R m_i x n_i)/scale]."""
        P = np.asarray(pose_abs, float)
        V = self.leg_vectors(P[None])[0]
        n = V / np.linalg.norm(V, axis=1)[:, None]
        Rm = (R_platform2base(P[3], P[4], P[5]) @ self.platform_joints_m.T).T
        return np.hstack([n, np.cross(Rm, n) / length_scale_m])

    def forward(self, lengths_m: np.ndarray, guess_abs: np.ndarray, *, tol_m: float = 1e-12,
                max_iter: int = 50) -> tuple[np.ndarray, float, int]:
        """Forward kinematics by Newton-Raphson (Dieudonne et al., NASA TN D-7067).

        Returns (absolute pose, residual max |L(pose) - L| in m, iterations).
        Raises :class:`KinematicsError` on non-finite input, a singular Jacobian or
        no convergence.
        """
        Lt = np.asarray(lengths_m, dtype=float).reshape(6)
        if not np.all(np.isfinite(Lt)) or np.any(Lt <= 0):
            raise KinematicsError(f"leg lengths must be finite and positive, got {Lt.tolist()}")
        p = np.array(guess_abs, dtype=float).reshape(6)
        res = np.inf
        for it in range(1, max_iter + 1):
            # |V_i| from eq. (5) in numpy, as the Jacobian's: one pose at a time needs no compiled
            # kernel (a process that only loads a platform then never starts numba)
            f = np.linalg.norm(self.leg_vectors(p[None])[0], axis=1) - Lt
            res = float(np.max(np.abs(f)))
            if res <= tol_m:
                return p, res, it - 1
            J = self.jacobian(p)
            if np.linalg.cond(J) > 1e12:
                raise KinematicsError(f"forward kinematics hit a singular Jacobian (cond {np.linalg.cond(J):.3g}) at pose {p.tolist()}")
            step = np.linalg.solve(J, f)
            # damp huge steps (keeps Newton inside the basin for wild guesses)
            sc = max(1.0, np.max(np.abs(step[:3])) / 0.2, np.max(np.abs(step[3:])) / 0.3)
            p = p - step / sc
            if not np.all(np.isfinite(p)):
                break
        raise KinematicsError(f"forward kinematics did not converge in {max_iter} iterations (residual {res:.3g} m) for lengths {Lt.tolist()}")

    def forward_batch(self, lengths_m: np.ndarray, guess_abs: np.ndarray, *, tol_m: float = 1e-10,
                      max_iter: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised Newton FK for (N, 6) lengths from (N, 6) or (6,) guesses; returns (poses, residuals)."""
        Lt = np.atleast_2d(np.asarray(lengths_m, float))
        p = np.broadcast_to(np.asarray(guess_abs, float), Lt.shape).copy()
        for _ in range(max_iter):
            f = self.lengths(p) - Lt
            if np.max(np.abs(f)) <= tol_m:
                break
            J = self.jacobians(p)
            p -= np.linalg.solve(J, f[..., None])[..., 0]
        res = np.max(np.abs(self.lengths(p) - Lt), axis=1)
        return p, res
