"""Numpy references of the product's compiled parts: the specifications the kernels are judged by.

The product runs only its compiled code (numba kernels); the readable numpy versions of the
same equations live here, in the tests, as oracles: each test of a part runs on the product and
on its reference and asserts the physics of both, and tests/*/test_kernels.py asserts that they
agree number for number.
"""

from __future__ import annotations

import math

import numpy as np

from motioncue.cueing.effects import EFFECT_NAMES, EffectsGenerator
from motioncue.cueing.fdm import EffectInputs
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


class ReferenceEffects(EffectsGenerator):
    """The motion effects in numpy, one period at a time: the specification cueing._kernels.effects_run mirrors."""

    def run(self, rows: np.ndarray, acc_out: np.ndarray | None = None):
        """``step`` per row (EffectInputs.to_array rows), logged as the product's ``run`` returns them."""
        rows = np.ascontiguousarray(rows, float)
        m, ne = rows.shape[0], len(EFFECT_NAMES)
        offs, parts = np.zeros((m, 6)), np.zeros((m, ne, 6))
        act, inten = np.zeros((m, ne), bool), np.zeros((m, ne))
        for i in range(m):
            offs[i] = self.step(EffectInputs.from_array(rows[i]))
            parts[i], act[i], inten[i] = self.parts, self.active, self.intensity
            if acc_out is not None:
                acc_out[i] = self.acceleration()
        return offs, parts, act, inten

    def step(self, e) -> np.ndarray:
        """The specification of one period (the compiled kernel mirrors it)."""
        ne = len(EFFECT_NAMES)
        cfg, p, det = self.cfg, self.params, self.det
        I = np.zeros(ne)
        pulses = np.zeros(5)
        wow = np.asarray(e.gear_wow, bool)
        if det[0] == 0.0:
            det[1:4] = wow
            det[0] = 1.0
        fresh = wow & (det[1:4] == 0.0) & (det[4:7] >= p[3]) & bool(self.enabled[1])
        cv = np.maximum(np.asarray(e.gear_compression_velocity_mps, float), 0.0)
        pulses[:3] = np.where(fresh, np.minimum(cv / p[2], 1.0), 0.0)
        det[4:7] = np.where(wow, 0.0, det[4:7] + 1.0)
        det[1:4] = wow
        pos = float(e.gear_pos_norm)
        if det[7] == 0.0:
            det[8], det[7] = pos, 1.0
        d = pos - det[8]
        moving = abs(d) > 1e-9
        if self.enabled[5]:
            if moving and det[9] == 0.0:
                det[10] = 1.0 if d > 0 else -1.0
                pulses[3], pulses[4] = det[10] * cfg.gear_kick.unlock_fraction, 1.0
            elif det[9] != 0.0 and not moving and (pos >= 1.0 - 1e-6 or pos <= 1e-6):
                pulses[3], pulses[4] = det[10], 2.0
        det[9], det[8] = float(moving), pos
        if self.enabled[0]:
            v = min(max(float(e.ground_speed_mps), 0.0) / p[1], 1.0)
            I[0] = cfg.runway.roughness * math.sqrt(v) * (float(np.count_nonzero(wow)) / 3.0)
        if self.enabled[2]:
            a_stall = p[4] if p[4] > 0 else (e.alpha_stall_rad if e.alpha_stall_rad > 0 else p[5])
            if e.vc_mps >= p[7]:
                I[2] = min(max((e.alpha_rad - (a_stall - p[6])) / p[6], 0.0), 1.0)
        q = max(float(e.qbar_pa), 0.0)
        if self.enabled[3]:
            I[3] = min(max(e.flap_pos_norm, 0.0) * q / p[8], 1.0)
        if self.enabled[4]:
            I[4] = min((max(e.spoiler_pos_norm, 0.0) + max(e.speedbrake_pos_norm, 0.0)) * q / p[9], 1.0)
        if self.enabled[6]:
            I[6] = min(max(e.engine_rpm / p[11], e.engine_n2_pct / p[12], 0.0), 1.0)
        if not self.excite:
            I[:] = 0.0
            pulses[:] = 0.0
        noise = self._noise_tape(1)[:, 0]
        u = np.zeros(self.n_channels)
        for k in (0, 2, 3, 4, 6):
            ch = self._noise_ch[k]
            if len(ch) and I[k] > 0.0:
                u[ch] = I[k] * noise[k, self.ch_axis[ch]]
        ch = self._noise_ch[1]
        if len(ch):
            u[ch] = self.gear_sign[ch] @ pulses[:3]
        ch = self._noise_ch[5]
        if len(ch):
            u[ch] = pulses[3]
        u *= self.ch_amp
        if self.n_channels:
            self.x = np.matmul(self.Ad, self.x[:, :, None])[:, :, 0] + self.Bd * u[:, None]
        y = np.einsum("ij,ij->i", self.c_disp, self.x)
        flat = np.zeros(ne * 6)
        np.add.at(flat, self.ch_effect * 6 + self.ch_axis, y)
        self.parts[:] = flat.reshape(ne, 6)
        np.sum(self.parts, axis=0, out=self.offset)
        self.intensity[:] = I
        self.intensity[1] = float(np.max(pulses[:3]))
        self.intensity[5] = abs(float(pulses[3]))
        excited = (self.intensity > 0.0) & self.enabled
        self.last_excited[excited] = self.k
        self.active[:] = self.enabled & (self.k - self.last_excited < self.ring_steps)
        self._record_events(pulses[None], e.to_array()[None], self.k)
        self.k += 1
        return self.offset
