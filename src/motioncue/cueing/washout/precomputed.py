"""A washout that replays pose targets computed ahead for a known flight (``fly --washout optimal``).

The offline optimum (cueing/washout/optimal.py) needs the whole flight before its first step; a
zenoh washout stage only ever sees the present sample. ``motioncue fly --washout optimal`` therefore
solves the known flight once, writes the pose target of every FDM sample with the sample's input
(body specific force, m/s^2, and rates, rad/s) to a ``.npz`` file (flight/optimal.py, cached), and the
chain (in-process or the zenoh stage) runs this washout, which replays them through the normal
clamp, controller and plant.

It follows the flight it was computed for by its inputs: at each step the sample's input is
compared with the stored one at the current index; a sample the transport dropped (or a restart
of the stage) is found again by searching the stored inputs for it (the first match at or after
the previous index, else the first anywhere). An input that is nowhere in the file is a
different flight: the pose fades to neutral (first order, ``fade_time_s``) and the step is counted
in ``mismatches``; the clamp downstream keeps every platform limit either way.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from motioncue.config import Strict
from motioncue.errors import ConfigError


class PrecomputedConfig(Strict):
    """A precomputed washout YAML (written by ``fly --washout optimal`` next to its ``.npz``).

    Parameters
    ----------
    algorithm : str
        precomputed.
    poses : str or None
        The ``.npz`` file (``poses`` (n, 6) in m and rad, ``inputs`` (n, 6): body specific force in
        m/s^2 and rates in rad/s per FDM sample, ``dt_s``); null is refused when the washout is built.
    g_mps2 : float
        Gravity the flight was scored with (as the other washouts' key).
    input_tolerance : float
        Largest difference between a sample's input and the stored one that still matches it
        (m/s^2 and rad/s; the wire carries doubles, so the same flight matches exactly).
    fade_time_s : float
        Time constant of the fade to neutral on an input that is not in the file.
    """

    algorithm: Literal["precomputed"] = "precomputed"
    poses: str | None = None
    g_mps2: float = Field(9.80665, gt=9.0, lt=10.5)
    input_tolerance: float = Field(1e-9, ge=0)
    fade_time_s: float = Field(1.0, gt=0)


def write_poses(path: str | Path, poses: np.ndarray, inputs: np.ndarray, dt_s: float, **meta) -> Path:
    """Write a precomputed washout's ``.npz`` (atomically: a temporary file renamed into place)."""
    path = Path(path)
    poses, inputs = np.asarray(poses, float), np.asarray(inputs, float)
    if poses.shape != inputs.shape or poses.ndim != 2 or poses.shape[1] != 6:
        raise ValueError(f"poses {poses.shape} and inputs {inputs.shape} must both be (n, 6)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, poses=poses, inputs=inputs, dt_s=float(dt_s), **{k: np.asarray(v) for k, v in meta.items()})
    tmp.replace(path)
    return path


class PrecomputedWashout:
    """See the module docstring: ``pose = step(f_pilot_body_mps2, omega_body_rad_s)``."""

    def __init__(self, cfg: PrecomputedConfig, dt_s: float):
        if cfg.poses is None:
            raise ConfigError("washout.poses: a precomputed washout needs its .npz file (fly --washout optimal "
                              "writes one)")
        p = Path(cfg.poses)
        if not p.is_file():
            raise ConfigError(f"washout.poses: file not found: {p}")
        with np.load(p) as z:
            self.poses = np.array(z["poses"], float)
            self.inputs = np.array(z["inputs"], float)
            file_dt = float(z["dt_s"])
        if abs(file_dt - float(dt_s)) > 1e-12:
            raise ConfigError(f"washout.poses: {p} was computed at dt {file_dt} s, the flight runs at {dt_s} s")
        if not (np.isfinite(self.poses).all() and np.isfinite(self.inputs).all()):
            raise ConfigError(f"washout.poses: {p} holds non-finite values")
        self.cfg, self.dt_s = cfg, float(dt_s)
        self._fade = 1.0 - np.exp(-self.dt_s / cfg.fade_time_s)
        self.pose = np.zeros(6)
        self.mismatches = 0
        self.resyncs = 0
        self._k = 0
        self._u = np.empty(6)

    def reset(self) -> None:
        """At neutral, at the flight's first sample; counters cleared."""
        self.pose[:] = 0.0
        self._k = 0
        self.mismatches = 0
        self.resyncs = 0

    def _find(self, u: np.ndarray) -> int | None:
        tol = self.cfg.input_tolerance
        n = len(self.inputs)
        if self._k < n and np.all(np.abs(self.inputs[self._k] - u) <= tol):
            return self._k
        hit = np.flatnonzero(np.all(np.abs(self.inputs - u) <= tol, axis=1))
        if len(hit) == 0:
            return None
        later = hit[hit >= self._k - 1]
        self.resyncs += 1
        return int(later[0] if len(later) else hit[0])

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        """The stored pose target of this sample (a view, reused), or a fade to neutral for an unknown one."""
        self._u[:3] = f_pilot_body_mps2
        self._u[3:] = omega_body_rad_s
        k = self._find(self._u) if np.isfinite(self._u).all() else None
        if k is None:
            self.mismatches += 1
            self.pose -= self._fade * self.pose
            return self.pose
        self.pose[:] = self.poses[k]
        self._k = k + 1
        return self.pose
