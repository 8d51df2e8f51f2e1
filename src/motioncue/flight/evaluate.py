"""``motioncue evaluate``: cue quality of every platform x washout x scenario, side by side.

Each combination flies in-process (the fused chain of ``motioncue fly --fast``) in a pool of
worker processes (one per core by default). The simulator's motion is the ACHIEVED one:
forward kinematics of the simulated plant's leg lengths at the control rate, differentiated
to the pilot's head (:func:`motioncue.perception.cue_quality`, as every flight's summary).

Per combination and channel (``specific_force_x/y/z`` in cabin axes x fwd, y left, z up,
as the deviation ``f - g e_z`` from the resting 1 g; ``rate_roll/pitch/yaw``), both the
aircraft's and the simulator's signals go through the vestibular models
(config/perception.yaml) and are compared:

- ``nrmse`` = RMS(perceived simulator - perceived aircraft) / RMS(perceived aircraft), the
  signals being deviations from rest (1 g upright, no rotation): a platform that never
  moves scores exactly 1.0, a perfect one 0.0;
- ``correlation`` (Pearson; ``null`` when either signal is constant);
- ``false_cue_fraction``: share of samples where the simulator is perceived above the
  threshold while the aircraft is not, or with the opposite sign;
- ``missed_cue_fraction``: share where the aircraft is perceived above the threshold and
  the simulator is not.

Per combination: ``mean_nrmse`` (mean of the six channels), ``limit_violations`` (every
commanded quantity against the platform's true limits), workspace use per axis and the
largest stroke use. A baseline row ``none`` (platform and washout ``none``: the platform
held at neutral) is scored the same way for every scenario.

``--washout optimal`` (cueing/washout/optimal.py) flies the offline optimum of each known flight
through the same chain: what the platform can give on that flight, achieved. When a run has a
classical washout and an optimal one, every row of that platform gets ``gap_closed`` per scenario,
``(classical - washout) / (classical - optimal)`` of the mean nrmse (1: as good as the optimum,
0: no better than the classical, negative: worse), and ``gap_closed`` of the report has it per
platform and washout, with the mean over the scenarios (:func:`gap_closed`).
"""

from __future__ import annotations

import math
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from motioncue.flight.plots import pyplot, save_figure
from motioncue.flight.selection import (
    PlatformChoice,
    WashoutChoice,
    select_platform,
    select_platforms,
    select_scenarios,
    select_washouts,
)
from motioncue.flight.workers import completed, progress_bar

CHANNELS = ("specific_force_x", "specific_force_y", "specific_force_z", "rate_roll", "rate_pitch", "rate_yaw")
BASELINE = "none"
AXES = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class Job:
    """One combination to fly (picklable: everything is re-loaded in the worker)."""

    platform: PlatformChoice
    washout: WashoutChoice
    scenario_name: str
    scenario_script: str
    max_duration_s: float | None
    plot_dir: str | None
    effects: str | None = None      # motion-effects YAML flown with (None: no effects)
    motion: object = None           # the scenario's RecordedFlight (None: fly JSBSim in the worker)
    scenario_source: str = "motioncue"   # "replay": scenario_script is a recording (replay:FILE)
    lookahead: tuple | None = None  # (horizon s, every n samples): record the look-ahead forecasts too


def _record(job: Job):
    """Worker: fly a job's scenario in JSBSim once (with the effects' inputs when it has effects), or read its recording."""
    from motioncue.cueing.fdm import RecordedFlight, Scenario

    if job.scenario_source == "replay":
        from motioncue.cueing.sources.replay import ReplaySource
        from motioncue.errors import ScenarioError

        if job.effects is not None:
            raise ScenarioError(f"replay:{job.scenario_script}: a recording carries no effect inputs (no --effects)")
        return RecordedFlight.from_source(ReplaySource(job.scenario_script), job.max_duration_s)
    from motioncue.cueing.lookahead import Lookahead

    sc = Scenario(job.scenario_name, Path(job.scenario_script), "", "motioncue")
    la = None if job.lookahead is None else Lookahead(*job.lookahead)
    return RecordedFlight.record(sc, effect_inputs=job.effects is not None, max_duration_s=job.max_duration_s,
                                 lookahead=la)


def _lookahead(jobs: list[Job]) -> tuple | None:
    """The look-ahead a scenario's recording must carry for its jobs (the longest horizon any of their
    washouts asks for, every gcd of their solves' samples), or None when none asks."""
    from motioncue.cueing import FDM_DT_S
    from motioncue.cueing.lookahead import config_spec

    specs = [config_spec(j.washout.for_platform(j.platform.spec).load(), FDM_DT_S) for j in jobs]
    specs = [s for s in specs if s is not None]
    if not specs:
        return None
    return max(h for h, _ in specs), math.gcd(*(e for _, e in specs))


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


#: a channel whose perceived aircraft signal has an RMS below this fraction of the channel's perception
#: threshold carries no cue: its nrmse is None (a ratio to numerical noise would measure the noise; e.g.
#: b737_approach_stall_config's sway, roll and yaw, 5.9e-5 m/s^2, 1.6e-5 and 1.4e-5 rad/s: 0.03 % of the
#: thresholds). Its false cues still count (false_cue_fraction).
NO_CUE_FRACTION = 0.01


def channel_metrics(perception: dict) -> dict:
    """The four per-channel figures of the evaluation from a ``cue_quality`` result.

    Parameters
    ----------
    perception : dict
        ``{channel: axis_metrics(...)}`` as in summary.json ``perception``.

    Returns
    -------
    dict
        ``{channel: {nrmse, correlation, false_cue_fraction, missed_cue_fraction}}``; a
        channel whose perceived aircraft signal carries no cue (RMS below
        :data:`NO_CUE_FRACTION` of its threshold, identically zero included) has ``nrmse`` None.
    """
    out = {}
    for ch in CHANNELS:
        m = perception[ch]
        ac = m["aircraft_rms"]
        cue = ac > 0 and ac >= NO_CUE_FRACTION * float(m.get("threshold", 0.0))
        out[ch] = {"nrmse": _finite(m["rms_error"] / ac) if cue else None,
                   "correlation": _finite(m["correlation"]),
                   "false_cue_fraction": float(m["false_cue_fraction"]),
                   "missed_cue_fraction": float(m["missed_cue_fraction"])}
    return out


def mean_nrmse(channels: dict) -> float | None:
    """Mean of the channels' ``nrmse`` (channels without one are left out)."""
    v = [c["nrmse"] for c in channels.values() if c["nrmse"] is not None]
    return float(np.mean(v)) if v else None


def _fly_one(job: Job) -> tuple[dict, dict]:
    """Worker: fly one combination; returns (result row, perceived series for the baseline/plots)."""
    from motioncue.cueing.perception import load_perception
    from motioncue.cueing.washout import make_washout
    from motioncue.flight.inprocess import fly, summarize

    rig = select_platform(job.platform.spec)
    choice, d, pl = rig.choice, rig.design, rig.platform
    wcfg = job.washout.for_platform(job.platform.spec).load()
    sc = job.motion if job.motion is not None else _record(job)   # the scenario's one JSBSim flight, replayed
    dt = sc.dt_s
    pcfg = load_perception(rig.perception_path)
    fx = None
    if job.effects is not None:
        from motioncue.cueing.effects import EffectsGenerator, load_effects_config

        fx = EffectsGenerator(load_effects_config(job.effects), dt, job.effects)
    wo = make_washout(wcfg, dt, pl)
    if getattr(wo, "needs_future", False):     # the offline optimum: the whole known flight first
        wo.set_future(sc)
    res = fly(sc, wo, d, pl, max_duration_s=job.max_duration_s, effects=fx, **rig.fly_kwargs())
    summary, series = summarize(res, pl, d, pcfg, wcfg.g_mps2)
    channels = channel_metrics(summary["perception"])
    row = {"platform": choice.name, "washout": job.washout.name, "algorithm": wcfg.algorithm,
           "scenario": job.scenario_name, "mean_nrmse": mean_nrmse(channels), "limit_violations": int(summary["limit_violations"]),
           "channels": channels,
           "workspace_utilisation": summary["workspace_utilisation"],
           "max_stroke_usage": summary["max_stroke_usage"],
           "clamp_events": summary["clamp_events"],
           "duration_s": summary["duration_s"], "wall_time_s": summary["wall_time_s"]}
    keep = {k: series[k] for k in ("aircraft_df", "aircraft_w", "perc_ac_f", "perc_ac_w", "perc_sim_f", "perc_sim_w")}
    keep["t"] = res.t
    keep["g"] = wcfg.g_mps2
    keep["thresholds"] = {k: summary["perception"][k]["threshold"] for k in CHANNELS}
    if job.plot_dir is not None:
        row["plot"] = perceived_plot(Path(job.plot_dir), row, keep)
    return row, keep


def baseline_row(scenario: str, series: dict) -> dict:
    """The ``none`` row: the same scoring with the platform held at neutral (no motion at all).

    Parameters
    ----------
    scenario : str
        Scenario name.
    series : dict
        A flight's series of that scenario (the aircraft's side is all that is used).
    """
    from motioncue.cueing.perception import cue_quality, load_perception

    t = series["t"]
    neutral = np.zeros((len(t), 6))     # a constant, level pose: no acceleration, no rotation
    perc, _ = cue_quality(load_perception(), t, series["aircraft_df"], series["aircraft_w"], neutral, series["g"])
    channels = channel_metrics(perc)
    return {"platform": BASELINE, "washout": BASELINE, "scenario": scenario, "mean_nrmse": mean_nrmse(channels),
            "limit_violations": 0, "channels": channels,
            "workspace_utilisation": dict.fromkeys(AXES, 0.0), "max_stroke_usage": 0.0, "clamp_events": 0,
            "duration_s": float(t[-1] - t[0]) if len(t) else 0.0, "wall_time_s": 0.0}


#: smallest classical-to-optimal difference of the mean nrmse a gap is measured against: below it the
#: optimum is no better than the classical on that scenario and the ratio would measure noise (None)
GAP_MIN = 1e-3


def gap_closed(rows: list[dict], washouts: list[str]) -> dict:
    """``gap_closed`` per platform and washout: (classical - washout) / (classical - optimal) per scenario.

    Parameters
    ----------
    rows : list of dict
        Result rows (``platform``, ``washout``, ``algorithm``, ``scenario``, ``mean_nrmse``); each
        row of a platform that has a reference gets its ``gap_closed`` (None where the gap is below
        :data:`GAP_MIN` or a score is missing).
    washouts : list of str
        The washout labels in the order selected: the reference classical is the first whose
        algorithm is classical, the reference optimum the first whose algorithm is optimal.

    Returns
    -------
    dict
        ``{platform: {"classical": label, "optimal": label, "washouts": {label: {"scenarios":
        {scenario: gap or None}, "mean": mean of the scenarios' gaps or None}}}}``; platforms without
        both references are left out.
    """
    out = {}
    for pl in sorted({r["platform"] for r in rows if r["platform"] != BASELINE}):
        mine = [r for r in rows if r["platform"] == pl]
        algo = {r["washout"]: r.get("algorithm") for r in mine}
        ref_c = next((w for w in washouts if algo.get(w) == "classical"), None)
        ref_o = next((w for w in washouts if algo.get(w) == "optimal"), None)
        if ref_c is None or ref_o is None:
            continue
        by = {(r["scenario"], r["washout"]): r for r in mine}
        scen = list(dict.fromkeys(r["scenario"] for r in mine))
        per_w = {}
        for w in washouts:
            gaps = {}
            for s in scen:
                c, o, x = (by.get((s, k), {}).get("mean_nrmse") for k in (ref_c, ref_o, w))
                g = None if None in (c, o, x) or c - o < GAP_MIN else (c - x) / (c - o)
                gaps[s] = g
                if (s, w) in by:
                    by[(s, w)]["gap_closed"] = g
            v = [g for g in gaps.values() if g is not None]
            per_w[w] = {"scenarios": gaps, "mean": float(np.mean(v)) if v else None}
        out[pl] = {"classical": ref_c, "optimal": ref_o, "washouts": per_w}
    return out


def plan(platforms=None, washouts=None, scenarios=None, washout_set=()):
    """Validate every selection before anything runs.

    Parameters
    ----------
    platforms : list of str or None
        Platform specifications (:func:`~motioncue.flight.selection.select_platform`);
        None: the default platform.
    washouts : list of path or None
        Washout YAML files; None: each platform's own (the washout its profile names).
    scenarios : list of str or None
        Scenario names or script paths; None: every shipped scenario.
    washout_set : iterable of str
        ``KEY=VALUE`` overrides (``--set``) applied over every washout file.

    Returns
    -------
    (list of PlatformChoice, list of WashoutChoice, list of Scenario)

    Raises
    ------
    MotioncueError
        Naming the unknown scenario, platform or washout file, or the empty selection.
    """
    pls = select_platforms(platforms)
    return pls, select_washouts(washouts, washout_set, [p.spec for p in pls]), select_scenarios(scenarios)


def _safe(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", s)


def _order(rows: list[dict], scenarios: list[str], platforms: list[str], washouts: list[str]) -> list[dict]:
    def key(r):
        base = r["platform"] == BASELINE
        return (scenarios.index(r["scenario"]), 0 if base else 1, 0 if base else platforms.index(r["platform"]),
                0 if base else washouts.index(r["washout"]))

    return sorted(rows, key=key)


@dataclass(frozen=True)
class _Run:
    """A checked evaluation: the selections and the settings its flights and its report share."""

    pls: list
    wos: list
    scs: list
    n_workers: int
    max_duration_s: float | None
    effects: str | None
    t0: float


def _checked_effects(effects: str | Path | None) -> str | None:
    """The effects YAML's absolute path, validated before anything flies (None: no effects)."""
    if effects is None:
        return None
    from motioncue.cueing.effects import load_effects_config

    load_effects_config(effects)
    return str(Path(effects).resolve())


def _with_motions(jobs: list[Job], scs: list, n_workers: int) -> list[Job]:
    """The jobs with their scenario's one recorded flight (JSBSim flies each scenario once)."""
    # the aircraft does not depend on the platform or the washout: JSBSim flies each scenario
    # once, and every combination replays that flight (cueing/fdm.py RecordedFlight)
    firsts = [replace(next(j for j in jobs if j.scenario_name == s.name),
                      lookahead=_lookahead([j for j in jobs if j.scenario_name == s.name])) for s in scs]
    if n_workers == 1 or len(firsts) == 1:
        motions = [_record(j) for j in firsts]
    else:
        with ProcessPoolExecutor(max_workers=min(n_workers, len(firsts))) as pool:
            motions = list(pool.map(_record, firsts))
    by_name = {s.name: m for s, m in zip(scs, motions)}
    return [replace(j, motion=by_name[j.scenario_name]) for j in jobs]


def _fly_all(jobs: list[Job], run: _Run, progress: bool) -> tuple[list[dict], dict[str, dict]]:
    """Fly every combination; the rows, and the first perceived series of each scenario."""
    rows: list[dict] = []
    series_by_scenario: dict[str, dict] = {}
    bar = progress_bar(progress, len(jobs), "flight")
    try:
        jobs = _with_motions(jobs, run.scs, run.n_workers)
        for j, (row, ser) in completed(_fly_one, jobs, run.n_workers, bar):
            rows.append(row)
            series_by_scenario.setdefault(j.scenario_name, ser)
    finally:
        if bar is not None:
            bar.close()
    return rows, series_by_scenario


def _plot_files(stage: Path, final: Path, rows: list[dict]) -> list[str]:
    """Draw the heat map; the figures' final paths (the rows' ``plot`` made final too)."""
    files = [str(final / Path(heatmap(stage, rows)).name)]
    files += [str(final / Path(r["plot"]).name) for r in rows if r.get("plot")]
    for r in rows:
        if r.get("plot"):
            r["plot"] = str(final / Path(r["plot"]).name)
    return files


def _report(run: _Run, rows: list[dict], gaps: dict) -> dict:
    """evaluation.json without its ``files``: the selections, the settings, the results."""
    pls, wos = run.pls, run.wos
    return {"platforms": [{"name": p.name, "source": p.source} for p in pls],
            "washouts": [{"name": w.name, "path": w.path, "overrides": list(w.overrides),
                          **({"per_platform": {p.name: w.for_platform(p.spec).path for p in pls}}
                             if w.profile_default or w.word else {})} for w in wos],
            "scenarios": [s.name for s in run.scs], "channels": list(CHANNELS), "baseline": BASELINE,
            "workers": run.n_workers, "max_duration_s": run.max_duration_s, "effects": run.effects,
            "wall_time_s": time.perf_counter() - run.t0, "results": rows, "gap_closed": gaps}


def run_evaluation(platforms=None, washouts=None, scenarios=None, out_dir: str | Path = "out/evaluate", *,
                   workers: int | None = None, max_duration_s: float | None = None, progress: bool = False,
                   plots: bool = True, washout_set=(), effects: str | Path | None = None) -> dict:
    """Fly every combination, score it, write evaluation.json, evaluation.md and the figures.

    Parameters
    ----------
    platforms, washouts, scenarios
        As :func:`plan` (validated before anything runs).
    out_dir : path
        Output folder; written atomically (an interrupted run leaves it as it was).
    workers : int, optional
        Worker processes (default: one per core, at most one per combination).
    max_duration_s : float, optional
        Crop every scenario to this many simulated seconds (tests, quick looks).
    progress : bool
        Show a progress bar on stderr when it is a terminal.
    plots : bool
        Write the heat map and the per-combination perceived-signal plots.
    washout_set : iterable of str
        ``KEY=VALUE`` overrides (``--set``) applied over every washout file.
    effects : path, optional
        A motion-effects YAML (config/effects.yaml format) every flight adds to its washout
        (docs/effects.md); validated before anything runs. Default: no effects.

    Returns
    -------
    dict
        The contents of evaluation.json: ``results`` (baseline rows included), the
        selections, ``wall_time_s`` and the files written.
    """
    from motioncue.io import atomic_write_json, atomic_write_text, staged_dir

    t0 = time.perf_counter()
    pls, wos, scs = plan(platforms, washouts, scenarios, washout_set)
    effects = _checked_effects(effects)
    final = Path(out_dir)
    jobs_n = len(pls) * len(wos) * len(scs)
    run = _Run(pls, wos, scs, max(1, min(workers or os.cpu_count() or 1, jobs_n)), max_duration_s, effects, t0)
    with staged_dir(final) as stage:
        jobs = [Job(p, w, s.name, str(s.script), max_duration_s, str(stage) if plots else None, effects,
                    scenario_source=s.source) for s in scs for p in pls for w in wos]
        rows, series_by_scenario = _fly_all(jobs, run, progress)
        for s in scs:
            rows.append(baseline_row(s.name, series_by_scenario[s.name]))
        rows = _order(rows, [s.name for s in scs], [p.name for p in pls], [w.name for w in wos])
        gaps = gap_closed(rows, [w.name for w in wos])
        files = _plot_files(stage, final, rows) if plots else []
        report = _report(run, rows, gaps)
        atomic_write_text(stage / "evaluation.md", markdown_table(rows, gaps))
        files = [str(final / "evaluation.json"), str(final / "evaluation.md")] + files
        report["files"] = files
        atomic_write_json(stage / "evaluation.json", report)
    return report


def _fmt(x, spec=".2f"):
    return "-" if x is None else format(x, spec)


def markdown_table(rows: list[dict], gaps: dict | None = None) -> str:
    """Markdown tables: nrmse (with correlation) per channel, false/missed cues, and the gap closed.

    Parameters
    ----------
    rows : list of dict
        ``results`` rows of evaluation.json.
    gaps : dict, optional
        :func:`gap_closed` of the rows; a third table when it has a platform.
    """
    short = {"specific_force_x": "f_x", "specific_force_y": "f_y", "specific_force_z": "f_z",
             "rate_roll": "roll", "rate_pitch": "pitch", "rate_yaw": "yaw"}
    head = "| scenario | platform | washout | mean nrmse | " + " | ".join(short[c] for c in CHANNELS) + \
           " | limit violations | max stroke use |"
    lines = ["# Cue quality: nrmse (correlation) of the perceived signals per channel", "",
             ("nrmse = RMS(perceived simulator - perceived aircraft) / RMS(perceived aircraft); "
              "1.0 = a platform that never moves (row `none`), 0.0 = perfect. In brackets: correlation."), "",
             head, "|" + " --- |" * (len(CHANNELS) + 6)]
    for r in rows:
        cells = [f"{_fmt(r['channels'][c]['nrmse'])} ({_fmt(r['channels'][c]['correlation'])})" for c in CHANNELS]
        lines.append(f"| {r['scenario']} | {r['platform']} | {r['washout']} | {_fmt(r['mean_nrmse'], '.3f')} | "
                     + " | ".join(cells) + f" | {r['limit_violations']} | {r['max_stroke_usage']:.0%} |")
    lines += ["", "## False / missed cue fractions per channel", "",
              "| scenario | platform | washout | " + " | ".join(short[c] for c in CHANNELS) + " |",
              "|" + " --- |" * (len(CHANNELS) + 3)]
    for r in rows:
        cells = [f"{r['channels'][c]['false_cue_fraction']:.2f} / {r['channels'][c]['missed_cue_fraction']:.2f}"
                 for c in CHANNELS]
        lines.append(f"| {r['scenario']} | {r['platform']} | {r['washout']} | " + " | ".join(cells) + " |")
    lines += gap_table(gaps or {})
    return "\n".join(lines) + "\n"


def gap_table(gaps: dict) -> list[str]:
    """The ``gap_closed`` table (markdown lines; none without a reference pair), one row per platform and washout."""
    out = []
    for pl, g in gaps.items():
        scen = list(next(iter(g["washouts"].values()))["scenarios"])
        out += ["", f"## Gap closed on {pl}: (`{g['classical']}` - washout) / (`{g['classical']}` - `{g['optimal']}`) "
                "of the mean nrmse", "",
                "| washout | " + " | ".join(scen) + " | mean |", "|" + " --- |" * (len(scen) + 2)]
        for w, v in g["washouts"].items():
            out.append(f"| {w} | " + " | ".join(_fmt(v["scenarios"][s], ".0%") for s in scen)
                       + f" | {_fmt(v['mean'], '.0%')} |")
    return out


def heatmap(out: Path, rows: list[dict]) -> str:
    """evaluation_heatmap.png: nrmse per combination (rows) and channel (columns), annotated.

    Green is better than a platform that never moves (nrmse < 1), red worse; each cell
    shows nrmse and the correlation. One row per combination: a library of scenarios grows
    the figure downwards, as a page is read, instead of into a strip too wide to read.
    """
    plt = pyplot()
    from matplotlib.colors import TwoSlopeNorm

    labels = [f"{r['scenario']}  {r['platform']} / {r['washout']}" for r in rows]
    xlab = ["f_x\n(surge)", "f_y\n(sway)", "f_z\n(heave)", "roll\nrate", "pitch\nrate", "yaw\nrate", "mean"]
    M = np.full((len(rows), len(xlab)), np.nan)
    C = np.full((len(rows), len(xlab)), np.nan)
    for i, r in enumerate(rows):
        for j, ch in enumerate(CHANNELS):
            v = r["channels"][ch]["nrmse"]
            c = r["channels"][ch]["correlation"]
            M[i, j] = np.nan if v is None else v
            C[i, j] = np.nan if c is None else c
        M[i, -1] = np.nan if r["mean_nrmse"] is None else r["mean_nrmse"]
    fig, ax = plt.subplots(figsize=(11.0, max(3.5, 0.3 * len(rows) + 1.8)), constrained_layout=True)
    norm = TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=1.5)
    im = ax.imshow(np.clip(M, 0, 1.5), cmap="RdYlGn_r", norm=norm, aspect="auto")
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            txt = "-" if np.isnan(M[i, j]) else f"{M[i, j]:.2f}"
            if j < len(CHANNELS):
                txt += "  r " + ("-" if np.isnan(C[i, j]) else f"{C[i, j]:+.2f}")
            ax.text(j, i, txt, ha="center", va="center", fontsize=7.0,
                    fontweight="bold" if j == M.shape[1] - 1 else "normal")
    ax.axvline(len(CHANNELS) - 0.5, color="k", lw=1.2)
    ax.set_yticks(range(len(rows)), labels, fontsize=7.0)
    ax.set_xticks(range(len(xlab)), xlab, fontsize=8.0)
    ax.xaxis.tick_top()
    cb = fig.colorbar(im, ax=ax, shrink=0.6, pad=0.01)
    cb.set_label("nrmse of the perceived signal (1.0 = no motion)")
    ax.set_title("Perceived-cue error per channel and combination (lower is better)")
    p = Path(out) / "evaluation_heatmap.png"
    return save_figure(fig, p, 110)


def perceived_plot(out: Path, row: dict, series: dict) -> str:
    """perceived_<scenario>_<platform>_<washout>.png: perceived aircraft vs simulator, six channels."""
    plt = pyplot()
    t = series["t"]
    fig, axs = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    names_f = ["surge f_x (m/s²)", "sway f_y, left (m/s²)", "heave f_z, up (m/s²)"]
    names_w = ["roll rate (deg/s)", "pitch rate (deg/s)", "yaw rate (deg/s)"]
    for i in range(3):
        for col, (ac, sim, name, ch, scale) in enumerate((
                (series["perc_ac_f"][:, i], series["perc_sim_f"][:, i], names_f[i], CHANNELS[i], 1.0),
                (series["perc_ac_w"][:, i], series["perc_sim_w"][:, i], names_w[i], CHANNELS[3 + i], 180 / np.pi))):
            ax = axs[i, col]
            thr = series["thresholds"][ch] * scale
            ax.axhspan(-thr, thr, color="0.88", zorder=0, label="threshold")
            ax.plot(t, ac * scale, lw=0.9, label="aircraft, perceived")
            ax.plot(t, sim * scale, lw=0.9, label="simulator, perceived")
            m = row["channels"][ch]
            ax.set_title(f"{name}: nrmse {_fmt(m['nrmse'])}, r {_fmt(m['correlation'])}, "
                         f"false {m['false_cue_fraction']:.2f}, missed {m['missed_cue_fraction']:.2f}", fontsize=9)
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8, loc="upper right")
    axs[2, 0].set_xlabel("time (s)")
    axs[2, 1].set_xlabel("time (s)")
    fig.suptitle(f"{row['scenario']} on {row['platform']} with {row['washout']}: perceived cues "
                 f"(mean nrmse {_fmt(row['mean_nrmse'], '.3f')}, limit violations {row['limit_violations']})")
    p = Path(out) / f"perceived_{_safe(row['scenario'])}_{_safe(row['platform'])}_{_safe(row['washout'])}.png"
    return save_figure(fig, p, 90)


__all__ = [
    "BASELINE",
    "CHANNELS",
    "GAP_MIN",
    "NO_CUE_FRACTION",
    "baseline_row",
    "channel_metrics",
    "gap_closed",
    "gap_table",
    "heatmap",
    "markdown_table",
    "mean_nrmse",
    "perceived_plot",
    "plan",
    "run_evaluation",
]
