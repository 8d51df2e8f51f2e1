"""Late leg measurements in real time: a measurement that answers an older command than the last
one corrects the observer through the prediction made for its own period (ControlLoop.step's
``age``). Judged against the same raise with every measurement on time (an independent run of
the same physics), and against the naive use of a late measurement as if it were new, which is
what made the full-size platform's voltages jump by up to 190 V in real time."""

import numpy as np
import pytest

from motioncue.control.loop import ControlLoop
from motioncue.control.safety import SafetyPolicy
from motioncue.rig import load_rig

N = 1500          # 1.5 s of the raise from parked: the legs at their fastest


@pytest.fixture(scope="module")
def full_size():
    return load_rig(platform="full-size")


def _raise(rig, p_late: float, aware: bool, seed: int = 1) -> np.ndarray:
    """Voltages of the raise when a fraction ``p_late`` of measurements arrive 1-6 periods late."""
    d, pl = rig.design, rig.platform
    lp = ControlLoop(d, pl, physical=rig.plant_physics)
    lp.reset(pl.parked_lengths_m)
    pol = SafetyPolicy(lp, lockstep=False)
    rng = np.random.default_rng(seed)
    hist = [lp.measured_lengths_m.copy()]
    out = []
    for k in range(N):
        a = int(rng.integers(1, 7)) if rng.random() < p_late else 0
        a = min(a, len(hist) - 1)
        dec = pol.step(k * lp.T, measured=True, legs_now_m=hist[-1 - a].copy(),
                       alive={"fdm", "washout", "kinematics"}, measurement_age=a if aware else 0)
        hist.append(lp.measured_lengths_m.copy())
        out.append(dec.u_v.copy())
    return np.array(out)


def test_late_measurements_leave_the_raise_as_it_is_on_time(full_size):
    on_time = _raise(full_size, 0.0, True)
    late = _raise(full_size, 0.3, True)
    vmax = full_size.design.config.voltage_limit_v
    assert np.abs(on_time).max() < 0.95 * vmax                      # the reference run does not saturate
    # within 2 % of the voltage limit of the on-time raise, period by period
    assert np.max(np.abs(late - on_time)) < 0.02 * vmax, np.max(np.abs(late - on_time))
    steps = np.abs(np.diff(late, axis=0)).max(axis=1)
    assert steps.max() < 1.5 * np.abs(np.diff(on_time, axis=0)).max()


def test_late_measurements_taken_as_new_make_the_voltages_jump(full_size):
    """The oracle's other side: the same late measurements used as if they answered the last command."""
    naive = _raise(full_size, 0.3, False)
    on_time = _raise(full_size, 0.0, True)
    assert np.abs(np.diff(naive, axis=0)).max() > 5 * np.abs(np.diff(on_time, axis=0)).max()


def test_a_measurement_older_than_the_limit_corrects_nothing(full_size):
    d, pl = full_size.design, full_size.platform
    a = ControlLoop(d, pl, physical=full_size.plant_physics, simulate_plant=False)
    b = ControlLoop(d, pl, physical=full_size.plant_physics, simulate_plant=False)
    for lp in (a, b):
        lp.reset(pl.neutral_lengths_m)
    for k in range(40):
        a.step(pl.neutral_lengths_m, pl.neutral_lengths_m, age=0)
        b.step(pl.neutral_lengths_m, pl.neutral_lengths_m, age=0)
    ua = a.step(pl.neutral_lengths_m, pl.neutral_lengths_m + 0.01, age=ControlLoop.MAX_MEASUREMENT_AGE + 1).copy()
    ub = b.step(pl.neutral_lengths_m, None, age=None).copy()
    np.testing.assert_array_equal(ua, ub)


def _raise_delayed(rig, delay: int, n: int = N) -> np.ndarray:
    """Voltages of the raise when every measurement arrives ``delay`` periods late (a plant that fell behind)."""
    d, pl = rig.design, rig.platform
    lp = ControlLoop(d, pl, physical=rig.plant_physics)
    lp.reset(pl.parked_lengths_m)
    pol = SafetyPolicy(lp, lockstep=False)
    hist = [lp.measured_lengths_m.copy()]
    out = []
    for k in range(n):
        a = min(delay, len(hist) - 1)
        dec = pol.step(k * lp.T, measured=True, legs_now_m=hist[-1 - a].copy(),
                       alive={"fdm", "washout", "kinematics"}, measurement_age=a)
        hist.append(lp.measured_lengths_m.copy())
        out.append(dec.u_v.copy())
    return np.array(out)


@pytest.mark.parametrize("delay", [4, 12, ControlLoop.MAX_MEASUREMENT_AGE])
def test_a_steady_delay_leaves_the_raise_stable_and_as_it_is_on_time(full_size, delay):
    """Found in real time under load: the plant stage fell 20-30 periods behind and the loop went bang-bang
    at +-320 V (each late innovation was taken against a prior that did not know the corrections made since,
    so a steady delay of d counted every error d times). Judged by the on-time raise (the same physics)."""
    on_time = _raise(full_size, 0.0, True)
    late = _raise_delayed(full_size, delay)
    vmax = full_size.design.config.voltage_limit_v
    assert np.abs(late).max() < 0.95 * vmax
    assert np.max(np.abs(late - on_time)) < 0.05 * vmax, np.max(np.abs(late - on_time))
    assert np.abs(np.diff(late, axis=0)).max() < 1.5 * np.abs(np.diff(on_time, axis=0)).max()
