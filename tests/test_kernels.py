"""The compiled hot path equals the readable numpy implementation (the specification)."""

import numpy as np
import pytest

from motioncue.loop import ControlLoop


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
