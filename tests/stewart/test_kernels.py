"""The compiled hot path equals the readable numpy implementation (the specification)."""

import numpy as np


def test_compiled_clamp_equals_numpy_clamp(platform):
    from _support.reference import make_clamp

    a, b = make_clamp(platform, 1 / 120, compiled=False), make_clamp(platform, 1 / 120, compiled=True)
    a.reset()
    b.reset()
    rng = np.random.default_rng(4)
    for k in range(1500):
        req = rng.normal(0, 1, 6) * [0.02, 0.02, 0.1, 0.2, 0.2, 0.2] * (3.0 if k % 7 == 0 else 1.0)
        if k % 97 == 0:
            req[2] = np.nan
        ra, rb = a.step(req), b.step(req)
        assert ra.limits == rb.limits
        assert np.array_equal(ra.pose_offset, rb.pose_offset) and np.array_equal(ra.lengths_m, rb.lengths_m)
