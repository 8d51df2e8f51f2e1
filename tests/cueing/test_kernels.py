"""The compiled hot path equals the readable numpy implementation (the specification)."""

import numpy as np



def test_compiled_washout_equals_numpy_washout():
    from motioncue.config import config_dir
    from motioncue.cueing.washout import load_washout_config
    from motioncue.cueing.washout.classical import ClassicalWashout
    from _support.reference import ReferenceWashout

    rng = np.random.default_rng(9)
    for name in ("classical.yaml", "transport.yaml"):
        cfg = load_washout_config(config_dir() / "washout" / name)
        a, b = ReferenceWashout(cfg, 1 / 120), ClassicalWashout(cfg, 1 / 120)
        for k in range(3000):
            f = np.array([2.0 * np.sin(k / 50), rng.normal(0, 0.5), -9.8 + rng.normal(0, 1)])
            w = rng.normal(0, 0.2, 3)
            if k % 700 == 5:
                f[1] = np.nan
            pa, pb = a.step(f, w).copy(), b.step(f, w).copy()
            assert np.allclose(pa, pb, rtol=0, atol=1e-12), (name, k)
        assert a.nonfinite_inputs == b.nonfinite_inputs > 0
