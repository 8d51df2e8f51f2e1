"""`motioncue bench --quick --json` runs end to end and reports every contract key (no speed asserted)."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from motioncue.cli import main


@pytest.mark.rig
@pytest.mark.alone                     # it starts rigs and times the 1 kHz loop: nothing beside it
def test_bench_quick_reports_every_key():
    res = CliRunner().invoke(main, ["bench", "--quick", "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    r = json.loads(res.output.strip().splitlines()[-1])
    for k in ("jsbsim_steps_per_s", "pipeline_steps_per_s", "pipeline_vs_jsbsim", "ik_poses_per_s"):
        assert isinstance(r[k], float) and r[k] > 0, k
    assert r["pipeline_vs_jsbsim"] == r["pipeline_steps_per_s"] / r["jsbsim_steps_per_s"]
    assert set(r["stage_step_us"]) == {"fdm", "washout", "kinematics", "control_period"}
    for key in ("zenoh_hop_latency_us", "chain_latency_us", *[f"stage_step_us.{s}" for s in r["stage_step_us"]]):
        v = r
        for part in key.split("."):
            v = v[part]
        assert 0 < v["p50"] <= v["p99"], key
    for key in ("loop_1khz", "loop_1khz_empty_body", "loop_1khz_idle_poll"):
        lp = r[key]
        assert lp["periods"] + lp["missed"] >= 1450 and 0 <= lp["missed"] and lp["overruns"] <= max(lp["missed"], 0)
        assert lp["jitter_p99_us"] >= 0 and lp["scheduler"]
    assert "idle-polled" in r["loop_1khz_idle_poll"]["scheduler"]      # the poller really ran (Linux)
    assert "idle-polled" not in r["loop_1khz"]["scheduler"]           # off by default
    assert set(r["chain_hops_us"]) >= {"aircraft_state->pose_target", "pose_target->legs_target",
                                       "legs_target->legs_command"}
    assert r["loop_1khz_in_service"]["periods"] > 0
    # the real-time service's command stream (issue 18): measured from the recorded 1 kHz commands
    assert r["smoothness_commands"] > 1000
    assert 0 <= r["voltage_step_p99_v"] < 12.0 and 0 <= r["fdm_rate_line_v"] < 12.0
    # every figure has a direction for bench --compare (a new one needs its rule)
    from motioncue.bench import figure_direction, flatten_figures

    assert [k for k in flatten_figures(r) if figure_direction(k) is None] == []
    assert r["quick"] is True
    # the chain's deliberate delay is named and taken out of the chain's figure (nothing else is)
    assert r["pacing_delay_us"] == 4000.0
    assert r["chain_latency_less_pacing_us"]["p50"] == r["chain_latency_us"]["p50"] - 4000.0
    assert 0 < r["zenoh_hop_latency_120hz_us"]["p50"] <= r["zenoh_hop_latency_120hz_us"]["p99"]
    assert r["washout_stage_added_us"]["p50"] == (r["chain_hops_us"]["aircraft_state->pose_target"]["p50"]
                                                  - 2 * r["zenoh_hop_latency_120hz_us"]["p50"])
    st = r["startup_time_s"]                  # motioncue up: launch -> ENGAGED, the raise alone, the stop
    assert 0 < st["raise"] < st["to_engaged"] < 180 and 0 < st["park"] and 0 <= st["after_park"] < 60
    assert st["runs"] == 1 and st["platform"] == "full-size"
    hp = Path("/sys/module/haltpoll/parameters/guest_halt_poll_ns")
    if hp.exists():                    # how idle vCPUs wait is part of the machine's description
        assert r["machine"]["guest_halt_poll_ns"] == int(hp.read_text())


# ---------------------------------------------------------------- bench --compare (issue 28)
import math

import pytest

from motioncue.bench import compare_bench, figure_direction, format_comparison


def _saved():
    return {"machine": {"cpus": 2, "python": "3.11.7"}, "scenario": "c172_takeoff", "platform": "paper",
            "quick": False, "jsbsim_steps_per_s": 100000.0, "pipeline_steps_per_s": 20000.0,
            "pipeline_vs_jsbsim": 0.2, "chain_latency_us": {"p50": 2000.0, "p99": 4000.0},
            "zenoh_hop_latency_us": {"p50": 200.0, "p99": 500.0},
            "loop_1khz": {"missed": 0, "overruns": 0, "periods": 10000, "lateness_p99_us": 50.0, "scheduler": "fifo"},
            "mpc_solve_us": {"p50": 2000.0, "max": 100000.0, "period_us": 25000.0},
            "voltage_step_p99_v": 0.10, "gone_us": {"p50": 1.0}}


def _current():
    return {"machine": {"cpus": 2, "python": "3.11.7"}, "scenario": "c172_takeoff", "platform": "paper",
            "quick": False, "jsbsim_steps_per_s": 110000.0,               # better (higher)
            "pipeline_steps_per_s": 15000.0,                               # 25 % fewer: worse
            "pipeline_vs_jsbsim": 15000.0 / 110000.0,                      # 32 % lower: worse
            "chain_latency_us": {"p50": 2500.0,                            # 25 % longer: worse
                                 "p99": 4400.0},                           # 10 % longer: within
            "zenoh_hop_latency_us": {"p50": 150.0, "p99": 600.0},          # better; exactly 20 %: not more
            "loop_1khz": {"missed": 3, "overruns": 0, "periods": 9000, "lateness_p99_us": 40.0, "scheduler": "fifo"},
            "mpc_solve_us": {"p50": 1800.0, "max": float("nan"), "period_us": 50000.0},
            "voltage_step_p99_v": 0.105}


def _rows():
    return {r["key"]: r for r in compare_bench(_saved(), _current())}


def test_compare_flags_only_figures_more_than_20_percent_worse_each_its_own_way():
    rows = _rows()
    regressed = sorted(k for k, r in rows.items() if r["status"] == "regressed")
    assert regressed == ["chain_latency_us.p50", "loop_1khz.missed", "pipeline_steps_per_s", "pipeline_vs_jsbsim"]
    assert rows["chain_latency_us.p50"]["worse"] == pytest.approx(0.25)          # lower is better: a 25 % rise
    assert rows["pipeline_steps_per_s"]["worse"] == pytest.approx(0.25)          # higher is better: a 25 % drop
    assert rows["chain_latency_us.p99"]["worse"] == pytest.approx(0.10)
    assert rows["chain_latency_us.p99"]["status"] == "ok"                        # 10 % worse: not flagged
    assert rows["zenoh_hop_latency_us.p99"]["worse"] == pytest.approx(0.20)      # 20 % is not more than 20 %
    assert rows["zenoh_hop_latency_us.p99"]["status"] == "ok"
    assert rows["jsbsim_steps_per_s"]["worse"] == pytest.approx(-0.10)           # better: not flagged
    assert rows["zenoh_hop_latency_us.p50"]["worse"] == pytest.approx(-0.25)
    assert rows["jsbsim_steps_per_s"]["status"] == rows["zenoh_hop_latency_us.p50"]["status"] == "ok"
    assert math.isinf(rows["loop_1khz.missed"]["worse"])                         # from 0 missed periods to 3


def test_compare_reports_missing_new_unmeasured_and_run_descriptions():
    rows = _rows()
    assert rows["gone_us.p50"]["status"] == "missing" and rows["gone_us.p50"]["new"] is None
    assert rows["mpc_solve_us.max"]["status"] == "not measured"                  # NaN now
    assert rows["mpc_solve_us.period_us"]["status"] == "differs"                 # the MPC's period is not a speed
    assert rows["loop_1khz.periods"]["status"] == "differs"
    assert rows["machine.cpus"]["status"] == "info" and rows["loop_1khz.scheduler"]["status"] == "info"
    new = dict(_current(), extra_per_s=5.0)
    assert {r["key"]: r["status"] for r in compare_bench(_saved(), new)}["extra_per_s"] == "new"
    text = "\n".join(format_comparison(compare_bench(_saved(), _current())))
    assert "chain_latency_us.p50" in text and "25% worse (lower is better)  REGRESSED (> 20% worse)" in text
    assert "chain_latency_us.p99" in text and "10% worse (lower is better)\n" in text
    assert "10% better (higher is better)" in text
    assert text.splitlines()[-1] == ("4 figure(s) more than 20% worse than the saved run: pipeline_steps_per_s, "
                                     "pipeline_vs_jsbsim, chain_latency_us.p50, loop_1khz.missed; missing from "
                                     "this run: gone_us.p50")
    assert "machine.cpus" not in text                                            # the same machine: not printed


@pytest.mark.parametrize("key,way", [("pipeline_vs_jsbsim", "higher"), ("ik_poses_per_s", "higher"),
                                     ("stage_step_us.fdm.p99", "lower"), ("chain_hops_us.a->b.p50", "lower"),
                                     ("loop_1khz_idle_poll.lateness_max_us", "lower"), ("mpc_solve_us.overruns", "lower"),
                                     ("pipeline_wall_time_s", "lower"), ("fdm_rate_line_v", "lower"),
                                     ("mpc_solve_us.p99_vs_half_period", "lower"), ("mpc_solve_us.period_us", "info"),
                                     ("loop_1khz_in_service.bodies_over_one_period", "lower"),
                                     ("machine.guest_halt_poll_ns", "info"), ("bench_wall_time_s", "info"),
                                     ("startup_time_s.to_engaged", "lower"), ("startup_time_s.runs", "info"),
                                     ("startup_time_s.cold_runs", "info"),
                                     ("something_else", None)])
def test_figure_direction(key, way):
    assert figure_direction(key) == way


def _fake_bench(monkeypatch, result):
    calls = []

    def fake(**kw):
        calls.append(kw)
        return result

    monkeypatch.setattr("motioncue.bench.run_bench", fake)
    return calls


def test_bench_compare_cli_prints_flags_and_exits_5_on_a_regression(tmp_path, monkeypatch):
    old = tmp_path / "old.json"
    old.write_text(json.dumps(_saved()))
    cur = _current()
    calls = _fake_bench(monkeypatch, cur)
    printed = []
    monkeypatch.setattr("motioncue.bench.format_bench", lambda r: printed.append(r) or [])   # it needs every figure
    res = CliRunner().invoke(main, ["bench", "--quick", "--compare", str(old)], catch_exceptions=False)
    assert res.exit_code == 5, res.output
    assert calls == [{"quick": True, "platform": None}] and len(printed) == 1 and printed[0] is cur
    line = next(l for l in res.stdout.splitlines() if l.startswith("chain_latency_us.p50 "))
    assert line.split()[1:3] == ["2000", "2500"] and line.endswith("REGRESSED (> 20% worse)")
    assert f"against {old}:" in res.stdout
    res = CliRunner().invoke(main, ["bench", "--json", "--compare", str(old)], catch_exceptions=False)
    assert res.exit_code == 5
    out = json.loads(res.stdout)
    assert out["comparison"]["regressed"] == ["pipeline_steps_per_s", "pipeline_vs_jsbsim", "chain_latency_us.p50",
                                              "loop_1khz.missed"]
    assert out["jsbsim_steps_per_s"] == 110000.0                        # the run's own figures stay as they were


def test_bench_compare_cli_exits_0_when_nothing_regressed(tmp_path, monkeypatch):
    old = tmp_path / "old.json"
    old.write_text(json.dumps(_saved()))
    _fake_bench(monkeypatch, _saved())
    res = CliRunner().invoke(main, ["bench", "--json", "--compare", str(old)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["comparison"]["regressed"] == []


@pytest.mark.parametrize("text,why", [("{not json", "cannot read a saved bench run from"),
                                      ('{"chain_latency_us": {}}', "is not the output of 'motioncue bench --json'")])
def test_bench_compare_refuses_a_bad_saved_run_before_measuring(tmp_path, monkeypatch, text, why):
    old = tmp_path / "old.json"
    old.write_text(text)
    calls = _fake_bench(monkeypatch, _current())
    res = CliRunner().invoke(main, ["bench", "--compare", str(old)])
    assert res.exit_code == 2 and why in res.stderr and str(old) in res.stderr
    assert calls == []


def test_bench_help_documents_compare_and_its_exit_code():
    from motioncue import bench, cli

    assert cli.REGRESSION_TOLERANCE_PCT == round(bench.REGRESSION_TOLERANCE * 100)
    res = CliRunner().invoke(main, ["bench", "--help"])
    text = " ".join(res.output.split())
    assert "--compare OLD.json" in text and "more than 20 % worse" in text and "exit code 5" in text


# ---------------------------------------------------------------- bench --runs N, the saved run in the docs
def test_median_of_runs_takes_each_figure_over_the_runs_that_have_it():
    from motioncue.bench import median_of_runs

    runs = [{"a": 1.0, "b": {"c": 3, "d": "x"}, "e": None, "f": 7.0},
            {"a": 5.0, "b": {"c": 5, "d": "y"}, "e": 2.0},
            {"a": 2.0, "b": {"c": 4}, "e": float("nan"), "f": 9.0}]
    m = median_of_runs(runs)
    assert m == {"a": 2.0, "b": {"c": 4, "d": "x"}, "e": 2.0, "f": 8.0, "runs": 3}
    assert median_of_runs(runs[:1])["a"] == 1.0 and median_of_runs(runs[:1])["runs"] == 1


def _saved_run(tmp_path, **over):
    r = {"runs": 3, "machine": {"cpus": 2, "python": "3.11.7"}, "platform": "paper", "pipeline_vs_jsbsim": 0.55,
         "chain_latency_us": {"p50": 5900.0, "p99": 7000.0}, "pacing_delay_us": 4000.0,
         "chain_latency_less_pacing_us": {"p50": 1900.0, "p99": 3000.0},
         "mpc_solve_by_rig_us": {"paper": {"p99": 6000.0, "max": 13000.0, "period_us": 25000.0, "solves": 1200,
                                           "timeouts": 3, "failures": 1}},
         "startup_time_s": {"to_engaged": 3.9, "raise": 1.06, "after_park": 0.7}}
    r.update(over)
    p = tmp_path / "last.json"
    p.write_text(json.dumps(r))
    return p


def test_the_saved_run_is_rendered_against_its_targets(tmp_path):
    from _support.tools import tool

    bench_last = tool("doc_blocks").bench_last
    text = bench_last(None, _saved_run(tmp_path))
    assert "the median of 3 run(s)" in text
    assert "| `pipeline_vs_jsbsim` | 0.55 | >= 0.5 | yes |" in text
    assert "| `chain_latency_us` p50 / p99 | 5.90 ms / 7.00 ms | <= 2.0 / 4.0 ms | **no** |" in text
    assert "| `chain_latency_less_pacing_us` p50 / p99 | 1.90 ms / 3.00 ms | <= 2.0 / 4.0 ms | yes |" in text
    assert "| MPC (paper, time-bounded) solve p99, of the 25.00 ms period | 6.00 ms | <= 25 % of it | yes |" in text
    assert "| MPC (paper) longest solve | 13.00 ms | < one period | yes |" in text
    assert "| MPC (full-size) solves / stopped at the budget / braked for | - / - / - | counted | - |" in text
    slow = bench_last(None, _saved_run(tmp_path, pipeline_vs_jsbsim=0.49, startup_time_s={"to_engaged": 4.2}))
    assert "| `pipeline_vs_jsbsim` | 0.49 | >= 0.5 | **no** |" in slow
    assert "launch to ENGAGED (full-size, the raise included) | 4.20 s | <= 4 s | **no** |" in slow
