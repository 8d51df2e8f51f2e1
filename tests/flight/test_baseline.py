"""``motioncue fly --fast`` on the golden flights equals numbers recorded before.

The golden flights (tests/_support/fingerprint.py GOLDEN): the paper rig's three scenarios, recorded
before the layout move, and two on the full-size rig (issue 24): its classical washout on the c172
crosswind landing (sway, its nonlinear plant) and its MPC on the take-off roll (a sustained surge:
the MPC's tilt-rate rows; seeded on roll and yaw instead of roll and pitch they change six summary
figures). Every in-process flight runs the controller's safety policy (flight/chain.py).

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

from _support.fingerprint import GOLDEN, VOLATILE, fly_fingerprint, log_differences, summary_differences
from motioncue.cli import main

BASELINE = json.loads((Path(__file__).resolve().parents[1] / "data" / "fly_fast_baseline.json").read_text())


@pytest.mark.parametrize("key", sorted(GOLDEN))
def test_fly_fast_equals_the_recorded_baseline(tmp_path, key):
    assert key in BASELINE, f"golden flight {key} not recorded: python3 tools/record_fly_baseline.py --new"
    args, scale = GOLDEN[key]
    got, summary = fly_fingerprint(main, key, tmp_path)
    want = BASELINE[key]
    # keys added since the recording (issue 13: the profile's name, the response lag) are checked for presence only
    assert summary["platform"] == args[args.index("--platform") + 1]
    assert set(summary["response_lag_s"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert summary["limit_violations"] == 0 and summary["measurement_lost_periods"] == 0
    exp = {k: v for k, v in want["summary"].items() if k not in VOLATILE}
    # every recorded key must be unchanged; keys added since the recording (interrupted, notes, ...) are not
    # in it and are not compared
    diff = summary_differences(got["summary"], exp, scale)
    assert not diff, f"summary keys that changed: {diff}"
    cols = log_differences(got["log_csv"], want["log_csv"], scale)
    assert not cols, f"log.csv columns that differ from the recorded run: {cols}"


def test_every_recorded_flight_is_a_golden_flight():
    assert set(BASELINE) == set(GOLDEN)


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
