"""The washout stage's pairing of aircraft/forecast with aircraft/state (service/stages/washout.py): a solve's
state waits for its forecast, which may arrive before or after it; it never waits without a forecasting fdm
stage (outside lockstep), and a forecast that never comes lets the state go, counted."""

import numpy as np

from motioncue.service import wire
from motioncue.service.stages.washout import _PoseTargets


class _Washout:
    """Records what the stage hands it; looks ahead every 3 samples (the full-size MPC's solve)."""

    def __init__(self, every=3):
        self.every = every
        self.calls = []

    def lookahead_spec(self):
        return (2.1, self.every) if self.every else None

    def take_forecast(self, fc):
        self.calls.append(("forecast", float(fc[0, 0])))

    def step(self, f, w):
        self.calls.append(("step", float(f[0])))
        return np.zeros(6)

    def reset(self):
        pass


class _Pub:
    def __init__(self):
        self.seqs = []

    def put(self, buf):
        self.seqs.append(wire.decode(buf)[0].seq)


def _state(seq):
    h = wire.Header(wire.MsgType.AIRCRAFT_STATE, seq, (seq - 1) / 120.0, 0.0)
    s = wire.AircraftState(np.array([float(seq), 0.0, -9.8]), np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 0.0, False)
    return h, s


def _forecast(seq):
    return wire.Header(wire.MsgType.AIRCRAFT_FORECAST, seq, 0.0, 0.0), wire.AircraftForecast(np.full((3, 6), seq + 0.5))


def _targets(wo, lockstep=False):
    pub = _Pub()
    return _PoseTargets("washout", wo, None, pub, 1 / 120.0, lockstep=lockstep), pub


def test_a_forecast_before_or_after_its_state_reaches_the_washout_before_that_states_step():
    wo = _Washout()
    pt, pub = _targets(wo)
    pt.on_forecast(*_forecast(1))                 # before its state (the usual order)
    pt(*_state(1), None)
    pt(*_state(2), None)
    pt(*_state(3), None)
    pt(*_state(4), None)                          # a solve's state, its forecast not yet here: it waits
    assert pub.seqs == [1, 2, 3] and wo.calls[-1] == ("step", 3.0)
    pt.on_forecast(*_forecast(4))                 # ... and goes with it
    assert pub.seqs == [1, 2, 3, 4]
    assert wo.calls == [("forecast", 1.5), ("step", 1.0), ("step", 2.0), ("step", 3.0), ("forecast", 4.5),
                        ("step", 4.0)]
    assert pt.late == 0


def test_a_forecast_that_never_comes_lets_its_state_go_at_the_next_state_or_the_timeout():
    wo = _Washout()
    pt, pub = _targets(wo)
    pt.on_forecast(*_forecast(1))
    for seq in (1, 2, 3, 4):                      # 4 waits ...
        pt(*_state(seq), None)
    pt(*_state(5), None)                          # ... until the next state: without its forecast
    assert pub.seqs == [1, 2, 3, 4, 5] and pt.late == 1
    pt(*_state(6), None)
    pt(*_state(7), None)                          # waits again
    pt.flush(max_wait_s=10.0)                     # the main loop: not yet 10 s
    assert pub.seqs[-1] == 6
    pt.flush(max_wait_s=0.0)
    assert pub.seqs[-1] == 7 and pt.late == 2
    assert ("forecast", 4.5) not in wo.calls


def test_without_a_forecasting_fdm_stage_no_state_waits():
    wo = _Washout()
    pt, pub = _targets(wo)
    for seq in range(1, 8):
        pt(*_state(seq), None)
    assert pub.seqs == list(range(1, 8)) and pt.late == 0
    plain = _Washout(every=None)                  # a washout that does not look ahead, even in lockstep
    pt, pub = _targets(plain, lockstep=True)
    for seq in range(1, 8):
        pt(*_state(seq), None)
    assert pub.seqs == list(range(1, 8))


def test_in_lockstep_the_first_solve_waits_for_its_forecast_too():
    wo = _Washout()
    pt, pub = _targets(wo, lockstep=True)
    pt(*_state(1), None)                          # no forecast seen yet, but lockstep: deterministic pairing
    assert pub.seqs == []
    pt.on_forecast(*_forecast(1))
    assert pub.seqs == [1] and wo.calls == [("forecast", 1.5), ("step", 1.0)]
