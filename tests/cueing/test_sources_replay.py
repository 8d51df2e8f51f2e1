"""replay:FILE: a fly log.csv replayed gives the recorded flight's leg commands bit for bit; other rates are
resampled; bad files are refused naming the row and column."""

import numpy as np
import pytest

from motioncue.cueing.fdm import RecordedFlight
from motioncue.cueing.sources.replay import ReplaySource
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.errors import ScenarioError
from motioncue.flight.inprocess import fly, log_csv_text
from motioncue.rig import load_rig


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    rg = load_rig(platform="paper")
    rec = RecordedFlight.record("c172_takeoff", max_duration_s=4.0)
    wcfg = load_washout_config(str(rg.profile.washout_path))
    res = fly(rec, make_washout(wcfg, rec.dt_s, rg.platform), rg.design, rg.platform, max_duration_s=4.0)
    path = tmp_path_factory.mktemp("replay") / "log.csv"
    path.write_text(log_csv_text(res))
    return rg, wcfg, res, path


def test_replay_of_log_csv_gives_the_same_leg_commands_bit_for_bit(recorded):
    rg, wcfg, res, path = recorded
    src = ReplaySource(path)
    assert not src.resampled and src.scenario.source == "replay"
    again = fly(src, make_washout(wcfg, src.dt_s, rg.platform), rg.design, rg.platform)
    assert len(again.t) == len(res.t)
    assert np.array_equal(again.u_ctrl, res.u_ctrl) and np.array_equal(again.leg_target, res.leg_target)


def test_a_100_hz_csv_is_resampled_onto_the_fdm_grid(tmp_path):
    t = np.arange(0, 2.0, 0.01)
    rows = ["t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s"]
    rows += [f"{x},{np.sin(x)},0,-9.80665,0,0,{0.1 * x}" for x in t]
    (tmp_path / "in.csv").write_text("\n".join(rows) + "\n")
    src = ReplaySource(tmp_path / "in.csv")
    assert src.resampled and np.allclose(np.diff(src.t), 1 / 120)
    src.reset()
    s = [src.step() for _ in range(100)][-1]
    assert s.f_pilot_body_mps2[0] == pytest.approx(np.sin(s.t_s), abs=1e-4)   # linear between 10 ms samples
    assert s.omega_body_rad_s[2] == pytest.approx(0.1 * s.t_s, abs=1e-12)


@pytest.mark.parametrize("text, match", [
    ("t_s,f_x_mps2\n0,1\n", r"lacks column\(s\) f_y_mps2"),
    ("t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s\n0,1,0,0,0,0,0\n0.1,nan,0,0,0,0,0\n",
     r"row 3, column f_x_mps2: non-finite"),
    ("t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s\n0,1,0,0,0,0,0\n0,1,0,0,0,0,0\n",
     r"row 3: time does not increase"),
    ("t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s\n0,x,0,0,0,0,0\n", r"row 2: not a number"),
    ("", r"is empty"),
])
def test_bad_files_are_refused(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        ReplaySource(p)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"replay: file not found: .*nope.csv"):
        ReplaySource(tmp_path / "nope.csv")
