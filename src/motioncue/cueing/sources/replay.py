"""Recorded aircraft motion replayed as a source (``replay:FILE``), with FlightDynamics' interface.

Reads ``fly``'s log.csv or the ``washout`` command's input CSV: ``t_s``, ``f_x_mps2``, ``f_y_mps2``,
``f_z_mps2``, ``p_rad_s``, ``q_rad_s``, ``r_rad_s`` (required) and, when present, ``on_ground``,
``roll_rad``/``pitch_rad``/``yaw_rad``, ``h_agl_m``, ``vc_mps``. A file sampled at the FDM rate
(1/120 s, to 1e-6 s) is replayed sample for sample, so ``fly --source replay:out/X/log.csv --fast``
gives the recorded flight's leg commands bit for bit (log.csv keeps these columns at full
precision); any other steady rate is resampled linearly onto the FDM's grid (documented delay:
none, the samples are interpolated at their own times).

A ``.mcap`` file is a recording (``motioncue record``, ``--record``; docs/recordings.md): its
``motioncue/{rig}/aircraft/state`` channel is replayed, JSON messages with the wire's field names
(``t_s``, ``f_pilot_body_mps2``, ``omega_body_rad_s``, ``omega_dot_body_rad_s2``, ``euler_rad``,
``h_agl_m``, ``vc_mps``, ``on_ground``), the first rig's or ``rig``'s. The recording keeps the
published numbers at full precision, so its replay flies the recorded flight's leg commands too.
This module reads the JSON messages only (cueing does not depend on the service's wire code).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from motioncue.cueing.fdm import FDM_DT_S, AircraftState, Scenario
from motioncue.errors import ScenarioError

REQUIRED = ("t_s", "f_x_mps2", "f_y_mps2", "f_z_mps2", "p_rad_s", "q_rad_s", "r_rad_s")
OPTIONAL = ("on_ground", "roll_rad", "pitch_rad", "yaw_rad", "h_agl_m", "vc_mps")


#: the fields of a recording's aircraft/state messages -> the replay's columns
MCAP_FIELDS = {"f_pilot_body_mps2": ("f_x_mps2", "f_y_mps2", "f_z_mps2"),
               "omega_body_rad_s": ("p_rad_s", "q_rad_s", "r_rad_s"),
               "omega_dot_body_rad_s2": ("pdot_rad_s2", "qdot_rad_s2", "rdot_rad_s2"),
               "euler_rad": ("roll_rad", "pitch_rad", "yaw_rad"),
               "h_agl_m": ("h_agl_m",), "vc_mps": ("vc_mps",), "on_ground": ("on_ground",)}
_STATE_TOPIC = re.compile(r"^motioncue/([^/]+)/aircraft/state$")


def _mcap_channel(path: Path, reader, rig: str | None) -> str:
    """The aircraft/state topic to replay: ``rig``'s, else the first recorded."""
    summary = reader.get_summary()
    chans = summary.channels.values() if summary is not None else []
    topics = [c.topic for c in sorted(chans, key=lambda c: c.id) if _STATE_TOPIC.match(c.topic)]
    if not topics:
        raise ScenarioError(f"replay: {path} has no motioncue/{{rig}}/aircraft/state channel "
                            f"(channels: {', '.join(sorted({c.topic for c in chans})) or 'none'})")
    if rig is None:
        return topics[0]
    want = f"motioncue/{rig}/aircraft/state"
    if want not in topics:
        rigs = ", ".join(_STATE_TOPIC.match(t).group(1) for t in topics)
        raise ScenarioError(f"replay: {path} has no {want} channel (rigs recorded: {rigs})")
    return want


def _read_mcap(path: Path, rig: str | None) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """(t, columns, topic) of a recording's aircraft/state channel, in the order they were received."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    rows = []
    try:
        with path.open("rb") as f:
            reader = make_reader(f)
            topic = _mcap_channel(path, reader, rig)
            for i, (_, ch, m) in enumerate(reader.iter_messages(topics=[topic])):
                if ch.message_encoding != "json":
                    raise ScenarioError(f"replay: {path} {topic}: message encoding {ch.message_encoding!r}, "
                                        f"expected 'json' (a motioncue recording)")
                rows.append(_mcap_row(path, topic, i, m.data))
    except ScenarioError:
        raise
    except FileNotFoundError:
        raise ScenarioError(f"replay: file not found: {path}") from None
    except (OSError, McapError, ValueError) as exc:
        raise ScenarioError(f"replay: cannot read {path} as an MCAP recording: {exc}") from None
    if len(rows) < 2:
        raise ScenarioError(f"replay: {path} {topic} needs at least two samples (has {len(rows)})")
    data = np.array(rows, float)
    cols = ["t_s"] + [c for cs in MCAP_FIELDS.values() for c in cs]
    return data[:, 0], {c: data[:, k] for k, c in enumerate(cols)}, topic


def _mcap_row(path: Path, topic: str, i: int, data: bytes) -> list[float]:
    try:
        msg = json.loads(data)
        row = [float(msg["t_s"])]
        for k, cs in MCAP_FIELDS.items():
            v = msg[k]
            if len(cs) == 1:
                row.append(float(v))
            elif len(v) != len(cs):
                raise ValueError(f"{k} has {len(v)} values, expected {len(cs)}")
            else:
                row += [float(x) for x in v]
    except KeyError as exc:
        raise ScenarioError(f"replay: {path} {topic} message {i + 1}: no field {exc.args[0]!r}") from None
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"replay: {path} {topic} message {i + 1}: {exc}") from None
    if not np.all(np.isfinite(row)):
        raise ScenarioError(f"replay: {path} {topic} message {i + 1}: non-finite value")
    return row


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

    def __init__(self, path: str | Path, dt_s: float = FDM_DT_S, rig: str | None = None):
        self.path = Path(path)
        self.topic = None           # the replayed channel of a recording (.mcap)
        if self.path.suffix.lower() == ".mcap":
            t, c, self.topic = _read_mcap(self.path, rig)
            where = f"{self.topic} message {{}}"
        else:
            if rig is not None:
                raise ScenarioError(f"replay: {self.path}: rig={rig!r} applies to an .mcap recording only")
            t, c = _read(self.path)
            where = "row {}"
        dts = np.diff(t)
        if np.any(dts <= 0):
            i = int(np.argmax(dts <= 0))
            at = where.format(i + 3 if self.topic is None else i + 2)
            raise ScenarioError(f"replay: {self.path} {at}: time does not increase ({t[i]} -> {t[i + 1]})")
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
        if "pdot_rad_s2" in self.cols:        # a recording has the angular acceleration itself
            self._wd = np.column_stack([self.cols[k] for k in ("pdot_rad_s2", "qdot_rad_s2", "rdot_rad_s2")])
        else:
            self._wd = (np.vstack([np.zeros((1, 3)), np.diff(self._w, axis=0) / self.dt_s]) if n > 1
                        else np.zeros((n, 3)))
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
