import math

import numpy as np
import pytest

from motioncue.errors import KinematicsError
from motioncue.stewart.kinematics import R_platform2base, eq7_matrix, euler_from_R, joint_angles


def _independent_ik(rf, rm, lf, lm, pose):
    """Eqs. (1)-(6) written out leg by leg with the paper's printed eq. (7)."""
    x, y, z, roll, pitch, yaw = pose
    T = eq7_matrix(yaw, pitch, roll)  # printed labels: phi in yaw's place, psi in roll's
    out = []
    for i in range(1, 7):
        if i % 2:
            Af, Am = math.radians(60) * i - lf, math.radians(60) * (i - 1) + lm
        else:
            Af, Am = math.radians(60) * (i - 1) + lf, math.radians(60) * i - lm
        Fi = [rf * math.cos(Af), rf * math.sin(Af), 0.0]
        Mi = [rm * math.cos(Am), rm * math.sin(Am), 0.0]
        uvw = [sum(T[r][c] * Mi[c] for c in range(3)) for r in range(3)]
        V = [x + uvw[0] - Fi[0], y + uvw[1] - Fi[1], z + uvw[2] - Fi[2]]
        out.append(math.sqrt(sum(v * v for v in V)))
    return out


def _random_poses(rng, n, platform, scale=1.0):
    lo = np.array([-0.05, -0.05, -0.05, -0.25, -0.25, -0.3]) * scale
    return platform.neutral_abs + rng.uniform(lo, -lo, size=(n, 6))


def test_eq7_labels_are_swapped():
    a, t, b = 0.3, -0.2, 0.7
    # the text: roll phi about x, pitch theta about y, yaw psi about z
    assert np.allclose(eq7_matrix(a, t, b), R_platform2base(roll=b, pitch=t, yaw=a), atol=1e-15)
    assert not np.allclose(eq7_matrix(a, t, b), R_platform2base(roll=a, pitch=t, yaw=b))
    # R_platform2base really is Rz(yaw) Ry(pitch) Rx(roll)
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(b), -s(b)], [0, s(b), c(b)]])
    Ry = np.array([[c(t), 0, s(t)], [0, 1, 0], [-s(t), 0, c(t)]])
    Rz = np.array([[c(a), -s(a), 0], [s(a), c(a), 0], [0, 0, 1]])
    assert np.allclose(R_platform2base(b, t, a), Rz @ Ry @ Rx, atol=1e-15)


def test_euler_round_trip(rng):
    e = rng.uniform([-1, -1.4, -3], [1, 1.4, 3], size=(200, 3))
    assert np.allclose(euler_from_R(R_platform2base(e[:, 0], e[:, 1], e[:, 2])), e, atol=1e-12)


def test_joint_layout_matches_eqs_3_4():
    Lf, Lm = joint_angles(math.radians(10), math.radians(10))
    assert np.allclose(np.degrees(Lf), [50, 70, 170, 190, 290, 310])
    assert np.allclose(np.degrees(Lm), [10, 110, 130, 230, 250, 350])


def test_ik_matches_independent_implementation(platform, rng):
    c = platform.cfg
    P = _random_poses(rng, 300, platform)
    L = platform.joints.lengths(P)
    for p, l in zip(P, L):
        ref = _independent_ik(c.base_radius_m, c.platform_radius_m, math.radians(c.lambda_f_deg), math.radians(c.lambda_m_deg), p)
        assert np.max(np.abs(l - ref)) < 1e-9


def test_compiled_ik_equals_the_numpy_reference(platform, rng):
    P = np.concatenate([_random_poses(rng, 500, platform, scale=4.0),
                        rng.uniform(-3, 3, size=(100, 6))])      # far outside the workspace too
    L, Lref = platform.joints.lengths(P), platform.joints.lengths_reference(P)
    assert L.shape == (600, 6) and np.max(np.abs(L - Lref)) < 1e-12
    assert platform.joints.lengths(P[0]).shape == (1, 6)        # a single pose as (6,)
    with pytest.raises(KinematicsError, match=r"poses must have shape \(N, 6\).*\(4, 5\)"):
        platform.joints.lengths(np.zeros((4, 5)))


def test_ik_fk_round_trip(platform, rng):
    P = _random_poses(rng, 200, platform)
    L = platform.joints.lengths(P)
    for p, l in zip(P, L):
        q, res, it = platform.joints.forward(l, platform.neutral_abs)
        assert res < 1e-11 and it < 20
        assert np.max(np.abs(q - p)) < 1e-9
    Q, res = platform.joints.forward_batch(L, platform.neutral_abs)
    assert np.max(res) < 1e-9 and np.max(np.abs(Q - P)) < 1e-8


def test_jacobian_matches_finite_differences(platform, rng):
    p = _random_poses(rng, 1, platform)[0]
    J = platform.joints.jacobian(p)
    h = 1e-6
    Jn = np.empty((6, 6))
    for k in range(6):
        dp = np.zeros(6)
        dp[k] = h
        Jn[:, k] = (platform.joints.lengths((p + dp)[None])[0] - platform.joints.lengths((p - dp)[None])[0]) / (2 * h)
    assert np.allclose(J, Jn, atol=1e-8)


def test_fk_failures_are_clear(platform):
    with pytest.raises(KinematicsError, match="leg lengths must be finite and positive"):
        platform.joints.forward([0.3, np.nan, 0.3, 0.3, 0.3, 0.3], platform.neutral_abs)
    with pytest.raises(KinematicsError, match="did not converge|singular Jacobian"):
        platform.joints.forward([0.3, 0.3, 0.3, 5.0, 0.3, 0.3], platform.neutral_abs, max_iter=30)


def test_heave_up_lengthens_every_leg(platform):
    up = platform.neutral_abs + [0, 0, 0.01, 0, 0, 0]
    assert np.all(platform.joints.lengths(up[None])[0] > platform.neutral_lengths_m)


def test_positive_pitch_lowers_the_nose(platform):
    """y is left, so a positive rotation about y tips +x (the front) down."""
    R = R_platform2base(0.0, 0.1, 0.0)
    assert (R @ [1, 0, 0])[2] < 0
