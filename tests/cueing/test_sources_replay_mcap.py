"""replay:FILE.mcap: a recording's aircraft/state channel replayed gives the recorded flight's leg commands bit
for bit; the rig is the first recorded or ?rig=; bad recordings are refused naming the file and what is wrong."""

import time

import numpy as np
import pytest

from motioncue.cueing.fdm import RecordedFlight
from motioncue.cueing.sources import make_replay, parse_source
from motioncue.cueing.sources.replay import ReplaySource
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.errors import ConfigError, ScenarioError
from motioncue.flight.inprocess import fly
from motioncue.flight.recording import McapRecordingWriter
from motioncue.rig import load_rig

pytest.importorskip("mcap")


def _state_msg(seq: int, s, scale: float = 1.0) -> dict:
    """An aircraft/state message as flight.recorder writes it (the wire's field names)."""
    return {"seq": seq, "t_s": s.t_s, "wall_time_s": 1.7e9 + s.t_s,
            "f_pilot_body_mps2": (s.f_pilot_body_mps2 * scale).tolist(), "omega_body_rad_s": s.omega_body_rad_s.tolist(),
            "omega_dot_body_rad_s2": s.omega_dot_body_rad_s2.tolist(), "euler_rad": s.euler_rad.tolist(),
            "h_agl_m": s.h_agl_m, "vc_mps": s.vc_mps, "on_ground": bool(s.on_ground)}


def _write(path, rec: RecordedFlight, rigs=("a", "b"), extra=True):
    with McapRecordingWriter(path) as w:
        for i, s in enumerate(rec.states):
            t = time.time_ns()
            if extra:
                w.write("motioncue/a/legs/measured", "legs_measured", {"seq": i, "t_s": s.t_s, "wall_time_s": 0.0,
                                                                      "lengths_m": [0.5] * 6, "command_seq": 0}, t)
            for k, rig in enumerate(rigs):
                w.write(f"motioncue/{rig}/aircraft/state", "aircraft_state", _state_msg(i + 1, s, 1.0 + k), t, t, i + 1)
    return path


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    rg = load_rig(platform="paper")
    rec = RecordedFlight.record("c172_takeoff", max_duration_s=3.0)
    wcfg = load_washout_config(str(rg.profile.washout_path))
    res = fly(rec, make_washout(wcfg, rec.dt_s, rg.platform), rg.design, rg.platform)
    path = _write(tmp_path_factory.mktemp("mcap") / "flight.mcap", rec)
    return rg, wcfg, rec, res, path


def test_replay_of_a_recording_gives_the_same_leg_commands_bit_for_bit(flown):
    rg, wcfg, rec, res, path = flown
    src = ReplaySource(path)
    assert src.topic == "motioncue/a/aircraft/state" and not src.resampled and src.scenario.name == "replay-flight"
    src.reset()
    for want in rec.states:                  # every field of every sample, the angular acceleration as recorded
        s = src.step()
        assert s.t_s == want.t_s and s.on_ground == want.on_ground and s.h_agl_m == want.h_agl_m
        for k in ("f_pilot_body_mps2", "omega_body_rad_s", "omega_dot_body_rad_s2", "euler_rad"):
            assert np.array_equal(getattr(s, k), getattr(want, k)), k
    assert src.step() is None
    again = fly(src, make_washout(wcfg, src.dt_s, rg.platform), rg.design, rg.platform)
    assert len(again.t) == len(res.t)
    assert np.array_equal(again.u_ctrl, res.u_ctrl) and np.array_equal(again.leg_target, res.leg_target)


def test_the_rig_is_the_first_recorded_or_the_one_named(flown):
    path = flown[4]
    spec = parse_source(f"replay:{path}?rig=b")
    assert spec.kind == "replay" and spec.rig == "b" and spec.target == str(path)
    b = make_replay(spec)
    a = ReplaySource(path)
    assert b.topic == "motioncue/b/aircraft/state"
    assert np.array_equal(b._f, 2.0 * a._f) and np.array_equal(b._w, a._w)
    with pytest.raises(ScenarioError, match=r"^replay: \S+flight\.mcap has no motioncue/c/aircraft/state channel \(rigs recorded: a, b\)"):
        ReplaySource(path, rig="c")


@pytest.mark.parametrize("spec, match", [
    ("replay:x.mcap?speed=2", r"unknown option 'speed' \(an \.mcap replay takes rig=NAME\)"),
    ("replay:x.mcap?rig=", r"rig='' must be a non-empty key chunk"),
    ("replay:x.mcap?rig=a/b", r"rig='a/b' must be a non-empty key chunk"),
    ("replay:log.csv?rig=a", r"replay takes no options \(an \.mcap recording takes rig=NAME\)"),
])
def test_bad_replay_options_are_refused(spec, match):
    with pytest.raises(ConfigError, match=match):
        parse_source(spec)


def test_a_csv_with_a_rig_is_refused(tmp_path):
    p = tmp_path / "in.csv"
    p.write_text("t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s\n0,0,0,-9.8,0,0,0\n0.1,0,0,-9.8,0,0,0\n")
    with pytest.raises(ScenarioError, match=r"in\.csv: rig='a' applies to an \.mcap recording only"):
        ReplaySource(p, rig="a")


def test_bad_recordings_are_refused_naming_file_and_cause(tmp_path, flown):
    rec = flown[2]
    (tmp_path / "text.mcap").write_text("not an mcap file\n")
    with pytest.raises(ScenarioError, match=r"cannot read .*text\.mcap as an MCAP recording"):
        ReplaySource(tmp_path / "text.mcap")
    with pytest.raises(ScenarioError, match=r"replay: file not found: .*nope\.mcap"):
        ReplaySource(tmp_path / "nope.mcap")
    with McapRecordingWriter(tmp_path / "legs.mcap") as w:
        w.write("motioncue/a/legs/measured", "legs_measured", {"seq": 1}, 1)
    with pytest.raises(ScenarioError, match=r"^replay: \S+legs\.mcap has no motioncue/\{rig\}/aircraft/state channel "
                                            r"\(channels: motioncue/a/legs/measured\)"):
        ReplaySource(tmp_path / "legs.mcap")
    with McapRecordingWriter(tmp_path / "field.mcap") as w:
        for i, s in enumerate(rec.states[:3]):
            m = _state_msg(i, s)
            if i == 1:
                del m["euler_rad"]
            w.write("motioncue/a/aircraft/state", "aircraft_state", m, i + 1)
    with pytest.raises(ScenarioError, match=r"^replay: \S+field\.mcap motioncue/a/aircraft/state message 2: no field 'euler_rad'"):
        ReplaySource(tmp_path / "field.mcap")
    with McapRecordingWriter(tmp_path / "back.mcap") as w:
        for i, s in enumerate([rec.states[5], rec.states[4], rec.states[6]]):
            w.write("motioncue/a/aircraft/state", "aircraft_state", _state_msg(i, s), i + 1)
    with pytest.raises(ScenarioError, match=r"^replay: \S+back\.mcap motioncue/a/aircraft/state message 2: time does not increase"):
        ReplaySource(tmp_path / "back.mcap")
