"""`motioncue bench --quick --json` runs end to end and reports every contract key (no speed asserted)."""

import json
from pathlib import Path

from click.testing import CliRunner

from motioncue.cli import main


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
        assert lp["periods"] + lp["missed"] >= 2900 and 0 <= lp["missed"] and lp["overruns"] <= max(lp["missed"], 0)
        assert lp["jitter_p99_us"] >= 0 and lp["scheduler"]
    assert "idle-polled" in r["loop_1khz_idle_poll"]["scheduler"]      # the poller really ran (Linux)
    assert "idle-polled" not in r["loop_1khz"]["scheduler"]           # off by default
    assert set(r["chain_hops_us"]) >= {"aircraft_state->pose_target", "pose_target->legs_target",
                                       "legs_target->legs_command"}
    assert r["loop_1khz_in_service"]["periods"] > 0
    # the real-time service's command stream (issue 18): measured from the recorded 1 kHz commands
    assert r["smoothness_commands"] > 1000
    assert 0 <= r["voltage_step_p99_v"] < 12.0 and 0 <= r["fdm_rate_line_v"] < 12.0
    hp = Path("/sys/module/haltpoll/parameters/guest_halt_poll_ns")
    if hp.exists():                    # how idle vCPUs wait is part of the machine's description
        assert r["machine"]["guest_halt_poll_ns"] == int(hp.read_text())
