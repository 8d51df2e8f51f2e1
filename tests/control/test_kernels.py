"""The compiled hot path equals the readable numpy implementation (the specification)."""

import numpy as np
import pytest

from motioncue.control.loop import ControlLoop


@pytest.mark.parametrize("kw", [{}, {"shaping": False, "use_observer": False}, {"sensor_noise_m": 1e-4}])
def test_compiled_loop_equals_numpy_loop(dsg, platform, kw):
    a = ControlLoop(dsg, platform, compiled=False, **kw)
    b = ControlLoop(dsg, platform, compiled=True, **kw)
    for lp in (a, b):
        lp.reset(platform.parked_lengths_m)
    rng = np.random.default_rng(5)
    target = platform.neutral_lengths_m.copy()
    for k in range(6000):
        if k % 400 == 0:
            target = platform.neutral_lengths_m + rng.uniform(-0.01, 0.01, 6) * (k > 0)
        ua = a.step(target).copy()
        ub = b.step(target).copy()
        assert np.allclose(ua, ub, rtol=0, atol=1e-9), k
    assert np.allclose(a.plant.x, b.plant.x, rtol=1e-9, atol=1e-12)
    assert np.allclose(a.r, b.r, rtol=0, atol=1e-12)


def test_fused_periods_equal_single_steps(dsg, platform):
    a = ControlLoop(dsg, platform, compiled=False)
    b = ControlLoop(dsg, platform, compiled=True)
    for lp in (a, b):
        lp.reset(platform.neutral_lengths_m)
    rng = np.random.default_rng(2)
    ra, ua, la = (np.zeros((5000, 6)) for _ in range(3))
    rb, ub, lb = (np.zeros((5000, 6)) for _ in range(3))
    j = 0
    while j < 4990:
        n = int(rng.integers(1, 10))
        target = platform.neutral_lengths_m + rng.uniform(-0.005, 0.005, 6)
        a.run_periods(target, n, ra, ua, la, j)
        b.run_periods(target, n, rb, ub, lb, j)
        j += n
    assert np.allclose(ra, rb, rtol=0, atol=1e-12)
    assert np.allclose(ua, ub, rtol=0, atol=1e-9)
    assert np.allclose(la, lb, rtol=0, atol=1e-12)


def test_saturated_voltages_never_exceed_the_limit_by_even_one_ulp(dsg, platform):
    """u * (vmax / peak) lands above vmax in ~6 % of cases by rounding: both paths must clamp exactly."""
    rng = np.random.default_rng(3)
    for compiled in (True, False):
        loop = ControlLoop(dsg, platform, compiled=compiled)
        loop.reset(platform.neutral_lengths_m)
        worst = 0.0
        for k in range(400):
            target = platform.neutral_lengths_m + rng.uniform(-0.05, 0.05, 6)
            y = platform.neutral_lengths_m + rng.uniform(-0.05, 0.05, 6)
            u = loop.step(target, y)
            worst = max(worst, float(np.max(np.abs(u))))
        assert worst == 12.0, (compiled, worst)   # saturated, and never above
