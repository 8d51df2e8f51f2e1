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


@njit(cache=True, inline="always")
def _predict(x, u, Phi, Gam, out):
    """out = Phi x + Gam u (the ZOH model step of the observer and the plant; also y = C x + D u)."""
    n = x.shape[0]
    m = u.shape[0]
    for i in range(out.shape[0]):
        s = 0.0
        for j in range(n):
            s += Phi[i, j] * x[j]
        for j in range(m):
            s += Gam[i, j] * u[j]
        out[i] = s


@njit(cache=True)
def observer_step(x, xp, inn, Phi, Gam, H, L, y, u_prev):
    n = x.shape[0]
    p = y.shape[0]
    _predict(x, u_prev, Phi, Gam, xp)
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
            x = u_raw[i] * f          # can exceed vmax by 1 ulp: clamp too
            u[i] = vmax if x > vmax else (-vmax if x < -vmax else x)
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
    _predict(x, u, Phi, Gam, xn)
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


# ---------------------------------------------------------------------------- washout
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


# ---------------------------------------------------------------------------- fused loop
@njit(cache=True)
def run_periods(n, target_dev, neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args, ctrl_work,
                plant_state, plant_mats, u, r_out, E, r_log, u_log, l_log, j0):
    """``n`` control periods on one leg target: shaper, observer, controller, plant, with logging.

    Same operations as ControlLoop.step (compiled path) called ``n`` times; row j0 + k of the
    logs receives the shaped reference (lengths), the voltages and the plant's leg lengths.
    """
    r, rd, rdd, v, ds, tmp = sh_state
    x, xp, inn = obs_state
    Phi, Gam, H, L = obs_mats
    cu, u_raw, z = ctrl_state
    xr, qv, t6 = ctrl_work
    px, pxn, py = plant_state
    m = u.shape[0]
    sat = False
    for k in range(n):
        shaper_step(r, rd, rdd, target_dev, v, ds, tmp, *sh_args)
        for i in range(r.shape[0]):
            r_out[i] = r[i]
        observer_step(x, xp, inn, Phi, Gam, H, L, py, u)
        sat = controller_step(cu, u_raw, z, x, r_out, rd, rdd, *ctrl_args, xr, qv, t6)
        for i in range(m):
            u[i] = cu[i]
        plant_step(px, pxn, py, plant_mats[0], plant_mats[1], plant_mats[2], u)
        row = j0 + k
        for i in range(r.shape[0]):
            r_log[row, i] = r[i] + neutral[i]
            s = 0.0
            for jj in range(px.shape[0]):
                s += E[i, jj] * px[jj]
            l_log[row, i] = neutral[i] + s
        for i in range(m):
            u_log[row, i] = u[i]
    return sat


# ---------------------------------------------------------------------------- clamp
@njit(cache=True)
def _ok_one(P, chk, L_row, prev_L, vstep, speed):
    out = np.empty(1, np.int64)
    check_poses(P, chk[0], chk[1], chk[2], chk[3], chk[4], chk[5], chk[6], chk[7], chk[8], chk[9], chk[10],
                chk[11], chk[12], out, L_row)
    if out[0] != 0:
        return False
    if speed:
        for i in range(6):
            if abs(L_row[0, i] - prev_L[i]) > vstep:
                return False
    return True


@njit(cache=True)
def _largest(start, end, neutral, grid, chk, prev_L, vstep, speed, result, P, L_row):
    """Mirror of WorkspaceClamp._largest_feasible: 3 grid refinements; result <- start + t (end - start)."""
    lo, hi = 0.0, 1.0
    ng = grid.shape[0]
    good = np.empty(ng, np.bool_)
    for _ in range(3):
        for g in range(ng):
            t = lo + (hi - lo) * grid[g]
            for i in range(6):
                P[0, i] = neutral[i] + (start[i] + t * (end[i] - start[i]))
            good[g] = _ok_one(P, chk, L_row, prev_L, vstep, speed)
        if good[ng - 1]:
            t = lo + (hi - lo) * grid[ng - 1]
            for i in range(6):
                result[i] = start[i] + t * (end[i] - start[i])
            return t
        first_bad = ng - 1
        for g in range(ng):
            if not good[g]:
                first_bad = g
                break
        k = first_bad - 1 if first_bad > 0 else 0
        if not good[k]:
            for i in range(6):
                result[i] = start[i] + lo * (end[i] - start[i])
            return lo
        t_k = lo + (hi - lo) * grid[k]
        t_k1 = lo + (hi - lo) * grid[k + 1]
        lo, hi = t_k, t_k1
    for i in range(6):
        result[i] = start[i] + lo * (end[i] - start[i])
    return lo


@njit(cache=True)
def _lengths_one(P, F, Mj, out):
    """Joints.lengths for one absolute pose (same operation order as the numpy version)."""
    x, y, z, r, p, w = P[0], P[1], P[2], P[3], P[4], P[5]
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
    for i in range(6):
        mx, my = Mj[i, 0], Mj[i, 1]
        vx = x + (cy * cp) * mx + (cy * sp * sr - sy * cr) * my - F[i, 0]
        vy = y + (sy * cp) * mx + (sy * sp * sr + cy * cr) * my - F[i, 1]
        vz = z + (-sp) * mx + (cp * sr) * my
        out[i] = math.sqrt(vx * vx + vy * vy + vz * vz)


@njit(cache=True)
def lengths_batch(P, F, Mj, out):
    """Joints.lengths for N absolute poses (N, 6) -> out (N, 6): ``_lengths_one`` per pose."""
    for n in range(P.shape[0]):
        _lengths_one(P[n], F, Mj, out[n])


@njit(cache=True)
def clamp_step(req_in, prev, prev_L, box, neutral, vstep, grid, chk, out_pose, out_L, P, L_row, req, res, zeros6,
               Pabs):
    """WorkspaceClamp.step in one call: returns (limit bits in wire.LIMIT_BITS order, static scale)."""
    bits = 0
    finite = True
    for i in range(6):
        if not math.isfinite(req_in[i]):
            finite = False
    for i in range(6):
        req[i] = req_in[i] if finite else prev[i]
    if not finite:
        bits |= 1
    changed = False
    for i in range(6):
        c = box[i] if req[i] > box[i] else (-box[i] if req[i] < -box[i] else req[i])
        if c != req[i]:
            changed = True
        req[i] = c
    if changed:
        bits |= 2
    for i in range(6):
        P[0, i] = neutral[i] + req[i]
    out = np.empty(1, np.int64)
    check_poses(P, chk[0], chk[1], chk[2], chk[3], chk[4], chk[5], chk[6], chk[7], chk[8], chk[9], chk[10],
                chk[11], chk[12], out, L_row)
    mask = out[0]
    scale = 1.0
    if mask:
        bits |= (mask & 15) << 2
        scale = _largest(zeros6, req, neutral, grid, chk, prev_L, vstep, False, res, P, L_row)
        for i in range(6):
            req[i] = res[i]
    for i in range(6):
        Pabs[i] = neutral[i] + req[i]
    _lengths_one(Pabs, chk[0], chk[1], out_L)
    fast = False
    for i in range(6):
        if abs(out_L[i] - prev_L[i]) > vstep:
            fast = True
    if fast:
        bits |= 64
        _largest(prev, req, neutral, grid, chk, prev_L, vstep, True, res, P, L_row)
        for i in range(6):
            req[i] = res[i]
            Pabs[i] = neutral[i] + req[i]
        _lengths_one(Pabs, chk[0], chk[1], out_L)
    for i in range(6):
        out_pose[i] = req[i]
    return bits, scale


# ---------------------------------------------------------------------------- fused chain
@njit(cache=True)
def chain_chunk(n, k0, j0, m_max, f_in, w_in, c_end,
                wo_io, wo_args, cp_state, cp_args, cp_work,
                neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args, ctrl_work, plant_state,
                plant_mats, u, r_out, E,
                pose_req, pose_cmd, leg_target, leg_meas, leg_true, u_fdm, bits_out, r_log, u_log, l_log):
    """``n`` FDM periods of the whole in-process chain in one call (the offline pipeline's hot loop).

    Per FDM period i (log row k0 + i): washout_step on (f_in[i], w_in[i]) -> clamp_step ->
    control periods up to the cumulative index c_end[i] (run_periods, capped at m_max) ->
    the period's logs. The same kernels in the same order as the per-stage Python path,
    so both give the same numbers (tests/test_pipeline.py). Returns (j, bad inputs, saturated).
    """
    last_f, last_w, pose, tilt = wo_io
    prev, prev_L = cp_state
    box, neutral_abs, vstep, grid, chk = cp_args
    out_pose, out_L, P, L_row, req, res, zeros6, Pabs, target_dev = cp_work
    px, pxn, py = plant_state
    j = j0
    bad = 0
    sat = False
    nl = neutral.shape[0]
    for i in range(n):
        k = k0 + i
        bad += washout_step(f_in[i], w_in[i], last_f, last_w, pose, tilt, *wo_args)
        bits, _ = clamp_step(pose, prev, prev_L, box, neutral_abs, vstep, grid, chk, out_pose, out_L, P, L_row, req,
                             res, zeros6, Pabs)
        bits_out[k] = bits
        for q in range(6):
            pose_req[k, q] = pose[q]
            prev[q] = out_pose[q]
            pose_cmd[k, q] = out_pose[q]
        for q in range(nl):
            prev_L[q] = out_L[q]
            leg_target[k, q] = out_L[q]
            target_dev[q] = out_L[q] - neutral[q]
        nc = c_end[i] - j
        if nc > m_max - j:
            nc = m_max - j
        if nc > 0:
            sat = run_periods(nc, target_dev, neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args,
                              ctrl_work, plant_state, plant_mats, u, r_out, E, r_log, u_log, l_log, j)
            j += nc
        for q in range(nl):
            leg_meas[k, q] = neutral[q] + py[q]
            s = 0.0
            for jj in range(px.shape[0]):
                s += E[q, jj] * px[jj]
            leg_true[k, q] = neutral[q] + s
        for q in range(u.shape[0]):
            u_fdm[k, q] = u[q]
    return j, bad, sat
