"""The full-size profile on the four flights of the cueing tables: the nonlinear plant, 0 limit violations, a
fast response. (Every shipped scenario flies on both rigs with 0 violations: tests/cueing/test_scenario_library.py;
the library's turbulence and rough-ground flights carry content up to the plant's bandwidth, where a response
lag of 50-56 ms is the physics, not a fault, so the 50 ms bound is checked here, on these four.)"""

import numpy as np
import pytest

from motioncue.cueing.fdm import list_scenarios
from motioncue.cueing.perception import load_perception
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.flight.inprocess import fly, response_lag, summarize
from motioncue.rig import load_rig

#: the flights docs/cueing.md's tables were measured on (all shipped)
SHIPPED = ["c172_takeoff", "c172_approach_touchdown", "b737_turn_turbulence", "b737_approach_stall_config"]


@pytest.fixture(scope="module")
def fs():
    return load_rig(platform="full-size")


def test_the_four_are_shipped():
    assert set(SHIPPED) <= {s.name for s in list_scenarios(include_jsbsim=False)}


@pytest.mark.parametrize("scenario", SHIPPED)
def test_every_shipped_scenario_flies_on_full_size(fs, scenario):
    wcfg = load_washout_config(fs.profile.washout_path)
    res = fly(scenario, make_washout(wcfg, 1 / 120), fs.design, fs.platform, physical=fs.plant_physics)
    s, _ = summarize(res, fs.platform, fs.design, load_perception(fs.profile.perception_path), wcfg.g_mps2)
    assert s["limit_violations"] == 0, s["limit_violations_by_kind"]
    assert s["max_abs_voltage_v"] <= 320.0
    lag = s["response_lag_s"]
    moving = {k: v for k, v in lag.items() if v is not None}
    assert len(moving) >= 3, lag                                # the platform moves (x, z, pitch at least)
    assert all(abs(v) <= 0.05 for v in moving.values()), lag
    # the legs really follow their targets (not a lag found in noise): error under 15 % of the motion
    motion_rms = float(np.sqrt(np.mean((res.leg_target - fs.platform.neutral_lengths_m) ** 2)))
    assert s["tracking_rms_m"] < 0.15 * motion_rms, (s["tracking_rms_m"], motion_rms)


def test_response_lag_recovers_a_known_delay():
    """An achieved pose that is the commanded one delayed by 37 ms gives 0.037 s (and None for still axes)."""
    from types import SimpleNamespace

    T, dt = 1e-3, 1 / 120
    t = np.arange(0, 30, dt)
    cmd = np.zeros((len(t), 6))
    rng = np.random.default_rng(0)
    for k in (0, 3, 5):
        cmd[:, k] = np.convolve(rng.normal(0, 1, len(t)), np.ones(60) / 60, mode="same") * 0.05
    tc = t[0] + np.arange(1, int(30 / T)) * T
    idx = np.clip(np.searchsorted(t, tc - 0.037, side="left") - 1, 0, len(t) - 1)
    achieved = cmd[idx]
    res = SimpleNamespace(t=t, pose_cmd=cmd, T_ctrl=T, t_ctrl=None, r_ctrl=np.zeros((len(tc), 6)), dt_fdm=dt)
    lag = response_lag(res, achieved, tc)
    for k, key in ((0, "x"), (3, "roll"), (5, "yaw")):
        assert lag[key] == pytest.approx(0.037, abs=0.0015), (key, lag[key])
    assert lag["y"] is None and lag["z"] is None and lag["pitch"] is None


def test_response_lag_is_judged_after_a_real_time_runs_engagement_blend():
    """A real-time run blends onto the first targets over 1 s (the 737 approach's 42 mm surge onset falls in
    it, and read as a 74 ms lag); judged from ``lag_from_s`` on, the 37 ms delay is found again."""
    from types import SimpleNamespace

    T, dt = 1e-3, 1 / 120
    t = np.arange(0, 20, dt)
    rng = np.random.default_rng(1)
    cmd = np.zeros((len(t), 6))
    cmd[:, 0] = np.convolve(rng.normal(0, 1, len(t)), np.ones(60) / 60, mode="same") * 0.005
    cmd[:, 0] += 0.04 * np.exp(-((t - 0.6) / 0.25) ** 2)          # a large onset in the first second
    tc = t[0] + np.arange(1, int(20 / T)) * T
    idx = np.clip(np.searchsorted(t, tc - 0.037, side="left") - 1, 0, len(t) - 1)
    blend = np.clip(tc / 1.0, 0.0, 1.0) ** 3                       # the platform fades in over the first second
    achieved = cmd[idx] * blend[:, None]
    res = SimpleNamespace(t=t, pose_cmd=cmd, T_ctrl=T, t_ctrl=tc, r_ctrl=np.zeros((len(tc), 6)), dt_fdm=dt,
                          lag_from_s=None)
    whole = response_lag(res, achieved, tc)["x"]
    res.lag_from_s = 1.0
    after = response_lag(res, achieved, tc)["x"]
    assert abs(whole - 0.037) > 0.01, whole                        # the blend biases the whole-flight estimate
    assert after == pytest.approx(0.037, abs=0.0015)


@pytest.mark.rig
def test_lockstep_over_zenoh_equals_in_process_on_full_size(fs):
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.flight.zenoh_runner import fly_zenoh
    from motioncue.service.transport import free_port

    sc = resolve_scenario("c172_approach_touchdown")
    wpath = str(fs.profile.washout_path)
    a = fly(sc, make_washout(load_washout_config(wpath), 1 / 120), fs.design, fs.platform, physical=fs.plant_physics,
            max_duration_s=6.0)
    b = fly_zenoh(sc, wpath, fs.design, fs.platform, lockstep=True, endpoint=f"tcp/127.0.0.1:{free_port()}",
                  duration_s=6.0, platform="full-size")
    assert a.r_ctrl.shape == b.r_ctrl.shape and len(a.t) == len(b.t)
    assert np.max(np.abs(a.r_ctrl - b.r_ctrl)) <= 1e-9
    assert np.max(np.abs(a.u_ctrl - b.u_ctrl)) <= 1e-7
    assert np.max(np.abs(a.leg_meas - b.leg_meas)) <= 1e-9


@pytest.mark.rig
def test_the_look_ahead_mpc_flies_the_same_over_zenoh_as_in_process(fs):
    """The fdm stage publishes aircraft/forecast before each solve's state and the washout stage hands it to
    its MPC: in lockstep the legs equal the in-process flight's, whose look-ahead changes the legs against
    the split predictor's (so a forecast lost on the way would show)."""
    from motioncue.config import config_dir
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.flight.zenoh_runner import fly_zenoh
    from motioncue.service.transport import free_port

    sc = resolve_scenario("c172_approach_touchdown")
    wpath = str(config_dir() / "platforms" / "full-size" / "mpc.yaml")
    sets = ("predictor.kind=lookahead",)

    def inproc(overrides):
        return fly(sc, make_washout(load_washout_config(wpath, overrides=overrides), 1 / 120, fs.platform),
                   fs.design, fs.platform, physical=fs.plant_physics, max_duration_s=3.0)

    a, split = inproc(sets), inproc(("predictor.kind=split",))
    assert np.max(np.abs(a.r_ctrl - split.r_ctrl)) > 1e-4
    b = fly_zenoh(sc, wpath, fs.design, fs.platform, lockstep=True, endpoint=f"tcp/127.0.0.1:{free_port()}",
                  duration_s=3.0, platform="full-size", washout_set=sets)
    assert a.r_ctrl.shape == b.r_ctrl.shape
    assert np.max(np.abs(a.r_ctrl - b.r_ctrl)) <= 1e-9
