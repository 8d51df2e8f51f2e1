"""Recorded aircraft motion replayed as a source (``replay:FILE``), with FlightDynamics' interface.

Reads ``fly``'s log.csv or the ``washout`` command's input CSV: ``t_s``, ``f_x_mps2``, ``f_y_mps2``,
``f_z_mps2``, ``p_rad_s``, ``q_rad_s``, ``r_rad_s`` (required) and, when present, ``on_ground``,
``roll_rad``/``pitch_rad``/``yaw_rad``, ``h_agl_m``, ``vc_mps``. A file sampled at the FDM rate
(1/120 s, to 1e-6 s) is replayed sample for sample, so ``fly --source replay:out/X/log.csv --fast``
gives the recorded flight's leg commands bit for bit (log.csv keeps these columns at full
precision); any other steady rate is resampled linearly onto the FDM's grid (documented delay:
none, the samples are interpolated at their own times).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from motioncue.cueing.fdm import FDM_DT_S, AircraftState, Scenario
from motioncue.errors import ScenarioError

REQUIRED = ("t_s", "f_x_mps2", "f_y_mps2", "f_z_mps2", "p_rad_s", "q_rad_s", "r_rad_s")
OPTIONAL = ("on_ground", "roll_rad", "pitch_rad", "yaw_rad", "h_agl_m", "vc_mps")


def _read(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    try:
        with path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            rows = list(reader)
    except FileNotFoundError:
        raise ScenarioError(f"replay: file not found: {path}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ScenarioError(f"replay: cannot read {path}: {exc}") from None
    if not header:
        raise ScenarioError(f"replay: {path} is empty (expected a header {','.join(REQUIRED)})")
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ScenarioError(f"replay: {path} lacks column(s) {', '.join(missing)} (a fly log.csv or a washout input CSV)")
    cols = [c for c in REQUIRED + OPTIONAL if c in header]
    idx = [header.index(c) for c in cols]
    data = np.empty((len(rows), len(cols)))
    for i, row in enumerate(rows):
        try:
            data[i] = [float(row[j]) for j in idx]
        except (ValueError, IndexError):
            raise ScenarioError(f"replay: {path} row {i + 2}: not a number in {', '.join(cols)}") from None
    if len(data) < 2:
        raise ScenarioError(f"replay: {path} needs at least two samples")
    bad = np.argwhere(~np.isfinite(data))
    if len(bad):
        i, j = bad[0]
        raise ScenarioError(f"replay: {path} row {i + 2}, column {cols[j]}: non-finite value")
    return data[:, 0], {c: data[:, k] for k, c in enumerate(cols)}


class ReplaySource:
    """A recorded flight as a source: ``reset()``, then ``step()`` until None (see the module docstring)."""

    effect_inputs = False

    def __init__(self, path: str | Path, dt_s: float = FDM_DT_S):
        self.path = Path(path)
        t, c = _read(self.path)
        dts = np.diff(t)
        if np.any(dts <= 0):
            i = int(np.argmax(dts <= 0))
            raise ScenarioError(f"replay: {self.path} row {i + 3}: time does not increase ({t[i]} -> {t[i + 1]})")
        self.dt_s = float(dt_s)
        if np.max(np.abs(dts - self.dt_s)) <= 1e-6:
            self.t, self.cols, self.resampled = t, c, False
        else:
            grid = np.arange(t[0], t[-1] + 1e-9, self.dt_s)
            self.t = grid
            self.cols = {k: np.interp(grid, t, v) for k, v in c.items()}
            if "on_ground" in c:
                self.cols["on_ground"] = np.interp(grid, t, c["on_ground"]) >= 0.5
            self.resampled = True
        self.end_time_s = float(self.t[-1])
        self.scenario = Scenario(f"replay-{self.path.stem}" if self.path.stem != "log" else
                                 f"replay-{self.path.parent.name}", self.path,
                                 f"replay of {self.path}", "replay")
        n = len(self.t)
        self._f = np.column_stack([self.cols[k] for k in ("f_x_mps2", "f_y_mps2", "f_z_mps2")])
        self._w = np.column_stack([self.cols[k] for k in ("p_rad_s", "q_rad_s", "r_rad_s")])
        self._wd = np.vstack([np.zeros((1, 3)), np.diff(self._w, axis=0) / self.dt_s]) if n > 1 else np.zeros((n, 3))
        z = np.zeros(n)
        self._e = np.column_stack([self.cols.get(k, z) for k in ("roll_rad", "pitch_rad", "yaw_rad")])
        self._g = np.asarray(self.cols.get("on_ground", z)) >= 0.5
        self._h = self.cols.get("h_agl_m", z)
        self._vc = self.cols.get("vc_mps", z)
        self._s = AircraftState()
        self._i = 0

    def reset(self) -> None:
        """Back to the first sample."""
        self._i = 0

    def step(self) -> AircraftState | None:
        """The next sample (a reused state), or None after the last."""
        i = self._i
        if i >= len(self.t):
            return None
        s = self._s
        s.t_s = float(self.t[i])
        s.f_pilot_body_mps2[:] = self._f[i]
        s.omega_body_rad_s[:] = self._w[i]
        s.omega_dot_body_rad_s2[:] = self._wd[i]
        s.euler_rad[:] = self._e[i]
        s.on_ground = bool(self._g[i])
        s.h_agl_m = float(self._h[i])
        s.vc_mps = float(self._vc[i])
        self._i = i + 1
        return s

    def close(self) -> None:
        """Nothing to release."""
