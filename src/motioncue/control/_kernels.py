"""Compiled (numba) kernels of the 1 kHz control loop: shaper, observer, controller, plant.

They mirror, operation for operation, the readable numpy implementations in
:mod:`.shaping`, :mod:`.observer`, :mod:`.controller` and :mod:`.plant`, which stay the
specification and the test oracle (``tests/control/test_kernels.py`` checks agreement to 1e-12).
Every kernel works in place on preallocated arrays: no allocation per period, no
Python-level loop over legs. ``cache=True`` compiles once per machine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from motioncue._jit import clip_sym
from motioncue._jit import predict as _predict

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
    """One period of :meth:`ReferenceShaper.step` (speed, acceleration, voltage, stroke and hold limits), in place."""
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
    """One period of the steady-state Kalman observer: predict with ``u_prev``, correct with ``y``; x in place."""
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
    """One period of :meth:`TrackingController.step` (feedback, feedforward, saturation, anti-windup); returns saturated."""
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
            u[i] = clip_sym(x, vmax)
    else:
        for i in range(m):
            u[i] = clip_sym(u_raw[i], vmax)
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
    """One period of :meth:`SimulatedPlant.step` without noise: x <- Phi x + Gam u, y = H x."""
    n = x.shape[0]
    _predict(x, u, Phi, Gam, xn)
    for i in range(n):
        x[i] = xn[i]
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(n):
            s += H[i, j] * x[j]
        y[i] = s


@njit(cache=True)
def run_periods(n, target_dev, loop, r_log, u_log, l_log, j0):
    """``n`` control periods on one leg target: shaper, observer, controller, plant, with logging.

    Same operations as ControlLoop.step (compiled path) called ``n`` times; row j0 + k of the
    logs receives the shaped reference (lengths), the voltages and the plant's leg lengths.
    ``loop`` is ControlLoop.fused_args().
    """
    (neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args, ctrl_work, plant_state, plant_mats, u,
     r_out, E) = loop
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
