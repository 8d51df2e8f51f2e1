"""Compiled (numba) nonlinear plant: the twin of :class:`motioncue.stewart.physics.NonlinearReference`.

Same equations, operation for operation where it matters (tests/stewart/test_physics.py checks
agreement to 1e-10): payload rigid-body dynamics with the legs' actual directions at every
evaluation, ball-screw actuators (force gain, back-EMF and viscous damping, reflected rotor
inertia), one-sided end stops, voltage saturation; RK4 with the input held over a control
period. Everything works in place on preallocated arrays (no allocation per period).

Parameter bundle (from ``PhysicalPlatform.kernel_params``): ``F`` (6, 3) base joints in F,
``Mj`` (6, 3) platform joints in M, ``cM`` (3,) composite CG in M, ``IM`` (3, 3) composite
inertia about the CG in M axes, ``scal`` (S_* layout of physics.py), ``Ln`` (6,) neutral
lengths. State ``s`` (13,): position of O in F, unit quaternion [w, x, y, z], v_O and omega in F.
"""

from __future__ import annotations

import math

import numpy as np

from motioncue._jit import kernel

S_MASS, S_G, S_KU, S_CD, S_MR, S_LLO, S_LHI, S_KSTOP, S_CSTOP, S_VMAX = range(10)


def make_work() -> tuple:
    """Scratch arrays for :func:`nl_derivative` / :func:`nl_rk4` / :func:`nl_plant_step`."""
    return (np.zeros((6, 3)), np.zeros((6, 3)), np.zeros(6), np.zeros(6), np.zeros(6), np.zeros((6, 7)),
            np.zeros(6), np.zeros((3, 3)), np.zeros((4, 13)), np.zeros(13), np.zeros(6), np.zeros((3, 3)))


@kernel
def _rot(s, R):
    w, x, y, z = s[3], s[4], s[5], s[6]
    nq = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / nq, x / nq, y / nq, z / nq
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return w, x, y, z


@kernel
def nl_legs(s, F, Mj, r, n, L, Ld, R):
    """Leg vectors of state s: r_i = R M_i (into r), unit n_i, lengths L, rates Ld."""
    _rot(s, R)
    vx, vy, vz, wx, wy, wz = s[7], s[8], s[9], s[10], s[11], s[12]
    for i in range(6):
        for a in range(3):
            r[i, a] = R[a, 0] * Mj[i, 0] + R[a, 1] * Mj[i, 1] + R[a, 2] * Mj[i, 2]
        dx = s[0] + r[i, 0] - F[i, 0]
        dy = s[1] + r[i, 1] - F[i, 1]
        dz = s[2] + r[i, 2] - F[i, 2]
        l = math.sqrt(dx * dx + dy * dy + dz * dz)
        L[i] = l
        n[i, 0], n[i, 1], n[i, 2] = dx / l, dy / l, dz / l
        # v_j = v + omega x r
        jx = vx + (wy * r[i, 2] - wz * r[i, 1])
        jy = vy + (wz * r[i, 0] - wx * r[i, 2])
        jz = vz + (wx * r[i, 1] - wy * r[i, 0])
        Ld[i] = n[i, 0] * jx + n[i, 1] * jy + n[i, 2] * jz


@kernel
def nl_derivative(s, u, F, Mj, cM, IM, scal, ds, work):
    """ds/dt of the nonlinear plant for (already saturated) voltages u."""
    r, n, L, Ld, f, Mt, acc, R = work[0], work[1], work[2], work[3], work[4], work[5], work[6], work[7]
    qw, qx, qy, qz = _rot(s, R)
    vx, vy, vz, wx, wy, wz = s[7], s[8], s[9], s[10], s[11], s[12]
    m, g, ku, cd, mr = scal[S_MASS], scal[S_G], scal[S_KU], scal[S_CD], scal[S_MR]
    lo, hi, kst, cst = scal[S_LLO], scal[S_LHI], scal[S_KSTOP], scal[S_CSTOP]
    for i in range(6):
        for a in range(3):
            r[i, a] = R[a, 0] * Mj[i, 0] + R[a, 1] * Mj[i, 1] + R[a, 2] * Mj[i, 2]
    for a in range(6):
        for b in range(7):
            Mt[a, b] = 0.0
    for i in range(6):
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        dx = s[0] + rx - F[i, 0]
        dy = s[1] + ry - F[i, 1]
        dz = s[2] + rz - F[i, 2]
        l = math.sqrt(dx * dx + dy * dy + dz * dz)
        nx, ny, nz = dx / l, dy / l, dz / l
        n[i, 0], n[i, 1], n[i, 2] = nx, ny, nz
        L[i] = l
        cwx = wy * rz - wz * ry          # omega x r
        cwy = wz * rx - wx * rz
        cwz = wx * ry - wy * rx
        jx, jy, jz = vx + cwx, vy + cwy, vz + cwz
        ld = nx * jx + ny * jy + nz * jz
        Ld[i] = ld
        ax = wy * cwz - wz * cwy         # omega x (omega x r)
        ay = wz * cwx - wx * cwz
        az = wx * cwy - wy * cwx
        h = (jx * jx + jy * jy + jz * jz - ld * ld) / l + (nx * ax + ny * ay + nz * az)
        fs = 0.0
        if l > hi:
            fs = -kst * (l - hi) - cst * ld
            if fs > 0.0:
                fs = 0.0
        elif l < lo:
            fs = kst * (lo - l) - cst * ld
            if fs < 0.0:
                fs = 0.0
        f[i] = ku * u[i] - cd * ld + fs - mr * h
        # Jacobian row [n, r x n]
        Ji0, Ji1, Ji2 = nx, ny, nz
        Ji3 = ry * nz - rz * ny
        Ji4 = rz * nx - rx * nz
        Ji5 = rx * ny - ry * nx
        row = (Ji0, Ji1, Ji2, Ji3, Ji4, Ji5)
        for a in range(6):
            Mt[a, 6] += row[a] * f[i]
            for b in range(6):
                Mt[a, b] += mr * row[a] * row[b]
    # composite body: c = R cM, Icg = R IM R^T, Io = Icg + m (|c|^2 I - c c^T)
    cx = R[0, 0] * cM[0] + R[0, 1] * cM[1] + R[0, 2] * cM[2]
    cy = R[1, 0] * cM[0] + R[1, 1] * cM[1] + R[1, 2] * cM[2]
    cz = R[2, 0] * cM[0] + R[2, 1] * cM[1] + R[2, 2] * cM[2]
    c = (cx, cy, cz)
    cc = cx * cx + cy * cy + cz * cz
    Icg = work[11]
    for a in range(3):
        for b in range(3):
            t = 0.0
            for p in range(3):
                for q in range(3):
                    t += R[a, p] * IM[p, q] * R[b, q]
            Icg[a, b] = t
    for a in range(3):
        Mt[a, a] += m
        for b in range(3):
            Mt[3 + a, 3 + b] += Icg[a, b] + m * ((cc if a == b else 0.0) - c[a] * c[b])
    # -m [c]x in the upper right, its transpose m [c]x in the lower left ([c]x[a, a+1] = -c[a+2], [c]x[a, a+2] = c[a+1])
    for a in range(3):
        a1 = (a + 1) % 3
        a2 = (a + 2) % 3
        Mt[a, 3 + a1] += m * c[a2]
        Mt[a, 3 + a2] += -m * c[a1]
        Mt[3 + a1, a] += m * c[a2]
        Mt[3 + a2, a] += -m * c[a1]
    # bias: [m w x (w x c); w x (Icg w) + m c x (w x (w x c))]
    ux = wy * cz - wz * cy
    uy = wz * cx - wx * cz
    uz = wx * cy - wy * cx
    bx = wy * uz - wz * uy
    by = wz * ux - wx * uz
    bz = wx * uy - wy * ux
    Iw0 = Icg[0, 0] * wx + Icg[0, 1] * wy + Icg[0, 2] * wz
    Iw1 = Icg[1, 0] * wx + Icg[1, 1] * wy + Icg[1, 2] * wz
    Iw2 = Icg[2, 0] * wx + Icg[2, 1] * wy + Icg[2, 2] * wz
    gz = -m * g
    Mt[0, 6] += -m * bx
    Mt[1, 6] += -m * by
    Mt[2, 6] += -m * bz + gz
    Mt[3, 6] += -(wy * Iw2 - wz * Iw1) - m * (cy * bz - cz * by) + (cy * gz)
    Mt[4, 6] += -(wz * Iw0 - wx * Iw2) - m * (cz * bx - cx * bz) + (-cx * gz)
    Mt[5, 6] += -(wx * Iw1 - wy * Iw0) - m * (cx * by - cy * bx)
    _solve6(Mt, acc)
    ds[0], ds[1], ds[2] = vx, vy, vz
    ds[3] = -0.5 * (wx * qx + wy * qy + wz * qz)
    ds[4] = 0.5 * (qw * wx + (wy * qz - wz * qy))
    ds[5] = 0.5 * (qw * wy + (wz * qx - wx * qz))
    ds[6] = 0.5 * (qw * wz + (wx * qy - wy * qx))
    for a in range(6):
        ds[7 + a] = acc[a]


@kernel
def _solve6(A, x):
    """Solve the augmented 6x7 system in place (Gaussian elimination, partial pivoting)."""
    n = 6
    for col in range(n):
        piv = col
        big = abs(A[col, col])
        for row in range(col + 1, n):
            if abs(A[row, col]) > big:
                big = abs(A[row, col])
                piv = row
        if piv != col:
            for k in range(n + 1):
                t = A[col, k]
                A[col, k] = A[piv, k]
                A[piv, k] = t
        d = A[col, col]
        for row in range(col + 1, n):
            fct = A[row, col] / d
            if fct != 0.0:
                for k in range(col, n + 1):
                    A[row, k] -= fct * A[col, k]
    for i in range(n - 1, -1, -1):
        t = A[i, n]
        for k in range(i + 1, n):
            t -= A[i, k] * x[k]
        x[i] = t / A[i, i]


@kernel
def nl_rk4(s, u, dt, nsub, F, Mj, cM, IM, scal, work):
    """Advance s by dt in nsub RK4 steps with u (saturated) held; quaternion renormalised per step."""
    k = work[8]
    xt = work[9]
    h = dt / nsub
    for _ in range(nsub):
        nl_derivative(s, u, F, Mj, cM, IM, scal, k[0], work)
        for i in range(13):
            xt[i] = s[i] + 0.5 * h * k[0, i]
        nl_derivative(xt, u, F, Mj, cM, IM, scal, k[1], work)
        for i in range(13):
            xt[i] = s[i] + 0.5 * h * k[1, i]
        nl_derivative(xt, u, F, Mj, cM, IM, scal, k[2], work)
        for i in range(13):
            xt[i] = s[i] + h * k[2, i]
        nl_derivative(xt, u, F, Mj, cM, IM, scal, k[3], work)
        for i in range(13):
            s[i] += (h / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
        nq = math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5] + s[6] * s[6])
        for i in range(3, 7):
            s[i] /= nq


@kernel
def nl_plant_step(s, xlin, y, H, u_cmd, dt, nsub, F, Mj, cM, IM, scal, Ln, work):
    """One control period of the nonlinear plant.

    Saturates u_cmd at +-scal[S_VMAX], integrates, then writes the linear-model coordinates
    xlin = [l1', l1 - Ln1, ..., l6', l6 - Ln6] and the measurement y = H xlin.
    """
    us = work[10]
    vm = scal[S_VMAX]
    for i in range(6):
        x = u_cmd[i]
        us[i] = vm if x > vm else (-vm if x < -vm else x)
    nl_rk4(s, us, dt, nsub, F, Mj, cM, IM, scal, work)
    r, n, L, Ld, R = work[0], work[1], work[2], work[3], work[7]
    nl_legs(s, F, Mj, r, n, L, Ld, R)
    for i in range(6):
        xlin[2 * i] = Ld[i]
        xlin[2 * i + 1] = L[i] - Ln[i]
    for i in range(y.shape[0]):
        t = 0.0
        for j in range(xlin.shape[0]):
            t += H[i, j] * xlin[j]
        y[i] = t
