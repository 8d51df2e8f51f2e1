"""Numeric helpers shared by every part's compiled kernels (numba), and the decorator of the
allocation-free kernels.

Each exists once: the ZOH model step ``predict`` (also y = C x + D u), ``clip`` / ``clip_sym``
the ZYX rotation ``rot_zyx`` and the SISO response ``ss_response``; :func:`kernel`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def kernel(fn=None, **options):
    """``numba.njit(cache=True, _nrt=False)``: a kernel that works on arrays it is given and allocates none.

    Without numba's reference counting (NRT) of the arrays a call gets, a call is no longer an
    atomic increment and decrement per array argument: a control period (shaper, observer,
    controller, plant: ~60 array arguments) 2.7 -> 1.3-1.6 us on the development VM, with the same
    numbers bit for bit (docs/performance.md). A kernel so compiled cannot allocate (numba refuses to
    compile one that does); the callers keep the arrays alive. ``options`` go to ``njit`` (``nogil``).

    The small helpers are kernels too, called rather than inlined at numba's IR level
    (``inline="always"``): the same speed (LLVM inlines them), a quarter less to compile on a cold
    cache (the controller stage's kernels 8.7 -> 5.9 s, every stage's together 21.6 -> 16.8 s).
    """
    opts = {"cache": True, "_nrt": False, **options}
    return njit(**opts) if fn is None else njit(**opts)(fn)


@kernel
def predict(x, u, Phi, Gam, out):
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


@kernel
def clip(x: float, lo: float, hi: float) -> float:
    """``x`` limited to [lo, hi] (lo <= hi); NaN passes through, as with numpy.clip."""
    return hi if x > hi else (lo if x < lo else x)


@kernel
def clip_sym(x: float, lim: float) -> float:
    """``x`` limited to [-lim, lim] (lim >= 0); NaN passes through."""
    return lim if x > lim else (-lim if x < -lim else x)


@kernel
def rot_zyx(roll: float, pitch: float, yaw: float):
    """The rotation R_platform2base = Rz(yaw) Ry(pitch) Rx(roll), row by row, as a 9-tuple.

    Same expressions as :func:`motioncue.stewart.kinematics.R_platform2base` (docs/conventions.md).
    """
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


@njit(cache=True)
def ss_response(Phi, Gam, C, D, u, out):
    """The response of a SISO discrete state space from rest: out[k] = C x[k] + D u[k], x[k+1] = Phi x[k] + Gam u[k].

    ``Gam`` (n, 1), ``C`` (1, n), ``D`` (1, 1); ``u`` and ``out`` (N,). Both steps are :func:`predict`.
    Equal to scipy.signal.lfilter of the same system's transfer function (tests/test_lti.py).
    """
    n = Phi.shape[0]
    x = np.zeros(n)
    xn = np.zeros(n)
    uk = np.zeros(1)
    y = np.zeros(1)
    for k in range(u.shape[0]):
        uk[0] = u[k]
        predict(x, uk, C, D, y)
        out[k] = y[0]
        predict(x, uk, Phi, Gam, xn)
        x[:] = xn
