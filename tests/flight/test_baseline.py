"""``motioncue fly --fast`` on the three shipped scenarios equals numbers recorded before the layout move.

tests/data/fly_fast_baseline.json was written from the flat-layout code (commit fd07fb5) with
``motioncue fly SCENARIO --fast`` (the paper's rig, today ``--platform paper``), re-recorded on
purpose since (each commit says why): per-column statistics of each log.csv (every logged leg
command, reference, measured length and pose) and every summary.json value except wall-clock
timings and file paths, compared to a relative tolerance far below any change of behaviour and
far above another CPU's last-bit rounding (tests/_support/fingerprint.py). Any change of
behaviour shows here; a deliberate one re-records the file and says why in the commit.
"""

import json
from pathlib import Path

import pytest

from _support.fingerprint import log_differences, log_fingerprint, summary_differences
from motioncue.cli import main

BASELINE = json.loads((Path(__file__).resolve().parents[1] / "data" / "fly_fast_baseline.json").read_text())
#: wall-clock timings and paths differ run to run; everything else is compared exactly
VOLATILE = {"wall_time_s", "realtime_factor", "stage_time_s", "scenario_script", "plots"}
#: summary keys added after the recording (issue 13), not in the baseline
ADDED = {"platform", "response_lag_s", "source"}


@pytest.mark.parametrize("scenario", sorted(BASELINE))
def test_fly_fast_equals_the_recorded_baseline(tmp_path, scenario):
    with pytest.raises(SystemExit) as ex:
        main(["fly", scenario, "--fast", "--platform", "paper", "--out", str(tmp_path), "--no-plots"],
             standalone_mode=True)
    assert ex.value.code in (0, None)
    want = BASELINE[scenario]
    log = (tmp_path / "log.csv").read_bytes()
    summary = json.loads((tmp_path / "summary.json").read_text())
    # keys added since (issue 13: the profile's name, the response lag) are checked for presence only
    assert summary["platform"] == "paper"
    assert set(summary["response_lag_s"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    got = {k: v for k, v in summary.items() if k not in VOLATILE | ADDED}
    exp = {k: v for k, v in want["summary"].items() if k not in VOLATILE}
    # every recorded key must be unchanged; keys added since the recording (interrupted, notes, ...) are not
    # in it and are not compared
    diff = summary_differences(got, exp)
    assert not diff, f"summary keys that changed: {diff}"
    cols = log_differences(log_fingerprint(log), want["log_csv"])
    assert not cols, f"log.csv columns that differ from the recorded run: {cols}"


def test_the_comparison_sees_a_change_of_behaviour_and_not_last_bit_rounding():
    import copy

    want = BASELINE["c172_takeoff"]
    s = copy.deepcopy(want["summary"])
    s["max_abs_voltage_v"] *= 1 + 1e-13                    # another CPU's rounding
    assert summary_differences(s, want["summary"]) == []
    s["max_abs_voltage_v"] *= 1 + 1e-5                     # a change of behaviour
    s["perception"]["specific_force_x"]["rms_error"] *= 1 + 1e-4
    assert summary_differences(s, want["summary"]) == ["max_abs_voltage_v", "perception"]
    log = copy.deepcopy(want["log_csv"])
    log["u1_v"] = [v * (1 + 1e-12) for v in log["u1_v"]]
    assert log_differences(log, want["log_csv"]) == []
    log["u1_v"][3] += 1e-4 * max(abs(v) for v in log["u1_v"])
    log["clamp_limits"] = {**log["clamp_limits"], "surge": 1}
    assert log_differences(log, want["log_csv"]) == ["clamp_limits", "u1_v"]
