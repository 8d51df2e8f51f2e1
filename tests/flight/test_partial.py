"""Interrupted and short flights: what was flown is kept, and any recording summarises without a traceback.

Oracles: an interrupted flight is a prefix of the uninterrupted one (the chain is causal), and a
summary has the same keys whatever the length of the flight.
"""

import csv
import dataclasses
import json
import os
import signal

import numpy as np
import pytest

from motioncue.cli import main
from motioncue.cueing.fdm import FlightDynamics
from motioncue.cueing.perception import load_perception
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.flight.inprocess import CHUNK, FIRST_CHUNK, MIN_SAMPLES, STAGE_TIME_KEYS, fly, summarize, write_outputs
from motioncue.flight.zenoh_runner import Recording, RecordingError, result_from_recording

ARRAYS = ("t", "pose_cmd", "pose_req", "leg_target", "leg_meas", "leg_true", "u_fdm", "f_body", "w_body", "on_ground")


def key_paths(d, prefix=""):
    """Every key of a nested dict as a path ("perception.rate_roll.correlation")."""
    out = set()
    for k, v in d.items():
        p = f"{prefix}{k}"
        out.add(p)
        if isinstance(v, dict):
            out |= key_paths(v, p + ".")
    return out


class After:
    """A stop request that turns True on its ``n``-th call (the flight polls it once per chunk or period)."""

    def __init__(self, n):
        self.n, self.calls = n, 0

    def __call__(self):
        self.calls += 1
        return self.calls >= self.n


@pytest.fixture(scope="module")
def full(dsg, platform):
    return fly("c172_takeoff", make_washout(load_washout_config(), 1 / 120), dsg, platform, max_duration_s=10.0)


@pytest.mark.parametrize("fused", [True, False])
def test_a_stopped_flight_is_a_prefix_of_the_whole_one(dsg, platform, full, fused):
    # fused: polled before each chunk (32, 32, 64, 128 rows, then up to CHUNK: inprocess._chunk_size);
    # per stage: before each period
    n_stop = 5 if fused else 300
    stop = After(n_stop)
    res = fly("c172_takeoff", make_washout(load_washout_config(), 1 / 120), dsg, platform, max_duration_s=10.0,
              fused=fused, stop=stop)
    k = FIRST_CHUNK * (1 + 1 + 2 + 4) if fused else n_stop - 1
    assert res.interrupted and res.stop_reason.startswith("stopped at t = ")
    assert len(res.t) == k < len(full.t)
    assert res.scenario_duration_s == pytest.approx(10.0)
    for f in ARRAYS:
        np.testing.assert_allclose(getattr(res, f), getattr(full, f)[:k], rtol=0, atol=1e-12, err_msg=f)
    j = len(res.r_ctrl)
    assert 0 < j < len(full.r_ctrl)
    np.testing.assert_allclose(res.u_ctrl, full.u_ctrl[:j], rtol=0, atol=1e-12)
    assert res.clamp_limits == full.clamp_limits[:k]
    assert not full.interrupted and full.stop_reason is None


@pytest.mark.parametrize("n", [0, 1, 2, MIN_SAMPLES - 1, MIN_SAMPLES, 50])
def test_short_flights_summarise_with_the_same_keys(dsg, platform, full, n, tmp_path):
    pcfg = load_perception()
    whole, _ = summarize(full, platform, dsg, pcfg, 9.80665)
    j = int(round(n * full.dt_fdm / full.T_ctrl))
    short = dataclasses.replace(full, **{f: getattr(full, f)[:n] for f in ARRAYS}, clamp_limits=full.clamp_limits[:n],
                                r_ctrl=full.r_ctrl[:j], u_ctrl=full.u_ctrl[:j], leg_true_ctrl=full.leg_true_ctrl[:j],
                                interrupted=True, stop_reason="test")
    s, series = summarize(short, platform, dsg, pcfg, 9.80665)
    assert key_paths(s) == key_paths(whole)
    assert s["interrupted"] is True and s["stop_reason"] == "test"
    assert s["duration_s"] == pytest.approx(n * full.dt_fdm)
    if n < MIN_SAMPLES:
        assert s["perception"]["rate_roll"]["correlation"] is None and not series
        assert any("too short" in note for note in s["notes"])
    else:
        assert not s["notes"] and series
    files = write_outputs(tmp_path / "out", short, s, series, platform)
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert key_paths(written) - {"plots"} == key_paths(whole) - {"plots"}
    with (tmp_path / "out" / "log.csv").open() as f:
        assert len(list(csv.DictReader(f))) == n
    assert (len(files) > 2) == (n >= MIN_SAMPLES)        # plots only where there is a cue series to plot


def test_leg_lengths_no_pose_has_give_a_partial_summary_not_a_traceback(dsg, platform, full):
    """Forward kinematics fails (singular Jacobian) on impossible lengths, e.g. a recording whose
    measurements are missing or garbage: the summary says so and keeps everything else."""
    bad = full.leg_true_ctrl.copy()
    # lengths no pose has (some negative): Newton ends on a singular Jacobian from near neutral
    bad[100:200] = [-0.31127411, -0.47167763, -0.05407803, 0.55605082, -0.55078115, 0.16961719]
    with pytest.raises(np.linalg.LinAlgError):           # what summarize used to die of
        platform.joints.forward_batch(bad[100:101], platform.neutral_abs + full.pose_cmd[10])
    res = dataclasses.replace(full, leg_true_ctrl=bad)
    s, series = summarize(res, platform, dsg, load_perception(), 9.80665)
    assert any("forward kinematics failed for 100 of" in n for n in s["notes"])
    assert s["perception"]["specific_force_x"]["rms_error"] is None and not series
    assert s["limit_violations_by_kind"]["stroke_measured"] == 0       # computed from the FDM-rate lengths, kept
    assert s["tracking_rms_m"] == pytest.approx(summarize(full, platform, dsg, load_perception(), 9.80665)[0]
                                                ["tracking_rms_m"])


def test_an_empty_recording_is_a_clear_error_and_a_gappy_one_a_result(dsg, platform):
    from motioncue.service import wire

    with pytest.raises(RecordingError, match="no complete FDM sample was recorded.*nothing was flown"):
        result_from_recording(Recording(), "c172_takeoff", 1 / 120, dsg.T, platform, 1.0, False)
    # FDM samples 1..20 with targets for only some, no leg command and no measurement at all
    rec = Recording()
    ac = wire.AircraftState(np.array([0.0, 0.0, -9.81]), np.zeros(3), np.zeros(3), np.zeros(3), 1.0, 0.0, True)
    for s in range(1, 21):
        h = wire.Header(wire.MsgType.AIRCRAFT_STATE, s, s / 120, 0.0)
        rec.aircraft[s] = (h, ac)
        if s % 3:
            rec.poses[s] = (h, wire.PoseTarget(np.zeros(6)))
            rec.targets[s] = (h, wire.LegsTarget(platform.neutral_lengths_m, np.zeros(6), s, 0))
    from motioncue.cueing.fdm import resolve_scenario

    res = result_from_recording(rec, resolve_scenario("c172_takeoff"), 1 / 120, dsg.T, platform, 1.0, False)
    assert len(res.t) == 14 and len(res.u_ctrl) == 0          # 1..20 without the multiples of 3
    assert set(res.clamp_counts) == set(full_clamp_keys())
    s, series = summarize(res, platform, dsg, load_perception(), 9.80665)
    assert s["max_abs_voltage_v"] == 0.0 and any("too short" in n for n in s["notes"])


def full_clamp_keys():
    from motioncue.stewart.limits import CLAMP_LIMITS

    return CLAMP_LIMITS


def test_stage_time_has_the_same_keys_on_every_path(dsg, platform, full):
    st = summarize(full, platform, dsg, load_perception(), 9.80665)[0]["stage_time_s"]
    assert tuple(st) == STAGE_TIME_KEYS and st["washout"] is None and st["chain"] > 0   # fused: fdm and chain only
    step = fly("c172_takeoff", make_washout(load_washout_config(), 1 / 120), dsg, platform, max_duration_s=1.0,
               fused=False)
    st = summarize(step, platform, dsg, load_perception(), 9.80665)[0]["stage_time_s"]
    assert tuple(st) == STAGE_TIME_KEYS
    assert st["chain"] == pytest.approx(st["washout"] + st["kinematics"] + st["controller+plant"])


@pytest.mark.parametrize("sig,code,plots", [(signal.SIGINT, 130, True), (signal.SIGTERM, 143, False)])
def test_fly_fast_interrupted_by_a_signal_writes_what_was_flown(tmp_path, monkeypatch, sig, code, plots):
    """A real signal to this process while JSBSim steps past t = 3 s: exit code 128 + signal, the
    flown part written with "interrupted": true, no traceback."""
    step = FlightDynamics.step
    sent = []

    def step_and_signal(self):
        s = step(self)
        if s is not None and s.t_s >= 3.0 and not sent:
            sent.append(s.t_s)
            os.kill(os.getpid(), sig)
        return s

    monkeypatch.setattr(FlightDynamics, "step", step_and_signal)
    old = signal.getsignal(sig)
    out = tmp_path / "out"
    args = ["fly", "--fast", "--out", str(out), "--json"] + ([] if plots else ["--no-plots"])
    with pytest.raises(SystemExit) as ex:
        main(args, standalone_mode=True)
    assert ex.value.code == code
    assert signal.getsignal(sig) == old                # the command put the handlers back
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] is True and s["stop_reason"].startswith(f"interrupted by {signal.Signals(sig).name}")
    assert 3.0 <= s["duration_s"] <= 3.0 + CHUNK / 120 + 0.01 and s["scenario_duration_s"] > 50
    with (out / "log.csv").open() as f:
        t = [float(r["t_s"]) for r in csv.DictReader(f)]
    assert len(t) == round(s["duration_s"] * 120) and np.allclose(np.diff(t), 1 / 120)
    assert bool(s["plots"]) == plots and all(os.path.exists(p) for p in s["plots"])
