"""Numpy references of the product's compiled parts: the specifications the kernels are judged by.

The product runs only its compiled code (numba kernels); the readable numpy versions of the
same equations live here, in the tests, as oracles: each test of a part runs on the product and
on its reference and asserts the physics of both, and tests/*/test_kernels.py asserts that they
agree number for number.
"""

from __future__ import annotations

import math

import numpy as np

from motioncue.control.loop import ControlLoop
from motioncue.control.model import COORD_STATES, RATE_STATES
from motioncue.control.shaping import stop_distance, stop_speed
from motioncue.control.tolerances import TOL as _TOL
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


# ----------------------------------------------------------------------------- the control loop
def _stop_point(sh, w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where braking along ``v`` (applied from ``w`` this period) at a(v) stops (m)."""
    s = float(np.abs(v).max())
    if s <= 0.0:
        return w.copy()
    a = sh.accel_along(v)
    return w + v * (stop_distance(s, a, sh.dt) / s)

def _brake(sh, v: np.ndarray) -> np.ndarray:
    """The braking step from velocity ``v``: the same direction, a(v) T slower (keeps the stop point)."""
    s = float(np.abs(v).max())
    if s <= 0.0:
        return np.zeros_like(v)
    a = sh.accel_along(v)
    return v * (max(s - a * sh.dt, 0.0) / s)

def _interpolate(sh, target: np.ndarray) -> np.ndarray:
    """Stage 1: the interpolated target of this period (ramps between samples)."""
    st = sh.istate
    if np.any(target != sh.last_in):              # a new sample
        if st[4] >= 1 and st[2] <= sh.n_interval_max:
            st[3] = st[2] if st[3] == 0 else 0.5 * (st[3] + st[2])
        st[4] = min(st[4] + 1, 2)
        st[2] = 0.0
        st[1] = 0.0
        sh.g_from[:] = sh.g
        sh.last_in[:] = target
    st[2] += 1.0
    if not sh.interpolate or st[3] <= 1.0:
        sh.g[:] = sh.last_in
    else:
        st[1] = min(st[1] + 1.0, st[3])
        f = st[1] / st[3]
        sh.g[:] = sh.g_from + (sh.last_in - sh.g_from) * f
    return sh.g


def shaper_step(sh, target_m: np.ndarray) -> np.ndarray:
    """One period of control.shaping.ReferenceShaper in numpy (its module docstring's stages 1-3)."""
    T = sh.dt
    g = sh.project(_interpolate(sh, np.asarray(target_m, float)), np.empty_like(sh.w))
    w, wd = sh.w, sh.wd
    e = g - w
    emax = float(np.abs(e).max())
    if emax > 0.0:
        a_dir = sh.accel_along(e)
        sp = min(stop_speed(emax, a_dir, T), sh.vmax)
        vdes = e * (sp / emax)
    else:
        vdes = np.zeros_like(w)
    dv = vdes - wd
    c = 1.0
    dmax = float(np.abs(dv).max())
    if dmax > 0.0:
        c = min(c, sh.amax * T * (1 + _TOL) / dmax)
        if sh.Macc is not None and sh.S is None:
            mv = float(np.abs(sh.Macc @ dv).max())
            if mv > 0.0:
                c = min(c, sh.vbudget * T * (1 + _TOL) / mv)
        elif sh.Macc is not None:
            # each leg's voltage after the step, alpha + beta c: acceleration and back-EMF
            alpha = sh.S @ wd
            beta = sh.Macc @ dv / T + sh.S @ dv
            B = sh.vbudget
            for a_i, b_i in zip(alpha, beta):
                cm = (B - a_i) / b_i if b_i > 0 else ((B + a_i) / -b_i if b_i < 0 else c)
                c = min(c, max(cm, 0.0))
    v = wd + dv * c
    gh = sh.guard_hold
    if sh.in_safe_set(w, gh) and not sh.in_safe_set(_stop_point(sh, w, v), gh):
        vb = _brake(sh, wd)
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            if sh.in_safe_set(_stop_point(sh, w, vb + (v - vb) * mid), gh):
                lo = mid
            else:
                hi = mid
        v = vb + (v - vb) * lo
    k = int(sh.istate[0])
    sh.Wdd[k] = (v - wd) / T
    wd[:] = v
    w += v * T
    sh.W[k] = w
    sh.Wd[k] = v
    sh.istate[0] = (k + 1) % sh.n_jerk
    sh.r[:] = sh.W.mean(axis=0)
    sh.rd[:] = sh.Wd.mean(axis=0)
    sh.rdd[:] = sh.Wdd.mean(axis=0)
    return sh.r


def _saturate_about(out: np.ndarray, du: np.ndarray, u0: np.ndarray, vmax: float, keep_direction: bool) -> bool:
    """out <- u0 + f du inside +-vmax (f = 1 if it fits, else the largest f keeping every leg inside when
    ``keep_direction``, else each leg clipped alone); True when saturated."""
    x = u0 + du
    over = ((x > vmax) & (du > 0)) | ((x < -vmax) & (du < 0))
    f = 1.0
    if np.any(over):
        lim = np.where(du > 0, vmax - u0, -vmax - u0)
        f = max(0.0, float(np.min(lim[over] / du[over])))
    np.clip(u0 + (du * f if keep_direction else du), -vmax, vmax, out=out)
    return f < 1.0


def controller_step(c, r_m: np.ndarray, x_hat: np.ndarray, rd_mps: np.ndarray | None = None,
                rdd_mps2: np.ndarray | None = None, y_m: np.ndarray | None = None) -> np.ndarray:
    """One period of control.controller.TrackingController in numpy: its docstring's law, with the
    arguments of TrackingController.step."""
    u = c.u_raw
    if c.feedforward and rd_mps is not None and rdd_mps2 is not None:
        xr = c.x_ref
        q = c.Pinv @ r_m
        v = c.Pinv @ rd_mps
        xr[COORD_STATES] = q
        xr[RATE_STATES] = v
        c.u_ff[:] = c.B6inv @ (c.Pinv @ rdd_mps2 - c.Mq @ q - c.Mv @ v)
        np.subtract(x_hat, xr, out=c._dx)
        np.dot(c.K1, c._dx, out=u)
        u += c.u_ff
    else:
        np.dot(c.K1, x_hat, out=u)
    u += c.K2 @ c.z
    vmax = c.vmax
    peak = float(np.max(np.abs(u)))
    c.saturated = peak > vmax
    if c.u0 is not None:
        c.saturated = _saturate_about(c.u, u, c.u0, vmax, c.method == "direction_backcalc")
        np.subtract(c.u, c.u0, out=c.u_dev)
        u += c.u0
    elif c.method == "direction_backcalc":
        c.u[:] = u * (vmax / peak) if c.saturated else u
        np.clip(c.u, -vmax, vmax, out=c.u)    # u * (vmax / peak) can exceed vmax by 1 ulp
    else:
        np.clip(u, -vmax, vmax, out=c.u)
    e = c._e
    np.dot(c.E, x_hat, out=e)
    if y_m is not None:
        ti = c.track_in_y
        meas = ti >= 0
        e[meas] = y_m[ti[meas]]
    np.subtract(r_m, e, out=e)
    if c.method == "clamp":
        if not c.saturated:
            c.z += c.T * e
    elif c.method == "none":
        c.z += c.T * e
    else:
        c.z += c.T * e
        if c.saturated:
            c.z += c.aw_gain * (c.K2inv @ (c.u - u))
    return c.u


class ReferenceLoop(ControlLoop):
    """The 1 kHz loop in numpy: the shaper, the controller and the loop's own sequence of
    control.loop.ControlLoop.step written out (observer and plant are the product's)."""

    @property
    def fusable(self) -> bool:
        return False                      # run_periods steps it period by period

    def step(self, target_lengths_m, y_measured_m=None, age=0):
        """One control period (see ControlLoop.step), every part in numpy."""
        np.subtract(target_lengths_m, self.neutral, out=self._target_dev)
        if self.shaping:
            r = shaper_step(self.shaper, self._target_dev)
            rd, rdd = self.shaper.rd, self.shaper.rdd
        else:
            r, rd, rdd = self._target_dev, None, None
        self.r[:] = r
        if y_measured_m is not None:
            y = np.asarray(y_measured_m, float) - self.neutral
        elif self.plant is not None:
            y = self.plant.y          # measured after the last period (or at reset)
        else:
            y = self._y_last          # none new (age None): only predicted
        self._y_last = y
        xh = self.state_estimate(y, age)
        if age != 0 and self.observer is not None:
            y = self._y_pred                  # the estimate's leg lengths (none or a late measurement)
            np.dot(self.observer.H, xh, out=y)
        u = controller_step(self.ctrl, self.r, xh, rd, rdd, y)
        self.u[:] = u
        if self.plant is not None:
            self.plant.step(self.u)
        self.k += 1
        return self.u

def make_loop(d, pl, compiled: bool = True, **kw) -> ControlLoop:
    """The product's loop (compiled) or its numpy reference, with the same arguments."""
    return (ControlLoop if compiled else ReferenceLoop)(d, pl, **kw)
