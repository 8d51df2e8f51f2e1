"""Compiled (numba) kernels of cueing: the classical washout (mirrors :class:`.washout.classical.ClassicalWashout`)
and the motion effects (mirrors :class:`.effects.EffectsGenerator`'s numpy step)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from motioncue._jit import clip_sym, kernel, rot_zyx
from motioncue._jit import predict as _predict


@kernel
def _lin_step(x, xn, Ad, Bd, C, D, u, y):
    """y = C x + D u, then x <- Ad x + Bd u (one period of a LinearBank)."""
    _predict(x, u, C, D, y)
    _predict(x, u, Ad, Bd, xn)
    for i in range(x.shape[0]):
        x[i] = xn[i]


@kernel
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


# ---------------------------------------------------------------- motion effects
#: layout of effects_run's ``params`` (cueing.effects.EffectsGenerator builds it)
EFX_ROUGHNESS, EFX_RUMBLE_REF, EFX_TD_REF, EFX_MIN_AIR, EFX_STALL_CFG, EFX_STALL_DEFAULT, EFX_STALL_MARGIN, \
    EFX_STALL_VMIN, EFX_FLAP_Q, EFX_SPOILER_Q, EFX_UNLOCK, EFX_RPM_REF, EFX_N2_REF = range(13)
#: layout of the event detectors' state ``det``
EFX_DET_SIZE = 12


@njit(cache=True)
def effects_run(inp, noise, k0, enabled, params, ch_effect, ch_axis, ch_amp, gear_sign, Ad, Bd, c_disp, c_acc, x, xn,
                ring, last_excited, det, out_offset, out_parts, out_active, out_intensity, out_pulses, out_acc):
    """``m = inp.shape[0]`` periods of the motion effects (mirrors cueing.effects.EffectsGenerator's numpy step).

    ``inp`` (m, 18): EffectInputs in wire order; ``noise`` (7, m, 6): each effect's noise rows;
    ``k0``: step index of the first row. Writes per row the offset (6), the parts (7, 6), the
    active flags (7), the intensities (7) and the event pulses (5: nose, left main, right main,
    gear, gear event 1 unlock / 2 lock) and the commanded acceleration per axis (6: ``c_acc @ x``). ``det``: [have_wow, wow x3, airborne steps x3, have_gear, gear_pos, gear_moving,
    gear_dir, excite]. Returns the step index after the last row.
    """
    m = inp.shape[0]
    C = ch_effect.shape[0]
    ne = enabled.shape[0]
    I = np.zeros(ne)
    for i in range(m):
        r = inp[i]
        pul = out_pulses[i]
        for j in range(5):
            pul[j] = 0.0
        if det[0] == 0.0:
            for g in range(3):
                det[1 + g] = 1.0 if r[12 + g] > 0.5 else 0.0
            det[0] = 1.0
        for g in range(3):
            w = r[12 + g] > 0.5
            if w and det[1 + g] == 0.0 and det[4 + g] >= params[EFX_MIN_AIR] and enabled[1]:
                cv = r[15 + g]
                if cv < 0.0:
                    cv = 0.0
                pul[g] = min(cv / params[EFX_TD_REF], 1.0)
            det[4 + g] = 0.0 if w else det[4 + g] + 1.0
            det[1 + g] = 1.0 if w else 0.0
        pos = r[9]
        if det[7] == 0.0:
            det[8] = pos
            det[7] = 1.0
        d = pos - det[8]
        moving = abs(d) > 1e-9
        if enabled[5]:
            if moving and det[9] == 0.0:
                det[10] = 1.0 if d > 0 else -1.0
                pul[3] = det[10] * params[EFX_UNLOCK]
                pul[4] = 1.0
            elif det[9] != 0.0 and not moving and (pos >= 1.0 - 1e-6 or pos <= 1e-6):
                pul[3] = det[10]
                pul[4] = 2.0
        det[9] = 1.0 if moving else 0.0
        det[8] = pos
        for e in range(ne):
            I[e] = 0.0
        if enabled[0]:
            v = r[0]
            if v < 0.0:
                v = 0.0
            v = min(v / params[EFX_RUMBLE_REF], 1.0)
            nw = 0.0
            for g in range(3):
                if r[12 + g] > 0.5:
                    nw += 1.0
            I[0] = params[EFX_ROUGHNESS] * math.sqrt(v) * (nw / 3.0)
        if enabled[2]:
            a_stall = params[EFX_STALL_CFG]
            if a_stall <= 0.0:
                a_stall = r[5] if r[5] > 0.0 else params[EFX_STALL_DEFAULT]
            margin = params[EFX_STALL_MARGIN]
            if r[2] >= params[EFX_STALL_VMIN]:
                I[2] = min(max((r[4] - (a_stall - margin)) / margin, 0.0), 1.0)
        q = r[3] if r[3] > 0.0 else 0.0
        if enabled[3]:
            I[3] = min(max(r[6], 0.0) * q / params[EFX_FLAP_Q], 1.0)
        if enabled[4]:
            I[4] = min((max(r[7], 0.0) + max(r[8], 0.0)) * q / params[EFX_SPOILER_Q], 1.0)
        if enabled[6]:
            I[6] = min(max(max(r[10] / params[EFX_RPM_REF], r[11] / params[EFX_N2_REF]), 0.0), 1.0)
        if det[11] == 0.0:
            for e in range(ne):
                I[e] = 0.0
            for j in range(5):
                pul[j] = 0.0
        parts = out_parts[i]
        for e in range(ne):
            for a in range(6):
                parts[e, a] = 0.0
        for c in range(C):
            e = ch_effect[c]
            a = ch_axis[c]
            if e == 1:
                u = gear_sign[c, 0] * pul[0] + gear_sign[c, 1] * pul[1] + gear_sign[c, 2] * pul[2]
            elif e == 5:
                u = pul[3]
            else:
                u = I[e] * noise[e, i, a] if I[e] > 0.0 else 0.0
            u *= ch_amp[c]
            for rr in range(6):
                s = 0.0
                for qq in range(6):
                    s += Ad[c, rr, qq] * x[c, qq]
                xn[rr] = s + Bd[c, rr] * u
            y = 0.0
            for rr in range(6):
                x[c, rr] = xn[rr]
                y += c_disp[c, rr] * xn[rr]
            parts[e, a] += y
        off = out_offset[i]
        for a in range(6):
            s = 0.0
            for e in range(ne):
                s += parts[e, a]
            off[a] = s
        acc = out_acc[i]
        for a in range(6):
            acc[a] = 0.0
        for c in range(C):
            s = 0.0
            for rr in range(6):
                s += c_acc[c, rr] * x[c, rr]
            acc[ch_axis[c]] += s
        k = k0 + i
        inten = out_intensity[i]
        for e in range(ne):
            inten[e] = I[e]
        inten[1] = max(max(pul[0], pul[1]), pul[2])
        inten[5] = abs(pul[3])
        act = out_active[i]
        for e in range(ne):
            if enabled[e] and inten[e] > 0.0:
                last_excited[e] = k
            act[e] = enabled[e] and (k - last_excited[e] < ring[e])
    return k0 + m
