"""Layered configuration (defaults <- partial file <- --set), strict types, and the schema's own description.

Issue 18.6: a washout YAML with only the keys it changes, ``--set KEY=VALUE``, partial live
updates, strict types with errors naming key, value and origin, ``motioncue config explain``
and ``check`` (the key table of docs/washout.md generated from the schema: tests/test_docs_generated.py).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from motioncue.cli import main
from motioncue.config import Layer, config_dir, describe, load_yaml, merge_layers, parse_set, validate
from motioncue.cueing.washout import load_washout_config
from motioncue.cueing.washout.classical import ClassicalConfig
from motioncue.errors import ConfigError

DEFAULT = config_dir() / "washout" / "classical.yaml"


def cli(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def leaves(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(leaves(v, key))
        else:
            out[key] = v
    return out


# ---------------------------------------------------------------- defaults and partial files
def test_schema_defaults_are_the_shipped_classical_file_which_sets_every_key():
    full = load_yaml(DEFAULT)
    # the shipped file validates on its own, without any default filled in
    assert validate(ClassicalConfig, full, DEFAULT) == ClassicalConfig()
    assert set(leaves(full)) == {d.key for d in describe(ClassicalConfig, ClassicalConfig())}


def test_a_partial_file_is_merged_over_the_defaults(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text("surge: {gain: 0.6}\nheave:\n  hp_break_rad_s: 0.8\n")
    cfg = load_washout_config(p)
    d = ClassicalConfig()
    assert cfg.surge.gain == 0.6 and cfg.heave.hp_break_rad_s == 0.8
    # every other key, including the siblings inside the sections, keeps its default
    got, want = leaves(cfg.model_dump()), leaves(d.model_dump())
    changed = {k for k in want if got[k] != want[k]}
    assert changed == {"surge.gain", "heave.hp_break_rad_s"}
    assert cfg.heave.limit_mps2 == 5.0 and cfg.sway.limit_mps2 == 3.0    # per-section defaults differ
    # an empty file is the defaults
    p.write_text("")
    assert load_washout_config(p) == d


def test_the_transport_file_is_complete_and_its_own():
    b = load_washout_config(config_dir() / "washout" / "transport.yaml")
    assert validate(ClassicalConfig, load_yaml(config_dir() / "washout" / "transport.yaml"), "t") == b
    assert b.sway.limit_mps2 == 2.0 and b != ClassicalConfig() and ClassicalConfig().sway.limit_mps2 == 3.0


# ---------------------------------------------------------------- strict types
@pytest.mark.parametrize("text, match", [
    ('surge: {gain: "0.6"}\n', r"washout\.surge\.gain: Input should be a valid number, got '0\.6' \(.*w\.yaml\)"),
    ('tilt: {enabled: "yes"}\n', r"washout\.tilt\.enabled: Input should be a valid boolean, got 'yes' \(.*w\.yaml\)"),
    ("surge: {gain: true}\n", r"washout\.surge\.gain: Input should be a valid number, got True \(.*w\.yaml\)"),
    ("tilt: {enabled: 1}\n", r"washout\.tilt\.enabled: Input should be a valid boolean, got 1 \(.*w\.yaml\)"),
    ("g_mps2: 9.81 m/s2\n", r"washout\.g_mps2: Input should be a valid number, got '9\.81 m/s2' \(.*w\.yaml\)"),
    ("surge: {gain: 2.5}\n", r"washout\.surge\.gain: Input should be less than or equal to 2, got 2\.5 \(.*w\.yaml\)"),
    ("surge: {gian: 0.5}\n", r"washout\.surge\.gian: unknown key \(.*w\.yaml\)"),
    ("surge: 0.5\n", r"washout\.surge: Input should be a valid dictionary.*got 0\.5 \(.*w\.yaml\)"),
])
def test_wrong_types_are_refused_naming_key_value_and_file(tmp_path, text, match):
    p = tmp_path / "w.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_washout_config(p)


def test_what_strict_mode_still_accepts(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("surge: {gain: 1}\ntilt: {enabled: no}\n")       # an int for a float, a YAML boolean
    cfg = load_washout_config(p)
    assert cfg.surge.gain == 1.0 and isinstance(cfg.surge.gain, float) and cfg.tilt.enabled is False


def test_strict_mode_on_the_other_config_files(tmp_path, dsg):
    from motioncue.cueing.perception import load_perception
    from motioncue.rig import platform_for

    def load_platform(path):
        return platform_for(dsg, path)

    text = (config_dir() / "platform.yaml").read_text()
    p = tmp_path / "p.yaml"
    p.write_text(text)
    assert load_platform(p).cfg.neutral_pose == (0.0, 0.0, 0.3, 0.0, 0.0, 0.0)   # a YAML list for a tuple
    p.write_text(text.replace("leg_diameter_m: 0.04", 'leg_diameter_m: "0.04"'))
    with pytest.raises(ConfigError, match=r"platform\.leg_diameter_m: Input should be a valid number, got '0\.04' \(.*p\.yaml\)"):
        load_platform(p)
    q = tmp_path / "q.yaml"
    q.write_text((config_dir() / "perception.yaml").read_text().replace("yaw: 2.6", "yaw: '2.6'"))
    with pytest.raises(ConfigError, match=r"perception\.threshold_rate_deg_s\.yaw: Input should be a valid number, got '2\.6'"):
        load_perception(q)


# ---------------------------------------------------------------- --set
def test_set_parses_dotted_keys_and_yaml_values():
    assert parse_set("surge.gain=0.6") == Layer({"surge": {"gain": 0.6}}, "--set surge.gain=0.6")
    assert parse_set("tilt.enabled=false").data == {"tilt": {"enabled": False}}
    assert parse_set('surge.gain="0.6"').data == {"surge": {"gain": "0.6"}}     # quoted: a string
    assert parse_set("a.b=[1, 2]").data == {"a": {"b": [1, 2]}}


@pytest.mark.parametrize("item, match", [
    ("surge.gain", r"--set 'surge\.gain': expected KEY=VALUE"),
    ("=0.6", r"--set '=0\.6': expected KEY=VALUE"),
    ("surge..gain=1", r"expected KEY=VALUE with a dotted key"),
    ("surge gain=1", r"expected KEY=VALUE with a dotted key"),
    ("surge.gain=[1, 2", r"--set 'surge\.gain=\[1, 2': the value is not valid YAML"),
])
def test_malformed_set_options_are_refused(item, match):
    with pytest.raises(ConfigError, match=match):
        parse_set(item)


def test_set_overrides_the_file_in_order_and_errors_name_the_option(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text("surge: {gain: 0.6}\nyaw: {gain: 0.1}\n")
    cfg = load_washout_config(p, overrides=["surge.gain=0.5", "tilt.enabled=false", "surge.gain=0.4"])
    assert cfg.surge.gain == 0.4 and cfg.tilt.enabled is False and cfg.yaw.gain == 0.1
    with pytest.raises(ConfigError, match=r"washout\.surge\.gain: Input should be a valid number, got '0\.6' "
                                          r"\(--set surge\.gain=\"0\.6\"\)"):
        load_washout_config(p, overrides=['surge.gain="0.6"'])
    with pytest.raises(ConfigError, match=r"washout\.surge\.bogus: unknown key \(--set surge\.bogus=1\)"):
        load_washout_config(p, overrides=["surge.bogus=1"])
    # the file's own mistakes still name the file, not the option that came after
    p.write_text('yaw: {gain: "0.1"}\n')
    with pytest.raises(ConfigError, match=r"washout\.yaw\.gain: .*got '0\.1' \(.*mine\.yaml\)"):
        load_washout_config(p, overrides=["surge.gain=0.5"])
    with pytest.raises(ConfigError, match=r"washout\.algorithm: unknown algorithm 'magic'.*\(--set algorithm=magic\)"):
        load_washout_config(None, overrides=["algorithm=magic"])


def test_a_partial_mpc_file_is_merged_over_the_shipped_mpc_file(tmp_path):
    """The MPC schema has required keys: its defaults are config/washout/mpc.yaml."""
    from motioncue.cueing.washout import default_config
    from motioncue.cueing.washout.mpc import MPCConfig

    shipped = validate(MPCConfig, load_yaml(config_dir() / "washout" / "mpc.yaml"), "mpc.yaml")
    assert default_config("mpc") == shipped
    p = tmp_path / "m.yaml"
    p.write_text("algorithm: mpc\nhorizon_s: 3.0\nweights: {perceived: {rate_yaw: 2.0}}\n")
    cfg = load_washout_config(p)
    assert isinstance(cfg, MPCConfig) and cfg.horizon_s == 3.0 and cfg.weights.perceived.rate_yaw == 2.0
    got, want = leaves(cfg.model_dump()), leaves(shipped.model_dump())
    assert {k for k in want if got[k] != want[k]} == {"horizon_s", "weights.perceived.rate_yaw"}
    # switching algorithm live: the new algorithm's defaults, not the classical keys in use
    live = load_washout_config("key", data={"algorithm": "mpc", "step_s": 0.2}, base=load_washout_config())
    assert isinstance(live, MPCConfig) and live.step_s == 0.2 and live.horizon_s == shipped.horizon_s
    with pytest.raises(ConfigError, match=r"washout\.surge: unknown key \(key\)"):
        load_washout_config("key", data={"algorithm": "mpc", "surge": {"gain": 0.5}})
    with pytest.raises(ConfigError, match=r"washout\.horizon_s: Input should be a valid number, got '3' \(--set horizon_s=\"3\"\)"):
        load_washout_config(p, overrides=['horizon_s="3"'])


def test_merge_layers_records_where_each_key_came_from():
    data, origins = merge_layers([Layer({"a": {"x": 1, "y": 2}, "b": 3}, "defaults"),
                                  Layer({"a": {"x": 5}}, "file"), Layer({"a": 7}, "--set a=7")])
    assert data == {"a": 7, "b": 3}
    assert origins[("a",)] == "--set a=7" and ("a", "x") not in origins and origins[("b",)] == "defaults"
    data, origins = merge_layers([Layer({"a": {"x": 1, "y": 2}}, "defaults"), Layer({"a": {"x": 5}}, "file")])
    assert data == {"a": {"x": 5, "y": 2}} and origins[("a", "x")] == "file" and origins[("a", "y")] == "defaults"


def test_a_partial_live_update_is_merged_over_the_configuration_in_use():
    in_use = load_washout_config(None, overrides=["tilt.enabled=false", "yaw.gain=0.1"])
    new = load_washout_config("motioncue/sim/config/washout", data={"surge": {"gain": 0.4}}, base=in_use)
    assert new.surge.gain == 0.4 and new.tilt.enabled is False and new.yaw.gain == 0.1
    with pytest.raises(ConfigError, match=r"washout\.surge\.gain: .*got '0\.4' \(motioncue/sim/config/washout\)"):
        load_washout_config("motioncue/sim/config/washout", data={"surge": {"gain": "0.4"}}, base=in_use)


class _Status:
    def __init__(self):
        self.sent = []

    def put(self, text):
        self.sent.append(json.loads(text))


def test_the_washout_stage_retunes_on_partial_documents_and_keeps_the_old_on_error(tmp_path):
    """The stage's retune step (no zenoh): partial over the config in use; the file reload re-applies --set."""
    from motioncue.cueing.washout import RetunableWashout
    from motioncue.service.node import NodeArgs
    from motioncue.service.stages.washout import WashoutNode

    node = WashoutNode(NodeArgs())
    f = tmp_path / "w.yaml"
    f.write_text("surge: {gain: 0.6}\n")
    sets = ("tilt.enabled=false",)
    wo = RetunableWashout(load_washout_config(f, overrides=sets), 1 / 120)
    st = _Status()
    node._retune(wo, "yaw: {gain: 0.2}\n", "motioncue/sim/config/washout", st, sets)
    assert st.sent[-1]["ok"] is True and wo.retunes == 1
    assert (wo.cfg.yaw.gain, wo.cfg.surge.gain, wo.cfg.tilt.enabled) == (0.2, 0.6, False)
    node._retune(wo, 'surge: {gain: "0.9"}\n', "motioncue/sim/config/washout", st, sets)
    assert st.sent[-1]["ok"] is False and "washout.surge.gain" in st.sent[-1]["error"]
    assert wo.retunes == 1 and wo.cfg.surge.gain == 0.6                 # the old one stays
    f.write_text("surge: {gain: 0.5}\n")                                # the file changed on disk
    node._retune(wo, None, f, st, sets)
    assert st.sent[-1]["ok"] is True
    # the yaw gain is the shipped default again (0.0 since the paper-rig retune of issue 15)
    assert (wo.cfg.surge.gain, wo.cfg.yaw.gain, wo.cfg.tilt.enabled) == (0.5, load_washout_config().yaw.gain, False)


# ---------------------------------------------------------------- the commands take --set
def test_washout_command_set_scales_the_surge_cue_linearly(tmp_path):
    """Without tilt and rotation the surge channel is linear: twice the gain, twice the excursion."""
    t = np.arange(0, 4, 1 / 120)
    fx = np.where((t > 0.5) & (t < 1.0), 0.8, 0.0)
    inp = tmp_path / "in.csv"
    inp.write_text("t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s\n"
                   + "".join(f"{a:.6f},{b},0,-9.80665,0,0,0\n" for a, b in zip(t, fx)))
    outs = []
    for gain in ("0.3", "0.6"):
        o = tmp_path / f"out{gain}.csv"
        res = cli("washout", str(inp), "-o", str(o), "--set", "tilt.enabled=false", "--set", f"surge.gain={gain}")
        assert res.exit_code == 0, res.output
        outs.append(np.loadtxt(o, delimiter=",", skiprows=1))
    a, b = outs
    assert np.max(np.abs(a[:, 1])) > 1e-3
    assert np.allclose(b[:, 1], 2 * a[:, 1], rtol=1e-7, atol=1e-12)     # the CSV holds 9 digits
    assert np.max(np.abs(a[:, 5])) == 0.0                              # no tilt: pitch stays at zero


def test_fly_fast_records_and_applies_set(tmp_path):
    out = tmp_path / "o"
    res = cli("fly", "--fast", "--json", "--no-plots", "--duration", "3", "--out", str(out),
              "--set", "surge.gain=0", "--set", "tilt.enabled=false")
    assert res.exit_code == 0, res.output
    s = json.loads(res.output.strip().splitlines()[-1])
    assert s["washout_overrides"] == ["surge.gain=0", "tilt.enabled=false"]


@pytest.mark.parametrize("cmd", [["fly", "--fast"], ["up"], ["stage", "washout"], ["evaluate"]])
def test_a_bad_set_stops_a_command_before_anything_starts(cmd):
    res = CliRunner().invoke(main, [*cmd, "--set", "surge.gian=0.5"])
    assert res.exit_code == 2
    assert "washout.surge.gian: unknown key (--set surge.gian=0.5)" in res.output


def test_evaluate_applies_set_over_every_washout_file(tmp_path):
    from motioncue.flight.evaluate import plan

    _, wos, _ = plan(None, [str(DEFAULT), str(config_dir() / "washout" / "transport.yaml")], None,
                     washout_set=["surge.gain=0.6"])
    assert [w.overrides for w in wos] == [("surge.gain=0.6",)] * 2
    a, b = (w.load() for w in wos)
    assert a.surge.gain == b.surge.gain == 0.6                             # the override on both
    assert a.sway.limit_mps2 == 3.0 and b.sway.limit_mps2 == 2.0           # the rest from each file


def test_set_is_refused_on_other_stages():
    res = CliRunner().invoke(main, ["stage", "plant", "--set", "surge.gain=0.5"])
    assert res.exit_code == 2 and "--set only applies to the washout stage" in res.output


# ---------------------------------------------------------------- config explain / check
def test_config_explain_washout_lists_every_key_with_unit_range_default_and_description():
    res = cli("config", "explain", "washout", "--json")
    assert res.exit_code == 0
    docs = {d["key"]: d for d in json.loads(res.output)}
    assert set(docs) == set(leaves(load_yaml(DEFAULT)))
    assert all(d["description"] for d in docs.values())
    g = docs["surge.gain"]
    assert (g["unit"], g["range"], g["default"]) == ("-", "0 <= x <= 2", 0.3)
    assert (docs["heave.limit_mps2"]["unit"], docs["heave.limit_mps2"]["range"], docs["heave.limit_mps2"]["default"]) \
        == ("m/s^2", "> 0", 5.0)
    assert docs["tilt.limit_deg"]["range"] == "0 < x < 45" and docs["tilt.limit_deg"]["unit"] == "deg"
    assert docs["tilt.rate_limit_deg_s"]["unit"] == "deg/s" and docs["yaw.hp_omega_rad_s"]["unit"] == "rad/s"
    assert docs["tilt.enabled"]["range"] == "true or false"
    assert docs["g_mps2"]["range"] == "9 < x < 10.5"
    # the text form carries the same
    text = cli("config", "explain", "washout").output
    assert "surge.gain" in text and "0 <= x <= 2" in text


def test_config_explain_ranges_follow_the_field_constraints():
    """An independent reading of the constraints: every range is what pydantic enforces at its edges."""
    for d in describe(ClassicalConfig, ClassicalConfig()):
        if not d.range.startswith((">", "0", "9")):
            continue
        section, _, key = d.key.rpartition(".")
        lo = d.range.split(" x ")[0] if " x " in d.range else None

        def ok(v):
            over = {section: {key: v}} if section else {key: v}
            try:
                load_washout_config("t", data=over)
                return True
            except ConfigError:
                return False
        if d.range.startswith("> "):
            edge = float(d.range[2:])
            assert not ok(edge) and ok(edge + 1e-6)
        elif d.range.startswith(">= "):
            edge = float(d.range[3:])
            assert ok(edge) and not ok(edge - 1e-6)
        elif lo is not None:
            a, op1 = float(lo.split()[0]), lo.split()[1]
            op2, b = d.range.split(" x ")[1].split()
            b = float(b)
            assert ok(a) == (op1 == "<="), d.key
            assert ok(b) == (op2 == "<="), d.key
            assert ok((a + b) / 2)


@pytest.mark.parametrize("kind", ["washout", "mpc", "controller", "platform", "perception", "platform_model"])
def test_config_explain_every_kind_describes_every_key(kind):
    docs = json.loads(cli("config", "explain", kind, "--json").output)
    assert docs and [d["key"] for d in docs if not d["description"]] == []
    # and the shipped file of that kind explains and checks cleanly
    f = {"washout": "washout/classical.yaml", "mpc": "washout/mpc.yaml", "controller": "controller.yaml", "platform": "platform.yaml",
         "perception": "perception.yaml", "platform_model": "platform_model.yaml"}[kind]
    res = cli("config", "check", str(config_dir() / f))
    assert res.exit_code == 0 and f"ok ({kind}," in res.output
    vals = json.loads(cli("config", "explain", str(config_dir() / f), "--json").output)
    assert [d["key"] for d in vals] == [d["key"] for d in docs]


def test_config_explain_units_of_sections_and_controller_realtime():
    docs = {d["key"]: d for d in json.loads(cli("config", "explain", "perception", "--json").output)}
    assert docs["threshold_rate_deg_s.roll"]["unit"] == "deg/s"       # inherited from the section's name
    assert docs["canal.tau_L_s.yaw"]["unit"] == "s"
    assert docs["head_position_m"]["range"] == "3 numbers"
    ctrl = {d["key"]: d for d in json.loads(cli("config", "explain", "controller", "--json").output)}
    assert ctrl["realtime.priority"]["range"] == "1 <= x <= 99" and ctrl["realtime.spin_us"]["unit"] == "us"
    assert ctrl["voltage_limit_v"]["unit"] == "V"


def test_config_explain_file_shows_the_values_in_use(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text("surge: {gain: 0.6}\n")
    docs = {d["key"]: d for d in json.loads(cli("config", "explain", str(p), "--json", "--set", "yaw.gain=0.1").output)}
    assert docs["surge.gain"]["value"] == 0.6 and docs["surge.gain"]["default"] == 0.3
    assert docs["yaw.gain"]["value"] == 0.1 and docs["sway.gain"]["value"] == load_washout_config().sway.gain
    text = cli("config", "explain", str(p)).output
    assert "0.6 (default 0.3)" in text


def test_config_check_accepts_partial_files_and_refuses_bad_ones(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text("surge: {gain: 0.6}\n")
    res = cli("config", "check", str(p))
    assert res.exit_code == 0 and "ok (washout" in res.output
    p.write_text('surge: {gain: "0.6"}\n')
    res = CliRunner().invoke(main, ["config", "check", str(p)])
    assert res.exit_code == 2
    assert "washout.surge.gain: Input should be a valid number, got '0.6'" in res.output and "mine.yaml" in res.output
    p.write_text("wibble: 1\n")
    res = CliRunner().invoke(main, ["config", "check", str(p)])
    assert res.exit_code == 2 and "cannot tell which kind" in res.output
    res = CliRunner().invoke(main, ["config", "check", "--kind", "washout", str(p)])
    assert res.exit_code == 2 and "washout.wibble: unknown key" in res.output
    c = tmp_path / "c.yaml"
    c.write_text((config_dir() / "controller.yaml").read_text().replace("priority: 50", "priority: 120")
                 .replace("model: platform_model.yaml", f"model: {config_dir() / 'platform_model.yaml'}"))
    res = CliRunner().invoke(main, ["config", "check", str(c)])
    assert res.exit_code == 2 and "controller.realtime.priority" in res.output and "c.yaml" in res.output
    res = CliRunner().invoke(main, ["config", "explain", "nonsense"])
    assert res.exit_code == 2 and "neither a config kind" in res.output
