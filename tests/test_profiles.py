"""Platform profiles (config/platforms/), their resolution, and ``motioncue model``."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from motioncue.cli import main
from motioncue.config import config_dir
from motioncue.errors import ConfigError
from motioncue.rig import load_design, load_rig, platform_for, resolve_profile

G = 9.80665
D2R = np.pi / 180
PROFILES = config_dir() / "platforms"


@pytest.fixture(scope="module")
def full_size():
    return load_rig(platform="full-size")


def run(*args):
    res = CliRunner().invoke(main, list(args), catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res


# ----------------------------------------------------------------------------- the paper profile
def test_paper_profile_is_config_s_own_files_and_holds_no_copies():
    from motioncue.rig import load_profile

    prof = load_profile(PROFILES / "paper")
    for key, name in (("platform", "platform.yaml"), ("model", "platform_model.yaml"),
                      ("controller", "controller.yaml"), ("perception", "perception.yaml")):
        assert getattr(prof, f"{key}_path").resolve() == (config_dir() / name).resolve(), key
    assert sorted(p.name for p in (PROFILES / "paper").iterdir()) == ["profile.yaml"]


def test_a_profile_s_perception_holds_only_what_differs(tmp_path):
    """full-size/perception.yaml sets the head position; every other key is config/perception.yaml's."""
    from motioncue.cueing.perception import load_perception

    base, fs = load_perception(), load_perception(PROFILES / "full-size" / "perception.yaml")
    assert tuple(fs.head_position_m) == (0.0, 0.0, 1.1) != tuple(base.head_position_m)
    assert fs.model_dump(exclude={"head_position_m"}) == base.model_dump(exclude={"head_position_m"})
    bad = tmp_path / "p.yaml"
    bad.write_text("canal: {tau_a_s: -1.0}\n")
    with pytest.raises(Exception, match=r"canal\.tau_a_s.*p\.yaml"):
        load_perception(bad)


def test_paper_profile_is_the_legacy_assembly(dsg, platform):
    r = load_rig(platform="paper")
    assert r.name == "paper" and r.plant_kind == "linear" and r.physical is None
    assert np.array_equal(r.design.K, dsg.K)
    assert np.array_equal(r.platform.neutral_lengths_m, platform.neutral_lengths_m)
    assert np.array_equal(r.platform.hold_gain, platform.hold_gain)
    assert r.platform.hold_voltage_limit_v == platform.hold_voltage_limit_v
    assert r.design.model.u0_v is None and r.platform.speed_voltage_map is None
    assert load_rig().name == "paper"                    # the Python API's default


def test_resolve_profile_by_name_folder_file_and_legacy_geometry(tmp_path):
    for spec in ("full-size", PROFILES / "full-size", PROFILES / "full-size" / "profile.yaml"):
        prof, geo = resolve_profile(spec)
        assert prof.name == "full-size" and prof.plant == "nonlinear" and geo is None
    legacy = tmp_path / "my_platform.yaml"
    legacy.write_text((config_dir() / "platform.yaml").read_text())
    prof, geo = resolve_profile(str(legacy))
    assert prof.name == "paper" and geo == legacy
    r = load_rig(platform=str(legacy))
    assert r.platform.source == str(legacy)
    with pytest.raises(ConfigError, match=r"--platform: no profile named 'nope' \(shipped: full-size, paper\)"):
        resolve_profile("nope")


def test_profile_file_errors_name_key_and_file(tmp_path):
    shutil.copytree(PROFILES / "full-size", tmp_path / "fs")
    p = tmp_path / "fs" / "profile.yaml"
    d = yaml.safe_load(p.read_text())
    d["model"] = "model.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match=r"profile: .*exactly one of model .*and physics.*profile\.yaml"):
        resolve_profile(tmp_path / "fs")
    d.pop("model")
    d["physics"] = "missing.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match=r"profile\.physics: file not found: .*missing\.yaml.*profile\.yaml"):
        resolve_profile(tmp_path / "fs")


def _edited_full_size(tmp_path, fname, key_path, value):
    shutil.copytree(PROFILES / "full-size", tmp_path / "fs")
    f = tmp_path / "fs" / fname
    d = yaml.safe_load(f.read_text())
    node = d
    for k in key_path[:-1]:
        node = node[k]
    node[key_path[-1]] = value
    f.write_text(yaml.safe_dump(d))
    return tmp_path / "fs"


def test_controller_voltage_above_the_actuators_refused(tmp_path):
    prof = _edited_full_size(tmp_path, "controller.yaml", ["voltage_limit_v"], 400.0)
    with pytest.raises(ConfigError, match=r"controller\.voltage_limit_v: 400\.0 V exceeds the actuators' voltage_limit_v "
                                          r"320\.0 V .*controller\.yaml"):
        load_rig(platform=str(prof))


def test_unphysical_full_size_refused_before_anything_moves(tmp_path):
    prof = _edited_full_size(tmp_path, "physics.yaml", ["payload", "mass_kg"], -1000.0)
    res = CliRunner().invoke(main, ["fly", "--fast", "--platform", str(prof), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "physics.payload.mass_kg" in res.output and "physics.yaml" in res.output
    assert not (tmp_path / "out").exists()
    prof2 = _edited_full_size(tmp_path / "b", "platform.yaml", ["neutral_pose"], [0, 0, 1.2, 0, 0, 0])
    with pytest.raises(ConfigError, match=r"platform\.neutral_pose: leg 1 needs .* outside its stroke.*platform\.yaml"):
        load_rig(platform=str(prof2))


def test_joint_pair_form_equals_the_circle_form(tmp_path):
    from motioncue.config import load
    from motioncue.stewart.geometry import GeometryConfig

    g = load(GeometryConfig, PROFILES / "full-size" / "platform.yaml", prefix="platform")
    assert g.base_radius_m == pytest.approx(np.hypot(0.7874, 0.1016), rel=1e-15)
    assert g.lambda_f_deg == pytest.approx(np.degrees(np.arctan2(0.1016, 0.7874)), rel=1e-15)
    assert g.platform_radius_m == pytest.approx(np.hypot(0.5715, 0.1016), rel=1e-15)
    # each base joint lies 0.1016 m to the side of its pair centre at 0.7874 m (the data sheet's form)
    r = load_rig(platform="full-size")
    F = r.platform.joints.base_joints_m
    centre = np.deg2rad(60.0)
    u = np.array([np.cos(centre), np.sin(centre), 0.0])
    for j in (0, 1):
        assert F[j] @ u == pytest.approx(0.7874, abs=1e-12)
        assert abs(np.cross(u, F[j])[2]) == pytest.approx(0.1016, abs=1e-12)
    # the MBC's configured neutral leg length, 0.881 m, to 1 mm
    assert np.allclose(r.platform.neutral_lengths_m, 0.881, atol=1e-3)
    data = yaml.safe_load((PROFILES / "full-size" / "platform.yaml").read_text())
    bad = dict(data)
    bad.pop("platform_joint_half_spacing_m")
    f = tmp_path / "g.yaml"
    f.write_text(yaml.safe_dump(bad))
    with pytest.raises(ConfigError, match=r"platform: .*joint-pair form needs all of .* got only.*g\.yaml"):
        load(GeometryConfig, f, prefix="platform")
    both = dict(data, base_radius_m=0.8)
    f.write_text(yaml.safe_dump(both))
    with pytest.raises(ConfigError, match=r"either as joint pairs or as base_radius_m, not both.*g\.yaml"):
        load(GeometryConfig, f, prefix="platform")


# ----------------------------------------------------------------------------- motioncue model
#: the data sheet (shared/reference/platforms.md): excursions (m, rad), accelerations (m/s^2, rad/s^2)
EXCURSION = {"surge": (-0.241, 0.259), "sway": (-0.259, 0.259), "heave": (-0.178, 0.178),
             "roll": (-21 * D2R, 21 * D2R), "pitch": (-22 * D2R, 22 * D2R), "yaw": (-22 * D2R, 22 * D2R)}


def test_model_command_full_size_meets_the_data_sheet():
    rep = json.loads(run("model", "--platform", "full-size", "--json").output)
    assert rep["platform"] == "full-size" and rep["plant"] == "nonlinear" and rep["built_from_physics"]
    a = rep["accel_authority"]
    for ax, want in (("surge", 0.6 * G), ("sway", 0.6 * G), ("heave", 0.5 * G)):
        assert abs(a[ax] / want - 1) <= 0.30, (ax, a[ax] / G)
    # heave is cheaper down than up (the weight helps): the data sheet's -0.5 g / +0.7 g, heave positive down
    lo, hi = rep["accel_authority_range"]["heave"]
    assert -lo > hi and a["heave"] == hi
    for ax, (lo_ds, hi_ds) in EXCURSION.items():
        lo, hi = rep["reach"][ax]
        assert abs(lo / lo_ds - 1) <= 0.15 and abs(hi / hi_ds - 1) <= 0.15, (ax, lo, hi)
    assert rep["hold_voltage_v"]["neutral"] > 0
    assert all(m.keys() >= {"frequency_hz", "damping_ratio"} for m in rep["modes"])
    assert len(rep["modes"]) == 12                         # all real: back-EMF overdamps every leg mode
    assert any(m["damping_ratio"] == -1.0 for m in rep["modes"])    # and gravity tips it over, slowly
    assert rep["velocity_authority"]["surge"] == pytest.approx(0.5, rel=0.3)


def test_model_command_paper_reports_the_measured_figures():
    """shared/reference/platforms.md measured these on the paper's model independently."""
    rep = json.loads(run("model", "--platform", "paper", "--json").output)
    a, h = rep["accel_authority"], rep["hold_voltage_v"]
    assert a["surge"] == pytest.approx(0.041, abs=0.0005) and a["sway"] == pytest.approx(0.041, abs=0.0005)
    assert a["heave"] == pytest.approx(1.6, abs=0.01) and a["yaw"] == pytest.approx(0.54, abs=0.005)
    for ax, v in (("surge", 4.76), ("sway", 4.59), ("yaw", 0.66), ("roll", 0.15), ("heave", 0.22)):
        assert h[ax] == pytest.approx(v, abs=0.006), ax
    assert h["neutral"] == 0.0 and rep["velocity_authority"]["surge"] is None
    assert any(m["damping_ratio"] == -1.0 for m in rep["modes"])   # the printed model is open-loop unstable


def test_model_file_written_loads_back_as_the_same_model(tmp_path, full_size):
    from motioncue.control.model import load_model

    out = tmp_path / "m.yaml"
    rep = json.loads(run("model", "--platform", "full-size", "-o", str(out), "--json").output)
    assert rep["written"] == str(out)
    m = load_model(out)
    ref = full_size.design.model
    for k in ("A", "B", "C", "u0_v"):
        assert np.array_equal(getattr(m, k), getattr(ref, k)), k
    assert m.state_order == ref.state_order and m.length_scale_to_m == 1.0
    d = load_design(PROFILES / "full-size" / "controller.yaml", m)
    assert np.allclose(d.K, full_size.design.K, rtol=1e-12, atol=0)


# ----------------------------------------------------------------------------- command defaults
def test_fly_defaults_to_full_size_and_design_to_paper(tmp_path):
    rep = json.loads(run("design", "--json").output)
    assert rep["platform"] == "paper" and rep["voltage_limit_v"] == 12.0
    res = run("fly", "--fast", "--duration", "2", "--no-plots", "--json", "--out", str(tmp_path / "o"))
    s = json.loads(res.output.strip().splitlines()[-1])
    assert s["platform"] == "full-size" and s["voltage_limit_v"] == 320.0
    assert s["washout_config"] == "config/platforms/full-size/washout.yaml"
    rep = json.loads(run("design", "--platform", "full-size", "--json").output)
    assert rep["platform"] == "full-size" and rep["model_length_unit"] == "m"
    ik = json.loads(run("ik", "--json", "--platform", "full-size", "--pose", "0", "0", "0.1", "0", "0", "0").output)
    assert ik["platform"] == "full-size" and ik["results"][0]["reachable"]
    assert ik["results"][0]["lengths_m"][0] > 0.95
