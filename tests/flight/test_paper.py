import numpy as np
import pytest

from motioncue.flight.paper import EXPERIMENTS, run_experiment


@pytest.fixture(scope="module")
def runs(dsg, platform):
    return {(e.name, m): run_experiment(e, m, dsg, platform) for e in EXPERIMENTS for m in ("paper", "saturated")}


def test_paper_mode_converges_to_ik(runs):
    for e in EXPERIMENTS:
        r = runs[(e.name, "paper")]
        assert r["max_abs_final_error_m"] < 1e-4
        assert r["settling_time_s"] < 3.0


def test_saturated_runs_never_exceed_12v_and_reach_feasible_targets(runs):
    for e in EXPERIMENTS:
        r = runs[(e.name, "saturated")]
        assert r["peak_voltage_v"] <= 12.0
        assert r["max_abs_final_error_vs_commanded_m"] < 1e-4


def test_experiments_1_and_2_saturated_reach_the_ik_target(runs):
    for name in ("exp1_heave", "exp2_pitch"):
        r = runs[(name, "saturated")]
        assert r["governed_fraction"] == 1.0
        assert r["max_abs_final_error_m"] < 1e-4


def test_experiment_3_needs_more_than_12v_to_hold_and_is_governed(runs, platform):
    """The combined pose needs ~38 V of static holding on this model (mm reading): not deliverable."""
    r = runs[("exp3_combined", "saturated")]
    L = np.array(r["ik_lengths_m"])
    hold = np.abs((L - platform.neutral_lengths_m) @ platform.hold_gain.T).max()
    assert hold > 12.0
    assert "hold_voltage" in r["governing_limits"] and 0 < r["governed_fraction"] < 1


def test_paper_mode_is_unsaturated(runs):
    assert runs[("exp3_combined", "paper")]["peak_voltage_v"] > 12.0
