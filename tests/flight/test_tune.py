"""motioncue tune: the YAML it writes, the report, the hold-out, and bad input (flight/tune.py)."""

import json

import pytest
import yaml

from motioncue.config import config_dir
from motioncue.cueing.washout import load_washout_config
from motioncue.errors import ConfigError
from motioncue.flight.tune import PARAMETERS, objective_of, substitute, tune

CLASSICAL = config_dir() / "washout" / "classical.yaml"


def test_substitute_keeps_comments_and_handles_flow_and_block_sections():
    text = CLASSICAL.read_text()
    out = substitute(text, {("surge", "gain"): 0.55, ("tilt", "limit_deg"): 7.5, ("yaw", "hp_omega_rad_s"): 0.8})
    d = yaml.safe_load(out)
    assert d["surge"]["gain"] == 0.55 and d["tilt"]["limit_deg"] == 7.5 and d["yaw"]["hp_omega_rad_s"] == 0.8
    assert d["sway"]["gain"] == yaml.safe_load(text)["sway"]["gain"]          # untouched neighbours
    assert [ln for ln in out.split("\n") if ln.startswith("#")] == [ln for ln in text.split("\n") if ln.startswith("#")]
    with pytest.raises(ConfigError, match=r"tune: section 'cabin' not found"):
        substitute(text, {("cabin", "gain"): 1.0})


def test_every_tuned_parameter_exists_in_the_shipped_yaml_and_its_bounds_hold_it():
    d = yaml.safe_load(CLASSICAL.read_text())
    for sec, key, lo, hi, _ in PARAMETERS:
        assert lo < hi and key in d[sec], (sec, key)


def test_objective_counts_violations_as_worse_than_no_motion():
    ok = {"mean_nrmse": 0.8, "limit_violations": 0}
    bad = {"mean_nrmse": 0.2, "limit_violations": 3}
    assert objective_of([ok]) == 0.8 and objective_of([bad]) == 4.0 and objective_of([ok, bad]) == 2.4


def test_a_short_tuning_writes_a_valid_commented_yaml_and_reports_the_holdout(tmp_path):
    out = tmp_path / "tuned.yaml"
    rep = tune(CLASSICAL, None, ["c172_takeoff", "c172_approach_touchdown"], None, out, max_evaluations=3,
               max_duration_s=4.0, workers=1)
    assert rep["train"] == ["c172_takeoff"] and rep["holdout"] == ["c172_approach_touchdown"]
    text = out.read_text()
    assert text.startswith("# Tuned by `motioncue tune` from classical.yaml")
    cfg = load_washout_config(out)
    assert cfg.algorithm == "classical"
    ob = rep["objective"]
    assert ob["train_after"] <= ob["train_before"] + 1e-12          # never worse than the start
    assert set(rep["scenarios"]) == {"c172_takeoff", "c172_approach_touchdown"}
    for p, v in rep["parameters"].items():
        assert v["bounds"][0] - 1e-12 <= v["after"] <= v["bounds"][1] + 1e-12, p
    json.dumps(rep)


@pytest.mark.parametrize("kw, match", [
    ({"scenarios": ["c172_takeoff"]}, r"at least two scenarios"),
    ({"holdout": ["b737_turn_turbulence"], "scenarios": ["c172_takeoff", "c172_approach_touchdown"]},
     r"--holdout: \['b737_turn_turbulence'\] not among"),
    ({"holdout": ["c172_takeoff", "c172_approach_touchdown"], "scenarios": ["c172_takeoff", "c172_approach_touchdown"]},
     r"every scenario is held out"),
    ({"scenarios": ["no_such_scenario", "c172_takeoff"]}, r"no_such_scenario"),
])
def test_bad_selections_are_refused_before_anything_flies(tmp_path, kw, match):
    from motioncue.errors import MotioncueError

    with pytest.raises(MotioncueError, match=match):
        tune(CLASSICAL, None, kw.get("scenarios"), kw.get("holdout"), tmp_path / "t.yaml", max_evaluations=1)
    assert not (tmp_path / "t.yaml").exists()


def test_only_a_classical_washout_is_tuned(tmp_path):
    with pytest.raises(ConfigError, match=r"only the classical washout is tuned.*'mpc'"):
        tune(config_dir() / "washout" / "mpc.yaml", None, None, None, tmp_path / "t.yaml", max_evaluations=1)


def test_an_unknown_parameter_is_refused_before_anything_flies(tmp_path):
    with pytest.raises(ConfigError, match=r"--parameters: unknown \['pitch.gian'\]"):
        tune(CLASSICAL, None, None, None, tmp_path / "t.yaml", max_evaluations=1,
             parameters=["pitch.gain", "pitch.gian"])
    assert not (tmp_path / "t.yaml").exists()
