"""Compiled (numba) kernel of the classical washout (mirrors :class:`.washout.classical.ClassicalWashout`)."""

from __future__ import annotations

import math

from numba import njit

from motioncue._jit import clip_sym, rot_zyx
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
        df[i] = clip_sym(v, t_lim[i])
    roll, pitch, yaw = pose[3], pose[4], pose[5]
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rot_zyx(roll, pitch, yaw)
    cr, sr, cp = math.cos(roll), math.sin(roll), math.cos(pitch)
    u0, u1, u2 = df[0], df[1], df[2] + g
    a = work[3:6]
    a[0] = R00 * u0 + R01 * u1 + R02 * u2
    a[1] = R10 * u0 + R11 * u1 + R12 * u2
    a[2] = R20 * u0 + R21 * u1 + R22 * u2 - g
    xyz = work[6:9]
    _lin_step(tx, txn, tA, tB, tC, tD, a, xyz)
    if tilt_on:
        flp = work[9:11]
        _lin_step(lx, lxn, lA, lB, lC, lD, df[0:2], flp)
        smax = math.sin(tilt_lim)
        s0 = flp[0] / g
        s1 = flp[1] / g
        s0 = clip_sym(s0, smax)
        s1 = clip_sym(s1, smax)
        tr = math.asin(s1)
        tp = -math.asin(s0)
        d0 = tr - tilt[0]
        d1 = tp - tilt[1]
        d0 = clip_sym(d0, tilt_rate)
        d1 = clip_sym(d1, tilt_rate)
        tilt[0] += d0
        tilt[1] += d1
        for i in range(2):
            tilt[i] = clip_sym(tilt[i], tilt_lim)
    ws = work[11:14]
    ws[0], ws[1], ws[2] = w0 * r_gain[0], w1 * r_gain[1], w2 * r_gain[2]
    for i in range(3):
        ws[i] = clip_sym(ws[i], r_lim[i])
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
