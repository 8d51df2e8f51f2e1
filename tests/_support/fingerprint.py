"""Fingerprints of a ``motioncue fly --fast`` run that survive a change of machine, not of behaviour.

The compiled kernels (numba, LLVM) and BLAS may round the last bit differently on another CPU:
on an AMD EPYC the recorded paper-rig flights differ from the recording machine's by 1e-14
relative (max voltage 9.65037288790692 against ...698), which changes a SHA-256 of log.csv but
no behaviour; JSBSim's own arithmetic moves the aircraft's signals by about 1e-9 relative over a
minute. A change of behaviour moves the numbers by many orders more. So log.csv is kept as
per-column statistics and compared, like summary.json, to a tolerance. One figure is left out:
the correlation of a channel the simulator does not move (held at neutral: its perceived RMS is
numerical noise, 1e-10 to 1e-8, below 1e-6 of the threshold), which is a correlation with
rounding noise (0.0988 against 0.0987 on the two machines).
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter

import numpy as np

#: tolerance of summary.json values: relative to their own magnitude, and absolute
SUMMARY_RTOL = 1e-6
SUMMARY_ATOL = 1e-12
#: a channel whose perceived simulator RMS is below this fraction of its threshold is not moved
NOISE_FRACTION = 1e-6
#: tolerance of a log.csv column statistic, relative to the column's largest magnitude (the CSV
#: holds 9 significant digits: one rounding flip moves a statistic by at most 1e-9 of it)
LOG_RTOL = 1e-7
#: an MPC flight's tolerances are this many times wider: OSQP stops at its own tolerance (1e-5 of a
#: pose), so an input moved by another CPU's rounding can end a solve one iteration earlier or later;
#: a change of behaviour (a constraint on the wrong axis, a wrong unit) moves the numbers by order 1
MPC_SCALE = 1000.0

#: the golden flights: baseline key -> (``motioncue fly`` arguments before ``--fast --out DIR
#: --no-plots``, tolerance scale). The paper rig's three flights since the layout move; the
#: full-size rig's classical washout (sway and its nonlinear plant) and its MPC
GOLDEN = {
    "b737_turn_turbulence": (["b737_turn_turbulence", "--platform", "paper"], 1.0),
    "c172_approach_touchdown": (["c172_approach_touchdown", "--platform", "paper"], 1.0),
    "c172_takeoff": (["c172_takeoff", "--platform", "paper"], 1.0),
    "full-size/classical/c172_crosswind_landing": (
        ["c172_crosswind_landing", "--platform", "full-size", "--duration", "20"], 1.0),
    "full-size/mpc/c172_takeoff": (
        ["c172_takeoff", "--platform", "full-size", "--washout", "mpc", "--duration", "15"], MPC_SCALE),
}


def log_fingerprint(csv_bytes: bytes) -> dict:
    """``{column: [mean, rms, min, max, first, last]}`` of a log.csv's numeric columns, ``{value: count}``
    of its text columns (``clamp_limits``), plus its row count."""
    rows = list(csv.reader(io.StringIO(csv_bytes.decode())))
    head, body = rows[0], rows[1:]
    out = {"rows": len(body)}
    for j, name in enumerate(head):
        col = [r[j] for r in body]
        try:
            x = np.array([float(v) for v in col])
        except ValueError:
            out[name] = dict(sorted(Counter(col).items()))
            continue
        out[name] = [float(x.mean()), float(np.sqrt(np.mean(x ** 2))), float(x.min()), float(x.max()),
                     float(x[0]), float(x[-1])]
    return out


def log_differences(got: dict, want: dict, scale: float = 1.0) -> list[str]:
    """Columns (or ``rows``) whose statistics differ beyond :data:`LOG_RTOL` (times ``scale``), or that
    appear on one side only."""
    bad = sorted(set(got) ^ set(want))
    for k in sorted(set(got) & set(want)):
        if k == "rows" or isinstance(want[k], dict):
            if got[k] != want[k]:
                bad.append(k)
            continue
        mag = max(1e-12, *(abs(v) for v in want[k]))
        if any(abs(a - b) > LOG_RTOL * scale * mag for a, b in zip(got[k], want[k])):
            bad.append(k)
    return bad


def _close(a, b, scale: float = 1.0) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None or isinstance(a, str):
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if isinstance(a, int) and isinstance(b, int):
            return a == b
        if not (math.isfinite(a) and math.isfinite(b)):
            return a == b or (math.isnan(a) and math.isnan(b))
        return abs(a - b) <= scale * (SUMMARY_RTOL * max(abs(a), abs(b)) + SUMMARY_ATOL)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], scale) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, scale) for x, y in zip(a, b))
    return a == b


def _without_noise_correlations(summary: dict, other: dict) -> dict:
    """``summary`` without the correlations of channels either run leaves at neutral (module docstring)."""
    perc, po = summary.get("perception"), other.get("perception")
    if not isinstance(perc, dict) or not isinstance(po, dict):
        return summary
    def still(m):
        return isinstance(m, dict) and m.get("simulator_rms") is not None and \
            m["simulator_rms"] < NOISE_FRACTION * m.get("threshold", 0.0)
    out = dict(summary)
    out["perception"] = {ch: ({k: v for k, v in m.items() if k != "correlation"}
                              if still(m) or still(po.get(ch)) else m) for ch, m in perc.items()}
    return out


def summary_differences(got: dict, want: dict, scale: float = 1.0) -> list[str]:
    """Keys of ``want`` whose value in ``got`` is missing or differs beyond the tolerances (times
    ``scale``, recursively)."""
    got, want = _without_noise_correlations(got, want), _without_noise_correlations(want, got)
    return sorted(k for k in want if k not in got or not _close(got[k], want[k], scale))


#: summary.json keys that are not compared: wall-clock timings and paths (they differ run to run)
VOLATILE = {"wall_time_s", "realtime_factor", "stage_time_s", "scenario_script", "plots"}
#: summary keys added after the recording (issue 13 and later), checked for presence only
ADDED = {"platform", "response_lag_s", "source"}


def fly_fingerprint(cli, key: str, out_dir) -> tuple[dict, dict]:
    """Fly golden flight ``key`` (:data:`GOLDEN`) with ``cli`` (motioncue.cli.main) into ``out_dir``:
    (log.csv fingerprint, summary.json without :data:`VOLATILE` and :data:`ADDED`), and the whole summary."""
    import json
    from pathlib import Path

    args, _ = GOLDEN[key]
    try:
        cli(["fly", *args, "--fast", "--out", str(out_dir), "--no-plots"], standalone_mode=True)
    except SystemExit as ex:
        if ex.code not in (0, None):
            raise
    summary = json.loads((Path(out_dir) / "summary.json").read_text())
    got = {"log_csv": log_fingerprint((Path(out_dir) / "log.csv").read_bytes()),
           "summary": {k: v for k, v in summary.items() if k not in VOLATILE | ADDED}}
    return got, summary
