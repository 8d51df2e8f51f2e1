"""The control-rate log of a flight (``motioncue fly --log-control PATH``): every 1 kHz period.

log.csv is sampled at the FDM rate (120 Hz) and hides what happens between its rows
(issue 18: a 120 Hz square wave in the voltages aliased away). This file has one row per
control period: time, the six motor voltages, the six shaped leg references and the six
measured leg lengths. CSV (``.csv``), or Parquet (``.parquet``) when pyarrow is installed
(``pip install motioncue[parquet]``). The flight's voltage plot is drawn from it.

Columns: ``t_s`` (s, sim time), ``u1_v``..``u6_v`` (V), ``leg1_ref_m``..``leg6_ref_m`` (m,
joint to joint), ``leg1_measured_m``..``leg6_measured_m`` (m): in-process the plant's
sensor (noise-free unless ``plant.sensor_noise_m``), over zenoh ``legs/measured``.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from pathlib import Path

import numpy as np

from motioncue.errors import MotioncueError
from motioncue.io import atomic_write_text, check_writable

COLUMNS = (["t_s"] + [f"u{i}_v" for i in range(1, 7)] + [f"leg{i}_ref_m" for i in range(1, 7)]
           + [f"leg{i}_measured_m" for i in range(1, 7)])
FORMATS = (".csv", ".parquet")


def check_path(path: str | Path) -> Path:
    """The log path, refused early (before anything flies) when its format is unknown or unavailable."""
    p = Path(path)
    suf = p.suffix.lower()
    if suf not in FORMATS:
        raise MotioncueError(f"--log-control {p}: unknown format {suf or '(no suffix)'!r}; use a .csv or .parquet file")
    if suf == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise MotioncueError(f"--log-control {p}: Parquet needs pyarrow (pip install 'motioncue[parquet]'); "
                                 "or give a .csv file") from None
    if p.exists() and p.is_dir():
        raise MotioncueError(f"--log-control {p}: is a directory")
    return check_writable(p, "--log-control")


def control_times(res) -> np.ndarray:
    """Sim time (s) of every control period of a FlightResult ``res``."""
    if res.t_ctrl is not None:
        return res.t_ctrl
    return (res.t[0] if len(res.t) else 0.0) + np.arange(1, len(res.u_ctrl) + 1) * res.T_ctrl


def data_of(res) -> dict[str, np.ndarray]:
    """The control-rate arrays of a :class:`~motioncue.flight.inprocess.FlightResult`.

    Returns
    -------
    dict
        ``t_s`` (M,), ``u_v``, ``ref_m``, ``measured_m`` (M, 6).
    """
    meas = res.leg_meas_ctrl if res.leg_meas_ctrl is not None else res.leg_true_ctrl
    return {"t_s": np.asarray(control_times(res), float), "u_v": np.asarray(res.u_ctrl, float),
            "ref_m": np.asarray(res.r_ctrl, float), "measured_m": np.asarray(meas, float)}


def _table(data: dict) -> np.ndarray:
    return np.column_stack([data["t_s"], data["u_v"], data["ref_m"], data["measured_m"]])


def write(path: str | Path, data: dict) -> Path:
    """Write ``data`` (see :func:`data_of`) atomically as CSV or Parquet, by the path's suffix."""
    p = check_path(path)
    tab = _table(data)
    if p.suffix.lower() != ".parquet":
        buf = io.StringIO()
        buf.write(",".join(COLUMNS) + "\n")
        np.savetxt(buf, tab, fmt="%.9g", delimiter=",")
        atomic_write_text(p, buf.getvalue())
        return p
    import pyarrow as pa
    import pyarrow.parquet as pq

    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".part")
    os.close(fd)
    try:
        pq.write_table(pa.table({c: tab[:, i] for i, c in enumerate(COLUMNS)}), tmp)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def read(path: str | Path) -> dict[str, np.ndarray]:
    """Read a control log back (same keys as :func:`data_of`); errors name the file."""
    p = Path(path)
    if not p.is_file():
        raise MotioncueError(f"control log not found: {p}")
    if p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        t = pq.read_table(p)
        missing = [c for c in COLUMNS if c not in t.column_names]
        if missing:
            raise MotioncueError(f"{p}: missing column(s) {', '.join(missing)}")
        tab = np.column_stack([t.column(c).to_numpy() for c in COLUMNS]) if t.num_rows else np.empty((0, len(COLUMNS)))
    else:
        with p.open(newline="") as f:
            header = next(csv.reader(f), None)
        if header != COLUMNS:
            raise MotioncueError(f"{p}: header is not {','.join(COLUMNS)}")
        tab = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
        if tab.size == 0:
            tab = np.empty((0, len(COLUMNS)))
    return {"t_s": tab[:, 0], "u_v": tab[:, 1:7], "ref_m": tab[:, 7:13], "measured_m": tab[:, 13:19]}
