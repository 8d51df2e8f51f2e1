"""The platform's limit checks against independent oracles (tests/_support/oracle.py).

Three implementations of the same static limits must agree: the independent oracle (written
from the YAML values, the paper's equations and the linear model only), the numpy reference
:meth:`Platform.check` (the specification) and the compiled ``check_poses`` kernel the clamp
searches with. Inputs: random poses near and far from neutral, poses within 1e-7 of each
limit's boundary on either side (found by bisection on the oracle), non-finite values, and
random segment pairs including parallel, collinear and touching ones.
"""

import math

import numpy as np
import pytest

from motioncue.stewart import _kernels as K
from motioncue.stewart.geometry import _segment_distances
from motioncue.stewart.limits import LIM_CLEARANCE, LIM_HOLD, LIM_JOINT, LIM_NONFINITE, LIM_STROKE

from _support.oracle import segment_distance

BITS = {"stroke": LIM_STROKE, "joint_angle": LIM_JOINT, "leg_clearance": LIM_CLEARANCE, "hold_voltage": LIM_HOLD}
SCALE = np.array([0.06, 0.06, 0.1, 0.35, 0.35, 0.8])


def _boundary_poses(platform, oracle, rng, n_dir=80, with_margin=True):
    """Poses at, just inside and just outside every limit's first crossing along random rays from neutral."""
    D = rng.normal(size=(n_dir, 6)) * SCALE
    D[: n_dir // 4] *= (rng.random((n_dir // 4, 6)) < 0.35)          # some rays along few axes only
    D[np.all(D == 0, axis=1), 5] = SCALE[5]
    names = list(BITS)
    lo = np.zeros((len(names), n_dir))
    hi = np.full((len(names), n_dir), 4.0)
    s_hi = oracle.slacks(platform.neutral_abs + hi[0][:, None] * D, with_margin)
    have = np.array([s_hi[k] < 0 for k in names])
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        for li, k in enumerate(names):
            s = oracle.slacks(platform.neutral_abs + mid[li][:, None] * D, with_margin, only=k)[k]
            inside = s >= 0
            lo[li] = np.where(inside, mid[li], lo[li])
            hi[li] = np.where(inside, hi[li], mid[li])
    t = 0.5 * (lo + hi)[have]
    d = np.broadcast_to(D[None], (len(names),) + D.shape)[have]
    P = [platform.neutral_abs + (t * f)[:, None] * d for f in (1 - 1e-7, 1.0, 1 + 1e-7)]
    return np.concatenate(P)


@pytest.fixture(scope="module")
def poses(platform, oracle):
    rng = np.random.default_rng(2024)
    near = platform.neutral_abs + rng.uniform(-1, 1, (2000, 6)) * SCALE
    far = platform.neutral_abs + rng.uniform(-1, 1, (800, 6)) * [0.3, 0.3, 0.3, 1.2, 1.2, 2.5]
    edge_m = _boundary_poses(platform, oracle, rng, with_margin=True)
    edge_t = _boundary_poses(platform, oracle, rng, with_margin=False)
    return np.ascontiguousarray(np.concatenate([near, far, edge_m, edge_t]))


@pytest.fixture(scope="module")
def slacks(oracle, poses):
    """The oracle's slacks of ``poses``, with and without margins (computed once)."""
    return {wm: oracle.slacks(poses, wm) for wm in (True, False)}


def test_oracle_reproduces_closed_forms(platform, oracle, model):
    """The oracle itself: heave-only leg lengths by Pythagoras, and the hold gain of eq. (9) at rest."""
    c = platform.cfg
    z = np.linspace(0.2, 0.5, 7)
    P = np.zeros((7, 6))
    P[:, 2] = z
    F, M = oracle.F, oracle.M
    dh = np.linalg.norm(F[:, :2] - M[:, :2], axis=1)
    assert np.allclose(dh, dh[0])                                   # symmetric layout: one horizontal offset
    assert np.allclose(oracle.lengths(P), np.sqrt(dh[0] ** 2 + z[:, None] ** 2), atol=1e-15)
    # |F_i| = rf, |M_i| = rm
    assert np.allclose(np.linalg.norm(F, axis=1), c.base_radius_m) and np.allclose(np.linalg.norm(M, axis=1), c.platform_radius_m)
    # the hold gain really holds: A x + B (G dL) = 0 with E x = dL and no rates
    dL = np.array([0.01, -0.004, 0.002, 0.0, 0.003, -0.001])
    x = np.linalg.lstsq(model.E, dL, rcond=None)[0]
    assert np.allclose(model.E @ x, dL)
    u = oracle.G @ dL
    assert np.max(np.abs(model.A @ x + model.B @ u)) < 1e-9 * max(1.0, np.abs(model.B @ u).max())
    # and agrees with the platform's (computed another way: -(P B6)^-1 P M P^-1)
    assert np.allclose(platform.hold_gain, oracle.G, rtol=1e-9, atol=1e-9)


def test_the_adversarial_set_really_sits_on_every_boundary(slacks):
    for wm in (True, False):
        s = slacks[wm]
        for k, v in s.items():
            scale = 1.0 if k == "hold_voltage" else 1e-3
            assert np.sum(np.abs(v) < 1e-6 * max(scale, 1.0)) >= 10, (k, wm)   # points within ~1e-6 of the limit
            assert np.sum(v < 0) >= 10 and np.sum(v > 0) >= 10, (k, wm)


@pytest.mark.parametrize("with_margin", [True, False])
def test_numpy_check_equals_the_independent_oracle(platform, poses, slacks, with_margin):
    s = slacks[with_margin]
    got = platform.check(poses, with_margin)
    for k, slack in s.items():
        decided = np.abs(slack) > 1e-12
        assert np.array_equal(got[k][decided], (slack < 0)[decided]), (k, int(np.sum(got[k][decided] != (slack < 0)[decided])))
    assert not got["nonfinite"].any()


@pytest.mark.parametrize("with_margin", [True, False])
def test_kernel_check_equals_numpy_check_bit_by_bit(platform, poses, slacks, with_margin):
    P = poses.copy()
    rng = np.random.default_rng(7)
    bad = rng.random(len(P)) < 0.03
    P[bad, rng.integers(0, 6, bad.sum())] = rng.choice([np.nan, np.inf, -np.inf], bad.sum())
    L = np.empty((len(P), 6))
    mask = platform.limit_mask(P, with_margin, lengths_out=L)
    ref = platform.check(P, with_margin)
    s = slacks[with_margin]          # of the poses before the non-finite entries were put in
    for k, bit in BITS.items():
        decided = (np.abs(s[k]) > 1e-12) & ~bad
        assert np.array_equal((mask & bit > 0)[decided], ref[k][decided]), (k, int(np.sum((mask & bit > 0)[decided] != ref[k][decided])))
    assert np.array_equal(mask[bad], np.full(bad.sum(), LIM_NONFINITE)) and ref["nonfinite"][bad].all()
    assert np.all(np.isnan(L[bad]))
    assert np.max(np.abs(L[~bad] - platform.joints.lengths_reference(P[~bad]))) < 1e-12
    # feasible() is the kernel's verdict, and both agree with the oracle away from the boundary
    ok = platform.feasible(P, with_margin)
    inside = np.all([v > 1e-12 for v in s.values()], axis=0) & ~bad
    outside = np.any([v < -1e-12 for v in s.values()], axis=0) & ~bad
    assert ok[inside].all() and not ok[outside].any() and not ok[bad].any()


def test_hold_voltages_equal_the_oracle(platform, oracle, poses):
    hv = platform.hold_voltages(poses)
    assert np.allclose(hv, oracle.hold_voltage(poses), rtol=1e-9, atol=1e-9)
    assert platform.hold_voltage_limit_v == pytest.approx(0.5 * 12.0)


def _random_segments(rng, n):
    p0, p1, q0, q1 = (rng.normal(size=(n, 3)) for _ in range(4))
    k = n // 5
    q1[:k] = q0[:k] + (p1[:k] - p0[:k]) * rng.uniform(0.2, 2.0, (k, 1))          # parallel
    q0[k:2 * k] = p0[k:2 * k] + (p1[k:2 * k] - p0[k:2 * k]) * rng.uniform(-1, 2, (k, 1))
    q1[k:2 * k] = p0[k:2 * k] + (p1[k:2 * k] - p0[k:2 * k]) * rng.uniform(-1, 2, (k, 1))   # collinear
    q0[2 * k:3 * k] = p0[2 * k:3 * k] + 0.5 * (p1[2 * k:3 * k] - p0[2 * k:3 * k])         # touching
    return p0, p1, q0, q1


def test_segment_distance_numpy_and_kernel_equal_the_oracle():
    rng = np.random.default_rng(3)
    p0, p1, q0, q1 = _random_segments(rng, 3000)
    ref = segment_distance(p0, p1, q0, q1)
    # the oracle against brute force: a 400 x 400 grid of parameter pairs bounds it from above, closely
    i = np.linspace(0, 1, 401)
    for n in range(0, 3000, 97):
        P = p0[n] + i[:, None] * (p1[n] - p0[n])
        Q = q0[n] + i[:, None] * (q1[n] - q0[n])
        brute = np.sqrt(np.min(np.sum((P[:, None] - Q[None]) ** 2, -1)))
        assert ref[n] <= brute + 1e-12 and brute - ref[n] < 0.02 * max(1.0, np.linalg.norm(p1[n] - p0[n]) + np.linalg.norm(q1[n] - q0[n]))
    got = _segment_distances(p0, p1, q0, q1)
    ker = np.array([K._seg_dist(*a, *b, *c, *d) for a, b, c, d in zip(p0, p1, q0, q1)])
    assert np.max(np.abs(got - ref)) < 1e-9
    assert np.max(np.abs(ker - ref)) < 1e-9
    # touching segments: distance 0
    k = 600
    assert np.max(ref[2 * k:3 * k]) < 1e-9 and np.max(got[2 * k:3 * k]) < 1e-9


def test_pure_heave_hits_the_stroke_limit_at_the_closed_form_height(platform, oracle):
    """Physics of the numpy reference alone: with every leg at the same horizontal offset, the stroke
    limit is met at z = sqrt((L_max - margin)^2 - d^2) (top) and sqrt((L_min + margin)^2 - d^2) (bottom)."""
    c = platform.cfg
    d = np.linalg.norm(oracle.F[0, :2] - oracle.M[0, :2])
    for wm in (True, False):
        m = c.stroke_margin_m if wm else 0.0
        for L_edge, sign in ((c.leg_max_length_m - m, 1), (c.leg_min_length_m + m, -1)):
            z = math.sqrt(L_edge ** 2 - d ** 2)
            P = np.zeros((2, 6))
            P[:, 2] = [z - sign * 1e-9, z + sign * 1e-9]
            got = platform.check(P, wm)["stroke"]
            assert got.tolist() == [False, True], (wm, L_edge)


def test_neutral_is_strictly_inside_and_parked_is_inside_the_true_limits(platform, oracle):
    s = oracle.slacks(platform.neutral_abs[None], True)
    assert all(v[0] > 0 for v in s.values()), s
    assert not any(v[0] for v in platform.check(platform.neutral_abs[None], True).values())
    assert not any(v[0] for k, v in platform.check(platform.parked_abs[None], False).items())
    assert np.allclose(oracle.lengths(platform.parked_abs[None])[0], platform.parked_lengths_m, atol=1e-10)


def test_yawing_costs_hold_voltage_and_the_check_sees_it_on_both_sides(platform, oracle):
    """Pure yaw barely changes the leg lengths' mean but twists them against the model's stiffness:
    the hold voltage grows with |yaw| on both sides and the check flags it beyond the budget."""
    yaw = np.linspace(-0.6, 0.6, 241)
    P = np.tile(platform.neutral_abs, (len(yaw), 1))
    P[:, 5] = yaw
    hv = oracle.hold_voltage(P)
    mid = len(yaw) // 2
    assert hv[mid] < 1e-9
    assert np.all(np.diff(hv[mid:]) > 0) and np.all(np.diff(hv[:mid + 1]) < 0)
    flagged = platform.check(P, True)["hold_voltage"]
    assert np.array_equal(flagged, hv > 6.0)
    assert flagged[0] and flagged[-1]                                # reached on both sides
