"""Entire eigenstructure assignment for integral tracking (seed paper, eqs. 8-26).

The augmented plant (eqs. 12-14) is

    [x; z]' = [[A, 0], [-E, 0]] [x; z] + [B; 0] u + [0; I] r,

and the control law u = K [x; z] (eq. 15) places eigenvalues and eigenvectors of
Abar + Bbar K. For every requested eigenvalue lambda_i a vector [v_i; g_i] is
chosen in ker [Abar - lambda_i I, Bbar] (eqs. 22-24) and K = Q V^-1 (eq. 26).

Eigenvector selection strategies
--------------------------------
``decoupled``
    Each mode is attached to one tracked output k and its eigenvector is the
    member of the allowable subspace whose tracked-output part is e_k (specified
    entries, after Andry, Shapiro & Chung, IEEE TAES 19(5), 1983). With as many
    tracked outputs as inputs the solution is unique. The step responses are
    exactly decoupled (a step on r_k moves output k only) when the plant has no
    finite transmission zeros and each output gets its relative degree + 1
    modes, as on the platform (relative degree 2, three poles per leg); a
    plant's zeros that are not among the requested eigenvalues keep some
    coupling, whatever the eigenvectors (tests/control/test_eigenstructure_strategies.py).
``desired``
    User-given desired eigenvectors, projected onto the allowable subspace in
    the least-squares sense (Andry et al.).
``robust``
    Starts from ``decoupled`` (or the minimum-norm choice) and then sweeps the
    eigenvectors, each one turned, inside its allowable subspace, towards the
    direction orthogonal to the others (Kautsky, Nichols & Van Dooren 1985,
    method 0). It lowers cond(V), i.e. the eigenvalues' sensitivity, at the
    cost of decoupling, and never returns a worse cond(V) than its start.

Complex-conjugate pairs are handled in real arithmetic: the pair contributes
the columns [Re v, Im v] to V and [Re g, Im g] to Q, so K is real.

Limits: an eigenvalue can be repeated at most rank(B) times (the allowable
subspace has dimension rank(B)); a repeated eigenvalue attached twice to the
same output is refused by ``decoupled`` (the two eigenvectors would coincide).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np
import scipy.linalg as sla

from motioncue.errors import DesignError

Strategy = Literal["decoupled", "desired", "robust"]
_TOL = 1e-9


def augment(A: np.ndarray, B: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (Abar, Bbar, Bref) of eqs. (12)-(14) for the continuous plant."""
    n, m = B.shape
    q = E.shape[0]
    Abar = np.block([[A, np.zeros((n, q))], [-E, np.zeros((q, q))]])
    Bbar = np.vstack([B, np.zeros((q, m))])
    Bref = np.vstack([np.zeros((n, q)), np.eye(q)])
    return Abar, Bbar, Bref


def augment_discrete(Phi: np.ndarray, Gam: np.ndarray, E: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete augmented plant: x+ = Phi x + Gam u, z+ = z + T (r - E x)."""
    n, m = Gam.shape
    q = E.shape[0]
    Abar = np.block([[Phi, np.zeros((n, q))], [-T * E, np.eye(q)]])
    Bbar = np.vstack([Gam, np.zeros((q, m))])
    Bref = np.vstack([np.zeros((n, q)), T * np.eye(q)])
    return Abar, Bbar, Bref


def controllability_rank(A: np.ndarray, B: np.ndarray) -> int:
    """Rank of (A, B) by the PBH test at every eigenvalue of A (robust for n ~ 20)."""
    n = A.shape[0]
    r = n
    for lam in np.linalg.eigvals(A):
        r = min(r, np.linalg.matrix_rank(np.hstack([A - lam * np.eye(n), B]), tol=1e-9 * max(1.0, np.abs(A).max())))
    return r


def rank_eq17(A: np.ndarray, B: np.ndarray, E: np.ndarray) -> int:
    """Rank of [[B, A], [0, -E]] (eq. 17); integral tracking needs n + q."""
    q, m = E.shape[0], B.shape[1]
    M = np.block([[B, A], [np.zeros((q, m)), -E]])
    return int(np.linalg.matrix_rank(M))


def check_tracking_design(A: np.ndarray, B: np.ndarray, E: np.ndarray) -> int:
    """Raise :class:`DesignError` unless (A, B) is controllable and eq. (17) holds."""
    n, m = B.shape
    q = E.shape[0]
    if A.shape != (n, n) or E.shape[1] != n:
        raise DesignError(f"shapes do not match: A {A.shape}, B {B.shape}, E {E.shape}")
    rc = controllability_rank(A, B)
    if rc < n:
        raise DesignError(f"(A, B) is not controllable: PBH rank {rc} < n = {n}")
    if q > m:
        raise DesignError(f"cannot track {q} outputs with {m} inputs (eq. 17 needs q <= m)")
    r17 = rank_eq17(A, B, E)
    if r17 != n + q:
        raise DesignError(f"rank test of eq. (17) fails: rank [[B, A], [0, -E]] = {r17}, needs n + q = {n + q}")
    return r17


@dataclass
class Assignment:
    """Result of an eigenstructure assignment.

    K : (m, N) real gain, u = K xbar.
    V : (N, N) real eigenvector matrix (pairs as [Re, Im] columns).
    Q : (m, N) real matrix of g vectors (eq. 26: K = Q V^-1).
    V_complex : (N, N) complex eigenvectors, column i for eigenvalues[i].
    eigenvalues : requested eigenvalues in the order of V_complex.
    """

    K: np.ndarray
    V: np.ndarray
    Q: np.ndarray
    V_complex: np.ndarray
    eigenvalues: np.ndarray
    strategy: str
    decoupling_residual: float = 0.0
    sweeps: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def cond_V(self) -> float:
        """Condition number of the assigned eigenvector matrix (robustness of the placement)."""
        return float(np.linalg.cond(self.V_complex))

    def eigenvalue_conditions(self) -> np.ndarray:
        """kappa_i = ||v_i|| ||w_i|| / |w_i^H v_i| (w_i: left eigenvectors, rows of V^-1)."""
        W = np.linalg.inv(self.V_complex)
        return np.linalg.norm(self.V_complex, axis=0) * np.linalg.norm(W, axis=1)


def allowable_subspace(Abar: np.ndarray, Bbar: np.ndarray, lam: complex, rank_b: int) -> tuple[np.ndarray, np.ndarray]:
    """Basis [Nv; Ng] of ker [Abar - lam I, Bbar] (eq. 24), split into v and g parts."""
    N = Abar.shape[0]
    lam = complex(lam)
    if lam.imag == 0.0:
        S = np.hstack([Abar - lam.real * np.eye(N), Bbar])
    else:
        S = np.hstack([Abar - lam * np.eye(N), Bbar.astype(complex)])
    ker = sla.null_space(S, rcond=1e-11)
    if ker.shape[1] != rank_b:
        raise DesignError(
            f"allowable subspace for eigenvalue {lam:.6g} has dimension {ker.shape[1]}, expected rank(B) = {rank_b}: "
            "it is an uncontrollable mode or coincides with a transmission zero")
    return ker[:N], ker[N:]


def _check_eigenvalues(lams: np.ndarray, Bbar: np.ndarray, N: int, discrete: bool) -> int:
    """Refuse a wrong count, non-finite or unstable eigenvalues, multiplicity above rank(B); return rank(B)."""
    if lams.shape != (N,):
        raise DesignError(f"need exactly {N} eigenvalues for the {N}-state augmented plant, got {lams.size}")
    if not np.all(np.isfinite(lams)):
        raise DesignError("requested eigenvalues must be finite")
    unstable = lams[np.abs(lams) >= 1.0] if discrete else lams[lams.real >= 0.0]
    if unstable.size:
        where = "on or outside the unit circle" if discrete else "in the closed right half-plane"
        raise DesignError(f"requested eigenvalues {[complex(u) for u in unstable]} are {where}: the closed loop would be unstable")
    rank_b = int(np.linalg.matrix_rank(Bbar))
    for lam in lams:
        mult = int(np.sum(np.abs(lams - lam) <= 1e-9 * max(1.0, abs(lam))))
        if mult > rank_b:
            raise DesignError(f"eigenvalue {lam.real:.6g}{lam.imag:+.6g}j is requested {mult} times but rank(B) = {rank_b} allows at most {rank_b}")
    return rank_b


def _check_strategy(strategy: str, lams: np.ndarray, output_of: Sequence[int] | None,
                    E_track: np.ndarray | None, desired: np.ndarray | None) -> np.ndarray | None:
    """Refuse a strategy whose inputs are missing or inconsistent; return ``desired`` as complex."""
    N = lams.shape[0]
    if strategy not in ("decoupled", "desired", "robust"):
        raise DesignError(f"unknown eigenvector strategy {strategy!r}: expected decoupled, desired or robust")
    if strategy == "desired":
        if desired is None or np.shape(desired) != (N, N):
            raise DesignError(f"strategy 'desired' needs an ({N}, {N}) matrix of desired eigenvectors, got {None if desired is None else np.shape(desired)}")
        desired = np.asarray(desired, dtype=complex)
    if strategy in ("decoupled", "robust") and output_of is not None:
        _check_output_of(lams, output_of, E_track)
    elif strategy == "decoupled":
        raise DesignError("strategy 'decoupled' needs output_of (the tracked output of every eigenvalue)")
    return desired


def _check_output_of(lams: np.ndarray, output_of: Sequence[int], E_track: np.ndarray | None) -> None:
    """Refuse an ``output_of`` that misses an output, names a wrong one or repeats a mode on one."""
    N = lams.shape[0]
    if E_track is None:
        raise DesignError("strategy 'decoupled' needs E_track (tracked-output map)")
    if len(output_of) != N:
        raise DesignError(f"output_of must give one tracked output per eigenvalue ({N}), got {len(output_of)}")
    q = E_track.shape[0]
    for k in output_of:
        if not 0 <= int(k) < q:
            raise DesignError(f"output_of entry {k} is not a tracked output index in [0, {q - 1}]")
    for k in range(q):
        if k not in set(int(o) for o in output_of):
            raise DesignError(f"tracked output {k} has no eigenvalue attached: every tracked output needs at least one mode")
    seen: set[tuple[int, complex]] = set()
    for lam, k in zip(lams, output_of):
        key = (int(k), complex(round(lam.real, 9), round(lam.imag, 9)))
        if key in seen:
            raise DesignError(f"eigenvalue {lam:.6g} is attached twice to tracked output {k}: the decoupled strategy needs distinct eigenvalues per output")
        seen.add(key)


@dataclass
class _Eigenvectors:
    """The complex eigenvectors being chosen: V and G columns, allowable bases, conjugate partners."""

    Vc: np.ndarray
    Gc: np.ndarray
    bases: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    partner: dict[int, int] = field(default_factory=dict)

    def set(self, i: int, v: np.ndarray, g: np.ndarray) -> None:
        """Store the normalised column i (and its conjugate in the partner's column)."""
        nv = np.linalg.norm(v)
        self.Vc[:, i], self.Gc[:, i] = v / nv, g / nv
        if i in self.partner:
            j = self.partner[i]
            self.Vc[:, j], self.Gc[:, j] = self.Vc[:, i].conj(), self.Gc[:, i].conj()


def _pair_conjugate(ev: _Eigenvectors, lams: np.ndarray, i: int, output_of: Sequence[int] | None) -> None:
    """Record the conjugate partner of complex eigenvalue i (on the same output, if attached)."""
    lam = lams[i]
    js = [j for j in range(lams.shape[0]) if j != i and j not in ev.partner and abs(lams[j] - lam.conjugate()) <= 1e-9 * max(1.0, abs(lam))
          and (output_of is None or output_of[j] == output_of[i])]
    if not js:
        raise DesignError(f"complex eigenvalue {lam} has no conjugate partner" + ("" if output_of is None else " attached to the same output"))
    j = js[0]
    ev.partner[i], ev.partner[j] = j, i


def _first_eigenvectors(Abar: np.ndarray, Bbar: np.ndarray, lams: np.ndarray, rank_b: int, strategy: str,
                        output_of: Sequence[int] | None, E_track: np.ndarray | None,
                        desired: np.ndarray | None) -> tuple[_Eigenvectors, float]:
    """One eigenvector per eigenvalue from its allowable subspace, and the decoupling residual."""
    N, m = Abar.shape[0], Bbar.shape[1]
    ev = _Eigenvectors(np.zeros((N, N), dtype=complex), np.zeros((m, N), dtype=complex))
    resid = 0.0
    for i, lam in enumerate(lams):
        if i in ev.partner:
            continue
        if abs(lam.imag) > 0:
            _pair_conjugate(ev, lams, i, output_of)
        Nv, Ng = allowable_subspace(Abar, Bbar, lam, rank_b)
        ev.bases[i] = (Nv, Ng)
        if strategy == "desired":
            c, *_ = np.linalg.lstsq(Nv, desired[:, i], rcond=None)
        elif output_of is not None:
            target = np.zeros(E_track.shape[0], dtype=complex)
            target[int(output_of[i])] = 1.0
            EN = E_track @ Nv
            c, *_ = np.linalg.lstsq(EN, target, rcond=None)
            resid = max(resid, float(np.linalg.norm(EN @ c - target)))
        else:
            c = np.zeros(Nv.shape[1], dtype=complex)
            c[i % Nv.shape[1]] = 1.0
        v, g = Nv @ c, Ng @ c
        if np.linalg.norm(v) < 1e-14:
            raise DesignError(f"no usable eigenvector for eigenvalue {lam:.6g}: the projection onto its allowable subspace vanishes")
        ev.set(i, v, g)
    return ev, resid


def _robust_sweeps(ev: _Eigenvectors, max_sweeps: int) -> int:
    """Turn each eigenvector towards the others' orthogonal complement while cond(V) falls; the sweeps run."""
    N = ev.Vc.shape[0]
    sweeps = 0
    best = np.linalg.cond(ev.Vc)
    best_V, best_G = ev.Vc.copy(), ev.Gc.copy()      # a sweep that worsens cond(V) is undone
    for sweeps in range(1, max_sweeps + 1):
        for i in range(N):
            if i in ev.partner and ev.partner[i] < i:
                continue
            others = [j for j in range(N) if j != i]
            Qo, _ = np.linalg.qr(ev.Vc[:, others], mode="complete")
            y = Qo[:, -1]
            Nv, Ng = ev.bases[i]
            c, *_ = np.linalg.lstsq(Nv, y, rcond=None)
            v, g = Nv @ c, Ng @ c
            if np.linalg.norm(v) < 1e-14:
                continue
            ev.set(i, v, g)
        c_now = np.linalg.cond(ev.Vc)
        if c_now < best:
            best_V, best_G = ev.Vc.copy(), ev.Gc.copy()
        if c_now > best * (1 - 1e-6):
            break
        best = c_now
    ev.Vc, ev.Gc = best_V, best_G
    return sweeps


def _real_gain(ev: _Eigenvectors) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, V, Q in real arithmetic (pairs as [Re, Im] columns), K = Q V^-1 (eq. 26)."""
    N, m = ev.Vc.shape[0], ev.Gc.shape[0]
    V = np.zeros((N, N))
    Q = np.zeros((m, N))
    for i in range(N):
        if i in ev.partner and ev.partner[i] < i:
            j = ev.partner[i]
            V[:, i], Q[:, i] = ev.Vc[:, j].imag, ev.Gc[:, j].imag
        else:
            V[:, i], Q[:, i] = ev.Vc[:, i].real, ev.Gc[:, i].real
    condV = np.linalg.cond(V)
    if not np.isfinite(condV) or condV > 1e12:
        raise DesignError(f"eigenvectors are (nearly) linearly dependent, cond(V) = {condV:.3g}: V^-1 of eq. (26) does not exist")
    K = np.linalg.solve(V.T, Q.T).T
    return K, V, Q


def assign(Abar: np.ndarray, Bbar: np.ndarray, eigenvalues: Sequence[complex], *,
           strategy: Strategy = "decoupled", output_of: Sequence[int] | None = None,
           E_track: np.ndarray | None = None, desired: np.ndarray | None = None,
           max_sweeps: int = 30, discrete: bool = False) -> Assignment:
    """Entire eigenstructure assignment: K such that (Abar + Bbar K) v_i = lambda_i v_i.

    Parameters
    ----------
    Abar, Bbar : augmented plant (continuous or discrete).
    eigenvalues : N = Abar.shape[0] requested eigenvalues (complex pairs both listed).
    strategy : ``decoupled``, ``desired`` or ``robust``.
    output_of : for ``decoupled`` (and as the start of ``robust``): index of the
        tracked output each eigenvalue is attached to.
    E_track : (q, N) map from augmented state to tracked outputs ([E, 0]).
    desired : (N, N) desired eigenvectors (columns) for ``desired``.
    discrete : eigenvalues are z-plane values (stability: |z| < 1).

    Raises
    ------
    DesignError : wrong count, missing conjugates, unstable eigenvalues,
        multiplicity above rank(B), uncontrollable modes, singular V.
    """
    N = Abar.shape[0]
    lams = np.asarray(list(eigenvalues), dtype=complex)
    rank_b = _check_eigenvalues(lams, Bbar, N, discrete)
    desired = _check_strategy(strategy, lams, output_of, E_track, desired)
    ev, resid = _first_eigenvectors(Abar, Bbar, lams, rank_b, strategy, output_of, E_track, desired)
    sweeps = 0
    if strategy == "robust":
        sweeps = _robust_sweeps(ev, max_sweeps)
        resid = float("nan")
    K, V, Q = _real_gain(ev)
    return Assignment(K=K, V=V, Q=Q, V_complex=ev.Vc, eigenvalues=lams, strategy=strategy,
                      decoupling_residual=resid, sweeps=sweeps)
