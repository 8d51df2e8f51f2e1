"""Numpy references of the product's compiled parts: the specifications the kernels are judged by.

The product runs only its compiled code (numba kernels); the readable numpy versions of the
same equations live here, in the tests, as oracles: each test of a part runs on the product and
on its reference and asserts the physics of both, and tests/*/test_kernels.py asserts that they
agree number for number.
"""

from __future__ import annotations

import numpy as np

from motioncue.cueing.washout.classical import ClassicalWashout
from motioncue.stewart.workspace import _GRID, ClampResult, WorkspaceClamp
from motioncue.stewart.frames import body_to_platform, euler_rate_matrix
from motioncue.stewart.kinematics import R_platform2base


def bank_step(bank, u: np.ndarray) -> np.ndarray:
    """One period of a washout LinearBank: y = C x + D u, then x <- Ad x + Bd u (ZOH)."""
    y = bank.C @ bank.x + bank.D @ u
    bank.x[:] = bank.Ad @ bank.x + bank.Bd @ u
    return y


class ReferenceWashout(ClassicalWashout):
    """The classical washout in numpy (cueing/washout/classical.py's module docstring, step by step)."""

    def __init__(self, cfg, dt_s: float):
        super().__init__(cfg, dt_s)
        self._gz = np.array([0.0, 0.0, self.g])

    def kernel_io(self):
        return None                      # not compiled: the in-process chain steps it per period

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        if np.isfinite(f_pilot_body_mps2).all():
            self._last_f[:] = f_pilot_body_mps2
        else:
            self.nonfinite_inputs += 1
        if np.isfinite(omega_body_rad_s).all():
            self._last_w[:] = omega_body_rad_s
        else:
            self.nonfinite_inputs += 1
        f = body_to_platform(self._last_f, np.zeros(3))
        w = body_to_platform(self._last_w, np.zeros(3))
        g = self.g
        # translational: scaled, limited specific force without gravity, to the base frame
        df = f - self._gz
        df *= self.t_gain
        np.clip(df, -self.t_lim, self.t_lim, out=df)
        roll, pitch, yaw = self.pose[3], self.pose[4], self.pose[5]
        R = R_platform2base(roll, pitch, yaw)
        a = R @ (df + self._gz) - self._gz
        xyz = bank_step(self.trans, a)
        # tilt coordination
        if self.cfg.tilt.enabled:
            flp = bank_step(self.tilt_lp, df[:2])
            s = np.clip(flp / g, -np.sin(self.tilt_lim), np.sin(self.tilt_lim))
            target_roll, target_pitch = np.arcsin(s[1]), -np.arcsin(s[0])
            d = np.clip(np.array([target_roll, target_pitch]) - self.tilt, -self.tilt_rate, self.tilt_rate)
            self.tilt += d
            np.clip(self.tilt, -self.tilt_lim, self.tilt_lim, out=self.tilt)
        # rotational: scaled, limited rates -> Euler rates -> high-pass -> angle
        ws = np.clip(w * self.r_gain, -self.r_lim, self.r_lim)
        eul_rate = euler_rate_matrix(roll, pitch) @ ws
        beta_hp = bank_step(self.rot, eul_rate)
        p = self.pose
        p[0:3] = xyz
        p[3] = beta_hp[0] + self.tilt[0]
        p[4] = beta_hp[1] + self.tilt[1]
        p[5] = beta_hp[2]
        return p


class ReferenceClamp(WorkspaceClamp):
    """The workspace clamp in numpy: the same search (three refinements of a 17-point grid from the
    previous output towards the request), with the platform's own limit checks as the predicate."""

    def _largest_feasible(self, start: np.ndarray, end: np.ndarray, ok) -> tuple[float, np.ndarray]:
        """Largest t in [0, 1] with ok(start + t (end - start)) (start assumed ok); 3 grid refinements."""
        lo, hi = 0.0, 1.0
        d = end - start
        for _ in range(3):
            ts = lo + (hi - lo) * _GRID
            good = ok(np.ascontiguousarray(start[None] + ts[:, None] * d[None]))
            if good[-1]:
                return ts[-1], start + ts[-1] * d
            bad = np.flatnonzero(~good)
            first_bad = bad[0] if bad.size else len(ts) - 1
            k = max(first_bad - 1, 0)
            if not good[k]:
                return lo, start + lo * d
            lo, hi = ts[k], ts[k + 1]
        return lo, start + lo * d

    def _largest_reachable(self, start: np.ndarray, end: np.ndarray, speed: bool) -> tuple[float, np.ndarray]:
        """The static search of clamp_static in numpy: the platform's own feasibility as the predicate."""
        assert not speed
        pl = self.pl
        return self._largest_feasible(start, end, lambda P: pl.feasible(pl.neutral_abs + P))

    def step(self, request: np.ndarray) -> ClampResult:
        """The clamp of stewart/workspace.py's module docstring in numpy: static search, then the leg speed."""
        pl = self.pl
        neutral = pl.neutral_abs
        req, acted, scale = self.clamp_static(request)
        # leg speed: shrink the step from the previous output
        vstep = pl.leg_max_speed_mps * self.dt
        prev = self.prev
        prev_L = self.prev_L

        def speed_ok(P):
            L = np.empty((len(P), 6))
            ok = pl.limit_mask(np.ascontiguousarray(neutral + P), lengths_out=L) == 0
            return np.all(np.abs(L - prev_L) <= vstep, axis=1) & ok

        L = pl.joints.lengths((neutral + req)[None])[0]
        if np.any(np.abs(L - prev_L) > vstep):
            acted.append("leg_speed")
            _, req = self._largest_feasible(prev, req, speed_ok)
            L = pl.joints.lengths((neutral + req)[None])[0]
        for k in acted:
            self.counts[k] += 1
        self.prev = req.copy()
        self.prev_L = L.copy()
        return ClampResult(pose_offset=req, lengths_m=L, limits=tuple(acted), scale=scale)


def make_clamp(platform, dt_s: float, compiled: bool = True, **kw) -> WorkspaceClamp:
    """The product's clamp (compiled) or its numpy reference, with the same arguments."""
    return (WorkspaceClamp if compiled else ReferenceClamp)(platform, dt_s, **kw)
