import math
import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from motioncue.cli import main
from motioncue.config import config_dir
from motioncue.cueing.perception import load_perception
from motioncue.flight.inprocess import fly, summarize
from motioncue.cueing.washout import load_washout_config, make_washout

SUMMARY_KEYS = ("scenario", "duration_s", "wall_time_s", "realtime_factor", "max_stroke_usage", "max_abs_voltage_v",
                "clamp_events", "limit_violations", "tracking_rms_m", "perception")


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fly") / "c172"
    res = CliRunner().invoke(main, ["fly", "--fast", "--platform", "paper", "--out", str(out), "--json"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return out, json.loads(res.output.strip().splitlines()[-1])


def test_default_flight_outputs_and_contract(default_run):
    out, summary = default_run
    assert summary["scenario"] == "c172_takeoff"
    for k in SUMMARY_KEYS:
        assert k in summary
    assert summary["limit_violations"] == 0
    kinds = summary["limit_violations_by_kind"]
    assert {"pose_hold_voltage", "pose_stroke", "pose_joint_angle", "pose_leg_clearance", "target_leg_speed",
            "leg_speed", "leg_accel", "voltage", "stroke_commanded", "stroke_measured"} <= set(kinds)
    assert kinds["total"] == 0 and sum(v for k, v in kinds.items() if k != "total") == 0
    assert 0 < summary["max_stroke_usage"] <= 1
    assert summary["max_abs_voltage_v"] <= 12.0
    assert summary["realtime_factor"] > 0                       # reported; how fast is motioncue bench's business
    assert 30 <= summary["duration_s"] <= 90
    assert set(summary["perception"]) == {"specific_force_x", "specific_force_y", "specific_force_z",
                                          "rate_roll", "rate_pitch", "rate_yaw"}
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["scenario"] == "c172_takeoff"
    for png in ("cues.png", "perceived.png", "legs.png", "voltages.png", "pose.png"):
        assert (out / png).stat().st_size > 10_000
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no staging left over


def test_log_csv_columns_rate_and_consistency(default_run, platform):
    out, summary = default_run
    with (out / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    need = (["t_s", "pose_x_m", "pose_y_m", "pose_z_m", "pose_roll_rad", "pose_pitch_rad", "pose_yaw_rad"]
            + [f"leg{i}_target_m" for i in range(1, 7)] + [f"leg{i}_m" for i in range(1, 7)] + [f"u{i}_v" for i in range(1, 7)])
    assert all(c in rows[0] for c in need)
    t = np.array([float(r["t_s"]) for r in rows])
    assert len(rows) / (t[-1] - t[0]) >= 100
    # IK of the logged (clamped) pose gives the logged leg targets
    P = np.array([[float(r[c]) for c in need[1:7]] for r in rows[::50]])
    L = np.array([[float(r[f"leg{i}_target_m"]) for i in range(1, 7)] for r in rows[::50]])
    assert np.max(np.abs(platform.joints.lengths(platform.neutral_abs + P) - L)) < 1e-8


@pytest.mark.parametrize("scenario,washout", [("b737_turn_turbulence", "transport.yaml"),
                                              ("c172_approach_touchdown", "classical.yaml")])
def test_every_shipped_scenario_flies_with_zero_violations(scenario, washout, dsg, platform):
    cfg = load_washout_config(config_dir() / "washout" / washout)
    res = fly(scenario, make_washout(cfg, 1 / 120), dsg, platform)
    summary, _ = summarize(res, platform, dsg, load_perception(), cfg.g_mps2)
    assert summary["limit_violations"] == 0, summary["limit_violations_by_kind"]
    assert summary["max_abs_voltage_v"] <= 12.0
    assert summary["duration_s"] > 40


def test_broken_washout_yaml_is_refused_before_anything_moves(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text((config_dir() / "washout" / "classical.yaml").read_text().replace("lp_zeta: 1.0", "lp_zeta: -2"))
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["fly", "--fast", "--washout", str(bad), "--out", str(out)])
    assert res.exit_code == 2
    assert "washout.tilt.lp_zeta" in res.output and "broken.yaml" in res.output
    assert not out.exists()
    res = CliRunner().invoke(main, ["fly", "no_such_scenario", "--fast", "--out", str(out)])
    assert res.exit_code == 2 and "unknown scenario 'no_such_scenario'" in res.output and not out.exists()


def test_washout_command_on_recorded_motion(tmp_path):
    inp = tmp_path / "in.csv"
    lines = ["t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s"]
    for k in range(1200):
        lines.append(f"{k / 120:.6f},{2.0 if k > 120 else 0.0},0,-9.80665,0,0,0")
    inp.write_text("\n".join(lines) + "\n")
    outp = tmp_path / "out.csv"
    res = CliRunner().invoke(main, ["washout", str(inp), "-o", str(outp)])
    assert res.exit_code == 0, res.output
    with outp.open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["t_s", "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]
    assert len(rows) == 1200 and float(rows[-1]["pitch_rad"]) < 0   # nose-up tilt
    inp.write_text("t_s,f_x_mps2\n0,1\n")
    res = CliRunner().invoke(main, ["washout", str(inp), "-o", str(outp)])
    assert res.exit_code == 2 and "missing column(s) f_y_mps2" in res.output


def test_scenarios_command_lists_descriptions():
    res = CliRunner().invoke(main, ["scenarios"])
    assert res.exit_code == 0
    assert "c172_takeoff" in res.output and "(default)" in res.output and "737" in res.output


def test_fused_flight_equals_the_per_stage_flight(dsg, platform):
    """The fused offline path (chunks of JSBSim steps, then one compiled call through every stage)
    reproduces the per-stage path: same samples, same clamp events, same commands."""
    import yaml

    data = yaml.safe_load((config_dir() / "washout" / "classical.yaml").read_text())
    for axis in ("surge", "sway", "heave", "roll", "pitch", "yaw"):     # a hot tuning: the clamp must act
        data[axis].update(gain=2.0, hp_omega_rad_s=0.5)
    cfg = load_washout_config(data=data)
    a = fly("c172_takeoff", make_washout(cfg, 1 / 120), dsg, platform, max_duration_s=25.0, fused=False)
    b = fly("c172_takeoff", make_washout(cfg, 1 / 120), dsg, platform, max_duration_s=25.0)
    assert "fused" in " ".join(b.stage_time_s) and "fused" not in " ".join(a.stage_time_s)
    assert len(a.t) == len(b.t) > 2 * 256 and len(a.r_ctrl) == len(b.r_ctrl)
    assert sum(a.clamp_counts.values()) > 0            # the clamp acted, so its path is compared too
    assert a.clamp_limits == b.clamp_limits and a.clamp_counts == b.clamp_counts
    for f in ("t", "pose_req", "pose_cmd", "leg_target", "leg_meas", "u_fdm", "r_ctrl", "u_ctrl"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    # the plant's leg lengths: the same state read by numpy (per stage) and by the kernel's own sum (fused)
    for f in ("leg_true", "leg_true_ctrl"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12, err_msg=f)


def test_the_chain_runs_its_chunks_beside_the_source(dsg, platform, monkeypatch):
    """The compiled chunks run in a second thread while the source is stepped for the next one:
    each chunk only after its rows were kept and the chunk before it ended, in order."""
    import sys
    import threading
    import time

    from motioncue.flight.chain import CueChain
    from motioncue.flight.inprocess import SWITCH_INTERVAL_S

    seen, overlapped, switch, kept, run, keep_at = [], [], [], [0], CueChain.control, CueChain.keep_at
    before = sys.getswitchinterval()

    def spy(self, m):
        seen.append((threading.current_thread() is threading.main_thread(), self.k, m, kept[0]))
        t_end = time.monotonic() + 2.0          # the source goes on meanwhile: the next chunk's rows are kept
        while kept[0] <= self.k + m and time.monotonic() < t_end:
            time.sleep(0.001)
        overlapped.append(kept[0] > self.k + m)
        switch.append(sys.getswitchinterval())
        run(self, m)

    def keep_spy(self, row, s):
        keep_at(self, row, s)
        kept[0] = max(kept[0], row + 1)

    monkeypatch.setattr(CueChain, "control", spy)
    monkeypatch.setattr(CueChain, "keep_at", keep_spy)
    res = fly("c172_takeoff", make_washout(load_washout_config(), 1 / 120), dsg, platform, max_duration_s=6.0)
    assert len(seen) >= 3 and not any(main for main, *_ in seen)       # never on the source's thread
    ks = [k for _, k, _, _ in seen]
    assert ks == sorted(ks) and all(k1 == k0 + m0 for (_, k0, m0, _), (_, k1, _, _) in zip(seen, seen[1:]))
    assert seen[-1][1] + seen[-1][2] == len(res.t)
    assert all(n_kept >= k + m for _, k, m, n_kept in seen)            # a chunk runs on rows already kept
    assert all(overlapped[:-1]) and not overlapped[-1]                # ... while the next ones are kept
    assert set(switch) == {min(before, SWITCH_INTERVAL_S)} and sys.getswitchinterval() == before   # restored


def test_an_error_in_the_chains_thread_ends_the_flight_with_it(dsg, platform, monkeypatch):
    import sys

    from motioncue.flight.chain import CueChain

    calls, before = [], sys.getswitchinterval()

    def broken(self, m):
        calls.append(m)
        raise RuntimeError("chain chunk failed")

    monkeypatch.setattr(CueChain, "control", broken)
    with pytest.raises(RuntimeError, match="chain chunk failed"):
        fly("c172_takeoff", make_washout(load_washout_config(), 1 / 120), dsg, platform, max_duration_s=6.0)
    assert len(calls) == 1                           # the source stops at the next chunk: no chunk after the failed one
    assert sys.getswitchinterval() == before         # the interpreter's switch interval restored on the way out


def test_plot_envelope_keeps_every_bucket_extreme_in_time_order():
    """The figures draw a min/max envelope of long series: the same picture, a fraction of the points."""
    from motioncue.flight.plots import envelope

    rng = np.random.default_rng(3)
    t = np.arange(60_001) * 1e-3
    y = np.cumsum(rng.normal(size=t.size))
    y[12_345] = 1e3                                        # a one-sample spike is still drawn
    te, ye = envelope(t, y, buckets=1500)
    assert te.size <= 2 * 1500 + 40 and np.all(np.diff(te) > 0)
    assert ye.max() == 1e3 and ye.min() == y.min()
    k = t.size // 1500
    for b in (0, 700, 1499):                               # each bucket's extremes are kept
        seg = y[b * k:(b + 1) * k]
        assert seg.max() in ye and seg.min() in ye
    assert te[-1] == t[-1]                                  # the tail past the last bucket too
    ts, ys = envelope(t[:5000], y[:5000], buckets=1500)
    assert np.array_equal(ts, t[:5000]) and np.array_equal(ys, y[:5000])   # short series unchanged


def test_chunks_beside_the_source_ramp_up_and_down():
    """The first chunk is small (the chain's thread starts early), then CHUNK, and the last ones
    shrink (the control periods that run alone at the end are few); an endless source never shrinks."""
    from motioncue.flight.inprocess import FIRST_CHUNK, _chunk_size

    def sizes(n, chunk=256):
        out, done = [], 0
        while done < n and len(out) < 1000:
            m = min(_chunk_size(chunk, done, n - done), n - done)
            out.append(m)
            done += m
        return out

    s = sizes(7194)
    assert sum(s) == 7194 and max(s) == 256
    assert s[:5] == [FIRST_CHUNK, FIRST_CHUNK, 2 * FIRST_CHUNK, 4 * FIRST_CHUNK, 256]
    assert s[-5:] == [141, 70, 35, 32, 4]                     # halving towards the end
    assert sizes(20) == [20]                                   # a flight shorter than one chunk
    assert [_chunk_size(256, d, math.inf) for d in (0, 40, 100, 300, 10**6)] == [32, 40, 100, 256, 256]
