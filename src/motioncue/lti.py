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
