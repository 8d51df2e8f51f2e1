import numpy as np
import pytest
import scipy.signal

from motioncue.control import eigenstructure as es
from motioncue.control.controller import closed_form_gain, design
from motioncue.errors import DesignError


def _sorted(v):
    v = np.asarray(v, complex)
    return v[np.lexsort((v.imag, v.real))]


def test_rank_eq17_and_controllability(model):
    assert es.rank_eq17(model.A, model.B, model.E) == 18
    assert es.controllability_rank(model.A, model.B) == 12


def test_placed_eigenvalues_equal_requested_continuous_and_discrete(dsg):
    Abar, Bbar, _ = es.augment(dsg.model.A, dsg.model.B, dsg.model.E)
    got = np.linalg.eigvals(Abar + Bbar @ dsg.K_continuous)
    want = dsg.eig_requested
    assert np.max(np.abs(_sorted(got) - _sorted(want)) / np.abs(_sorted(want))) < 1e-8
    assert np.max(np.abs(_sorted(dsg.eig_achieved) - _sorted(want)) / np.abs(_sorted(want))) < 1e-8


def test_same_triple_per_leg_equals_closed_form(dsg):
    Kcf = closed_form_gain(dsg.model, (-4.0, -6.0, -8.0))
    assert np.max(np.abs(dsg.K_continuous - Kcf)) / np.max(np.abs(Kcf)) < 1e-10


def test_decoupled_step_moves_only_its_leg_and_tracks(dsg):
    for leg in range(6):
        W, _ = dsg.step_response(leg, 1.0, 6.0)
        others = np.delete(W, leg, axis=1)
        assert np.max(np.abs(others)) < 1e-9
        assert W[-1, leg] == pytest.approx(1.0, abs=1e-6)  # eq. (10): zero steady-state error


def test_piecewise_constant_references_zero_steady_state_error(dsg):
    Acl, Br = dsg.discrete_closed_loop()
    x = np.zeros(18)
    E = dsg.model.E
    rng = np.random.default_rng(3)
    for _ in range(3):
        r = rng.uniform(-0.01, 0.01, 6)
        for _ in range(6000):
            x = Acl @ x + Br @ r
        assert np.max(np.abs(E @ x[:12] - r)) < 1e-8


def _random_system(rng, n, m, q):
    while True:
        A = rng.normal(size=(n, n))
        B = rng.normal(size=(n, m))
        E = rng.normal(size=(q, n))
        try:
            es.check_tracking_design(A, B, E)
            return A, B, E
        except DesignError:
            continue


@pytest.mark.parametrize("n,m,q,seed", [(4, 2, 2, 0), (5, 3, 2, 1), (6, 2, 1, 2), (3, 1, 1, 3)])
def test_other_systems_with_complex_pairs(n, m, q, seed):
    rng = np.random.default_rng(seed)
    A, B, E = _random_system(rng, n, m, q)
    Abar, Bbar, _ = es.augment(A, B, E)
    N = n + q
    eig, out_of = [], []
    p = 0
    while len(eig) + 2 <= N:
        re, im = -rng.uniform(1, 5), rng.uniform(0.5, 3)
        eig += [complex(re, im), complex(re, -im)]
        out_of += [p % q, p % q]
        p += 1
    if len(eig) < N:
        eig.append(complex(-rng.uniform(1, 5), 0))
        out_of.append(p % q)
    if q == 2 and N == 4:  # make sure both outputs get modes
        out_of = [0, 0, 1, 1]
    for strategy in ("decoupled", "robust"):
        asg = es.assign(Abar, Bbar, eig, strategy=strategy, output_of=out_of, E_track=np.hstack([E, np.zeros((q, q))]))
        got = np.linalg.eigvals(Abar + Bbar @ asg.K)
        assert np.max(np.abs(_sorted(got) - _sorted(eig)) / np.abs(_sorted(eig))) < 1e-8
        assert np.isrealobj(asg.K)


def test_single_input_gain_is_unique_and_matches_scipy():
    rng = np.random.default_rng(7)
    A, B, E = _random_system(rng, 3, 1, 1)
    Abar, Bbar, _ = es.augment(A, B, E)
    poles = [-1.0, -2.0, -3.0, -4.0]
    asg = es.assign(Abar, Bbar, poles, strategy="robust")
    ref = scipy.signal.place_poles(Abar, Bbar, poles).gain_matrix
    assert np.allclose(asg.K, -ref, rtol=1e-7, atol=1e-9)  # scipy: A - B K; paper: A + B K


def test_robust_does_not_worsen_cond_and_desired_projects():
    rng = np.random.default_rng(11)
    A, B, E = _random_system(rng, 6, 3, 3)
    Abar, Bbar, _ = es.augment(A, B, E)
    eig = [-1, -2, -3, -4, -5, -6, -7, -8, -9.0]
    Et = np.hstack([E, np.zeros((3, 3))])
    dec = es.assign(Abar, Bbar, eig, strategy="decoupled", output_of=[k % 3 for k in range(9)], E_track=Et)
    rob = es.assign(Abar, Bbar, eig, strategy="robust", output_of=[k % 3 for k in range(9)], E_track=Et)
    assert rob.cond_V <= dec.cond_V * (1 + 1e-9)
    # desired = decoupled's own eigenvectors: projection reproduces them (and the gain)
    des = es.assign(Abar, Bbar, eig, strategy="desired", desired=dec.V_complex)
    assert np.allclose(des.K, dec.K, rtol=1e-7, atol=1e-8)
    # each chosen eigenvector lies in its allowable subspace (eq. 22)
    for i, lam in enumerate(eig):
        v, g = des.V_complex[:, i], des.K @ des.V_complex[:, i]
        assert np.linalg.norm((Abar - lam * np.eye(9)) @ v + Bbar @ g) < 1e-8


def test_bad_requests_get_clear_errors(model):
    Abar, Bbar, _ = es.augment(model.A, model.B, model.E)
    Et = np.hstack([model.E, np.zeros((6, 6))])
    outs = [k for k in range(6) for _ in range(3)]
    with pytest.raises(DesignError, match=r"closed right half-plane"):
        es.assign(Abar, Bbar, [1.0] + [-2.0] * 17, strategy="decoupled", output_of=outs, E_track=Et)
    with pytest.raises(DesignError, match=r"requested 7 times but rank\(B\) = 6 allows at most 6"):
        es.assign(Abar, Bbar, [-2.0] * 7 + [-3.0] * 6 + [-4.0] * 5, strategy="decoupled", output_of=outs, E_track=Et)
    with pytest.raises(DesignError, match=r"tracked output 5 has no eigenvalue attached"):
        es.assign(Abar, Bbar, [-1.0 - 0.1 * k for k in range(18)], strategy="decoupled", output_of=[k % 5 for k in range(18)], E_track=Et)
    with pytest.raises(DesignError, match=r"need exactly 18 eigenvalues"):
        es.assign(Abar, Bbar, [-1.0] * 3, strategy="decoupled", output_of=outs, E_track=Et)
    with pytest.raises(DesignError, match=r"attached twice to tracked output 0"):
        es.assign(Abar, Bbar, [-2.0, -2.0, -3.0] + [-4.0, -5.0, -6.0] * 5, strategy="decoupled", output_of=outs, E_track=Et)
    with pytest.raises(DesignError, match="no conjugate partner"):
        es.assign(Abar, Bbar, [complex(-1, 1)] + [-2.0 - 0.1 * k for k in range(17)], strategy="robust")
    # uncontrollable pair
    A = np.diag([-1.0, -2.0])
    B = np.array([[1.0], [0.0]])
    with pytest.raises(DesignError, match=r"\(A, B\) is not controllable: PBH rank 1 < n = 2"):
        es.check_tracking_design(A, B, np.array([[1.0, 0.0]]))
    # eq. (17) fails: a transmission zero at s = 0 (E x sees only a state with no static path)
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(DesignError, match=r"rank test of eq\. \(17\) fails"):
        es.check_tracking_design(A, B, np.array([[0.0, 1.0]]))


def test_design_config_errors(model, tmp_path):
    from motioncue.config import validate
    from motioncue.control.controller import ControllerConfig
    from motioncue.errors import ConfigError

    with pytest.raises(ConfigError, match=r"controller\.poles_per_output_rad_s: .*poles must be < 0"):
        validate(ControllerConfig, {"poles_per_output_rad_s": [-1, 2, -3]}, "c.yaml", "controller")
    cfg = validate(ControllerConfig, {"poles_per_output_rad_s": [-1, -2]}, "c.yaml", "controller")
    with pytest.raises(ConfigError, match=r"2 poles x 6 outputs = 12, but the augmented plant has 18 states"):
        design(model, cfg)


def test_discrete_design_vs_reused_continuous_gain(model):
    from motioncue.config import validate
    from motioncue.control.controller import ControllerConfig

    cfg = validate(ControllerConfig, {"poles_per_output_rad_s": [-4, -6, -8], "design": "continuous"}, "x", "controller")
    dc = design(model, cfg)
    dd = design(model)
    # the gains differ by ~0.9 % at 1 kHz (shared/reference/control.md) ...
    dk = np.linalg.norm(dc.K_continuous - dd.K_discrete) / np.linalg.norm(dd.K_discrete)
    assert 0.005 < dk < 0.015
    # ... but that 0.9 % moves the running loop's poles by up to ~5 %: design in discrete time
    err = np.max(np.abs(_sorted(dc.eig_achieved) - _sorted(dc.eig_requested)) / np.abs(_sorted(dc.eig_requested)))
    assert 0.02 < err < 0.1
    err_d = np.max(np.abs(_sorted(dd.eig_achieved) - _sorted(dd.eig_requested)) / np.abs(_sorted(dd.eig_requested)))
    assert err_d < 1e-8
