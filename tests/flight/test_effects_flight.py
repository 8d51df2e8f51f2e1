"""Motion effects in flight: both in-process paths, the outputs, the platform's limits, what reaches the pilot."""

import csv
import json
import math

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from motioncue.cli import main
from motioncue.config import config_dir
from motioncue.cueing.effects import (AXES, EFFECT_NAMES, MAX_ANGULAR_RAD_S2, MAX_GAIN, MAX_LINEAR_MPS2,
                                      EffectsGenerator, load_effects_config)
from motioncue.cueing.fdm import EffectInputs
from motioncue.cueing.perception import load_perception
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.flight.effect_response import StillAircraft, chain_response
from motioncue.flight.effect_summary import add_effects_summary, peak_frequency, simulator_df
from motioncue.flight.inprocess import EFFECT_COLUMNS, LOG_COLUMNS, count_limit_violations, fly, log_csv_text, summarize

DT = 1 / 120
SHIPPED = ("c172_takeoff", "c172_approach_touchdown", "b737_turn_turbulence", "b737_approach_stall_config")


def washout():
    return make_washout(load_washout_config(), DT)


def shipped_data():
    return yaml.safe_load((config_dir() / "effects.yaml").read_text())


def only(name):
    data = shipped_data()
    for n in EFFECT_NAMES:
        if n != name:
            data.pop(n, None)
    data[name]["enabled"] = True
    return load_effects_config(data=data)


FIELDS = ("t", "pose_req", "pose_cmd", "leg_target", "leg_meas", "u_fdm", "r_ctrl", "u_ctrl", "leg_true_ctrl")


def test_effects_disabled_leave_every_number_of_the_flight_unchanged(dsg, platform):
    """A config whose effects are all disabled gives bit for bit the flight without effects
    (the washout's pose passes unchanged, also its -0.0), so effects off costs nothing."""
    data = shipped_data()
    for n in EFFECT_NAMES:
        data[n]["enabled"] = False
    off = load_effects_config(data=data)
    a = fly("c172_approach_touchdown", washout(), dsg, platform, max_duration_s=21.0)
    b = fly("c172_approach_touchdown", washout(), dsg, platform, max_duration_s=21.0, effects=EffectsGenerator(off, DT))
    for f in FIELDS + ("leg_true",):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.clamp_limits == b.clamp_limits
    assert not np.any(b.effects.offset)
    head = log_csv_text(a).splitlines()[0].split(",")
    assert head == LOG_COLUMNS and log_csv_text(b).splitlines()[0].split(",") == LOG_COLUMNS + EFFECT_COLUMNS


def test_fused_flight_with_effects_equals_the_per_stage_flight(dsg, platform):
    """With effects (touchdown at 18 s, rumble, flap buffet) the compiled chunked path and the
    per-stage path give the same numbers, bit for bit, and the same effects."""
    cfg = load_effects_config()
    a = fly("c172_approach_touchdown", washout(), dsg, platform, max_duration_s=22.0, fused=False,
            effects=EffectsGenerator(cfg, DT))
    b = fly("c172_approach_touchdown", washout(), dsg, platform, max_duration_s=22.0, effects=EffectsGenerator(cfg, DT))
    assert "fused" in " ".join(b.stage_time_s) and "fused" not in " ".join(a.stage_time_s)
    for f in FIELDS[:-1]:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    # the plant's leg lengths: one state, read by numpy (per stage) and by the kernel's own sum (fused)
    np.testing.assert_allclose(a.leg_true_ctrl, b.leg_true_ctrl, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.effects.offset, b.effects.offset)
    np.testing.assert_array_equal(a.effects.parts, b.effects.parts)
    assert a.effects.events == b.effects.events and len(a.effects.events) >= 3
    # the clamp's request is the washout's pose plus the effects
    c = fly("c172_approach_touchdown", washout(), dsg, platform, max_duration_s=22.0)
    np.testing.assert_allclose(b.pose_req, c.pose_req + b.effects.offset, rtol=0, atol=1e-15)


def test_fly_effects_writes_the_columns_and_the_summary(tmp_path):
    out = tmp_path / "td"
    res = CliRunner().invoke(main, ["fly", "c172_approach_touchdown", "--fast", "--effects",
                                    str(config_dir() / "effects.yaml"), "--out", str(out), "--no-plots", "--json"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output.strip().splitlines()[-1])
    with (out / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == LOG_COLUMNS + EFFECT_COLUMNS
    eff = np.array([[float(r[c]) for c in EFFECT_COLUMNS] for r in rows])
    t = np.array([float(r["t_s"]) for r in rows])
    # in the air only the flap buffet (heave only); from the touchdown, rumble and bumps (also roll and pitch)
    air = t < 17.9
    assert np.any(eff[air, 2]) and not np.any(eff[air][:, [0, 1, 3, 4, 5]])
    assert np.any(eff[~air, 3]) and np.any(eff[~air, 4])
    assert set(summary["effects"]) == set(EFFECT_NAMES)
    for name, e in summary["effects"].items():
        assert set(e) == {"active_s", "rms_accel_mps2", "peak_frequency_hz"}
    fx = summary["effects"]
    assert fx["touchdown_bump"]["active_s"] > 0.5 and fx["runway_rumble"]["active_s"] > 10
    assert fx["runway_rumble"]["rms_accel_mps2"] > 0 and fx["touchdown_bump"]["rms_accel_mps2"] > 0
    assert fx["stall_buffet"]["active_s"] == 0 and fx["engine_vibration"]["active_s"] == 0
    # rumble: only on the ground, which the c172 reaches at 18 s
    tds = [e for e in summary["effect_events"] if e["effect"] == "touchdown_bump"]
    assert {e["detail"] for e in tds} == {"nose", "left_main", "right_main"}
    assert all(17.5 < e["t_s"] < 20.0 for e in tds)
    assert summary["limit_violations"] == 0
    assert summary["effects_perception"]["change_fraction"] <= 0.05
    assert summary["effects_config"].endswith("effects.yaml")


def test_the_stall_scenario_shows_gear_kicks_and_the_buffets(dsg, platform):
    cfg = load_effects_config()
    res = fly("b737_approach_stall_config", washout(), dsg, platform, effects=EffectsGenerator(cfg, DT))
    kicks = [(round(res.t[k], 1), d) for k, e, d, _ in res.effects.events if e == "gear_kick"]
    assert [d for _, d in kicks] == ["unlock", "uplock", "unlock", "downlock"]
    assert 1.8 <= kicks[0][0] <= 2.2 and 21.8 <= kicks[2][0] <= 22.2
    assert 6.5 <= kicks[1][0] <= 7.5 and 26.5 <= kicks[3][0] <= 27.5       # the 737's gear takes 5 s
    act = {n: res.effects.active[:, i] for i, n in enumerate(EFFECT_NAMES)}
    inten = {n: res.effects.intensity[:, i] for i, n in enumerate(EFFECT_NAMES)}
    assert np.any(act["stall_buffet"]) and np.max(inten["stall_buffet"]) == 1.0     # reaches the stall angle
    assert not np.any(act["stall_buffet"][res.t < 20.0])
    sp = res.t[inten["spoiler_buffet"] > 0]
    assert 11.9 <= sp[0] <= 12.3 and 19.9 <= sp[-1] <= 20.8          # speedbrake out 12-20 s
    assert np.any(act["flap_buffet"]) and not np.any(act["runway_rumble"]) and not np.any(act["touchdown_bump"])
    assert count_limit_violations(res, platform, dsg.config.voltage_limit_v)["total"] == 0


# ---------------------------------------------------------------- what reaches the pilot
def driving_inputs(name, cfg):
    """EffectInputs(k, t) that drive effect ``name`` at full intensity (events: one per second)."""
    def f(k, t):
        e = EffectInputs()
        e.vc_mps, e.qbar_pa = 80.0, 1e5
        if name == "runway_rumble":
            e.gear_wow[:] = True
            e.ground_speed_mps = 100.0
        elif name == "touchdown_bump":
            down = (t % 1.0) < 0.3
            e.gear_wow[:] = down
            e.gear_compression_velocity_mps[:] = 10.0
        elif name == "stall_buffet":
            e.alpha_rad = 0.6
        elif name == "flap_buffet":
            e.flap_pos_norm = 1.0
        elif name == "spoiler_buffet":
            e.spoiler_pos_norm = e.speedbrake_pos_norm = 1.0
        elif name == "gear_kick":
            e.gear_pos_norm = float(np.clip(abs((t % 2.0) - 1.0) * 4 - 1.5, 0, 1))
        elif name == "engine_vibration":
            e.engine_rpm = 1e4
        return e
    return f


@pytest.mark.parametrize("name", EFFECT_NAMES)
def test_each_effects_achieved_motion_peaks_within_2_hz_of_its_frequency(name, dsg, platform):
    """The effect alone at full intensity (events every second), the aircraft at rest, through the
    whole chain on the paper's platform (clamp, shaper, controller, plant): the spectrum of the
    simulator's specific force at the pilot's head peaks within +-2 Hz of the configured frequency
    (FAA Part 60's buffet tolerance), and so does the commanded effect's."""
    cfg = only(name)
    eff = cfg.effect(name)
    src = StillAircraft(16.0, DT, effect_inputs=driving_inputs(name, cfg))
    res = fly(src, washout(), dsg, platform, effects=EffectsGenerator(cfg, DT))
    assert np.any(res.effects.offset)
    keep = res.t > 4.0
    df = simulator_df(res, platform, load_perception(), 9.80665)[keep]
    f_ach = peak_frequency(df, DT)
    assert abs(f_ach - eff.frequency_hz) <= 2.0, (name, f_ach, eff.frequency_hz)
    from motioncue.cueing.perception import simulator_motion

    cmd, _ = simulator_motion(platform.neutral_abs + res.effects.offset, DT, np.asarray(load_perception().head_position_m),
                              9.80665)
    assert abs(peak_frequency(cmd[keep], DT) - eff.frequency_hz) <= 2.0
    assert count_limit_violations(res, platform, dsg.config.voltage_limit_v)["total"] == 0


def test_small_heave_effects_arrive_through_the_shapers_jerk_filter(dsg, platform):
    """A 0.5 m/s^2 heave sine added to the target at rest arrives with the gain of the reference
    shaper's jerk filter, a moving average over jerk_time_s (|sinc(f tau)|: 0 at 1 / tau), within
    0.03: the controller and plant add almost nothing at these amplitudes; no limit is touched."""
    tau = dsg.config.reference_shaping.jerk_time_s
    for f in (4.0, 10.0, 15.0):
        w = 2 * math.pi * f
        r = chain_response(dsg, platform, 2, f, 0.5 / w ** 2)
        assert r["gain"] == pytest.approx(abs(np.sinc(f * tau)), abs=0.03), (f, r)
        assert r["limit_violations"] == 0 and r["clamp_events"] == 0
        if f == 4.0:
            assert -180 < r["phase_deg"] < 0          # a lag (wrapped beyond 180 deg at the higher frequencies)


# ---------------------------------------------------------------- limits and perception
def maximum_config():
    data = shipped_data()
    data["runway"]["roughness"] = 1.0
    for n in EFFECT_NAMES:
        data[n]["enabled"] = True
        data[n]["gain"] = MAX_GAIN
        data[n]["amplitude"] = {ax: (MAX_LINEAR_MPS2 if i < 3 else MAX_ANGULAR_RAD_S2) for i, ax in enumerate(AXES)}
    return load_effects_config(data=data)


def saturating_inputs(k, t):
    """Every effect at full intensity at once, a touchdown of every gear each second and the gear cycling."""
    e = EffectInputs()
    e.vc_mps, e.qbar_pa, e.alpha_rad, e.ground_speed_mps = 80.0, 1e5, 0.6, 100.0
    e.flap_pos_norm = e.spoiler_pos_norm = e.speedbrake_pos_norm = 1.0
    e.engine_rpm = e.engine_n2_pct = 1e4
    e.gear_wow[:] = (t % 1.0) < 0.3
    e.gear_compression_velocity_mps[:] = 10.0
    e.gear_pos_norm = float(np.clip(abs((t % 2.0) - 1.0) * 4 - 1.5, 0, 1))
    return e


def test_zero_limit_violations_with_every_effect_at_its_maximum(dsg, platform):
    """Every effect enabled at its largest gain and amplitude on all six axes, at full intensity,
    at rest and on the touchdown scenario: the clamp keeps every limit (judged by Platform.check,
    the numpy oracle, and by the commanded legs' stroke, speed, acceleration and voltage)."""
    cfg = maximum_config()
    for src in (StillAircraft(20.0, DT, effect_inputs=saturating_inputs), "c172_approach_touchdown"):
        res = fly(src, washout(), dsg, platform, effects=EffectsGenerator(cfg, DT))
        assert np.max(np.abs(res.effects.offset)) > 0.01              # far beyond what the platform can do
        viol = count_limit_violations(res, platform, dsg.config.voltage_limit_v)
        assert viol["total"] == 0, viol
        checks = platform.check(platform.neutral_abs + res.pose_cmd, with_margin=False)
        assert not any(np.any(v) for v in checks.values()), {k: int(np.sum(v)) for k, v in checks.items()}
        assert sum(1 for x in res.clamp_limits if x) > 0


@pytest.mark.parametrize("scenario", SHIPPED)
def test_effects_do_not_worsen_the_perceived_cues_by_more_than_5_percent(scenario, dsg, platform):
    """Mean nrmse of the six perceived channels (fly's default washout, the paper's platform) with
    the shipped effects against the same flight without them: at most 5 % worse."""
    cfg = load_effects_config()
    res = fly(scenario, washout(), dsg, platform, effects=EffectsGenerator(cfg, DT))
    ref = fly(scenario, washout(), dsg, platform)
    s, _ = summarize(res, platform, dsg, load_perception(), 9.80665)
    add_effects_summary(s, res, ref, {}, platform, dsg, load_perception(), 9.80665)
    ch = s["effects_perception"]
    assert ch["change_fraction"] <= 0.05, ch
    assert s["limit_violations"] == 0


def test_evaluate_flies_with_effects_and_refuses_a_bad_effects_file(tmp_path):
    from motioncue.errors import ConfigError
    from motioncue.flight.evaluate import run_evaluation

    path = config_dir() / "effects.yaml"
    kw = dict(scenarios=["c172_approach_touchdown"], workers=1, max_duration_s=21.0, plots=False)
    a = run_evaluation(out_dir=tmp_path / "a", **kw)
    b = run_evaluation(out_dir=tmp_path / "b", effects=str(path), **kw)
    assert a["effects"] is None and b["effects"] == str(path.resolve())
    ra = next(r for r in a["results"] if r["platform"] == "paper")
    rb = next(r for r in b["results"] if r["platform"] == "paper")
    assert rb["mean_nrmse"] != ra["mean_nrmse"]
    assert abs(rb["mean_nrmse"] - ra["mean_nrmse"]) <= 0.05 * ra["mean_nrmse"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("roughness: 0.5", "roughness: 2.0"))
    with pytest.raises(ConfigError, match=rf"effects\.runway\.roughness: .*\({bad}\)"):
        run_evaluation(out_dir=tmp_path / "c", effects=str(bad), **kw)
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("cmd", [["fly", "c172_takeoff", "--fast", "--no-plots"], ["up", "c172_takeoff"]])
def test_a_bad_effects_file_is_refused_before_anything_moves(tmp_path, cmd):
    bad = tmp_path / "fx.yaml"
    bad.write_text((config_dir() / "effects.yaml").read_text().replace("frequency_hz: 8.0", "frequency_hz: -8.0"))
    out = tmp_path / "out"
    res = CliRunner().invoke(main, cmd + ["--effects", str(bad)] + (["--out", str(out)] if cmd[0] == "fly" else []))
    assert res.exit_code == 2
    assert "effects.stall_buffet.frequency_hz" in res.output and str(bad) in res.output
    assert not out.exists()
