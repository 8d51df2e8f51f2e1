"""The MPC washout's test configurations: config/washout/mpc.yaml with keys overridden by dotted path."""

import yaml

from motioncue.config import config_dir
from motioncue.cueing.washout import load_washout_config

DT = 1.0 / 120.0
G = 9.80665
MPC_YAML = config_dir() / "washout" / "mpc.yaml"

#: every axis free (the shipped paper file holds sway, roll and yaw at neutral: tests of the algorithm
#: itself need them)
FREE = {"limits.excursion": {"x": None, "y": None, "z": None, "roll": None, "pitch": None, "yaw": None}}


def cfg(**overrides):
    """config/washout/mpc.yaml with ``{"a.b": value}`` overrides, validated."""
    d = yaml.safe_load(MPC_YAML.read_text())
    for key, value in overrides.items():
        node = d
        *path, last = key.split(".")
        for k in path:
            node = node.setdefault(k, {})
        node[last] = value
    return load_washout_config(MPC_YAML, data=d)
