"""The control loop on a physics-built model: operating-point input, back-EMF budget, the nonlinear plant; compiled == numpy, fused == stepwise, and the controller designed on the linear
model runs the nonlinear plant as it runs the linear one."""

import numpy as np
import pytest

from _support.reference import _saturate_about as reference_saturate_about
from motioncue.control._kernels import _saturate_about
from motioncue.control.loop import ControlLoop
from motioncue.control.plant import NonlinearPlant, SimulatedPlant
from motioncue.rig import load_rig
from _support.reference import make_loop


@pytest.fixture(scope="module")
def fs():
    return load_rig(platform="full-size")


def test_full_size_loop_uses_the_nonlinear_plant(fs):
    lp = fs.control_loop()
    assert isinstance(lp.plant, NonlinearPlant) and lp.ctrl.u0 is not None
    lin = ControlLoop(fs.design, fs.platform)
    assert isinstance(lin.plant, SimulatedPlant)
    # the linear plant of a model with an operating-point input: x+ = Phi x + Gam (u - u0)
    assert np.allclose(lin.plant.offset, -lin.plant.Gam @ fs.design.model.u0_v, rtol=0, atol=1e-15)
    # the shaper bounds acceleration and back-EMF together within the acceleration budget
    pl = fs.platform
    assert pl.speed_voltage_v > 0
    assert lp.shaper.S is not None and lp.shaper.vbudget == pytest.approx(pl.cfg.accel_voltage_fraction * 320.0)


@pytest.mark.parametrize("kw", [{}, {"shaping": False, "use_observer": False}, {"sensor_noise_m": 1e-5}])
def test_compiled_loop_equals_numpy_loop_on_the_nonlinear_plant(fs, kw):
    pl = fs.platform
    a = make_loop(fs.design, fs.platform, physical=fs.plant_physics, compiled=False, **kw)
    b = make_loop(fs.design, fs.platform, physical=fs.plant_physics, compiled=True, **kw)
    for lp in (a, b):
        lp.reset(pl.neutral_lengths_m)
    rng = np.random.default_rng(5)
    target = pl.neutral_lengths_m.copy()
    for k in range(3000):
        if k % 300 == 0:
            target = pl.neutral_lengths_m + rng.uniform(-0.01, 0.01, 6) * (k > 0)
        ua = a.step(target).copy()
        ub = b.step(target).copy()
        assert np.allclose(ua, ub, rtol=0, atol=1e-7), k
    assert np.allclose(a.plant.s, b.plant.s, rtol=0, atol=1e-10)
    assert np.allclose(a.r, b.r, rtol=0, atol=1e-12)


def test_fused_periods_equal_single_steps_on_the_nonlinear_plant(fs):
    pl = fs.platform
    a = make_loop(fs.design, fs.platform, physical=fs.plant_physics, compiled=False)
    b = make_loop(fs.design, fs.platform, physical=fs.plant_physics, compiled=True)
    for lp in (a, b):
        lp.reset(pl.neutral_lengths_m)
    rng = np.random.default_rng(2)
    ra, ua, la = (np.zeros((3000, 6)) for _ in range(3))
    rb, ub, lb = (np.zeros((3000, 6)) for _ in range(3))
    j = 0
    while j < 2990:
        n = int(rng.integers(1, 10))
        target = pl.neutral_lengths_m + rng.uniform(-0.01, 0.01, 6)
        a.run_periods(target, n, ra, ua, la, j)
        b.run_periods(target, n, rb, ub, lb, j)
        j += n
    assert b.fusable and not a.fusable
    assert np.allclose(ra, rb, rtol=0, atol=1e-12)
    assert np.allclose(ua, ub, rtol=0, atol=1e-7)
    assert np.allclose(la, lb, rtol=0, atol=1e-12)


def test_at_rest_the_loop_holds_the_weight_with_the_operating_point_voltage(fs):
    pl = fs.platform
    lp = fs.control_loop()
    lp.reset(pl.neutral_lengths_m)
    for _ in range(500):
        u = lp.step(pl.neutral_lengths_m)
    assert np.allclose(u, fs.design.model.u0_v, rtol=1e-3)
    assert np.max(np.abs(lp.plant.leg_lengths_m - pl.neutral_lengths_m)) < 1e-6


@pytest.mark.parametrize("leg", [0, 3])
def test_designed_on_the_linear_model_the_nonlinear_plant_tracks_like_the_linear_one(fs, leg):
    """The paper's robustness claim, for real: a 2 mm step on one leg, same loop, both plants, 1.5 s."""
    pl = fs.platform
    nl = fs.control_loop(use_observer=False, shaping=False)
    li = ControlLoop(fs.design, pl, use_observer=False, shaping=False)
    target = pl.neutral_lengths_m.copy()
    target[leg] += 0.002
    Ln, Ll = np.zeros((1500, 6)), np.zeros((1500, 6))
    for lp in (nl, li):
        lp.reset(pl.neutral_lengths_m)
    for k in range(1500):
        nl.step(target)
        li.step(target)
        Ln[k], Ll[k] = nl.plant.leg_lengths_m, li.plant.leg_lengths_m
    dev_l = Ll - pl.neutral_lengths_m
    assert abs(dev_l[-1, leg] - 0.002) < 1e-5                 # tracked (integral action)
    assert np.max(np.abs(Ln - Ll)) <= 0.01 * 0.002           # within 1 % of the step, every leg, all along


@pytest.mark.parametrize("saturate", [_saturate_about, reference_saturate_about], ids=["kernel", "numpy"])
def test_saturation_about_the_operating_point_keeps_the_direction(saturate):
    u0 = np.array([70.0, 70.0, 70.0, 70.0, 70.0, 70.0])
    du = np.array([400.0, -100.0, 50.0, 0.0, -500.0, 10.0])
    out = np.zeros(6)
    assert saturate(out, du, u0, 320.0, True)
    f = (out - u0) / np.where(du != 0, du, 1)
    assert np.allclose(f[du != 0], f[0]) and np.max(np.abs(out)) <= 320.0
    assert max(out[0], -out[4]) == pytest.approx(320.0)      # the binding leg is at the limit
    assert not saturate(out, du * 0.1, u0, 320.0, True) and np.allclose(out, u0 + du * 0.1)
