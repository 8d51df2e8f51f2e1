"""motioncue evaluate: the metrics' definitions against closed forms, the no-motion baseline,
the same numbers as an in-process flight, the outputs, and bad input refused before anything runs."""

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from motioncue.cueing.perception import axis_metrics
from motioncue.errors import ConfigError, ScenarioError
from motioncue.flight.evaluate import (
    CHANNELS,
    NO_CUE_FRACTION,
    baseline_row,
    channel_metrics,
    mean_nrmse,
    run_evaluation,
)

SCENARIO = "c172_takeoff"
CROP_S = 4.0


def _perception_from(ac: np.ndarray, sim: np.ndarray, thr: float) -> dict:
    return {ch: axis_metrics(ac, sim, thr) for ch in CHANNELS}


def test_nrmse_closed_forms():
    t = np.linspace(0, 10, 2001)
    ac = np.sin(t) + 0.3 * np.sin(3.1 * t)
    # a simulator that reproduces half of every cue: nrmse 0.5, correlation 1
    m = channel_metrics(_perception_from(ac, 0.5 * ac, 0.1))
    for ch in CHANNELS:
        assert m[ch]["nrmse"] == pytest.approx(0.5, rel=1e-12)
        assert m[ch]["correlation"] == pytest.approx(1.0)
    # one that never moves: exactly 1.0, correlation undefined, every perceivable cue missed
    m = channel_metrics(_perception_from(ac, np.zeros_like(ac), 0.1))
    assert m["rate_yaw"]["nrmse"] == 1.0 and m["rate_yaw"]["correlation"] is None
    assert m["rate_yaw"]["false_cue_fraction"] == 0.0
    assert m["rate_yaw"]["missed_cue_fraction"] == pytest.approx(np.mean(np.abs(ac) > 0.1))
    # the reversed cue: nrmse 2, correlation -1, every perceivable sample a false cue
    m = channel_metrics(_perception_from(ac, -ac, 0.1))
    assert m["specific_force_x"]["nrmse"] == pytest.approx(2.0)
    assert m["specific_force_x"]["correlation"] == pytest.approx(-1.0)
    assert m["specific_force_x"]["false_cue_fraction"] == pytest.approx(np.mean(np.abs(ac) > 0.1))
    assert mean_nrmse(m) == pytest.approx(2.0)


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    """Two platforms (the default and the same geometry given as a file) x two washouts, one cropped scenario."""
    from motioncue.config import config_dir

    d = tmp_path_factory.mktemp("eval")
    geo = d / "copy_of_paper.yaml"
    shutil.copy(config_dir() / "platform.yaml", geo)
    wo = [str(config_dir() / "washout" / "classical.yaml"), str(config_dir() / "washout" / "transport.yaml")]
    rep = run_evaluation([None, str(geo)], wo, [SCENARIO], d / "out", workers=2, max_duration_s=CROP_S)
    return rep, d / "out"


def test_every_combination_and_a_baseline(evaluation):
    rep, _ = evaluation
    rows = [(r["platform"], r["washout"], r["scenario"]) for r in rep["results"]]
    assert rows == [("none", "none", SCENARIO), ("paper", "classical", SCENARIO), ("paper", "transport", SCENARIO),
                    ("copy_of_paper", "classical", SCENARIO), ("copy_of_paper", "transport", SCENARIO)]
    for r in rep["results"]:
        assert set(r["channels"]) == set(CHANNELS)
        for m in r["channels"].values():
            assert set(m) >= {"nrmse", "correlation", "false_cue_fraction", "missed_cue_fraction"}
        assert r["limit_violations"] == 0
        assert r["mean_nrmse"] == pytest.approx(np.mean([m["nrmse"] for m in r["channels"].values()]))
    base = rep["results"][0]
    assert all(m["nrmse"] == 1.0 and m["correlation"] is None and m["false_cue_fraction"] == 0.0
               for m in base["channels"].values())
    # the same platform under another name scores the same
    a, b = rep["results"][1], rep["results"][3]
    assert a["mean_nrmse"] == pytest.approx(b["mean_nrmse"], rel=1e-12)
    # different washouts move the platform differently
    assert rep["results"][1]["mean_nrmse"] != rep["results"][2]["mean_nrmse"]


def test_same_numbers_as_an_in_process_flight(evaluation):
    """Independent path: fly + summarize directly, as `motioncue fly --fast` does."""
    from motioncue.cueing.perception import load_perception
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import fly, summarize
    from motioncue.flight.selection import select_platform

    rep, _ = evaluation
    rig = select_platform(None)
    d, pl = rig.design, rig.platform
    w = load_washout_config(None)
    res = fly(SCENARIO, make_washout(w, 1 / 120), d, pl, max_duration_s=CROP_S)
    summary, _ = summarize(res, pl, d, load_perception(), w.g_mps2)
    row = rep["results"][1]
    for ch in CHANNELS:
        p = summary["perception"][ch]
        if p["aircraft_rms"] < NO_CUE_FRACTION * p["threshold"]:
            assert row["channels"][ch]["nrmse"] is None                # no cue on that channel
        else:
            assert row["channels"][ch]["nrmse"] == pytest.approx(p["rms_error"] / p["aircraft_rms"], rel=1e-12)
        assert row["channels"][ch]["missed_cue_fraction"] == p["missed_cue_fraction"]
    assert row["limit_violations"] == summary["limit_violations"]


def test_baseline_scores_the_aircraft_against_no_motion():
    from motioncue.cueing.perception import load_perception, perceive

    # independent: perceive the aircraft alone and count samples above threshold
    cfg = load_perception()
    t = np.arange(0, 3.0, 1 / 120)
    ac_df = np.column_stack([0.5 * np.sin(2 * t), np.zeros_like(t), 0.2 * np.sin(t)])
    ac_w = np.column_stack([0.1 * np.sin(3 * t), np.zeros_like(t), np.zeros_like(t)])
    row = baseline_row("synthetic", {"t": t, "aircraft_df": ac_df, "aircraft_w": ac_w, "g": 9.80665})
    pf, pw = perceive(cfg, ac_df, ac_w, 1 / 120)
    assert row["channels"]["specific_force_x"]["missed_cue_fraction"] == pytest.approx(
        np.mean(np.abs(pf[:, 0]) > cfg.threshold_specific_force_mps2.x))
    assert row["channels"]["rate_roll"]["missed_cue_fraction"] == pytest.approx(
        np.mean(np.abs(pw[:, 0]) > np.deg2rad(cfg.threshold_rate_deg_s.roll)))
    assert row["channels"]["specific_force_y"]["nrmse"] is None      # no aircraft cue: undefined, not 1
    assert row["channels"]["specific_force_x"]["nrmse"] == 1.0


def test_a_channel_far_below_its_threshold_carries_no_cue():
    """An aircraft signal at 0.5 % of the threshold (numerical noise, imperceptible) has no nrmse; at 2 % it has."""
    thr = 0.17

    def metrics(ac_rms):
        m = {"aircraft_rms": ac_rms, "rms_error": 5 * ac_rms, "correlation": 0.0, "threshold": thr,
             "false_cue_fraction": 0.1, "missed_cue_fraction": 0.0}
        return channel_metrics({ch: m for ch in CHANNELS})["specific_force_y"]

    assert NO_CUE_FRACTION == 0.01
    low = metrics(0.005 * thr)
    assert low["nrmse"] is None and low["false_cue_fraction"] == 0.1     # its false cues still count
    assert metrics(0.02 * thr)["nrmse"] == pytest.approx(5.0)


def test_outputs(evaluation):
    rep, out = evaluation
    data = json.loads((out / "evaluation.json").read_text())
    assert [r["platform"] for r in data["results"]] == [r["platform"] for r in rep["results"]]
    md = (out / "evaluation.md").read_text()
    assert md.count(f"| {SCENARIO} |") == 2 * len(rep["results"])
    assert (out / "evaluation_heatmap.png").stat().st_size > 10_000
    plots = sorted(p.name for p in out.glob("perceived_*.png"))
    assert len(plots) == 4 and f"perceived_{SCENARIO}_paper_transport.png" in plots


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"scenarios": ["no_such_flight"]}, ScenarioError, "unknown scenario 'no_such_flight'"),
    ({"scenarios": []}, ConfigError, "--scenario: empty selection"),
    ({"platforms": ["nosuch"]}, ConfigError, "unknown platform 'nosuch'"),
    ({"platforms": ["/no/where/geometry.yaml"]}, ConfigError, "platform geometry file not found: /no/where/geometry.yaml"),
    ({"platforms": []}, ConfigError, "--platform: empty selection"),
    ({"washouts": ["/no/where/w.yaml"]}, ConfigError, "washout file not found: /no/where/w.yaml"),
    ({"washouts": []}, ConfigError, "--washout: empty selection"),
    ({"platforms": [None, "paper"]}, ConfigError, "'paper' selected twice"),
])
def test_bad_input_is_refused_before_anything_runs(tmp_path, kwargs, exc, match):
    out = tmp_path / "never"
    with pytest.raises(exc, match=match):
        run_evaluation(out_dir=out, **kwargs)
    assert not out.exists()


def test_invalid_washout_names_key_and_file(tmp_path):
    from motioncue.config import config_dir

    bad = tmp_path / "bad.yaml"
    bad.write_text((config_dir() / "washout" / "classical.yaml").read_text().replace("gain: 0.3,", "gain: 7.0,", 1))
    with pytest.raises(ConfigError, match=r"washout\.surge\.gain: .*bad\.yaml"):
        run_evaluation(washouts=[str(bad)], out_dir=tmp_path / "o")


def test_cli_names_the_culprit(tmp_path):
    from motioncue.cli import main

    r = CliRunner().invoke(main, ["evaluate", "--scenario", "c172_takeoff", "--scenario", "nope",
                                  "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "unknown scenario 'nope'" in r.output
    assert not (tmp_path / "o").exists()


def test_cli_json(tmp_path):
    from motioncue.cli import main

    r = CliRunner().invoke(main, ["evaluate", "--scenario", "c172_takeoff", "--duration", "2", "--json", "--no-plots",
                                  "--workers", "1", "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert [x["platform"] for x in rep["results"]] == ["none", "paper"]
    assert rep["results"] == json.loads((tmp_path / "o" / "evaluation.json").read_text())["results"]


def test_a_replayed_recording_scores_as_its_scenario(evaluation, tmp_path):
    """``--scenario replay:log.csv``: the recording of a flight scores as the scenario it recorded."""
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import fly, log_csv_text
    from motioncue.flight.selection import select_platform

    rep, _ = evaluation
    rig = select_platform(None)
    res = fly(SCENARIO, make_washout(load_washout_config(None), 1 / 120), rig.design, rig.platform,
              max_duration_s=CROP_S)
    log = tmp_path / "rec" / "log.csv"
    log.parent.mkdir()
    log.write_text(log_csv_text(res))
    from motioncue.config import config_dir

    again = run_evaluation([None], [str(config_dir() / "washout" / "classical.yaml")], [f"replay:{log}"],
                           tmp_path / "out", workers=1, max_duration_s=CROP_S, plots=False)
    a, b = again["results"][1], rep["results"][1]
    assert a["scenario"] == "replay-rec" and a["washout"] == b["washout"] == "classical"
    for ch in CHANNELS:     # the same motion (full precision); log.csv's times have 9 digits: dt to 1e-11
        x, y = a["channels"][ch]["nrmse"], b["channels"][ch]["nrmse"]
        assert (x is None and y is None) or x == pytest.approx(y, rel=1e-7), ch


def test_a_live_source_cannot_be_evaluated(tmp_path):
    with pytest.raises(ConfigError, match=r"--scenario flightgear:udp://127.0.0.1:5500: a live source cannot be "
                                          r"evaluated"):
        run_evaluation(scenarios=["flightgear:udp://127.0.0.1:5500"], out_dir=tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_cli_source_of_a_live_simulator_is_refused_naming_it(tmp_path):
    from click.testing import CliRunner

    from motioncue.cli import main

    res = CliRunner().invoke(main, ["evaluate", "--source", "flightgear:udp://127.0.0.1:5500", "--out",
                                    str(tmp_path / "never")])
    assert res.exit_code != 0 and "a live source cannot be evaluated" in (res.output + str(res.exception))
    assert not (tmp_path / "never").exists()
