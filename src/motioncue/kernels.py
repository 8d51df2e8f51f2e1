"""Compiled (numba) kernels of the 1 kHz hot path: shaper, observer, controller, plant.

They mirror, operation for operation, the readable numpy implementations in
:mod:`shaping`, :mod:`observer`, :mod:`controller` and :mod:`plant`, which stay the
specification and the test oracle (``tests/test_kernels.py`` checks agreement to 1e-12).
Every kernel works in place on preallocated arrays: no allocation per period, no
Python-level loop over legs. ``cache=True`` compiles once per machine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

AW_NONE, AW_CLAMP, AW_BACKCALC, AW_DIRECTION = 0, 1, 2, 3
AW_CODES = {"none": AW_NONE, "clamp": AW_CLAMP, "backcalc": AW_BACKCALC, "direction_backcalc": AW_DIRECTION}


@njit(cache=True, inline="always")
def _curve(d: float, a: float, T: float) -> float:
    if d < 0.0:
        d = 0.0
    h = 0.5 * a * T
    out = math.sqrt(2.0 * a * d + h * h) - h
    lim = d / T
    return out if out < lim else lim


@njit(cache=True)
def shaper_step(r, rd, rdd, target, v, ds, tmp, vmax, amax, T, use_macc, Macc, vbudget, ag,
                use_bounds, lo, hi, use_hold, G, G1, hold_v):
    n = r.shape[0]
    emax = 0.0
    for i in range(n):
        tmp[i] = target[i] - r[i]          # e
        a = abs(tmp[i])
        if a > emax:
            emax = a
    if emax > 1e-12:
        a_dir = amax
        if use_macc:
            cost = 0.0
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += Macc[i, j] * tmp[j]
                if abs(s) > cost:
                    cost = abs(s)
            cost /= emax
            if cost > 0.0:
                cand = vbudget / cost
                if cand < a_dir:
                    a_dir = cand
        sfrac = np.inf
        for i in range(n):
            ae = abs(tmp[i])
            if ae > 1e-12:
                c = _curve(ae, a_dir, T)
                if c > vmax:
                    c = vmax
                f = c / ae
                if f < sfrac:
                    sfrac = f
        for i in range(n):
            v[i] = tmp[i] * sfrac
        if use_hold:
            worst = 1.0
            for i in range(n):
                g = 0.0
                gd = 0.0
                for j in range(n):
                    g += G[i, j] * r[j]
                    gd += G[i, j] * v[j]
                decel = a_dir * G1[i]
                for sign in (1.0, -1.0):
                    dist = hold_v - sign * g
                    if dist < 0.0:
                        dist = 0.0
                    rate = sign * gd
                    h = 0.5 * decel * T
                    allow = math.sqrt(2.0 * decel * dist + h * h) - h
                    if dist / T < allow:
                        allow = dist / T
                    if rate > allow:
                        f = allow / rate
                        if f < worst:
                            worst = f
            if worst < 1.0:
                if worst < 0.0:
                    worst = 0.0
                for i in range(n):
                    v[i] *= worst
    else:
        for i in range(n):
            v[i] = 0.0
    for i in range(n):
        ds[i] = 0.0
    if use_bounds:
        for i in range(n):
            w = _curve(hi - r[i], ag, T)
            x = w - rd[i]
            if x < ds[i]:
                ds[i] = x
            w = _curve(r[i] - lo, ag, T)
            x = -w - rd[i]
            if x > ds[i]:
                ds[i] = x
    dmax = 0.0
    for i in range(n):
        tmp[i] = v[i] - (rd[i] + ds[i])
        if abs(tmp[i]) > dmax:
            dmax = abs(tmp[i])
    c = 1.0
    if dmax > 0.0:
        for i in range(n):
            at = abs(tmp[i])
            if at > 0.0:
                room = amax * T - abs(ds[i])
                if room < 0.0:
                    room = 0.0
                lim = room / at
                if lim < c:
                    c = lim
        if use_macc and math.isfinite(vbudget):
            cm_min = np.inf
            for i in range(n):
                alpha = 0.0
                beta = 0.0
                for j in range(n):
                    alpha += Macc[i, j] * ds[j]
                    beta += Macc[i, j] * tmp[j]
                alpha /= T
                beta /= T
                if beta > 0.0:
                    cm = (vbudget - alpha) / beta
                elif beta < 0.0:
                    cm = (vbudget + alpha) / -beta
                else:
                    cm = np.inf
                if cm < 0.0:
                    cm = 0.0
                if cm < cm_min:
                    cm_min = cm
            if cm_min < c:
                c = cm_min
    if c < 0.0:
        c = 0.0
    for i in range(n):
        v[i] = rd[i] + ds[i] + tmp[i] * c
    if use_bounds:
        bad = False
        for i in range(n):
            if v[i] > _curve(hi - r[i], ag, T) or v[i] < -_curve(r[i] - lo, ag, T):
                bad = True
        if bad:
            for i in range(n):
                v[i] = rd[i] + ds[i]
    for i in range(n):
        rdd[i] = (v[i] - rd[i]) / T
        rd[i] = v[i]
        r[i] += v[i] * T


@njit(cache=True)
def observer_step(x, xp, inn, Phi, Gam, H, L, y, u_prev):
    n = x.shape[0]
    m = u_prev.shape[0]
    p = y.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += Phi[i, j] * x[j]
        for j in range(m):
            s += Gam[i, j] * u_prev[j]
        xp[i] = s
    for i in range(p):
        s = 0.0
        for j in range(n):
            s += H[i, j] * xp[j]
        inn[i] = y[i] - s
    for i in range(n):
        s = 0.0
        for j in range(p):
            s += L[i, j] * inn[j]
        x[i] = xp[i] + s


@njit(cache=True)
def controller_step(u, u_raw, z, xh, r, rd, rdd, use_ff, Pinv, B6inv, Mq, Mv, K1, K2, K2inv, E,
                    vmax, T, method, aw_gain, xr, qv, tmp6):
    n = xh.shape[0]
    m = u.shape[0]
    q_n = z.shape[0]
    if use_ff:
        h = n // 2
        for i in range(h):
            sq = 0.0
            sv = 0.0
            sa = 0.0
            for j in range(h):
                sq += Pinv[i, j] * r[j]
                sv += Pinv[i, j] * rd[j]
                sa += Pinv[i, j] * rdd[j]
            xr[2 * i + 1] = sq
            xr[2 * i] = sv
            qv[i] = sa
        for i in range(h):
            s = qv[i]
            for j in range(h):
                s -= Mq[i, j] * xr[2 * j + 1] + Mv[i, j] * xr[2 * j]
            tmp6[i] = s
        for i in range(m):
            s = 0.0
            for j in range(h):
                s += B6inv[i, j] * tmp6[j]
            for j in range(n):
                s += K1[i, j] * (xh[j] - xr[j])
            u_raw[i] = s
    else:
        for i in range(m):
            s = 0.0
            for j in range(n):
                s += K1[i, j] * xh[j]
            u_raw[i] = s
    peak = 0.0
    for i in range(m):
        s = 0.0
        for j in range(q_n):
            s += K2[i, j] * z[j]
        u_raw[i] += s
        if abs(u_raw[i]) > peak:
            peak = abs(u_raw[i])
    sat = peak > vmax
    if method == AW_DIRECTION:
        f = vmax / peak if sat else 1.0
        for i in range(m):
            u[i] = u_raw[i] * f
    else:
        for i in range(m):
            x = u_raw[i]
            u[i] = vmax if x > vmax else (-vmax if x < -vmax else x)
    for i in range(q_n):
        s = 0.0
        for j in range(n):
            s += E[i, j] * xh[j]
        tmp6[i] = r[i] - s
    if method == AW_CLAMP:
        if not sat:
            for i in range(q_n):
                z[i] += T * tmp6[i]
    elif method == AW_NONE:
        for i in range(q_n):
            z[i] += T * tmp6[i]
    else:
        for i in range(q_n):
            z[i] += T * tmp6[i]
        if sat:
            for i in range(q_n):
                s = 0.0
                for j in range(m):
                    s += K2inv[i, j] * (u[j] - u_raw[j])
                z[i] += aw_gain * s
    return sat


@njit(cache=True)
def plant_step(x, xn, y, Phi, Gam, H, u):
    n = x.shape[0]
    m = u.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += Phi[i, j] * x[j]
        for j in range(m):
            s += Gam[i, j] * u[j]
        xn[i] = s
    for i in range(n):
        x[i] = xn[i]
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(n):
            s += H[i, j] * x[j]
        y[i] = s


# ---------------------------------------------------------------------------- workspace
LIM_STROKE, LIM_JOINT, LIM_CLEARANCE, LIM_HOLD, LIM_NONFINITE = 1, 2, 4, 8, 16


@njit(cache=True)
def _seg_dist(p0, p1, q0, q1) -> float:
    d1x, d1y, d1z = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    d2x, d2y, d2z = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    den = a * e - b * b
    s = 0.0
    if den > 1e-15:
        s = (b * f - c * e) / den
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = -c / a
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    elif t > 1.0:
        t = 1.0
        s = (b - c) / a
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    dx = (p0[0] + d1x * s) - (q0[0] + d2x * t)
    dy = (p0[1] + d1y * s) - (q0[1] + d2y * t)
    dz = (p0[2] + d1z * s) - (q0[2] + d2z * t)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def check_poses(P, F, Mj, base_axes, platform_axes, lo, hi, cos_b, cos_p, need, Ln, use_hold, G, hold_lim, out, L):
    """Bitmask of violated static limits for absolute poses P (N, 6); leg lengths into L (N, 6)."""
    N = P.shape[0]
    top = np.empty((6, 3))
    for n in range(N):
        mask = 0
        ok = True
        for k in range(6):
            if not math.isfinite(P[n, k]):
                ok = False
        if not ok:
            out[n] = LIM_NONFINITE
            for i in range(6):
                L[n, i] = np.nan
            continue
        x, y, z, r, p, w = P[n, 0], P[n, 1], P[n, 2], P[n, 3], P[n, 4], P[n, 5]
        cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
        R00, R01, R02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        R10, R11, R12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        R20, R21, R22 = -sp, cp * sr, cp * cr
        for i in range(6):
            mx, my, mz = Mj[i, 0], Mj[i, 1], Mj[i, 2]
            top[i, 0] = x + R00 * mx + R01 * my + R02 * mz
            top[i, 1] = y + R10 * mx + R11 * my + R12 * mz
            top[i, 2] = z + R20 * mx + R21 * my + R22 * mz
            vx, vy, vz = top[i, 0] - F[i, 0], top[i, 1] - F[i, 1], top[i, 2] - F[i, 2]
            l = math.sqrt(vx * vx + vy * vy + vz * vz)
            L[n, i] = l
            if l < lo or l > hi:
                mask |= LIM_STROKE
            nx, ny, nz = vx / l, vy / l, vz / l
            if nx * base_axes[i, 0] + ny * base_axes[i, 1] + nz * base_axes[i, 2] < cos_b:
                mask |= LIM_JOINT
            ax = R00 * platform_axes[i, 0] + R01 * platform_axes[i, 1] + R02 * platform_axes[i, 2]
            ay = R10 * platform_axes[i, 0] + R11 * platform_axes[i, 1] + R12 * platform_axes[i, 2]
            az = R20 * platform_axes[i, 0] + R21 * platform_axes[i, 1] + R22 * platform_axes[i, 2]
            if nx * ax + ny * ay + nz * az < cos_p:
                mask |= LIM_JOINT
        for i in range(6):
            for j in range(i + 1, 6):
                if _seg_dist(F[i], top[i], F[j], top[j]) < need:
                    mask |= LIM_CLEARANCE
        if use_hold:
            for i in range(6):
                s = 0.0
                for j in range(6):
                    s += G[i, j] * (L[n, j] - Ln[j])
                if abs(s) > hold_lim:
                    mask |= LIM_HOLD
        out[n] = mask
