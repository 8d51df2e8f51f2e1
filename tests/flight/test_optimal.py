"""The offline optimum in the product: ``--washout optimal`` resolved per profile, evaluate's gap_closed,
``fly --washout optimal`` (solve once, cached, replayed through the chain), refusal of a live source."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from motioncue.cli import main
from motioncue.config import config_dir
from motioncue.errors import ConfigError
from motioncue.flight.evaluate import gap_closed, gap_table
from motioncue.flight.selection import profile_word_path, select_washouts

SCENARIO = "c172_takeoff"
CROP_S = 3.0


@pytest.fixture(scope="module")
def motion():
    from motioncue.cueing.fdm import RecordedFlight

    return RecordedFlight.record(SCENARIO, max_duration_s=CROP_S)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("MOTIONCUE_CACHE_DIR", str(d))
    return d


# ----------------------------------------------------------------------------- the bare words
def test_the_bare_words_mean_the_platforms_own_files():
    c = config_dir().resolve()
    assert profile_word_path("optimal", "full-size") == str(c / "platforms" / "full-size" / "optimal.yaml")
    assert profile_word_path("mpc", "full-size") == str(c / "platforms" / "full-size" / "mpc.yaml")
    assert profile_word_path("classical", "full-size") == str(c / "platforms" / "full-size" / "washout.yaml")
    assert profile_word_path("optimal", "paper") == str(c / "washout" / "optimal.yaml")
    assert profile_word_path("mpc", None) == str(c / "washout" / "mpc.yaml")
    assert profile_word_path("classical", "paper") == str(c / "washout" / "classical.yaml")
    w = select_washouts(["classical", "optimal"], platforms=["paper", "full-size"])
    assert [x.name for x in w] == ["classical", "optimal"]
    assert w[1].for_platform("full-size").load().algorithm == "optimal"
    assert w[1].for_platform("paper").path == str(c / "washout" / "optimal.yaml")
    with pytest.raises(ConfigError, match=r"unknown washout word 'best'"):
        profile_word_path("best", "paper")


def test_the_shipped_optimal_files_are_their_mpc_files_but_for_the_algorithm():
    """The optimum bounds the MPC with the same perception models, constraints and other weights (the files
    say so); only how the channels' errors are weighed (the score_* keys), how far it sees (a horizon at
    least the MPC's) and how the MPC predicts the aircraft (the optimum knows it: only the lead is shared)
    may differ."""
    import yaml

    for mpc, opt in ((config_dir() / "washout" / "mpc.yaml", config_dir() / "washout" / "optimal.yaml"),
                     (config_dir() / "platforms" / "full-size" / "mpc.yaml",
                      config_dir() / "platforms" / "full-size" / "optimal.yaml")):
        a, b = yaml.safe_load(mpc.read_text()), yaml.safe_load(opt.read_text())
        assert a.pop("algorithm") == "mpc" and b.pop("algorithm") == "optimal"
        assert isinstance(b.pop("score_weights"), bool)
        assert b.pop("score_channel_weights", "mpc") in ("mpc", "equal")
        assert b.pop("horizon_s") >= a.pop("horizon_s")
        assert b.pop("step_s") > 0 and a.pop("step_s") > 0
        assert a.pop("predictor").get("lead_s") == b.pop("predictor").get("lead_s")
        assert a == b, opt


def test_equal_channel_weights_drop_the_mpcs_channel_multipliers(motion):
    """score_channel_weights: equal: each channel's perceived weight is the score's factor alone (no 30 on
    pitch): the mpc variant's weights over the equal ones are the MPC's channel weights."""
    from motioncue.cueing.washout import load_washout_config
    from motioncue.cueing.washout.optimal import OptimalWashout
    from motioncue.rig import load_rig

    pl = load_rig(platform="paper").platform
    base = load_washout_config(profile_word_path("optimal", "paper"))
    eq = OptimalWashout(base, motion.dt_s, pl)
    eq.set_future(motion)
    mp = OptimalWashout(base.model_copy(update={"score_channel_weights": "mpc"}), motion.dt_s, pl)
    mp.set_future(motion)
    np.testing.assert_allclose(np.diag(mp.Wy0) / np.diag(eq.Wy0), base.weights.perceived.array(), rtol=1e-12)
    assert base.weights.perceived.rate_pitch == 30.0       # the multiplier the equal weights leave out


# ----------------------------------------------------------------------------- gap_closed
def _row(w, algo, s, v):
    return {"platform": "rig", "washout": w, "algorithm": algo, "scenario": s, "mean_nrmse": v}


def test_gap_closed_per_scenario_and_mean():
    rows = [_row("classical", "classical", "a", 0.9), _row("mpc", "mpc", "a", 0.8), _row("optimal", "optimal", "a", 0.5),
            _row("classical", "classical", "b", 0.7), _row("mpc", "mpc", "b", 0.75), _row("optimal", "optimal", "b", 0.6),
            _row("classical", "classical", "c", 0.6), _row("mpc", "mpc", "c", 0.6), _row("optimal", "optimal", "c", 0.6),
            {"platform": "none", "washout": "none", "scenario": "a", "mean_nrmse": 1.0}]
    g = gap_closed(rows, ["classical", "mpc", "optimal"])["rig"]
    assert g["classical"] == "classical" and g["optimal"] == "optimal"
    m = g["washouts"]["mpc"]
    assert m["scenarios"]["a"] == pytest.approx(0.1 / 0.4)
    assert m["scenarios"]["b"] == pytest.approx(-0.05 / 0.1)
    assert m["scenarios"]["c"] is None               # no gap to close: the ratio would measure noise
    assert m["mean"] == pytest.approx((0.25 - 0.5) / 2)
    assert g["washouts"]["optimal"]["mean"] == pytest.approx(1.0)
    assert g["washouts"]["classical"]["mean"] == pytest.approx(0.0)
    assert rows[1]["gap_closed"] == pytest.approx(0.25)         # and on the row itself
    text = "\n".join(gap_table({"rig": g}))
    assert "| mpc | 25% | -50% | - | -13% |" in text          # -0.125 (binary: just below) -> -13 %
    # without an optimum (or a classical) in the run there is no gap to measure
    assert gap_closed([r for r in rows if r["washout"] != "optimal"], ["classical", "mpc"]) == {}


# ----------------------------------------------------------------------------- the precomputed replay
def test_the_precomputed_washout_follows_its_flight_and_fades_on_another(tmp_path):
    from motioncue.cueing.washout.precomputed import PrecomputedConfig, PrecomputedWashout, write_poses

    rng = np.random.default_rng(3)
    n = 50
    inputs = rng.normal(size=(n, 6))
    poses = rng.normal(scale=0.01, size=(n, 6))
    f = write_poses(tmp_path / "p.npz", poses, inputs, 1 / 120)
    w = PrecomputedWashout(PrecomputedConfig(poses=str(f)), 1 / 120)
    for k in range(10):
        assert np.array_equal(w.step(inputs[k, :3], inputs[k, 3:]), poses[k])
    # a sample the transport dropped (11): found again by its input
    assert np.array_equal(w.step(inputs[12, :3], inputs[12, 3:]), poses[12]) and w.resyncs == 1
    # an input that is not in the flight: a first-order fade to neutral, counted
    p0 = poses[12].copy()
    out = w.step(np.array([9.0, 9.0, 9.0]), np.zeros(3)).copy()
    a = 1 - np.exp(-(1 / 120) / 1.0)
    assert np.allclose(out, (1 - a) * p0) and w.mismatches == 1
    with pytest.raises(ConfigError, match=r"washout\.poses: .* was computed at dt 0\.008333.* the flight runs at 0\.01 s"):
        PrecomputedWashout(PrecomputedConfig(poses=str(f)), 0.01)
    with pytest.raises(ConfigError, match=r"washout\.poses: a precomputed washout needs its \.npz file"):
        PrecomputedWashout(PrecomputedConfig(), 1 / 120)


def test_prepared_flight_is_the_optimal_washout_in_the_chain_and_is_cached(motion, cache, monkeypatch):
    """The chain flown with the replayed poses is the chain flown with the optimal washout itself (its plan
    never reads the platform back); the second preparation takes the cache and never solves."""
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight import optimal
    from motioncue.flight.inprocess import fly
    from motioncue.rig import load_rig

    rig = load_rig(platform="paper")
    cfg = load_washout_config(profile_word_path("optimal", "paper"))
    prep = optimal.prepare(motion, cfg, rig)
    assert not prep.cache_hit and prep.solve_s > 0 and prep.counts["failures"] == 0
    assert prep.counts["solves"] == pytest.approx(len(motion.states) / 3, abs=1)   # 40 Hz at 120 Hz
    direct = make_washout(cfg, motion.dt_s, rig.platform)
    direct.set_future(motion)
    a = fly(motion, direct, rig.design, rig.platform)
    b = fly(motion, make_washout(prep.config, motion.dt_s, rig.platform), rig.design, rig.platform)
    assert np.array_equal(a.pose_req, b.pose_req) and np.array_equal(a.leg_true_ctrl, b.leg_true_ctrl)
    assert np.abs(a.pose_req).max() > 1e-3             # it moved: the comparison is not of two rests

    def no_solve(*args, **kw):
        raise AssertionError("solved again although the cache holds this flight")

    monkeypatch.setattr(optimal, "solve", no_solve)
    again = optimal.prepare(motion, cfg, rig)
    assert again.cache_hit and again.config.poses == prep.config.poses and again.solve_s == 0.0
    # another configuration is another key: it is solved (here: refused by the patched solve)
    other = load_washout_config(profile_word_path("optimal", "paper"), overrides=["horizon_s=3.0"])
    with pytest.raises(AssertionError, match="solved again"):
        optimal.prepare(motion, other, rig)


# ----------------------------------------------------------------------------- fly --washout optimal
@pytest.mark.parametrize("platform", ["paper", "full-size"])
def test_fly_optimal_fast_has_no_limit_violations_and_caches(platform, cache, tmp_path):
    args = ["fly", SCENARIO, "--washout", "optimal", "--platform", platform, "--fast", "--duration", str(CROP_S),
            "--no-plots", "--json", "--out", str(tmp_path / "out")]
    res = CliRunner().invoke(main, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    assert s["limit_violations"] == 0 and s["duration_s"] >= CROP_S - 0.01
    assert s["optimal"]["cache_hit"] is False and s["optimal"]["failures"] == 0
    assert s["max_stroke_usage"] > 0.0                     # it moved
    assert list(cache.glob(f"{SCENARIO}_{platform}_*.npz")) != []
    res = CliRunner().invoke(main, args, catch_exceptions=False)
    s2 = json.loads(res.stdout.strip().splitlines()[-1])
    assert s2["optimal"]["cache_hit"] is True and s2["optimal"]["solve_s"] == 0.0
    assert s2["limit_violations"] == 0 and s2["max_stroke_usage"] == s["max_stroke_usage"]


LIVE = ["flightgear:udp://127.0.0.1:5550", "xplane:udp://127.0.0.1:49000", "zenoh"]


@pytest.mark.parametrize("spec", LIVE)
def test_a_live_source_is_refused_saying_why(spec):
    from motioncue.cueing.sources import parse_source
    from motioncue.flight.optimal import refuse_live

    with pytest.raises(ConfigError, match=rf"--washout optimal: --source {spec} is live: the optimum needs the whole "
                                          r"flight before its first sample, and a live simulator's future is not known"):
        refuse_live(parse_source(spec))
    # fly refuses it before anything runs, with the same reason (with or without --fast)
    for fast in ([], ["--fast"]):
        res = CliRunner().invoke(main, ["fly", "--washout", "optimal", "--source", spec, *fast])
        assert res.exit_code != 0
        assert "is live: the optimum needs the whole flight" in res.output


def test_known_sources_are_not_refused():
    from motioncue.cueing.sources import parse_source
    from motioncue.flight.optimal import refuse_live

    refuse_live(None)
    refuse_live(parse_source("jsbsim:c172_takeoff"))
    refuse_live(parse_source("replay:some/log.csv"))


def test_score_weights_are_the_flights_own_perceived_cue(motion):
    """score_weights: each channel's perceived weight times mean(m)/m, m = max(rms/threshold, floor)^2, with
    the aircraft's perceived RMS over the flight; oracle: evaluate's perception filters (perception.perceive)."""
    from motioncue.cueing.perception import load_perception, perceive
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.rig import load_rig
    from motioncue.stewart.frames import body_to_platform

    rig = load_rig(platform="paper")
    cfg = load_washout_config(profile_word_path("optimal", "paper"))
    assert cfg.score_weights
    w = make_washout(cfg, motion.dt_s, rig.platform)
    w.set_future(motion)
    pc = load_perception(cfg.perception)
    f = body_to_platform(np.array([s.f_pilot_body_mps2 for s in motion.states])) - [0.0, 0.0, cfg.g_mps2]
    om = body_to_platform(np.array([s.omega_body_rad_s for s in motion.states]))
    pf, pw = perceive(pc, f, om, motion.dt_s)
    rms = np.sqrt(np.mean(np.column_stack([pf, pw]) ** 2, axis=0))
    thr = np.array([pc.threshold_specific_force_mps2.x, pc.threshold_specific_force_mps2.y,
                    pc.threshold_specific_force_mps2.z] + list(np.deg2rad([pc.threshold_rate_deg_s.roll,
                                                                           pc.threshold_rate_deg_s.pitch,
                                                                           pc.threshold_rate_deg_s.yaw])))
    m = np.maximum(rms / thr, cfg.score_floor) ** 2
    assert np.allclose(w.score_factors, m.mean() / m, rtol=0.03)
    assert cfg.score_channel_weights == "equal"      # the paper's: every channel alike, as the score
    assert np.allclose(np.diag(w.Wy0), 1.0 / thr ** 2 * w.score_factors, rtol=1e-12)
    off = make_washout(load_washout_config(profile_word_path("optimal", "full-size")), motion.dt_s,
                       load_rig(platform="full-size").platform)
    off.set_future(motion)
    assert not off.cfg.score_weights and not hasattr(off, "score_factors")


def test_the_cache_key_covers_every_part_of_the_mpc_and_the_layered_perception(monkeypatch):
    """A change in any module of the MPC package, or in config/perception.yaml (which a profile's
    partial perception file is layered over), must invalidate the cached optimum."""
    from pathlib import Path

    import motioncue.cueing.washout.mpc as mpc
    import motioncue.flight.optimal as opt
    from motioncue.cueing.washout import load_washout_config
    from motioncue.rig import load_rig

    seen = []
    real = opt._file_bytes
    monkeypatch.setattr(opt, "_file_bytes", lambda paths: seen.extend(Path(p) for p in paths if p) or real(paths))
    rig = load_rig(platform="full-size")
    cfg = load_washout_config(profile_word_path("optimal", "full-size"))
    opt.cache_key(np.zeros((3, 6)), 1 / 120, rig, cfg)
    parts = sorted(Path(mpc.__file__).parent.glob("*.py"))
    assert len(parts) >= 5 and all(p in seen for p in parts)
    assert (config_dir() / "perception.yaml") in seen and rig.profile.perception_path in seen
