"""Linear time-invariant helpers shared by every part: exact zero-order-hold discretisation.

Used by the controller design, the Kalman observer, the simulated plant and the washout's
linear filter banks (one definition, one numerical behaviour).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x' = A x + B u``.

    Parameters
    ----------
    A : (n, n) array
        Continuous state matrix (1/s).
    B : (n, m) array
        Continuous input matrix.
    T : float
        Sample period (s).

    Returns
    -------
    Phi, Gamma : arrays
        ``e^{A T}`` and ``int_0^T e^{A s} ds B``, so that ``x[k+1] = Phi x[k] + Gamma u[k]``.
    """
    n, m = B.shape
    M = sla.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * T)
    return M[:n, :n], M[:n, n:]


def tf2ss(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controller canonical state space (A, B, C, D) of a proper SISO transfer function num(s)/den(s).

    The realisation scipy.signal.tf2ss gives (checked against it in tests/test_lti.py), without
    importing scipy.signal (which imports scipy.stats: seconds of every stage's start-up).
    Coefficients in descending powers of s.

    Raises
    ------
    ValueError
        When the transfer function is improper (numerator of higher degree) or the leading
        denominator coefficient is zero.
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise ValueError("tf2ss: the denominator is zero")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise ValueError(f"tf2ss: improper transfer function (numerator degree {num.size - 1} > "
                         f"denominator degree {den.size - 1})")
    num, den = num / den[0], den / den[0]
    k = den.size - 1
    num = np.concatenate([np.zeros(den.size - num.size), num])
    D = np.array([[num[0]]])
    if k == 0:                      # a static gain: one dummy state, as scipy gives it
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), D
    A = np.zeros((k, k))
    A[0] = -den[1:]
    A[1:, :-1] = np.eye(k - 1)
    B = np.zeros((k, 1))
    B[0, 0] = 1.0
    C = (num[1:] - num[0] * den[1:]).reshape(1, k)
    return A, B, C, D


def siso_response(num, den, u: np.ndarray, dt_s: float) -> np.ndarray:
    """The response from rest of num(s)/den(s), ZOH-discretised at ``dt_s``, to the samples ``u``.

    What scipy.signal's cont2discrete (zoh) and lfilter give (tests/test_lti.py), without
    importing scipy.signal; a compiled loop over the samples.
    """
    from motioncue._jit import ss_response

    A, B, C, D = tf2ss(num, den)
    Phi, Gam = zoh(A, B, dt_s)
    u = np.ascontiguousarray(u, dtype=float)
    out = np.empty_like(u)
    ss_response(Phi, Gam, C, D, u, out)
    return out
