"""``motioncue tune``: tune the classical washout's gains, break frequencies and tilt settings.

The objective is :mod:`motioncue.flight.evaluate`'s figure of merit: the mean over the training
scenarios of the six perceived channels' mean NRMSE, subject to zero limit violations (a flight
with violations scores ``1 + violations``: worse than no motion at all). The optimiser is scipy's
bounded Powell method (derivative-free: the objective comes from simulated flights). At least one
scenario is held out and scored before and after, so that a tuning that only fits the training
flights shows. The result is written as the input YAML with the tuned numbers substituted (its
comments kept, a header saying what was tuned, on what, and the scores), and validated before it
is written.
"""

from __future__ import annotations

import math
import re
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from motioncue.errors import ConfigError
from motioncue.flight.evaluate import CHANNELS, channel_metrics, mean_nrmse
from motioncue.flight.selection import select_platform, select_scenarios, select_washouts
from motioncue.flight.workers import progress_bar

#: (section, key, low, high, log-scaled): the classical washout's tunable numbers and their bounds
PARAMETERS = (
    ("surge", "gain", 0.05, 1.0, False), ("surge", "hp_omega_rad_s", 0.3, 6.0, True),
    ("sway", "gain", 0.05, 1.0, False), ("sway", "hp_omega_rad_s", 0.3, 6.0, True),
    ("heave", "gain", 0.05, 1.0, False), ("heave", "hp_omega_rad_s", 0.3, 6.0, True),
    ("roll", "gain", 0.05, 1.0, False), ("roll", "hp_omega_rad_s", 0.1, 4.0, True),
    ("pitch", "gain", 0.05, 1.0, False), ("pitch", "hp_omega_rad_s", 0.1, 4.0, True),
    ("yaw", "gain", 0.05, 1.0, False), ("yaw", "hp_omega_rad_s", 0.1, 4.0, True),
    ("tilt", "lp_omega_rad_s", 0.5, 6.0, True), ("tilt", "rate_limit_deg_s", 1.0, 4.0, False),
    ("tilt", "limit_deg", 2.0, 20.0, False),
)


@dataclass(frozen=True)
class _Job:
    platform: str | None
    scenario: str
    data: dict
    max_duration_s: float | None


#: this process's JSBSim flights, one per scenario: every candidate replays them (the aircraft does not
#: depend on the washout; cueing/fdm.py RecordedFlight)
_MOTIONS: dict = {}


def _motion(scenario: str, max_duration_s: float | None):
    from motioncue.cueing.fdm import RecordedFlight, resolve_scenario

    rec = _MOTIONS.get(scenario)
    if rec is None or not rec.covers(max_duration_s, False):
        rec = _MOTIONS[scenario] = RecordedFlight.record(resolve_scenario(scenario), max_duration_s=max_duration_s)
    return rec


def _score(job: _Job) -> dict:
    """Worker: fly one scenario with one washout configuration; its evaluation figures."""
    from motioncue.cueing.fdm import FDM_DT_S
    from motioncue.cueing.perception import load_perception
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import fly, summarize

    rig = select_platform(job.platform)
    cfg = load_washout_config("<tuning candidate>", data=job.data)
    res = fly(_motion(job.scenario, job.max_duration_s), make_washout(cfg, FDM_DT_S, rig.platform), rig.design, rig.platform,
              max_duration_s=job.max_duration_s, **rig.fly_kwargs())
    summary, _ = summarize(res, rig.platform, rig.design, load_perception(rig.perception_path), cfg.g_mps2)
    ch = channel_metrics(summary["perception"])
    return {"scenario": job.scenario, "mean_nrmse": mean_nrmse(ch), "limit_violations": int(summary["limit_violations"]),
            "channels": ch}


def objective_of(rows: list[dict]) -> float:
    """Mean over flights of mean NRMSE; a flight with limit violations counts 1 + violations."""
    vals = []
    for r in rows:
        m = r["mean_nrmse"] if r["mean_nrmse"] is not None else 1.0
        vals.append(1.0 + r["limit_violations"] if r["limit_violations"] else m)
    return float(np.mean(vals))


def get_value(data: dict, section: str, key: str) -> float:
    """A parameter's value in a parsed washout YAML."""
    return float(data[section][key])


def with_values(data: dict, values: dict) -> dict:
    """A copy of the parsed YAML with ``{(section, key): value}`` substituted."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for (sec, key), v in values.items():
        out[sec][key] = float(v)
    return out


def substitute(text: str, values: dict) -> str:
    """The YAML text with tuned values in place (flow ``sec: {key: v}`` or block style), comments kept."""
    lines = text.split("\n")
    for (sec, key), v in values.items():
        num = f"{float(v):.6g}"
        head = next((i for i, ln in enumerate(lines) if re.match(rf"^{re.escape(sec)}\s*:", ln)), None)
        if head is None:
            raise ConfigError(f"tune: section {sec!r} not found in the washout YAML")
        pat = re.compile(rf"(\b{re.escape(key)}\s*:\s*)([-+0-9.eE]+)")
        if "{" in lines[head]:
            lines[head], n = pat.subn(lambda m: m.group(1) + num, lines[head], count=1)
        else:
            n = 0
            for i in range(head + 1, len(lines)):
                if lines[i].strip() and not lines[i].startswith((" ", "\t")):
                    break
                lines[i], n = pat.subn(lambda m: m.group(1) + num, lines[i], count=1)
                if n:
                    break
        if not n:
            raise ConfigError(f"tune: {sec}.{key} not found in the washout YAML")
    return "\n".join(lines)


def _to_unit(x, lo, hi, log):
    return (math.log(x / lo) / math.log(hi / lo)) if log else (x - lo) / (hi - lo)


def _from_unit(u, lo, hi, log):
    u = min(max(u, 0.0), 1.0)
    return lo * (hi / lo) ** u if log else lo + u * (hi - lo)


@dataclass(frozen=True)
class _Request:
    """A checked tuning request: the washout, the training and held-out scenarios, the parameters."""

    wo: object
    train: list[str]
    held: list[str]
    params: tuple


def _request(washout_yaml: str | Path, platform: str | None, scenarios, holdout: list[str] | None, parameters) -> _Request:
    """Check what a tuning run is asked to do; ConfigError naming what is wrong."""
    from motioncue.cueing.washout import load_washout_config

    wo = select_washouts([washout_yaml])[0]
    cfg = load_washout_config(wo.path)
    if cfg.algorithm != "classical":
        raise ConfigError(f"tune: only the classical washout is tuned, {wo.path} is {cfg.algorithm!r}")
    select_platform(platform)
    scs = [s.name for s in select_scenarios(scenarios)]
    if len(scs) < 2:
        raise ConfigError("tune: give at least two scenarios (one is held out to show over-fitting)")
    held = list(holdout) if holdout else [scs[-1]]
    unknown = [h for h in held if h not in scs]
    if unknown:
        raise ConfigError(f"--holdout: {unknown} not among the scenarios {scs}")
    train = [s for s in scs if s not in held]
    if not train:
        raise ConfigError("--holdout: every scenario is held out; nothing is left to tune on")
    return _Request(wo, train, held, _chosen_parameters(parameters))


def _chosen_parameters(parameters) -> tuple:
    """The rows of :data:`PARAMETERS` named by ``parameters`` (all of them by default)."""
    names = [f"{s}.{k}" for s, k, *_ in PARAMETERS]
    if not parameters:
        return PARAMETERS
    bad = [p for p in parameters if p not in names]
    if bad:
        raise ConfigError(f"--parameters: unknown {bad}; tunable: {', '.join(names)}")
    return tuple(p for p in PARAMETERS if f"{p[0]}.{p[1]}" in parameters)


class _Search:
    """The objective's flights: a worker pool (or this process), the objective's history, the progress bar."""

    def __init__(self, platform: str | None, data: dict, params: tuple, max_duration_s: float | None,
                 n_workers: int, progress: bool, max_evaluations: int):
        """The pool (for more than one worker) and the bar (with ``progress``) of a search on ``data``."""
        self.platform, self.data, self.params, self.max_duration_s = platform, data, params, max_duration_s
        self.pool = ProcessPoolExecutor(max_workers=n_workers) if n_workers > 1 else None
        self.history: list[float] = []
        self.t0 = time.perf_counter()
        self.bar = progress_bar(progress, max_evaluations, "eval")

    def run(self, values: dict, names: list[str]) -> list[dict]:
        """Fly the named scenarios with ``values`` substituted; their evaluation rows."""
        jobs = [_Job(self.platform, n, with_values(self.data, values), self.max_duration_s) for n in names]
        return list(self.pool.map(_score, jobs)) if self.pool is not None else [_score(j) for j in jobs]

    def values_of(self, u) -> dict:
        """The parameters' values at the optimiser's unit-cube point ``u``."""
        return {(s, k): _from_unit(ui, lo, hi, lg) for ui, (s, k, lo, hi, lg) in zip(u, self.params)}

    def objective(self, u, train: list[str]) -> float:
        """The training objective at ``u``, recorded in the history and on the bar."""
        val = objective_of(self.run(self.values_of(u), train))
        self.history.append(val)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(best=f"{min(self.history):.4f}")
        return val

    def close(self) -> None:
        """Shut the pool down and close the bar."""
        if self.pool is not None:
            self.pool.shutdown()
        if self.bar is not None:
            self.bar.close()


@dataclass
class _Outcome:
    """The tuned values and the flights' rows before and after, training and held out."""

    best: dict
    before_train: list[dict]
    before_held: list[dict]
    after_train: list[dict]
    after_held: list[dict]


def _minimise(search: _Search, x0_vals: dict, req: _Request, max_evaluations: int) -> _Outcome:
    """Score the start, run Powell, keep a result no worse than the start, score it on every scenario."""
    from scipy.optimize import minimize

    train, held, params = req.train, req.held, req.params
    before_train = search.run(x0_vals, train)
    before_held = search.run(x0_vals, held)
    u0 = np.array([_to_unit(x0_vals[(s, k)], lo, hi, lg) for s, k, lo, hi, lg in params])
    res = minimize(search.objective, u0, args=(train,), method="Powell", bounds=[(0.0, 1.0)] * len(params),
                   options={"maxfev": max_evaluations, "xtol": 1e-3, "ftol": 1e-4})
    best = search.values_of(res.x)
    if objective_of(before_train) <= min(search.history, default=np.inf):
        best = x0_vals                       # never return something worse than the start
    after_train = search.run(best, train)
    if best is not x0_vals and objective_of(after_train) > objective_of(before_train):
        # re-run through the YAML, Powell's best can come out (by rounding) no better than the start
        best, after_train = x0_vals, before_train
    after_held = search.run(best, held)
    return _Outcome(best, before_train, before_held, after_train, after_held)


def _report(req: _Request, platform: str | None, x0_vals: dict, out: _Outcome, search: _Search,
            max_duration_s: float | None, out_yaml: str | Path) -> dict:
    """The tuning report: parameters and objectives before and after, per scenario too."""
    return {
        "washout": req.wo.path, "platform": select_platform(platform).choice.name, "train": req.train, "holdout": req.held,
        "evaluations": len(search.history), "wall_time_s": time.perf_counter() - search.t0, "max_duration_s": max_duration_s,
        "parameters": {f"{s}.{k}": {"before": x0_vals[(s, k)], "after": out.best[(s, k)], "bounds": [lo, hi]}
                       for s, k, lo, hi, _ in req.params},
        "objective": {"train_before": objective_of(out.before_train), "train_after": objective_of(out.after_train),
                      "holdout_before": objective_of(out.before_held), "holdout_after": objective_of(out.after_held)},
        "scenarios": {r0["scenario"]: {"before": _brief(r0), "after": _brief(r1)}
                      for r0, r1 in zip(out.before_train + out.before_held, out.after_train + out.after_held)},
        "output": str(out_yaml),
    }


def _write_tuned(report: dict, text: str, best: dict, out_yaml: str | Path) -> None:
    """Write the input YAML with the tuned values and a header of what was tuned, validated first."""
    from motioncue.cueing.washout import load_washout_config
    from motioncue.io import atomic_write_text

    ob = report["objective"]
    header = (f"# Tuned by `motioncue tune` from {Path(report['washout']).name} on platform {report['platform']}:\n"
              f"# trained on {', '.join(report['train'])}; held out {', '.join(report['holdout'])}.\n"
              f"# mean NRMSE (train) {ob['train_before']:.4f} -> {ob['train_after']:.4f}; "
              f"(held out) {ob['holdout_before']:.4f} -> {ob['holdout_after']:.4f}; {report['evaluations']} evaluations.\n")
    tuned = header + substitute(text, best)
    load_washout_config(out_yaml, data=yaml.safe_load(tuned))      # valid before it is written
    atomic_write_text(out_yaml, tuned)


def tune(washout_yaml: str | Path, platform: str | None = None, scenarios=None, holdout: list[str] | None = None,
         out_yaml: str | Path = "tuned.yaml", *, max_evaluations: int = 60, max_duration_s: float | None = None,
         workers: int | None = None, progress: bool = False, parameters=None) -> dict:
    """Tune a classical washout YAML (module docstring); write ``out_yaml``; return the report.

    Parameters
    ----------
    washout_yaml : path
        The classical washout to start from (``algorithm: classical``).
    platform : str, optional
        Platform name or geometry YAML (as ``motioncue evaluate``).
    scenarios : list of str, optional
        Scenarios (default: every shipped one); at least two.
    holdout : list of str, optional
        Scenarios scored but not tuned on (default: the last of ``scenarios``).
    max_evaluations : int
        Objective evaluations the optimiser may use (each flies every training scenario).
    max_duration_s : float, optional
        Crop every flight (quick runs and tests).
    parameters : list of str, optional
        Tune only these of :data:`PARAMETERS` (``"pitch.hp_omega_rad_s"``, ...; default: all).
        Powell's first sweep visits one parameter after the other, so on a slow platform a
        physically chosen subset gets further within ``max_evaluations``.
    """
    from motioncue.config import load_yaml

    req = _request(washout_yaml, platform, scenarios, holdout, parameters)
    text = Path(req.wo.path).read_text()
    data = load_yaml(req.wo.path)
    x0_vals = {(s, k): get_value(data, s, k) for s, k, *_ in req.params}
    for (s, k, lo, hi, _) in req.params:
        x0_vals[(s, k)] = min(max(x0_vals[(s, k)], lo), hi)
    n_workers = max(1, min(workers or 2, len(req.train)))
    search = _Search(platform, data, req.params, max_duration_s, n_workers, progress, max_evaluations)
    try:
        outcome = _minimise(search, x0_vals, req, max_evaluations)
    finally:
        search.close()
    report = _report(req, platform, x0_vals, outcome, search, max_duration_s, out_yaml)
    _write_tuned(report, text, outcome.best, out_yaml)
    return report


def _brief(row: dict) -> dict:
    return {"mean_nrmse": row["mean_nrmse"], "limit_violations": row["limit_violations"],
            "channels": {c: row["channels"][c]["nrmse"] for c in CHANNELS}}
