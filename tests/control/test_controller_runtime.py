import numpy as np
import pytest

from motioncue.config import validate
from motioncue.control.controller import ControllerConfig, TrackingController, design
from motioncue.control.loop import ControlLoop
from motioncue.control.observer import KalmanObserver
from motioncue.control.plant import SimulatedPlant


def _cfg(**kw):
    base = {"poles_per_output_rad_s": [-4.0, -6.0, -8.0]}
    base.update(kw)
    return validate(ControllerConfig, base, "test", "controller")


def _step_run(model, method, step_m=0.020, seconds=8.0):
    d = design(model, _cfg(anti_windup={"method": method}))
    plant = SimulatedPlant(d.Phi, d.Gam, d.model.H, d.model.E, np.zeros(6))
    ctrl = TrackingController(d)
    r = np.zeros(6)
    r[2] = step_m
    peak_u, w = 0.0, []
    for _ in range(int(seconds / d.T)):
        u = ctrl.step(r, plant.x)
        peak_u = max(peak_u, np.max(np.abs(u)))
        plant.step(u)
        w.append(plant.leg_lengths_m.copy())
        if not np.all(np.isfinite(plant.x)) or np.max(np.abs(plant.x)) > 1e3:
            return peak_u, np.array(w), False
    return peak_u, np.array(w), True


def test_saturated_step_diverges_without_antiwindup_and_converges_with_it(model):
    pu, w, ok = _step_run(model, "none")
    assert pu <= 12.0
    assert (not ok) or np.max(np.abs(w[-1] - np.eye(6)[2] * 0.02)) > 5e-3  # diverged or wound up far off
    pu, w, ok = _step_run(model, "direction_backcalc")
    assert ok and pu <= 12.0
    assert np.max(np.abs(w[-1] - np.eye(6)[2] * 0.02)) < 1e-5
    overshoot = (np.max(w[:, 2]) - 0.02) / 0.02
    assert overshoot < 0.10


def test_voltage_never_exceeds_limit_any_method(model):
    for m in ("none", "clamp", "backcalc", "direction_backcalc"):
        pu, _, _ = _step_run(model, m, step_m=0.05, seconds=2.0)
        assert pu <= 12.0


def test_observer_leg_rate_beats_finite_differences_5x(model):
    noise = 1e-4
    d = design(model, _cfg(observer={"measurement_noise_m": noise, "process_noise_accel_mps2": 0.01}))
    plant = SimulatedPlant(d.Phi, d.Gam, d.model.H, d.model.E, np.zeros(6), sensor_noise_m=noise, seed=4)
    obs = KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, noise, 0.01)
    obs.reset(np.zeros(12))
    ctrl = TrackingController(d)
    P = d.model.E[:, 1::2]
    u = np.zeros(6)
    y_prev = plant.measure().copy()
    err_kf, err_fd = [], []
    t = 0.0
    for k in range(6000):
        t = k * d.T
        r = 0.01 * np.sin(2 * np.pi * 0.3 * t + np.arange(6))
        y = plant.measure().copy()
        xh = obs.step(y, u)
        u = ctrl.step(r, xh).copy()
        if k > 1000:
            true_rate = P @ plant.x[0::2]
            err_kf.append(P @ xh[0::2] - true_rate)
            err_fd.append((y - y_prev) / d.T - true_rate)
        y_prev = y
        plant.step(u)
    rms_kf = np.sqrt(np.mean(np.square(err_kf)))
    rms_fd = np.sqrt(np.mean(np.square(err_fd)))
    assert rms_fd / rms_kf > 5.0


@pytest.mark.parametrize("profile", ["paper", "full-size"])
def test_steady_state_gain_is_where_filterpys_own_recursion_converges(profile):
    """Oracle: filterpy's predict/update iterated from P = 1e-2 I until the gain stops changing."""
    from filterpy.kalman import KalmanFilter

    from motioncue.rig import load_rig

    d = load_rig(platform=profile).design
    c = d.config.observer
    obs = KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, c.measurement_noise_m, c.process_noise_accel_mps2)
    kf = KalmanFilter(dim_x=12, dim_z=6, dim_u=6)
    kf.F, kf.B, kf.H = d.Phi, d.Gam, d.model.H
    kf.R = np.eye(6) * c.measurement_noise_m ** 2
    Bw = np.zeros((12, 6))
    Bw[0::2] = np.eye(6)                      # an unknown acceleration on every leg (rate rows: even)
    from motioncue.lti import zoh

    Gw = zoh(d.model.A, Bw, d.T)[1]
    kf.Q = Gw @ Gw.T * c.process_noise_accel_mps2 ** 2
    kf.P = np.eye(12) * 1e-2
    K_prev = np.zeros((12, 6))
    for _ in range(100_000):
        kf.predict()
        kf.update(np.zeros(6))
        if np.max(np.abs(kf.K - K_prev)) <= 1e-13 * np.max(np.abs(kf.K)):
            break
        K_prev = kf.K.copy()
    scale = np.max(np.abs(kf.K))
    assert np.max(np.abs(obs.L - kf.K)) <= 1e-6 * scale
    assert np.max(np.abs(obs.P_ss - kf.P)) <= 1e-6 * np.max(np.abs(kf.P))
    assert np.all(np.abs(np.linalg.eigvals(d.Phi - obs.L @ d.model.H @ d.Phi)) < 1.0)   # a stable error loop


def test_filterpy_mode_matches_steady_state_after_convergence(model):
    d = design(model, _cfg())
    a = KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, 1e-4, 0.01, mode="steady_state")
    b = KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, 1e-4, 0.01, mode="filterpy")
    a.reset(np.zeros(12))
    b.reset(np.zeros(12))
    rng = np.random.default_rng(0)
    for _ in range(300):
        y, u = rng.normal(0, 1e-3, 6), rng.normal(0, 1, 6)
        xa, xb = a.step(y, u).copy(), b.step(y, u).copy()
    assert np.allclose(xa, xb, rtol=1e-6, atol=1e-9)


def test_loop_with_observer_and_noise_tracks_a_held_target(dsg, platform):
    loop = ControlLoop(dsg, platform, sensor_noise_m=5e-5)
    loop.reset(platform.neutral_lengths_m)
    target = platform.neutral_lengths_m + np.array([0.004, -0.003, 0.002, 0.0, 0.001, -0.002])
    for _ in range(15000):
        u = loop.step(target)
        assert np.max(np.abs(u)) <= 12.0
    assert np.max(np.abs(loop.plant.leg_lengths_m - target)) < 2e-4


def test_an_observer_without_a_steady_state_gain_is_a_design_error_naming_its_noise(model):
    from motioncue.errors import DesignError

    d = design(model, _cfg())
    with pytest.raises(DesignError, match=r"observer: no steady-state Kalman gain for measurement_noise_m = 0\.0"):
        KalmanObserver(d.Phi, d.Gam, d.model.H, d.model.A, d.T, 0.0, 0.01)
