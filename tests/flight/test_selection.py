"""Each platform profile flies its own washout when no --washout is given (issue 14)."""

from pathlib import Path

from motioncue.config import config_dir
from motioncue.cueing.washout import load_washout_config
from motioncue.flight.evaluate import plan
from motioncue.flight.selection import profile_washout_path, select_washouts

FULL = config_dir() / "platforms" / "full-size"


def test_profile_default_washout_per_platform():
    assert Path(profile_washout_path("full-size")) == (FULL / "washout.yaml").resolve()
    assert Path(profile_washout_path("paper")) == (config_dir() / "washout" / "classical.yaml").resolve()
    assert Path(profile_washout_path(None)) == (config_dir() / "washout" / "classical.yaml").resolve()
    # a geometry YAML is the paper's design with that geometry: the default washout
    assert Path(profile_washout_path(str(config_dir() / "platform.yaml"))).name == "classical.yaml"
    (w,) = select_washouts(None, platforms=["paper", "full-size"])
    assert w.profile_default and w.name == "classical"
    assert Path(w.for_platform("full-size").path) == (FULL / "washout.yaml").resolve()
    assert Path(w.for_platform("paper").path).name == "classical.yaml"
    # an explicit file is flown on every platform as given
    (e,) = select_washouts([str(config_dir() / "washout" / "transport.yaml")], platforms=["full-size"])
    assert not e.profile_default and e.for_platform("full-size") is e


def test_evaluate_plan_and_overrides_use_the_profile_washout():
    pls, wos, _ = plan(["full-size"], None, ["c172_takeoff"], washout_set=("surge.gain=0.4",))
    cfg = wos[0].for_platform(pls[0].spec).load()
    ref = load_washout_config(FULL / "washout.yaml")
    assert cfg.surge.gain == 0.4 and cfg.heave.gain == ref.heave.gain == 0.5


def test_mpc_perception_path_is_resolved_next_to_its_yaml():
    cfg = load_washout_config(FULL / "mpc.yaml")
    assert Path(cfg.perception) == (FULL / "perception.yaml").resolve()
