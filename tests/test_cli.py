import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from motioncue.cli import main


def run(*args):
    res = CliRunner().invoke(main, list(args), catch_exceptions=False)
    return res


def test_every_subcommand_has_help():
    res = run("--help")
    assert res.exit_code == 0
    names = [l.split()[0] for l in res.output.split("Commands:")[1].strip().splitlines() if l.strip()]
    assert {"design", "ik", "fk", "paper"} <= set(names)
    for n in names:
        r = run(n, "--help")
        assert r.exit_code == 0 and "Usage" in r.output


def test_design_json_contract(dsg):
    res = run("design", "--json")
    assert res.exit_code == 0
    d = json.loads(res.output)
    for k in ("rank_eq17", "eigenvector_strategy", "eigenvalues_requested", "eigenvalues_achieved", "cond_V", "K",
              "K_discrete", "sample_rate_hz"):
        assert k in d
    assert d["rank_eq17"] == 18 and d["eigenvector_strategy"] == "decoupled" and d["sample_rate_hz"] == 1000.0
    assert np.shape(d["K"]) == (6, 18) and np.shape(d["K_discrete"]) == (6, 18)
    # the values, not only the shapes: the shipped poles -4, -6, -8 per leg, achieved by the running loop
    req = sorted(tuple(e) for e in d["eigenvalues_requested"])
    assert req == sorted([(p, 0.0) for p in (-4.0, -6.0, -8.0) for _ in range(6)])
    ach = np.array(sorted(tuple(e) for e in d["eigenvalues_achieved"]))
    assert np.max(np.abs(ach - np.array(req))) < 1e-6
    # K in the model file's units (V per mm): the SI gain times 1e-3, and it places the poles
    assert np.allclose(d["K"], dsg.K_continuous * 1e-3, rtol=1e-12, atol=0)
    assert np.allclose(d["K_discrete"], dsg.K_discrete * 1e-3, rtol=1e-12, atol=0)
    assert d["cond_V"] == pytest.approx(dsg.assignment.cond_V, rel=1e-9)
    assert d["leg_coupling"] < 1e-9 and d["voltage_limit_v"] == 12.0


def test_design_bad_config_names_key_and_file(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("poles_per_output_rad_s: [-4, -6, 8]\n")
    res = CliRunner().invoke(main, ["design", "--config", str(p)])
    assert res.exit_code == 2
    assert "controller.poles_per_output_rad_s" in res.output and "c.yaml" in res.output


def test_ik_json_contract_and_fk_round_trip(tmp_path, oracle):
    res = run("ik", "--json", "--pose", "0.01", "-0.02", "0.03", "0.05", "-0.04", "0.1")
    d = json.loads(res.output)
    g = d["geometry"]
    for k in ("base_radius_m", "platform_radius_m", "lambda_f_rad", "lambda_m_rad", "base_joints_m", "platform_joints_m", "neutral_pose"):
        assert k in g
    assert np.shape(g["base_joints_m"]) == (6, 3) and len(g["neutral_pose"]) == 6
    assert np.allclose(g["base_joints_m"], oracle.F, atol=1e-15) and np.allclose(g["platform_joints_m"], oracle.M, atol=1e-15)
    assert g["neutral_pose"] == [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
    r = d["results"][0]
    assert r["reachable"] is True and r["violations"] == [] and len(r["lengths_m"]) == 6
    pose = oracle.neutral + [0.01, -0.02, 0.03, 0.05, -0.04, 0.1]
    assert np.allclose(r["lengths_m"], oracle.lengths(pose)[0], atol=1e-12)     # the independent IK
    fk = json.loads(run("fk", "--json", *map(str, r["lengths_m"])).output)
    assert np.allclose(fk["pose"], [0.01, -0.02, 0.03, 0.05, -0.04, 0.1], atol=1e-9)
    assert fk["residual_m"] < 1e-9
    # absolute pose of the neutral = zero offset
    ab = json.loads(run("ik", "--json", "--absolute", "--pose", *map(str, g["neutral_pose"])).output)
    assert np.allclose(ab["results"][0]["lengths_m"], g["neutral_lengths_m"])


def test_ik_csv_and_unreachable(tmp_path, oracle):
    p = tmp_path / "p.csv"
    p.write_text("x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n0,0,0,0,0,0\n0,0,0.5,0,0,0\n0,0,0,0,0,0.3\n")
    d = json.loads(run("ik", "--json", "--poses", str(p)).output)
    assert [r["reachable"] for r in d["results"]] == [True, False, True]
    assert "stroke" in d["results"][1]["violations"]
    for r, off in zip(d["results"], ([0] * 6, [0, 0, 0.5, 0, 0, 0], [0, 0, 0, 0, 0, 0.3])):
        assert np.allclose(r["lengths_m"], oracle.lengths(oracle.neutral + off)[0], atol=1e-12)
    bad = tmp_path / "b.csv"
    bad.write_text("x_m,y_m\n0,0\n")
    res = CliRunner().invoke(main, ["ik", "--json", "--poses", str(bad)])
    assert res.exit_code == 2 and "missing column(s) z_m" in res.output
    nan = tmp_path / "n.csv"
    nan.write_text("x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n0,0,0,0,0,0\n0,0,0,nan,0,0\n")
    res = CliRunner().invoke(main, ["ik", "--poses", str(nan)])     # the text form too: no traceback
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert "UNREACHABLE" not in lines[0] and "nan nan nan nan nan nan" in lines[1]
    assert "not a pose: a value is not finite" in lines[1]


def test_console_script_installed():
    out = subprocess.run([sys.executable, "-m", "motioncue", "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "motion cueing" in out.stdout


def test_fly_refuses_options_that_do_not_apply_before_anything_flies(tmp_path):
    """--stage-logs keeps the zenoh processes' logs: an in-process run has none; --transport needs --fast."""
    res = CliRunner().invoke(main, ["fly", "--fast", "--stage-logs", str(tmp_path / "logs"), "--out",
                                    str(tmp_path / "out")])
    assert res.exit_code != 0 and "--stage-logs only applies over zenoh" in res.output
    res = CliRunner().invoke(main, ["fly", "--transport", "zenoh", "--out", str(tmp_path / "out")])
    assert res.exit_code != 0 and "--transport only applies with --fast" in res.output
    assert not (tmp_path / "out").exists() and not (tmp_path / "logs").exists()


def test_washout_command_plans_the_mpc_against_the_named_platform(tmp_path):
    """``washout --platform full-size`` builds the MPC on the full-size rig, not the paper's.

    Issue 24: the command built every MPC on the paper rig, so its output on full-size was byte-identical
    to --platform paper. The oracle (tests/_support/oracle.py, from the geometry YAML and the linear
    model only) judges the plans: the full-size plan of a sustained 3 m/s^2 surge stays inside the
    full-size rig's static limits and needs far more than the paper rig's 12 V hold-voltage budget.
    """
    from _support.oracle import Oracle
    from motioncue.config import project_dir
    from motioncue.rig import load_rig

    inp = tmp_path / "in.csv"
    lines = ["t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s"]
    lines += [f"{k / 120:.6f},{3.0 if k > 60 else 0.0},0,-9.80665,0,0,0" for k in range(480)]
    inp.write_text("\n".join(lines) + "\n")
    mpc = str(project_dir() / "config" / "platforms" / "full-size" / "mpc.yaml")
    out = {}
    for name in ("paper", "full-size"):
        res = run("washout", str(inp), "-o", str(tmp_path / f"{name}.csv"), "--platform", name, "--washout", mpc)
        assert res.exit_code == 0, res.output
        # the file's look-ahead has no flight model here: said, and every solve (160 of 480 samples) split
        assert "no flight model to fly ahead: its 160 solves predicted as split" in res.output
        out[name] = np.loadtxt(tmp_path / f"{name}.csv", delimiter=",", skiprows=1)[:, 1:]
    res = run("washout", str(inp), "-o", str(tmp_path / "default.csv"), "--washout", mpc)
    assert res.exit_code == 0, res.output
    assert (tmp_path / "default.csv").read_bytes() == (tmp_path / "paper.csv").read_bytes()   # default: paper
    assert np.max(np.abs(out["full-size"][:, 0])) > 10 * np.max(np.abs(out["paper"][:, 0]))   # surge: 0.19 m vs 11 mm
    judged = {}
    for name in ("paper", "full-size"):
        rg = load_rig(None, name)
        o = Oracle.of(rg.platform, rg.design.model, rg.design.config.voltage_limit_v)
        judged[name] = {plan: {k: float(v.min()) for k, v in o.slacks(o.neutral + out[plan], False).items()}
                        for plan in out}
    assert min(judged["full-size"]["full-size"].values()) > 0, judged["full-size"]
    assert min(judged["paper"]["paper"].values()) > 0, judged["paper"]
    assert judged["paper"]["full-size"]["hold_voltage"] < -12.0, judged["paper"]   # > 2x the paper's 12 V


_REFUSED = ["737_cruise_steady_turn_simplex", "kml_output", "plotfile", "unitconversions"]


def test_scenarios_all_lists_only_scripts_that_fly_with_aircraft_and_duration():
    res = run("scenarios", "--all", "--json")
    assert res.exit_code == 0
    d = {s["name"]: s for s in json.loads(res.stdout)}
    assert not set(_REFUSED) & set(d)
    assert (d["c1723"]["aircraft"], d["c1723"]["duration_s"]) == ("c172x", 200.0)
    assert (d["c172_takeoff"]["aircraft"], d["c172_takeoff"]["duration_s"]) == ("c172x", 60.0)
    res = run("scenarios", "--all")
    rows = {l.split()[0]: l.split()[1:4] for l in res.stdout.splitlines()}
    assert not set(_REFUSED) & set(rows)
    assert rows["c1723"] == ["c172x", "200", "s"] and rows["b737_turn_turbulence"] == ["737", "60", "s"]
    assert f"left out 4 script(s) that cannot fly: {', '.join(_REFUSED)}" in res.stderr


@pytest.mark.parametrize("name,why", [("737_cruise_steady_turn_simplex", r"event 'Trim' sets simulation/do_simplex_trim"),
                                      ("kml_output", r"not a flight script: its root element is <output>")])
def test_fly_refuses_a_script_that_cannot_fly_and_writes_nothing(tmp_path, name, why):
    import re

    res = run("fly", name, "--fast", "--platform", "paper", "--duration", "5", "--out", str(tmp_path / "o"))
    assert res.exit_code == 2
    assert re.search(rf"motioncue: error: scenario '{name}' \(.*{name}\.xml\) cannot fly: {why}", res.stderr)
    assert not (tmp_path / "o").exists()
