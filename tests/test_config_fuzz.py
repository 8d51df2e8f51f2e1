"""Config loaders under fuzzing: any text or structure gives a ConfigError naming the file, never a crash."""

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncue.config import config_dir
from motioncue.control.controller import load_controller_config
from motioncue.errors import ConfigError
from motioncue.stewart.geometry import load_platform
from motioncue.control.model import load_model
from motioncue.cueing.perception import load_perception
from motioncue.cueing.washout import load_washout_config

LOADERS = {
    "washout/classical.yaml": load_washout_config,
    "controller.yaml": lambda p: load_controller_config(p),
    "platform.yaml": lambda p: load_platform(p),
    "platform_model.yaml": load_model,
    "perception.yaml": load_perception,
}

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                    st.text(max_size=8))


def _mutate(data, draw):
    """Replace, delete or add one key somewhere in the mapping tree."""
    node = data
    path = []
    while isinstance(node, dict) and node and draw(st.booleans()):
        k = draw(st.sampled_from(sorted(node, key=str)))
        path.append(k)
        if not isinstance(node[k], dict):
            break
        node = node[k]
    parent = data
    for k in path[:-1]:
        parent = parent[k]
    action = draw(st.sampled_from(["replace", "delete", "add"]))
    if path and action == "replace":
        parent[path[-1]] = draw(scalars | st.lists(scalars, max_size=3))
    elif path and action == "delete":
        del parent[path[-1]]
    else:
        (parent if isinstance(parent, dict) else data)[draw(st.text(min_size=1, max_size=6))] = draw(scalars)
    return data


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(sorted(LOADERS)), data=st.data())
def test_mutated_configs_load_or_fail_with_config_error(tmp_path, name, data):
    src = config_dir() / name
    tree = yaml.safe_load(src.read_text())
    tree = _mutate(tree, data.draw)
    p = tmp_path / "fuzzed.yaml"
    p.write_text(yaml.safe_dump(tree) if tree is not None else "")
    try:
        LOADERS[name](p)
    except ConfigError as exc:
        msg = str(exc)
        assert "fuzzed.yaml" in msg, msg                       # the file is named, always
        prefix = {"washout/classical.yaml": "washout", "controller.yaml": "controller", "platform.yaml": "platform",
                  "platform_model.yaml": "model", "perception.yaml": "perception"}[name]
        assert msg.startswith(prefix) or "malformed YAML" in msg or "top level" in msg, msg   # ... and the key


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=200))
def test_random_text_is_refused_cleanly(tmp_path, text):
    p = tmp_path / "junk.yaml"
    p.write_text(text)
    for load in LOADERS.values():
        try:
            load(p)
        except ConfigError:
            pass


def test_washout_algorithm_of_the_wrong_type_is_named(tmp_path):
    """Found by the fuzz test above: a list as the algorithm crashed with TypeError."""
    from motioncue.errors import ConfigError
    from motioncue.cueing.washout import load_washout_config

    p = tmp_path / "w.yaml"
    p.write_text("algorithm: [classical]\n")
    with pytest.raises(ConfigError, match=r"washout\.algorithm: unknown algorithm \['classical'\].*w\.yaml"):
        load_washout_config(p)
