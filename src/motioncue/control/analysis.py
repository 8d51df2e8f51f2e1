"""The running discrete loop as one linear map: eigenvalues, steady state, robustness.

:class:`~motioncue.control.loop.ControlLoop` at a constant reference, unsaturated, is the
affine map ``s+ = M s + b`` of the state ``s = [x; x_hat; z]`` (plant, observer estimate
after this period's update, integrator), or ``s = [x; z]`` when the controller sees the
true state (the paper's simulation). Per period k:

    u_k      = K1 x_hat_k + K2 z_k + u0           (u0: feedforward at rest, minus K1 x_ref)
    x_k+1    = Phi_p x_k + Gam_p (u_k + bias)     (the PLANT, which may differ from the model)
    x_hat_k+1 = (I - L H)(Phi x_hat_k + Gam u_k) + L H x_k+1   (the observer, on the MODEL)
    z_k+1    = z_k + T (r - y_k),  y_k = E x_k    (integral on the measured leg lengths)
               or z_k + T (r - E x_hat_k)         (``integral="estimate"``: the former structure)

On the nominal plant the estimation error is autonomous, so the eigenvalues are the
design's placed ones plus the observer's, whichever signal the integrator uses; on a
mismatched plant only the measured-error integral gives y = r in every steady state.
This module is the analysis the tests and ``motioncue design`` use
(``robustness``: the largest uniform scalings of B and of the stiffness rows that keep
the loop stable).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

#: every function takes a motioncue.control.controller.Design ``d`` (not imported: controller.Design.report
#: calls :func:`robustness`, and the package has no import circles)
Design = "motioncue.control.controller.Design"

from motioncue.control.model import COORD_STATES, RATE_STATES
from motioncue.lti import zoh


def observer_gain(d: Design) -> np.ndarray | None:
    """The steady-state Kalman gain the loop runs with (None when the observer is disabled)."""
    if not d.config.observer.enabled:
        return None
    from motioncue.control.observer import KalmanObserver

    c = d.config.observer
    return KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, c.measurement_noise_m,
                          c.process_noise_accel_mps2).L


def plant_matrices(d: Design, b_scale: float = 1.0, stiffness_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """ZOH (Phi_p, Gam_p) of the plant with B and A's acceleration rows scaled."""
    if stiffness_scale == 1.0:
        return d.Phi, d.Gam * b_scale
    A = d.model.A.copy()
    A[RATE_STATES] *= stiffness_scale
    return zoh(A, d.model.B * b_scale, d.T)


def loop_map(d: Design, L: np.ndarray | None, Phi_p: np.ndarray | None = None, Gam_p: np.ndarray | None = None,
             r_m: np.ndarray | None = None, bias_v: np.ndarray | None = None, feedforward: bool | None = None,
             integral: Literal["measured", "estimate"] = "measured") -> tuple[np.ndarray, np.ndarray]:
    """(M, b) of the loop's affine map ``s+ = M s + b`` (module docstring).

    Parameters
    ----------
    d : Design
    L : (n, p) array or None
        Observer gain; None: full-state feedback (state [x; z]).
    Phi_p, Gam_p : arrays, optional
        The plant (default: the model).
    r_m : (q,) array, optional
        Constant reference (m, deviations); default zero.
    bias_v : (m,) array, optional
        Constant voltage the plant adds to every command (V).
    feedforward : bool, optional
        Include the model-inverse feedforward at rest (default: as the design runs it).
    integral : "measured" or "estimate"
        What the integrator compares the reference with.
    """
    m = d.model
    n, q, nu = m.n, d.q, m.m
    Phi, Gam = d.Phi, d.Gam
    Phi_p = Phi if Phi_p is None else Phi_p
    Gam_p = Gam if Gam_p is None else Gam_p
    K1, K2 = d.K[:, :n], d.K[:, n:]
    E, H, T = m.E, m.H, d.T
    r = np.zeros(q) if r_m is None else np.asarray(r_m, float)
    bias = np.zeros(nu) if bias_v is None else np.asarray(bias_v, float)
    ff = bool(d.config.feedforward) if feedforward is None else bool(feedforward)
    u0 = np.zeros(nu)
    if ff and n == 2 * nu and q == nu:
        qr = np.linalg.solve(m.P, r)
        x_ref = np.zeros(n)
        x_ref[COORD_STATES] = qr
        u0 = np.linalg.solve(m.B_accel, -m.A_stiffness @ qr) - K1 @ x_ref
    if L is None:
        M = np.block([[Phi_p + Gam_p @ K1, Gam_p @ K2], [-T * E, np.eye(q)]])
        b = np.concatenate([Gam_p @ (u0 + bias), T * r])
        return M, b
    ILH = np.eye(n) - L @ H
    LH = L @ H
    # rows: x+, x_hat+, z+ ; columns: x, x_hat, z
    Mx = np.hstack([Phi_p, Gam_p @ K1, Gam_p @ K2])
    bx = Gam_p @ (u0 + bias)
    Mh = ILH @ np.hstack([np.zeros((n, n)), Phi + Gam @ K1, Gam @ K2]) + LH @ Mx
    bh = ILH @ (Gam @ u0) + LH @ bx
    if integral == "measured":
        Mz = np.hstack([-T * E, np.zeros((q, n)), np.eye(q)])
    else:
        Mz = np.hstack([np.zeros((q, n)), -T * E, np.eye(q)])
    return np.vstack([Mx, Mh, Mz]), np.concatenate([bx, bh, T * r])


def spectral_radius(M: np.ndarray) -> float:
    """Largest eigenvalue magnitude of ``M`` (the discrete loop is stable when it is < 1)."""
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def steady_state(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The fixed point ``s = M s + b`` (the loop's steady state when M is stable)."""
    return np.linalg.solve(np.eye(M.shape[0]) - M, b)


def _stable(d: Design, L, b_scale: float, stiffness_scale: float) -> bool:
    Phi_p, Gam_p = plant_matrices(d, b_scale, stiffness_scale)
    return spectral_radius(loop_map(d, L, Phi_p, Gam_p)[0]) < 1.0


def _edge(d: Design, L, key: str, direction: float, limit: float, step: float = 0.05, tol: float = 1e-4) -> float:
    """Walk from 1 towards ``limit`` in ``step``s while stable, then bisect the first instability to ``tol``."""
    def ok(s: float) -> bool:
        return _stable(d, L, s, 1.0) if key == "b_scale" else _stable(d, L, 1.0, s)

    last = 1.0
    s = 1.0
    while True:
        s = s + direction * step
        if (direction > 0 and s >= limit) or (direction < 0 and s <= limit):
            return limit if ok(limit) else _bisect(ok, last, limit, tol)
        if not ok(s):
            return _bisect(ok, last, s, tol)
        last = s


def _bisect(ok, good: float, bad: float, tol: float) -> float:
    while abs(bad - good) > tol:
        mid = 0.5 * (good + bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


#: the search ranges of :func:`robustness` (a bound reported as found means "stable up to it")
B_SCALE_SEARCH = (0.01, 10.0)
STIFFNESS_SCALE_SEARCH = (0.0, 10.0)


def robustness(d: Design, L: np.ndarray | None | str = "auto") -> dict:
    """Largest uniform scalings around 1 with a stable discrete closed loop.

    Parameters
    ----------
    d : Design
    L : observer gain, None (full-state feedback) or "auto" (the loop as configured)

    Returns
    -------
    dict
        ``{"b_scale": [low, high], "stiffness_scale": [low, high]}`` (to 1e-4): the loop
        (plant, observer on the nominal model, integral on the measured lengths) is stable
        for every B scaling in the first range with the stiffness nominal, and for every
        scaling of A's acceleration rows in the second with B nominal. Searched within
        :data:`B_SCALE_SEARCH` and :data:`STIFFNESS_SCALE_SEARCH`.
    """
    if isinstance(L, str):
        L = observer_gain(d)
    return {
        "b_scale": [_edge(d, L, "b_scale", -1, B_SCALE_SEARCH[0]), _edge(d, L, "b_scale", +1, B_SCALE_SEARCH[1])],
        "stiffness_scale": [_edge(d, L, "stiffness_scale", -1, STIFFNESS_SCALE_SEARCH[0]),
                            _edge(d, L, "stiffness_scale", +1, STIFFNESS_SCALE_SEARCH[1])],
    }
