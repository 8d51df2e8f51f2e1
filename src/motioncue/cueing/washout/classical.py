"""Classical washout (Reid & Nahon 1985), exact discrete time at the FDM rate.

Channels (platform frame, x fwd, y left, z up):

1. Translational: df = clip(gain * (f - g e_z), +-limit); a = R_platform2base(beta) (df + g e_z) - g e_z;
   x = s / ((s^2 + 2 zeta w s + w^2)(s + w_b)) a   (3rd-order high-pass, integrated twice).
2. Tilt coordination: f_lp = w^2 / (s^2 + 2 zeta w s + w^2) df_xy; pitch = -asin(f_lp_x / g),
   roll = asin(f_lp_y / g) (so gravity in the tilted cabin supplies the sustained force),
   then rate-limited (rate_limit_deg_s) and angle-limited (limit_deg).
3. Rotational: w = clip(gain * omega, +-limit); beta' = T(beta) w;
   beta_hp = s / (s^2 + 2 zeta w s + w^2) beta' (times s / (s + w_b) if w_b > 0).

All linear filters are discretised exactly (zero-order hold on the FDM samples) and run as
one block-diagonal state-space system per channel with preallocated arrays.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from motioncue.config import Strict
from motioncue.lti import tf2ss, zoh


class TransAxis(Strict):
    """One translational channel (surge, sway or heave), platform frame."""

    gain: float = Field(ge=0, le=2, description="scale on this axis's specific force minus gravity, before the "
                                                "limit (0 turns the channel off)")
    limit_mps2: float = Field(gt=0, description="clip of the scaled specific force")
    hp_omega_rad_s: float = Field(gt=0, description="natural frequency w of the 2nd-order high-pass "
                                                    "s^2 / (s^2 + 2 zeta w s + w^2)")
    hp_zeta: float = Field(gt=0, description="damping ratio zeta of that high-pass")
    hp_break_rad_s: float = Field(ge=0, description="break frequency w_b of the extra high-pass s / (s + w_b): "
                                                    "> 0 brings the platform back to neutral under a sustained "
                                                    "force, 0 leaves an offset")


class RotAxis(Strict):
    """One rotational channel (roll, pitch or yaw)."""

    gain: float = Field(ge=0, le=2, description="scale on the aircraft's angular rate about this axis "
                                                "(0 turns the channel off)")
    limit_deg_s: float = Field(gt=0, description="clip of the scaled angular rate")
    hp_omega_rad_s: float = Field(gt=0, description="natural frequency w of the 2nd-order high-pass "
                                                    "s^2 / (s^2 + 2 zeta w s + w^2) on the Euler rate")
    hp_zeta: float = Field(gt=0, description="damping ratio zeta of that high-pass")
    hp_break_rad_s: float = Field(0.0, ge=0, description="break frequency w_b of an extra high-pass "
                                                         "s / (s + w_b); 0: none")


class Tilt(Strict):
    """Tilt coordination: gravity in the tilted cabin supplies sustained surge and sway forces."""

    enabled: bool = Field(True, description="tilt coordination on (true) or off (false)")
    lp_omega_rad_s: float = Field(gt=0, description="natural frequency of the 2nd-order low-pass on the scaled "
                                                    "surge/sway specific force")
    lp_zeta: float = Field(gt=0, description="damping ratio of that low-pass")
    rate_limit_deg_s: float = Field(gt=0, description="largest tilt rate (keep it below the pilot's rotation "
                                                      "threshold, about 3 deg/s)")
    limit_deg: float = Field(gt=0, lt=45, description="largest tilt angle")


def _trans(limit_mps2: float, gain: float = 0.3) -> TransAxis:
    return TransAxis(gain=gain, limit_mps2=limit_mps2, hp_omega_rad_s=4.0, hp_zeta=1.0, hp_break_rad_s=0.5)


def _rot(gain: float, hp_omega_rad_s: float) -> RotAxis:
    return RotAxis(gain=gain, limit_deg_s=30.0, hp_omega_rad_s=hp_omega_rad_s, hp_zeta=1.0, hp_break_rad_s=0.0)


class ClassicalConfig(Strict):
    """The classical washout's configuration (``config/washout/*.yaml``).

    Every key has a default (the light-aircraft tuning of ``config/washout/classical.yaml``,
    which the tests keep equal to these): a YAML file needs only the keys it changes.
    """

    algorithm: Literal["classical"] = Field("classical", description="the washout algorithm (washout.ALGORITHMS)")
    g_mps2: float = Field(9.80665, gt=9.0, lt=10.5, description="gravity removed from and added back to the "
                                                                "specific force")
    surge: TransAxis = Field(default_factory=lambda: _trans(3.0), description="surge channel (x, forward)")
    sway: TransAxis = Field(default_factory=lambda: _trans(3.0, 0.0), description="sway channel (y, left)")
    heave: TransAxis = Field(default_factory=lambda: _trans(5.0), description="heave channel (z, up)")
    tilt: Tilt = Field(default_factory=lambda: Tilt(enabled=True, lp_omega_rad_s=1.0, lp_zeta=1.0,
                                                    rate_limit_deg_s=1.0, limit_deg=2.5),
                       description="tilt coordination")
    roll: RotAxis = Field(default_factory=lambda: _rot(0.0, 1.0), description="roll channel")
    pitch: RotAxis = Field(default_factory=lambda: _rot(0.5, 0.3), description="pitch channel")
    yaw: RotAxis = Field(default_factory=lambda: _rot(0.0, 1.5), description="yaw channel")


class LinearBank:
    """Block-diagonal bank of SISO filters, ZOH-discretised: y = step(u) with len(u) == len(filters)."""

    def __init__(self, tfs: list[tuple[list[float], list[float]]], dt_s: float):
        blocks = [tf2ss(n, d) for n, d in tfs]
        ns = [b[0].shape[0] for b in blocks]
        N, m = sum(ns), len(blocks)
        A = np.zeros((N, N))
        B = np.zeros((N, m))
        C = np.zeros((m, N))
        D = np.zeros((m, m))
        i = 0
        for k, (a, b, c, d) in enumerate(blocks):
            n = a.shape[0]
            A[i:i + n, i:i + n] = a
            B[i:i + n, k] = b[:, 0]
            C[k, i:i + n] = c[0]
            D[k, k] = d[0, 0]
            i += n
        self.Ad, self.Bd = zoh(A, B, dt_s)
        self.C, self.D = C, D
        self.x = np.zeros(N)
        self._xn = np.zeros(N)
        self.y = np.zeros(m)

    def reset(self) -> None:
        """Zero the filter states."""
        self.x[:] = 0.0


def _poly(*factors):
    p = np.array([1.0])
    for f in factors:
        p = np.polymul(p, f)
    return p


class ClassicalWashout:
    """Transport-free classical washout: ``pose = step(f_pilot_body_mps2, omega_body_rad_s)``."""

    def __init__(self, cfg: ClassicalConfig, dt_s: float):
        self.cfg = cfg
        self.dt_s = float(dt_s)
        g = cfg.g_mps2
        self.g = g
        t = [cfg.surge, cfg.sway, cfg.heave]
        self.t_gain = np.array([a.gain for a in t])
        self.t_lim = np.array([a.limit_mps2 for a in t])
        self.trans = LinearBank([
            ([1.0, 0.0], _poly([1.0, 2 * a.hp_zeta * a.hp_omega_rad_s, a.hp_omega_rad_s ** 2], [1.0, a.hp_break_rad_s]))
            for a in t], dt_s)
        tl = cfg.tilt
        w = tl.lp_omega_rad_s
        self.tilt_lp = LinearBank([([w * w], [1.0, 2 * tl.lp_zeta * w, w * w])] * 2, dt_s)
        self.tilt_rate = np.deg2rad(tl.rate_limit_deg_s) * dt_s
        self.tilt_lim = np.deg2rad(tl.limit_deg)
        r = [cfg.roll, cfg.pitch, cfg.yaw]
        self.r_gain = np.array([a.gain for a in r])
        self.r_lim = np.deg2rad([a.limit_deg_s for a in r])
        tfs = []
        for a in r:
            den = [1.0, 2 * a.hp_zeta * a.hp_omega_rad_s, a.hp_omega_rad_s ** 2]
            if a.hp_break_rad_s > 0:
                tfs.append(([1.0, 0.0, 0.0], _poly(den, [1.0, a.hp_break_rad_s])))
            else:
                tfs.append(([1.0, 0.0], den))
        self.rot = LinearBank(tfs, dt_s)
        self.pose = np.zeros(6)
        self.tilt = np.zeros(2)       # [roll, pitch]
        self._last_f = np.array([0.0, 0.0, -g])   # body axes: at rest
        self._last_w = np.zeros(3)
        self.nonfinite_inputs = 0
        self._work = np.zeros(20)
        from motioncue.cueing import _kernels as kernels

        self._kernel = kernels.washout_step
        t, l, r = self.trans, self.tilt_lp, self.rot
        self._kargs = (g, self.t_gain, self.t_lim, self.r_gain, self.r_lim, bool(cfg.tilt.enabled),
                       float(self.tilt_rate), float(self.tilt_lim),
                       t.x, t._xn, t.Ad, t.Bd, t.C, t.D, l.x, l._xn, l.Ad, l.Bd, l.C, l.D,
                       r.x, r._xn, r.Ad, r.Bd, r.C, r.D, self._work)

    def kernel_io(self) -> tuple:
        """((last_f, last_w, pose, tilt), args) for cueing._kernels.washout_step / flight._fused.cue_chunk."""
        return (self._last_f, self._last_w, self.pose, self.tilt), self._kargs

    def reset(self) -> None:
        """Zero every filter and the tilt; the platform returns to neutral."""
        self.trans.reset()
        self.tilt_lp.reset()
        self.rot.reset()
        self.pose[:] = 0.0
        self.tilt[:] = 0.0
        self._last_f[:] = (0.0, 0.0, -self.g)
        self._last_w[:] = 0.0
        self.nonfinite_inputs = 0

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        """One FDM period; returns the pose offset [x, y, z, roll, pitch, yaw] (a view, reused).

        A non-finite input sample is replaced by the last finite one (and counted in
        ``nonfinite_inputs``), so NaN never enters the filter states.
        """
        fb = np.asarray(f_pilot_body_mps2, float)
        wb = np.asarray(omega_body_rad_s, float)
        self.nonfinite_inputs += self._kernel(fb, wb, self._last_f, self._last_w, self.pose, self.tilt, *self._kargs)
        return self.pose
