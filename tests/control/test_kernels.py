"""The compiled hot path equals the readable numpy implementation (the specification)."""

import dataclasses

import numpy as np
import pytest

from motioncue.control import _kernels as K
from motioncue.control.loop import ControlLoop, make_shaper
from _support.reference import make_loop
from _support.reference import shaper_step as reference_shaper_step


@pytest.mark.parametrize("kw", [{}, {"shaping": False, "use_observer": False}, {"sensor_noise_m": 1e-4}])
def test_compiled_loop_equals_numpy_loop(dsg, platform, kw):
    a = make_loop(dsg, platform, compiled=False, **kw)
    b = ControlLoop(dsg, platform, **kw)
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
    a = make_loop(dsg, platform, compiled=False)
    b = ControlLoop(dsg, platform)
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
        loop = make_loop(dsg, platform, compiled=compiled)
        loop.reset(platform.neutral_lengths_m)
        worst = 0.0
        for k in range(400):
            target = platform.neutral_lengths_m + rng.uniform(-0.05, 0.05, 6)
            y = platform.neutral_lengths_m + rng.uniform(-0.05, 0.05, 6)
            u = loop.step(target, y)
            worst = max(worst, float(np.max(np.abs(u))))
        assert worst == 12.0, (compiled, worst)   # saturated, and never above


@pytest.mark.parametrize("hold_guard", ["references", "targets"])
def test_compiled_shaper_equals_numpy_shaper_with_interpolation_and_guard(dsg, platform, hold_guard):
    """Targets at 120 Hz (interpolation on), moving fast and often outside the safe set (guard and projection on)."""
    a = make_shaper(platform, dsg.T, platform.neutral_lengths_m, hold_guard=hold_guard)
    cfg = dsg.config.model_copy(update={"reference_shaping": dsg.config.reference_shaping.model_copy(
        update={"hold_guard": hold_guard})})
    loop = ControlLoop(dataclasses.replace(dsg, config=cfg), platform)
    b = loop.shaper
    for sh in (a, b):
        sh.reset(np.zeros(6))
    rng = np.random.default_rng(11)
    j = 0
    worst = 0.0
    for i in range(1, 1500):
        if i % 90 == 0:
            base = rng.uniform(-0.3, 0.3, 6) * rng.choice([0.05, 1.0])
        elif i == 1:
            base = np.zeros(6)
        tgt = base + 0.02 * np.sin(0.05 * i + np.arange(6))
        n = int(round((i + 1) / 120 / dsg.T)) - j
        for _ in range(n):
            ra = reference_shaper_step(a, tgt)       # the numpy specification
            K.shaper_step(*loop._sh_state, tgt, *loop._sh_args)
            for x, y in ((ra, b.r), (a.rd, b.rd), (a.rdd, b.rdd), (a.w, b.w)):
                worst = max(worst, float(np.max(np.abs(x - y))))
        j += n
    assert np.array_equal(a.istate, b.istate)
    assert worst < 1e-12
