"""motioncue.lti against scipy: tf2ss is scipy.signal.tf2ss's realisation, zoh is cont2discrete's."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from motioncue.lti import tf2ss, zoh

coef = st.floats(-50, 50, allow_nan=False).filter(lambda v: abs(v) > 1e-3)


@settings(max_examples=200, deadline=None)
@given(den=st.lists(coef, min_size=1, max_size=5), num_deg=st.integers(0, 4), data=st.data())
def test_tf2ss_is_scipys_realisation(den, num_deg, data):
    num = data.draw(st.lists(coef, min_size=1, max_size=min(num_deg, len(den) - 1) + 1))
    ours = tf2ss(num, den)
    ref = signal.tf2ss(num, den)
    for a, b in zip(ours, ref):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("num, den", [([1.0], [1.0, 2.0]), ([2.0, 0.0, 0.0], [1.0, 3.0, 2.0]),
                                      ([5.0, 1.0, 0.0], [2.0, 3.0, 1.0]), ([3.0], [4.0])])
def test_tf2ss_of_the_washout_filter_shapes(num, den):
    for a, b in zip(tf2ss(num, den), signal.tf2ss(num, den)):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)


def test_tf2ss_refuses_an_improper_or_empty_function():
    with pytest.raises(ValueError, match="improper transfer function \\(numerator degree 2 > denominator degree 1\\)"):
        tf2ss([1.0, 0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="the denominator is zero"):
        tf2ss([1.0], [0.0, 0.0])


def test_zoh_is_scipys_zero_order_hold():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [1.0]])
    Phi, Gam = zoh(A, B, 0.01)
    Pr, Gr, *_ = signal.cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), 0.01, method="zoh")
    np.testing.assert_allclose(Phi, Pr, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Gam, Gr, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("num, den", [([0.4 * 5.0, 0.4], np.polymul([5.0, 1.0], [0.016, 1.0])),      # an otolith
                                      ([30.0 * 5.9, 0.0, 0.0], np.polymul(np.polymul([30.0, 1.0], [5.9, 1.0]),
                                                                         [0.005, 1.0])),          # a canal
                                      ([1.0], [1.0, 2.0]), ([2.0, 1.0], [1.0, 3.0])])
def test_siso_response_is_scipys_cont2discrete_and_lfilter(num, den):
    from motioncue.lti import siso_response

    dt = 1 / 120
    u = np.random.default_rng(1).normal(0.0, 1.0, 3000).cumsum() * 0.01
    b, a, _ = signal.cont2discrete((num, den), dt, method="zoh")
    ref = signal.lfilter(np.atleast_1d(np.squeeze(b)), a, u)
    got = siso_response(num, den, u, dt)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(ref)))
