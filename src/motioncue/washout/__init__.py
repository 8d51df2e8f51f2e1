"""Washout (motion-cueing) algorithms: aircraft motion -> platform pose targets.

Every algorithm is a transport-free object with ``step(f_pilot_body_mps2,
omega_body_rad_s) -> pose_offset`` (platform frame, offset from neutral:
x, y, z in m, roll, pitch, yaw in rad) and ``reset()``. The registry maps the
config's ``algorithm`` key to the implementation, ready for optimal or
model-predictive washouts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from ..config import config_dir, load_yaml, validate
from ..errors import ConfigError
from .classical import ClassicalConfig, ClassicalWashout


class Washout(Protocol):
    dt_s: float

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray: ...

    def reset(self) -> None: ...


ALGORITHMS = {"classical": (ClassicalConfig, ClassicalWashout)}


def default_washout_path() -> Path:
    return config_dir() / "washout" / "classical.yaml"


def load_washout_config(path: str | Path | None = None, data: dict | None = None):
    """Validate a washout YAML (or an already-parsed mapping); errors name key and file."""
    p = Path(path) if path is not None else default_washout_path()
    if data is None:
        data = load_yaml(p)
    algo = data.get("algorithm", "classical")
    if algo not in ALGORITHMS:
        raise ConfigError(f"washout.algorithm: unknown algorithm {algo!r}, expected one of {sorted(ALGORITHMS)} ({p})")
    cfg_cls, _ = ALGORITHMS[algo]
    return validate(cfg_cls, data, p, prefix="washout")


def make_washout(cfg, dt_s: float):
    _, cls = ALGORITHMS[cfg.algorithm]
    return cls(cfg, dt_s)


__all__ = ["ClassicalConfig", "ClassicalWashout", "Washout", "load_washout_config", "make_washout", "default_washout_path"]
