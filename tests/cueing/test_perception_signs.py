"""Physics sign checks of the cue scoring (cueing/perception.simulator_motion), against closed forms.

Issue 15 asked whether the heave channel's anti-correlation (perceived f_z, nrmse ~1.0 with a
negative correlation on most flights) is a sign or frame error in the scoring: these oracles say
the scoring's signs are right (a platform heaving up with +z acceleration gives +f_z, a nose-up
tilt gives +f_x, a tilted cabin loses g (1 - cos) of f_z).
"""

import numpy as np

from motioncue.cueing.perception import load_perception, perceive, simulator_motion

DT = 1.0 / 120.0
G = 9.80665


def poses(n, **axes):
    P = np.zeros((n, 6))
    for i, a in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
        if a in axes:
            P[:, i] = axes[a]
    P[:, 2] += 1.0          # any neutral height: only differences matter
    return P


def test_heave_up_acceleration_is_positive_specific_force_z():
    t = np.arange(600) * DT
    A, w = 0.05, 2.0
    z = A * np.sin(w * t)
    df, om = simulator_motion(poses(len(t), z=z), DT, np.array([0.0, 0.0, 1.1]), G)
    expected = -A * w ** 2 * np.sin(w * t)          # z'' (up positive): f_z - g = z''
    np.testing.assert_allclose(df[1:-1, 2], expected[1:-1], atol=2e-4)
    np.testing.assert_allclose(df[1:-1, :2], 0.0, atol=1e-9)
    # and perceived with the same sign (the otolith's gain is positive at every frequency)
    pc = load_perception()
    pf, _ = perceive(pc, np.tile([0.0, 0.0, 1.0], (len(t), 1)), np.zeros((len(t), 3)), DT)
    assert np.all(pf[1:, 2] > 0)


def test_a_nose_up_tilt_is_forward_specific_force_and_costs_heave():
    n = 10
    th = np.deg2rad(5.0)
    df, om = simulator_motion(poses(n, pitch=-th), DT, np.array([0.0, 0.0, 1.1]), G)   # pitch < 0: nose up
    np.testing.assert_allclose(df[1:-1, 0], G * np.sin(th), rtol=1e-9)     # pushed back into the seat
    np.testing.assert_allclose(df[1:-1, 2], -G * (1 - np.cos(th)), rtol=1e-6)
    np.testing.assert_allclose(om[1:-1], 0.0, atol=1e-9)


def test_a_pitch_rate_nose_up_is_negative_platform_pitch_rate_like_the_aircrafts():
    from motioncue.stewart.frames import body_to_platform

    n = 60
    q = np.deg2rad(4.0)                                 # body pitch rate, nose up (body y right)
    t = np.arange(n) * DT
    _, om = simulator_motion(poses(n, pitch=-q * t), DT, np.array([0.0, 0.0, 0.0]), G)
    np.testing.assert_allclose(om[1:-1, 1], body_to_platform(np.array([0.0, q, 0.0]))[1], rtol=1e-6)
