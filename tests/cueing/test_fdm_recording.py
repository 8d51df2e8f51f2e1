"""RecordedFlight: a scenario flown once by JSBSim and replayed must be the live flight, bit for bit.

Oracle: the live JSBSim run itself (a second, independent FlightDynamics), sample by sample and
through the whole chain.
"""

import numpy as np

from motioncue.cueing.fdm import FlightDynamics, RecordedFlight
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.flight.inprocess import fly

FIELDS = ("f_pilot_body_mps2", "omega_body_rad_s", "omega_dot_body_rad_s2", "euler_rad")


def _live(scenario, n, effect_inputs=False):
    f = FlightDynamics(scenario, effect_inputs=effect_inputs)
    f.reset()
    out = [f.step().copy() for _ in range(n)]
    f.close()
    return out, f


def test_a_replay_gives_the_live_samples_and_the_interface():
    live, f = _live("c172_approach_touchdown", 600, effect_inputs=True)
    rec = RecordedFlight.record("c172_approach_touchdown", effect_inputs=True, max_duration_s=4.0)
    assert (rec.dt_s, rec.end_time_s, rec.scenario.name) == (f.dt_s, f.end_time_s, "c172_approach_touchdown")
    assert rec.states[-1].t_s > 4.0 >= rec.states[-2].t_s        # kept up to the first sample past the crop
    for _ in range(2):                                            # reset() starts over
        rec.reset()
        got = []
        while (s := rec.step()) is not None:
            got.append(s)
        assert len(got) == len(rec.states)
        for a, b in zip(got, live):
            assert a.t_s == b.t_s and a.on_ground == b.on_ground and a.h_agl_m == b.h_agl_m
            for k in FIELDS:
                assert np.array_equal(getattr(a, k), getattr(b, k)), k
            assert np.array_equal(a.effects.to_array(), b.effects.to_array())
    assert rec.step() is None


def test_covers_says_which_flights_a_recording_can_stand_for():
    rec = RecordedFlight.record("c172_takeoff", max_duration_s=1.0)
    assert rec.covers(1.0, False) and rec.covers(0.5, False)
    assert not rec.covers(2.0, False) and not rec.covers(None, False)
    assert not rec.covers(0.5, True)                          # recorded without the effects' inputs
    whole = RecordedFlight(rec.scenario, rec.states, rec.dt_s, rec.end_time_s, True, None)
    assert whole.covers(None, True) and whole.covers(100.0, False)


def test_a_flight_replayed_through_the_chain_equals_the_live_one(dsg, platform):
    cfg = load_washout_config(None)
    live = fly("c172_takeoff", make_washout(cfg, 1 / 120), dsg, platform, max_duration_s=6.0)
    rec = RecordedFlight.record("c172_takeoff", max_duration_s=6.0)
    for _ in range(2):                                       # twice from one recording: nothing consumed
        rep = fly(rec, make_washout(cfg, 1 / 120), dsg, platform, max_duration_s=6.0)
        assert len(rep.t) == len(live.t) > 700
        for k in ("t", "f_body", "w_body", "pose_cmd", "leg_true", "u_fdm", "u_ctrl"):
            assert np.array_equal(getattr(rep, k), getattr(live, k)), k

