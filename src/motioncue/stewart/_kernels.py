"""Compiled (numba) kernels of the kinematics and the workspace clamp.

Mirrors of :meth:`.geometry.Platform.check` (``check_poses``), :meth:`.kinematics.Joints.lengths`
(``lengths_batch``) and :meth:`.workspace.WorkspaceClamp.step` (``clamp_step``); the numpy
versions are the specification and the test oracle (tests/stewart/).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from motioncue._jit import clip, clip_sym, kernel, rot_zyx
from motioncue.stewart.limits import (CLAMP_BOX, CLAMP_NONFINITE, CLAMP_SPEED, CLAMP_STATIC_MASK, CLAMP_STATIC_SHIFT, LIM_CLEARANCE,
                     LIM_HOLD, LIM_JOINT, LIM_NONFINITE, LIM_STROKE)


#: the arguments of ``check_poses`` that describe the platform (Platform.kernel_args builds them)
PoseChecks = namedtuple("PoseChecks", "F Mj base_axes platform_axes lo hi cos_b cos_p need Ln use_hold G hold_lim")


@kernel
def _seg_dist(p0x, p0y, p0z, p1x, p1y, p1z, q0x, q0y, q0z, q1x, q1y, q1z) -> float:
    """The distance between segments p0-p1 and q0-q1 (points as scalars: no array views to count)."""
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    d2x, d2y, d2z = q1x - q0x, q1y - q0y, q1z - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    den = a * e - b * b
    s = 0.0
    if den > 1e-15:
        s = (b * f - c * e) / den
        s = clip(s, 0.0, 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = -c / a
        s = clip(s, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = (b - c) / a
        s = clip(s, 0.0, 1.0)
    dx = (p0x + d1x * s) - (q0x + d2x * t)
    dy = (p0y + d1y * s) - (q0y + d2y * t)
    dz = (p0z + d1z * s) - (q0z + d2z * t)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@kernel
def _pose_mask(P, n, F, Mj, base_axes, platform_axes, lo, hi, cos_b, cos_p, need, Ln, use_hold, G, hold_lim, L, top):
    """Bitmask of the static limits pose row ``n`` of P violates; its leg lengths into L[n] (``top``: (6, 3) scratch)."""
    for k in range(6):
        if not math.isfinite(P[n, k]):
            for i in range(6):
                L[n, i] = np.nan
            return LIM_NONFINITE
    mask = 0
    x, y, z, r, p, w = P[n, 0], P[n, 1], P[n, 2], P[n, 3], P[n, 4], P[n, 5]
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rot_zyx(r, p, w)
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
            if _seg_dist(F[i, 0], F[i, 1], F[i, 2], top[i, 0], top[i, 1], top[i, 2],
                         F[j, 0], F[j, 1], F[j, 2], top[j, 0], top[j, 1], top[j, 2]) < need:
                mask |= LIM_CLEARANCE
    if use_hold:
        for i in range(6):
            s = 0.0
            for j in range(6):
                s += G[i, j] * (L[n, j] - Ln[j])
            if abs(s) > hold_lim:
                mask |= LIM_HOLD
    return mask


@njit(cache=True)
def check_poses(P, F, Mj, base_axes, platform_axes, lo, hi, cos_b, cos_p, need, Ln, use_hold, G, hold_lim, out, L):
    """Bitmask of violated static limits for absolute poses P (N, 6); leg lengths into L (N, 6)."""
    top = np.empty((6, 3))
    for n in range(P.shape[0]):
        out[n] = _pose_mask(P, n, F, Mj, base_axes, platform_axes, lo, hi, cos_b, cos_p, need, Ln, use_hold, G,
                            hold_lim, L, top)


@kernel
def _mask_one(P, c, L, top):
    """The static-limit mask of the one pose P[0] with the platform's PoseChecks ``c``."""
    return _pose_mask(P, 0, c.F, c.Mj, c.base_axes, c.platform_axes, c.lo, c.hi, c.cos_b, c.cos_p, c.need, c.Ln,
                      c.use_hold, c.G, c.hold_lim, L, top)


@kernel
def _ok_one(P, chk, L_row, prev_L, vstep, speed, top):
    if _mask_one(P, chk, L_row, top) != 0:
        return False
    if speed:
        for i in range(6):
            if abs(L_row[0, i] - prev_L[i]) > vstep:
                return False
    return True


@kernel
def _ok_at(t, start, end, neutral, chk, prev_L, vstep, speed, P, L_row, top):
    """Is the candidate start + t (end - start) feasible?"""
    for i in range(6):
        P[0, i] = neutral[i] + (start[i] + t * (end[i] - start[i]))
    return _ok_one(P, chk, L_row, prev_L, vstep, speed, top)


@kernel
def _largest(start, end, neutral, grid, chk, prev_L, vstep, speed, result, P, L_row, top):
    """Mirror of WorkspaceClamp._largest_feasible: 3 grid refinements; result <- start + t (end - start).

    The grid's candidates are checked lazily, with the result of checking every one: the last
    first (feasible: the search ends there), then from the first up to the first infeasible
    one; a refinement's first candidate is the previous round's last feasible one, not checked again.
    """
    lo, hi = 0.0, 1.0
    ng = grid.shape[0]
    for rnd in range(3):
        t = lo + (hi - lo) * grid[ng - 1]
        if _ok_at(t, start, end, neutral, chk, prev_L, vstep, speed, P, L_row, top):
            for i in range(6):
                result[i] = start[i] + t * (end[i] - start[i])
            return t
        first_bad = ng - 1
        for g in range(1 if rnd > 0 else 0, ng - 1):
            if not _ok_at(lo + (hi - lo) * grid[g], start, end, neutral, chk, prev_L, vstep, speed, P, L_row, top):
                first_bad = g
                break
        if first_bad == 0:
            for i in range(6):
                result[i] = start[i] + lo * (end[i] - start[i])
            return lo
        t_k = lo + (hi - lo) * grid[first_bad - 1]
        t_k1 = lo + (hi - lo) * grid[first_bad]
        lo, hi = t_k, t_k1
    for i in range(6):
        result[i] = start[i] + lo * (end[i] - start[i])
    return lo


@kernel
def _lengths_one(P, F, Mj, out):
    """Joints.lengths for one absolute pose (same operation order as the numpy version)."""
    x, y, z, r, p, w = P[0], P[1], P[2], P[3], P[4], P[5]
    R00, R01, _, R10, R11, _, R20, R21, _ = rot_zyx(r, p, w)
    for i in range(6):
        mx, my = Mj[i, 0], Mj[i, 1]     # platform joints lie in the platform's plane (z = 0)
        vx = x + R00 * mx + R01 * my - F[i, 0]
        vy = y + R10 * mx + R11 * my - F[i, 1]
        vz = z + R20 * mx + R21 * my
        out[i] = math.sqrt(vx * vx + vy * vy + vz * vz)


@kernel
def lengths_batch(P, F, Mj, out):
    """Joints.lengths for N absolute poses (N, 6) -> out (N, 6): ``_lengths_one`` per pose."""
    for n in range(P.shape[0]):
        _lengths_one(P[n], F, Mj, out[n])


@kernel
def clamp_step(req_in, prev, prev_L, box, neutral, vstep, grid, chk, out_pose, out_L, P, L_row, req, res, zeros6,
               Pabs, top):
    """WorkspaceClamp.step in one call: returns (limit bits in limits.CLAMP_LIMITS order, static scale)."""
    bits = 0
    finite = True
    for i in range(6):
        if not math.isfinite(req_in[i]):
            finite = False
    for i in range(6):
        req[i] = req_in[i] if finite else prev[i]
    if not finite:
        bits |= CLAMP_NONFINITE
    changed = False
    for i in range(6):
        c = clip_sym(req[i], box[i])
        if c != req[i]:
            changed = True
        req[i] = c
    if changed:
        bits |= CLAMP_BOX
    for i in range(6):
        P[0, i] = neutral[i] + req[i]
    mask = _mask_one(P, chk, L_row, top)
    scale = 1.0
    if mask:
        bits |= (mask & CLAMP_STATIC_MASK) << CLAMP_STATIC_SHIFT
        scale = _largest(zeros6, req, neutral, grid, chk, prev_L, vstep, False, res, P, L_row, top)
        for i in range(6):
            req[i] = res[i]
    for i in range(6):
        Pabs[i] = neutral[i] + req[i]
    _lengths_one(Pabs, chk.F, chk.Mj, out_L)
    fast = False
    for i in range(6):
        if abs(out_L[i] - prev_L[i]) > vstep:
            fast = True
    if fast:
        bits |= CLAMP_SPEED
        _largest(prev, req, neutral, grid, chk, prev_L, vstep, True, res, P, L_row, top)
        for i in range(6):
            req[i] = res[i]
            Pabs[i] = neutral[i] + req[i]
        _lengths_one(Pabs, chk.F, chk.Mj, out_L)
    for i in range(6):
        out_pose[i] = req[i]
    return bits, scale
