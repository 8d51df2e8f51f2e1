"""The command-stream figures of issue 18 (control.smoothness) against closed forms, and the flight's values."""

import numpy as np
import pytest

from motioncue.control.smoothness import line_amplitude_v, voltage_step_p99_v

T = 1e-3


def test_line_amplitude_of_a_sine_on_top_of_large_slow_motion():
    t = np.arange(20000) * T
    slow = 5.0 * np.sin(2 * np.pi * 0.3 * t)[:, None] * np.ones(6)
    u = slow.copy()
    u[:, 2] += 0.3 * np.sin(2 * np.pi * 120.0 * t + 0.7)
    assert line_amplitude_v(u, t, 120.0) == pytest.approx(0.3, rel=1e-3)
    assert line_amplitude_v(slow, t, 120.0) < 1e-4          # 5 V of motion does not leak into the line


def test_line_amplitude_of_the_issue_square_wave_is_its_fundamental():
    """+-3.6 V switched at 120 Hz (the old shaper's buzz): the fundamental of a square wave is 4/pi of it."""
    t = np.arange(24000) * T / 12.0           # sampled finely enough to be a square wave
    sq = 3.6 * np.sign(np.sin(2 * np.pi * 120.0 * t + 0.1))
    u = np.column_stack([sq] + [np.zeros_like(t)] * 5)
    assert line_amplitude_v(u, t, 120.0) == pytest.approx(4 / np.pi * 3.6, rel=2e-3)


def test_line_amplitude_with_gaps_in_the_timestamps():
    rng = np.random.default_rng(0)
    t = np.sort(rng.choice(np.arange(30000) * T, 25000, replace=False))
    u = np.zeros((len(t), 6))
    u[:, 0] = 0.2 * np.cos(2 * np.pi * 120.0 * t)
    assert line_amplitude_v(u, t, 120.0) == pytest.approx(0.2, rel=2e-3)


def test_voltage_step_p99():
    # a ramp of 0.05 V per period on one leg, one 7 V jump: the p99 is the ramp's step
    u = np.zeros((1000, 6))
    u[:, 3] = 0.05 * np.arange(1000)
    u[500:, 1] = 7.0
    assert voltage_step_p99_v(u) == pytest.approx(0.05)
    # 2 % of the periods step by 1 V: the p99 sees them
    u = np.zeros((1000, 6))
    u[::50, 0] = 1.0
    assert voltage_step_p99_v(u) == pytest.approx(1.0)
    # a gap (missed periods) is not a step
    t = np.arange(1000) * T
    t[600:] += 0.5
    u = np.zeros((1000, 6))
    u[600:] = 3.0
    assert voltage_step_p99_v(u, t, T) == 0.0
    assert voltage_step_p99_v(np.zeros((1, 6))) == 0.0


def test_in_process_flight_meets_the_issue_18_targets(dsg, platform):
    """In-process, the default scenario's first 30 s: p99 step <= 0.2 V, no 120 Hz line above 0.1 V."""
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import command_smoothness, fly

    res = fly(resolve_scenario(None), make_washout(load_washout_config(None), 1 / 120), dsg, platform,
              max_duration_s=30.0)
    m = command_smoothness(res)
    assert m["voltage_step_p99_v"] <= 0.2
    assert m["fdm_rate_line_v"] <= 0.1
    # and the references are jerk-limited: the acceleration voltage changes by at most 2 budget / N per period
    N = int(round(dsg.config.reference_shaping.jerk_time_s / dsg.T))
    rdd = np.diff(res.r_ctrl, 2, axis=0) / dsg.T ** 2
    dV = np.abs(np.diff(rdd, axis=0) @ platform.accel_voltage_map.T).max()
    assert dV <= 2 * platform.accel_voltage_v / N * (1 + 1e-6) + 1e-6
