"""The one in-process chain (flight/chain.py) runs the controller's safety policy (issue 24).

The policy is the controller stage's own (control/safety.py), stepped in lockstep on the
loop's simulated plant. These tests break the simulated sensor mid-flight and check the
chain reacts as the service does: the bad measurements are ignored, the loop holds on its
prediction, and after ``measurement_timeout_s`` it commands 0 V, flagged as lost.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from motioncue.control.loop import periods_through
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.flight.chain import FUSED_TIME_KEY, CueChain

DT = 1 / 120
G = 9.80665


def _samples(n, k0=0, surge=0.5):
    """Steady 1 g with a gentle surge: a target the clamp lets through, no JSBSim needed."""
    return [SimpleNamespace(t_s=(k0 + i) * DT, f_pilot_body_mps2=np.array([surge, 0.0, -G]),
                            omega_body_rad_s=np.zeros(3), on_ground=False) for i in range(n)]


def _chain(dsg, platform, fused):
    return CueChain(make_washout(load_washout_config(), DT), dsg, platform, 400, 4000, fused=fused)


def _feed(chain, samples):
    for i, s in enumerate(samples):
        chain.keep(i, s)
    chain.run(len(samples))


def _break_sensor(chain):
    """The simulated sensor reads NaN from now on (its own matrix: the observer's is untouched)."""
    p = chain.loop.plant
    p.H = np.full_like(p.H, np.nan)


def test_a_failed_sensor_is_ignored_then_the_chain_commands_0_v(dsg, platform):
    ch = _chain(dsg, platform, fused=False)
    _feed(ch, _samples(120))                         # 1 s engaged on the targets
    assert ch.policy.following and not ch.log.lost[:ch.j].any()
    j_fault = ch.j
    u_before = ch.log.u[j_fault - 1].copy()
    assert np.abs(u_before).max() > 0.1               # holding the platform up: voltages, not 0 V
    _break_sensor(ch)
    _feed(ch, _samples(120, 120))                     # 1 s more with the sensor broken
    u, lost = ch.log.u[:ch.j], ch.log.lost[:ch.j]
    timeout = ch.policy.cfg.measurement_timeout_s
    n_to = int(round(timeout / ch.T))
    assert np.all(np.isfinite(u))                     # no NaN ever reaches a voltage
    assert not lost[:j_fault + n_to - 1].any()        # within the timeout: the loop runs on its prediction
    assert lost[j_fault + n_to + 1:].all()            # after it: 0 V, flagged, every period
    np.testing.assert_array_equal(u[j_fault + n_to + 1:], 0.0)
    assert ch.policy.bad_measurements >= 120
    assert any("non-finite" in e for e in ch.events) and any("0 V" in e for e in ch.events)


def test_when_the_sensor_returns_the_loop_restarts_from_the_measured_legs(dsg, platform):
    ch = _chain(dsg, platform, fused=False)
    _feed(ch, _samples(120))
    p = ch.loop.plant
    H = p.H
    _break_sensor(ch)
    _feed(ch, _samples(48, 120))                      # 0.4 s: 0.15 s of it at 0 V
    j_back = ch.j
    assert ch.log.lost[j_back - 100:j_back].all()
    p.H = H
    p.reset = lambda *a: pytest.fail("the loop's restart must not move the simulated platform")
    _feed(ch, _samples(120, 168))
    lost = ch.log.lost[:ch.j]
    assert not lost[j_back + 1:].any() and ch.policy.runs == 2      # one restart
    assert any("lost" in e for e in ch.events)
    assert np.all(np.isfinite(ch.log.u[:ch.j])) and np.abs(ch.log.u[ch.j - 1]).max() > 0.1


def test_a_fault_in_a_compiled_stretch_hands_every_period_to_the_policy(dsg, platform):
    ch = _chain(dsg, platform, fused=True)
    _feed(ch, _samples(120))
    assert ch.times[FUSED_TIME_KEY] > 0 and ch.compiled_ok      # the compiled stretch ran
    _break_sensor(ch)
    _feed(ch, _samples(120, 120))                     # this chunk runs compiled: its check finds the fault
    assert not ch.compiled_ok
    # the first FDM period of the chunk already reads the broken sensor: it is named
    assert any("non-finite at t = 1.000 s in a compiled stretch" in e for e in ch.events), ch.events
    t_policy = ch.times["controller+plant"]
    _feed(ch, _samples(60, 240))                      # from here every period goes through the policy
    assert ch.times["controller+plant"] > t_policy
    assert ch.log.lost[ch.j - 100:ch.j].all()         # which, seeing the fault, commands 0 V


def test_the_chain_follows_the_schedule_of_the_controller_stage(dsg, platform):
    """Control periods per FDM period: periods_through, the controller stage's lockstep schedule."""
    ch = _chain(dsg, platform, fused=False)
    _feed(ch, _samples(25))
    assert ch.j == periods_through(24 * DT, DT, ch.T) == 208
    assert periods_through(np.array([0.0, DT]), DT, 1e-3).tolist() == [8, 17]


@pytest.mark.parametrize("fused", [False, True])
def test_a_stale_target_fades_the_platform_to_neutral(dsg, platform, fused):
    """A source that stalls (a sample 0.5 s after the last) leaves the policy without a fresh
    target for longer than stale_timeout_s: it fades, as the service does, instead of holding."""
    ch = _chain(dsg, platform, fused=fused)
    _feed(ch, _samples(120, surge=3.0))
    late = _samples(1, 180, surge=3.0)                # 0.5 s after the last sample
    _feed(ch, late)
    assert ch.policy.mode.name in ("FADING", "READY")


@pytest.mark.parametrize("fused", [True, False])
def test_the_cue_may_run_ahead_of_the_control_periods_with_the_same_numbers(dsg, platform, fused):
    """cue() of rows the control has not reached (what fly's source thread does beside the chain's
    thread) leaves every log as run() row by row gives it; control() of rows not yet cued is refused."""
    a, b = _chain(dsg, platform, fused), _chain(dsg, platform, fused)
    samples = _samples(90, surge=1.5)
    for ch in (a, b):
        for i, s in enumerate(samples):
            ch.keep(i, s)
    a.run(30)
    a.run(60)
    b.cue(60)                              # two chunks cued before the first one's control
    b.control(30)
    b.cue(30)
    with pytest.raises(ValueError, match=r"control of rows 30\.\.119, but only rows up to 89 are cued"):
        b.control(90)
    b.control(60)
    assert (a.k, a.j, a.kc) == (b.k, b.j, b.kc) == (90, a.j, 90) and a.j > 700
    for name, col in a.log.cols.items():
        np.testing.assert_array_equal(col[:90], b.log.cols[name][:90], err_msg=name)
    np.testing.assert_array_equal(a.log.u[:a.j], b.log.u[:b.j])
    assert a.limits == b.limits and len(a.limits) == 90
