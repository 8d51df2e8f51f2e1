"""Compiled (numba) kernels of the 1 kHz control loop: shaper, observer, controller, plant.

They mirror, operation for operation, the readable numpy implementations in
:mod:`.shaping`, :mod:`.observer`, :mod:`.controller` and :mod:`.plant`, which stay the
specification and the test oracle (``tests/control/test_kernels.py`` checks agreement to 1e-12).
Every kernel works in place on preallocated arrays: no allocation per period, no
Python-level loop over legs. ``cache=True`` compiles once per machine.
"""

from __future__ import annotations

import math

from motioncue._jit import clip_sym, kernel
from motioncue._jit import predict as _predict
from motioncue.control.tolerances import TOL as _TOL
from motioncue.control.tolerances import TOL_M as _TOL_M
from motioncue.control.tolerances import TOL_V as _TOL_V
from motioncue.stewart._plant_kernels import nl_plant_step

AW_NONE, AW_CLAMP, AW_BACKCALC, AW_DIRECTION = 0, 1, 2, 3
AW_CODES = {"none": AW_NONE, "clamp": AW_CLAMP, "backcalc": AW_BACKCALC, "direction_backcalc": AW_DIRECTION}


@kernel
def _stop_speed(d: float, a: float, T: float) -> float:
    if d <= 0.0:
        return 0.0
    aT2 = a * T * T
    n = math.floor((math.sqrt(1.0 + 8.0 * d / aT2) - 1.0) * 0.5)
    return (d / T + a * T * n * (n + 1) * 0.5) / (n + 1)


@kernel
def _stop_distance(s: float, a: float, T: float) -> float:
    if s <= 0.0:
        return 0.0
    n = math.floor(s / (a * T))
    return T * ((n + 1) * s - a * T * n * (n + 1) * 0.5)


@kernel
def _absmax(x) -> float:
    m = 0.0
    for i in range(x.shape[0]):
        if abs(x[i]) > m:
            m = abs(x[i])
    return m


@kernel
def _mat_absmax(M, x) -> float:
    """|M x|_inf."""
    m = 0.0
    for i in range(M.shape[0]):
        s = 0.0
        for j in range(x.shape[0]):
            s += M[i, j] * x[j]
        if abs(s) > m:
            m = abs(s)
    return m


@kernel
def _accel_along(u, amax, use_macc, Macc, vbudget) -> float:
    un = _absmax(u)
    a = amax
    if use_macc and un > 0.0:
        cost = _mat_absmax(Macc, u) / un
        if cost > 0.0 and vbudget / cost < a:
            a = vbudget / cost
    return a


@kernel
def _in_safe(p, use_bounds, lo, hi, use_hold, G, hold_v) -> bool:
    if use_bounds:
        for i in range(p.shape[0]):
            if p[i] < lo - _TOL_M or p[i] > hi + _TOL_M:
                return False
    if use_hold and _mat_absmax(G, p) > hold_v + _TOL_V:
        return False
    return True


@kernel
def _stop_ok(w, v, p, amax, use_macc, Macc, vbudget, T, use_bounds, lo, hi, use_hold, G, hold_v) -> bool:
    """Is the stop point of braking along ``v`` from ``w`` inside the safe set? (p: scratch)"""
    s = _absmax(v)
    if s <= 0.0:
        for i in range(w.shape[0]):
            p[i] = w[i]
    else:
        a = _accel_along(v, amax, use_macc, Macc, vbudget)
        f = _stop_distance(s, a, T) / s
        for i in range(w.shape[0]):
            p[i] = w[i] + v[i] * f
    return _in_safe(p, use_bounds, lo, hi, use_hold, G, hold_v)


@kernel
def shaper_step(r, rd, rdd, w, wd, W, Wd, Wdd, g, g_from, last_in, istate, work, target,
                vmax, amax, T, use_macc, Macc, vbudget, use_bounds, lo, hi, use_hold, G, hold_v,
                interpolate, n_interval_max, guard_hold, use_S, S):
    """One period of :class:`motioncue.control.shaping.ReferenceShaper` (same operations, in place).

    ``use_S``: the acceleration budget also pays the back-EMF of the next speed, ``S w'`` (V per m/s).

    State: outputs r, r', r''; tracker w, w'; jerk-filter rings W, Wd, Wdd (N x 6); the
    interpolation's g, g_from, last_in; ``istate`` = [ring index, ramp position, periods since
    the last sample, interval estimate, samples seen]; ``work`` (4 x 6) scratch.
    """
    n = r.shape[0]
    e = work[0]
    dv = work[1]
    v = work[2]
    p = work[3]
    # 1. target interpolation
    new = False
    for i in range(n):
        if target[i] != last_in[i]:
            new = True
    if new:
        if istate[4] >= 1 and istate[2] <= n_interval_max:
            istate[3] = istate[2] if istate[3] == 0 else 0.5 * (istate[3] + istate[2])
        istate[4] = min(istate[4] + 1, 2)
        istate[2] = 0.0
        istate[1] = 0.0
        for i in range(n):
            g_from[i] = g[i]
            last_in[i] = target[i]
    istate[2] += 1.0
    if not interpolate or istate[3] <= 1.0:
        for i in range(n):
            g[i] = last_in[i]
    else:
        istate[1] = min(istate[1] + 1.0, istate[3])
        f = istate[1] / istate[3]
        for i in range(n):
            g[i] = g_from[i] + (last_in[i] - g_from[i]) * f
    # the target brought into the safe set (e holds it for now)
    for i in range(n):
        x = g[i]
        if use_bounds:
            x = hi if x > hi else (lo if x < lo else x)
        e[i] = x
    if use_hold:
        hv = _mat_absmax(G, e)
        if hv > hold_v:
            f = hold_v / hv
            for i in range(n):
                e[i] *= f
    # 2. vector tracker
    for i in range(n):
        e[i] -= w[i]
    emax = _absmax(e)
    if emax > 0.0:
        a_dir = _accel_along(e, amax, use_macc, Macc, vbudget)
        sp = _stop_speed(emax, a_dir, T)
        if sp > vmax:
            sp = vmax
        f = sp / emax
        for i in range(n):
            dv[i] = e[i] * f - wd[i]
    else:
        for i in range(n):
            dv[i] = -wd[i]
    c = 1.0
    dmax = _absmax(dv)
    if dmax > 0.0:
        c = min(c, amax * T * (1 + _TOL) / dmax)
        if use_macc and not use_S:
            mv = _mat_absmax(Macc, dv)
            if mv > 0.0:
                c = min(c, vbudget * T * (1 + _TOL) / mv)
        elif use_macc:
            # leg i's voltage after the step: alpha_i + beta_i c (acceleration and back-EMF)
            for i in range(n):
                alpha = 0.0
                beta = 0.0
                for j in range(n):
                    alpha += S[i, j] * wd[j]
                    beta += Macc[i, j] * dv[j] / T + S[i, j] * dv[j]
                if beta > 0.0:
                    cm = (vbudget - alpha) / beta
                elif beta < 0.0:
                    cm = (vbudget + alpha) / -beta
                else:
                    cm = c
                if cm < 0.0:
                    cm = 0.0
                if cm < c:
                    c = cm
    for i in range(n):
        v[i] = wd[i] + dv[i] * c
    gh = use_hold and guard_hold
    if _in_safe(w, use_bounds, lo, hi, gh, G, hold_v) and \
            not _stop_ok(w, v, p, amax, use_macc, Macc, vbudget, T, use_bounds, lo, hi, gh, G, hold_v):
        # blend towards the braking step (dv := brake step, e := the blend being tried)
        s = _absmax(wd)
        fb = 0.0
        if s > 0.0:
            a = _accel_along(wd, amax, use_macc, Macc, vbudget)
            fb = max(s - a * T, 0.0) / s
        for i in range(n):
            dv[i] = wd[i] * fb
        blo, bhi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (blo + bhi)
            for i in range(n):
                e[i] = dv[i] + (v[i] - dv[i]) * mid
            if _stop_ok(w, e, p, amax, use_macc, Macc, vbudget, T, use_bounds, lo, hi, gh, G, hold_v):
                blo = mid
            else:
                bhi = mid
        for i in range(n):
            v[i] = dv[i] + (v[i] - dv[i]) * blo
    # 3. jerk filter
    k = int(istate[0])
    N = W.shape[0]
    for i in range(n):
        Wdd[k, i] = (v[i] - wd[i]) / T
        wd[i] = v[i]
        w[i] += v[i] * T
        W[k, i] = w[i]
        Wd[k, i] = v[i]
    istate[0] = (k + 1) % N
    for i in range(n):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for j in range(N):
            s0 += W[j, i]
            s1 += Wd[j, i]
            s2 += Wdd[j, i]
        r[i] = s0 / N
        rd[i] = s1 / N
        rdd[i] = s2 / N


@kernel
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


@kernel
def _saturate_about(u, du, u0, vmax, keep_direction):
    """u = u0 + f du within +-vmax: f = 1 if it fits, else the largest f that keeps every leg inside
    (direction of du kept), or each leg clipped alone; returns True when saturated."""
    m = u.shape[0]
    f = 1.0
    for i in range(m):
        x = u0[i] + du[i]
        if x > vmax and du[i] > 0.0:
            g = (vmax - u0[i]) / du[i]
            if g < f:
                f = g
        elif x < -vmax and du[i] < 0.0:
            g = (-vmax - u0[i]) / du[i]
            if g < f:
                f = g
    if f < 0.0:
        f = 0.0
    sat = f < 1.0
    for i in range(m):
        x = u0[i] + (du[i] * f if keep_direction else du[i])
        u[i] = vmax if x > vmax else (-vmax if x < -vmax else x)
    return sat


@kernel
def controller_step(u, u_raw, z, xh, r, rd, rdd, y, use_ff, Pinv, B6inv, Mq, Mv, K1, K2, K2inv, E, track_in_y,
                    vmax, T, method, aw_gain, xr, qv, tmp6, use_u0, u0, u_dev):
    """One period of :class:`motioncue.control.controller.TrackingController` (same operations, in place).

    ``y``: the measured outputs (deviations); ``track_in_y[i]`` is the row of ``y`` that measures
    tracked output i (-1: not measured, the integral uses the estimate ``E x_hat``). With
    ``use_u0`` the law runs in deviations from the operating-point input u0: u = u0 + du,
    saturated so that the direction of du is kept, and u_dev <- u - u0.
    """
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
    if use_u0:
        sat = _saturate_about(u, u_raw, u0, vmax, method == AW_DIRECTION)
        for i in range(m):
            u_dev[i] = u[i] - u0[i]
            u_raw[i] += u0[i]
    else:
        sat = peak > vmax
    if use_u0:
        pass
    elif method == AW_DIRECTION:
        f = vmax / peak if sat else 1.0
        for i in range(m):
            x = u_raw[i] * f          # can exceed vmax by 1 ulp: clamp too
            u[i] = clip_sym(x, vmax)
    else:
        for i in range(m):
            u[i] = clip_sym(u_raw[i], vmax)
    for i in range(q_n):
        if track_in_y[i] >= 0:
            tmp6[i] = r[i] - y[track_in_y[i]]
        else:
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


@kernel
def plant_step(x, xn, y, Phi, Gam, H, c, u):
    """x+ = Phi x + Gam u + c (c: a constant disturbance, Gam' bias), y = H x+."""
    n = x.shape[0]
    _predict(x, u, Phi, Gam, xn)
    for i in range(n):
        x[i] = xn[i] + c[i]
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(n):
            s += H[i, j] * x[j]
        y[i] = s


@kernel
def plant_lengths(neutral, E, px, out):
    """out = neutral + E px: the simulated plant's leg lengths (m) from its state ``px``."""
    for i in range(out.shape[0]):
        s = 0.0
        for j in range(px.shape[0]):
            s += E[i, j] * px[j]
        out[i] = neutral[i] + s


@kernel
def run_periods(n, target_dev, loop, r_log, u_log, l_log, j0):
    """``n`` control periods on one leg target: shaper, observer, controller, plant, with logging.

    Same operations as ControlLoop.step (compiled path) called ``n`` times; row j0 + k of the
    logs receives the shaped reference (lengths), the voltages and the plant's leg lengths.
    ``loop`` is ControlLoop.fused_args(). Its last two members:
    ``u0_args`` = (use_u0, u0, u_obs): the operating-point input and the array the observer sees
    (u itself without u0, else u - u0; a linear plant gets u and its offset -Gam u0).
    ``nl_plant`` = (is_nonlinear, s, dt, substeps, F, Mj, cM, IM, scal, Ln, work): with
    is_nonlinear the plant is stewart._plant_kernels.nl_plant_step on the applied voltages,
    else the linear ZOH step.
    """
    (neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args, ctrl_work, plant_state, plant_mats, u,
     r_out, E, u0_args, nl_plant) = loop
    x, xp, inn = obs_state
    Phi, Gam, H, L = obs_mats
    cu, u_raw, z = ctrl_state
    xr, qv, t6 = ctrl_work
    px, pxn, py = plant_state
    use_u0, u0, u_obs = u0_args
    is_nl, ns, ndt, nsub, nF, nM, ncM, nIM, nscal, nLn, nwork = nl_plant
    m = u.shape[0]
    sat = False
    for k in range(n):
        shaper_step(*sh_state, target_dev, *sh_args)
        r = sh_state[0]
        for i in range(r.shape[0]):
            r_out[i] = r[i]
        observer_step(x, xp, inn, Phi, Gam, H, L, py, u_obs)
        sat = controller_step(cu, u_raw, z, x, r_out, sh_state[1], sh_state[2], py, *ctrl_args, xr, qv, t6, use_u0, u0,
                              u_obs)
        for i in range(m):
            u[i] = cu[i]
        if is_nl:
            nl_plant_step(ns, px, py, plant_mats[2], u, ndt, nsub, nF, nM, ncM, nIM, nscal, nLn, nwork)
        else:
            plant_step(px, pxn, py, plant_mats[0], plant_mats[1], plant_mats[2], plant_mats[3], u)
        row = j0 + k
        for i in range(r.shape[0]):
            r_log[row, i] = r[i] + neutral[i]
        plant_lengths(neutral, E, px, l_log[row])
        for i in range(m):
            u_log[row, i] = u[i]
    return sat
