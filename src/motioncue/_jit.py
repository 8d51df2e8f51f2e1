"""Numeric helpers shared by every part's compiled kernels (numba, inlined).

Each exists once: the ZOH model step ``predict`` (also y = C x + D u) and ``clip``.
"""

from __future__ import annotations


from numba import njit


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def clip(x: float, lo: float, hi: float) -> float:
    """``x`` limited to [lo, hi] (lo <= hi); NaN passes through, as with numpy.clip."""
    return hi if x > hi else (lo if x < lo else x)
