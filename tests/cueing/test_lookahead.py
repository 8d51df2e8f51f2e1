"""The aircraft's causal look-ahead (cueing/lookahead.py): the source's own samples, judged against the flight
itself; causal (a script changed after the forecast's sample gives the same forecast); and the MPC's use of it
(cueing/washout/mpc): the true future as its forecast plans as the offline optimum does, no forecast as split."""

import re

import numpy as np
import pytest

from motioncue.cueing.fdm import FlightDynamics, project_scripts_dir
from motioncue.cueing.lookahead import Lookahead, for_washout
from motioncue.cueing.washout import make_washout
from motioncue.cueing.washout.optimal import OptimalConfig

from _support.mpc import DT, FREE, G, cfg


def _fly(scenario, n: int, la: Lookahead):
    """The first ``n`` samples of ``scenario`` with look-ahead ``la``: (force, rates, forecast, t) each."""
    f = FlightDynamics(scenario, lookahead=la)
    f.reset()
    out = []
    try:
        for _ in range(n):
            s = f.step()
            out.append((s.f_pilot_body_mps2.copy(), s.omega_body_rad_s.copy(), s.forecast, s.t_s))
    finally:
        f.close()
    return out


def _truth(samples, i: int, n: int) -> np.ndarray:
    return np.array([np.r_[f, w] for f, w, _, _ in samples[i + 1:i + 1 + n]])


def test_a_forecast_is_the_sources_next_samples_on_every_nth_sample():
    s = _fly("b737_turn_turbulence", 122, Lookahead(0.5, every=60))
    have = [i for i, x in enumerate(s) if x[2] is not None]
    assert have == [0, 60, 120]
    fc = s[60][2]
    assert fc.shape == (60, 6)
    # row 0 is the next sample: its rates are the flight's own (the source pairs rates from the step before)
    np.testing.assert_array_equal(fc[0, 3:], s[61][1])
    assert fc is not s[120][2] and not np.shares_memory(fc, s[120][2])    # a new array each time, never reused


def test_in_a_trimmed_turn_the_forecast_is_the_flight():
    """Oracle: the flight itself. Before the turbulence (10 s) the trimmed 30 deg turn is steady: one second
    ahead the forecast stays within 2e-3 m/s^2 and 2e-5 rad/s of what the flight then does."""
    i = 360
    s = _fly("b737_turn_turbulence", i + 122, Lookahead(1.0, every=120))
    err = np.abs(s[i][2] - _truth(s, i, 120)).max(axis=0)
    assert (err[:3] < 2e-3).all() and (err[3:] < 2e-5).all(), err


def test_a_rudder_input_is_forecast_where_holding_the_present_is_not():
    """Oracle: the flight. 0.25 s into the 737 turn's rudder doublet (35 s, held to 37 s), the next 1.2 s of sway
    force, roll and yaw rate come from the response to the held rudder: the forecast's RMS error is under a third
    of holding the present values (measured 0.22 / 0.008 / 0.005 against 1.77 / 0.108 / 0.067)."""
    i = 4230                                   # t = 35.25 s
    s = _fly("b737_turn_turbulence", i + 146, Lookahead(1.2, every=i))
    assert s[i][3] == pytest.approx(35.25, abs=DT)
    truth = _truth(s, i, 144)
    e_la = np.sqrt(((s[i][2] - truth) ** 2).mean(axis=0))
    e_hold = np.sqrt(((truth - np.r_[s[i][0], s[i][1]]) ** 2).mean(axis=0))
    for ch, name in ((1, "sway"), (3, "roll"), (5, "yaw")):
        assert e_la[ch] < e_hold[ch] / 3, (name, e_la[ch], e_hold[ch])


def test_the_forecast_does_not_know_the_scripts_future(tmp_path):
    """Causality: the same script with a full rudder kick added at 2 s forecasts the same, bit for bit, from
    1.5 s (a forecast made before the kick), while the flights themselves differ after it."""
    text = (project_scripts_dir() / "b737_turn_turbulence.xml").read_text()
    kick = ('<event name="kick"><condition> simulation/sim-time-sec ge 2.0 </condition>'
            '<set name="fcs/rudder-cmd-norm" value="1.0"/></event>\n  </run>')
    changed = tmp_path / "turn_with_a_kick.xml"
    changed.write_text(re.sub(r"</run>", kick, text, count=1))
    a = _fly("b737_turn_turbulence", 300, Lookahead(2.0, every=60))
    b = _fly(str(changed), 300, Lookahead(2.0, every=60))
    i = 180                                    # 1.5 s
    assert a[i][3] == pytest.approx(1.5, abs=DT)
    np.testing.assert_array_equal(a[i][2], b[i][2])
    assert not np.array_equal(a[290][1], b[290][1])       # the kick did change the flight


def test_bad_lookahead_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="horizon_s must be > 0"):
        Lookahead(0.0)
    with pytest.raises(ValueError, match="every must be >= 1"):
        Lookahead(1.0, every=0)
    with pytest.raises(ValueError, match=r"forecast\(\) before attach"):
        Lookahead(1.0).forecast()


# ------------------------------------------------------------------ the MPC's side

def _inputs(n: int, seed: int):
    rng = np.random.default_rng(seed)
    f = np.column_stack([np.cumsum(rng.normal(0, 0.05, n)), rng.normal(0, 0.3, n), -G + rng.normal(0, 0.3, n)])
    return f, rng.normal(0, 0.03, (n, 3))


def _run_with_forecasts(wo, f, w, source):
    """Step ``wo`` through (f, w), giving it ``source(k)`` (or nothing when None) before each solve's step."""
    out = np.empty((len(f), 6))
    for k in range(len(f)):
        if k % wo.solve_every == 0:
            fc = source(k)
            if fc is not None:
                wo.take_forecast(fc)
        out[k] = wo.step(f[k], w[k])
    return out


def test_the_true_future_as_the_forecast_plans_as_the_offline_optimum(platform):
    """Oracle: the offline optimum (cueing/washout/optimal.py) has the same cost and constraints and reads the
    flight's true future itself; a look-ahead MPC given that future as its forecast at every solve (trusted over
    the whole horizon) plans the same poses, bit for bit, as long as the horizon is inside the flight (past its
    end the optimum averages the samples there are)."""
    c = cfg(**FREE, **{"predictor.kind": "lookahead", "predictor.lookahead_trust_s": None, "predictor.lead_s": 0.05})
    f, w = _inputs(600, 7)
    spec = for_washout(make_washout(c, DT, platform))
    n_fc = int(round(spec.horizon_s / DT))

    class Flight:
        states = [type("S", (), {"f_pilot_body_mps2": f[k], "omega_body_rad_s": w[k]}) for k in range(len(f))]

    opt = make_washout(OptimalConfig(**{**c.model_dump(), "algorithm": "optimal"}), DT, platform)
    opt.set_future(Flight)
    want = np.array([opt.step(f[k], w[k]).copy() for k in range(len(f))])
    pad = np.vstack([np.column_stack([f, w]), np.zeros((n_fc, 6))])
    mpc = make_washout(c, DT, platform)
    got = _run_with_forecasts(mpc, f, w, lambda k: pad[k + 1:k + 1 + n_fc])
    assert mpc.forecasts_used == mpc.solves and mpc.forecast_misses == 0
    inside = len(f) - n_fc
    assert np.abs(want[:inside]).max() > 1e-3                 # the plan moved: the equality is not at rest
    np.testing.assert_array_equal(got[:inside], want[:inside])


def test_without_forecasts_the_lookahead_mpc_is_the_split_one_and_counts_the_misses(platform):
    f, w = _inputs(120, 8)
    split = make_washout(cfg(**FREE, **{"predictor.kind": "split"}), DT, platform)
    la = make_washout(cfg(**FREE, **{"predictor.kind": "lookahead"}), DT, platform)
    want = _run_with_forecasts(split, f, w, lambda k: None)
    got = _run_with_forecasts(la, f, w, lambda k: np.full((3, 6), np.nan) if k == 0 else None)
    np.testing.assert_array_equal(got, want)
    assert la.forecasts_used == 0 and la.forecast_misses == la.solves + 1    # every solve, and the NaN forecast


def test_a_forecast_trusted_for_no_time_is_the_split_extrapolation(platform):
    f, w = _inputs(120, 9)
    split = make_washout(cfg(**FREE, **{"predictor.kind": "split"}), DT, platform)
    la = make_washout(cfg(**FREE, **{"predictor.kind": "lookahead", "predictor.lookahead_trust_s": 1e-6}),
                      DT, platform)
    n_fc = int(round(for_washout(la).horizon_s / DT))
    want = _run_with_forecasts(split, f, w, lambda k: None)
    got = _run_with_forecasts(la, f, w, lambda k: np.tile([5.0, 5.0, -G, 1.0, 1.0, 1.0], (n_fc, 1)))
    assert la.forecasts_used == la.solves
    np.testing.assert_array_equal(got, want)


def test_the_trusted_forecast_changes_the_plan_toward_it(platform):
    """Sign check: a forecast of a sustained forward force (2 m/s^2) tilts the plan nose-up within half a
    second (f_x = -g pitch in the platform frame: pitch < 0), where the split extrapolation of an aircraft
    at rest does not move; nothing sideways."""
    f, w = np.tile([0.0, 0.0, -G], (60, 1)), np.zeros((60, 3))
    la = make_washout(cfg(**FREE, **{"predictor.kind": "lookahead"}), DT, platform)
    n_fc = int(round(for_washout(la).horizon_s / DT))
    split = _run_with_forecasts(make_washout(cfg(**FREE, **{"predictor.kind": "split"}), DT, platform), f, w,
                                lambda k: None)
    got = _run_with_forecasts(la, f, w, lambda k: np.tile([2.0, 0.0, -G, 0.0, 0.0, 0.0], (n_fc, 1)))
    assert np.abs(split).max() < 1e-9
    assert got[-1, 4] < -5e-3                                  # 0.5 s: nose-up by more than 0.29 deg (0.51 measured)
    assert np.abs(got[:, [1, 3, 5]]).max() < 1e-4


def test_a_lookahead_flight_in_process_feeds_every_solve(dsg, platform):
    from motioncue.flight.inprocess import fly

    wo = make_washout(cfg(**FREE, **{"predictor.kind": "lookahead"}), DT, platform)
    fly("c172_takeoff", wo, dsg, platform, max_duration_s=1.0)
    assert wo.solves > 30 and wo.forecasts_used == wo.solves and wo.forecast_misses == 0


def test_the_fdm_stage_is_asked_for_the_look_ahead_the_washout_file_wants():
    """``fly`` and ``up`` start the fdm stage with what the washout stage's file asks (stage_args): the
    full-size MPC's horizon (one 25 ms solve period, then twenty 0.1 s steps) + its 0.06 s lead + one solve
    period, every solve's 3 samples; nothing for a classical file or the MPC overridden back to split."""
    from motioncue.config import config_dir
    from motioncue.cueing.lookahead import stage_args

    fs = config_dir() / "platforms" / "full-size"
    args = stage_args(fs / "mpc.yaml", (), DT)
    assert args[0] == "--lookahead-s" and float(args[1]) == pytest.approx(3 * DT + 20 * 0.1 + 0.06 + 3 * DT)
    assert args[2:] == ["--lookahead-every", "3"]
    assert stage_args(fs / "washout.yaml", (), DT) == []
    assert stage_args(fs / "mpc.yaml", ("predictor.kind=split",), DT) == []
    assert stage_args(fs / "optimal.yaml", (), DT) == []            # the optimum knows the flight itself


def test_a_failing_copy_costs_its_forecast_not_the_flight():
    """The copy's run_ic failing, or an exception in it, gives no forecast (counted); the flight's own samples
    go on unchanged."""
    la = Lookahead(0.5, every=10)
    f = FlightDynamics("b737_turn_turbulence", lookahead=la)
    f.reset()
    try:
        assert f.step().forecast is not None and la.forecasts == 1

        class Broken:
            def run_ic(self):
                return False

        real, la._copy = la._copy, Broken()
        got = [f.step() for _ in range(20)]
        assert all(s is not None for s in got) and all(s.forecast is None for s in got)
        assert la.failures == 2 and la.forecasts == 1               # samples 10 and 20

        class Raising(Broken):
            def run_ic(self):
                raise RuntimeError("JSBSim threw")

        la._copy = Raising()
        assert f.step() is not None and la.failures == 2           # sample 21: none asked
        for _ in range(9):
            s = f.step()
        assert s.forecast is None and la.failures == 3
        la._copy = real
        for _ in range(10):
            s = f.step()
        assert s.forecast is not None and la.forecasts == 2          # back once the copy works
    finally:
        f.close()


def test_the_blend_weighs_the_forecast_by_its_trust_in_closed_form(platform):
    """Closed form: an aircraft at rest (split extrapolates zero inputs) and a constant forecast c give per
    horizon step the input c exp(-t_mid / tau) (t_mid: the step's middle from the plan's start, after the
    lead) and the rate at the step's end c exp(-t_end / tau)."""
    tau, lead = 0.7, 0.05
    wo = make_washout(cfg(**FREE, **{"predictor.kind": "lookahead", "predictor.lookahead_trust_s": tau,
                                     "predictor.lead_s": lead}), DT, platform)
    n_fc = int(round(for_washout(wo).horizon_s / DT))
    rows = np.tile([1.0, 0.0, -G, 0.0, 0.2, 0.0], (n_fc, 1))        # body: +1 m/s^2 surge, 0.2 rad/s pitch
    wo.take_forecast(rows)
    _, rates = wo._predict_aircraft(np.zeros(6))
    ends = lead + np.cumsum(wo.dts)
    mids = ends - 0.5 * wo.dts
    np.testing.assert_allclose(wo._raw_targets[:, 0], 1.0 * np.exp(-mids / tau), rtol=1e-12)
    np.testing.assert_allclose(wo._raw_targets[:, 4], -0.2 * np.exp(-mids / tau), rtol=1e-12)   # body q -> platform -pitch
    np.testing.assert_allclose(rates[:, 1], -0.2 * np.exp(-ends / tau), rtol=1e-12)
    assert np.abs(wo._raw_targets[:, [1, 2, 3, 5]]).max() < 1e-12 and wo.forecasts_used == 1


def test_a_hostile_forecast_keeps_the_plan_inside_the_excursion(platform):
    """A forecast is data from another process (aircraft/forecast): one of huge values, or of the wrong
    shape, never moves the plan outside the configured excursion; the wrong shape is refused and counted."""
    wo = make_washout(cfg(**FREE, **{"predictor.kind": "lookahead"}), DT, platform)
    n_fc = int(round(for_washout(wo).horizon_s / DT))
    rng = np.random.default_rng(11)
    f, w = _inputs(360, 12)

    def hostile(k):
        if k % 9 == 0:
            return np.zeros((n_fc, 5))                              # wrong shape: refused
        return rng.choice([-1.0, 1.0], (n_fc, 6)) * 10.0 ** rng.integers(2, 12, (n_fc, 6))

    out = _run_with_forecasts(wo, f, w, hostile)
    assert np.all(np.isfinite(out))
    assert np.all(np.abs(out) <= wo.p_max * (1 + 1e-3) + 1e-6)
    assert wo.forecast_misses >= 120 // 3 and wo.forecasts_used > 0
