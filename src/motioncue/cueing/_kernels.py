"""Compiled (numba) kernel of the classical washout (mirrors :class:`.washout.classical.ClassicalWashout`)."""

from __future__ import annotations

import math

from numba import njit

from motioncue._jit import predict as _predict


@njit(cache=True, inline="always")
def _lin_step(x, xn, Ad, Bd, C, D, u, y):
    """y = C x + D u, then x <- Ad x + Bd u (one period of a LinearBank)."""
    _predict(x, u, C, D, y)
    _predict(x, u, Ad, Bd, xn)
    for i in range(x.shape[0]):
        x[i] = xn[i]


@njit(cache=True)
def washout_step(fb, wb, last_f, last_w, pose, tilt, g, t_gain, t_lim, r_gain, r_lim, tilt_on, tilt_rate, tilt_lim,
                 tx, txn, tA, tB, tC, tD, lx, lxn, lA, lB, lC, lD, rx, rxn, rA, rB, rC, rD, work):
    """One classical-washout period (mirrors ClassicalWashout.step); returns the count of non-finite inputs."""
    bad = 0
    ok = math.isfinite(fb[0]) and math.isfinite(fb[1]) and math.isfinite(fb[2])
    if ok:
        last_f[0], last_f[1], last_f[2] = fb[0], fb[1], fb[2]
    else:
        bad += 1
    ok = math.isfinite(wb[0]) and math.isfinite(wb[1]) and math.isfinite(wb[2])
    if ok:
        last_w[0], last_w[1], last_w[2] = wb[0], wb[1], wb[2]
    else:
        bad += 1
    f0, f1, f2 = last_f[0], -last_f[1], -last_f[2]
    w0, w1, w2 = last_w[0], -last_w[1], -last_w[2]
    df = work[0:3]
    df[0], df[1], df[2] = f0, f1, f2 - g
    for i in range(3):
        v = df[i] * t_gain[i]
        df[i] = t_lim[i] if v > t_lim[i] else (-t_lim[i] if v < -t_lim[i] else v)
    roll, pitch, yaw = pose[3], pose[4], pose[5]
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    u0, u1, u2 = df[0], df[1], df[2] + g
    a = work[3:6]
    a[0] = (cy * cp) * u0 + (cy * sp * sr - sy * cr) * u1 + (cy * sp * cr + sy * sr) * u2
    a[1] = (sy * cp) * u0 + (sy * sp * sr + cy * cr) * u1 + (sy * sp * cr - cy * sr) * u2
    a[2] = (-sp) * u0 + (cp * sr) * u1 + (cp * cr) * u2 - g
    xyz = work[6:9]
    _lin_step(tx, txn, tA, tB, tC, tD, a, xyz)
    if tilt_on:
        flp = work[9:11]
        _lin_step(lx, lxn, lA, lB, lC, lD, df[0:2], flp)
        smax = math.sin(tilt_lim)
        s0 = flp[0] / g
        s1 = flp[1] / g
        s0 = smax if s0 > smax else (-smax if s0 < -smax else s0)
        s1 = smax if s1 > smax else (-smax if s1 < -smax else s1)
        tr = math.asin(s1)
        tp = -math.asin(s0)
        d0 = tr - tilt[0]
        d1 = tp - tilt[1]
        d0 = tilt_rate if d0 > tilt_rate else (-tilt_rate if d0 < -tilt_rate else d0)
        d1 = tilt_rate if d1 > tilt_rate else (-tilt_rate if d1 < -tilt_rate else d1)
        tilt[0] += d0
        tilt[1] += d1
        for i in range(2):
            tilt[i] = tilt_lim if tilt[i] > tilt_lim else (-tilt_lim if tilt[i] < -tilt_lim else tilt[i])
    ws = work[11:14]
    ws[0], ws[1], ws[2] = w0 * r_gain[0], w1 * r_gain[1], w2 * r_gain[2]
    for i in range(3):
        ws[i] = r_lim[i] if ws[i] > r_lim[i] else (-r_lim[i] if ws[i] < -r_lim[i] else ws[i])
    tp_ = math.tan(pitch)
    e = work[14:17]
    e[0] = ws[0] + sr * tp_ * ws[1] + cr * tp_ * ws[2]
    e[1] = cr * ws[1] - sr * ws[2]
    e[2] = (sr / cp) * ws[1] + (cr / cp) * ws[2]
    beta = work[17:20]
    _lin_step(rx, rxn, rA, rB, rC, rD, e, beta)
    pose[0], pose[1], pose[2] = xyz[0], xyz[1], xyz[2]
    pose[3] = beta[0] + tilt[0]
    pose[4] = beta[1] + tilt[1]
    pose[5] = beta[2]
    return bad
