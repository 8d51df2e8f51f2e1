"""Eigenvalue placement, eigenvectors and the three eigenvector strategies on systems where the
choice of eigenvectors matters: distinct eigenvalues, partly repeated ones and complex pairs
(on the shipped design every pole repeats rank(B) times, so K does not depend on the strategy).

Two families of systems:

* ``second_order``: the platform's structure with random numbers, x = [q, v], q' = v,
  v' = M q + D v + B6 u, tracked outputs P q. No finite transmission zeros and relative degree 2
  per output, so three modes per output (2 + the integrator) can be exactly decoupled.
* ``generic``: random A, B, E. Their transmission zeros (here one in the right half-plane) are
  not among the requested eigenvalues, so no gain decouples the step responses; ``decoupled``
  still gives every eigenvector the tracked-output part e_k.

Judged independently: closed-loop eigenpairs by numpy, allowable subspaces by scipy's
null_space, the coupling from step responses of the continuous loop (matrix exponential).
"""

import math

import numpy as np
import pytest
import scipy.linalg as sla

from motioncue.control import eigenstructure as es
from motioncue.errors import DesignError


def _second_order(seed, q):
    r = np.random.default_rng(seed)
    Z, I = np.zeros((q, q)), np.eye(q)
    A = np.block([[Z, I], [r.normal(size=(q, q)), r.normal(size=(q, q))]])
    B = np.vstack([Z, r.normal(size=(q, q))])
    E = np.hstack([r.normal(size=(q, q)), Z])
    es.check_tracking_design(A, B, E)
    return A, B, E


def _system(seed, n, m, q):
    rng = np.random.default_rng(seed)
    while True:
        A, B, E = rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(q, n))
        try:
            es.check_tracking_design(A, B, E)
            return A, B, E
        except DesignError:
            continue


def _sorted(v):
    v = np.asarray(v, complex)
    return v[np.lexsort((np.round(v.imag, 9), np.round(v.real, 9)))]


def step_coupling(Abar, Bbar, K, E_track, t_end=30.0, n=600):
    """(off-target share, steady-state gain matrix) of unit reference steps on the continuous loop."""
    N = Abar.shape[0]
    q = E_track.shape[0]
    Acl = Abar + Bbar @ K
    Bref = np.vstack([np.zeros((N - q, q)), np.eye(q)])
    dt = t_end / n
    Md = sla.expm(np.block([[Acl, Bref], [np.zeros((q, N + q))]]) * dt)
    Phi, Gam = Md[:N, :N], Md[:N, N:]
    share = 0.0
    dc = np.empty((q, q))
    for k in range(q):
        x = np.zeros(N)
        Y = np.empty((n, q))
        for i in range(n):
            x = Phi @ x + Gam[:, k]
            Y[i] = E_track @ x
        own = np.max(np.abs(Y[:, k]))
        share = max(share, np.max(np.abs(np.delete(Y, k, axis=1))) / own)
        dc[:, k] = Y[-1]
    return share, dc


CASES = {
    # name: (family, seed, n, m, q, eigenvalues, output_of); second_order: n = 2 q, m = q
    "so_distinct": ("second_order", 1, 6, 3, 3, [-1, -2, -3, -4, -5, -6, -7, -8, -9.0], [k % 3 for k in range(9)]),
    "so_partly_repeated": ("second_order", 2, 4, 2, 2, [-2.0, -2.0, -3, -4, -5, -6], [0, 1, 0, 1, 0, 1]),
    "so_complex": ("second_order", 3, 4, 2, 2, [complex(-2, 1), complex(-2, -1), -3.0, -3.0, -4.0, -5.0],
                   [0, 0, 0, 1, 1, 1]),
    "so_grouped": ("second_order", 4, 6, 3, 3, [-1, -2, -3, -4, -5, -6, -7, -8, -9.0], [0, 0, 0, 1, 1, 1, 2, 2, 2]),
    "generic_distinct": ("generic", 11, 6, 3, 3, [-1, -2, -3, -4, -5, -6, -7, -8, -9.0], [k % 3 for k in range(9)]),
    "generic_repeated": ("generic", 11, 6, 3, 3, [-2.0, -2.0, -2.0, -3, -4, -5, -6, -7, -8], [0, 1, 2] * 3),
    "generic_complex": ("generic", 21, 5, 2, 2, [complex(-1.5, 2), complex(-1.5, -2), complex(-3, 0.5),
                                                 complex(-3, -0.5), -2.5, -4.0, -6.0], [0, 0, 1, 1, 0, 1, 1]),
}


def _build(name):
    fam, seed, n, m, q, eig, outs = CASES[name]
    A, B, E = _second_order(seed, q) if fam == "second_order" else _system(seed, n, m, q)
    Abar, Bbar, _ = es.augment(A, B, E)
    Et = np.hstack([E, np.zeros((q, q))])
    return name, Abar, Bbar, Et, np.array(eig, complex), outs


@pytest.fixture(params=sorted(CASES))
def case(request):
    return _build(request.param)


@pytest.mark.parametrize("strategy", ["decoupled", "robust", "desired"])
def test_requested_eigenvalues_and_eigenvectors_are_placed(case, strategy):
    name, Abar, Bbar, Et, eig, outs = case
    N = Abar.shape[0]
    desired = np.random.default_rng(1).normal(size=(N, N)) if strategy == "desired" else None
    if strategy == "desired":
        for i in range(N):                       # conjugate pairs want conjugate desired vectors
            j = [j for j in range(N) if j != i and abs(eig[j] - eig[i].conjugate()) < 1e-12 and eig[i].imag]
            if j and j[0] > i:
                desired = desired.astype(complex)
                desired[:, i] = desired[:, i] + 1j * desired[:, j[0]]
                desired[:, j[0]] = desired[:, i].conj()
    asg = es.assign(Abar, Bbar, eig, strategy=strategy, output_of=None if strategy == "desired" else outs,
                    E_track=Et, desired=desired)
    assert np.isrealobj(asg.K)
    Acl = Abar + Bbar @ asg.K
    got = np.linalg.eigvals(Acl)
    assert np.max(np.abs(_sorted(got) - _sorted(eig)) / np.abs(_sorted(eig))) < 1e-7
    for i, lam in enumerate(eig):            # each returned vector is an eigenvector of its eigenvalue ...
        v = asg.V_complex[:, i]
        assert np.linalg.norm(Acl @ v - lam * v) < 1e-8 * max(1.0, abs(lam))
        # ... and lies in its allowable subspace ker [Abar - lam I, Bbar] with g = K v (eqs. 22-24)
        S = np.hstack([Abar - lam * np.eye(N), Bbar])
        assert np.linalg.norm(S @ np.concatenate([v, asg.K @ v])) < 1e-8 * max(1.0, abs(lam))
    assert np.linalg.matrix_rank(asg.V_complex) == N
    assert np.allclose(asg.K @ asg.V, asg.Q, atol=1e-9)   # eq. (26): K = Q V^-1


def _output_share(asg, Et, outs):
    """Largest off-target tracked-output entry of the eigenvectors, relative to the on-target one."""
    worst = 0.0
    for i, k in enumerate(outs):
        y = Et @ asg.V_complex[:, i]
        worst = max(worst, np.max(np.abs(np.delete(y, k))) / abs(y[k]))
    return worst


def test_decoupled_eigenvectors_have_the_specified_output_parts(case):
    name, Abar, Bbar, Et, eig, outs = case
    asg = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    assert _output_share(asg, Et, outs) < 1e-9
    assert asg.decoupling_residual < 1e-9
    share, dc = step_coupling(Abar, Bbar, asg.K, Et)
    assert np.allclose(dc, np.eye(len(dc)), atol=1e-6)     # integral action: zero steady-state error
    if name.startswith("so_"):                             # no zeros: the step responses decouple exactly
        assert share < 1e-9, f"{name}: a step on one reference moved another output by {share:.3g} of its own"
    else:                                                  # zeros not placed: no gain could decouple them
        assert share > 1e-3


def test_robust_trades_decoupling_for_conditioning(case):
    name, Abar, Bbar, Et, eig, outs = case
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    rob = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et)
    assert rob.sweeps >= 1 and rob.cond_V <= dec.cond_V * (1 + 1e-9)
    share, dc = step_coupling(Abar, Bbar, rob.K, Et)
    assert np.allclose(dc, np.eye(len(dc)), atol=1e-6)     # still tracks (integral action is structural)
    if rob.cond_V < dec.cond_V * 0.99:                      # it changed the eigenvectors, so it shows
        assert _output_share(rob, Et, outs) > 1e-4
        assert np.max(np.abs(rob.K - dec.K)) > 1e-6 * np.max(np.abs(dec.K))
        if name.startswith("so_"):
            assert share > 1e-4, f"{name}: robust improved cond(V) {dec.cond_V:.3g} -> {rob.cond_V:.3g} without coupling"


def test_a_robust_sweep_that_worsens_cond_is_undone():
    """so_distinct: the first sweep raises cond(V) (606 -> 1240 before the fix, which kept it): robust
    must return its starting point, the decoupled eigenvectors, not the worse ones."""
    _, Abar, Bbar, Et, eig, outs = _build("so_distinct")
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    rob = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et)
    assert rob.sweeps == 1 and rob.cond_V == pytest.approx(dec.cond_V, rel=1e-12)
    assert np.allclose(rob.K, dec.K, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", ["so_grouped", "generic_distinct", "generic_complex"])
def test_where_the_eigenvectors_are_free_the_strategies_really_differ(name):
    """Distinct eigenvalues: decoupled and robust give different eigenvectors, gains and couplings."""
    _, Abar, Bbar, Et, eig, outs = _build(name)
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    rob = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et)
    assert _output_share(dec, Et, outs) < 1e-9 < 1e-3 < _output_share(rob, Et, outs)
    assert rob.cond_V < 0.9 * dec.cond_V
    kd, kr = dec.eigenvalue_conditions(), rob.eigenvalue_conditions()
    assert np.all(kd >= 1 - 1e-9) and np.all(kr >= 1 - 1e-9)          # kappa_i >= 1 by Cauchy-Schwarz
    assert kr.max() < kd.max()                                          # robust: less sensitive eigenvalues
    if name.startswith("so_"):
        s_dec, _ = step_coupling(Abar, Bbar, dec.K, Et)
        s_rob, _ = step_coupling(Abar, Bbar, rob.K, Et)
        assert s_dec < 1e-9 < 1e-3 < s_rob


def test_a_mode_split_the_structure_cannot_decouple_is_refused():
    """Relative degree 2 per output: 2 modes on one output and 4 on the other leave V singular."""
    _, Abar, Bbar, Et, eig, _ = _build("so_partly_repeated")
    with pytest.raises(DesignError, match=r"linearly dependent"):
        es.assign(Abar, Bbar, [-1.0, -2, -3, -4, -5, -6], strategy="decoupled", output_of=[0, 0, 1, 1, 1, 1],
                  E_track=Et)


def test_desired_vectors_are_projected_onto_the_allowable_subspace():
    """``desired``: each eigenvector is the least-squares projection of the desired vector onto its
    allowable subspace (checked with scipy's null space: the residual is orthogonal to the subspace)."""
    _, Abar, Bbar, Et, eig, outs = _build("generic_distinct")
    N = Abar.shape[0]
    D = np.random.default_rng(4).normal(size=(N, N))
    asg = es.assign(Abar, Bbar, eig, strategy="desired", desired=D)
    for i, lam in enumerate(eig):
        ker = sla.null_space(np.hstack([Abar - lam.real * np.eye(N), Bbar]))
        Nv = ker[:N]
        c = np.linalg.lstsq(Nv, D[:, i], rcond=None)[0]
        v = Nv @ c
        assert np.linalg.norm(Nv.T @ (D[:, i] - v)) < 1e-9                 # least-squares residual
        got = asg.V_complex[:, i].real
        assert abs(abs(got @ v) / (np.linalg.norm(got) * np.linalg.norm(v)) - 1) < 1e-9   # same direction
    # a desired vector already in the subspace is reproduced exactly (up to scale)
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    again = es.assign(Abar, Bbar, eig, strategy="desired", desired=dec.V_complex)
    assert np.allclose(again.K, dec.K, rtol=1e-7, atol=1e-8)


def test_repeated_eigenvalue_beyond_the_outputs_or_twice_on_one_output_is_refused():
    _, Abar, Bbar, Et, eig, outs = _build("generic_repeated")
    with pytest.raises(DesignError, match=r"requested 4 times but rank\(B\) = 3"):
        es.assign(Abar, Bbar, [-2.0] * 4 + [-3, -4, -5, -6, -7.0], strategy="decoupled", output_of=outs, E_track=Et)
    with pytest.raises(DesignError, match=r"attached twice to tracked output 0"):
        es.assign(Abar, Bbar, [-2.0, -3, -4, -2.0, -5, -6, -7, -8, -9], strategy="decoupled",
                  output_of=[0, 1, 2, 0, 1, 2, 0, 1, 2], E_track=Et)
    with pytest.raises(DesignError, match="unknown eigenvector strategy 'best'"):
        es.assign(Abar, Bbar, eig, strategy="best", output_of=outs, E_track=Et)  # type: ignore[arg-type]
    with pytest.raises(DesignError, match=r"strategy 'desired' needs an \(9, 9\) matrix"):
        es.assign(Abar, Bbar, eig, strategy="desired")
    with pytest.raises(DesignError, match="needs output_of"):
        es.assign(Abar, Bbar, eig, strategy="decoupled", E_track=Et)
    with pytest.raises(DesignError, match="needs E_track"):
        es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs)
    with pytest.raises(DesignError, match=r"output_of entry 3 is not a tracked output index in \[0, 2\]"):
        es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=[3] + outs[1:], E_track=Et)
    with pytest.raises(DesignError, match="one tracked output per eigenvalue"):
        es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs[:-1], E_track=Et)
    with pytest.raises(DesignError, match="must be finite"):
        es.assign(Abar, Bbar, [np.nan] + list(eig[1:]), strategy="robust")
    with pytest.raises(DesignError, match="on or outside the unit circle"):
        es.assign(Abar, Bbar, [1.0] + [0.5] * 3 + [0.4] * 3 + [0.3, 0.2], strategy="robust", discrete=True)


def test_discrete_assignment_places_z_plane_eigenvalues():
    _, n, m, q = CASES["generic_distinct"][:4][0], 6, 3, 3
    eig, outs = CASES["generic_distinct"][5], CASES["generic_distinct"][6]
    A, B, E = _system(11, n, m, q)
    from motioncue.lti import zoh

    T = 0.01
    Phi, Gam = zoh(A, B, T)
    Ad, Bd, _ = es.augment_discrete(Phi, Gam, E, T)
    zs = np.exp(np.asarray(eig) * T)
    Et = np.hstack([E, np.zeros((q, q))])
    asg = es.assign(Ad, Bd, zs, strategy="decoupled", output_of=outs, E_track=Et, discrete=True)
    got = np.linalg.eigvals(Ad + Bd @ asg.K)
    assert np.max(np.abs(_sorted(got) - _sorted(zs))) < 1e-9
    # augment_discrete is x+ = Phi x + Gam u, z+ = z + T (r - E x)
    assert np.allclose(Ad[n:, :n], -T * E) and np.allclose(Ad[n:, n:], np.eye(q)) and np.allclose(Bd[:n], Gam)


# ---- contracts pinned for mutation testing (docs/testing.md): closed forms, scipy, exact messages ----

def test_augment_is_eqs_12_to_14_in_closed_form():
    A, B, E = np.array([[-1.0, 2.0], [0.5, -3.0]]), np.array([[1.0], [4.0]]), np.array([[2.0, -1.0]])
    Abar, Bbar, Bref = es.augment(A, B, E)
    assert np.array_equal(Abar, [[-1, 2, 0], [0.5, -3, 0], [-2, 1, 0]])
    assert np.array_equal(Bbar, [[1], [4], [0]]) and np.array_equal(Bref, [[0], [0], [1]])


def test_pbh_rank_tolerance_is_relative_to_the_largest_entry_of_A_above_one():
    """diag(a1, a2) with inputs [[1, 0], [0, e]]: the PBH matrix at a2 has rows (.., 1, 0) and (0, .., e),
    orthogonal, so its smallest singular value is e exactly; rank n - 1 iff e <= 1e-9 max(1, max|A|)."""
    def rank(a1, a2, e):
        return es.controllability_rank(np.diag([a1, a2]), np.array([[1.0, 0.0], [0.0, e]]))
    assert rank(-100.0, -50.0, 5e-8) == 1 and rank(-100.0, -50.0, 2e-7) == 2      # tolerance 1e-7
    assert rank(-0.5, -0.25, 0.5e-9) == 1 and rank(-0.5, -0.25, 1.5e-9) == 2     # tolerance 1e-9
    assert rank(-1.0, -2.0, 1e-13) == 1                                          # not numpy's eps-level default


def test_check_tracking_design_names_each_failure():
    A, B = np.diag([-1.0, -2.0]), np.array([[1.0], [1.0]])
    with pytest.raises(DesignError, match=r"^shapes do not match: A \(2, 3\), B \(2, 1\), E \(1, 2\)$"):
        es.check_tracking_design(np.zeros((2, 3)), B, np.array([[1.0, 0.0]]))
    with pytest.raises(DesignError, match=r"^shapes do not match: A \(2, 2\), B \(2, 1\), E \(1, 3\)$"):
        es.check_tracking_design(A, B, np.array([[1.0, 0.0, 0.0]]))
    with pytest.raises(DesignError, match=r"^cannot track 2 outputs with 1 inputs \(eq. 17 needs q <= m\)$"):
        es.check_tracking_design(A, B, np.eye(2))
    # E (-A)^-1 B = 0: a transmission zero at s = 0, so integral tracking is impossible (eq. 17 rank 2 < 3)
    with pytest.raises(DesignError, match=r"^rank test of eq. \(17\) fails: rank \[\[B, A\], \[0, -E\]\] = 2, needs n \+ q = 3$"):
        es.check_tracking_design(A, B, np.array([[1.0, -2.0]]))
    assert es.check_tracking_design(A, B, np.array([[1.0, 0.0]])) == 3


def _uncontrollable():
    """x1' = -x1 + u, x2' = -3 x2 (no input), tracked y = x1: the mode -3 is uncontrollable."""
    A, B, E = np.diag([-1.0, -3.0]), np.array([[1.0], [0.0]]), np.array([[1.0, 0.0]])
    return es.augment(A, B, E)


@pytest.mark.parametrize("lam", [-3.0, -3.0 * (1 + 1e-13), complex(-3.0, 1e-13)])
def test_an_uncontrollable_mode_or_one_within_1e_11_of_it_has_no_allowable_subspace(lam):
    Abar, Bbar, _ = _uncontrollable()
    msg = (r"^allowable subspace for eigenvalue .* has dimension 2, expected rank\(B\) = 1: "
           r"it is an uncontrollable mode or coincides with a transmission zero$")
    with pytest.raises(DesignError, match=msg):
        es.allowable_subspace(Abar, Bbar, lam, 1)
    Nv, Ng = es.allowable_subspace(Abar, Bbar, -2.0, 1)              # elsewhere: one vector, (A - lam) v + B g = 0
    assert Nv.shape == (3, 1) and np.linalg.norm((Abar + 2.0 * np.eye(3)) @ Nv + Bbar @ Ng) < 1e-12


def test_assign_messages_and_defaults():
    _, Abar, Bbar, Et, eig, outs = _build("so_complex")
    N = Abar.shape[0]
    real = [-3.0, -3.0, -4.0, -5.0, -6.0, -7.0]
    with pytest.raises(DesignError, match=r"^requested eigenvalues must be finite$"):
        es.assign(Abar, Bbar, [np.inf] + real[1:], strategy="robust")
    for bad in (0.0, 0.5):
        with pytest.raises(DesignError, match=r"are in the closed right half-plane: the closed loop would be unstable$"):
            es.assign(Abar, Bbar, [bad] + real[1:], output_of=outs, E_track=Et)
    with pytest.raises(DesignError, match=r"are on or outside the unit circle: the closed loop would be unstable$"):
        es.assign(Abar, Bbar, [-1.0] + [0.5] * 5, output_of=outs, E_track=Et, discrete=True)
    with pytest.raises(DesignError, match=r"^strategy 'decoupled' needs output_of \(the tracked output of every eigenvalue\)$"):
        es.assign(Abar, Bbar, eig, E_track=Et)
    with pytest.raises(DesignError, match=r"^strategy 'decoupled' needs E_track \(tracked-output map\)$"):
        es.assign(Abar, Bbar, eig, output_of=outs)
    with pytest.raises(DesignError, match=r"output_of entry 2 is not a tracked output index in \[0, 1\]"):
        es.assign(Abar, Bbar, eig, strategy="robust", output_of=[2] + outs[1:], E_track=Et)
    with pytest.raises(DesignError, match=r"matrix of desired eigenvectors, got None$"):
        es.assign(Abar, Bbar, eig, strategy="desired")
    with pytest.raises(DesignError, match=r"^strategy 'desired' needs an \(6, 6\) matrix of desired eigenvectors, got \(2, 2\)$"):
        es.assign(Abar, Bbar, eig, strategy="desired", desired=np.eye(2))
    # a complex eigenvalue whose conjugate is attached to another output, or missing altogether
    with pytest.raises(DesignError, match=r"^complex eigenvalue \(-2\+1j\) has no conjugate partner attached to the same output$"):
        es.assign(Abar, Bbar, eig, output_of=[0, 1, 0, 1, 0, 1], E_track=Et)
    with pytest.raises(DesignError, match=r"^complex eigenvalue \(-2\+1j\) has no conjugate partner$"):
        es.assign(Abar, Bbar, [complex(-2, 1)] + real[1:], strategy="desired", desired=np.eye(N))
    # a desired vector orthogonal to (here: zero on) the allowable subspace
    with pytest.raises(DesignError, match=r"^no usable eigenvector for eigenvalue -3\+0j: the projection onto its allowable subspace vanishes$"):
        es.assign(Abar, Bbar, real, strategy="desired", desired=np.zeros((N, N)))
    # defaults: the decoupled strategy, no sweeps; the result records what was asked
    dflt = es.assign(Abar, Bbar, eig, output_of=outs, E_track=Et)
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    assert dflt.strategy == "decoupled" and np.array_equal(dflt.K, dec.K) and dflt.sweeps == 0
    assert dflt.eigenvalues.dtype == complex and np.array_equal(dflt.eigenvalues, np.asarray(eig, complex))
    des = es.assign(Abar, Bbar, real, strategy="desired", desired=np.random.default_rng(0).normal(size=(N, N)))
    assert des.sweeps == 0 and des.strategy == "desired" and des.eigenvalues.dtype == complex
    rob = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et)
    assert rob.strategy == "robust" and math.isnan(rob.decoupling_residual)


def test_eigenvalue_tolerances_are_1e_9_relative_above_one_absolute_below():
    """Two requested eigenvalues are the same one (multiplicity, conjugate partner, twice on an output)
    when they differ by at most 1e-9 max(1, |lam|); the output check rounds to 1e-9."""
    _, Abar, Bbar, Et, eig, outs = _build("generic_repeated")          # rank(B) = 3
    rest = [-3.0, -4, -5, -6, -7]
    with pytest.raises(DesignError, match=r"requested 4 times but rank\(B\) = 3"):
        es.assign(Abar, Bbar, [-100.0, -100 - 5e-8, -100 + 5e-8, -100 - 2e-8] + rest, output_of=outs, E_track=Et)
    # 1.5e-9 apart below |lam| = 1: distinct (whatever else then happens, it is not the multiplicity error)
    try:
        es.assign(Abar, Bbar, [-0.5, -0.5, -0.5, -0.5 - 1.5e-9] + rest, output_of=[0, 1, 2, 0, 1, 2, 0, 1, 2], E_track=Et)
    except DesignError as exc:
        assert "requested" not in str(exc)
    # attached twice to one output: equal after rounding to 9 decimals (real or imaginary part)
    with pytest.raises(DesignError, match=r"attached twice to tracked output 0"):
        es.assign(Abar, Bbar, [-2.0, -3, -4, -2.0 - 4e-10, -5, -6, -7, -8, -9], output_of=[0, 1, 2] * 3, E_track=Et)
    _, Ab, Bb, Etc, _, _ = _build("generic_complex")                    # 7 states, rank(B) = 2
    with pytest.raises(DesignError, match=r"attached twice to tracked output 0"):
        es.assign(Ab, Bb, [complex(-1.5, 2), complex(-1.5, -2), complex(-1.5, 2 + 4e-10), complex(-1.5, -2 - 4e-10),
                           -2.5, -4.0, -6.0], output_of=[0, 0, 0, 0, 1, 1, 1], E_track=Etc)
    # a conjugate partner 5e-8 off at |lam| ~ 100 is accepted (tolerance 1e-7) ...
    pair = [complex(-100, 5), complex(-100, -5) + 5e-8, complex(-3, 0.5), complex(-3, -0.5), -2.5, -4.0, -6.0]
    asg = es.assign(Ab, Bb, pair, output_of=[0, 0, 1, 1, 0, 1, 1], E_track=Etc)
    got, want = _sorted(np.linalg.eigvals(Ab + Bb @ asg.K)), _sorted(np.array(pair[:1] + [complex(-100, -5)] + pair[2:]))
    assert np.max(np.abs(got - want) / np.abs(want)) < 1e-6
    # ... one 1.5e-9 off at |lam| < 1 is not
    with pytest.raises(DesignError, match=r"^complex eigenvalue \(-0.5\+0.5j\) has no conjugate partner attached to the same output$"):
        es.assign(Ab, Bb, [complex(-0.5, 0.5), complex(-0.5, -0.5) + 1.5e-9, complex(-3, 0.5), complex(-3, -0.5), -2.5, -4.0,
                           -6.0], output_of=[0, 0, 1, 1, 0, 1, 1], E_track=Etc)


@pytest.mark.parametrize("name", ["generic_complex", "generic_distinct", "so_grouped"])
def test_robust_sweeps_every_eigenvector_and_keeps_improving(name):
    """Sweeps are counted, bounded by max_sweeps, never worsen cond(V), and here more than one helps;
    every eigenvector (complex pairs first in the list or not) is turned away from its decoupled start."""
    _, Abar, Bbar, Et, eig, outs = _build(name)
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=outs, E_track=Et)
    one = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et, max_sweeps=1)
    full = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et)
    assert one.sweeps == 1 and one.cond_V < dec.cond_V and 2 <= full.sweeps <= 30
    assert full.cond_V < 0.5 * one.cond_V
    for i in range(len(eig)):
        a, b = full.V_complex[:, i], dec.V_complex[:, i]
        assert abs(np.vdot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)) < 1 - 1e-6, i


def test_eigenvalue_conditions_equal_scipys_left_and_right_eigenvectors():
    _, Abar, Bbar, Et, eig, outs = _build("generic_complex")
    asg = es.assign(Abar, Bbar, eig, strategy="robust", output_of=outs, E_track=Et)
    w, vl, vr = sla.eig(Abar + Bbar @ asg.K, left=True, right=True)
    kap = np.abs(1.0 / np.einsum("ij,ij->j", vl.conj(), vr)) * np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    got = asg.eigenvalue_conditions()
    for i, lam in enumerate(asg.eigenvalues):
        j = int(np.argmin(np.abs(w - lam)))
        assert got[i] == pytest.approx(kap[j], rel=1e-6), (i, lam)


def test_decoupling_residual_where_a_requested_eigenvalue_is_a_transmission_zero():
    """E's second row is the first plus a vector u with u^T (lam0 I - A)^-1 B = 0, so at lam0 = -2 both
    tracked outputs of every allowable eigenvector are equal: e_0 lies 1/sqrt(2) from them (closed form)."""
    r = np.random.default_rng(5)
    A, B = r.normal(size=(3, 3)), r.normal(size=(3, 2))
    G0 = np.linalg.solve(-2.0 * np.eye(3) - A, B)
    e1 = r.normal(size=3)
    E = np.vstack([e1, e1 + sla.null_space(G0.T)[:, 0]])
    Abar, Bbar, _ = es.augment(A, B, E)
    asg = es.assign(Abar, Bbar, [-2.0, -1, -3, -4, -5], output_of=[0, 1, 0, 1, 1], E_track=np.hstack([E, np.zeros((2, 2))]))
    assert asg.decoupling_residual == pytest.approx(1 / math.sqrt(2), rel=1e-9)


def test_robust_stops_after_max_sweeps_default_30():
    """A system whose sweep keeps improving cond(V) by more than 1e-6 per sweep: it stops at the cap."""
    r = np.random.default_rng(2)
    A, B, E = r.normal(size=(6, 6)), r.normal(size=(6, 3)), r.normal(size=(3, 6))
    Abar, Bbar, _ = es.augment(A, B, E)
    kw = dict(strategy="robust", output_of=[k % 3 for k in range(9)], E_track=np.hstack([E, np.zeros((3, 3))]))
    full = es.assign(Abar, Bbar, -np.arange(1, 10.0), **kw)
    assert full.sweeps == 30
    five = es.assign(Abar, Bbar, -np.arange(1, 10.0), max_sweeps=5, **kw)
    assert five.sweeps == 5 and full.cond_V <= five.cond_V
